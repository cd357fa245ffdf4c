//! The adaptive laws on small linear plants with matched uncertainty, simulated here: Lyapunov
//! decrease of MRAC, OCM's smoothness at Γ = 10⁴, σ/e-modification against drift, the
//! divergence trip, the time window, the Euler discretisation against a closed form, and the
//! OCM term `Bᵀ P A_m⁻¹ B` against the corrected study-000 Eq. (30).
//!
//! Measured (debug build, this machine):
//! - MRAC, 2-state plant, T = 1 ms, 60 s: V 0.262 → 5.2e-8, largest one-step rise 1.4e-10
//!   (total 1.1e-6, the ZOH/Euler error), max|e| 0.5 → 6.4e-4 over the last 10 %.
//! - Γ = 10⁴ with a 25 /s actuator lag the design ignores: Σ(Δu)² MRAC 4.18e3 vs OCM 3.64e-2,
//!   TV 3415 vs 23.1, max|u| 88.3 vs 1.74 (MRAC rides its projection bound |θ| = 50).
//! - Drift, r = 0, constant disturbance, 400 s: MRAC θ 4.34 → 6.39 over the second half;
//!   σ-mod (σ = 0.1) 0.0483 and e-mod (μ = 0.5) 0.4075, unchanged.
//! - Euler vs closed form at 0.5 s: 1.13e-3, 5.66e-4, 2.83e-4 for T = 10, 5, 2.5 ms (order 1).
use aeroloop_components::adaptive::{
    AdaptiveLaw, AdaptiveLawConfig, DivergenceConfig, ErrorDynamics, GainConfig, LawConfig,
    LinearReferenceConfig, LinearReferenceModel, StateFeedback, StateFeedbackConfig,
    WeightBoundConfig,
};
use aeroloop_components::math::{lqr, zoh};
use nalgebra::{DMatrix, DVector};

