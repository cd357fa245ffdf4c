//! Kill and relaunch, 50 times: a group whose node is killed from outside stops with that node
//! named, and after every cycle nothing of it is left — no process, no shared-memory entry, no
//! file descriptor of the test's own. Its own test binary, so that no other test opens files or
//! shared memory while the counts are taken.
mod common;

use common::*;
use std::time::Instant;

/// Entries of a directory (0 when it cannot be read).
fn entries(dir: &str) -> usize {
    std::fs::read_dir(dir).map_or(0, |d| d.count())
}

#[test]
fn fifty_kill_and_relaunch_cycles_leak_no_process_shared_memory_or_descriptor() {
    const CYCLES: usize = 50;
    let dir = scratch("kill-cycles");
    let path = write(
        &dir,
        "scenario.toml",
        &deploy_with_duration("scalar-ocm.toml", 60.0),
    );
    let roles = [
        "plant",
        "estimator",
        "controller",
        "actuator",
        "logger",
        "scheduler",
    ];
    let (shm_before, fds_before) = (entries("/dev/shm"), entries("/proc/self/fd"));
    let started = Instant::now();
    for i in 0..CYCLES {
        let guard = RunGuard::new(&format!("kc{i}"));
        let log = dir.join(format!("run-{i}.alog"));
        let child = spawn_ticking(&path, &guard.run, &log, 20_000);
        let role = roles[i % roles.len()];
        let inject = aeroloop()
            .args(["inject", guard.run.as_str(), role, "kill"])
            .output()
            .expect("aeroloop inject runs");
        assert!(inject.status.success(), "cycle {i}: {}", text(&inject));
        let out = child.wait_with_output().expect("launcher exits");
        assert_eq!(out.status.code(), Some(1), "cycle {i}: {}", text(&out));
        assert!(
            text(&out).contains(&format!("node {role} failed (killed by signal 9")),
            "cycle {i}: {}",
            text(&out)
        );
        // No process carries the run id, and nothing of it is in /dev/shm or the iceoryx2 root.
        assert_clean(&guard.run);
        let _ = std::fs::remove_file(&log);
    }
    let elapsed = started.elapsed().as_secs_f64();
    // Not more: fewer if a run's sweep removed what an earlier, dead run had left.
    let shm_after = entries("/dev/shm");
    assert!(
        shm_after <= shm_before,
        "shared-memory entries: {shm_before} before, {shm_after} after {CYCLES} cycles"
    );
    assert_eq!(
        entries("/proc/self/fd"),
        fds_before,
        "the test's descriptors before and after {CYCLES} cycles"
    );
    eprintln!(
        "{CYCLES} kill/relaunch cycles in {elapsed:.1} s: {:.0} a minute, nothing left",
        CYCLES as f64 * 60.0 / elapsed
    );
}
