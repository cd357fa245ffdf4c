//! Study 003's anti-windup MRAC (Karason & Annaswamy) on the process group: the slides'
//! first-order example (a_p = 0.6 unstable, |u| ≤ 5, |u̇| ≤ 10 /s through a surface set) flown by
//! `deploy/scalar-anti-windup.toml` and, with plain MRAC, `deploy/scalar-mrac-windup.toml`. The
//! anti-windup law keeps the gains and the state bounded and tracks after the doublets; plain MRAC
//! winds up and loses the plant. Multi-process and in-process records agree byte for byte, and a
//! broken copy of the scenario is refused at `check` with the key.
mod common;

use aeroloop_schemas::record::Record;
use common::*;
use std::path::Path;

/// What a log shows.
#[derive(Debug, Default)]
struct Measured {
    /// max ‖K‖_F over the telemetry.
    max_gain: f64,
    /// max |x| of the plant's sensor samples.
    max_x: f64,
    /// max |e| of the telemetry for t ≥ 35 s (the reference has rested since 31 s).
    tail_max_e: f64,
    /// max ‖Δu‖ for t ≥ 35 s.
    tail_delta_u: f64,
    /// adaptation_off events.
    adaptation_off: usize,
}

fn measure(log: &Path) -> Measured {
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    let mut m = Measured::default();
    for r in reader.records() {
        match r.expect("record").record {
            Record::ControllerTelemetry(t) => {
                let ts = t.header.sample_time_ns as f64 * 1e-9;
                m.max_gain = m.max_gain.max(t.theta_norm);
                if ts >= 35.0 {
                    m.tail_max_e = m.tail_max_e.max(t.e[0].abs());
                    m.tail_delta_u = m.tail_delta_u.max(t.u_ad_norm);
                }
            }
            Record::Sensors(s) => m.max_x = m.max_x.max(s.values()[0].abs()),
            Record::Event(e) if e.code == aeroloop_schemas::event_code::ADAPTATION_OFF => {
                m.adaptation_off += 1;
            }
            _ => {}
        }
    }
    m
}

#[test]
fn anti_windup_stays_bounded_where_plain_mrac_winds_up() {
    let dir = scratch("anti-windup");
    let aw_text =
        std::fs::read_to_string(root().join("deploy/scalar-anti-windup.toml")).expect("scenario");
    let plain_text =
        std::fs::read_to_string(root().join("deploy/scalar-mrac-windup.toml")).expect("scenario");
    // The two files differ only in the law's switch (and names and comments).
    let strip = |t: &str| -> String {
        t.lines()
            .filter(|l| {
                !l.starts_with('#') && !l.starts_with("name =") && !l.starts_with("anti_windup =")
            })
            .collect::<Vec<_>>()
            .join("\n")
    };
    assert_eq!(strip(&aw_text), strip(&plain_text));
    assert!(aw_text.contains("anti_windup = true") && plain_text.contains("anti_windup = false"));

    let aw_log = run_ok(&dir, "aw", &aw_text, &[]);
    let plain_log = run_ok(&dir, "plain", &plain_text, &[]);
    let (aw_rms, aw_on) = telemetry_error_rms(&aw_log, 0.0, 40.1, None);
    let (plain_rms, _) = telemetry_error_rms(&plain_log, 0.0, 40.1, None);
    let (aw, plain) = (measure(&aw_log), measure(&plain_log));
    eprintln!(
        "anti-windup: {aw:?}, RMS e {aw_rms:.4}\nplain MRAC: {plain:?}, RMS e {plain_rms:.4e}"
    );
    // The ideal gains k_x* = (a_m − a_p)/b = −1.6, k_r* = 1: ‖K*‖ = 1.89.
    let ideal = (1.6f64 * 1.6 + 1.0).sqrt();
    let attraction = 5.0 / 0.6; // |x| < u_max / a_p: the limited actuator can still recover
    assert!(aw_on && aw.adaptation_off == 0);
    assert!(aw.max_gain < 1.5 * ideal, "anti-windup ‖K‖ {}", aw.max_gain);
    assert!(aw.max_x < attraction, "anti-windup max |x| {}", aw.max_x);
    assert!(aw.tail_max_e < 0.05 && aw.tail_delta_u == 0.0, "{aw:?}");
    // Plain MRAC: the gains wind up (until the command trips adaptation off) and the plant escapes.
    assert_eq!(plain.adaptation_off, 1);
    // ... and the summary lists the trip among the faults and responses, said by the controller.
    let summary = aeroloop_runtime::log::Summary::from_path(&plain_log).expect("summary");
    let trips: Vec<&str> = summary
        .faults
        .iter()
        .filter(|f| f.name == "adaptation_off")
        .map(|f| f.source.as_str())
        .collect();
    assert_eq!(trips, ["controller"], "{:?}", summary.faults);
    assert!(
        plain.max_gain > 25.0 * ideal && plain.max_gain > 25.0 * aw.max_gain,
        "plain ‖K‖ {}",
        plain.max_gain
    );
    assert!(
        plain.max_x > 10.0 * attraction,
        "plain max |x| {}",
        plain.max_x
    );
    assert!(plain_rms > 100.0 * aw_rms);

    // Multi-process and in-process agree byte for byte.
    let in_process = run_ok(&dir, "aw-in-process", &aw_text, &["--in-process"]);
    assert!(
        record_bytes(&aw_log) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}

#[test]
fn a_broken_copy_is_refused_with_the_key() {
    let dir = scratch("anti-windup-bad");
    let text =
        std::fs::read_to_string(root().join("deploy/scalar-anti-windup.toml")).expect("scenario");
    for (from, to, key) in [
        ("gamma = 5.0", "gamma = -5.0", "controller.law.gamma"),
        ("gamma = 5.0", "gamma = 500.0", "controller.law.gamma"),
        ("u_max = [5.0]", "u_max = [-6.0]", "controller.law.u_max[0]"),
        (
            "a_m = [[-1.0]]",
            "a_m = [[1.0]]",
            "controller.law.reference.a_m",
        ),
    ] {
        assert!(text.contains(from), "the scenario no longer says `{from}`");
        let path = write(&dir, "bad.toml", &text.replace(from, to));
        let out = aeroloop().arg("check").arg(&path).output().expect("check");
        assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "{to}: {err}");
    }
}