fn law_config(law: LawConfig, gamma: GainConfig, q: Vec<Vec<f64>>) -> AdaptiveLawConfig {
    AdaptiveLawConfig {
        law,
        gamma,
        q,
        bound: WeightBoundConfig::Projection {
            theta_max: 1e3,
            epsilon: 0.1,
        },
        divergence: DivergenceConfig {
            // Below θ_max = 1e3: a trip one column can reach.
            max_weight_norm: 900.0,
            max_u_ad: 1e6,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        theta0: None,
        regressor_norm: None,
    }
}

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

/// A closed loop: true plant `ẋ = A x + B (u + Θ*ᵀ x) + d`, exact ZOH at `T`; baseline
/// `u = −K x + K_r r − u_ad` with `A_m = A − B K`, `B_m = B K_r`; reference model `(A_m, B_m)`;
/// the law on `Φ = x`, `e = x_m − x`.
struct Loop {
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    dd: DMatrix<f64>,
    baseline: StateFeedback,
    reference: LinearReferenceModel,
    law: AdaptiveLaw,
    x: DVector<f64>,
    u: Vec<f64>,
    e: Vec<f64>,
}

#[derive(Debug, Default)]
struct Trace {
    /// The command at each step.
    u: Vec<f64>,
    /// `e` at each step.
    e: Vec<Vec<f64>>,
    /// `Θ` (column 0) before each step's update.
    theta: Vec<Vec<f64>>,
}

impl Loop {
    #[allow(clippy::too_many_arguments)] // reason: a test fixture, named at each call
    fn new(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        k: &DMatrix<f64>,
        theta_star: &[f64],
        x0: &[f64],
        config: &AdaptiveLawConfig,
        period: f64,
    ) -> Self {
        let n = a.nrows();
        let a_true = a + b * DMatrix::from_row_slice(1, n, theta_star);
        let mut bu_d = DMatrix::zeros(n, 2);
        bu_d.column_mut(0).copy_from(&b.column(0));
        bu_d[(0, 1)] = 1.0; // the disturbance enters the first state
        let d = zoh(&a_true, &bu_d, period).expect("discretises");
        let a_m = a - b * k;
        let k_r = DMatrix::from_element(1, 1, 1.0);
        let baseline = StateFeedback::new(&StateFeedbackConfig {
            k: rows(k),
            k_r: rows(&k_r),
        })
        .expect("valid baseline");
        let reference = LinearReferenceModel::new(
            &LinearReferenceConfig {
                a_m: rows(&a_m),
                b_m: rows(&(b * &k_r)),
                x_m0: None,
            },
            period,
        )
        .expect("valid reference");
        let law = AdaptiveLaw::new(config, &ErrorDynamics::new(a_m, b.clone()), n, period)
            .expect("valid law");
        Loop {
            ad: d.ad,
            bd: d.bd.columns(0, 1).into_owned(),
            dd: d.bd.columns(1, 1).into_owned(),
            baseline,
            reference,
            law,
            x: DVector::from_column_slice(x0),
            u: vec![0.0],
            e: vec![0.0; n],
        }
    }

    /// Runs `steps` steps of period `period` with reference `r(t)` and disturbance `d(t)`.
    fn run(
        &mut self,
        steps: usize,
        period: f64,
        r: impl Fn(f64) -> f64,
        d: impl Fn(f64) -> f64,
    ) -> Trace {
        let mut trace = Trace::default();
        for k in 0..steps {
            let t = k as f64 * period;
            let rt = [r(t)];
            let sample = self.reference.step(&rt).expect("length");
            for (ei, (xm, x)) in self
                .e
                .iter_mut()
                .zip(sample.state.iter().zip(self.x.iter()))
            {
                *ei = xm - x;
            }
            trace
                .theta
                .push(self.law.weights().column(0).iter().copied().collect());
            let _ = self
                .law
                .step(t, &self.e, self.x.as_slice())
                .expect("length");
            self.baseline
                .step(self.x.as_slice(), &rt, self.law.u_ad(), &mut self.u)
                .expect("length");
            trace.u.push(self.u[0]);
            trace.e.push(self.e.clone());
            self.x = &self.ad * &self.x + &self.bd * self.u[0] + &self.dd * d(t);
        }
        trace
    }
}

/// Σ (Δu)²: the energy of the first difference (high-frequency content) of a signal.
fn first_difference_energy(u: &[f64]) -> f64 {
    u.windows(2).map(|w| (w[1] - w[0]).powi(2)).sum()
}

/// Σ |Δu|: total variation.
fn total_variation(u: &[f64]) -> f64 {
    u.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

/// A 2-state short-period-like plant `[α, q]` with one surface.
fn short_period() -> (DMatrix<f64>, DMatrix<f64>) {
    (
        DMatrix::from_row_slice(2, 2, &[-0.8, 1.0, -3.0, -1.2]),
        DMatrix::from_row_slice(2, 1, &[0.0, -4.0]),
    )
}

#[test]
fn mrac_lyapunov_function_decreases_and_the_error_vanishes() {
    let (a, b) = short_period();
    let k = lqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1)).expect("lqr");
    let theta_star = [1.5, -0.8];
    let gamma_diag = [20.0, 40.0];
    let mut config = law_config(
        LawConfig::Mrac,
        GainConfig::Diagonal(gamma_diag.to_vec()),
        vec![vec![1.0, 0.0], vec![0.0, 1.0]],
    );
    // A diagonal Γ takes the clip (never reached here), not the projection, which refuses it.
    config.bound = WeightBoundConfig::NormClip { max_norm: 1e3 };
    let period = 1e-3;
    let mut lp = Loop::new(&a, &b, &k, &theta_star, &[0.5, -0.3], &config, period);
    let p = lp.law.p().clone();
    // Persistently exciting reference: two sines.
    let trace = lp.run(
        60_000,
        period,
        |t| (0.7 * t).sin() + 0.5 * (2.3 * t).sin(),
        |_| 0.0,
    );
    // V = eᵀPe + tr(Θ̃ᵀΓ⁻¹Θ̃) at every sample.
    let v: Vec<f64> = trace
        .e
        .iter()
        .zip(&trace.theta)
        .map(|(e, th)| {
            let e = DVector::from_column_slice(e);
            let quad = (e.transpose() * &p * &e)[(0, 0)];
            let weights: f64 = (0..2)
                .map(|i| (th[i] - theta_star[i]).powi(2) / gamma_diag[i])
                .sum();
            quad + weights
        })
        .collect();
    let v0 = v[0];
    let max_rise = v
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::NEG_INFINITY, f64::max);
    let total_rise: f64 = v.windows(2).map(|w| (w[1] - w[0]).max(0.0)).sum();
    println!("V0 = {v0:.4e}, V_end = {:.4e}, max one-step rise = {max_rise:.3e}, total rise = {total_rise:.3e}", v[v.len() - 1]);
    // Non-increasing up to the discretisation error (ZOH of u, Euler of Θ): O(T²) per step.
    assert!(max_rise <= 1e-6 * v0, "max rise {max_rise:e} vs V0 {v0:e}");
    assert!(total_rise <= 1e-3 * v0, "total rise {total_rise:e}");
    assert!(
        v[v.len() - 1] < 0.05 * v0,
        "V fell from {v0:e} to {:e}",
        v[v.len() - 1]
    );
    // e → 0.
    let e_start = trace.e[0].iter().map(|x| x.abs()).fold(0.0, f64::max);
    let tail = trace.e.len() * 9 / 10;
    let e_end = trace.e[tail..]
        .iter()
        .flat_map(|e| e.iter().map(|x| x.abs()))
        .fold(0.0, f64::max);
    println!("max|e| first = {e_start:.3}, max|e| last 10% = {e_end:.3e}");
    assert!(e_end < 0.01 * e_start, "e at the end {e_end:e}");
}

