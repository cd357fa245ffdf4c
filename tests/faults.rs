//! Fault handling of the process group: a node that fails at start-up or mid-run — by its own exit,
//! an abort, or a SIGKILL from outside — makes the launcher stop the group, keep the log written so
//! far readable, exit non-zero naming the node, and leave no process or shared memory behind.
mod common;

use aeroloop_runtime::log::Summary;
use aeroloop_schemas::NodeRole;
use common::*;
use std::path::PathBuf;

/// A 10 s scalar-ocm scenario with `faults` appended.
fn scenario(name: &str, faults: &str) -> (PathBuf, common::Scratch) {
    scenario_of(name, faults, 10.0)
}

/// A scalar-ocm scenario of `seconds` with `faults` appended.
fn scenario_of(name: &str, faults: &str, seconds: f64) -> (PathBuf, common::Scratch) {
    let dir = scratch(name);
    let text = format!(
        "{}\n{faults}\n",
        deploy_with_duration("scalar-ocm.toml", seconds)
    );
    (write(&dir, "scenario.toml", &text), dir)
}

/// Asserts a failed run named `node` and left a readable log of `min..max` ticks.
fn failed_with_readable_log(
    out: &std::process::Output,
    node: &str,
    how: &str,
    log: &std::path::Path,
    ticks: std::ops::Range<u64>,
) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{}", text(out));
    assert!(
        err.contains(&format!("node {node} failed ({how}")),
        "expected node {node} named with {how:?}: {}",
        text(out)
    );
    let s = Summary::from_path(log)
        .unwrap_or_else(|e| panic!("log {} must stay readable: {e}", log.display()));
    assert!(
        ticks.contains(&s.ticks),
        "ticks logged {} not in {ticks:?}",
        s.ticks
    );
    // The log says why it ends: the launcher's verdict, its last record.
    let role = NodeRole::from_name(node).expect("a role");
    assert_eq!(
        last_record_verdict(log),
        (
            f64::from(role as u16),
            format!("group stopped: {node} failed ({how})")
        )
    );
}

/// Runs scalar-ocm with `fault` under its own run id and asserts the group failed naming `node`
/// with `how`, left `ticks` frames in a readable log with a clean tail (the logger flushed on
/// SIGTERM), and nothing of the run behind. Returns the launcher's output.
fn fails_cleanly(
    name: &str,
    fault: &str,
    node: &str,
    how: &str,
    ticks: std::ops::Range<u64>,
) -> std::process::Output {
    let (path, dir) = scenario(name, fault);
    let guard = RunGuard::new(&name.replace("fault-", "f"));
    let log = dir.join("run.alog");
    let out = run(&path, &guard.run, &log, &[]);
    failed_with_readable_log(&out, node, how, &log, ticks);
    let s = Summary::from_path(&log).expect("log");
    assert!(
        s.tail.is_clean(),
        "the logger flushed on SIGTERM: {:?}",
        s.tail
    );
    assert_clean(&guard.run);
    out
}

#[test]
fn node_failing_at_start_up_stops_the_group() {
    let (path, dir) = scenario(
        "fault-start",
        "[[fault]]\nnode = \"controller\"\nkind = \"fail_at_start\"",
    );
    let guard = RunGuard::new("fstart");
    let log = dir.join("run.alog");
    let out = run(&path, &guard.run, &log, &[]);
    failed_with_readable_log(&out, "controller", "exit code 1", &log, 0..1);
    // Stopped by the launcher on the controller's exit, not by a peer's watchdog: no node reports
    // having waited without progress, and the failure is the injected one.
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("no progress for"), "{}", text(&out));
    assert!(
        err.contains("injected fault FailAtStart"),
        "the controller names its fault: {}",
        text(&out)
    );
    assert_clean(&guard.run);
}

#[test]
fn node_exiting_mid_run_stops_the_group() {
    // The actuator exits before stepping frame 2000: every earlier frame is complete and logged.
    fails_cleanly(
        "fault-exit",
        "[[fault]]\nnode = \"actuator\"\nkind = \"exit\"\nat_s = 2.0",
        "actuator",
        "exit code 1",
        2000..2001,
    );
}

