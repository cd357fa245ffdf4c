//! Fault responses of the running group: what takes over when a part of the loop is lost, after
//! how many frames, what reaches the plant meanwhile, and what the log says of it.
mod common;

use aeroloop_runtime::log::Summary;
use aeroloop_schemas::{event_code, link_status, NodeRole, Topic};
use common::*;
use std::path::Path;

/// The frames of the actuator's events of `code`, with their values.
fn actuator_events(log: &Path, code: u32) -> Vec<(u64, f64)> {
    common::restarts::events(log, NodeRole::Actuator, code)
}

#[test]
fn a_stale_command_holds_then_moves_the_actuator_to_its_safe_state_and_back() {
    // The controller → actuator link is cut from 5 s to 6 s: the actuator holds the last command,
    // and 50 ms after it was made moves to the safe command 0.25, until fresh commands arrive.
    let dir = scratch("safe-state");
    let text = deploy_with_duration("scalar-ocm.toml", 8.0);
    assert!(text.contains("u0 = 0.0\n"));
    let text = text.replace(
        "u0 = 0.0\n",
        "u0 = 0.0\ncommand_timeout = { timeout_s = 0.05, safe_command = [0.25] }\n",
    ) + r#"
[[link]]
topic = "actuator_command"
consumer = "actuator"
cut = [{ from_s = 5.0, until_s = 6.0 }]
"#;
    // The response is deterministic: multi-process and in-process records are the same.
    let lockstep = run_ok_both_modes(&dir, "lockstep", &text);

    // When the response is due, from the link table alone: the newest command the actuator had
    // at each tick (the controller runs every 10th tick, 1 ms a tick).
    let link = link_of(&lockstep, Topic::ActuatorCommand, NodeRole::Actuator);
    let mut newest: Option<u64> = None;
    let mut due = None;
    let mut back = None;
    for (k, l) in &link {
        if let Some(f) = l.released() {
            newest = Some(newest.map_or(f, |n| n.max(f)));
        }
        let age_ms = k - newest.unwrap_or(0);
        if due.is_none() && age_ms > 50 {
            due = Some(*k);
        }
        if due.is_some() && back.is_none() && age_ms <= 50 && l.status == link_status::NEW {
            back = Some(*k);
        }
    }
    let (due, back) = (due.expect("the safe state is due"), back.expect("restored"));
    // The last command before the cut is frame 4990: stale past 5040 ms; the first after it
    // is frame 6000.
    assert_eq!((due, back), (5041, 6000));
    let safe = actuator_events(&lockstep, event_code::SAFE_STATE);
    let restored = actuator_events(&lockstep, event_code::COMMAND_RESTORED);
    assert_eq!(safe.len(), 1, "{safe:?}");
    assert_eq!(restored.len(), 1, "{restored:?}");
    assert_eq!(
        safe[0].0, due,
        "safe state at the frame the command went stale"
    );
    assert!((safe[0].1 - 0.051).abs() < 1e-9, "its age: {}", safe[0].1);
    assert_eq!(restored[0].0, back);
    assert!((restored[0].1 - (back - due) as f64 * 1e-3).abs() < 1e-9);

    // In between the actuator flies to 0.25 exactly as its model says (u̇ = ελ(u − u_c), exact
    // under a held command: ελ = −0.1), and no non-finite value ever reaches the plant.
    let u = positions(&lockstep);
    assert!(u.iter().all(|(_, x)| x.is_finite()));
    let decay = (-0.1f64 * 0.001).exp();
    for w in u.windows(2) {
        let ((_, before), (k, now)) = (w[0], w[1]);
        if k > due && k <= back {
            let want = 0.25 + (before - 0.25) * decay;
            assert!(
                (now - want).abs() < 1e-12,
                "frame {k}: {now} against {want}"
            );
        }
    }
    // The summary lists the response, when and by whom, in its faults and responses.
    let s = Summary::from_path(&lockstep).expect("summary");
    let listed: Vec<(u64, &str, &str)> = s
        .faults
        .iter()
        .filter(|f| f.name == "safe_state" || f.name == "command_restored")
        .map(|f| (f.frame, f.source.as_str(), f.name.as_str()))
        .collect();
    assert_eq!(
        listed,
        [
            (due, "actuator", "safe_state"),
            (back, "actuator", "command_restored")
        ]
    );
    let table = s.render_table();
    assert!(
        table.contains("faults and responses") && table.contains("safe_state = 0.051"),
        "{table}"
    );
}

#[test]
fn a_command_timeout_liveness_thresholds_and_a_corrupt_fault_are_checked_by_key() {
    let dir = scratch("safe-state-bad");
    let scenario = deploy_with_duration("scalar-ocm.toml", 1.0)
        .replace(
            "u0 = 0.0\n",
            "u0 = 0.0\ncommand_timeout = { timeout_s = -1.0, safe_command = [0.0, 1.0] }\n",
        )
        .replace(
            "[nodes.controller]\n",
            "[nodes.controller]\nliveness_warn_frames = 5\nliveness_fatal_frames = 5\ninput_timeout_s = -1.0\n",
        )
        + "\n[[fault]]\nnode = \"controller\"\nkind = \"corrupt\"\nat_s = 2.0\nuntil_s = 1.0\n";
    let path = write(&dir, "bad.toml", &scenario);
    let said = check_refused(&path);
    assert!(
        said.contains("actuator.command_timeout.timeout_s")
            && said.contains("actuator.command_timeout.safe_command")
            && said.contains("nodes.controller.liveness_warn_frames")
            && said.contains("must be less than liveness_fatal_frames (5)")
            && said.contains("nodes.controller.input_timeout_s")
            && said.contains("fault[0].corrupt")
            && said.contains("fault[0].until_s"),
        "{said}"
    );
}

/// The number after `word` in `text` (`at monotonic N ns`).
#[test]
fn a_controller_stopped_from_outside_in_real_time_sends_the_actuator_to_its_safe_state_and_back() {
    // Real time, 1 kHz: `aeroloop inject RUN controller stop:300ms` hangs the controller; the
    // actuator flies on at its deadlines with the held command, moves to the safe state 50 ms after
    // the newest command was made, and back once the controller goes on.
    let dir = scratch("safe-state-rt");
    let scenario = realtime_with_command_timeout(4.0);
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::realtime("srt");
    let log = dir.join("run.alog");
    // Past about 1 s of flight.
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let said = inject_ok(&guard.run, "controller", "stop:300ms");
    let (stopped_ns, continued_ns) = (
        number_after(&said, "at monotonic"),
        number_after(&said, "SIGCONT at monotonic"),
    );
    flew_on(child, &guard.run);

    let due = due_times(&log);
    let frame_at = |ns: u64| {
        due.iter()
            .take_while(|(_, d)| *d <= ns)
            .last()
            .map(|(k, _)| *k)
            .expect("a tick before")
    };
    let (stop_frame, cont_frame) = (frame_at(stopped_ns), frame_at(continued_ns));
    let safe = actuator_events(&log, event_code::SAFE_STATE);
    let restored = actuator_events(&log, event_code::COMMAND_RESTORED);
    // One of each from the stop (another only if the machine stalled the controller 50 ms).
    assert!(
        !safe.is_empty() && !restored.is_empty(),
        "{safe:?} {restored:?}"
    );
    let (safe_frame, age) = safe[0];
    let restored_frame = restored[0].0;
    // The newest command the actuator had when it went safe: past the timeout (by how much
    // depends on the machine's scheduling, which is measured, not asserted: see the figure).
    assert!(age > 0.05, "age {age}");
    // In order: the stop, the safe state, the SIGCONT, the fresh command.
    assert!(
        stop_frame < safe_frame && safe_frame < cont_frame && cont_frame <= restored_frame,
        "stop at frame {stop_frame}, safe state at {safe_frame}, SIGCONT at {cont_frame}, \
         restored at {restored_frame}"
    );
    let u = positions(&log);
    assert!(
        u.iter().all(|(_, x)| x.is_finite()),
        "no non-finite position"
    );
    eprintln!(
        "real time: SIGSTOP at frame {stop_frame}, safe state at {safe_frame} ({} frames later, \
         command {:.1} ms old), SIGCONT at {cont_frame}, fresh command at {restored_frame} ({} \
         frames later)",
        safe_frame - stop_frame,
        age * 1e3,
        restored_frame - cont_frame
    );
}

