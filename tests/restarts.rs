//! Restarts (`[nodes.<role>] on_failure = "restart"`, real time): a killed node is started again
//! by the launcher and rejoins the running group at the current frame, cold; a controller with
//! `backup_law` then flies the fixed baseline; a node that keeps failing spends its budget and the
//! group stops with it named; kill/restart cycles leak nothing.
mod common;

use aeroloop_runtime::log::{LogReader, Summary};
use aeroloop_schemas::record::Record;
use aeroloop_schemas::{event_code, NodeRole, Topic};
use common::*;
use std::path::Path;
use std::time::{Duration, Instant};

/// The events of `code` from `source`: (frame, value).
fn events(log: &Path, source: NodeRole, code: u32) -> Vec<(u64, f64)> {
    events_of(log, source, code)
        .into_iter()
        .map(|(k, v, _)| (k, v))
        .collect()
}

/// The last frame due at or before `ns` (CLOCK_MONOTONIC).
fn frame_at(due: &[(u64, u64)], ns: u64) -> u64 {
    due.iter()
        .take_while(|(_, d)| *d <= ns)
        .last()
        .map(|(k, _)| *k)
        .expect("a tick before")
}

/// `aeroloop inject RUN NODE kill`; returns when the signal was sent (CLOCK_MONOTONIC ns).
fn kill(run: &aeroloop_runtime::transport::RunId, node: &str) -> u64 {
    number_after(&inject_ok(run, node, "kill"), "at monotonic")
}