#[test]
fn a_node_exiting_inside_a_batch_of_ticks_is_named_and_every_frame_before_is_logged() {
    // Ticks 1992..1999 and 2000..2007 go out in batches of 8: the actuator exits before stepping
    // frame 2000, the frames after it in its batch are never stepped, and 0..1999 are complete.
    // The fault is given at its frame.
    let (path, dir) = scenario(
        "fault-batch",
        "[[fault]]\nnode = \"actuator\"\nkind = \"exit\"\nat_frame = 2000",
    );
    let text = std::fs::read_to_string(&path).expect("scenario");
    assert!(text.contains("watchdog_ms = 5000\n"));
    std::fs::write(
        &path,
        text.replace(
            "watchdog_ms = 5000\n",
            "watchdog_ms = 5000\ntick_batch = 8\n",
        ),
    )
    .expect("write");
    let guard = RunGuard::new("fbatch");
    let log = dir.join("run.alog");
    let out = run(&path, &guard.run, &log, &[]);
    failed_with_readable_log(&out, "actuator", "exit code 1", &log, 2000..2001);
    assert_clean(&guard.run);
}

#[test]
fn node_aborting_mid_run_stops_the_group() {
    fails_cleanly(
        "fault-abort",
        "[[fault]]\nnode = \"plant\"\nkind = \"abort\"\nat_s = 1.0",
        "plant",
        "killed by signal 6",
        1000..1001,
    );
}

#[test]
fn the_scheduler_failing_at_start_up_or_mid_run_stops_the_group_with_the_cause_named() {
    // A `[[fault]]` of the scheduler was once accepted and silently ignored.
    let out = fails_cleanly(
        "fault-sched-start",
        "[[fault]]\nnode = \"scheduler\"\nkind = \"fail_at_start\"",
        "scheduler",
        "exit code 1",
        0..1,
    );
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("injected fault FailAtStart"),
        "{}",
        text(&out)
    );
    // The scheduler exits before issuing tick 1500 (given at its frame): every earlier frame is
    // complete, and the logger, stopped by SIGTERM, writes all of them.
    fails_cleanly(
        "fault-sched-exit",
        "[[fault]]\nnode = \"scheduler\"\nkind = \"exit\"\nat_frame = 1500",
        "scheduler",
        "exit code 1",
        1500..1501,
    );
}

#[test]
fn node_killed_from_outside_stops_the_group() {
    // Long enough that the run is still going when the signal lands.
    let (path, dir) = scenario_of("fault-kill", "", 60.0);
    let guard = RunGuard::new("fkill");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 100_000);
    assert!(
        pid_of(&guard.run, "controller").is_some(),
        "the controller runs"
    );
    let inject = aeroloop()
        .args(["inject", guard.run.as_str(), "controller", "kill"])
        .output()
        .expect("aeroloop inject runs");
    assert!(inject.status.success(), "{}", text(&inject));
    assert!(text(&inject).contains("injected kill into controller of run"));
    let out = child.wait_with_output().expect("launcher exits");
    failed_with_readable_log(&out, "controller", "killed by signal 9", &log, 1..60_000);
    assert_clean(&guard.run);
}

#[test]
fn interrupted_launcher_stops_and_cleans_the_group() {
    let (path, dir) = scenario_of("fault-int", "", 60.0);
    let guard = RunGuard::new("fint");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 100_000);
    // SAFETY: SIGINT to our own child, the launcher — what a Ctrl-C does.
    assert_eq!(
        unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) },
        0
    );
    let out = child.wait_with_output().expect("launcher exits");
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("interrupted"),
        "{}",
        text(&out)
    );
    let s = Summary::from_path(&log).expect("log readable after an interrupt");
    assert!(s.ticks > 0 && s.ticks < 60_001);
    assert_eq!(
        last_record_verdict(&log),
        (-1.0, "group stopped: interrupted".to_string())
    );
    assert_clean(&guard.run);
}

#[test]
fn a_controller_withholding_non_finite_commands_does_not_stall_the_group() {
    // Γ = 1e300 overflows the weights within a step: every later command is non-finite and
    // withheld. The actuator must hold the last valid command and the run go on to the end.
    let base = deploy_with_duration("scalar-ocm.toml", 10.0);
    assert!(base.contains("gamma = 1000.0"));
    let text = base.replace("gamma = 1000.0", "gamma = 1e300");
    let dir = scratch("fault-non-finite");
    // A stall would end in a watchdog failure (exit 1); `run_ok` asserts a clean exit, and every
    // tick is in the log.
    let log = run_ok(&dir, "non-finite", &text, &[]);
    let s = Summary::from_path(&log).expect("log");
    assert_eq!(s.ticks, 10_001);
    let withheld = s
        .events
        .iter()
        .find(|e| e.name == "output_non_finite")
        .map_or(0, |e| e.count);
    assert!(
        withheld > 900,
        "nearly every controller step withheld its command: {withheld}"
    );
    let mut reader = aeroloop_runtime::log::LogReader::open(&log).expect("log");
    let mut surfaces = Vec::new();
    for e in reader.records() {
        if let aeroloop_schemas::record::Record::SurfacePositions(p) = e.expect("record").record {
            surfaces.push(p.u[0]);
        }
    }
    assert!(
        surfaces.iter().all(|u| u.is_finite()),
        "no non-finite value reaches an actuator"
    );
    let ip = run_ok(&dir, "non-finite-in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&log) == record_bytes(&ip),
        "placeholders keep the two modes identical"
    );
}

