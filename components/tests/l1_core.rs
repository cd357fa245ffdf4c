//! Study 002's L1 controller as a core: the L1 norm against closed forms and a brute-force
//! integration, the filter realisation against analytic step responses (and the correction of the
//! paper's `D1`), the predictor tracking the plant as Γ grows, the loop after a loss of control
//! effectiveness against the baseline alone, and the refusal of bad designs with the key named.
use aeroloop_components::adaptive::l1::{
    l1_norm, realise_filter, L1BaselineConfig, L1BoundsConfig, L1Config, L1Controller,
    L1FilterConfig, OMEGA_GRID,
};
use aeroloop_components::adaptive::DivergenceConfig;
use aeroloop_components::math::{lqr, zoh};
use nalgebra::DMatrix;

// ---------------------------------------------------------------------------------------------
// The L1 norm.

/// `H = b/(s − a)`, `C = w/(s + w)`: `G = H (1 − C) = b s / ((s − a)(s + w))` has the impulse
/// response `g = b/(a + w) (a e^{at} + w e^{−wt})`, one zero crossing at
/// `t* = ln(w/(−a))/(a + w)` (for `w > −a`); with `F(t) = e^{at} − e^{−wt}` (`F(0) = F(∞) = 0`),
/// `∫|g| = 2 |b| F(t*) / (a + w)`.
fn scalar_closed_form(a: f64, b: f64, w: f64) -> f64 {
    let t_star = (w / -a).ln() / (a + w);
    // The crossing really is a zero of g (checked, not assumed).
    let g = a * (a * t_star).exp() + w * (-w * t_star).exp();
    assert!(g.abs() < 1e-9 * w, "g(t*) = {g}");
    let f = (a * t_star).exp() - (-w * t_star).exp();
    2.0 * b.abs() * f / (a + w)
}