/// Waits until `role` of `run` is a live process other than `old`; returns its pid.
fn successor(run: &aeroloop_runtime::transport::RunId, role: &str, old: u32) -> u32 {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(pid) = pid_of(run, role).filter(|p| *p != old) {
            return pid;
        }
        assert!(Instant::now() < deadline, "{role} was never restarted");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// scalar-ocm in real time for `seconds` with the actuator's command timeout (50 ms) and
/// `roles` restarted on failure (backoff 50 ms, `max` within `window_s`); the controller also watched
/// by liveness (warned at 5 of its frames, declared failed at 20) and, with `backup`, flying its
/// backup law once restarted.
fn restarting(seconds: f64, roles: &[&str], max: u32, window_s: f64, backup: bool) -> String {
    let mut text = deploy_with_duration("scalar-ocm.toml", seconds)
        .replace("seed = 1\n", "seed = 1\nmode = \"realtime\"\n")
        .replace(
            "u0 = 0.0\n",
            "u0 = 0.0\ncommand_timeout = { timeout_s = 0.05, safe_command = [0.25] }\n",
        );
    let policy = format!(
        "on_failure = \"restart\"\nrestart_max = {max}\nrestart_window_s = {window_s:?}\nrestart_backoff_ms = 50\n"
    );
    for role in roles {
        let header = format!("[nodes.{role}]\n");
        let mut section = format!("{header}{policy}");
        if *role == "controller" {
            section.push_str("liveness_warn_frames = 5\nliveness_fatal_frames = 20\n");
            if backup {
                section.push_str("backup_law = true\n");
            }
        }
        text = if text.contains(&header) {
            text.replace(&header, &section)
        } else {
            format!("{text}\n{section}")
        };
    }
    assert!(text.matches("on_failure = \"restart\"").count() == roles.len());
    text
}

#[test]
fn a_killed_controller_is_restarted_on_its_backup_law_after_the_actuator_held_and_went_safe() {
    let dir = scratch("restart-controller");
    let path = write(
        &dir,
        "scenario.toml",
        &restarting(4.0, &["controller"], 3, 10.0, true),
    );
    let guard = RunGuard::new("rstc");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let old = pid_of(&guard.run, "controller").expect("the controller runs");
    let killed_ns = kill(&guard.run, "controller");
    let new = successor(&guard.run, "controller", old);
    let spawned_ms = (aeroloop_runtime::process::clock::monotonic_ns() - killed_ns) as f64 * 1e-6;
    let out = child.wait_with_output().expect("launcher exits");
    let said = text(&out);
    assert!(out.status.success(), "the group flies on: {said}");
    assert!(
        said.contains("aeroloop: node controller failed (killed by signal 9): restarting it in 50 ms (1 of 3 within 10 s)")
            && said.contains("restart 1: the process before ended (killed by signal 9)")
            && said.contains(&format!("controller  {new}")),
        "{said}"
    );
    assert_clean(&guard.run);

    let due = due_times(&log);
    let killed = frame_at(&due, killed_ns);
    let held = events(&log, NodeRole::Actuator, event_code::INPUT_HELD);
    let safe = events(&log, NodeRole::Actuator, event_code::SAFE_STATE);
    let restored = events(&log, NodeRole::Actuator, event_code::COMMAND_RESTORED);
    let restarted = events(&log, NodeRole::Controller, event_code::NODE_RESTARTED);
    let backup = events(&log, NodeRole::Controller, event_code::BACKUP_LAW);
    let declared = events(&log, NodeRole::Scheduler, event_code::NODE_DECLARED_FAILED);
    assert_eq!(restarted.len(), 1, "{restarted:?}");
    assert_eq!(restarted[0].1, 1.0, "the first restart");
    assert_eq!(backup.len(), 1, "{backup:?}");
    assert_eq!(backup[0].0, restarted[0].0, "said at the same first step");
    let hold = held
        .iter()
        .find(|(k, topic)| *k > killed && *topic == f64::from(Topic::ActuatorCommand as u16))
        .expect("the actuator held the command")
        .0;
    let (safe_frame, age) = *safe.first().expect("the actuator went safe");
    let restored_frame = restored.first().expect("a fresh command").0;
    let rejoined = restarted[0].0;
    // In order: the kill, the hold (the next command frame the controller missed), the safe
    // state (the newest command past 50 ms old), the restarted controller's first step, its
    // first command restoring the actuator.
    assert!(
        killed < hold && hold < safe_frame && safe_frame <= restored_frame,
        "killed {killed}, held {hold}, safe {safe_frame}, restored {restored_frame}"
    );
    assert!(age > 0.05, "went safe with a command {age} s old");
    assert!(rejoined > killed && rejoined <= restored_frame);
    // Restarted before the liveness threshold (20 frames of 10 ms) ran out, it was never
    // declared failed: the scheduler saw the new incarnation rejoin.
    assert!(
        declared.is_empty() || declared[0].0 < rejoined,
        "{declared:?}"
    );

    // The backup law: adaptation on with weights before the kill, off with Θ = 0 after.
    let tel = telemetry(&log);
    let before: Vec<_> = tel.iter().filter(|(k, ..)| *k < killed).collect();
    let after: Vec<_> = tel.iter().filter(|(k, ..)| *k >= rejoined).collect();
    assert!(!before.is_empty() && !after.is_empty());
    assert!(before.iter().all(|(_, _, on)| *on));
    assert!(before.last().is_some_and(|(_, theta, _)| *theta > 0.0));
    assert!(
        after.iter().all(|(_, theta, on)| !*on && *theta == 0.0),
        "{:?}",
        &after[..after.len().min(5)]
    );
    assert!(positions(&log).iter().all(|(_, u)| u.is_finite()));

    // The log accounts for it: the restart and the backup law among the faults and responses,
    // the command stream's break explained.
    let s = Summary::from_path(&log).expect("summary");
    let names: Vec<&str> = s.faults.iter().map(|f| f.name.as_str()).collect();
    for name in [
        "safe_state",
        "node_restarted",
        "backup_law",
        "command_restored",
    ] {
        assert!(names.contains(&name), "{name} in {names:?}");
    }
    let commands = s
        .streams
        .iter()
        .find(|st| st.topic == "actuator_command" && st.source == "controller")
        .expect("the command stream");
    assert!(
        commands
            .first_gaps
            .iter()
            .all(|g| g.cause.contains("the producer was restarted")),
        "{:?}",
        commands.first_gaps
    );
    eprintln!(
        "SIGKILL of the controller at frame {killed}: actuator holds at {hold} (+{}), safe state \
         at {safe_frame} (+{}), restarted controller's first step at {rejoined} (+{}), backup law \
         commanding at {restored_frame} (+{}); successor spawned {spawned_ms:.0} ms after the kill",
        hold - killed,
        safe_frame - killed,
        rejoined - killed,
        restored_frame - killed
    );
}

#[test]
fn a_node_that_fails_again_at_once_spends_its_budget_and_the_group_stops_with_it_named() {
    // The controller exits at 1 s; each successor exits at its first step (the fault is due):
    // two restarts, then the third failure stops the group.
    let dir = scratch("restart-budget");
    let scenario = format!(
        "{}\n[[fault]]\nnode = \"controller\"\nkind = \"exit\"\nat_s = 1.0\n",
        restarting(3.0, &["controller"], 2, 10.0, false)
    );
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::new("rstb");
    let log = dir.join("run.alog");
    let out = run(&path, &guard.run, &log, &[]);
    let said = text(&out);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(
        said.contains("restarting it in 50 ms (1 of 2 within 10 s)")
            && said.contains("restarting it in 100 ms (2 of 2 within 10 s)")
            && said.contains("aeroloop: node controller failed (exit code 1) again: restarted 2 times within 10 s, its restart_max — not again")
            && said.contains("restart 2: the process before ended (exit code 1)")
            && !said.contains("restart 3:"),
        "{said}"
    );
    assert!(said.contains("node controller failed"), "{said}");
    assert_clean(&guard.run);
    // What was flown before is in the log.
    let s = Summary::from_path(&log).expect("summary");
    assert!(s.ticks > 900, "{} ticks logged", s.ticks);
}

#[test]
fn the_estimator_and_the_actuator_restart_too_and_the_loop_flies_on() {
    let dir = scratch("restart-kinds");
    let path = write(
        &dir,
        "scenario.toml",
        &restarting(
            5.0,
            &["estimator", "controller", "actuator"],
            3,
            10.0,
            false,
        ),
    );
    let guard = RunGuard::new("rstk");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let mut kills = Vec::new();
    for role in ["estimator", "actuator", "controller"] {
        let old = pid_of(&guard.run, role).expect("running");
        let at = kill(&guard.run, role);
        successor(&guard.run, role, old);
        kills.push((role, at));
        std::thread::sleep(Duration::from_millis(400));
    }
    let out = child.wait_with_output().expect("launcher exits");
    let said = text(&out);
    assert!(out.status.success(), "{said}");
    assert_clean(&guard.run);
    let due = due_times(&log);
    for (role, at) in kills {
        let r = NodeRole::from_name(role).expect("a role");
        let restarted = events(&log, r, event_code::NODE_RESTARTED);
        assert_eq!(restarted.len(), 1, "{role}: {restarted:?}");
        let killed = frame_at(&due, at);
        assert!(restarted[0].0 > killed);
        eprintln!(
            "{role}: killed at frame {killed}, first step of its successor at {} ({} ms at 1 kHz)",
            restarted[0].0,
            restarted[0].0 - killed
        );
    }
    assert!(positions(&log).iter().all(|(_, u)| u.is_finite()));
}

/// The run's resources on this machine: `/dev/shm` files, iceoryx2 node entries and services.
fn resources(run: &aeroloop_runtime::transport::RunId) -> (usize, usize, usize) {
    let prefix = run.file_prefix();
    let shm = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                .count()
        })
        .unwrap_or(0);
    let entries = |dir: &str| {
        std::fs::read_dir(run.root_dir().join(dir))
            .map(|d| d.count())
            .unwrap_or(0)
    };
    (shm, entries("nodes"), entries("services"))
}

