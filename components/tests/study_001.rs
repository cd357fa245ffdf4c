//! Study 001's scalar benchmark, closed loop through the `StepCore` interface for 100 s:
//! the paper's claims, asserted on measured numbers.
//!
//! Measured (dt = 1 ms everywhere; `g` is the adaptive law's input gain):
//!
//! | variant              | g  | RMS e  | max|u_c| 0–10 s | TV(u_c) 100 s |
//! |----------------------|----|--------|------------------|---------------|
//! | slow-actuator OCM    | b₁ | 0.0167 | 5.36             | 233           |
//! | slow-actuator MRAC   | b₁ | 0.0129 | 5.36             | 226           |
//! | unmodified OCM       | b₁ | 0.156  | 1.26             | 84.5          |
//! | slow-actuator OCM    | b  | 0.0288 | 5.39             | 253           |
//! | slow-actuator MRAC   | b  | 0.0495 | 12.2             | 654           |
//! | unmodified OCM       | b  | 0.143  | 1.39             | 89.7          |
//!
//! With the controller and estimator at 100 Hz (plant and actuator at 1 kHz) every number moves
//! by a few percent at most.
mod common;
use aeroloop_components::{AdaptiveLaw, CommandForm, LawGain};
use common::{controller, Loop, DT};

/// Frames of a 100 s run at 1 kHz.
const FRAMES: u64 = 100_000;

#[derive(Debug, Default, Clone, Copy)]
struct Metrics {
    /// RMS of e = x_m − x over the run.
    rms_e: f64,
    /// Max |e| over the run.
    max_e: f64,
    /// Max |u_c| over the first 10 s.
    max_uc_10s: f64,
    /// Max |u_c| over the run.
    max_uc: f64,
    /// Total variation Σ|u_c,k − u_c,k−1| over the first 10 s.
    tv_uc_10s: f64,
    /// Total variation of u_c over the run.
    tv_uc: f64,
}

/// Runs the loop for 100 s; the controller runs every `control_every`-th millisecond.
fn simulate(command: CommandForm, law: AdaptiveLaw, gain: LawGain, control_every: u64) -> Metrics {
    let mut lp = Loop::new(&controller(command, law, gain), control_every);
    let mut m = Metrics::default();
    let (mut sum_e2, mut n, mut prev) = (0.0, 0u32, None::<f64>);
    for k in 0..FRAMES {
        let Some((u_c, e)) = lp.tick() else {
            continue;
        };
        let first_10s = (k as f64) * DT < 10.0;
        sum_e2 += e * e;
        n += 1;
        m.max_e = m.max_e.max(e.abs());
        m.max_uc = m.max_uc.max(u_c.abs());
        let dv = prev.map_or(0.0, |p: f64| (u_c - p).abs());
        m.tv_uc += dv;
        if first_10s {
            m.max_uc_10s = m.max_uc_10s.max(u_c.abs());
            m.tv_uc_10s += dv;
        }
        prev = Some(u_c);
    }
    assert!(n > 0, "the controller never produced a command");
    m.rms_e = (sum_e2 / f64::from(n)).sqrt();
    eprintln!(
        "{command:?} {law:?} g={gain:?} controller every {control_every} ms: \
         RMS e {:.4}, max|e| {:.4}, max|u_c| 0-10 s {:.3}, max|u_c| {:.3}, \
         TV(u_c) 0-10 s {:.1}, TV(u_c) {:.1}",
        m.rms_e, m.max_e, m.max_uc_10s, m.max_uc, m.tv_uc_10s, m.tv_uc
    );
    m
}

/// The three variants of the study at one law input gain and controller rate.
struct Variants {
    slow_ocm: Metrics,
    slow_mrac: Metrics,
    unmodified_ocm: Metrics,
}

fn variants(gain: LawGain, control_every: u64) -> Variants {
    Variants {
        slow_ocm: simulate(
            CommandForm::SlowActuator,
            AdaptiveLaw::Ocm,
            gain,
            control_every,
        ),
        slow_mrac: simulate(
            CommandForm::SlowActuator,
            AdaptiveLaw::Mrac,
            gain,
            control_every,
        ),
        unmodified_ocm: simulate(
            CommandForm::Unmodified,
            AdaptiveLaw::Ocm,
            gain,
            control_every,
        ),
    }
}