/// Scalar plant with the uncertainty and an actuator lag the design does not know about
/// (unmodelled dynamics, the mechanism behind MRAC's high-frequency oscillation in study 000):
/// `ẋ = −x + u_a + 2x`, `u̇_a = 25 (u_c − u_a)`; design `a_m = −5` (`K = 4`, `K_r = 5`), Φ = [x],
/// Γ = 10⁴, T = 1 ms, `r = sin t`, 20 s. Returns the commands `u_c` and the largest |θ|.
fn scalar_fast_adaptation(law: LawConfig) -> (Vec<f64>, f64) {
    let period = 1e-3;
    let lag = 25.0;
    let a_true = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 0.0, -lag]);
    let b_true = DMatrix::from_row_slice(2, 1, &[0.0, lag]);
    let d = zoh(&a_true, &b_true, period).expect("discretises");
    let mut config = law_config(law, GainConfig::Scalar(1e4), vec![vec![1.0]]);
    config.bound = WeightBoundConfig::Projection {
        theta_max: 50.0,
        epsilon: 0.1,
    };
    config.divergence.max_weight_norm = 49.0;
    let mut law = scalar_law(&config, period);
    let mut baseline = StateFeedback::new(&StateFeedbackConfig {
        k: vec![vec![4.0]],
        k_r: vec![vec![5.0]],
    })
    .expect("valid");
    let (mut x, mut x_m) = (DVector::from_column_slice(&[0.0, 0.0]), 0.0);
    let (am, bm) = ((-5.0 * period).exp(), 1.0 - (-5.0 * period).exp());
    let mut u = [0.0];
    let mut commands = Vec::new();
    let mut max_theta: f64 = 0.0;
    for k in 0..20_000 {
        let t = k as f64 * period;
        let r = t.sin();
        let e = x_m - x[0];
        let _ = law.step(t, &[e], &[x[0]]).expect("length");
        baseline
            .step(&[x[0]], &[r], law.u_ad(), &mut u)
            .expect("length");
        commands.push(u[0]);
        max_theta = max_theta.max(law.weights()[(0, 0)].abs());
        x = &d.ad * &x + &d.bd * u[0];
        x_m = am * x_m + bm * r; // exact for r held over the step (b_m = 5 = −a_m)
    }
    (commands, max_theta)
}