#[test]
fn inject_refuses_a_run_node_or_fault_that_is_not_one() {
    let cases: [(&[&str], &str); 18] = [
        (
            &["no-such-run", "controller", "kill"],
            "no process of run `no-such-run`",
        ),
        (&["no-such-run", "pilot", "kill"], "unknown node `pilot`"),
        (
            &["no-such-run", "controller", "stop:fast"],
            "`fast` is not a duration",
        ),
        (&["Bad Id", "controller", "kill"], "run id `Bad Id`"),
        (
            &["no-such-run", "sensors:pilot", "cut:1s"],
            "link `sensors:pilot`: unknown consumer `pilot`",
        ),
        (
            &["no-such-run", "sensorz:estimator", "cut:1s"],
            "link `sensorz:estimator`: unknown topic `sensorz`",
        ),
        // A sensor takes a sensor's fault, a surface a surface's, each with its value.
        (
            &["no-such-run", "sensor:q", "jam"],
            "`jam` cannot be injected into sensor:q",
        ),
        (
            &["no-such-run", "surface:elevator", "bias=1"],
            "`bias=1` cannot be injected into surface:elevator",
        ),
        (
            &["no-such-run", "sensor:q", "bias"],
            "`bias`: bias needs a value",
        ),
        (
            &["no-such-run", "surface:elevator", "loss=2"],
            "remaining effectiveness must be in [0, 1]",
        ),
        (
            &["no-such-run", "sensor:q", "stuck:300ms"],
            "no process of run `no-such-run`",
        ),
        (
            &["no-such-run", "sensors:estimator", "kill"],
            "`kill` cannot be injected into sensors:estimator",
        ),
        (
            &["no-such-run", "controller", "cut:1s"],
            "`cut:1000ms` cannot be injected into controller",
        ),
        (
            &["no-such-run", "sensors:estimator", "cut:1s"],
            "no process of run `no-such-run`",
        ),
        (
            &["no-such-run", "controller", "corrupt:garbage:1s"],
            "unknown fault `corrupt:garbage:1s`",
        ),
        (
            &["no-such-run", "controller", "corrupt:nan:soon"],
            "`soon` is not a duration",
        ),
        // Only a node that publishes data samples has them corrupted.
        (
            &["no-such-run", "logger", "corrupt:nan"],
            "`corrupt:nan` cannot be injected into logger",
        ),
        (
            &["no-such-run", "controller", "corrupt:nan:200ms"],
            "no process of run `no-such-run`",
        ),
    ];
    for (args, said) in cases {
        let out = aeroloop()
            .arg("inject")
            .args(args)
            .output()
            .expect("aeroloop inject runs");
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        assert!(text(&out).contains(said), "{args:?}: {}", text(&out));
    }
}

/// scalar-ocm in real time for `seconds`, with the actuator's command timeout of 50 ms and the
/// controller's liveness thresholds (its frames are every 10 ms).
fn watched_realtime(seconds: f64, warn: u32, fatal: u32) -> String {
    let text = realtime_with_command_timeout(seconds).replace(
        "[nodes.controller]\n",
        &format!(
            "[nodes.controller]\nliveness_warn_frames = {warn}\nliveness_fatal_frames = {fatal}\n"
        ),
    );
    assert!(text.contains("liveness_fatal_frames") && text.contains("command_timeout"));
    text
}

