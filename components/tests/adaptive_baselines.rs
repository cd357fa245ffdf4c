//! Reference models against closed forms; the baselines on known plants: PI + dynamic inversion
//! with more surfaces than axes (B₁ u = v, tracking, and OCM removing a matched uncertainty),
//! LQR + integral removing a constant tracking error under model mismatch, state feedback.
use aeroloop_components::adaptive::{
    AdaptiveLawConfig, AugmentationConfig, BasisConfig, BasisTerm, DivergenceConfig, GainConfig,
    InnerLoopConfig, InnerLoopController, InnerLoopInputs, LawConfig, LinearReferenceConfig,
    LinearReferenceModel, LqrIntegral, LqrIntegralConfig, PiDynamicInversionConfig,
    SecondOrderAxisConfig, SecondOrderReferenceConfig, SecondOrderReferenceModel,
    SlowSurfaceConfig, StateFeedback, StateFeedbackConfig, WeightBoundConfig,
};
use aeroloop_components::math::zoh;
use nalgebra::{DMatrix, DVector};

fn rows(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

fn diag(v: &[f64]) -> Vec<Vec<f64>> {
    (0..v.len())
        .map(|i| {
            (0..v.len())
                .map(|j| if i == j { v[i] } else { 0.0 })
                .collect()
        })
        .collect()
}

#[test]
fn second_order_model_matches_its_step_response() {
    let (w, z, g) = (1.5, 0.6, 2.0);
    let config = SecondOrderReferenceConfig {
        axes: vec![SecondOrderAxisConfig {
            omega_rad_s: w,
            zeta: z,
            gain: g,
        }],
    };
    let period = 0.01;
    let mut model = SecondOrderReferenceModel::new(&config, period).expect("valid");
    let wd = w * (1.0 - z * z).sqrt();
    let y = |t: f64| {
        g / (w * w)
            * (1.0
                - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin()))
    };
    let ydot = |t: f64| g / wd * (-z * w * t).exp() * (wd * t).sin();
    let mut worst: f64 = 0.0;
    for k in 0..1000 {
        let t = k as f64 * period;
        let s = model.step(&[1.0]).expect("length");
        worst = worst
            .max((s.position[0] - y(t)).abs())
            .max((s.rate[0] - ydot(t)).abs());
        let acc = -w * w * s.position[0] - 2.0 * z * w * s.rate[0] + g;
        assert!((s.acceleration[0] - acc).abs() < 1e-12);
    }
    assert!(worst < 1e-9, "worst deviation {worst:e}");
    assert_eq!(config.k_p(), vec![2.0 * z * w]);
    assert_eq!(config.k_i(), vec![w * w]);
}

#[test]
fn linear_model_matches_the_exponential() {
    let config = LinearReferenceConfig {
        a_m: vec![vec![-2.0]],
        b_m: vec![vec![3.0]],
        x_m0: Some(vec![1.0]),
    };
    let mut model = LinearReferenceModel::new(&config, 0.05).expect("valid");
    for k in 0..100 {
        let t = k as f64 * 0.05;
        let s = model.step(&[1.0]).expect("length");
        let exact = 1.5 + (1.0 - 1.5) * (-2.0 * t).exp();
        assert!((s.state[0] - exact).abs() < 1e-12);
        assert!((s.derivative[0] - (-2.0 * s.state[0] + 3.0)).abs() < 1e-12);
    }
}

/// A 3-axis rate plant with 5 surfaces and 2 other states (held over each step).
struct RatePlant {
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    b1: DMatrix<f64>,
    x: DVector<f64>,
}

fn plant_matrices() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let a11 = DMatrix::from_row_slice(3, 3, &[-2.0, 0.1, 0.3, 0.05, -1.2, 0.0, -0.2, 0.0, -0.6]);
    let a12 = DMatrix::from_row_slice(3, 2, &[0.0, -4.0, -3.0, 0.0, 0.0, 2.0]);
    let b1 = DMatrix::from_row_slice(
        3,
        5,
        &[
            8.0, -8.0, 0.5, -0.5, 0.3, //
            -6.0, -6.0, -2.0, -2.0, 0.0, //
            0.2, -0.2, 0.1, -0.1, -3.0,
        ],
    );
    (a11, a12, b1)
}

impl RatePlant {
    /// `ẋ = (A₁₁ + Θ*ᵀ) x + A₁₂ z + B₁ u`, exact ZOH for `u` and `z` held.
    fn new(uncertainty: &DMatrix<f64>, period: f64) -> Self {
        let (a11, a12, b1) = plant_matrices();
        let mut inputs = DMatrix::zeros(3, 7);
        inputs.view_mut((0, 0), (3, 5)).copy_from(&b1);
        inputs.view_mut((0, 5), (3, 2)).copy_from(&a12);
        let d = zoh(&(a11 + uncertainty), &inputs, period).expect("discretises");
        RatePlant {
            ad: d.ad,
            bd: d.bd,
            b1,
            x: DVector::zeros(3),
        }
    }