fn scalar_law(config: &AdaptiveLawConfig, period: f64) -> AdaptiveLaw {
    AdaptiveLaw::new(
        config,
        &ErrorDynamics::new(
            DMatrix::from_element(1, 1, -5.0),
            DMatrix::from_element(1, 1, 1.0),
        ),
        1,
        period,
    )
    .expect("valid law")
}

#[test]
fn ocm_stays_smooth_at_gamma_1e4_where_mrac_oscillates() {
    let (mrac, mrac_theta) = scalar_fast_adaptation(LawConfig::Mrac);
    let (ocm, ocm_theta) = scalar_fast_adaptation(LawConfig::Ocm { nu: 1.0 });
    let (em, eo) = (
        first_difference_energy(&mrac),
        first_difference_energy(&ocm),
    );
    let (tm, to) = (total_variation(&mrac), total_variation(&ocm));
    let max_u = |u: &[f64]| u.iter().map(|u| u.abs()).fold(0.0, f64::max);
    println!(
        "Γ = 1e4: Σ(Δu)² MRAC {em:.4e}, OCM {eo:.4e} (ratio {:.1}); TV MRAC {tm:.2}, OCM {to:.2} (ratio {:.1}); max|u| MRAC {:.2}, OCM {:.2}; max|θ| MRAC {mrac_theta:.2}, OCM {ocm_theta:.2}",
        em / eo,
        tm / to,
        max_u(&mrac),
        max_u(&ocm)
    );
    assert!(ocm.iter().all(|u| u.is_finite()) && max_u(&ocm) < 20.0);
    assert!(ocm_theta < 50.0);
    assert!(em > 100.0 * eo, "first-difference energy ratio {}", em / eo);
    assert!(tm > 10.0 * to, "total variation ratio {}", tm / to);
}

/// Regulation (`r = 0`, no persistent excitation) under a constant disturbance: returns the
/// weight at T/2 and at T and its largest magnitude.
fn drift(law: LawConfig) -> (f64, f64, f64) {
    let a = DMatrix::from_element(1, 1, -1.0);
    let b = DMatrix::from_element(1, 1, 1.0);
    let k = DMatrix::from_element(1, 1, 4.0);
    let config = law_config(law, GainConfig::Scalar(10.0), vec![vec![1.0]]);
    let period = 1e-2;
    let steps = 40_000; // 400 s
    let mut lp = Loop::new(&a, &b, &k, &[0.5], &[0.0], &config, period);
    let trace = lp.run(steps, period, |_| 0.0, |_| 1.0);
    let th: Vec<f64> = trace.theta.iter().map(|t| t[0]).collect();
    let max = th.iter().map(|t| t.abs()).fold(0.0, f64::max);
    (th[steps / 2], th[steps - 1], max)
}

#[test]
fn sigma_and_e_modification_bound_the_weights_where_mrac_drifts() {
    let (m_half, m_end, _) = drift(LawConfig::Mrac);
    let (s_half, s_end, s_max) = drift(LawConfig::SigmaModification { sigma: 0.1 });
    let (e_half, e_end, e_max) = drift(LawConfig::EModification { mu: 0.5 });
    println!(
        "θ(200 s) → θ(400 s): MRAC {m_half:.3} → {m_end:.3}; σ-mod {s_half:.4} → {s_end:.4} (max {s_max:.4}); e-mod {e_half:.4} → {e_end:.4} (max {e_max:.4})"
    );
    // MRAC keeps growing without excitation (θ̇ = Γ p b x² > 0 while the disturbance holds x ≠ 0).
    assert!(m_end > m_half + 1.0, "MRAC grew only {}", m_end - m_half);
    // σ- and e-modification settle: no growth over the second half, and bounded.
    assert!((s_end - s_half).abs() < 1e-6 && s_max < 10.0);
    assert!((e_end - e_half).abs() < 1e-6 && e_max < 10.0);
    assert!(s_end < m_end && e_end < m_end);
}