#[test]
fn a_killed_launcher_leaves_no_child_and_aeroloop_clean_removes_what_it_left() {
    let (path, dir) = scenario_of("fault-launcher-kill", "", 60.0);
    let guard = RunGuard::new("fkill9");
    let log = dir.join("run.alog");
    let mut child = spawn_ticking(&path, &guard.run, &log, 200_000);
    assert!(!processes_of(&guard.run).is_empty(), "the group is running");
    // SIGKILL cannot be caught: the launcher cleans nothing; its children die with it.
    child.kill().expect("SIGKILL the launcher");
    let _ = child.wait();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while !processes_of(&guard.run).is_empty() {
        assert!(
            std::time::Instant::now() < deadline,
            "children outlived the launcher: {:?}",
            processes_of(&guard.run)
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let left = aeroloop_runtime::transport::leftovers(&guard.run);
    assert!(
        !left.is_empty(),
        "a killed launcher leaves its shared memory"
    );
    // The sweep waits until nothing of a run changed for a few seconds (a starting run has files
    // before processes), so a run killed this instant is kept, and named.
    let out = aeroloop().arg("clean").output().expect("clean");
    assert!(out.status.success(), "{}", text(&out));
    let said = String::from_utf8_lossy(&out.stdout);
    let line = said
        .lines()
        .find(|l| l.contains(guard.run.as_str()))
        .unwrap_or_else(|| panic!("the run is named: {said}"));
    if line.starts_with("kept") {
        assert!(line.contains("changed"), "{line}");
        std::thread::sleep(std::time::Duration::from_secs(6));
        let dry = aeroloop()
            .args(["clean", "--dry-run"])
            .output()
            .expect("clean --dry-run");
        let said = String::from_utf8_lossy(&dry.stdout);
        assert!(
            said.lines()
                .any(|l| l.starts_with("would remove run") && l.contains(guard.run.as_str())),
            "{said}"
        );
        assert!(
            !aeroloop_runtime::transport::leftovers(&guard.run).is_empty(),
            "a dry run removes nothing"
        );
        let out = aeroloop().arg("clean").output().expect("clean");
        assert!(out.status.success(), "{}", text(&out));
        let said = String::from_utf8_lossy(&out.stdout);
        assert!(
            said.lines()
                .any(|l| l.starts_with("removed run") && l.contains(guard.run.as_str())),
            "{said}"
        );
    }
    assert_clean(&guard.run);
    // The log holds what was written before the kill.
    assert!(Summary::from_path(&log).is_ok_and(|s| s.ticks > 0));
}

#[test]
fn a_node_refuses_a_scenario_that_changed_since_the_run_started() {
    let (path, dir) = scenario_of("fault-scenario-changed", "", 60.0);
    let started_with = std::fs::read_to_string(&path).expect("scenario");
    let guard = RunGuard::new("fcrc");
    // The launcher hands every node the fingerprint of the text it started with.
    let log = dir.join("run.alog");
    let mut child = spawn_ticking(&path, &guard.run, &log, 50_000);
    let plant = pid_of(&guard.run, "plant").expect("the plant runs");
    let cmdline = std::fs::read(format!("/proc/{plant}/cmdline")).expect("cmdline");
    let args: Vec<String> = cmdline
        .split(|b| *b == 0)
        .map(|a| String::from_utf8_lossy(a).into_owned())
        .collect();
    let at = args
        .iter()
        .position(|a| a == "--scenario-crc")
        .expect("the node is given the fingerprint");
    assert_eq!(args[at + 1], aeroloop::run::scenario_crc(&started_with));
    child.kill().expect("stop the launcher");
    let _ = child.wait();
    drop(guard);

    // A node whose file no longer matches refuses to join, naming the file, before it touches
    // any shared memory.
    let stale = RunGuard::new("fcrc2");
    let out = aeroloop()
        .args([
            "node",
            "plant",
            "--run-id",
            stale.run.as_str(),
            "--scenario",
        ])
        .arg(&path)
        .args(["--scenario-crc", "00000000-1"])
        .output()
        .expect("aeroloop node");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("the scenario changed since the run started")
            && err.contains(&path.display().to_string()),
        "{err}"
    );
    assert_clean(&stale.run);
}
