//! The full-state loop (`kind = "state_loop"`): the reference model is the baseline's nominal
//! closed loop (checked against its closed form), MRAC on it learns a matched uncertainty under
//! persistent excitation (the weights converge to `Θ*`), LQR with integral action removes a steady
//! error, and bad designs are refused with the key.
use aeroloop_components::adaptive::{
    AdaptiveLawConfig, AugmentationConfig, BasisConfig, BasisTerm, DivergenceConfig, GainConfig,
    LawConfig, LqrIntegralConfig, StateBaselineConfig, StateFeedbackDesignConfig,
    StateLoopConfig, StateLoopController, WeightBoundConfig,
};

const T: f64 = 0.01;

fn mrac(gamma: f64, q: Vec<Vec<f64>>) -> AdaptiveLawConfig {
    AdaptiveLawConfig {
        law: LawConfig::Mrac,
        gamma: GainConfig::Scalar(gamma),
        q,
        bound: WeightBoundConfig::Projection {
            theta_max: 50.0,
            epsilon: 0.1,
        },
        divergence: DivergenceConfig {
            max_weight_norm: 1e3,
            max_u_ad: 1e3,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        theta0: None,
    }
}

/// Scalar `ẋ = a x + b u`, `u = −k x + k_r r`: `A_m = a − b k = −2`, `B_m = b k_r = 2`.
fn scalar_feedback() -> StateLoopConfig {
    StateLoopConfig {
        baseline: StateBaselineConfig::StateFeedback(StateFeedbackDesignConfig {
            a: vec![vec![1.0]],
            b: vec![vec![1.0]],
            k: vec![vec![3.0]],
            k_r: vec![vec![2.0]],
        }),
        augmentation: None,
    }
}

/// RK4 of `ẋ = a x + b (u + θ* x)` over `T` with `u` held, in 10 sub-steps: the plant the test
/// flies, independent of the controller's discretisation.
fn plant_step(x: f64, u: f64, a: f64, b: f64, theta: f64) -> f64 {
    let f = |x: f64| a * x + b * (u + theta * x);
    let h = T / 10.0;
    let mut x = x;
    for _ in 0..10 {
        let k1 = f(x);
        let k2 = f(x + 0.5 * h * k1);
        let k3 = f(x + 0.5 * h * k2);
        let k4 = f(x + h * k3);
        x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    x
}

#[test]
fn the_reference_model_is_the_nominal_closed_loop() {
    let mut c = StateLoopController::new(&scalar_feedback(), T).expect("valid");
    for k in 0..200 {
        c.step(k as f64 * T, &[0.0], &[1.0]).expect("lengths");
        let t = k as f64 * T;
        let closed_form = 1.0 - (-2.0 * t).exp();
        assert!((c.reference_state()[0] - closed_form).abs() < 1e-12, "t = {t}");
    }
    // The command is −k x + k_r r: at x = 0.5, r = 1 it is 0.5.
    c.step(2.0, &[0.5], &[1.0]).expect("lengths");
    assert!((c.command()[0] - 0.5).abs() < 1e-12);
}

#[test]
fn mrac_on_the_closed_loop_learns_a_matched_uncertainty() {
    let theta_star = -2.5; // the plant is a = 1 + b θ* different from its design
    let mut config = scalar_feedback();
    config.augmentation = Some(AugmentationConfig {
        law: mrac(20.0, vec![vec![2.0]]),
        basis: BasisConfig {
            terms: vec![BasisTerm::State],
            dynamic_pressure_ref: None,
        },
    });
    let mut c = StateLoopController::new(&config, T).expect("valid");
    let (mut x, mut u) = (0.0, 0.0);
    let mut late_error = 0.0_f64;
    for k in 0..6000 {
        let t = k as f64 * T;
        // A sum of sinusoids: persistently exciting for the one weight.
        let r = (1.3 * t).sin() + 0.5 * (3.1 * t).sin();
        c.step(t, &[x], &[r]).expect("lengths");
        u = c.command()[0];
        if t > 50.0 {
            late_error = late_error.max(c.error()[0].abs());
        }
        x = plant_step(x, u, 1.0, 1.0, theta_star);
    }
    let _ = u;
    // Θ converges to Θ* (with u = −k x + k_r r − Θᵀx the uncertainty is cancelled at Θ = θ*).
    let theta = c.law().expect("augmented").weights()[(0, 0)];
    assert!(
        (theta - theta_star).abs() < 0.05 * theta_star.abs(),
        "Θ = {theta}, Θ* = {theta_star}"
    );
    assert!(late_error < 0.02, "late |e| = {late_error}");
}

#[test]
fn lqr_with_integral_action_removes_the_steady_error() {
    // Design on a = −1, b = 1; fly a plant with a = −0.3, b = 0.6 (a mismatch the integral must absorb).
    let config = StateLoopConfig {
        baseline: StateBaselineConfig::LqrIntegral(LqrIntegralConfig {
            a: vec![vec![-1.0]],
            b: vec![vec![1.0]],
            c: vec![vec![1.0]],
            q: vec![vec![1.0, 0.0], vec![0.0, 10.0]],
            r: vec![vec![0.1]],
        }),
        augmentation: None,
    };
    let mut c = StateLoopController::new(&config, T).expect("valid");
    assert_eq!((c.states(), c.references(), c.inputs()), (1, 1, 1));
    let mut x = 0.0;
    for k in 0..3000 {
        c.step(k as f64 * T, &[x], &[1.0]).expect("lengths");
        x = plant_step(x, c.command()[0], -0.3, 0.6, 0.0);
    }
    assert!((x - 1.0).abs() < 1e-3, "x = {x}");
    // The reference model's integral state is [x; ξ]: two entries.
    assert_eq!(c.reference_state().len(), 2);
}

#[test]
fn bad_designs_are_refused_with_the_key() {
    let mut config = scalar_feedback();
    if let StateBaselineConfig::StateFeedback(sf) = &mut config.baseline {
        sf.k = vec![vec![0.5]]; // a − b k = 0.5: unstable
    }
    let errors = config.validate(T);
    assert!(
        errors
            .iter()
            .any(|e| e.key == "baseline.k" && e.reason.contains("does not stabilise")),
        "{errors:#?}"
    );
    let mut config = scalar_feedback();
    if let StateBaselineConfig::StateFeedback(sf) = &mut config.baseline {
        sf.k_r = vec![vec![1.0], vec![2.0]];
    }
    assert!(config.validate(T).iter().any(|e| e.key == "baseline.k_r"));
    // Q of the law sized for the wrong error dynamics (LQR: n + p = 2).
    let config = StateLoopConfig {
        baseline: StateBaselineConfig::LqrIntegral(LqrIntegralConfig {
            a: vec![vec![-1.0]],
            b: vec![vec![1.0]],
            c: vec![vec![1.0]],
            q: vec![vec![1.0, 0.0], vec![0.0, 10.0]],
            r: vec![vec![0.1]],
        }),
        augmentation: Some(AugmentationConfig {
            law: mrac(10.0, vec![vec![1.0]]),
            basis: BasisConfig {
                terms: vec![BasisTerm::State, BasisTerm::Bias],
                dynamic_pressure_ref: None,
            },
        }),
    };
    let errors = config.validate(T);
    assert!(
        errors.iter().any(|e| e.key == "augmentation.law.q"),
        "{errors:#?}"
    );
    // An LQR weight that is not positive definite is blamed on `baseline.r`.
    let config = StateLoopConfig {
        baseline: StateBaselineConfig::LqrIntegral(LqrIntegralConfig {
            a: vec![vec![-1.0]],
            b: vec![vec![1.0]],
            c: vec![vec![1.0]],
            q: vec![vec![1.0, 0.0], vec![0.0, 10.0]],
            r: vec![vec![-0.1]],
        }),
        augmentation: None,
    };
    assert!(config.validate(T).iter().any(|e| e.key == "baseline.r"));
}

mod alloc_counter;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn a_state_loop_step_does_not_allocate() {
    let mut config = StateLoopConfig {
        baseline: StateBaselineConfig::LqrIntegral(LqrIntegralConfig {
            a: vec![vec![-1.0, 0.9], vec![0.8, -1.1]],
            b: vec![vec![0.0], vec![-0.2]],
            c: vec![vec![0.0, 1.0]],
            q: vec![
                vec![1.0, 0.0, 0.0],
                vec![0.0, 1.0, 0.0],
                vec![0.0, 0.0, 10.0],
            ],
            r: vec![vec![0.01]],
        }),
        augmentation: None,
    };
    config.augmentation = Some(AugmentationConfig {
        law: AdaptiveLawConfig {
            law: LawConfig::Ocm { nu: 1.0 },
            ..mrac(
                10.0,
                vec![
                    vec![2.0, 0.0, 0.0],
                    vec![0.0, 2.0, 0.0],
                    vec![0.0, 0.0, 2.0],
                ],
            )
        },
        basis: BasisConfig {
            terms: vec![BasisTerm::State, BasisTerm::References, BasisTerm::Bias],
            dynamic_pressure_ref: None,
        },
    });
    let mut c = StateLoopController::new(&config, T).expect("valid");
    c.step(0.0, &[0.0, 0.0], &[0.0]).expect("lengths");
    let n = alloc_counter::allocations_in(|| {
        for k in 1..1000 {
            let t = k as f64 * T;
            std::hint::black_box(c.step(t, &[0.01 * t.sin(), 0.02], &[t.cos()]).ok());
        }
    });
    assert_eq!(n, 0);
    assert!(c.command()[0].is_finite());
}