#[test]
fn non_finite_basis_or_error_trips_adaptation_off_and_raises_the_event() {
    let config = law_config(LawConfig::Mrac, GainConfig::Scalar(10.0), vec![vec![1.0]]);
    for (e, phi) in [([0.5], [f64::NAN]), ([f64::NAN], [1.0])] {
        let mut law = scalar_law(&config, 0.01);
        let ok = law.step(0.0, &[0.5], &[1.0]).expect("length");
        assert!(ok.active && !ok.diverged && !ok.tripped);
        // Θ₁ ≠ 0 now; the bad sample: a NaN Φ trips at u_ad, a NaN e at the weights.
        let bad = law.step(0.01, &e, &phi).expect("length");
        assert!(bad.diverged && bad.tripped && !bad.active, "{bad:?}");
        assert_eq!(law.u_ad(), &[0.0]);
        // Latched: later good samples do not re-enable it; the event is raised once.
        let later = law.step(0.02, &[0.5], &[1.0]).expect("length");
        assert!(later.tripped && !later.diverged && !later.active);
        assert_eq!(law.u_ad(), &[0.0]);
        law.reset();
        assert!(!law.is_tripped());
    }
}

#[test]
fn bound_violations_trip_adaptation_off() {
    // |u_ad| over max_u_ad.
    let mut config = law_config(LawConfig::Mrac, GainConfig::Scalar(1e3), vec![vec![1.0]]);
    config.divergence.max_u_ad = 5.0;
    let mut law = scalar_law(&config, 0.01);
    let mut tripped_at = None;
    for k in 0..100 {
        let s = law.step(k as f64 * 0.01, &[-1.0], &[2.0]).expect("length");
        if s.diverged {
            tripped_at = Some(k);
            break;
        }
        assert!(law.u_ad()[0].abs() <= 5.0);
    }
    assert!(tripped_at.is_some(), "u_ad bound never tripped");
    assert_eq!(law.u_ad(), &[0.0]);
    // ‖Θ‖ over max_weight_norm, with a huge e (norm clip far above the trip level).
    let mut config = law_config(LawConfig::Mrac, GainConfig::Scalar(1.0), vec![vec![1.0]]);
    config.bound = WeightBoundConfig::NormClip { max_norm: 1e9 };
    config.divergence.max_weight_norm = 10.0;
    let mut law = scalar_law(&config, 0.01);
    let s = law.step(0.0, &[-1e6], &[1.0]).expect("length");
    assert!(s.diverged && s.tripped && s.weight_norm > 10.0);
}

#[test]
fn adaptation_runs_only_inside_its_time_window() {
    let mut config = law_config(LawConfig::Mrac, GainConfig::Scalar(10.0), vec![vec![1.0]]);
    config.enable_at_s = 1.0;
    config.disable_at_s = Some(2.0);
    let mut law = scalar_law(&config, 0.1);
    let mut theta_at = Vec::new();
    for k in 0..30 {
        let t = k as f64 * 0.1 + 1e-9;
        let s = law.step(t, &[-0.5], &[1.0]).expect("length");
        let inside = (1.0..2.0).contains(&t);
        assert_eq!(s.active, inside, "t = {t}");
        if !inside {
            assert_eq!(law.u_ad(), &[0.0], "t = {t}");
        }
        if inside && t > 1.05 {
            assert!(law.u_ad()[0] != 0.0, "t = {t}");
        }
        theta_at.push(law.weights()[(0, 0)]);
    }
    // Frozen before (zero) and after (the last in-window value).
    assert!(theta_at[..10].iter().all(|&t| t == 0.0));
    assert!(theta_at[19] != 0.0);
    assert!(theta_at[20..].iter().all(|&t| t == theta_at[19]));
}