fn open_fds(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| d.count())
        .unwrap_or(0)
}

#[test]
fn fifty_kill_restart_cycles_leak_no_process_descriptor_or_shared_memory() {
    let cycles = 50;
    let dir = scratch("restart-cycles");
    // Restarts counted over 0.1 s: each one is the first of its window (50 ms backoff).
    let path = write(
        &dir,
        "scenario.toml",
        &restarting(60.0, &["controller"], 1000, 0.1, true),
    );
    let guard = RunGuard::new("rstl");
    let log = dir.join("run.alog");
    let mut child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let count = || {
        let procs = processes_of(&guard.run).len();
        let scheduler = pid_of(&guard.run, "scheduler").expect("scheduler");
        let actuator = pid_of(&guard.run, "actuator").expect("actuator");
        let controller = pid_of(&guard.run, "controller").expect("controller");
        let (shm, nodes, services) = resources(&guard.run);
        (
            procs,
            open_fds(scheduler),
            open_fds(actuator),
            open_fds(controller),
            shm,
            nodes,
            services,
        )
    };
    let settle = || std::thread::sleep(Duration::from_millis(1500));
    // Before: after one cycle, so both sides count a restarted controller's connections.
    let mut pid = pid_of(&guard.run, "controller").expect("running");
    kill(&guard.run, "controller");
    pid = successor(&guard.run, "controller", pid);
    settle();
    let before = count();
    let started = Instant::now();
    for _ in 0..cycles {
        kill(&guard.run, "controller");
        pid = successor(&guard.run, "controller", pid);
        // Its first step (the doorbell and ports made) before the next kill.
        std::thread::sleep(Duration::from_millis(120));
    }
    let per_minute = f64::from(cycles) / started.elapsed().as_secs_f64() * 60.0;
    settle();
    let after = count();
    // SAFETY: SIGTERM to our own launcher child: it stops the group cleanly.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let _ = child.wait();
    assert_eq!(
        before, after,
        "(processes, scheduler fds, actuator fds, controller fds, /dev/shm files, iceoryx2 nodes, services)"
    );
    assert_eq!(before.0, 7, "the launcher and its six nodes");
    assert_clean(&guard.run);
    let restarted = events(&log, NodeRole::Controller, event_code::NODE_RESTARTED);
    assert!(
        restarted.len() > cycles as usize,
        "every successor stepped: {}",
        restarted.len()
    );
    eprintln!(
        "{} kill/restart cycles of the controller at {per_minute:.0} per minute: before {before:?}, after {after:?}",
        cycles + 1
    );
}