    fn advance(&mut self, u: &[f64], z: &[f64]) {
        let w = DVector::from_iterator(7, u.iter().chain(z).copied());
        self.x = &self.ad * &self.x + &self.bd * w;
    }
}

fn inner_loop_config(augmentation: Option<AugmentationConfig>) -> InnerLoopConfig {
    let (a11, a12, b1) = plant_matrices();
    let reference = SecondOrderReferenceConfig {
        axes: [(2.0, 1.0), (1.5, 1.0), (1.0, -1.0)]
            .iter()
            .map(|&(w, g)| SecondOrderAxisConfig {
                omega_rad_s: w,
                zeta: std::f64::consts::FRAC_1_SQRT_2,
                gain: g,
            })
            .collect(),
    };
    InnerLoopConfig {
        slow_surface: None,
        period_s: 0.01,
        baseline: PiDynamicInversionConfig {
            k_p: reference.k_p(),
            k_i: reference.k_i(),
            a11: rows(&a11),
            a12: Some(rows(&a12)),
            b1: rows(&b1),
            surface_weights: None,
        },
        reference,
        augmentation,
    }
}

fn ocm_augmentation() -> AugmentationConfig {
    AugmentationConfig {
        law: AdaptiveLawConfig {
            law: LawConfig::Ocm { nu: 1.0 },
            gamma: GainConfig::Scalar(50.0),
            q: diag(&[2.0; 6]),
            bound: WeightBoundConfig::Projection {
                theta_max: 20.0,
                epsilon: 0.1,
            },
            divergence: DivergenceConfig {
                max_weight_norm: 19.0,
                max_u_ad: 100.0,
            },
            enable_at_s: 0.0,
            disable_at_s: None,
            theta0: None,
            regressor_norm: None,
        },
        basis: BasisConfig {
            terms: vec![BasisTerm::State, BasisTerm::Bias],
            dynamic_pressure_ref: None,
        },
    }
}

/// Flies the loop for 40 s of doublets on each axis; returns max|x_m − x| over the run and
/// over the last 10 s, and max|x_m|.
fn fly(
    config: &InnerLoopConfig,
    uncertainty: &DMatrix<f64>,
    check_allocation: bool,
) -> (f64, f64, f64) {
    let mut ctl = InnerLoopController::new(config).expect("valid");
    let mut plant = RatePlant::new(uncertainty, config.period_s);
    let (mut worst, mut worst_late, mut biggest) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..4000 {
        let t = k as f64 * config.period_s;
        let doublet = |t0: f64| {
            if (t0..t0 + 2.0).contains(&(t % 10.0)) {
                0.3
            } else if (t0 + 2.0..t0 + 4.0).contains(&(t % 10.0)) {
                -0.3
            } else {
                0.0
            }
        };
        let delta = [doublet(0.0), doublet(2.0), doublet(5.0)];
        let z = [0.05 * (0.5 * t).sin(), 0.02 * (0.3 * t).cos()];
        let x: Vec<f64> = plant.x.iter().copied().collect();
        let out = ctl
            .step(
                t,
                &InnerLoopInputs {
                    delta: &delta,
                    x: &x,
                    z: &z,
                    dynamic_pressure: 0.0,
                    alpha: 0.0,
                    beta: 0.0,
                },
            )
            .expect("lengths");
        assert!(out.command_finite);
        if check_allocation {
            // B₁ u_c = v: the pseudo-inverse delivers the demanded pseudo-control exactly.
            let u = DVector::from_column_slice(ctl.command());
            let bu = &plant.b1 * u;
            for (i, v) in ctl.baseline().pseudo_control().iter().enumerate() {
                assert!(
                    (bu[i] - v).abs() <= 1e-10 * v.abs().max(1.0),
                    "B u ≠ v at {t}"
                );
            }
        }
        for (xm, xi) in ctl.reference_rate().iter().zip(&x) {
            worst = worst.max((xm - xi).abs());
            if t >= 30.0 {
                worst_late = worst_late.max((xm - xi).abs());
            }
            biggest = biggest.max(xm.abs());
        }
        let u = ctl.command().to_vec();
        plant.advance(&u, &z);
    }
    (worst, worst_late, biggest)
}

#[test]
fn pi_dynamic_inversion_tracks_the_model_with_more_surfaces_than_axes() {
    let config = inner_loop_config(None);
    let (worst, _, biggest) = fly(&config, &DMatrix::zeros(3, 3), true);
    println!("known plant, PI/DI, 5 surfaces on 3 axes: max|x_m − x| = {worst:.3e} (max|x_m| = {biggest:.3})");
    assert!(biggest > 0.1);
    assert!(worst < 0.02 * biggest, "tracking error {worst:e}");
}

