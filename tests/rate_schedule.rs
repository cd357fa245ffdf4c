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