#[test]
fn a_hung_scheduler_is_declared_failed_by_the_launcher_and_blamed_not_a_node() {
    // The scheduler SIGSTOPped for good: the launcher, which sees every tick, declares it failed
    // at 50 frames without one (50 ms at 1 kHz) and stops the group — long before the nodes'
    // watchdogs (5 s) would blame whichever of them gave up first.
    let dir = scratch("scheduler-hung");
    let scenario = deploy_with_duration("scalar-ocm.toml", 6.0)
        .replace("seed = 1\n", "seed = 1\nmode = \"realtime\"\n")
        .replace(
            "[nodes.estimator]\n",
            "[nodes.scheduler]\nliveness_warn_frames = 10\nliveness_fatal_frames = 50\n\n[nodes.estimator]\n",
        );
    assert!(scenario.contains("[nodes.scheduler]"));
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::new("schh");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 300_000);
    let out = aeroloop()
        .args(["inject", guard.run.as_str(), "scheduler", "stop"])
        .output()
        .expect("aeroloop inject runs");
    assert!(out.status.success(), "{}", text(&out));
    let stopped = Instant::now();
    let out = child.wait_with_output().expect("launcher exits");
    let down = stopped.elapsed();
    let said = text(&out);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(
        said.contains("aeroloop: the scheduler issued no tick for")
            && said.contains("(liveness_fatal_frames = 50): declared failed and stopped")
            && said.contains("node scheduler failed (killed by signal 9)"),
        "{said}"
    );
    assert!(
        !said.contains("no progress for"),
        "no node's watchdog fired: {said}"
    );
    assert_clean(&guard.run);
    // The log up to the stall is whole: every frame ticked before it is there, the tail clean.
    let s = Summary::from_path(&log).expect("summary");
    assert!(s.ticks > 200, "{} ticks", s.ticks);
    assert!(s.damaged.is_empty(), "{:?}", s.damaged);
    eprintln!(
        "hung scheduler: the group was down {:.0} ms after SIGSTOP",
        down.as_secs_f64() * 1e3
    );
}