#[test]
fn the_forward_euler_update_converges_to_the_closed_form_at_first_order() {
    // OCM with e and Φ held: Θ̇ = −γφ(s − νφΘw) = c + λΘ, c = −γφs, λ = γνφ²w (< 0), s = p b e.
    let (gamma, nu, phi, e) = (20.0, 0.8, 1.5, 0.3);
    let (a_m, b, q) = (-5.0, 1.0, 1.0);
    let p = -q / (2.0 * a_m);
    let w = p * b * b / a_m;
    let s = p * b * e;
    let (c, lambda) = (-gamma * phi * s, gamma * nu * phi * phi * w);
    let exact = |t: f64| -c / lambda + (c / lambda) * (lambda * t).exp();
    let config = law_config(
        LawConfig::Ocm { nu },
        GainConfig::Scalar(gamma),
        vec![vec![q]],
    );
    let mut errors = Vec::new();
    for period in [0.01, 0.005, 0.0025] {
        let mut law = scalar_law(&config, period);
        assert!((law.ocm_term()[(0, 0)] - w).abs() < 1e-14);
        let steps = (0.5 / period).round() as usize;
        let mut euler = 0.0;
        for k in 0..steps {
            let _ = law.step(k as f64 * period, &[e], &[phi]).expect("length");
            euler += period * (c + lambda * euler);
            // The core is exactly the stated recursion (to round-off).
            assert!((law.weights()[(0, 0)] - euler).abs() < 1e-12);
        }
        errors.push((law.weights()[(0, 0)] - exact(0.5)).abs());
    }
    println!("|Θ_Euler − Θ_exact| at 0.5 s for T = 10, 5, 2.5 ms: {errors:?}");
    for pair in errors.windows(2) {
        let ratio = pair[0] / pair[1];
        assert!((1.8..2.2).contains(&ratio), "order ratio {ratio}");
    }
}

#[test]
fn ocm_term_matches_the_corrected_eq_30() {
    let omega = [2.0, 1.5, 1.0];
    let zeta = std::f64::consts::FRAC_1_SQRT_2;
    let k_p: Vec<f64> = omega.iter().map(|w| 2.0 * zeta * w).collect();
    let k_i: Vec<f64> = omega.iter().map(|w| w * w).collect();
    let dynamics = ErrorDynamics::pi_rate_loop(&k_p, &k_i);
    let eye = |n: usize, v: f64| -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| (0..n).map(|j| if i == j { v } else { 0.0 }).collect())
            .collect()
    };
    // Q = 2I: W = −K_i⁻² (not the printed −K_i⁻¹).
    let config = law_config(
        LawConfig::Ocm { nu: 1.0 },
        GainConfig::Scalar(1.0),
        eye(6, 2.0),
    );
    let law = AdaptiveLaw::new(&config, &dynamics, 4, 0.01).expect("valid");
    let w = law.ocm_term();
    for i in 0..3 {
        for j in 0..3 {
            let expected = if i == j { -1.0 / k_i[i].powi(2) } else { 0.0 };
            assert!(
                (w[(i, j)] - expected).abs() < 1e-9,
                "W[{i},{j}] = {}",
                w[(i, j)]
            );
        }
    }
    // Q₁₁ = 2K_i, Q₂₂ = 2I: W = −K_i⁻¹ (the printed form).
    let mut q = eye(6, 2.0);
    for (i, ki) in k_i.iter().enumerate() {
        q[i][i] = 2.0 * ki;
    }
    let config = law_config(LawConfig::Ocm { nu: 1.0 }, GainConfig::Scalar(1.0), q);
    let law = AdaptiveLaw::new(&config, &dynamics, 4, 0.01).expect("valid");
    for (i, ki) in k_i.iter().enumerate() {
        assert!((law.ocm_term()[(i, i)] + 1.0 / ki).abs() < 1e-9);
    }
}

#[test]
fn projection_keeps_each_weight_column_inside_its_bound() {
    let mut config = law_config(LawConfig::Mrac, GainConfig::Scalar(1e3), vec![vec![1.0]]);
    config.bound = WeightBoundConfig::Projection {
        theta_max: 2.0,
        epsilon: 0.1,
    };
    // The trip must be one the weights can reach (below θ_max): just below it, it tells a
    // projection that let the weights out.
    config.divergence.max_weight_norm = 1.999;
    let mut law = scalar_law(&config, 1e-3);
    let mut max: f64 = 0.0;
    for k in 0..20_000 {
        let _ = law.step(k as f64 * 1e-3, &[-1.0], &[1.0]).expect("length");
        max = max.max(law.weights().norm());
    }
    println!("projection θ_max = 2: max ‖θ‖ = {max:.6}");
    // Continuous time: ≤ θ_max; Euler may overshoot by O(Γ T) per step, pulled back by 1 − f.
    assert!(max <= 2.0 * 1.01 && max > 1.9);
}

