//! Real-time frames measured against what the platform does on its own, in one sitting.
//!
//! The machine is not a real-time platform, so the runtime's tick release jitter is compared with
//! the platform's own wake-up latency: a thread of this bench with the scheduler's priority,
//! period and CPU, sleeping on absolute CLOCK_MONOTONIC deadlines and recording how late it wakes
//! (what `cyclictest -m -p P -i 1000 -a CPU` measures; cyclictest's own summary is printed beside
//! it when it is installed). Then `scalar-ocm` and `f16-ocm-aft-cg` fly in real time, each in
//! three placements:
//! - `fifo, one core` — every node SCHED_FIFO (scheduler above the nodes), memory locked, all on
//!   the platform thread's CPU;
//! - `fifo, spread` — the same, the scheduler on the other CPU;
//! - `normal, unpinned` — no profile at all (the worst placement).
//!
//! Reported per run (from the run's own summary): release jitter p50/p99/p99.9/max against the
//! platform's at the same percentiles, overruns against the platform's late wake-ups (later than
//! the frame's slack: the base period less the frame's median compute), every node's execution
//! time p99, and the sensor sample → actuator command latency p50/p99.
//!
//! Run: `cargo bench --bench realtime` (env `AEROLOOP_BENCH_SECONDS`, default 60 s per run;
//! `AEROLOOP_BENCH_ROUNDS`, default 1). Without the permission for SCHED_FIFO the `fifo` rows run
//! at normal priority, and the output says so.
use hdrhistogram::Histogram;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The CPU the platform thread and the `one core` placement use.
const CPU: usize = 1;
/// The scheduler's (and the platform thread's) SCHED_FIFO priority; the nodes run one below.
const PRIORITY: u8 = 80;
const PERIOD_NS: u64 = 1_000_000;

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn now_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we own.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// The platform's own wake-up latency: `seconds` of 1 kHz absolute sleeps on `CPU` at `PRIORITY`
/// (if granted). Returns the histogram (ns) and whether the priority was granted.
fn platform(seconds: u64) -> (Histogram<u64>, bool) {
    std::thread::spawn(move || {
        if let Some(core) = core_affinity::get_core_ids()
            .unwrap_or_default()
            .into_iter()
            .find(|c| c.id == CPU)
        {
            core_affinity::set_for_current(core);
        }
        let param = libc::sched_param {
            sched_priority: i32::from(PRIORITY),
        };
        // SAFETY: sets this thread's policy and timer slack only.
        let fifo = unsafe {
            libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
            libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) == 0
        };
        let mut h = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).expect("histogram");
        let t0 = now_ns() + 10 * PERIOD_NS;
        for k in 0..seconds * 1000 {
            let due = t0 + k * PERIOD_NS;
            let ts = libc::timespec {
                tv_sec: (due / 1_000_000_000) as libc::time_t,
                tv_nsec: (due % 1_000_000_000) as libc::c_long,
            };
            // SAFETY: an absolute sleep on a timespec we own.
            unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &ts,
                    std::ptr::null_mut(),
                );
            }
            let _ = h.record(now_ns().saturating_sub(due).max(1));
        }
        (h, fifo)
    })
    .join()
    .expect("platform thread")
}

/// cyclictest's summary line, when it is installed.
fn cyclictest(seconds: u64) -> Option<String> {
    let out = Command::new("cyclictest")
        .args(["-q", "-m", "-p", &PRIORITY.to_string(), "-i", "1000"])
        .args(["-a", &CPU.to_string(), "-l", &(seconds * 1000).to_string()])
        .output()
        .ok()?;
    let text = String::from_utf8_lossy(&out.stdout);
    text.lines().last().map(str::to_string)
}

struct Placement {
    name: &'static str,
    fifo: bool,
    scheduler_cpu: Option<usize>,
    node_cpu: Option<usize>,
}

const PLACEMENTS: [Placement; 3] = [
    Placement {
        name: "fifo, one core",
        fifo: true,
        scheduler_cpu: Some(CPU),
        node_cpu: Some(CPU),
    },
    Placement {
        name: "fifo, spread",
        fifo: true,
        scheduler_cpu: Some(1 - CPU),
        node_cpu: Some(CPU),
    },
    Placement {
        name: "normal, unpinned",
        fifo: false,
        scheduler_cpu: None,
        node_cpu: None,
    },
];

/// The deploy scenario `file` in real time for `seconds`, with the placement's profile.
fn scenario(file: &str, seconds: u64, p: &Placement, dir: &Path) -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("deploy").join(file)).expect("scenario");
    let mut text = text
        .replace("duration_s = 100.0", &format!("duration_s = {seconds}.0"))
        .replace("[run]\n", "[run]\nmode = \"realtime\"\n");
    for role in [
        "scheduler",
        "plant",
        "estimator",
        "controller",
        "actuator",
        "logger",
    ] {
        let mut profile = String::new();
        if p.fifo && role != "logger" {
            let prio = if role == "scheduler" {
                PRIORITY
            } else {
                PRIORITY - 10
            };
            profile.push_str(&format!("priority = {prio}\nmlockall = true\n"));
        }
        let cpu = if role == "scheduler" {
            p.scheduler_cpu
        } else {
            p.node_cpu
        };
        if let Some(c) = cpu {
            profile.push_str(&format!("cpu = {c}\n"));
        }
        if profile.is_empty() {
            continue;
        }
        let table = format!("[nodes.{role}]\n");
        if text.contains(&table) {
            text = text.replace(&table, &format!("{table}{profile}"));
        } else {
            text.push_str(&format!("\n{table}{profile}"));
        }
    }
    let path = dir.join(format!(
        "{}-{}.toml",
        file.trim_end_matches(".toml"),
        p.name.replace([',', ' '], "")
    ));
    std::fs::write(&path, text).expect("write scenario");
    path
}