#[test]
fn a_lost_logger_is_restarted_in_real_time_and_writes_a_new_segment_of_the_same_log() {
    let dir = scratch("restart-logger");
    let log = dir.join("run.alog");
    let scenario = restarting(4.0, &["logger"], 3, 10.0, false);
    let path = write(&dir, "scenario.toml", &scenario);
    // A segment left beside the log by an earlier run is removed before this one starts.
    let stale = aeroloop_runtime::log::segment_path(&log, 1);
    std::fs::write(&stale, b"an earlier run's segment").expect("write");
    let guard = RunGuard::new("rstg");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    assert!(
        std::fs::metadata(&stale).map_or(true, |m| m.len() > 100),
        "the stale segment was removed at start"
    );
    let old = pid_of(&guard.run, "logger").expect("the logger runs");
    let killed_ns = kill(&guard.run, "logger");
    successor(&guard.run, "logger", old);
    let out = child.wait_with_output().expect("launcher exits");
    let said = text(&out);
    // The loop flew on: the run completes, the end frame is in the log.
    assert!(out.status.success(), "{said}");
    assert!(said.contains("aeroloop: node logger failed (killed by signal 9): restarting it"));
    assert_clean(&guard.run);
    assert!(stale.exists(), "the restarted logger's segment");

    let s = Summary::from_path(&log).expect("the log and its segment read as one run");
    assert_eq!(s.segments.len(), 2, "{:?}", s.segments);
    let (first, second) = (&s.segments[0], &s.segments[1]);
    let (end0, start1) = (
        first.last_frame.expect("ticks in the first"),
        second.first_frame.expect("ticks in the second"),
    );
    assert_eq!(first.first_frame, Some(0));
    assert_eq!(second.last_frame, Some(4000), "the end frame is logged");
    assert!(end0 < start1, "{end0} then {start1}");
    let ticks = s
        .streams
        .iter()
        .find(|st| st.topic == "tick")
        .expect("ticks");
    // The break between the segments, where the first gaps list it (a loaded machine may fill
    // the list with real-time skips before it), is put down to the restart.
    if let Some(g) = ticks.first_gaps.iter().find(|g| g.after == Some(end0)) {
        assert_eq!(g.next, start1);
        assert!(g.cause.contains("between log segments"), "{g:?}");
    }
    // The tick records on either side of the break come from the two files.
    let mut reader = LogReader::open(&log).expect("log");
    let segment_of = |frame: u64, reader: &mut LogReader| {
        reader
            .records()
            .map(|e| e.expect("record"))
            .find(|e| matches!(e.record, Record::Tick(t) if t.header.frame == frame))
            .map(|e| e.segment)
    };
    assert_eq!(segment_of(end0, &mut reader), Some(0));
    assert_eq!(segment_of(start1, &mut reader), Some(1));
    // Every tick missing from the log is accounted for: the break, or skipped in real time.
    assert!(
        ticks
            .first_gaps
            .iter()
            .all(|g| g.cause.contains("between log segments")
                || g.cause.contains("skipped to catch up")),
        "{:?}",
        ticks.first_gaps
    );
    let restarted = events(&log, NodeRole::Logger, event_code::NODE_RESTARTED);
    assert_eq!(restarted.len(), 1);
    assert_eq!(restarted[0].0, start1, "said in the segment's first frame");
    // The records of both segments come out of one reader, in frame order.
    let frames: Vec<u64> = due_times(&log).iter().map(|(k, _)| *k).collect();
    assert!(frames.windows(2).all(|w| w[0] < w[1]));
    assert!(frames.contains(&end0) && frames.contains(&start1));
    let due = due_times(&log);
    let killed = due
        .iter()
        .take_while(|(_, d)| *d <= killed_ns)
        .last()
        .map_or(0, |(k, _)| *k);
    eprintln!(
        "logger SIGKILLed near frame {killed}: first segment ends at frame {end0}, the restarted \
         logger's segment starts at {start1} ({} frames not logged)",
        start1 - end0 - 1
    );
}