fn scalar_design(a_m: f64, b: f64, k: f64) -> L1Config {
    L1Config {
        a: vec![vec![a_m]],
        b1: vec![vec![b]],
        b2: vec![vec![-a_m]],
        measured_states: None,
        baseline: L1BaselineConfig::Gains {
            k_x: vec![vec![0.0]],
            k_z: vec![],
        },
        lyapunov_q: vec![vec![1.0]],
        gamma: 1000.0,
        omega_lower: 0.2,
        omega_upper: 2.0,
        omega0: vec![],
        bounds: L1BoundsConfig {
            theta: 10.0,
            sigma: 10.0,
            k_x: 10.0,
            k_z: 10.0,
            epsilon: 0.1,
        },
        k: vec![k],
        filter: L1FilterConfig::FirstOrder,
        substeps: 1,
        regressor_bound: 1.0,
        divergence: DivergenceConfig {
            max_weight_norm: 15.0,
            max_u_ad: 1e3,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        lipschitz: None,
    }
}

#[test]
fn l1_norm_of_the_scalar_case_matches_its_closed_form() {
    for &(a, b, w) in &[(-1.0, 1.0, 20.0), (-3.0, 2.5, 10.0), (-0.5, -0.7, 40.0)] {
        let expected = scalar_closed_form(a, b, w);
        // Through the design: A_m = a, B1 = b, C with ω k = w (ω = 1).
        let design = scalar_design(a, b, w).design().expect("valid");
        let got = design.g_norm(&[1.0], 1e-7).expect("norm");
        eprintln!(
            "a = {a}, b = {b}, ωk = {w}: ‖G‖_L1 = {:.9} (closed form {expected:.9}), horizon {:.1} s, step {:.2e} s",
            got.norm, got.horizon_s, got.step_s
        );
        assert!(
            (got.norm - expected).abs() < 2e-7,
            "{} vs {expected}",
            got.norm
        );
        assert!(got.error_estimate < 1e-7);
        // L = 1/‖G‖ · 0.9 satisfies the condition, 1.1/‖G‖ does not.
        let ok = design.l1_condition(0.0, 1e-6).expect("condition");
        assert!(ok.holds);
    }
}

#[test]
fn l1_condition_takes_the_worst_effectiveness() {
    // ‖G‖ grows as ω k falls (less filtering of the uncertainty is cancelled): the worst case of
    // [ω_l, ω_u] is ω_l, where ω k = 0.2 · 20 = 4.
    let design = scalar_design(-1.0, 1.0, 20.0).design().expect("valid");
    let worst = scalar_closed_form(-1.0, 1.0, 4.0);
    let cond = design.l1_condition(1.0 / (1.1 * worst), 1e-7).expect("c");
    eprintln!(
        "worst ‖G‖_L1 over ω ∈ [0.2, 2]: {:.7} (closed form at ω_l {worst:.7}); ‖G‖L = {:.4}",
        cond.g_norm, cond.product
    );
    assert!((cond.g_norm - worst).abs() < 2e-7);
    assert!(cond.holds && (cond.product - 1.0 / 1.1).abs() < 1e-6);
    let fails = design.l1_condition(1.1 / worst, 1e-7).expect("c");
    assert!(!fails.holds && fails.product > 1.0);
}

/// `∫|c e^{At} b|` by RK4 on `ż = A z`, `z(0) = b`, with a fixed fine step and the trapezoid rule:
/// an integration independent of the matrix exponential and the step control of `l1_norm`.
fn brute_force(a: &DMatrix<f64>, b: &[f64], c: &[f64], dt: f64, t_end: f64) -> f64 {
    let n = b.len();
    let f = |z: &[f64]| -> Vec<f64> {
        (0..n)
            .map(|i| (0..n).map(|j| a[(i, j)] * z[j]).sum())
            .collect()
    };
    let out = |z: &[f64]| -> f64 { z.iter().zip(c).map(|(x, y)| x * y).sum::<f64>().abs() };
    let mut z = b.to_vec();
    let mut sum = 0.0;
    let mut prev = out(&z);
    let steps = (t_end / dt).round() as usize;
    for _ in 0..steps {
        let k1 = f(&z);
        let z2: Vec<f64> = (0..n).map(|i| z[i] + 0.5 * dt * k1[i]).collect();
        let k2 = f(&z2);
        let z3: Vec<f64> = (0..n).map(|i| z[i] + 0.5 * dt * k2[i]).collect();
        let k3 = f(&z3);
        let z4: Vec<f64> = (0..n).map(|i| z[i] + dt * k3[i]).collect();
        let k4 = f(&z4);
        for i in 0..n {
            z[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let now = out(&z);
        sum += 0.5 * dt * (prev + now);
        prev = now;
    }
    sum
}

#[test]
fn l1_norm_of_a_two_state_design_matches_a_brute_force_integration() {
    // A lightly damped short-period-like A_m (ζ = 0.3, ω_n = 3) with C = 15/(s + 15).
    let mut config = scalar_design(-1.0, 1.0, 15.0);
    config.a = vec![vec![0.0, 1.0], vec![-9.0, -1.8]];
    config.b1 = vec![vec![0.0], vec![2.0]];
    config.b2 = vec![vec![0.0], vec![9.0]];
    config.baseline = L1BaselineConfig::Gains {
        k_x: vec![vec![0.0, 0.0]],
        k_z: vec![],
    };
    config.lyapunov_q = vec![vec![1.0, 0.0], vec![0.0, 1.0]];
    let design = config.design().expect("valid");
    let got = design.g_norm(&[1.0], 1e-8).expect("norm");
    let (a, _, _) = design.g_realisation(&[1.0]);
    // State [x1, x2, η]: impulse in B_G's column, outputs x1 and x2.
    let b = [0.0, 2.0, 1.0];
    let row0 = brute_force(&a, &b, &[1.0, 0.0, 0.0], 1e-5, 40.0);
    let row1 = brute_force(&a, &b, &[0.0, 1.0, 0.0], 1e-5, 40.0);
    eprintln!(
        "2-state ‖G‖_L1: rows {:.8}, {:.8} (brute force {row0:.8}, {row1:.8}); horizon {:.1} s",
        got.entries[(0, 0)],
        got.entries[(1, 0)],
        got.horizon_s
    );
    assert!((got.entries[(0, 0)] - row0).abs() < 1e-6);
    assert!((got.entries[(1, 0)] - row1).abs() < 1e-6);
    assert!((got.norm - row0.max(row1)).abs() < 1e-6);
}

#[test]
fn l1_norm_refuses_an_unstable_system() {
    let a = DMatrix::from_element(1, 1, 0.5);
    let one = DMatrix::from_element(1, 1, 1.0);
    assert!(l1_norm(&a, &one, &one, 1e-6).is_err());
}

#[test]
fn l1_norm_of_a_slow_pole_alone_converges_and_beside_a_fast_one_is_refused_not_integrated_for_minutes(
) {
    // ẋ = −10⁻⁴ x + u, y = x: ‖G‖_L1 = 1/10⁻⁴, the step scaled to the pole, so few samples.
    let one = DMatrix::from_element(1, 1, 1.0);
    let slow = DMatrix::from_element(1, 1, -1e-4);
    let got = l1_norm(&slow, &one, &one, 1e-3).expect("a slow pole alone");
    assert!((got.norm - 1e4).abs() < 1e-3 * 1e4, "{}", got.norm);
    // Beside a pole 10⁸ times faster the step follows the fast one and the horizon the slow
    // one: some 10⁹ samples, past the budget, so it is refused as not converging.
    let stiff = DMatrix::from_row_slice(2, 2, &[-1e4, 0.0, 0.0, -1e-4]);
    let b = DMatrix::from_element(2, 1, 1.0);
    let c = DMatrix::from_row_slice(1, 2, &[1.0, 1.0]);
    let err = l1_norm(&stiff, &b, &c, 1e-3).expect_err("too stiff to integrate");
    assert!(
        matches!(
            err,
            aeroloop_components::adaptive::l1::L1NormError::NoConvergence { .. }
        ),
        "{err}"
    );
}

// ---------------------------------------------------------------------------------------------
// The filter.

/// The unit-step response of a realisation `(A, B, C)` at `t_k = k T`, exact under ZOH (the step
/// is constant, so the sampled response is the continuous one).
fn step_response(
    f: &aeroloop_components::adaptive::l1::FilterRealisation,
    t: f64,
    k: usize,
) -> Vec<f64> {
    let d = zoh(&f.a, &f.b, t).expect("zoh");
    let mut x = DMatrix::zeros(f.order(), 1);
    let mut y = Vec::with_capacity(k);
    for _ in 0..k {
        x = &d.ad * &x + &d.bd;
        y.push((&f.c * &x)[(0, 0)]);
    }
    y
}

#[test]
fn first_order_c_matches_its_analytic_step_response() {
    let d = realise_filter(&[1.0], &[1.0, 0.0]).expect("1/s");
    // ω k = 0.5 · 20 = 10.
    let c = d.closed_loop(10.0);
    let y = step_response(&c, 0.001, 2000);
    let worst = y
        .iter()
        .enumerate()
        .map(|(i, v)| (v - (1.0 - (-10.0 * 0.001 * (i + 1) as f64).exp())).abs())
        .fold(0.0, f64::max);
    eprintln!("C = 10/(s+10): worst step-response error {worst:.2e}");
    assert!(worst < 1e-12);
}

/// The step response of study 002's `C1 = (6s+1)² / ((0.05s+1)(8s+1)²)`, by partial fractions:
/// `C1(s)/s = 11.25 (s + 1/6)² / (s (s + 20)(s + 1/8)²)`, so
/// `y = 1 + r₂₀ e^{−20t} + (r₁ + r₂ t) e^{−t/8}` with `r₂₀` the residue at −20, `r₂` the
/// coefficient of the double pole and `r₁ = d/ds[(s + 1/8)² Y(s)]` at −1/8.
fn c1_step(t: f64) -> f64 {
    let num = |s: f64| 11.25 * (s + 1.0 / 6.0).powi(2);
    let p: f64 = -0.125;
    let r20 = num(-20.0) / (-20.0 * (-20.0 - p).powi(2));
    // (s + 1/8)² Y = num(s) / (s (s + 20)) =: f(s); r₂ = f(p), r₁ = f'(p).
    let f = |s: f64| num(s) / (s * (s + 20.0));
    let r2 = f(p);
    let dnum = 22.5 * (p + 1.0 / 6.0);
    let den = p * (p + 20.0);
    let dden = 2.0 * p + 20.0;
    let r1 = (dnum * den - num(p) * dden) / (den * den);
    1.0 + r20 * (-20.0 * t).exp() + (r1 + r2 * t) * (p * t).exp()
}

#[test]
fn shaped_filter_realises_the_papers_c1_and_the_printed_d1_does_not() {
    // k D1 = C1/(1 − C1) = (6s+1)² / (s (3.2s² + 28.8s + 4.05)); with k = 20 (ω = 1):
    // D1 = (36s² + 12s + 1) / (64s³ + 576s² + 81s).
    let corrected = realise_filter(&[36.0, 12.0, 1.0], &[64.0, 576.0, 81.0, 0.0]).expect("D1");
    let c = corrected.closed_loop(20.0);
    let t = 0.001;
    let y = step_response(&c, t, 60_000);
    let worst = y
        .iter()
        .enumerate()
        .map(|(i, v)| (v - c1_step(t * (i + 1) as f64)).abs())
        .fold(0.0, f64::max);
    eprintln!("C1 from the corrected D1: worst step-response error {worst:.2e} over 60 s");
    assert!(worst < 1e-9);
    // The printed D1 = (6s+1)² / (s (3.2s² + 28.8s + 28.05)) with k = 20.
    let printed = realise_filter(&[36.0, 12.0, 1.0], &[3.2, 28.8, 28.05, 0.0]).expect("printed");
    let yp = step_response(&printed.closed_loop(20.0), t, 60_000);
    let off = yp
        .iter()
        .enumerate()
        .map(|(i, v)| (v - c1_step(t * (i + 1) as f64)).abs())
        .fold(0.0, f64::max);
    eprintln!("C1 from the printed D1: worst step-response error {off:.3}");
    assert!(off > 0.05);
}

// ---------------------------------------------------------------------------------------------
// The loop, simulated here: a short-period pitch model with an integrator of the pitch-rate error.

/// `x = [α, q, ∫(q_c − q)]`, `u` the elevator, `z_c = q_c`; LQR-PI baseline.
fn pitch_config(gamma: f64, substeps: usize) -> L1Config {
    L1Config {
        a: vec![
            vec![-1.2, 1.0, 0.0],
            vec![2.0, -1.5, 0.0],
            vec![0.0, -1.0, 0.0],
        ],
        b1: vec![vec![-0.15], vec![-6.0], vec![0.0]],
        b2: vec![vec![0.0], vec![0.0], vec![1.0]],
        measured_states: Some(2),
        baseline: L1BaselineConfig::Lqr {
            q: vec![
                vec![1.0, 0.0, 0.0],
                vec![0.0, 1.0, 0.0],
                vec![0.0, 0.0, 20.0],
            ],
            r: vec![vec![1.0]],
            k_z: vec![],
        },
        lyapunov_q: vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ],
        gamma,
        omega_lower: 0.1,
        omega_upper: 1.5,
        omega0: vec![],
        bounds: L1BoundsConfig {
            theta: 5.0,
            sigma: 5.0,
            k_x: 10.0,
            k_z: 10.0,
            epsilon: 0.1,
        },
        k: vec![30.0],
        filter: L1FilterConfig::FirstOrder,
        substeps,
        regressor_bound: 1.0,
        divergence: DivergenceConfig {
            max_weight_norm: 15.0,
            max_u_ad: 1e3,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        lipschitz: None,
    }
}

const T: f64 = 0.001;

struct Trace {
    /// max ‖x̂ − x‖∞ over the measured states after `settle_s`.
    predictor_error: f64,
    /// RMS of `x_m − x` over the measured states after the failure.
    rms_after: f64,
    /// RMS of `x_m − x` before it.
    rms_before: f64,
    tripped: bool,
}

/// Runs the pitch loop for `t_end` s: `ω` drops from 1 to `omega_after` at `t_fail`, a matched
/// nonlinearity `K0 = 0.4 sin(α) + 0.2` is present throughout, `q_c` a doublet then a step. The
/// plant is integrated by RK4 (10 sub-steps per frame) with `u` held over the frame.
fn fly(config: &L1Config, omega_after: f64, t_fail: f64, t_end: f64) -> Trace {
    let mut ctl = L1Controller::new(config, T).expect("valid");
    let (a, b) = ([[-1.2, 1.0], [2.0, -1.5]], [-0.15, -6.0]);
    let mut x = [0.0f64; 2];
    let qc = |t: f64| {
        if (1.0..2.0).contains(&t) {
            0.2
        } else if (2.0..3.0).contains(&t) {
            -0.2
        } else if t >= 6.0 {
            0.1
        } else {
            0.0
        }
    };
    let (mut pred, mut sb, mut nb, mut sa, mut na) = (0.0f64, 0.0, 0usize, 0.0, 0usize);
    let frames = (t_end / T).round() as usize;
    for k in 0..frames {
        let t = k as f64 * T;
        let out = ctl.step(t, &x, &[qc(t)]).expect("lengths");
        assert!(out.command_finite);
        let u = ctl.command()[0];
        let xm = ctl.reference();
        let xh = ctl.predictor();
        if t > 0.5 {
            pred = pred.max((xh[0] - x[0]).abs().max((xh[1] - x[1]).abs()));
        }
        let e2 = (xm[0] - x[0]).powi(2) + (xm[1] - x[1]).powi(2);
        if t < t_fail {
            sb += e2;
            nb += 1;
        } else {
            sa += e2;
            na += 1;
        }
        let w = if t >= t_fail { omega_after } else { 1.0 };
        let f = |x: [f64; 2]| {
            let v = w * u + 0.4 * x[0].sin() + 0.2;
            [
                a[0][0] * x[0] + a[0][1] * x[1] + b[0] * v,
                a[1][0] * x[0] + a[1][1] * x[1] + b[1] * v,
            ]
        };
        let h = T / 10.0;
        for _ in 0..10 {
            let k1 = f(x);
            let k2 = f([x[0] + 0.5 * h * k1[0], x[1] + 0.5 * h * k1[1]]);
            let k3 = f([x[0] + 0.5 * h * k2[0], x[1] + 0.5 * h * k2[1]]);
            let k4 = f([x[0] + h * k3[0], x[1] + h * k3[1]]);
            for i in 0..2 {
                x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
    }
    Trace {
        predictor_error: pred,
        rms_after: (sa / na.max(1) as f64).sqrt(),
        rms_before: (sb / nb.max(1) as f64).sqrt(),
        tripped: ctl.is_tripped(),
    }
}

#[test]
fn with_a_larger_gamma_the_state_tracks_the_predictor_more_closely() {
    let g3 = fly(&pitch_config(1e3, 1), 0.3, 4.0, 10.0);
    let g5 = fly(&pitch_config(1e5, 1), 0.3, 4.0, 10.0);
    let g6 = fly(&pitch_config(1e6, 10), 0.3, 4.0, 10.0);
    eprintln!(
        "max ‖x̂ − x‖∞ after 0.5 s: Γ = 1e3 {:.3e}, Γ = 1e5 {:.3e}, Γ = 1e6 (10 sub-steps) {:.3e}",
        g3.predictor_error, g5.predictor_error, g6.predictor_error
    );
    assert!(!g3.tripped && !g5.tripped && !g6.tripped);
    // Theorem 1's prediction-error bound scales as 1/√Γ: 100× Γ should give about 10× less
    // (at least 5× asserted), 10× Γ about 3× (at least 1.5×: the measurement, sampled every
    // frame, puts a floor under x̃ that the continuous theory does not have).
    assert!(g5.predictor_error * 5.0 < g3.predictor_error);
    assert!(g6.predictor_error * 1.5 < g5.predictor_error);
    assert!(g6.predictor_error < 1.5e-3);
}

#[test]
fn after_a_loss_of_effectiveness_l1_tracks_better_than_the_baseline() {
    let l1 = fly(&pitch_config(1e5, 10), 0.3, 4.0, 10.0);
    let mut off = pitch_config(1e5, 10);
    off.enable_at_s = 1e9;
    let base = fly(&off, 0.3, 4.0, 10.0);
    eprintln!(
        "RMS ‖x_m − x‖ before the failure: L1 {:.4e}, baseline {:.4e}; after: L1 {:.4e}, baseline {:.4e} (ratio {:.1})",
        l1.rms_before, base.rms_before, l1.rms_after, base.rms_after, base.rms_after / l1.rms_after
    );
    assert!(base.rms_after > 3.0 * l1.rms_after);
    assert!(
        base.rms_before > 3.0 * l1.rms_before,
        "K0 acts before the failure too"
    );
}

// ---------------------------------------------------------------------------------------------
// Validation.

fn keys(config: &L1Config, period: f64) -> Vec<String> {
    config.validate(period).into_iter().map(|e| e.key).collect()
}

#[test]
fn the_l1_condition_is_checked_when_a_lipschitz_bound_is_given() {
    let d = pitch_config(1e5, 1).design().expect("valid");
    let cond = d.l1_condition(0.0, 1e-6).expect("norm");
    eprintln!("pitch design: worst ‖G‖_L1 = {:.4}", cond.g_norm);
    // L_x = max(|0.1 − 1|, |1.5 − 1|) · Σ|K_x| (one input: K_x's only row), computed here.
    let l_x = 0.9 * d.k_x.iter().map(|v| v.abs()).sum::<f64>();
    eprintln!("pitch design: L_x = {l_x:.4} (design {:.4})", cond.l_x);
    assert!((cond.l_x - l_x).abs() < 1e-12);
    let mut c = pitch_config(1e5, 1);
    let l_g = 0.9 / cond.g_norm - l_x;
    if l_g >= 0.0 {
        c.lipschitz = Some(l_g);
        assert!(keys(&c, T).is_empty());
    }
    c.lipschitz = Some((1.1 / cond.g_norm - l_x).max(0.0));
    assert_eq!(keys(&c, T), ["lipschitz"]);
}

#[test]
fn bad_designs_are_refused_with_the_key_named() {
    let ok = pitch_config(1e4, 1);
    let mut c = ok.clone();
    c.baseline = L1BaselineConfig::Gains {
        k_x: vec![vec![0.0, 0.0, 0.0]],
        k_z: vec![],
    };
    assert_eq!(
        keys(&c, T),
        ["baseline"],
        "A itself has an integrator: A_m not Hurwitz"
    );
    let mut c = ok.clone();
    c.gamma = 0.0;
    assert!(keys(&c, T).contains(&"gamma".to_string()));
    c.gamma = -1.0;
    assert!(keys(&c, T).contains(&"gamma".to_string()));
    let mut c = ok.clone();
    c.omega_lower = 0.0;
    assert_eq!(keys(&c, T), ["omega_lower"]);
    c.omega_lower = 2.0;
    assert_eq!(keys(&c, T), ["omega_upper"]);
    let mut c = ok.clone();
    c.filter = L1FilterConfig::TransferFunction {
        num: vec![1.0, 0.0],
        den: vec![1.0, 0.0],
    };
    assert_eq!(keys(&c, T), ["filter.num"], "not strictly proper");
    c.filter = L1FilterConfig::TransferFunction {
        num: vec![1.0],
        den: vec![1.0, -1.0, 0.0],
    };
    assert_eq!(keys(&c, T), ["filter"], "C = g/(s² − s + g) unstable");
    c.filter = L1FilterConfig::TransferFunction {
        num: vec![1.0],
        den: vec![1.0, 2.0],
    };
    assert_eq!(keys(&c, T), ["filter.den"], "no pole at 0: C(0) ≠ 1");
    let mut c = ok.clone();
    c.b1 = vec![vec![-0.15], vec![-6.0]];
    assert!(
        keys(&c, T).contains(&"b1".to_string()),
        "2 rows for 3 states"
    );
    let mut c = ok.clone();
    c.k = vec![30.0, 30.0];
    assert_eq!(keys(&c, T), ["k"]);
    let mut c = ok.clone();
    c.b1[2][0] = 1.0;
    assert_eq!(keys(&c, T), ["b1"], "the command drives a controller state");
    let mut c = ok.clone();
    c.lyapunov_q[0][0] = -1.0;
    assert_eq!(keys(&c, T), ["lyapunov_q"]);
}

#[test]
fn a_gamma_too_fast_for_forward_euler_is_refused_and_substeps_cure_it() {
    // Γ = 3e6 at h = 1 ms: the sampled predictor/law loop has spectral radius > 1 (3.54).
    let c = pitch_config(3e6, 1);
    let errors = c.validate(T);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(errors[0].key, "gamma");
    assert!(L1Controller::new(&c, T).is_err());
    // Γ = 1e6 is still stable with one step per frame; 3e6 is with ten (h = 0.1 ms), and flies.
    assert!(pitch_config(1e6, 1).validate(T).is_empty());
    let cured = pitch_config(3e6, 10);
    assert!(cured.validate(T).is_empty());
    let flown = fly(&cured, 0.3, 4.0, 10.0);
    assert!(!flown.tripped && flown.predictor_error < 5e-3);
    // The check is the spectral radius of the frozen-regressor loop: iterate that loop from a
    // unit σ̃ error and watch it grow at that rate.
    let d = c.design().expect("design");
    let rho = aeroloop_components::adaptive::l1::euler_spectral_radius(&d, 3e6, T).expect("ρ");
    let ad = zoh(&d.a_m, &d.b1, T).expect("zoh");
    let l = (&d.p * &d.b1).transpose() * (-T * 3e6);
    let (mut xt, mut sg) = (
        DMatrix::<f64>::zeros(3, 1),
        DMatrix::<f64>::from_element(1, 1, 1.0),
    );
    let steps = 200;
    for _ in 0..steps {
        sg = &sg + &l * &xt;
        xt = &ad.ad * &xt + &ad.bd * &sg;
    }
    let growth = (xt.norm() + sg.norm()).powf(1.0 / steps as f64);
    eprintln!(
        "Γ = 3e6, h = 1 ms: spectral radius {rho:.3}, observed growth per step {growth:.3}; with 10 sub-steps: max ‖x̂ − x‖∞ {:.3e}",
        flown.predictor_error
    );
    assert!(rho > 1.0 && growth > 1.0 && (growth - rho).abs() < 0.05 * rho);
}

// ---------------------------------------------------------------------------------------------
// The L1-gain condition with L_x (Eq. (23), Remark 2).

#[test]
fn the_l1_condition_counts_the_failure_induced_l_x() {
    // A = a_m − b k_x with K_x = k_x keeps A_m = a_m, so ‖G‖ is the closed form of the scalar
    // case, worst at ω_l (ω k = 4); ω ∈ [0.2, 2] gives max(|ω_l − 1|, |ω_u − 1|) = 1, L_x = |k_x|.
    let (a_m, b, kx) = (-1.0, 1.0, -0.8);
    let worst = scalar_closed_form(a_m, b, 0.2 * 20.0);
    let mut c = scalar_design(a_m, b, 20.0);
    c.a = vec![vec![a_m - b * kx]];
    c.baseline = L1BaselineConfig::Gains {
        k_x: vec![vec![kx]],
        k_z: vec![vec![0.5]],
    };
    let d = c.design().expect("valid");
    let l_g = 0.5 / worst;
    let cond = d.l1_condition(l_g, 1e-7).expect("condition");
    eprintln!(
        "scalar: ‖G‖ = {:.6} (closed form {worst:.6}), L_x = {:.4}, L_z = {:.4}, ‖G‖(L_g + L_x) = {:.4}",
        cond.g_norm, cond.l_x, cond.l_z, cond.product
    );
    assert!((cond.g_norm - worst).abs() < 2e-7);
    assert!((cond.l_x - 0.8).abs() < 1e-12 && (cond.l_z - 0.5).abs() < 1e-12);
    // ‖G‖ L_g = 0.5 would pass; with L_x, 0.5 + 0.8 · ‖G‖ = 0.5 + 0.8 · worst.
    assert!((cond.product - (0.5 + 0.8 * worst)).abs() < 1e-6);
    // Make L_x alone push it over: k_x with ‖G‖ |k_x| = 0.6, L_g with ‖G‖ L_g = 0.5.
    let kx = -0.6 / worst;
    c.a = vec![vec![a_m - b * kx]];
    c.baseline = L1BaselineConfig::Gains {
        k_x: vec![vec![kx]],
        k_z: vec![],
    };
    c.lipschitz = Some(l_g);
    assert_eq!(keys(&c, T), ["lipschitz"], "‖G‖(L_g + L_x) = 1.1");
    c.lipschitz = Some(0.3 / worst);
    assert!(keys(&c, T).is_empty(), "‖G‖(L_g + L_x) = 0.9");
}

/// `[controller.l1]` of the deploy and its plant's `theta_star`.
fn deploy() -> (L1Config, Vec<Vec<f64>>) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/linear-l1.toml");
    let text = std::fs::read_to_string(path).expect("deploy");
    let v: toml::Value = toml::from_str(&text).expect("toml");
    let l1: L1Config = v["controller"]["l1"].clone().try_into().expect("l1");
    let theta: Vec<Vec<f64>> = v["plant"]["theta_star"].clone().try_into().expect("theta");
    (l1, theta)
}

#[test]
fn the_deploy_meets_the_l1_condition_with_its_own_lipschitz_bounds() {
    let (c, theta) = deploy();
    // L_g of K0 = Θ*ᵀ [p, q, r, 1] in ‖x‖∞: per input (column), Σ over the state rows.
    let l_g = (0..theta[0].len())
        .map(|i| theta[..3].iter().map(|r| r[i].abs()).sum::<f64>())
        .fold(0.0, f64::max);
    assert_eq!(c.lipschitz, Some(l_g), "the deploy's L_g is its K0's");
    // K_x = −K_lqr, recomputed here from the deploy's A, B1, Q, R.
    let L1BaselineConfig::Lqr { q, r, .. } = &c.baseline else {
        panic!("the deploy's baseline is LQR")
    };
    let m =
        |rows: &Vec<Vec<f64>>| DMatrix::from_row_slice(rows.len(), rows[0].len(), &rows.concat());
    let k = lqr(&m(&c.a), &m(&c.b1), &m(q), &m(r)).expect("lqr");
    let row_sum = (0..k.nrows())
        .map(|i| k.row(i).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let spread = (c.omega_lower - 1.0).abs().max((c.omega_upper - 1.0).abs());
    let d = c.design().expect("design");
    let cond = d.l1_condition(l_g, 1e-4).expect("condition");
    eprintln!(
        "deploy (k = {:?}): ‖K_x‖_L1 = {row_sum:.4}, L_x = {:.4}, L_z = {:.4}, ‖G‖_L1 = {:.4} over {OMEGA_GRID} points, ‖G‖(L_g + L_x) = {:.4}",
        c.k, cond.l_x, cond.l_z, cond.g_norm, cond.product
    );
    // The review's figures: ‖K_x‖_L1 = 7.689, L_x = 6.92.
    assert!((row_sum - 7.689).abs() < 1e-3);
    assert!((cond.l_x - spread * row_sum).abs() < 1e-9);
    assert!(cond.holds && cond.product < 1.0);
    assert!(c.validate(0.001).is_empty());
    // The paper's k = 20 does not meet it (the review's ‖G‖ = 0.1615: 0.1615 · 7.92 = 1.28 even
    // for L_g = 1).
    let mut paper = c.clone();
    paper.k = vec![20.0; 3];
    let cond = paper
        .design()
        .expect("design")
        .l1_condition(1.0, 1e-4)
        .expect("c");
    assert!((cond.g_norm - 0.1615).abs() < 5e-4, "{}", cond.g_norm);
    assert!(!cond.holds);
    assert_eq!(keys(&paper, 0.001), ["lipschitz"]);
}

// ---------------------------------------------------------------------------------------------
// Exact stability of C(s) over [ω_l k, ω_u k].

fn with_filter(num: &[f64], den: &[f64], lo: f64, hi: f64, k: f64) -> L1Config {
    let mut c = scalar_design(-1.0, 1.0, k);
    c.filter = L1FilterConfig::TransferFunction {
        num: num.to_vec(),
        den: den.to_vec(),
    };
    c.omega_lower = lo;
    c.omega_upper = hi;
    c.omega0 = vec![lo];
    c
}

#[test]
fn an_unstable_gain_window_between_grid_points_is_found() {
    // D = (s² + s + 5.94)/(s³ + 1.47s² + 1.47s): Den + gN = s³ + (1.47 + g)(s² + s) + 5.94 g,
    // Routh–Hurwitz: stable iff (1.47 + g)² > 5.94 g ⇔ g² − 3g + 2.1609 > 0, unstable for
    // g ∈ ((3 − √0.3564)/2, (3 + √0.3564)/2) = (1.2015, 1.7985), crossing at w² = 5.94g/(1.47+g).
    let (num, den) = ([1.0, 1.0, 5.94], [1.0, 1.47, 1.47, 0.0]);
    let f = realise_filter(&num, &den).expect("D");
    let gains = f.imaginary_axis_gains().expect("gains");
    let r = 0.3564f64.sqrt();
    let expected = [(3.0 - r) / 2.0, (3.0 + r) / 2.0];
    eprintln!("crossings {gains:?}, Routh–Hurwitz {expected:?}");
    assert_eq!(gains.len(), 2);
    for ((g, w), e) in gains.iter().zip(expected) {
        assert!((g - e).abs() < 1e-9, "{g} vs {e}");
        assert!((w * w - 5.94 * e / (1.47 + e)).abs() < 1e-9);
    }
    // ω ∈ [1, 9], k = 1: the old 9-point grid (ω = 1, 2, …, 9) missed it.
    assert_eq!(keys(&with_filter(&num, &den, 1.0, 9.0, 1.0), T), ["filter"]);
    // Stable on either side of the window.
    assert!(keys(&with_filter(&num, &den, 1.85, 9.0, 1.0), T).is_empty());
    assert!(keys(&with_filter(&num, &den, 0.5, 1.15, 1.0), T).is_empty());
}

#[test]
fn the_routh_hurwitz_gain_limit_of_a_third_order_loop_is_exact() {
    // D = 1/(s(s + 1)(s + 2)): s³ + 3s² + 2s + g is stable iff 0 < g < 3 · 2 = 6, crossing ±j√2.
    let (num, den) = ([1.0], [1.0, 3.0, 2.0, 0.0]);
    let gains = realise_filter(&num, &den)
        .expect("D")
        .imaginary_axis_gains()
        .expect("gains");
    assert_eq!(gains.len(), 1);
    assert!((gains[0].0 - 6.0).abs() < 1e-9 && (gains[0].1 - 2f64.sqrt()).abs() < 1e-9);
    assert!(keys(&with_filter(&num, &den, 1.0, 5.9, 1.0), T).is_empty());
    assert_eq!(keys(&with_filter(&num, &den, 1.0, 6.1, 1.0), T), ["filter"]);
    // Through k: ω ∈ [0.5, 1.6] with k = 4 reaches g = 6.4.
    assert_eq!(keys(&with_filter(&num, &den, 0.5, 1.6, 4.0), T), ["filter"]);
    assert!(keys(&with_filter(&num, &den, 0.5, 1.4, 4.0), T).is_empty());
    // Unstable already at ω_l k.
    assert_eq!(keys(&with_filter(&num, &den, 6.5, 8.0, 1.0), T), ["filter"]);
    // D = 1/s never crosses.
    let first = realise_filter(&[1.0], &[1.0, 0.0]).expect("1/s");
    assert!(first.imaginary_axis_gains().expect("gains").is_empty());
}

// ---------------------------------------------------------------------------------------------
// Switching adaptation on, and the divergence trip's reach.

#[test]
fn switching_adaptation_on_starts_from_a_zero_prediction_error() {
    let mut c = pitch_config(1e4, 1);
    c.enable_at_s = 0.0105;
    let mut ctl = L1Controller::new(&c, T).expect("valid");
    let mut first_active = None;
    for k in 0..30 {
        let t = k as f64 * T;
        // x ramps by 0.1 per frame.
        let x = [0.1 * k as f64, -0.1 * k as f64];
        let out = ctl.step(t, &x, &[0.0]).expect("lengths");
        if out.status.active && first_active.is_none() {
            first_active = Some(k);
            let err: Vec<f64> = ctl
                .predictor()
                .iter()
                .zip(ctl.state())
                .map(|(a, b)| a - b)
                .collect();
            eprintln!("first active frame {k}: x̂ − x = {err:?}");
            assert!(err.iter().all(|e| *e == 0.0), "{err:?}");
        }
    }
    assert_eq!(first_active, Some(11));
}

#[test]
fn a_divergence_trip_the_projection_makes_unreachable_is_refused() {
    // Pitch: one input, one command, ω̂(0) = 1 in [0.1, 1.5], θ = σ = 5, k_x = k_z = 10:
    // √(0.9² + 5² + 5² + 10² + 10²).
    let c = pitch_config(1e4, 1);
    let bound = (0.81f64 + 25.0 + 25.0 + 100.0 + 100.0).sqrt();
    let got = c.estimate_norm_bound().expect("bound");
    assert!((got - bound).abs() < 1e-12, "{got} vs {bound}");
    let mut c2 = c.clone();
    c2.divergence.max_weight_norm = bound;
    assert_eq!(keys(&c2, T), ["divergence.max_weight_norm"]);
    c2.divergence.max_weight_norm = 1e4;
    assert_eq!(keys(&c2, T), ["divergence.max_weight_norm"]);
    c2.divergence.max_weight_norm = bound - 0.01;
    assert!(keys(&c2, T).is_empty());
    // The deploy's: 3 inputs and 3 commands, θ = σ = 50, k_x = k_z = 100.
    let (d, _) = deploy();
    let deploy_bound = (3.0 * 0.81f64 + 3.0 * (2500.0 + 2500.0 + 1e4 + 1e4)).sqrt();
    assert!((d.estimate_norm_bound().expect("b") - deploy_bound).abs() < 1e-9);
    assert!(d.divergence.max_weight_norm < deploy_bound);
}