#[test]
fn ocm_on_pi_dynamic_inversion_removes_a_matched_uncertainty() {
    // A destabilising roll/pitch change (an aft-CG-like C_mα shift in the rate dynamics).
    let uncertainty = DMatrix::from_row_slice(3, 3, &[1.5, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
    let (base, base_late, _) = fly(&inner_loop_config(None), &uncertainty, false);
    let (adapt, adapt_late, _) = fly(
        &inner_loop_config(Some(ocm_augmentation())),
        &uncertainty,
        true,
    );
    println!(
        "uncertain plant: max|x_m − x| baseline {base:.4} (last 10 s {base_late:.4}), OCM {adapt:.4} (last 10 s {adapt_late:.4})"
    );
    assert!(adapt < 0.7 * base);
    assert!(adapt_late < 0.3 * base_late);
}

#[test]
fn lqr_with_integral_action_removes_a_constant_tracking_error() {
    // Design on a short-period model; fly a mismatched one with an input bias.
    let a = DMatrix::from_row_slice(2, 2, &[-0.8, 1.0, -3.0, -1.2]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, -4.0]);
    let config = LqrIntegralConfig {
        a: rows(&a),
        b: rows(&b),
        c: vec![vec![0.0, 1.0]],
        q: diag(&[1.0, 1.0, 10.0]),
        r: vec![vec![1.0]],
    };
    let period = 0.01;
    let mut lqr = LqrIntegral::new(&config, period).expect("valid");
    assert!(lqr
        .closed_loop()
        .complex_eigenvalues()
        .iter()
        .all(|l| l.re < 0.0));
    let a_true = DMatrix::from_row_slice(2, 2, &[-0.6, 1.1, -4.0, -0.9]);
    let d = zoh(&a_true, &b, period).expect("discretises");
    let mut x = DVector::zeros(2);
    let r = 0.2;
    let mut u = [0.0];
    let mut err = Vec::new();
    for _ in 0..3000 {
        let xs: Vec<f64> = x.iter().copied().collect();
        lqr.step(&xs, &[r], &[0.0], &mut u).expect("lengths");
        err.push(r - x[1]);
        x = &d.ad * &x + &d.bd * (u[0] + 0.05);
    }
    println!(
        "LQR+I: tracking error at 1 s {:.4}, at 30 s {:.2e}",
        err[100],
        err[err.len() - 1]
    );
    assert!(err[100].abs() > 1e-3);
    assert!(err[err.len() - 1].abs() < 1e-6);
}

#[test]
fn state_feedback_is_the_stated_map() {
    let mut sf = StateFeedback::new(&StateFeedbackConfig {
        k: vec![vec![1.0, 2.0], vec![0.5, -1.0]],
        k_r: vec![vec![3.0], vec![-2.0]],
    })
    .expect("valid");
    let mut u = [0.0; 2];
    sf.step(&[1.0, -1.0], &[0.5], &[0.1, 0.2], &mut u)
        .expect("lengths");
    assert!((u[0] - (-(1.0 - 2.0) + 1.5 - 0.1)).abs() < 1e-15);
    assert!((u[1] - (-(0.5 + 1.0) - 1.0 - 0.2)).abs() < 1e-15);
    assert!(sf.step(&[1.0], &[0.5], &[0.1, 0.2], &mut u).is_err());
}

#[test]
fn divergence_in_flight_leaves_the_baseline_alone_flying() {
    let mut aug = ocm_augmentation();
    aug.basis.terms = vec![BasisTerm::State, BasisTerm::SigmaPiAero];
    let mut adaptive = InnerLoopController::new(&inner_loop_config(Some(aug))).expect("valid");
    let mut alone = InnerLoopController::new(&inner_loop_config(None)).expect("valid");
    let uncertainty = DMatrix::from_row_slice(3, 3, &[1.5, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
    let mut plant = RatePlant::new(&uncertainty, 0.01);
    let mut events = 0;
    for k in 0..1000 {
        let t = k as f64 * 0.01;
        let delta = [0.2, -0.1, 0.05];
        let z = [0.0, 0.0];
        let x: Vec<f64> = plant.x.iter().copied().collect();
        // A failed air-data sample at 2 s: q̄ = NaN reaches Φ through the sigma-pi terms.
        let q = if k == 200 { f64::NAN } else { 1.0 };
        let inputs = InnerLoopInputs {
            delta: &delta,
            x: &x,
            z: &z,
            dynamic_pressure: q,
            alpha: 0.05,
            beta: 0.0,
        };
        let out = adaptive.step(t, &inputs).expect("lengths");
        let _ = alone.step(t, &inputs).expect("lengths");
        let status = out.adaptation.expect("augmented");
        assert!(out.command_finite, "t = {t}");
        if status.diverged {
            events += 1;
            assert_eq!(k, 200);
        }
        assert_eq!(status.tripped, k >= 200);
        assert_eq!(status.active, k < 200);
        if k < 200 && k > 10 {
            assert!(adaptive.u_ad().iter().any(|v| *v != 0.0));
        }
        if k >= 200 {
            // u_ad = 0: exactly the baseline-alone command for the same measurements.
            assert!(adaptive.u_ad().iter().all(|v| *v == 0.0));
            for (a, b) in adaptive.command().iter().zip(alone.command()) {
                assert!(
                    (a - b).abs() <= 1e-12 * b.abs().max(1.0),
                    "t = {t}: {a} vs {b}"
                );
            }
        }
        let u = adaptive.command().to_vec();
        plant.advance(&u, &z);
    }
    assert_eq!(events, 1);
}

#[test]
fn a_slow_surface_flies_dynamic_inversion_until_engaged_then_the_quasi_steady_command() {
    // Three surfaces (B₁ square): the plant's first, third and fifth columns. Without an
    // augmentation u_ad = 0, so until the slow surface engages the loop is the plain one bit for
    // bit; at the first engaged step the other surfaces keep their dynamic-inversion commands and
    // surface 1's is study 001's Eq. (100), computed here from B₁⁻¹, A₁₁, A₁₂ and the plain loop's
    // ẋ_d = v + A₁₁x + A₁₂z.
    let (a11, a12, b1_wide) = plant_matrices();
    let b1 = DMatrix::from_columns(&[b1_wide.column(0), b1_wide.column(2), b1_wide.column(4)]);
    let mut plain_config = inner_loop_config(None);
    plain_config.baseline.b1 = rows(&b1);
    let slow = SlowSurfaceConfig {
        surface: 1,
        epsilon: 0.05,
        lambda_per_s: 40.0,
        engage_at_s: 0.5,
        engage_below_epsilon: None,
    };
    let mut slow_config = plain_config.clone();
    slow_config.slow_surface = Some(slow.clone());
    let mut plain = InnerLoopController::new(&plain_config).expect("plain");
    let mut sp = InnerLoopController::new(&slow_config).expect("slow surface");
    let w = b1.clone().try_inverse().expect("invertible");
    let period = 0.01;
    let mut z_prev = [0.0, 0.0];
    for k in 0..60 {
        let t = k as f64 * period;
        let x = [0.1 * (t * 3.0).sin(), -0.05 * t, 0.02];
        let z = [0.01 * (t * 2.0).cos(), -0.003 * t];
        let inputs = InnerLoopInputs {
            delta: &[0.2, 0.1, 0.0],
            x: &x,
            z: &z,
            dynamic_pressure: 1.0,
            alpha: 0.0,
            beta: 0.0,
        };
        plain.step(t, &inputs).expect("plain step");
        sp.step(t, &inputs).expect("slow step");
        let (u_plain, u_sp) = (plain.command().to_vec(), sp.command().to_vec());
        if t < slow.engage_at_s - 1e-9 {
            assert_eq!(
                u_plain, u_sp,
                "t = {t}: dynamic inversion before the engagement"
            );
        } else {
            // Only the first engaged step shares the plain loop's history.
            let xv = DVector::from_column_slice(&x);
            let zv = DVector::from_column_slice(&z);
            let v = DVector::from_column_slice(plain.baseline().pseudo_control());
            let xdot_d = &v + &a11 * &xv + &a12 * &zv;
            let zdot = (&zv - DVector::from_column_slice(&z_prev)) / period;
            let wj = w.row(1);
            let el = slow.eps_lambda();
            let expected = (wj * (&a11 * &xdot_d + &a12 * &zdot))[(0, 0)] / el
                - (wj * (&a11 * &xv + &a12 * &zv))[(0, 0)];
            assert!(
                (u_sp[1] - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                "t = {t}: {} against Eq. (100)'s {expected}",
                u_sp[1]
            );
            assert!((u_sp[1] - u_plain[1]).abs() > 1e-6, "it is another command");
            assert_eq!((u_sp[0], u_sp[2]), (u_plain[0], u_plain[2]));
            break;
        }
        z_prev = z;
    }
    // The law is designed on B = [0; G]: G's slow row is no longer the identity's.
    let g = sp.slow_surface().expect("configured").weight_error_input();
    assert!(
        (g - DMatrix::<f64>::identity(3, 3)).abs().max() > 1e-3,
        "{g}"
    );
    // More surfaces than axes: refused by key.
    let mut wide = inner_loop_config(None);
    wide.slow_surface = Some(slow);
    let e = InnerLoopController::new(&wide)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("slow_surface.surface") && e.contains("as many surfaces as axes"),
        "{e}"
    );
}
