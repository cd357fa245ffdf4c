//! A node's rate group changes mid-run (`[nodes.<role>] rate_schedule`): the controller of
//! linear-l1 switches from 1 ms to 10 ms at a scheduled time between two ticks, so the change
//! takes effect at the next tick; the log shows its samples every tick before and every 10th tick
//! after, counted from the change tick, the L1 core switched cold with a `RATE_CHANGED` event,
//! and multi-process records equal in-process ones byte for byte.
mod common;

use aeroloop_schemas::record::Record;
use aeroloop_schemas::{event_code, NodeRole};
use common::*;
use std::path::Path;

/// The frames of the controller's commands and of its `RATE_CHANGED` events (with their values).
fn controller_frames(log: &Path) -> (Vec<u64>, Vec<(u64, f64)>) {
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    let (mut commands, mut changes) = (Vec::new(), Vec::new());
    for e in reader.records() {
        match e.expect("record").record {
            Record::ActuatorCommand(c) => commands.push(c.header.frame),
            Record::Event(ev) if ev.code == event_code::RATE_CHANGED => {
                assert_eq!(ev.header.source, NodeRole::Controller as u16);
                changes.push((ev.header.frame, ev.value));
            }
            _ => {}
        }
    }
    (commands, changes)
}

#[test]
fn the_controller_switches_from_1_ms_to_10_ms_at_the_scheduled_tick() {
    let dir = scratch("rate-schedule");
    let text = std::fs::read_to_string(root().join("deploy/linear-l1.toml")).expect("deploy");
    let from = "duration_s = 20.0";
    assert!(text.contains(from), "linear-l1 no longer says `{from}`");
    // 1.0003 s lies between ticks 1000 and 1001: the change is at tick 1001.
    let text = format!(
        "{}\n[nodes.controller]\nrate_schedule = [{{ at_s = 1.0003, rate_divider = 10 }}]\n",
        text.replace(from, "duration_s = 2.0")
    );
    let log = run_ok(&dir, "switch", &text, &[]);
    let (commands, changes) = controller_frames(&log);
    let expected: Vec<u64> = (0..=1000)
        .chain((1001..2000).step_by(10))
        .chain([2000])
        .collect();
    assert_eq!(
        commands, expected,
        "every tick before, every 10th from tick 1001 after"
    );
    assert_eq!(changes.len(), 1, "one cold switch: {changes:?}");
    assert_eq!(changes[0].0, 1001);
    assert!(
        (changes[0].1 - 0.01).abs() < 1e-12,
        "the new period: {changes:?}"
    );

    let in_process = run_ok(&dir, "switch-in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&log) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}

/// `aeroloop check` of `text`, written to `dir/name.toml`: exit code and stderr.
fn check(dir: &Path, name: &str, text: &str) -> (Option<i32>, String) {
    let path = write(dir, &format!("{name}.toml"), text);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn nodes_scheduled_together_are_checked_together() {
    // A MIAC controller must run at the period its model is identified at: scheduling the
    // estimator and the controller to 40 ms at the same instant is a valid design, the controller
    // alone is refused at its schedule entry, naming the estimator's period.
    let dir = scratch("rate-schedule-together");
    let text = std::fs::read_to_string(root().join("deploy/linear-miac-rst.toml")).expect("deploy");
    assert!(
        !text.contains("[nodes."),
        "linear-miac-rst has no [nodes.*] tables of its own"
    );
    let step = "rate_schedule = [{ at_s = 10.0, rate_divider = 2 }]";
    let together = format!("{text}\n[nodes.estimator]\n{step}\n[nodes.controller]\n{step}\n");
    let (code, err) = check(&dir, "together", &together);
    assert_eq!(code, Some(0), "{err}");
    let alone = format!("{text}\n[nodes.controller]\n{step}\n");
    let (code, err) = check(&dir, "alone", &alone);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains("nodes.controller.rate_schedule[0].rate_divider")
            && err.contains("identified every 0.02 s"),
        "{err}"
    );
    // The pair flies through the switch: both publish every other tick from tick 500 (10 s at
    // 50 Hz), the controller's core switched cold there.
    let log = run_ok(&dir, "together-run", &together, &["--in-process"]);
    let (commands, changes) = controller_frames(&log);
    assert_eq!(changes.len(), 1, "{changes:?}");
    assert_eq!(changes[0].0, 500);
    assert!(commands.iter().filter(|f| **f >= 500).all(|f| f % 2 == 0));
}

#[test]
fn the_inner_loop_is_rebuilt_at_its_scheduled_period() {
    // Study 000's inner loop states its design period (inner_loop.period_s = 0.01); scheduled to
    // 20 ms at 10 s it is designed again at 20 ms, not refused for the first period's value.
    let dir = scratch("rate-schedule-inner-loop");
    let text =
        std::fs::read_to_string(root().join("deploy/linear-3axis-ocm.toml")).expect("deploy");
    let from = "rate_divider = 10         # the 100 Hz control frame of study 000";
    assert!(
        text.contains(from),
        "linear-3axis-ocm's controller divider line changed"
    );
    let scheduled = text.replace(
        from,
        "rate_divider = 10\nrate_schedule = [{ at_s = 10.0, rate_divider = 20 }]",
    );
    let (code, err) = check(&dir, "inner-loop", &scheduled);
    assert_eq!(code, Some(0), "{err}");
    let log = run_ok(&dir, "inner-loop-run", &scheduled, &["--in-process"]);
    let (commands, changes) = controller_frames(&log);
    assert_eq!(
        changes,
        [(10_000, 0.02)],
        "a cold switch to 20 ms at tick 10000"
    );
    let after: Vec<u64> = commands.iter().copied().filter(|f| *f >= 10_000).collect();
    assert!(
        after.windows(2).all(|w| w[1] - w[0] == 20),
        "every 20th tick"
    );
}
