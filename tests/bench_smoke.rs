//! `aeroloop bench --quick --json OUT`: the real binary measures every mechanism for a few hundred
//! round trips; the JSON has its shape and every mechanism reported, measured or not applicable.
//! Timing itself is never asserted. A guard kills whatever is left of the bench and removes its
//! shared memory even when an assertion fails.
mod common;

use aeroloop_bench::mechanisms::Mechanism;
use aeroloop_runtime::transport::{cleanup_run, leftovers, RunId};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};

/// The bench's run ids are `<base>-<n>` (and `<base>-<n>-h<h>`): the guard finds them by base.
struct BenchGuard {
    base: String,
    child: Option<Child>,
}

impl BenchGuard {
    /// The run ids of this bench still visible on the machine.
    fn runs(&self) -> Vec<RunId> {
        let prefix = format!("{}-", self.base);
        let mut ids: Vec<String> = Vec::new();
        if let Ok(dir) = std::fs::read_dir("/tmp/iceoryx2/aeroloop") {
            ids.extend(
                dir.flatten()
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| n.starts_with(&prefix)),
            );
        }
        if let Ok(dir) = std::fs::read_dir("/dev/shm") {
            ids.extend(dir.flatten().filter_map(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                let id = name.strip_prefix("al_")?.split('_').next()?.to_string();
                id.starts_with(&prefix).then_some(id)
            }));
        }
        ids.sort();
        ids.dedup();
        ids.iter().filter_map(|i| RunId::new(i).ok()).collect()
    }

    /// Peers of this bench still alive (their command line carries `--run-id <base>-…`).
    fn peers(&self) -> Vec<u32> {
        let prefix = format!("{}-", self.base);
        let Ok(entries) = std::fs::read_dir("/proc") else {
            return Vec::new();
        };
        entries
            .flatten()
            .filter_map(|e| {
                let pid: u32 = e.file_name().to_string_lossy().parse().ok()?;
                let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
                let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
                let ours = args
                    .windows(2)
                    .any(|w| w[0] == b"--run-id" && w[1].starts_with(prefix.as_bytes()));
                let zombie = std::fs::read_to_string(e.path().join("stat"))
                    .map(|s| {
                        s.rsplit(')')
                            .next()
                            .is_some_and(|r| r.trim_start().starts_with('Z'))
                    })
                    .unwrap_or(false);
                (ours && !zombie).then_some(pid)
            })
            .collect()
    }
}

impl Drop for BenchGuard {
    fn drop(&mut self) {
        if let Some(c) = &mut self.child {
            let _ = c.kill();
            let _ = c.wait();
        }
        for pid in self.peers() {
            // SAFETY: plain kill(2) of a pid read from /proc; at worst the process is gone.
            unsafe {
                libc::kill(pid as libc::pid_t, libc::SIGKILL);
            }
        }
        std::thread::sleep(Duration::from_millis(50));
        for run in self.runs() {
            cleanup_run(&run);
        }
    }
}

