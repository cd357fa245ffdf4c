//! Lockstep throughput of the scalar study-001 scenario: ticks per second of the six-process group
//! with every node pinned to one core, unpinned, and the same cores in-process — as a ratio.
//!
//! Each mode runs `ROUNDS` times, interleaved (A B C A B C ...), because these machines are shared
//! and noisy: only figures from one interleaved session are comparable. Throughput is measured
//! inside the run, from the wall-clock publish stamps of the first and last tick (the scheduler's
//! clock; in-process, where a tick is not published, the stamp of the frame's start), so process
//! start-up and teardown are left out (they are reported separately as whole-run wall
//! time). Tick-to-tick intervals go into an HDR histogram for the median and tail.
//!
//! Run: `cargo bench --bench lockstep_throughput` (env `AEROLOOP_BENCH_SECONDS`, default 20
//! simulated seconds per run; `AEROLOOP_BENCH_ROUNDS`, default 3).
use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use hdrhistogram::Histogram;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

struct Mode {
    name: &'static str,
    args: &'static [&'static str],
}

const MODES: [Mode; 3] = [
    Mode {
        name: "multi-process, all nodes pinned to CPU 0",
        args: &["--pin-all", "0"],
    },
    Mode {
        name: "multi-process, unpinned",
        args: &[],
    },
    Mode {
        name: "in-process (one thread)",
        args: &["--in-process"],
    },
];

struct Sample {
    ticks_per_s: f64,
    wall_s: f64,
    interval_us: Histogram<u64>,
}

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn measure(scenario: &Path, dir: &Path, mode: &Mode, round: usize) -> Sample {
    let log = dir.join(format!("bench-{round}-{}.alog", mode.args.join("")));
    let run_id = format!(
        "bench-{}-{round}-{}",
        std::process::id() % 100_000,
        mode.args.len()
    );
    let started = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_aeroloop"))
        .arg("run")
        .arg(scenario)
        .arg("--run-id")
        .arg(&run_id)
        .arg("--log")
        .arg(&log)
        .arg("--json")
        .args(mode.args)
        .output()
        .expect("aeroloop runs");
    let wall_s = started.elapsed().as_secs_f64();
    assert!(
        out.status.success(),
        "{}: {}",
        mode.name,
        String::from_utf8_lossy(&out.stderr)
    );
    let mut reader = LogReader::open(&log).expect("log");
    let mut stamps = Vec::new();
    for e in reader.records() {
        if let Record::WallClock(w) = e.expect("record").record {
            if w.topic == aeroloop_schemas::Topic::Tick as u16 {
                // The logger receives ticks in batches of its window: the publish stamp is when
                // the scheduler released the tick.
                stamps.push(if w.publish_ns != 0 {
                    w.publish_ns
                } else {
                    w.receive_ns
                });
            }
        }
    }
    let _ = std::fs::remove_file(&log);
    let mut interval_us = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).expect("histogram");
    for w in stamps.windows(2) {
        let _ = interval_us.record((w[1].saturating_sub(w[0]) / 1000).max(1));
    }
    let span_s = (stamps[stamps.len() - 1] - stamps[0]) as f64 * 1e-9;
    Sample {
        ticks_per_s: (stamps.len() - 1) as f64 / span_s,
        wall_s,
        interval_us,
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() {
    // `cargo bench` passes `--bench`; `cargo test --benches` passes nothing we need: run either way.
    let seconds: f64 = env_or("AEROLOOP_BENCH_SECONDS", 20.0);
    let rounds: usize = env_or("AEROLOOP_BENCH_ROUNDS", 3);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("deploy/scalar-ocm.toml"))
        .expect("deploy/scalar-ocm.toml");
    assert!(text.contains("duration_s = 100.0"));
    let dir = std::env::temp_dir().join(format!("aeroloop-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("bench dir");
    let scenario = dir.join("scalar-ocm.toml");
    std::fs::write(
        &scenario,
        text.replace("duration_s = 100.0", &format!("duration_s = {seconds:?}")),
    )
    .expect("write");

    let mut results: Vec<Vec<Sample>> = MODES.iter().map(|_| Vec::new()).collect();
    for round in 0..rounds {
        for (i, mode) in MODES.iter().enumerate() {
            let s = measure(&scenario, &dir, mode, round);
            eprintln!(
                "round {round}: {:<44} {:>9.0} ticks/s",
                mode.name, s.ticks_per_s
            );
            results[i].push(s);
        }
    }
    let in_process = median(results[2].iter().map(|s| s.ticks_per_s).collect());
    println!();
    println!("lockstep throughput, scalar-ocm ({seconds} s simulated = {} ticks at 1 kHz), {rounds} interleaved rounds, medians", (seconds * 1000.0) as u64 + 1);
    println!(
        "{:<44} {:>12} {:>12} {:>10} {:>10} {:>12} {:>10}",
        "mode", "ticks/s", "min..max", "tick p50", "tick p99", "run wall s", "÷ in-proc"
    );
    for (mode, samples) in MODES.iter().zip(&results) {
        let tps: Vec<f64> = samples.iter().map(|s| s.ticks_per_s).collect();
        let (lo, hi) = tps
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        let mut merged = Histogram::<u64>::new_with_bounds(1, 10_000_000, 3).expect("histogram");
        for s in samples {
            let _ = merged.add(&s.interval_us);
        }
        let med = median(tps.clone());
        println!(
            "{:<44} {:>12.0} {:>5.0}..{:<6.0} {:>8}µs {:>8}µs {:>12.2} {:>10.4}",
            mode.name,
            med,
            lo,
            hi,
            merged.value_at_quantile(0.5),
            merged.value_at_quantile(0.99),
            median(samples.iter().map(|s| s.wall_s).collect()),
            med / in_process
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
