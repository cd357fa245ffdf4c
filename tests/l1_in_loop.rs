//! Study 002's L1 adaptive controller flying `deploy/linear-l1.toml` (LQR-PI baseline on a linear
//! three-axis rate model, elevator and rudder losing effectiveness at 5 s) on the process group:
//! with L1 the rates follow the reference model much more closely than with the baseline alone,
//! the state tracks the predictor more closely as Γ grows, a multi-process run writes the same
//! records as an in-process one, and a broken design is refused at `check` with its key.
mod common;

use common::*;
use std::path::Path;

const FAILURE: &str = "at_s = 5.0, mode = { kind = \"loss_of_effectiveness\", factor = 0.1399 }";

/// RMS of the telemetry's `e` over samples with `from ≤ t < to`, and whether every one of them
/// had adaptation on.
fn rms_between(log: &Path, from: f64, to: f64) -> (f64, bool) {
    telemetry_error_rms(log, from, to, None)
}

fn scenario() -> String {
    let text = std::fs::read_to_string(root().join("deploy/linear-l1.toml")).expect("scenario");
    assert!(text.contains(FAILURE), "the failure changed");
    text
}

/// `text` with `from` replaced by `to` (checked to have happened).
fn with(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "`{from}` not in the scenario");
    text.replace(from, to)
}

#[test]
fn l1_tracks_better_than_the_baseline_after_the_effectiveness_loss() {
    let dir = scratch("l1-in-loop");
    let text = scenario();
    let l1 = run_ok(&dir, "l1", &text, &[]);
    let off = with(&text, "enable_at_s = 0.0", "enable_at_s = 1000.0");
    let baseline = run_ok(&dir, "baseline", &off, &["--in-process"]);
    let (l1_before, on) = rms_between(&l1, 0.0, 5.0);
    let (base_before, _) = rms_between(&baseline, 0.0, 5.0);
    let (l1_after, on_after) = rms_between(&l1, 5.0, 20.1);
    let (_, base_on) = rms_between(&baseline, 0.0, 20.1);
    let (base_after, _) = rms_between(&baseline, 5.0, 20.1);
    eprintln!(
        "RMS rate error vs the reference model, before the failure: L1 {l1_before:.3e}, baseline {base_before:.3e}; after: L1 {l1_after:.3e}, baseline {base_after:.3e} (ratio {:.1})",
        base_after / l1_after
    );
    assert!(on && on_after, "the L1 run adapts throughout");
    assert!(!base_on, "the baseline run never adapts");
    // The matched pitch-break-like term acts from the start; the failure adds to it.
    assert!(
        base_after > 3.0 * l1_after,
        "after: L1 {l1_after} vs baseline {base_after}"
    );
    assert!(
        base_before > 2.0 * l1_before,
        "before: L1 {l1_before} vs baseline {base_before}"
    );
    assert!(l1_after < 6e-3, "after: L1 {l1_after}");

    // The process group and one thread write the same records.
    let in_process = run_ok(&dir, "l1-in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&l1) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}

#[test]
fn in_the_loop_the_state_tracks_the_predictor_more_closely_with_a_larger_gamma() {
    let dir = scratch("l1-predictor");
    let text = with(
        &scenario(),
        "telemetry = \"reference\"",
        "telemetry = \"predictor\"",
    );
    let fast = run_ok(&dir, "gamma-1e5", &text, &["--in-process"]);
    let slow_text = with(&text, "gamma = 100000.0", "gamma = 1000.0");
    let slow = run_ok(&dir, "gamma-1e3", &slow_text, &["--in-process"]);
    // After the first doublet's transient.
    let (fast_err, _) = rms_between(&fast, 1.0, 20.1);
    let (slow_err, _) = rms_between(&slow, 1.0, 20.1);
    eprintln!(
        "RMS ‖x̂ − x‖ after 1 s: Γ = 1e3 {slow_err:.3e}, Γ = 1e5 {fast_err:.3e} (ratio {:.1})",
        slow_err / fast_err
    );
    // 100× Γ: Theorem 1's 1/√Γ suggests 10×; at least 4× is asserted.
    assert!(fast_err * 4.0 < slow_err, "{fast_err} vs {slow_err}");
}

#[test]
fn a_broken_l1_design_is_refused_at_check_with_its_key() {
    let dir = scratch("l1-bad");
    for (from, to, key) in [
        (
            "omega_lower = 0.1",
            "omega_lower = 0.0",
            "controller.l1.omega_lower",
        ),
        ("gamma = 100000.0", "gamma = -1.0", "controller.l1.gamma"),
        ("substeps = 4", "substeps = 0", "controller.l1.substeps"),
        // Four sub-steps per frame are too few for this Γ: the forward-Euler law is unstable.
        ("gamma = 100000.0", "gamma = 1.0e11", "controller.l1.gamma"),
        // The deploy's L_g = 3 with L_x = 6.92 holds (0.845); L_g = 100 does not.
        (
            "lipschitz = 3.0",
            "lipschitz = 100.0",
            "controller.l1.lipschitz",
        ),
        // So does the paper's k = 20 (‖G‖_L1 = 0.1615, 0.1615 · (3 + 6.92) = 1.60).
        (
            "k = [60.0, 60.0, 60.0]",
            "k = [20.0, 20.0, 20.0]",
            "controller.l1.lipschitz",
        ),
        // A weight-norm trip above the projection's reach (273.9) could never fire.
        (
            "max_weight_norm = 100.0",
            "max_weight_norm = 10000.0",
            "controller.l1.divergence.max_weight_norm",
        ),
        // C(s) unstable for ωk between 1.2 and 1.8: inside [0.1, 1.5] · 1 (k = 1).
        (
            "k = [60.0, 60.0, 60.0]\nfilter = { kind = \"first_order\" }",
            "k = [1.0, 1.0, 1.0]\nfilter = { kind = \"transfer_function\", num = [1.0, 1.0, 5.94], den = [1.0, 1.47, 1.47, 0.0] }",
            "controller.l1.filter",
        ),
        (
            "filter = { kind = \"first_order\" }",
            "filter = { kind = \"transfer_function\", num = [1.0, 0.0], den = [1.0, 0.0] }",
            "controller.l1.filter.num",
        ),
    ] {
        let text = with(&scenario(), from, to);
        let path = write(&dir, "bad.toml", &text);
        let out = aeroloop().arg("check").arg(&path).output().expect("check");
        assert_eq!(out.status.code(), Some(2), "{key}: {}", common::text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(key), "{key}: {err}");
    }
}
