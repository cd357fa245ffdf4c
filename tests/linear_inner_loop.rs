//! Study 000's inner loop (reference model, PI + dynamic inversion, OCM augmentation) flying a
//! linear three-axis rate model through a surface set, on the process group: with adaptation the
//! loop recovers the reference-model tracking after the scheduled "[A] matrix" failure that the
//! baseline alone handles poorly.
mod common;

use common::*;
use std::path::Path;

/// RMS of the rate tracking error (every axis) with `from ≤ t < to`, and whether adaptation was
/// on throughout.
fn rms_between(log: &Path, from: f64, to: f64) -> (f64, bool) {
    telemetry_error_rms(log, from, to, None)
}

#[test]
fn ocm_recovers_tracking_after_the_a_matrix_failure() {
    let dir = scratch("linear-inner-loop");
    let text =
        std::fs::read_to_string(root().join("deploy/linear-3axis-ocm.toml")).expect("scenario");
    assert!(
        text.contains("changes = [{ t = 13.0,"),
        "the failure time changed"
    );
    let off_text = text.replace("enable_at_s = 0.0", "enable_at_s = 1000.0");
    assert_ne!(off_text, text);

    let ocm = run_ok(&dir, "ocm", &text, &[]);
    let baseline = run_ok(&dir, "baseline", &off_text, &[]);
    let (ocm_before, on) = rms_between(&ocm, 0.0, 13.0);
    let (base_before, off) = rms_between(&baseline, 0.0, 13.0);
    let (ocm_after, _) = rms_between(&ocm, 13.0, 40.1);
    let (base_after, _) = rms_between(&baseline, 13.0, 40.1);
    eprintln!("RMS rate error before the failure: OCM {ocm_before:.5}, baseline {base_before:.5}; after: OCM {ocm_after:.5}, baseline {base_after:.5} (ratio {:.2})", base_after / ocm_after);
    assert!(on, "the OCM run adapts throughout");
    let (_, base_ever_on) = rms_between(&baseline, 0.0, 40.1);
    assert!(!off && !base_ever_on, "the baseline run never adapts");
    // Healthy, the inversion of the exact model tracks the reference model closely either way.
    assert!(
        ocm_before < 0.01 && base_before < 0.01,
        "before: {ocm_before}, {base_before}"
    );
    // After the failure the baseline alone degrades; the augmentation recovers most of it.
    assert!(
        base_after > 1.8 * ocm_after,
        "after: OCM {ocm_after} vs baseline {base_after}"
    );
    assert!(ocm_after < 0.05);

    // Multi-process and in-process agree on this loop too.
    let in_process = run_ok(&dir, "ocm-in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&ocm) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}

#[test]
fn a_mismatched_controller_period_is_refused() {
    let dir = scratch("linear-inner-loop-bad");
    let text = std::fs::read_to_string(root().join("deploy/linear-3axis-ocm.toml"))
        .expect("scenario")
        .replace("period_s = 0.01", "period_s = 0.02");
    let path = write(&dir, "bad.toml", &text);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("controller.inner_loop.period_s"), "{err}");
}
