//! Study 003's networked control system (deploy/ncs-sampling-switch.toml): the estimator and the
//! controller switch from 1 ms to 10 ms mid-run, with a known plus an unknown delay on the links
//! and the airframe's pitch break at the same instant. The fixed controller (the LQR baseline)
//! degrades; the adaptive one (OCM augmentation) keeps following. The switch is at the scheduled
//! tick, the delays are what the links say, and multi-process records equal in-process ones.
mod common;

use aeroloop_schemas::record::Record;
use aeroloop_schemas::{event_code, link_status, NodeRole, Topic};
use common::*;
use std::path::Path;

/// The frames of every `RATE_CHANGED` event, by source.
fn rate_changes(log: &Path) -> Vec<(u16, u64)> {
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::Event(ev) = e.expect("record").record {
            if ev.code == event_code::RATE_CHANGED {
                out.push((ev.header.source, ev.header.frame));
            }
        }
    }
    out
}

/// The frames of the estimator's samples.
fn estimate_frames(log: &Path) -> Vec<u64> {
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::Estimate(s) = e.expect("record").record {
            out.push(s.header.frame);
        }
    }
    out
}

/// The realised delays (ticks) of newly released frames on the link of `topic` into `consumer`.
fn delays(log: &Path, topic: Topic, consumer: NodeRole) -> Vec<u64> {
    link_of(log, topic, consumer)
        .into_iter()
        .filter(|(_, l)| l.status == link_status::NEW)
        .map(|(_, l)| l.delay_ticks)
        .collect()
}

#[test]
fn after_the_sampling_switch_the_fixed_controller_degrades_and_the_adaptive_one_keeps_following() {
    let dir = scratch("ncs");
    let text =
        std::fs::read_to_string(root().join("deploy/ncs-sampling-switch.toml")).expect("deploy");
    assert!(
        text.contains("rate_schedule = [{ at_s = 10.0, rate_divider = 10 }]")
            && text.contains("changes = [{ t = 10.0,"),
        "the switch and the pitch break are at 10 s"
    );
    let cut = text
        .find("[controller.augmentation.law]")
        .expect("an augmentation table");
    let links = text.find("\n[[link]]").expect("the links");
    assert!(links > cut, "the links follow the augmentation");
    let fixed_text = format!("{}{}", &text[..cut], &text[links..]);

    let adaptive = run_ok(&dir, "adaptive", &text, &[]);
    let fixed = run_ok(&dir, "fixed", &fixed_text, &[]);
    // Entry 1 of e is the pitch-rate error q_m − q.
    let (a_before, on) = telemetry_error_rms(&adaptive, 0.0, 10.0, Some(1));
    let (f_before, _) = telemetry_error_rms(&fixed, 0.0, 10.0, Some(1));
    let (a_after, _) = telemetry_error_rms(&adaptive, 10.0, 30.1, Some(1));
    let (f_after, _) = telemetry_error_rms(&fixed, 10.0, 30.1, Some(1));
    eprintln!(
        "RMS q error, 1 ms before 10 s: adaptive {a_before:.5}, fixed {f_before:.5} rad/s; \
         10 ms after: adaptive {a_after:.5}, fixed {f_after:.5} (fixed ÷ adaptive {:.2}; \
         fixed after ÷ before {:.1}, adaptive {:.1})",
        f_after / a_after,
        f_after / f_before,
        a_after / a_before
    );
    assert!(on, "the adaptive run adapts");
    // Before the switch both follow the nominal closed loop closely.
    assert!(
        a_before < 0.005 && f_before < 0.005,
        "{a_before}, {f_before}"
    );
    // After it the fixed controller degrades by an order of magnitude; the adaptive one keeps
    // following, several times closer.
    assert!(f_after > 10.0 * f_before, "fixed: {f_after} vs {f_before}");
    assert!(
        a_after * 3.0 < f_after,
        "adaptive {a_after} vs fixed {f_after}"
    );

    // What drives the fixed controller's loss is the airframe change, not the sampling: the
    // same switch and delays without the pitch break leave the LQR loop as good as before (it
    // tolerates 10 ms and 5 ms: its crossover is slow). Said here so the claim is not read as more.
    let no_break = fixed_text.replace(
        "changes = [{ t = 10.0, delta_a = [[0.0, 0.0], [4.0, 0.0]] }]\n",
        "",
    );
    assert_ne!(no_break, fixed_text);
    let fixed_switch_only = run_ok(&dir, "fixed-switch-only", &no_break, &["--in-process"]);
    let (s_after, _) = telemetry_error_rms(&fixed_switch_only, 10.0, 30.1, Some(1));
    eprintln!("fixed, the switch and delays alone: RMS q error after 10 s {s_after:.5} rad/s");
    assert!(s_after < 3.0 * f_before, "{s_after} vs {f_before}");

    // The switch is at tick 10000 (10.0 s on the 1 ms tick): the controller's period-designed
    // core switches cold there, with its event; the estimator publishes every tick before it
    // and every 10th tick from it on.
    assert_eq!(
        rate_changes(&adaptive),
        [(NodeRole::Controller as u16, 10_000)],
        "one cold switch, the controller's, at tick 10000"
    );
    let estimates = estimate_frames(&adaptive);
    assert!(estimates
        .iter()
        .filter(|f| **f < 10_000)
        .eq((0..10_000).collect::<Vec<u64>>().iter()));
    let after: Vec<u64> = estimates.iter().copied().filter(|f| *f >= 10_000).collect();
    assert!(
        !after.is_empty() && after.iter().all(|f| f % 10 == 0),
        "{:?}",
        &after[..after.len().min(5)]
    );
    assert_eq!(after.len(), (10_000..=30_000).step_by(10).count());
    // The estimate reaches the controller 2 ms (known) + U(0, 3) ms (unknown) late, rounded up
    // to whole ticks: 2..=5 ticks, each value seen.
    let d = delays(&adaptive, Topic::Estimate, NodeRole::Controller);
    assert!(d.len() > 1000, "{} releases", d.len());
    assert!(d.iter().all(|t| (2..=5).contains(t)), "{:?}", &d[..20]);
    for t in 3..=5 {
        assert!(d.contains(&t), "a delay of {t} ticks occurs");
    }
    assert!(
        delays(&adaptive, Topic::ActuatorCommand, NodeRole::Actuator)
            .iter()
            .all(|t| *t == 1),
        "the command link's known 1 ms"
    );

    let in_process = run_ok(&dir, "adaptive-in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&adaptive) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}