fn pct(v: &Value, key: &str) -> f64 {
    v.get(key).and_then(Value::as_f64).unwrap_or(f64::NAN)
}

fn main() {
    let seconds: u64 = env_or("AEROLOOP_BENCH_SECONDS", 60);
    let rounds: usize = env_or("AEROLOOP_BENCH_ROUNDS", 1);
    let dir = std::env::temp_dir().join(format!("aeroloop-bench-rt-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("bench dir");
    // SAFETY: utsname is plain C data, valid all-zero; uname fills the struct we own, and its
    // release field is then a NUL-terminated string inside it.
    let kernel = unsafe {
        let mut uname: libc::utsname = std::mem::zeroed();
        libc::uname(&mut uname);
        std::ffi::CStr::from_ptr(uname.release.as_ptr())
            .to_string_lossy()
            .into_owned()
    };
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_default();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "machine: {model}, {} cores, kernel {kernel}, load {}",
        core_affinity::get_core_ids().map_or(0, |c| c.len()),
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("{seconds} s per run at 1 kHz, {rounds} round(s)\n");
    for round in 0..rounds {
        let (h, fifo) = platform(seconds);
        let q = |p: f64| h.value_at_quantile(p) as f64 / 1000.0;
        let platform_pct = [q(0.5), q(0.99), q(0.999), h.max() as f64 / 1000.0];
        println!(
            "round {round}: platform wake-up latency (CPU {CPU}, {}): p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs over {} wake-ups",
            if fifo { format!("SCHED_FIFO {PRIORITY}") } else { "normal priority: SCHED_FIFO not granted".into() },
            platform_pct[0],
            platform_pct[1],
            platform_pct[2],
            platform_pct[3],
            h.len()
        );
        if let Some(line) = cyclictest(seconds.min(10)) {
            println!("         cyclictest (10 s): {line}");
        }
        for file in ["scalar-ocm.toml", "f16-ocm-aft-cg.toml"] {
            for p in &PLACEMENTS {
                let path = scenario(file, seconds, p, &dir);
                let log = dir.join("run.alog");
                let out = Command::new(env!("CARGO_BIN_EXE_aeroloop"))
                    .arg("run")
                    .arg(&path)
                    .arg("--log")
                    .arg(&log)
                    .arg("--json")
                    .output()
                    .expect("aeroloop runs");
                if !out.status.success() {
                    println!(
                        "  {file} [{}]: run failed: {}",
                        p.name,
                        String::from_utf8_lossy(&out.stderr)
                    );
                    continue;
                }
                let v: Value = serde_json::from_slice(&out.stdout).expect("summary JSON");
                let f = &v["frames"];
                let j = &f["release_jitter"];
                let jit = [
                    pct(j, "p50_us"),
                    pct(j, "p99_us"),
                    pct(j, "p999_us"),
                    pct(j, "max_us"),
                ];
                let nodes = f["nodes"].as_array().cloned().unwrap_or_default();
                let overruns: u64 = nodes
                    .iter()
                    .map(|n| n["overruns"].as_u64().unwrap_or(0))
                    .sum();
                let compute_us: f64 = nodes
                    .iter()
                    .filter_map(|n| n["exec"]["p50_us"].as_f64())
                    .sum();
                let slack_ns = PERIOD_NS.saturating_sub((compute_us * 1000.0) as u64);
                let late = h.len() - h.count_between(0, slack_ns);
                let lat = &f["sensors_to_command"];
                let exec: Vec<String> = nodes
                    .iter()
                    .filter(|n| n["exec"].is_object())
                    .map(|n| {
                        format!(
                            "{} {:.1}",
                            n["source"].as_str().unwrap_or("?"),
                            pct(&n["exec"], "p99_us")
                        )
                    })
                    .collect();
                println!("  {file} [{}]", p.name);
                println!(
                    "    release jitter p50/p99/p99.9/max {:.1} / {:.1} / {:.1} / {:.1} µs; ÷ platform {:.2} / {:.2} / {:.2} / {:.2}",
                    jit[0], jit[1], jit[2], jit[3],
                    jit[0] / platform_pct[0], jit[1] / platform_pct[1], jit[2] / platform_pct[2], jit[3] / platform_pct[3]
                );
                println!(
                    "    overruns {overruns} (platform wake-ups later than the frame's slack of {:.0} µs: {late}); ticks skipped {}",
                    slack_ns as f64 / 1000.0,
                    f["ticks_skipped"].as_u64().unwrap_or(0)
                );
                println!("    exec p99 µs: {}", exec.join(", "));
                println!(
                    "    sensors → command p50 {:.1} µs, p99 {:.1} µs (target p99 < 100 µs with the best placement)",
                    pct(lat, "p50_us"),
                    pct(lat, "p99_us")
                );
                let _ = std::fs::remove_file(&log);
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
