//! The full-state loop (`[controller] kind = "state_loop"`): study 002's LQR-with-integral-action
//! baseline on the F-16 short period, with and without OCM augmentation, on the process group.
//! After the scheduled pitch break the baseline alone degrades and the augmentation recovers most
//! of the tracking; multi-process and in-process records agree; a Γ forward Euler cannot
//! integrate at the controller period is refused at `check`.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use common::*;
use std::path::Path;

/// The largest |α| the plant reported (sensor entry 0).
fn max_alpha(log: &Path) -> f64 {
    let mut reader = LogReader::open(log).expect("log");
    let mut max = 0.0_f64;
    for e in reader.records() {
        if let Record::Sensors(s) = e.expect("record").record {
            max = max.max(s.y[0].abs());
        }
    }
    max
}

#[test]
fn ocm_on_the_lqr_baseline_recovers_tracking_after_the_pitch_break() {
    let dir = scratch("state-loop");
    let text = std::fs::read_to_string(root().join("deploy/linear-lqr-ocm.toml")).expect("deploy");
    assert!(
        text.contains("changes = [{ t = 10.0,"),
        "the failure time changed"
    );
    let cut = text
        .find("[controller.augmentation.law]")
        .expect("an augmentation table");
    let baseline_text = &text[..cut];

    let ocm = run_ok(&dir, "ocm", &text, &[]);
    let baseline = run_ok(&dir, "baseline", baseline_text, &[]);
    // Entry 1 of e is the pitch-rate error q_m − q (0: α, 2: the integral).
    let (ocm_before, on) = telemetry_error_rms(&ocm, 0.0, 10.0, Some(1));
    let (base_before, _) = telemetry_error_rms(&baseline, 0.0, 10.0, Some(1));
    let (ocm_after, _) = telemetry_error_rms(&ocm, 10.0, 30.1, Some(1));
    let (base_after, _) = telemetry_error_rms(&baseline, 10.0, 30.1, Some(1));
    let (_, base_on) = telemetry_error_rms(&baseline, 0.0, 30.1, Some(1));
    let (alpha_ocm, alpha_base) = (max_alpha(&ocm), max_alpha(&baseline));
    eprintln!(
        "RMS q error before the pitch break: OCM {ocm_before:.5}, baseline {base_before:.5} rad/s; \
         after: OCM {ocm_after:.5}, baseline {base_after:.5} (ratio {:.2}); max |α| OCM {alpha_ocm:.4}, \
         baseline {alpha_base:.4} rad",
        base_after / ocm_after
    );
    assert!(on, "the OCM run adapts throughout");
    assert!(!base_on, "the baseline run has no augmentation");
    // Healthy, both follow the nominal closed loop (the reference model) closely.
    assert!(
        ocm_before < 0.005 && base_before < 0.005,
        "{ocm_before}, {base_before}"
    );
    // After the break the baseline alone degrades by an order of magnitude; OCM recovers most.
    assert!(
        base_after > 20.0 * base_before,
        "{base_after} vs {base_before}"
    );
    assert!(
        base_after > 3.0 * ocm_after,
        "OCM {ocm_after} vs baseline {base_after}"
    );
    assert!(
        alpha_ocm < 0.5 * alpha_base,
        "max |α| {alpha_ocm} vs {alpha_base}"
    );

    let in_process = run_ok(&dir, "ocm-in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&ocm) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}

#[test]
fn a_gamma_too_large_for_the_controller_period_is_refused_at_check() {
    let dir = scratch("state-loop-bad");
    let text = std::fs::read_to_string(root().join("deploy/linear-lqr-ocm.toml"))
        .expect("deploy")
        .replace("gamma = 100.0", "gamma = 100000.0");
    let path = write(&dir, "bad.toml", &text);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("controller.augmentation.law.gamma") && err.contains("forward-Euler"),
        "{err}"
    );
    // A state-feedback gain that does not stabilise the design plant (q̇ = … + (−1.08 + 0.18·20) q)
    // names `baseline.k`.
    let sf = std::fs::read_to_string(root().join("deploy/linear-lqr-ocm.toml"))
        .expect("deploy")
        .replace(
            "kind = \"lqr_integral\"",
            "kind = \"state_feedback\"\nk = [[0.0, 20.0]]\nk_r = [[1.0]]",
        );
    let sf = sf
        .replace("c = [[0.0, 1.0]]                                      # integrate the pitch-rate error\n", "")
        .replace("q = [[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 100.0]]\nr = [[1.0]]\n", "");
    let sf = &sf[..sf
        .find("[controller.augmentation.law]")
        .expect("augmentation")];
    let path = write(&dir, "sf.toml", sf);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    assert!(
        err.contains("controller.baseline.k:") || err.contains("controller.baseline.k "),
        "{err}"
    );
}