#[test]
fn a_late_controller_is_warned_of_and_a_hung_one_declared_failed_and_named() {
    // Stopped for 300 ms (30 of its frames): warned of at 5, back after, the run goes on.
    let dir = scratch("liveness");
    let path = write(&dir, "late.toml", &watched_realtime(4.0, 5, 100));
    let guard = RunGuard::realtime("live");
    let log = dir.join("late.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    inject_ok(&guard.run, "controller", "stop:300ms");
    let out = child.wait_with_output().expect("launcher exits");
    assert!(
        out.status.success(),
        "a late node is not failed: {}",
        text(&out)
    );
    assert_clean(&guard.run);
    let late = events_of(&log, NodeRole::Scheduler, event_code::NODE_LATE);
    let back = events_of(&log, NodeRole::Scheduler, event_code::NODE_BACK);
    assert!(!late.is_empty() && !back.is_empty(), "{late:?} {back:?}");
    assert_eq!(late[0].2, "controller");
    assert!(late[0].1 >= 5.0, "warned at {} frames", late[0].1);
    assert!(
        back[0].0 > late[0].0,
        "back after the warning: {back:?} {late:?}"
    );
    assert!(events_of(&log, NodeRole::Scheduler, event_code::NODE_DECLARED_FAILED).is_empty());

    // Stopped for good: warned of, the actuator safe at 50 ms, declared failed at 20 frames
    // (200 ms), killed, and the group stops with the controller named.
    let path = write(&dir, "hung.toml", &watched_realtime(10.0, 5, 20));
    let guard = RunGuard::realtime("hung");
    let log = dir.join("hung.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let inject = aeroloop()
        .args(["inject", guard.run.as_str(), "controller", "stop"])
        .output()
        .expect("aeroloop inject runs");
    assert!(inject.status.success(), "{}", text(&inject));
    let started = std::time::Instant::now();
    let out = child.wait_with_output().expect("launcher exits");
    let said = text(&out);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(
        said.contains("node controller failed (killed by signal 9")
            && said.contains("controller missed")
            && said.contains("of its frames in a row"),
        "{said}"
    );
    assert_clean(&guard.run);
    let late = events_of(&log, NodeRole::Scheduler, event_code::NODE_LATE);
    let failed = events_of(&log, NodeRole::Scheduler, event_code::NODE_DECLARED_FAILED);
    let safe = actuator_events(&log, event_code::SAFE_STATE);
    assert_eq!(failed.len(), 1, "{said}");
    assert!(!late.is_empty() && !safe.is_empty(), "{said}");
    // Declared failed by its frames (at 20, or more if ticks were skipped to catch up), not by
    // a watchdog's time; in order: warned (5 frames), safe (the command 50 ms old), failed.
    assert!(
        failed[0].1 >= 20.0 && failed[0].2 == "controller",
        "{failed:?}"
    );
    assert!(late[0].0 < failed[0].0 && safe[0].0 < failed[0].0);
    // The summary's faults and responses say it in order, with who raised what.
    let s = Summary::from_path(&log).expect("summary");
    let order: Vec<(&str, &str)> = s
        .faults
        .iter()
        .filter(|f| ["node_late", "safe_state", "node_declared_failed"].contains(&f.name.as_str()))
        .map(|f| (f.source.as_str(), f.name.as_str()))
        .collect();
    assert_eq!(
        order.last(),
        Some(&("scheduler", "node_declared_failed")),
        "{order:?}"
    );
    assert!(
        order.contains(&("actuator", "safe_state")) && order.contains(&("scheduler", "node_late"))
    );
    assert!(positions(&log).iter().all(|(_, x)| x.is_finite()));
    eprintln!(
        "hung controller: warned at frame {}, safe state at {}, declared failed at {} ({} ms \
         after the warning), group stopped in {:.2} s",
        late[0].0,
        safe[0].0,
        failed[0].0,
        failed[0].0 - late[0].0,
        started.elapsed().as_secs_f64()
    );
}

#[test]
fn corrupt_commands_never_reach_the_plant_and_the_actuator_goes_safe_then_back() {
    // The controller's outputs damaged from 2.0 s to 2.2 s, each way the issue names. What the
    // actuator cannot use it holds (rejected, or never released at its frame), then flies to
    // its safe state; a stale sequence number is no reason to refuse a command, and shows as a
    // break in the stream. Lockstep runs with the fault are the same twice, and the same as
    // in process. Every other kind
    // is given at its frame (`at_frame = 2000`) rather than its time: the same start.
    let dir = scratch("corrupt");
    for (i, how) in [
        "nan",
        "infinity",
        "out_of_range",
        "wrong_schema",
        "wrong_frame",
        "stale_seq",
    ]
    .into_iter()
    .enumerate()
    {
        let start = if i % 2 == 0 {
            "at_frame = 2000"
        } else {
            "at_s = 2.0"
        };
        let scenario = deploy_with_duration("scalar-ocm.toml", 3.0).replace(
            "u0 = 0.0\n",
            "u0 = 0.0\ncommand_timeout = { timeout_s = 0.05, safe_command = [0.25] }\n",
        ) + &format!(
            "\n[[fault]]\nnode = \"controller\"\nkind = \"corrupt\"\ncorrupt = \"{how}\"\n{start}\nuntil_s = 2.2\n"
        );
        // In process the same damage after the same steps: the same records — except for a
        // frame 1000 ahead, which the process group's logger counts lost (too far ahead for its
        // window) and the in-process log keeps in the frame it was made; the actuator's
        // response is the same (below).
        let log = if how == "wrong_frame" {
            run_ok(&dir, how, &scenario, &[])
        } else {
            run_ok_both_modes(&dir, how, &scenario)
        };
        let again = run_ok(&dir, &format!("{how}-again"), &scenario, &[]);
        assert!(
            record_bytes(&log) == record_bytes(&again),
            "{how}: two lockstep runs with the fault differ"
        );
        let u = positions(&log);
        assert!(
            u.iter().all(|(_, x)| x.is_finite()),
            "{how}: a non-finite position"
        );
        let safe = actuator_events(&log, event_code::SAFE_STATE);
        let restored = actuator_events(&log, event_code::COMMAND_RESTORED);
        let s = Summary::from_path(&log).expect("summary");
        if how == "stale_seq" {
            assert!(safe.is_empty(), "{how}: {safe:?}");
            let stream = s
                .streams
                .iter()
                .find(|st| st.topic == "actuator_command" && st.source == "controller")
                .expect("the command stream");
            // The command of frame 2000 is the controller's 201st (seq 200), sent as 199 again:
            // a repeat where the damage starts, a jump where it ends.
            assert_eq!(stream.gaps, 2, "{how}: {stream:?}");
            let first = &stream.first_gaps[0];
            assert_eq!(
                (first.after, first.next),
                (Some(199), 199),
                "{how}: {stream:?}"
            );
            assert!(
                first.cause.starts_with("sequence repeated"),
                "{how}: {stream:?}"
            );
            continue;
        }
        // The last good command is frame 1990: stale past 2040 ms; good ones again from 2200.
        assert_eq!(safe.len(), 1, "{how}: {safe:?}");
        assert_eq!(safe[0].0, 2041, "{how}");
        assert_eq!(restored.len(), 1, "{how}: {restored:?}");
        assert_eq!(restored[0].0, 2200, "{how}");
        if how == "wrong_frame" {
            let in_process = run_ok(&dir, "wrong_frame-in-process", &scenario, &["--in-process"]);
            assert_eq!(
                (
                    actuator_events(&in_process, event_code::SAFE_STATE),
                    actuator_events(&in_process, event_code::COMMAND_RESTORED)
                ),
                (safe.clone(), restored.clone()),
                "{how}: in process"
            );
        }
        if how != "wrong_frame" {
            let rejected = actuator_events(&log, event_code::INPUT_REJECTED);
            assert!(
                rejected.iter().any(|(k, _)| (2000..2200).contains(k)),
                "{how}: the actuator rejected the damaged commands: {rejected:?}"
            );
        }
        eprintln!(
            "{how}: safe at {}, back at {}; events {:?}",
            safe[0].0,
            restored[0].0,
            s.events
                .iter()
                .map(|e| (&e.name, e.count))
                .collect::<Vec<_>>()
        );
    }
}

#[test]
fn an_estimator_lost_to_the_controller_is_said_and_the_controller_flies_on_the_last_estimate() {
    // The estimate → controller link cut from 3 s to 4 s: the controller (every 10 ms) flies on
    // the estimate of frame 2990 and says so once it is older than 50 ms, and again when a
    // fresh one comes. Deterministic: multi-process and in-process records are the same.
    let dir = scratch("input-stale");
    let scenario = deploy_with_duration("scalar-ocm.toml", 6.0).replace(
        "[nodes.controller]\n",
        "[nodes.controller]\ninput_timeout_s = 0.05\n",
    ) + r#"
[[link]]
topic = "estimate"
consumer = "controller"
cut = [{ from_s = 3.0, until_s = 4.0 }]
"#;
    assert!(scenario.contains("input_timeout_s = 0.05"));
    let lockstep = run_ok_both_modes(&dir, "lockstep", &scenario);
    let stale = events_of(&lockstep, NodeRole::Controller, event_code::INPUT_STALE);
    let fresh = events_of(&lockstep, NodeRole::Controller, event_code::INPUT_FRESH);
    assert_eq!(stale.len(), 1, "{stale:?}");
    assert_eq!(fresh.len(), 1, "{fresh:?}");
    // Its first step with the estimate more than 50 ms old: frame 3050 (60 ms).
    assert_eq!((stale[0].0, stale[0].2.as_str()), (3050, "estimate"));
    assert!((stale[0].1 - 0.06).abs() < 1e-9, "{stale:?}");
    assert_eq!(fresh[0].0, 4000);
    assert!((fresh[0].1 - 0.95).abs() < 1e-9, "{fresh:?}");
    // It kept flying: a finite command every 10 ms throughout, the run's tracking bounded.
    let u = commands(&lockstep);
    assert_eq!(u.len(), 601);
    assert!(u.iter().all(|x| x.is_finite()));
    let s = Summary::from_path(&lockstep).expect("summary");
    assert!(
        s.faults
            .iter()
            .any(|f| f.name == "input_stale" && f.source == "controller" && f.frame == 3050),
        "{:?}",
        s.faults
    );
}

#[test]
fn an_estimator_lost_to_the_controller_is_replaced_by_the_raw_measurements() {
    // The estimate → controller link cut from 3 s to 4 s, the controller's input timeout 5 ms
    // (under its 10 ms period) and `on_estimate_lost = "raw_measurements"`: from its first step
    // in the cut it flies on the plant's sensors instead. The estimator is the pass-through, so
    // the raw measurements are exactly what its estimate would have been: the commands are the
    // same as in the run without the cut, frame for frame — the known answer. Deterministic:
    // multi-process and in-process records are the same.
    let dir = scratch("raw-measurements");
    let uncut = deploy_with_duration("scalar-ocm.toml", 6.0).replace(
        "[nodes.controller]\n",
        "[nodes.controller]\ninput_timeout_s = 0.005\non_estimate_lost = \"raw_measurements\"\n",
    );
    assert!(uncut.contains("on_estimate_lost"));
    let cut = uncut.clone()
        + r#"
[[link]]
topic = "estimate"
consumer = "controller"
cut = [{ from_s = 3.0, until_s = 4.0 }]
"#;
    let with_cut = run_ok_both_modes(&dir, "cut", &cut);
    let without = run_ok(&dir, "uncut", &uncut, &[]);
    let raw = events_of(
        &with_cut,
        NodeRole::Controller,
        event_code::RAW_MEASUREMENTS,
    );
    // Lost at the first step of the cut (the estimate of frame 2990, 10 ms old), back at 4000.
    assert_eq!(raw.len(), 2, "{raw:?}");
    assert_eq!(raw[0].0, 3000);
    assert!((raw[0].1 - 0.01).abs() < 1e-9, "{raw:?}");
    assert_eq!((raw[1].0, raw[1].1), (4000, 0.0));
    assert!(events_of(&without, NodeRole::Controller, event_code::RAW_MEASUREMENTS).is_empty());
    // The controller took the sensors all along; the estimate link released nothing new in the
    // cut.
    let sensors = link_of(&with_cut, Topic::Sensors, NodeRole::Controller);
    assert_eq!(sensors.len(), 6001);
    let estimate = link_of(&with_cut, Topic::Estimate, NodeRole::Controller);
    assert!(estimate
        .iter()
        .filter(|(k, _)| (3000..4000).contains(k))
        .all(|(_, l)| l.status != link_status::NEW));
    let (u_cut, u_uncut) = (commands_by_frame(&with_cut), commands_by_frame(&without));
    assert_eq!(u_cut.len(), 601);
    assert!(
        u_cut == u_uncut,
        "the commands flown on the raw measurements are the estimate's: first difference {:?}",
        u_cut.iter().zip(&u_uncut).find(|(a, b)| a != b)
    );
    // Against the last estimate (the default), the same cut gives other commands from its first
    // frame: what the raw measurements made up for.
    let last = run_ok(
        &dir,
        "last-estimate",
        &cut.replace("on_estimate_lost = \"raw_measurements\"\n", ""),
        &[],
    );
    let u_last = commands_by_frame(&last);
    let first_difference = u_last.iter().zip(&u_uncut).find(|(a, b)| a != b);
    assert_eq!(first_difference.map(|(a, _)| a.0), Some(3000));
    let s = Summary::from_path(&with_cut).expect("summary");
    assert!(
        s.faults
            .iter()
            .any(|f| f.name == "raw_measurements" && f.source == "controller" && f.frame == 3000),
        "{:?}",
        s.faults
    );
}

#[test]
fn a_link_cut_from_outside_is_recorded_and_the_actuator_goes_safe_then_back() {
    // Real time, 1 kHz: `aeroloop inject RUN actuator_command:actuator cut:200ms` — the
    // scheduler records it and its ticks release nothing on that link for 200 frames; the
    // actuator holds, goes safe once the newest command is 50 ms old, and comes back after. A
    // signal injected after it is recorded too, before it is sent.
    let dir = scratch("inject-cut");
    let scenario = realtime_with_command_timeout(4.0);
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::realtime("icut");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let inject = |target: &str, fault: &str| {
        number_after(
            &inject_ok(&guard.run, target, fault),
            "recorded in the log at frame",
        )
    };
    let cut_at = inject("actuator_command:actuator", "cut:200ms");
    let stop_at = inject("controller", "stop:20ms");
    flew_on(child, &guard.run);

    let injected = events_of(&log, NodeRole::Scheduler, event_code::FAULT_INJECTED);
    assert_eq!(
        injected,
        [
            (cut_at, 0.2, "cut actuator_command:actuator".to_string()),
            (stop_at, 0.02, "stop controller".to_string())
        ]
    );
    // The link releases nothing from the cut's first frame for 200 frames, then again.
    let link = link_of(&log, Topic::ActuatorCommand, NodeRole::Actuator);
    let during: Vec<_> = link
        .iter()
        .filter(|(k, _)| (cut_at..cut_at + 200).contains(k))
        .collect();
    assert!(during.len() > 150, "{} ticks in the cut", during.len());
    assert!(during.iter().all(|(_, l)| l.released().is_none()
        && [link_status::LOST, link_status::HELD].contains(&l.status)));
    assert!(link
        .iter()
        .any(|(k, l)| *k >= cut_at + 200 && l.released().is_some()));
    let safe = actuator_events(&log, event_code::SAFE_STATE);
    let restored = actuator_events(&log, event_code::COMMAND_RESTORED);
    assert!(
        !safe.is_empty() && !restored.is_empty(),
        "{safe:?} {restored:?}"
    );
    assert!(
        cut_at < safe[0].0 && safe[0].0 < cut_at + 200 && cut_at + 200 <= restored[0].0,
        "cut at {cut_at}, safe at {}, restored at {}",
        safe[0].0,
        restored[0].0
    );
    assert!(positions(&log).iter().all(|(_, u)| u.is_finite()));
    let s = Summary::from_path(&log).expect("summary");
    assert!(s
        .faults
        .iter()
        .any(|f| f.name == "fault_injected" && f.source == "scheduler"));
    eprintln!(
        "link cut injected at frame {cut_at}: actuator safe at {} (+{}), restored at {} (+{})",
        safe[0].0,
        safe[0].0 - cut_at,
        restored[0].0,
        restored[0].0 - cut_at
    );
}

#[test]
fn a_corruption_injected_from_outside_never_reaches_the_plant_and_the_actuator_goes_safe_then_back()
{
    // Real time, 1 kHz: `aeroloop inject RUN controller corrupt:HOW:200ms` — the scheduler
    // records it and its ticks carry it to the controller's shell for 200 frames, which damages
    // every command it publishes; the actuator refuses them, holds, goes safe once its newest
    // good command is 50 ms old, and comes back after. Then a corruption of the estimator's
    // estimate, to the end of the run (no duration): the controller refuses those and flies on
    // the last good estimate, saying so.
    let dir = scratch("inject-corrupt");
    let scenario = realtime_with_command_timeout(4.0).replace(
        "[nodes.controller]\n",
        "[nodes.controller]\ninput_timeout_s = 0.05\n",
    );
    assert!(scenario.contains("input_timeout_s = 0.05") && scenario.contains("command_timeout"));
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::realtime("icor");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let inject = |target: &str, fault: &str| inject_recorded(&guard.run, target, fault);
    let nan_at = inject("controller", "corrupt:nan:200ms");
    // The scalar loop has neither sensors nor surfaces to fail: refused by the scheduler, named.
    inject_refused(
        &guard.run,
        "sensor:x",
        "stuck",
        "the plant has no [sensors] to fail",
    );
    inject_refused(
        &guard.run,
        "surface:u",
        "jam:100ms",
        "the actuator has no surfaces to fail",
    );
    std::thread::sleep(std::time::Duration::from_millis(600));
    let estimate_at = inject("estimator", "corrupt:wrong_schema");
    flew_on(child, &guard.run);

    let injected = events_of(&log, NodeRole::Scheduler, event_code::FAULT_INJECTED);
    assert_eq!(
        injected,
        [
            (nan_at, 0.2, "corrupt:nan controller".to_string()),
            (
                estimate_at,
                0.0,
                "corrupt:wrong_schema estimator".to_string()
            )
        ]
    );
    // The ticks carried the orders: the controller's for exactly the 200 frames from its
    // first, the estimator's from its first to the end.
    let ticks = ticks_of(&log);
    for (k, t) in &ticks {
        let controller = if (nan_at..nan_at + 200).contains(k) {
            aeroloop_schemas::corruption::NAN
        } else {
            0
        };
        let estimator = if *k >= estimate_at {
            aeroloop_schemas::corruption::WRONG_SCHEMA
        } else {
            0
        };
        assert_eq!(
            (
                t.corruption(NodeRole::Controller),
                t.corruption(NodeRole::Estimator)
            ),
            (controller, estimator),
            "tick {k}"
        );
    }
    // The commands the controller published in those frames were NaN (in the log as sent).
    let u = commands_by_frame(&log);
    assert!(u
        .iter()
        .filter(|(k, _)| (nan_at..nan_at + 200).contains(k))
        .all(|(_, x)| x.is_nan()));
    assert!(u
        .iter()
        .filter(|(k, _)| *k < nan_at)
        .all(|(_, x)| x.is_finite()));
    let rejected = actuator_events(&log, event_code::INPUT_REJECTED);
    assert!(
        rejected
            .iter()
            .any(|(k, _)| (nan_at..nan_at + 200).contains(k)),
        "the actuator refused the damaged commands: {rejected:?}"
    );
    let safe = actuator_events(&log, event_code::SAFE_STATE);
    let restored = actuator_events(&log, event_code::COMMAND_RESTORED);
    assert!(
        !safe.is_empty() && !restored.is_empty(),
        "{safe:?} {restored:?}"
    );
    assert!(
        nan_at < safe[0].0 && safe[0].0 < nan_at + 200 && nan_at + 200 <= restored[0].0,
        "corrupt at {nan_at}, safe at {}, restored at {}",
        safe[0].0,
        restored[0].0
    );
    // The damaged estimates are refused by the controller, which says its input went stale.
    let refused = events_of(&log, NodeRole::Controller, event_code::INPUT_REJECTED);
    assert!(
        refused.iter().any(|(k, _, _)| *k >= estimate_at),
        "the controller refused the damaged estimates: {refused:?}"
    );
    let stale = events_of(&log, NodeRole::Controller, event_code::INPUT_STALE);
    assert!(
        stale
            .iter()
            .any(|(k, _, what)| *k > estimate_at && what == "estimate"),
        "{stale:?}"
    );
    // Nothing non-finite reached the plant, and the log accounts for both.
    assert!(positions(&log).iter().all(|(_, x)| x.is_finite()));
    let s = Summary::from_path(&log).expect("summary");
    // (Its list of faults keeps the first and last hundred: the refusals fill it; the counts
    // are whole.)
    let counted = |name: &str| {
        s.events
            .iter()
            .filter(|e| e.name == name)
            .map(|e| e.count)
            .sum::<u64>()
    };
    assert_eq!(counted("fault_injected"), 2);
    assert!(counted("input_rejected") > 0 && counted("safe_state") > 0);
    eprintln!(
        "corruption injected at frame {nan_at}: actuator safe at {} (+{}), restored at {} (+{}); \
         estimate corrupted from {estimate_at}: stale at {}",
        safe[0].0,
        safe[0].0 - nan_at,
        restored[0].0,
        restored[0].0 - nan_at,
        stale
            .iter()
            .find(|(k, ..)| *k > estimate_at)
            .map_or(0, |s| s.0)
    );
}

#[test]
fn a_late_controller_is_degraded_to_its_backup_law_before_it_is_declared_failed() {
    // Real time, 1 kHz, the controller every 10 ms, warned of at 10 missed frames, failed at
    // 100, `on_late = "backup_law"`. `aeroloop inject RUN controller slow:150ms:600ms` makes
    // each of its steps 150 ms longer: it falls behind, is warned of, and degraded at once —
    // the scheduler's ticks say so and the controller flies its fixed baseline from its next
    // step (adaptation off, Θ = 0), latched. The slowing ends before the fatal threshold: the
    // controller is back, on its backup law, and the run ends well.
    let dir = scratch("degrade");
    // (A logger window of 256 frames: a step's samples, 150 ms late, still reach the log; a
    // warning at 10 frames, 100 ms, which a loaded machine's start-up does not reach alone.)
    let scenario = watched_realtime(4.0, 10, 100)
        .replace(
            "liveness_fatal_frames = 100\n",
            "liveness_fatal_frames = 100\non_late = \"backup_law\"\n",
        )
        .replace(
            "watchdog_ms = 5000\n",
            "watchdog_ms = 5000\nlog_window = 256\n",
        );
    assert!(scenario.contains("on_late") && scenario.contains("log_window = 256"));
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::realtime("degr");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let said = inject_ok(&guard.run, "controller", "slow:150ms:600ms");
    let slow_at = number_after(&said, "recorded in the log at frame");
    flew_on(child, &guard.run);

    let injected = events_of(&log, NodeRole::Scheduler, event_code::FAULT_INJECTED);
    assert_eq!(
        injected,
        [(slow_at, 0.6, "slow:150000us controller".to_string())]
    );
    // The ticks carried the slowing for 600 frames.
    for (k, t) in ticks_of(&log) {
        let slow = if (slow_at..slow_at + 600).contains(&k) {
            150_000
        } else {
            0
        };
        assert_eq!(t.slow_us[NodeRole::Controller as usize], slow, "tick {k}");
    }
    let late = events_of(&log, NodeRole::Scheduler, event_code::NODE_LATE);
    let degraded = events_of(&log, NodeRole::Scheduler, event_code::NODE_DEGRADED);
    let backup = events_of(&log, NodeRole::Controller, event_code::BACKUP_LAW);
    let failed = events_of(&log, NodeRole::Scheduler, event_code::NODE_DECLARED_FAILED);
    assert!(failed.is_empty(), "{failed:?}");
    assert_eq!(degraded.len(), 1, "once, latched: {degraded:?}");
    let (degraded_at, missed, what) = &degraded[0];
    assert_eq!(what, "controller: backup law");
    assert!(*missed >= 10.0, "{missed}");
    // Warned of and degraded at the same frame, after the slowing began.
    assert!(
        late.iter().any(|(k, _, _)| k == degraded_at) && *degraded_at > slow_at,
        "late {late:?}, degraded at {degraded_at}, slowed at {slow_at}"
    );
    // Every tick from the next one says so.
    for (k, t) in ticks_of(&log) {
        assert_eq!(
            t.backup_law & NodeRole::Controller.bit() != 0,
            k > *degraded_at,
            "tick {k}"
        );
    }
    assert_eq!(backup.len(), 1, "{backup:?}");
    assert_eq!(backup[0].2, "backup law: degraded");
    let backup_at = backup[0].0;
    assert!(backup_at > *degraded_at, "{backup_at} after {degraded_at}");
    // Adaptive before the slowing, the fixed baseline (adaptation off, Θ = 0) from the backup
    // law's first step to the end.
    let tel = telemetry(&log);
    assert!(tel
        .iter()
        .filter(|(k, ..)| *k < slow_at)
        .all(|(_, _, on)| *on));
    assert!(tel
        .iter()
        .rfind(|(k, ..)| *k < slow_at)
        .is_some_and(|(_, theta, _)| *theta > 0.0));
    let after: Vec<_> = tel.iter().filter(|(k, ..)| *k >= backup_at).collect();
    assert!(after.len() > 100, "{} telemetry samples after", after.len());
    assert!(after.iter().all(|(_, theta, on)| !*on && *theta == 0.0));
    // The slowing over, the controller is back.
    let back = events_of(&log, NodeRole::Scheduler, event_code::NODE_BACK);
    assert!(back.iter().any(|(k, ..)| *k > backup_at), "{back:?}");
    assert!(positions(&log).iter().all(|(_, u)| u.is_finite()));
    let s = Summary::from_path(&log).expect("summary");
    for name in ["node_degraded", "backup_law"] {
        assert!(
            s.events.iter().any(|e| e.name == name && e.count == 1),
            "{name}: {:?}",
            s.events
        );
    }
    // The CSV export says the scheduler's orders of each tick.
    let csv = dir.join("csv");
    let out = aeroloop()
        .args(["log", "export", "--csv"])
        .arg(&csv)
        .arg(&log)
        .output()
        .expect("aeroloop log export runs");
    assert!(out.status.success(), "{}", text(&out));
    let ticks = std::fs::read_to_string(csv.join("tick.csv")).expect("tick.csv");
    let mut lines = ticks.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let column = |name: &str| header.iter().position(|c| *c == name).expect(name);
    let (frame, orders) = (column("frame"), column("orders"));
    let orders_at: Vec<(u64, String)> = lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            (
                cells[frame].parse().expect("a frame"),
                cells[orders].to_string(),
            )
        })
        .collect();
    // (The first tick at or after `k`: real time may skip one to catch up.)
    let said_at = |k: u64| &orders_at.iter().find(|(f, _)| *f >= k).expect("a tick").1;
    assert_eq!(said_at(slow_at), "controller:slow_us=150000");
    assert_eq!(
        said_at(*degraded_at + 1),
        "controller:slow_us=150000 controller:backup_law"
    );
    assert_eq!(said_at(slow_at + 700), "controller:backup_law");
    let before = orders_at.iter().rfind(|(f, _)| *f < slow_at);
    assert_eq!(before.expect("a tick before").1, "");
    eprintln!(
        "slowed at frame {slow_at}: late and degraded at {degraded_at} (+{}, {missed} frames \
         missed), backup law flying at {backup_at} (+{}), back at {}",
        degraded_at - slow_at,
        backup_at - slow_at,
        back.iter()
            .find(|(k, ..)| *k > backup_at)
            .map_or(0, |b| b.0)
    );
}

