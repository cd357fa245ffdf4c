//! Restarts (`[nodes.<role>] on_failure = "restart"`, real time): a killed node is started again
//! by the launcher and rejoins the running group at the current frame — a controller warm, from
//! the weights it published last, the others cold; a controller with `backup_law` then flies
//! the fixed baseline; a node that keeps failing spends its budget and the
//! group stops with it named; kill/restart cycles leak nothing.
mod common;

use aeroloop_runtime::log::{LogReader, Summary};
use aeroloop_schemas::record::Record;
use aeroloop_schemas::{event_code, NodeRole};
use common::restarts::*;
use common::*;
use std::time::Instant;

#[test]
fn a_killed_controller_is_restarted_on_its_backup_law_after_the_actuator_held_and_went_safe() {
    let dir = scratch("restart-controller");
    let ControllerKill {
        killed,
        hold,
        safe: (safe_frame, age),
        rejoined,
        restored: restored_frame,
        backup,
        restarted,
        declared,
        gone,
        spawned_ms,
        said,
        successor: new,
        log,
    } = kill_the_controller_once(&dir, "rstc");
    // The scheduler learnt of the death from iceoryx2 (its doorbell's notifier-dead event, once
    // the launcher removed the dead node's ports) before the successor stepped: the first
    // incarnation, once.
    assert_eq!(gone.len(), 1, "{gone:?}");
    assert!(
        gone[0].1 == 0.0 && killed <= gone[0].0 && gone[0].0 < rejoined,
        "killed {killed}, gone {gone:?}, rejoined {rejoined}"
    );
    eprintln!(
        "controller SIGKILL at frame {killed}: node_gone at +{}, the successor's first step at +{}",
        gone[0].0 - killed,
        rejoined - killed
    );
    assert!(
        said.contains("aeroloop: node controller failed (killed by signal 9): restarting it in 50 ms (1 of 3 within 10 s)")
            && said.contains("restart 1: the process before ended (killed by signal 9)")
            && said.contains(&format!("controller  {new}")),
        "{said}"
    );
    assert_eq!(restarted.len(), 1, "{restarted:?}");
    assert_eq!(restarted[0].1, 1.0, "the first restart");
    assert_eq!(backup.len(), 1, "{backup:?}");
    assert_eq!(backup[0].0, rejoined, "said at the same first step");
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

    // The log accounts for it: the restart and the backup law among the faults and responses
    // counted (the summary's list of them keeps the first and the newest only: a loaded machine's
    // held inputs can crowd the middle out), the command stream's break explained.
    let s = Summary::from_path(&log).expect("summary");
    let names: Vec<&str> = s.events.iter().map(|e| e.name.as_str()).collect();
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
fn a_killed_controller_is_warm_started_from_the_weights_its_predecessor_published_last() {
    // Without a backup law the restarted controller adapts on: from the weights the launcher
    // kept of its predecessor (the state it published after its last step), not from Θ = 0.
    let dir = scratch("restart-warm");
    let OneKill {
        log, killed, said, ..
    } = kill_once(
        &dir,
        "rstw",
        &restarting(4.0, &["controller"], 3, 10.0, false),
        "controller",
    );
    let restarted = events_of(&log, NodeRole::Controller, event_code::NODE_RESTARTED);
    assert_eq!(restarted.len(), 1, "{restarted:?}");
    let (rejoined, _, what) = &restarted[0];
    let from: u64 = what
        .strip_prefix("restarted: warm from frame ")
        .and_then(|t| t.strip_suffix(", rejoined"))
        .and_then(|f| f.parse().ok())
        .unwrap_or_else(|| panic!("not a warm start: {what:?}"));
    assert!(
        said.contains(&format!(
            "aeroloop controller: restarted (1), rejoining warm from the state of frame {from}"
        )),
        "{said}"
    );
    // The state is of the predecessor's last step, or the one before if the kill fell between
    // its telemetry and its state.
    let tel = telemetry(&log);
    let before: Vec<_> = tel.iter().filter(|(k, ..)| *k <= killed).collect();
    let last: Vec<u64> = before.iter().rev().take(2).map(|(k, ..)| *k).collect();
    assert!(
        last.contains(&from),
        "state of frame {from}, last steps {last:?}, killed {killed}"
    );
    // The successor's first command carries the weights it took up: its ‖Θ‖ (before its own
    // first update) is the predecessor's after the step of `from`, i.e. within one update of
    // the ‖Θ‖ its telemetry said at `from` — far from the Θ = 0 of a cold start.
    let at_from = before
        .iter()
        .find(|(k, ..)| *k == from)
        .expect("telemetry of that frame")
        .1;
    let one_update = before
        .windows(2)
        .rev()
        .take(200)
        .map(|w| (w[1].1 - w[0].1).abs())
        .fold(0.0_f64, f64::max);
    let first = tel
        .iter()
        .find(|(k, ..)| *k >= *rejoined)
        .expect("the successor's telemetry");
    assert!(first.2, "adaptation on after a warm start");
    assert!(
        (first.1 - at_from).abs() <= 2.0 * one_update + 1e-12,
        "successor's first ‖Θ‖ {} vs the predecessor's {at_from} at frame {from} (one update ≤ {one_update})",
        first.1
    );
    assert!(
        at_from > 10.0 * one_update && at_from > 1e-3,
        "the weights ({at_from}) must stand out from one update ({one_update}) for this to tell warm from cold"
    );
    assert!(positions(&log).iter().all(|(_, u)| u.is_finite()));
    eprintln!(
        "controller killed at frame {killed}, warm from the state of frame {from}, first step at {rejoined}: ‖Θ‖ {at_from:.5} → {:.5} (one update ≤ {one_update:.2e})",
        first.1
    );
}

#[test]
fn a_standby_controller_takes_over_warm_at_once_and_another_is_parked_behind_it() {
    // `standby = true`: the controller's successor is started with the group, its scenario
    // loaded and its core built, and parked before it opens any port (named `al-standby`, which
    // the lookups by role skip). Killed, the controller is replaced by it — woken, not spawned,
    // no backoff — warm from the state its predecessor published last; the launcher parks the
    // next one behind it.
    let dir = scratch("restart-standby");
    let StandbyKill {
        killed,
        rejoined,
        what,
        parked,
        new,
        old,
        behind,
        said,
        log,
    } = kill_with_a_standby(&dir, "rsts");
    assert_ne!(old, parked, "the standby is not the node while parked");
    assert_eq!(new, parked, "the parked standby took over");
    assert!(behind != old && behind != new);
    assert!(
        said.contains(&format!("aeroloop: node controller's standby took over (pid {parked})"))
            && said.contains("restart 1: the process before ended (killed by signal 9), its successor (its standby) woken")
            && said.contains("aeroloop controller: standby woken, taking over"),
        "{said}"
    );
    assert!(
        what.starts_with("restarted: warm from frame ") && rejoined > killed,
        "{what} at {rejoined}, killed at {killed}"
    );
    let gone = events_of(&log, NodeRole::Scheduler, event_code::NODE_GONE);
    assert!(
        gone.len() == 1 && gone[0].0 >= killed && gone[0].0 <= rejoined,
        "node_gone despite the parked standby: {gone:?}"
    );
    assert!(positions(&log).iter().all(|(_, u)| u.is_finite()));
    eprintln!(
        "controller killed at frame {killed}: its standby's first step at {rejoined} (+{} frames at 1 kHz), {what}",
        rejoined - killed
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
    let guard = RunGuard::realtime("rstb");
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
    // What was flown before is in the log, and the log says why it ends.
    let s = Summary::from_path(&log).expect("summary");
    assert!(s.ticks > 900, "{} ticks logged", s.ticks);
    assert_eq!(
        last_record_verdict(&log),
        (
            NodeRole::Controller as u16 as f64,
            "group stopped: controller failed (exit code 1)".to_string()
        )
    );
    assert!(
        s.faults.last().is_some_and(|f| f.name == "group_stopped"),
        "{:?}",
        s.faults.last()
    );
}

#[test]
fn the_estimator_and_the_actuator_restart_too_and_the_loop_flies_on() {
    let dir = scratch("restart-kinds");
    let kills = kill_each_once(&dir, "rstk", &["estimator", "actuator", "controller"]);
    for (role, killed, restarted) in kills {
        assert_eq!(restarted.len(), 1, "{role}: {restarted:?}");
        assert!(restarted[0] > killed);
        eprintln!(
            "{role}: killed at frame {killed}, first step of its successor at {} ({} ms at 1 kHz)",
            restarted[0],
            restarted[0] - killed
        );
    }
}

/// Samples by frame and sample time (ns), as logged.
type Stamps = Vec<(u64, i64)>;

/// The sample times of the estimator's estimates and of the controller's commands.
fn sample_times(log: &std::path::Path) -> (Stamps, Stamps) {
    let mut reader = LogReader::open(log).expect("log");
    let (mut estimates, mut commands) = (Vec::new(), Vec::new());
    for e in reader.records() {
        match e.expect("record").record {
            Record::Estimate(s) if s.header.source == NodeRole::Estimator as u16 => {
                estimates.push((s.header.frame, s.header.sample_time_ns));
            }
            Record::ActuatorCommand(c) if c.header.source == NodeRole::Controller as u16 => {
                commands.push((c.header.frame, c.header.sample_time_ns));
            }
            _ => {}
        }
    }
    (estimates, commands)
}

#[test]
fn a_lost_estimator_is_stood_in_for_by_the_raw_measurements_until_its_successor_estimates() {
    // Real time: the estimator SIGKILLed and restarted (50 ms backoff); the controller, with an
    // input timeout of 15 ms and `on_estimate_lost = "raw_measurements"`, flies on the plant's
    // sensors from its first step with the estimate too old, and on the estimate again once the
    // successor publishes one.
    let dir = scratch("restart-raw");
    let scenario = restarting(4.0, &["estimator"], 3, 10.0, false).replace(
        "[nodes.controller]\n",
        "[nodes.controller]\ninput_timeout_s = 0.015\non_estimate_lost = \"raw_measurements\"\n",
    );
    assert!(scenario.contains("on_estimate_lost"));
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::realtime("rstr");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let old = pid_of(&guard.run, "estimator").expect("the estimator runs");
    let killed_ns = kill(&guard.run, "estimator");
    successor(&guard.run, "estimator", old);
    flew_on(child, &guard.run);

    let killed = frame_at(&due_times(&log), killed_ns);
    let raw = events(&log, NodeRole::Controller, event_code::RAW_MEASUREMENTS);
    let rejoined = events(&log, NodeRole::Estimator, event_code::NODE_RESTARTED);
    assert_eq!(rejoined.len(), 1, "{rejoined:?}");
    // On the raw measurements whenever the estimate is more than 15 ms old, by frame time: the
    // predecessor's last estimate in the log and the controller's steps (its commands) say from
    // which step that is — the first one more than 15 ms after that estimate — whatever the
    // machine's load made of the wall-clock times. From then on until the successor's first
    // estimate it flies on the stand-in, and on the estimate again within 50 frames of that. (A
    // step may take the stand-in earlier, if the last estimate had not reached the controller
    // by then: on a loaded machine for a frame or two before the kill as well.)
    let first = rejoined[0].0;
    let (estimates, commands) = sample_times(&log);
    let last_estimate = estimates
        .iter()
        .filter(|(k, _)| *k < first)
        .map(|(_, ns)| *ns)
        .max()
        .expect("the predecessor estimated");
    let steps: Vec<u64> = commands
        .iter()
        .filter(|(k, ns)| *k < first && *ns - last_estimate > 15_000_000)
        .map(|(k, _)| *k)
        .collect();
    let stale_from = *steps
        .first()
        .expect("a step with the estimate over 15 ms old before the successor's");
    let on_at = |k: u64| {
        raw.iter()
            .rfind(|(f, _)| *f <= k)
            .is_some_and(|(_, v)| *v > 0.0)
    };
    assert!(
        steps.iter().all(|k| on_at(*k)),
        "killed at {killed}, the last estimate at {} ms, stale from the step of frame {stale_from}, \
         the estimator's successor at {first}, raw measurements: {raw:?}",
        last_estimate / 1_000_000
    );
    let lost = *raw
        .iter()
        .rfind(|(k, v)| *k <= stale_from && *v > 0.0)
        .expect("the raw measurements stood in");
    let back = *raw
        .iter()
        .find(|(k, v)| *k >= first && *v == 0.0)
        .expect("the estimate came back");
    assert!(back.0 <= first + 50, "back at {}, {raw:?}", back.0);
    // The controller commanded meanwhile, finite. (Whether the actuator also went safe depends
    // on the machine's load — a controller late by 50 ms — not on the stand-in: not asserted.)
    let u = commands_by_frame(&log);
    let during: Vec<_> = u
        .iter()
        .filter(|(k, _)| (lost.0..back.0).contains(k))
        .collect();
    assert!(!during.is_empty() && during.iter().all(|(_, x)| x.is_finite()));
    assert!(positions(&log).iter().all(|(_, x)| x.is_finite()));
    eprintln!(
        "estimator SIGKILL at frame {killed}: raw measurements from {} ({:+}), estimator's \
         successor at {} (+{}), estimate again at {} (+{}); {} commands on the raw measurements",
        lost.0,
        lost.0 as i64 - killed as i64,
        rejoined[0].0,
        rejoined[0].0 - killed,
        back.0,
        back.0 - killed,
        during.len()
    );
}

#[test]
fn fifty_kill_restart_cycles_leak_no_process_descriptor_or_shared_memory() {
    let cycles = 50;
    let dir = scratch("restart-cycles");
    let (before, after, per_minute, log) = kill_restart_cycles(&dir, "rstl", cycles);
    assert_eq!(
        before, after,
        "(processes, scheduler fds, actuator fds, controller fds, /dev/shm files, iceoryx2 nodes, services)"
    );
    assert_eq!(before.0, 7, "the launcher and its six nodes");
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
    let guard = RunGuard::realtime("schh");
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
    // The log up to the stall is whole: every frame ticked before it is there, the tail clean;
    // its last record is the launcher's verdict, naming the scheduler.
    let s = Summary::from_path(&log).expect("summary");
    assert!(s.ticks > 200, "{} ticks", s.ticks);
    assert!(s.damaged.is_empty(), "{:?}", s.damaged);
    let (blamed, cause) = last_record_verdict(&log);
    assert_eq!(blamed, NodeRole::Scheduler as u16 as f64);
    assert!(
        cause.starts_with("group stopped: scheduler declared failed, no tick for "),
        "{cause}"
    );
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
    let guard = RunGuard::realtime("rstg");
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