/// A law on two inputs and three basis functions (Θ is 3 × 2, so the saved order of its columns
/// matters), stepped `k` frames on a fixed error and basis.
fn two_input_law(k: usize) -> AdaptiveLaw {
    let config = law_config(
        LawConfig::Ocm { nu: 0.5 },
        GainConfig::Scalar(50.0),
        vec![vec![1.0, 0.0], vec![0.0, 1.0]],
    );
    let dynamics = ErrorDynamics::new(
        DMatrix::from_row_slice(2, 2, &[-5.0, 0.0, 0.0, -3.0]),
        DMatrix::identity(2, 2),
    );
    let mut law = AdaptiveLaw::new(&config, &dynamics, 3, 0.01).expect("valid law");
    for i in 0..k {
        let t = i as f64 * 0.01;
        law.step(t, &[0.3, -0.2], &[1.0, t.sin(), 0.5])
            .expect("length");
    }
    law
}

#[test]
fn a_saved_law_restored_into_a_fresh_one_steps_exactly_as_the_original() {
    let mut original = two_input_law(200);
    let mut state = [0.0; 16];
    let n = original.save(&mut state).expect("fits");
    assert_eq!(n, 3 * 2 + 1);
    assert_eq!(state[6], 0.0, "not tripped");
    let mut successor = two_input_law(0);
    assert_ne!(successor.weights(), original.weights());
    assert!(successor.restore(&state[..n]));
    assert_eq!(successor.weights(), original.weights());
    // From here on both are the same law: the same commands and weights, bit for bit.
    for i in 200..300 {
        let t = i as f64 * 0.01;
        let (a, b) = (
            original.step(t, &[0.1, 0.4], &[1.0, t.cos(), -0.5]),
            successor.step(t, &[0.1, 0.4], &[1.0, t.cos(), -0.5]),
        );
        assert_eq!(a, b);
        assert_eq!(original.u_ad(), successor.u_ad());
    }
    assert_eq!(successor.weights(), original.weights());
    // Too short a buffer: nothing saved.
    assert_eq!(original.save(&mut [0.0; 6]), None);
}

#[test]
fn a_restore_that_does_not_fit_the_law_is_refused_and_changes_nothing() {
    let donor = two_input_law(100);
    let mut state = [0.0; 7];
    donor.save(&mut state).expect("fits");
    let fresh = two_input_law(0);
    let mut bad_length = state.to_vec();
    bad_length.pop();
    let mut nan = state;
    nan[2] = f64::NAN;
    let mut flag = state;
    flag[6] = 0.5;
    let mut diverged = state;
    diverged[0] = 1e9; // beyond max_weight_norm, untripped
    for (what, s) in [
        ("a length of 6", &bad_length[..]),
        ("a NaN weight", &nan[..]),
        ("a trip flag of 0.5", &flag[..]),
        ("weights beyond the divergence limit", &diverged[..]),
        ("nothing", &[][..]),
    ] {
        let mut law = fresh.clone();
        assert!(!law.restore(s), "{what} was taken");
        assert_eq!(law, fresh, "{what} changed the law");
    }
    // A tripped law's state keeps adaptation off, whatever its weights.
    let mut tripped = diverged;
    tripped[6] = 1.0;
    let mut law = fresh.clone();
    assert!(law.restore(&tripped));
    assert!(law.is_tripped());
    let s = law
        .step(1.0, &[0.3, -0.2], &[1.0, 0.0, 0.5])
        .expect("length");
    assert!(!s.active && s.tripped);
    assert_eq!(law.u_ad(), &[0.0, 0.0]);
}