/// Claims (1) and (2), which hold for either law input gain.
fn assert_tracking_claims(v: &Variants) {
    // (1) The slow-actuator OCM tracks the reference model. The steady reference-model response
    // to r = sin t has amplitude 1/√26 ≈ 0.196 (RMS ≈ 0.139); measured RMS e is 0.017 (g = b₁)
    // and 0.029 (g = b). The bound 0.04 keeps a margin of 1.4× over the worse form and is still
    // under a third of the reference-model RMS, far below the unmodified command's ~0.15.
    assert!(
        v.slow_ocm.rms_e < 0.04,
        "slow OCM RMS e {}",
        v.slow_ocm.rms_e
    );
    assert!(
        v.slow_ocm.max_e < 0.15,
        "slow OCM max |e| {}",
        v.slow_ocm.max_e
    );
    // (2) With the unmodified command the plant cannot follow: measured ratio 9.4 (b₁), 5.0 (b).
    let ratio = v.unmodified_ocm.rms_e / v.slow_ocm.rms_e;
    assert!(ratio > 3.0, "unmodified / slow RMS e ratio {ratio}");
}

#[test]
fn with_g_b_the_study_claims_hold_and_mrac_has_the_larger_transient() {
    let v = variants(LawGain::B, 1);
    assert_tracking_claims(&v);
    // (3) MRAC with the same Γ: larger initial control transient and more control activity.
    // Measured: max|u_c| over 0-10 s 12.2 vs 5.39 (×2.26), TV(u_c) over 0-10 s 123 vs 35 (×3.5),
    // over the run 654 vs 253 (×2.6). Bounds at about 3/4 of the measured ratios.
    let peak = v.slow_mrac.max_uc_10s / v.slow_ocm.max_uc_10s;
    let tv_10s = v.slow_mrac.tv_uc_10s / v.slow_ocm.tv_uc_10s;
    let tv = v.slow_mrac.tv_uc / v.slow_ocm.tv_uc;
    assert!(peak > 1.7, "MRAC/OCM max|u_c| 0-10 s ratio {peak}");
    assert!(tv_10s > 2.5, "MRAC/OCM TV(u_c) 0-10 s ratio {tv_10s}");
    assert!(tv > 2.0, "MRAC/OCM TV(u_c) ratio {tv}");
}

#[test]
fn with_g_b1_the_tracking_claims_hold_but_mrac_and_ocm_look_alike() {
    let v = variants(LawGain::B1, 1);
    assert_tracking_claims(&v);
    // The digest's warning, measured: with g = b₁ = ελb/a = 0.1 the effective adaptive gain is
    // Γ·g ≈ 100 and the OCM term (∝ g²) is 100× weaker, so the two laws' commands differ by well
    // under 5 %: claim (3) is not visible in this form (measured peak ratio 1.001, TV ratio 0.97).
    let peak = v.slow_mrac.max_uc_10s / v.slow_ocm.max_uc_10s;
    let tv = v.slow_mrac.tv_uc / v.slow_ocm.tv_uc;
    assert!(
        (peak - 1.0).abs() < 0.05,
        "MRAC/OCM max|u_c| 0-10 s ratio {peak}"
    );
    assert!((tv - 1.0).abs() < 0.1, "MRAC/OCM TV(u_c) ratio {tv}");
}

#[test]
fn a_100_hz_controller_keeps_every_claim() {
    // The deploy layout: plant and actuator at 1 kHz, estimator and controller every 10th tick.
    let fast = variants(LawGain::B, 1);
    let slow = variants(LawGain::B, 10);
    assert_tracking_claims(&slow);
    let peak = slow.slow_mrac.max_uc_10s / slow.slow_ocm.max_uc_10s;
    assert!(
        peak > 1.7,
        "MRAC/OCM max|u_c| 0-10 s ratio at 100 Hz {peak}"
    );
    // OCM's numbers at 100 Hz are within 5 % of those at 1 kHz (measured: ≤ 1.5 %).
    let close = |a: f64, b: f64| (a / b - 1.0).abs() < 0.05;
    assert!(close(slow.slow_ocm.rms_e, fast.slow_ocm.rms_e));
    assert!(close(slow.slow_ocm.max_uc_10s, fast.slow_ocm.max_uc_10s));
    assert!(close(slow.slow_ocm.tv_uc, fast.slow_ocm.tv_uc));
}