/// Waits for the child at most `limit`; its stdout and stderr.
fn wait(guard: &mut BenchGuard, limit: Duration) -> (std::process::ExitStatus, String, String) {
    let child = guard.child.as_mut().expect("started");
    let deadline = Instant::now() + limit;
    loop {
        if let Some(status) = child.try_wait().expect("try_wait") {
            let child = guard.child.take().expect("started");
            let out = child.wait_with_output().expect("output");
            return (
                status,
                String::from_utf8_lossy(&out.stdout).into_owned(),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            );
        }
        assert!(
            Instant::now() < deadline,
            "aeroloop bench --quick ran longer than {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn check_summary(s: &serde_json::Value, count: u64, at: &str) {
    for key in ["p50_ns", "p90_ns", "p99_ns", "p999_ns", "max_ns", "min_ns"] {
        assert!(s[key].as_u64().is_some(), "{at}: {key} missing in {s}");
    }
    assert_eq!(
        s["count"].as_u64(),
        Some(count),
        "{at}: every round trip recorded"
    );
    assert!(
        s["warmup"].as_u64().is_some_and(|w| w > 0),
        "{at}: warm-up counted"
    );
    let p = |k: &str| s[k].as_u64().unwrap_or(0);
    assert!(
        p("min_ns") <= p("p50_ns") && p("p50_ns") <= p("p90_ns") && p("p90_ns") <= p("p99_ns"),
        "{at}: percentiles out of order: {s}"
    );
    assert!(
        p("p99_ns") <= p("p999_ns") && p("p999_ns") <= p("max_ns"),
        "{at}: {s}"
    );
}

#[test]
fn a_quick_bench_reports_every_mechanism() {
    let dir = common::scratch("bench-smoke");
    let out = dir.join("bench.json");
    let base = format!("ts{}", std::process::id() % 1_000_000);
    let child = common::aeroloop()
        .args(["bench", "--quick", "--json"])
        .arg(&out)
        .args(["--run-id", &base])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("aeroloop starts");
    let mut guard = BenchGuard {
        base,
        child: Some(child),
    };
    let (status, stdout, stderr) = wait(&mut guard, Duration::from_secs(300));
    assert!(
        status.success(),
        "status {status:?}\n--- stdout\n{stdout}\n--- stderr\n{stderr}"
    );
    assert!(
        stdout.contains("machine:") && stdout.contains("ratios"),
        "{stdout}"
    );

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("the JSON is written"))
            .expect("the JSON parses");
    let machine = &json["machine"];
    assert!(machine["cpu_model"].is_string(), "{machine}");
    assert!(machine["kernel"].is_string(), "{machine}");
    assert!(machine["online_cores"].as_u64().is_some_and(|n| n >= 1));
    assert!(machine["affinity"]
        .as_array()
        .is_some_and(|a| !a.is_empty()));
    assert_eq!(machine["load_start"].as_array().map(Vec::len), Some(3));
    let config = &json["config"];
    let per_cell = config["iterations"].as_u64().expect("iterations")
        * config["rounds"].as_u64().expect("rounds");
    assert_eq!(config["quick"], true);

    let results = json["results"].as_array().expect("results");
    for m in Mechanism::ALL {
        let rows: Vec<&serde_json::Value> = results
            .iter()
            .filter(|r| r["mechanism"] == m.name())
            .collect();
        assert!(!rows.is_empty(), "{} reported nothing", m.name());
        for r in rows {
            let at = format!(
                "{} {} {} {}",
                m.name(),
                r["pattern"],
                r["placement"],
                r["payload_label"]
            );
            assert!(r["payload_bytes"].as_u64().is_some_and(|b| b > 0), "{at}");
            match r["status"].as_str() {
                Some("ok") => {
                    check_summary(&r["round_trip"], per_cell, &at);
                    check_summary(&r["per_hop"], per_cell, &at);
                    assert_eq!(
                        r["round_medians_ns"].as_array().map(Vec::len),
                        config["rounds"].as_u64().map(|n| n as usize),
                        "{at}"
                    );
                }
                Some("n/a") => assert!(
                    r["reason"].as_str().is_some_and(|w| !w.is_empty()),
                    "{at}: an n/a says why"
                ),
                other => panic!("{at}: status {other:?}: {r}"),
            }
        }
    }
    let ratios = json["ratios"].as_array().expect("ratios");
    assert!(!ratios.is_empty());
    for r in ratios {
        assert!(r["met"].is_boolean() || r["note"].is_string(), "{r}");
    }

    // The scenario's profile: a real run of deploy/scalar-ocm.toml in real time.
    let sc = &json["scenario"];
    assert_eq!(sc["mode"], "realtime", "{sc}");
    let pct_ok = |p: &serde_json::Value, at: &str| {
        let n = |k: &str| p[k].as_f64().unwrap_or(-1.0);
        assert!(p["count"].as_u64().is_some_and(|c| c > 0), "{at}: {p}");
        assert!(
            0.0 <= n("p50_us") && n("p50_us") <= n("p90_us") && n("p90_us") <= n("p99_us"),
            "{at}: {p}"
        );
        assert!(
            n("p99_us") <= n("p999_us") && n("p999_us") <= n("max_us"),
            "{at}: {p}"
        );
    };
    pct_ok(&sc["release_jitter"], "release jitter");
    pct_ok(&sc["sensors_to_command"], "sensors → command");
    let links = sc["links"].as_array().expect("links");
    for (topic, consumer) in [
        ("tick", "plant"),
        ("sensors", "estimator"),
        ("estimate", "controller"),
        ("actuator_command", "actuator"),
        ("surface_positions", "plant"),
    ] {
        let l = links
            .iter()
            .find(|l| l["topic"] == topic && l["consumer"] == consumer)
            .unwrap_or_else(|| panic!("no hop for {topic} → {consumer}: {sc}"));
        pct_ok(&l["hop"], &format!("{topic} → {consumer}"));
    }
    for n in sc["nodes"].as_array().expect("nodes") {
        if n["source"] != "logger" {
            pct_ok(&n["exec"], &format!("exec of {}", n["source"]));
        }
    }
    let processes = sc["processes"].as_array().expect("processes");
    assert_eq!(processes.len(), 6, "{sc}");
    for p in processes {
        assert!(
            p["usage"]["peak_rss_kib"].as_u64().is_some_and(|k| k > 0),
            "{p}"
        );
        assert!(p["memory"]["allocations"].as_u64().is_some(), "{p}");
    }
    assert!(stdout.contains("hop tick → plant"), "{stdout}");

    // Nothing of the bench is left: no peer, no shared memory, no iceoryx2 directory.
    let peers = guard.peers();
    assert!(peers.is_empty(), "peers still alive: {peers:?}");
    let left: Vec<_> = guard.runs().iter().flat_map(leftovers).collect();
    assert!(left.is_empty(), "resources left behind: {left:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_bench_arguments_are_bad_input() {
    for args in [
        &["bench", "--rounds", "0"][..],
        &["bench", "--iterations", "0"],
        &["bench", "--run-id", "Not Valid"],
        &["bench", "--rounds", "many"],
        &["bench", "--scenario", "deploy/no-such-scenario.toml"],
        &["bench", "--scenario-seconds", "-1"],
    ] {
        let o = common::aeroloop()
            .args(args)
            .output()
            .expect("aeroloop runs");
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", common::text(&o));
        assert!(!o.stderr.is_empty(), "{args:?} names what was wrong");
    }
    let o = common::aeroloop()
        .args(["bench-peer", "nonsense"])
        .output()
        .expect("aeroloop runs");
    assert_eq!(o.status.code(), Some(2), "{}", common::text(&o));
}