/// `aeroloop inject RUN TARGET FAULT`, which must be refused with exit 2, saying `why`.
fn inject_refused(run: &aeroloop_runtime::transport::RunId, target: &str, fault: &str, why: &str) {
    let out = aeroloop()
        .args(["inject", run.as_str(), target, fault])
        .output()
        .expect("aeroloop inject runs");
    assert_eq!(
        out.status.code(),
        Some(2),
        "{target} {fault}: {}",
        text(&out)
    );
    assert!(text(&out).contains(why), "{target} {fault}: {}", text(&out));
}

#[test]
fn sensor_and_surface_faults_injected_from_outside_act_exactly_in_the_frames_the_ticks_carry() {
    // Real time, 1 kHz: the three-axis loop with measured rates (noise σ = 0.001). From outside,
    // at once: the pitch-rate sensor stuck, a bias of 0.05 on the roll rate, the yaw rate's noise
    // ×20, the elevator jammed and the aileron at half effectiveness, each for 400 ms; later the
    // rudder hard over to its maximum for 200 ms. The scheduler records each and its ticks carry
    // it to the plant or the actuator for exactly its frames; the node applies it from the first
    // and lifts it after the last, saying both.
    use aeroloop_runtime::log::LogReader;
    use aeroloop_schemas::record::Record;
    let dir = scratch("part-faults");
    let deploy = std::fs::read_to_string(root().join("deploy/linear-3axis-ocm.toml"))
        .expect("deploy scenario");
    assert!(deploy.contains("duration_s = 40.0\nseed = 1\n"));
    let scenario = deploy.replacen(
        "duration_s = 40.0\nseed = 1\n",
        "duration_s = 4.0\nseed = 1\nmode = \"realtime\"\n",
        1,
    ) + r#"
[sensors]
seed = 3
sensors = [
  { name = "p", source = "p", noise_std = 0.001 },
  { name = "q", source = "q", noise_std = 0.001 },
  { name = "r", source = "r", noise_std = 0.001 },
]
"#;
    assert!(scenario.contains("mode = \"realtime\""));
    let path = write(&dir, "scenario.toml", &scenario);
    let guard = RunGuard::realtime("part");
    let log = dir.join("run.alog");
    // (Past 1 MB of log: several hundred frames of noise before the faults, to compare.)
    let child = spawn_ticking(&path, &guard.run, &log, 1_000_000);
    let inject = |target: &str, fault: &str| inject_recorded(&guard.run, target, fault);
    let first = [
        ("sensor:q", "stuck:400ms"),
        ("sensor:p", "bias=0.05:400ms"),
        ("sensor:r", "noise=20:400ms"),
        ("surface:elevator", "jam:400ms"),
        ("surface:aileron", "loss=0.5:400ms"),
    ];
    let at: Vec<u64> = first.iter().map(|(t, f)| inject(t, f)).collect();
    // Refused by name, exit 2, while the run flies on.
    inject_refused(
        &guard.run,
        "sensor:alpha",
        "stuck",
        "no sensor `alpha` (p, q, r)",
    );
    inject_refused(
        &guard.run,
        "surface:flap",
        "loss=0.5",
        "no surface `flap` (aileron, elevator, rudder)",
    );
    inject_refused(
        &guard.run,
        "sensor:q",
        "jam",
        "`jam` cannot be injected into sensor:q",
    );

    // The scheduler checks a request itself too: a surface's fault named for a sensor, sent on
    // the command channel as no command line would send it, is refused with why.
    {
        use aeroloop_runtime::transport::TransportBuilder;
        use aeroloop_schemas::{severity, Event};
        aeroloop_runtime::transport::quiet_iceoryx2();
        let transport = TransportBuilder::new(guard.run.clone(), "raw-request")
            .create()
            .expect("a transport of the run");
        let client = transport.command_client().expect("its command channel");
        let request = Event::new(
            severity::WARNING,
            event_code::FAULT_INJECTED,
            0.0,
            "jam sensor:q",
        );
        let answer = client
            .request(&request, std::time::Duration::from_secs(2))
            .expect("an answer");
        assert_eq!(answer.value, 0.0, "refused: {}", answer.text());
        assert!(
            answer.text().contains("is not a fault of sensor:q"),
            "{}",
            answer.text()
        );
    }
    std::thread::sleep(std::time::Duration::from_millis(700));
    let hard_over_at = inject("surface:rudder", "hard_over=max:200ms");
    flew_on(child, &guard.run);

    // Recorded, each with its duration.
    let injected = events_of(&log, NodeRole::Scheduler, event_code::FAULT_INJECTED);
    let want: Vec<(u64, f64, String)> = first
        .iter()
        .zip(&at)
        .map(|((target, fault), k)| {
            let word = fault.split(':').next().expect("a word");
            (*k, 0.4, format!("{word} {target}"))
        })
        .chain([(
            hard_over_at,
            0.2,
            "hard_over=max surface:rudder".to_string(),
        )])
        .collect();
    assert_eq!(injected, want);

    // The ticks carried each for exactly its frames: (kind, index, value) in force per tick.
    use aeroloop_schemas::part_fault;
    let orders = [
        (part_fault::STUCK, 1, 0.0, at[0], 400),
        (part_fault::BIAS, 0, 0.05, at[1], 400),
        (part_fault::NOISE, 2, 20.0, at[2], 400),
        (part_fault::JAM, 1, 0.0, at[3], 400),
        (part_fault::LOSS, 0, 0.5, at[4], 400),
        (part_fault::HARD_OVER, 2, 1.0, hard_over_at, 200),
    ];
    let ticks = ticks_of(&log);
    for (k, t) in &ticks {
        let mut carried: Vec<(u16, u16, f64)> = t
            .part_faults()
            .iter()
            .map(|f| (f.kind, f.index, f.value))
            .collect();
        let mut due: Vec<(u16, u16, f64)> = orders
            .iter()
            .filter(|(.., from, n)| (*from..from + n).contains(k))
            .map(|(kind, i, v, ..)| (*kind, *i, *v))
            .collect();
        carried.sort_by_key(|c| c.0);
        due.sort_by_key(|c| c.0);
        assert_eq!(carried, due, "tick {k}");
    }

    // What the plant measured and the actuator did, frame by frame.
    let mut sensors = std::collections::BTreeMap::new();
    let mut surfaces = std::collections::BTreeMap::new();
    // The frames each stepped in, whether it published or not.
    let mut plant_steps = std::collections::BTreeSet::new();
    let mut actuator_steps = std::collections::BTreeSet::new();
    let mut reader = LogReader::open(&log).expect("log");
    for e in reader.records() {
        let record = e.expect("record").record;
        match &record {
            Record::Sensors(s) => plant_steps.insert(s.header.frame),
            Record::SurfacePositions(s) => actuator_steps.insert(s.header.frame),
            _ => false,
        };
        match record {
            Record::Sensors(s) if s.len > 0 => {
                sensors.insert(s.header.frame, s.values().to_vec());
            }
            // (A step that published nothing — the frame after one a loaded machine skipped
            // has twice the period, which the surface set refuses — is marked empty.)
            Record::SurfacePositions(s) if s.len > 0 => {
                surfaces.insert(s.header.frame, (s.u, s.effective));
            }
            _ => {}
        }
    }
    let within = |from: u64, n: u64| move |k: &&u64| (from..from + n).contains(*k);
    // The pitch-rate sensor repeats its first measurement under the fault, where it was noisy
    // before and after.
    let q: Vec<(u64, f64)> = sensors.iter().map(|(k, y)| (*k, y[1])).collect();
    let stuck: Vec<f64> = q
        .iter()
        .filter(|(k, _)| within(at[0], 400)(&k))
        .map(|(_, y)| *y)
        .collect();
    assert!(stuck.len() > 300, "{} frames measured", stuck.len());
    assert!(
        stuck.iter().all(|y| *y == stuck[0]),
        "stuck at {}",
        stuck[0]
    );
    let after: Vec<f64> = q
        .iter()
        .filter(|(k, _)| *k >= at[0] + 400)
        .take(50)
        .map(|(_, y)| *y)
        .collect();
    assert!(after.windows(2).any(|w| w[0] != w[1]), "moving again");
    // The roll rate jumps by the bias where it begins and back where it ends (the loop moves it
    // by far less in a millisecond; the noise is 0.001).
    let jump = |k0: u64| {
        let before = sensors.range(..k0).next_back().expect("a frame before").1[0];
        let then = sensors.range(k0..).next().expect("a frame from").1[0];
        then - before
    };
    let (up, down) = (jump(at[1]), jump(at[1] + 400));
    assert!(
        (up - 0.05).abs() < 0.01 && (down + 0.05).abs() < 0.01,
        "{up} {down}"
    );
    // The yaw rate's noise is 20 times larger under the fault: the spread of its differences
    // frame to frame (the signal itself moves by far less).
    let spread = |from: u64, n: u64| {
        let r: Vec<f64> = sensors.range(from..from + n).map(|(_, y)| y[2]).collect();
        let d: Vec<f64> = r.windows(2).map(|w| w[1] - w[0]).collect();
        (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
    };
    assert!(at[2] > 300, "the noise before the fault: frame {}", at[2]);
    let ratio = spread(at[2] + 10, 380) / spread(at[2] - 300, 290);
    assert!((14.0..28.0).contains(&ratio), "noise ratio {ratio}");

    // The elevator holds where it was; the aileron's effective deflection is half its position
    // under the fault and all of it outside.
    let frames_of = |from: u64, n: u64| -> Vec<(u64, [f64; 8], [f64; 8])> {
        surfaces
            .range(from..from + n)
            .map(|(k, (u, e))| (*k, *u, *e))
            .collect()
    };
    let jammed = frames_of(at[3], 400);
    assert!(jammed.len() > 300);
    let held = surfaces
        .range(..at[3])
        .next_back()
        .expect("a frame before")
        .1
         .0[1];
    assert!(
        jammed.iter().all(|(_, u, _)| u[1] == held),
        "held at {held}: {:?}",
        jammed
            .iter()
            .filter(|(_, u, _)| u[1] != held)
            .map(|(k, u, _)| (*k, u[1]))
            .take(5)
            .collect::<Vec<_>>()
    );
    for (k, (u, e)) in &surfaces {
        let factor = if (at[4]..at[4] + 400).contains(k) {
            0.5
        } else {
            1.0
        };
        assert_eq!(e[0], factor * u[0], "aileron at frame {k}");
    }
    // The rudder drives to its maximum, 30°, at its rate limit of 120 °/s: 0.12° a frame.
    let runaway = frames_of(hard_over_at, 200);
    for w in runaway.windows(2) {
        let ((k0, u0, _), (k1, u1, _)) = (w[0], w[1]);
        // (Through the frames a loaded machine made it skip too: a step after one moves the
        // surfaces through each period since the last.)
        let want = (u0[2] + 0.12 * (k1 - k0) as f64).min(30.0);
        assert!(
            (u1[2] - want).abs() < 1e-9,
            "rudder at {k1} (after {k0}): {} against {want}",
            u1[2]
        );
    }
    assert!(runaway.last().expect("frames").1[2] > 10.0);
    assert!(surfaces
        .values()
        .all(|(u, e)| u.iter().chain(e).all(|x| x.is_finite())));

    // Each part said when its fault began and ended, at the frames the ticks said so.
    let said = |role| {
        events_of(&log, role, event_code::PART_FAULT)
            .into_iter()
            .map(|(k, _, text)| (k, text))
            .collect::<Vec<_>>()
    };
    let plant = said(NodeRole::Plant);
    let actuator = said(NodeRole::Actuator);
    let first_step_from = |k0: u64, steps: &std::collections::BTreeSet<u64>| {
        *steps.range(k0..).next().expect("a step")
    };
    for (i, (text, steps, events)) in [
        ("sensor q: stuck", &plant_steps, &plant),
        ("sensor p: bias", &plant_steps, &plant),
        ("sensor r: noise", &plant_steps, &plant),
    ]
    .into_iter()
    .enumerate()
    {
        let began = (first_step_from(at[i], steps), text.to_string());
        let ended = (first_step_from(at[i] + 400, steps), format!("{text} ended"));
        assert!(
            events.contains(&began) && events.contains(&ended),
            "{events:?}"
        );
    }
    for (text, from, n) in [
        ("surface elevator: jam", at[3], 400),
        ("surface aileron: loss", at[4], 400),
        ("surface rudder: hard_over", hard_over_at, 200),
    ] {
        let began = (first_step_from(from, &actuator_steps), text.to_string());
        let ended = (
            first_step_from(from + n, &actuator_steps),
            format!("{text} ended"),
        );
        assert!(
            actuator.contains(&began) && actuator.contains(&ended),
            "{actuator:?}"
        );
    }
    assert_eq!(
        (plant.len(), actuator.len()),
        (6, 6),
        "{plant:?} {actuator:?}"
    );
    let s = Summary::from_path(&log).expect("summary");
    let counted = |name: &str| {
        s.events
            .iter()
            .filter(|e| e.name == name)
            .map(|e| e.count)
            .sum::<u64>()
    };
    assert_eq!((counted("fault_injected"), counted("part_fault")), (6, 12));
    eprintln!(
        "part faults injected at frames {at:?} and {hard_over_at}: q stuck at {:.5} for {} \
         frames; p jumped {up:+.4} and {down:+.4}; r noise ×{ratio:.1}; rudder at {:.2}° after \
         200 ms",
        stuck[0],
        stuck.len(),
        runaway.last().expect("frames").1[2]
    );
}

/// scalar-ocm in real time for `seconds`, the controller (every 10 ms) warned of when it overran
/// 3 of its last 6 frames, with `on_late`.
fn overrun_watched(seconds: f64, on_late: &str) -> String {
    let scenario = realtime_with_command_timeout(seconds).replace(
        "rate_divider = 10         # 100 Hz control frame\n",
        &format!(
            "rate_divider = 10         # 100 Hz control frame\noverrun_warn_frames = 3\n{on_late}"
        ),
    );
    assert!(scenario.contains("overrun_warn_frames = 3"));
    scenario
}

/// The controller's frame reports: (frame done, overruns so far, frames skipped so far).
fn controller_reports(log: &Path) -> Vec<(u64, u64, u64)> {
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for r in reader.records() {
        if let aeroloop_schemas::record::Record::Heartbeat(hb) = r.expect("record").record {
            if hb.header.source == NodeRole::Controller as u16 && hb.frame_done != u64::MAX {
                out.push((hb.frame_done, hb.overruns, hb.frames_skipped));
            }
        }
    }
    out
}

#[test]
fn a_controller_that_keeps_overrunning_is_moved_to_a_slower_rate_group_and_keeps_up() {
    // Real time, 1 kHz, the controller every 10 ms. `aeroloop inject RUN controller slow:15ms`
    // makes each of its steps 15 ms long to the end of the run: each ends past its deadline (an
    // overrun) and the frame due meanwhile is skipped. With `on_late = "slower_rate"` and
    // `slower_rate_divider = 40` the scheduler moves it to a 40 ms rate group from its next frame
    // on — every tick from then says so, every process takes it up — and its core for that
    // period goes on warm: it steps every frame of its group (none skipped), and its consumers
    // expect its commands every 40 ms (a 20 ms group would leave a 15 ms step 5 ms of slack,
    // which a loaded CI machine eats: it skipped 11 of 100 frames there once). Each step still ends past its deadline — the base frame's,
    // which a 15 ms step cannot meet at any rate — so the move is latched and there is no
    // `node_back`. The same slowing with a warning only leaves it skipping every other frame to
    // the end: the measure of what the move buys.
    let dir = scratch("slower-rate");
    const SLOWER: u64 = 40;
    let slower = overrun_watched(
        4.0,
        &format!("on_late = \"slower_rate\"\nslower_rate_divider = {SLOWER}\n"),
    );
    let warned = overrun_watched(4.0, "");
    let mut runs = Vec::new();
    for (tag, scenario) in [("slwr", &slower), ("slww", &warned)] {
        let path = write(&dir, &format!("{tag}.toml"), scenario);
        let guard = RunGuard::realtime(tag);
        let log = dir.join(format!("{tag}.alog"));
        let child = spawn_ticking(&path, &guard.run, &log, 300_000);
        let said = inject_ok(&guard.run, "controller", "slow:15ms");
        let slow_at = number_after(&said, "recorded in the log at frame");
        flew_on(child, &guard.run);
        runs.push((log, slow_at));
    }
    let (log, slow_at) = &runs[0];
    let late = events_of(log, NodeRole::Scheduler, event_code::NODE_LATE);
    let degraded = events_of(log, NodeRole::Scheduler, event_code::NODE_DEGRADED);
    assert!(
        events_of(log, NodeRole::Scheduler, event_code::NODE_DECLARED_FAILED).is_empty(),
        "never declared failed"
    );
    assert_eq!(degraded.len(), 1, "once, latched: {degraded:?}");
    let (degraded_at, overran, what) = &degraded[0];
    let from: u64 = what
        .strip_prefix(&format!(
            "controller: slower group, every {SLOWER} frames from "
        ))
        .and_then(|f| f.parse().ok())
        .unwrap_or_else(|| panic!("{what:?}"));
    // Warned of, for its overruns, and moved at the same frame, after the slowing began; the
    // move takes effect at its next frame of the old group.
    assert!(*overran >= 3.0, "{overran}");
    assert!(
        late.iter()
            .any(|(k, _, t)| k == degraded_at && t.starts_with("controller: overran ")),
        "{late:?}"
    );
    assert!(degraded_at > slow_at && from > *degraded_at && from - degraded_at <= 10);
    assert!(from.is_multiple_of(10), "a frame of its 10-frame group");
    // Every tick from the move's frame on carries it; none before the decision.
    for (k, t) in ticks_of(log) {
        let carried = t.slowed_from[NodeRole::Controller as usize];
        if k > *degraded_at {
            assert_eq!(carried, from, "tick {k}");
        } else if k < *degraded_at {
            assert_eq!(carried, 0, "tick {k}");
        }
    }
    // The controller's steps from the move on are on the 40-frame grid, and after a settling
    // second it steps every one of them; its core went on warm, at 40 ms.
    let rate = events_of(log, NodeRole::Controller, event_code::RATE_CHANGED);
    assert_eq!(
        rate,
        [(
            from + SLOWER,
            SLOWER as f64 / 1000.0,
            "rate group changed: slower, warm".to_string()
        )]
    );
    let tel = telemetry(log);
    let after: Vec<u64> = tel
        .iter()
        .map(|(k, ..)| *k)
        .filter(|k| *k >= from && *k < 4000)
        .collect();
    assert!(
        after.iter().all(|k| (k - from).is_multiple_of(SLOWER)),
        "{after:?}"
    );
    let settled: Vec<u64> = after
        .iter()
        .copied()
        .filter(|k| *k >= from + 1000)
        .collect();
    let grid = (4000 - (from + 1000)).div_ceil(SLOWER);
    // Most of them: a shared machine makes a step miss its frame now and then (a clean-clone CI
    // run beside a build stepped 54 of 62), which the comparison below weighs against the run
    // that is not moved; this only says the slower grid is the one it flies.
    assert!(
        settled.len() as u64 * 4 >= grid * 3,
        "{} of {grid} slower frames stepped",
        settled.len()
    );
    // Warm: the weights went on across the move (within one update of those before it).
    let before = tel
        .iter()
        .rfind(|(k, ..)| *k < from + SLOWER)
        .expect("a step before");
    let first = tel
        .iter()
        .find(|(k, ..)| *k >= from + SLOWER)
        .expect("a step after");
    let one_update = tel
        .windows(2)
        .filter(|w| w[1].0 < from)
        .map(|w| (w[1].1 - w[0].1).abs())
        .fold(0.0_f64, f64::max);
    assert!(
        (first.1 - before.1).abs() <= 2.0 * one_update + 1e-12 && first.2,
        "‖Θ‖ {} → {} (one update ≤ {one_update})",
        before.1,
        first.1
    );
    // It keeps up: the frames skipped (and the overruns) of its last two seconds, moved and
    // merely warned of.
    let counted_over = |log: &Path, a: u64, b: u64| {
        let r = controller_reports(log);
        let at = |k: u64| {
            r.iter()
                .rfind(|(f, ..)| *f <= k)
                .map_or((0, 0), |(_, o, s)| (*o, *s))
        };
        let ((o0, s0), (o1, s1)) = (at(a), at(b));
        (o1 - o0, s1 - s0)
    };
    let (moved_overruns, moved_skipped) = counted_over(log, 2000, 4000);
    let (warned_log, _) = &runs[1];
    let (kept_overruns, kept_skipped) = counted_over(warned_log, 2000, 4000);
    // Warned of only, it skips every other of its 200 frames; moved, it keeps up, but for what
    // the machine's noise costs (at most a tenth of that).
    assert!(
        kept_skipped >= 50,
        "{kept_skipped} frames skipped without it"
    );
    assert!(
        moved_skipped * 10 <= kept_skipped,
        "{moved_skipped} frames skipped after the move, {kept_skipped} without it"
    );
    assert!(positions(log).iter().all(|(_, u)| u.is_finite()));
    eprintln!(
        "controller slowed to 15 ms steps at frame {slow_at}: warned of and moved at {degraded_at} \
         (+{}), every {SLOWER} frames from {from}; over frames 2000..4000 moved: {moved_skipped} frames \
         skipped, {moved_overruns} overruns; warned of only: {kept_skipped} skipped, \
         {kept_overruns} overruns",
        degraded_at - slow_at
    );
}
