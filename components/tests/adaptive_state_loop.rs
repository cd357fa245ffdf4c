//! The full-state loop (`kind = "state_loop"`): the reference model is the baseline's nominal
//! closed loop (checked against its closed form), MRAC on it learns a matched uncertainty under
//! persistent excitation (the weights converge to `Θ*`), LQR with integral action removes a steady
//! error, and bad designs are refused with the key.
use aeroloop_components::adaptive::{
    AdaptiveLawConfig, AugmentationConfig, BasisConfig, BasisTerm, DivergenceConfig, GainConfig,
    LawConfig, LqrIntegralConfig, StateBaselineConfig, StateFeedbackDesignConfig, StateLoopConfig,
    StateLoopController, WeightBoundConfig,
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
            max_weight_norm: 49.0,
            max_u_ad: 1e3,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        theta0: None,
        regressor_norm: None,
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
        assert!(
            (c.reference_state()[0] - closed_form).abs() < 1e-12,
            "t = {t}"
        );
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

/// The vector slow-actuator command at `n = 1` against the scalar controller of study 001 (an
/// independent implementation of the scalar formulas): the same `x` sequence gives the same
/// commands, for MRAC and OCM, with `ε` fixed and after an `ε̂` update.
#[test]
fn the_slow_actuator_loop_reduces_to_study_001s_scalar_controller() {
    use aeroloop_components::adaptive::{SlowActuatorConfig, SlowActuatorLawInput};
    use aeroloop_components::{
        AdaptiveLaw as ScalarLaw, CommandForm, EpsilonSource, LawGain, ReferenceConfig,
        ScalarController, ScalarControllerConfig,
    };
    let cases = [
        (LawConfig::Mrac, None, LawGain::B),
        (LawConfig::Ocm { nu: 0.5 }, Some(0.5), LawGain::B),
        (LawConfig::Mrac, None, LawGain::B1),
        (LawConfig::Ocm { nu: 0.5 }, Some(0.5), LawGain::B1),
    ];
    for (law, nu, gain) in cases {
        let scalar_config = ScalarControllerConfig {
            a: -1.0,
            b: 1.0,
            a_m: -5.0,
            b_m: 1.0,
            epsilon: 0.1,
            lambda: -1.0,
            x_m0: 0.0,
            // r ≡ 0 (amplitude 0): a zero-order hold of r is then exact, like the scalar
            // controller's closed-form model.
            reference: ReferenceConfig {
                amplitude: 0.0,
                frequency_rad_s: 1.0,
            },
            command: CommandForm::SlowActuator,
            law: if nu.is_some() {
                ScalarLaw::Ocm
            } else {
                ScalarLaw::Mrac
            },
            gamma: 1000.0,
            nu,
            law_input_gain: gain,
            epsilon_source: EpsilonSource::Config,
        };
        let mut scalar = ScalarController::new(&scalar_config).expect("valid");
        let mut law_config = mrac(1000.0, vec![vec![1.0]]);
        law_config.law = law;
        law_config.bound = WeightBoundConfig::NormClip { max_norm: 1e6 };
        let config = StateLoopConfig {
            baseline: StateBaselineConfig::SlowActuator(SlowActuatorConfig {
                a: vec![vec![-1.0]],
                b: vec![vec![1.0]],
                a_m: vec![vec![-5.0]],
                b_m: vec![vec![1.0]],
                epsilon: vec![0.1],
                lambda: vec![-1.0],
                law_input_gain: match gain {
                    LawGain::B => SlowActuatorLawInput::B,
                    LawGain::B1 => SlowActuatorLawInput::B1,
                },
            }),
            augmentation: Some(AugmentationConfig {
                law: law_config,
                basis: BasisConfig {
                    terms: vec![BasisTerm::State, BasisTerm::References],
                    dynamic_pressure_ref: None,
                },
            }),
        };
        let mut vector = StateLoopController::new(&config, T).expect("valid");
        // A plant with θ* = 0.1 and a slow actuator, started off the origin.
        let (mut x, mut u) = (0.5, 0.0);
        for k in 0..2000 {
            let t = k as f64 * T;
            if k == 1000 && gain == LawGain::B {
                // An estimate arrives: both controllers take ε̂ = 0.12 (with the law on B; with
                // B₁ = A⁻¹BεΛ the law would move with it, which the node refuses).
                assert!(vector.set_epsilon(0, 0.12));
                scalar.set_epsilon(0.12);
            }
            let expected = scalar.step(t, T, x).u_c;
            vector.step(t, &[x], &[0.0]).expect("lengths");
            let got = vector.command()[0];
            assert!(
                (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
                "{law:?} {gain:?} step {k}: {got} vs {expected}"
            );
            // Actuator (exact) and plant (RK4) over the frame.
            let eps_lambda = -0.1_f64; // ε = 0.1, λ = −1
            u = got + (u - got) * (eps_lambda * T).exp();
            x = plant_step(x, u, -1.0, 1.0, 0.1);
        }
    }
}

/// The node takes ε̂ for an input from the estimate's parameters, keeps the configured ε before
/// one arrives and after a non-positive one, and refuses ε̂ for a baseline without ε.
#[test]
fn the_state_loop_node_takes_epsilon_from_the_estimate() {
    use aeroloop_components::{StateLoopNode, StateLoopNodeConfig};
    use aeroloop_schemas::{Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore};
    let text = r#"
state_indices = [0]
epsilon_estimates = [{ input = 0, param = 0 }]
pilot = [{ axis = 0, kind = "step", amplitude = 1.0, start_s = 0.0, duration_s = 100.0 }]
[baseline]
kind = "slow_actuator"
a = [[-1.0]]
b = [[1.0]]
a_m = [[-5.0]]
b_m = [[1.0]]
epsilon = [0.1]
lambda = [-1.0]
law_input_gain = "b"
"#;
    let config: StateLoopNodeConfig = toml::from_str(text).expect("parses");
    assert!(config.validate(T).is_empty(), "{:#?}", config.validate(T));
    let mut node = StateLoopNode::new(&config, T).expect("valid");
    let command = |node: &mut StateLoopNode, x: f64, params: &[f64]| {
        let mut e = Estimate::blank(NodeRole::Estimator);
        e.set(&[x]).expect("capacity");
        e.set_params(params, &vec![0.0; params.len()])
            .expect("capacity");
        let inputs = Inputs {
            estimate: Some(e),
            ..Inputs::default()
        };
        let mut out = Outputs::default();
        let time = FrameTime {
            frame: 0,
            t: 0.0,
            dt: T,
        };
        node.step(&time, &inputs, &mut out);
        out.command.expect("a command").values()[0]
    };
    // u_c = (a/b)(a_m/(ελ) − 1) x + (a b_m/(b ε λ)) r at x = 0.2, r = 1 (the model at rest:
    // the reference input is the only drive).
    let (a, b, a_m, b_m, lambda, x, r) = (-1.0, 1.0, -5.0, 1.0, -1.0, 0.2, 1.0);
    let expected =
        |eps: f64| (a / b) * (a_m / (eps * lambda) - 1.0) * x + (a * b_m / (b * eps * lambda)) * r;
    let u0 = command(&mut node, 0.2, &[]);
    assert!(
        (u0 - expected(0.1)).abs() < 1e-9,
        "{u0} vs {}",
        expected(0.1)
    );
    let mut node = StateLoopNode::new(&config, T).expect("valid");
    let u1 = command(&mut node, 0.2, &[0.25]);
    assert!(
        (u1 - expected(0.25)).abs() < 1e-9,
        "{u1} vs {}",
        expected(0.25)
    );
    let mut node = StateLoopNode::new(&config, T).expect("valid");
    let u2 = command(&mut node, 0.2, &[-0.3]);
    assert!(
        (u2 - expected(0.1)).abs() < 1e-9,
        "{u2}: a negative ε̂ is not taken"
    );

    let lqr = r#"
state_indices = [0]
epsilon_estimates = [{ input = 0, param = 0 }]
[baseline]
kind = "lqr_integral"
a = [[-1.0]]
b = [[1.0]]
c = [[1.0]]
q = [[1.0, 0.0], [0.0, 1.0]]
r = [[1.0]]
"#;
    let config: StateLoopNodeConfig = toml::from_str(lqr).expect("parses");
    let keys: Vec<String> = config.validate(T).into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["epsilon_estimates[0]"]);
}

/// Review fixes: the slow-actuator matching needs a stable, invertible nominal plant; sigma-pi
/// terms (which need air data) are refused; a reset restores the configured ε.
#[test]
fn slow_actuator_designs_are_checked_and_reset_restores_epsilon() {
    use aeroloop_components::adaptive::{SlowActuatorConfig, SlowActuatorLawInput};
    let slow = |a: f64, b: f64| StateLoopConfig {
        baseline: StateBaselineConfig::SlowActuator(SlowActuatorConfig {
            a: vec![vec![a]],
            b: vec![vec![b]],
            a_m: vec![vec![-5.0]],
            b_m: vec![vec![1.0]],
            epsilon: vec![0.1],
            lambda: vec![-1.0],
            law_input_gain: SlowActuatorLawInput::B,
        }),
        augmentation: None,
    };
    for a in [0.0, 0.5] {
        let errors = slow(a, 1.0).validate(T);
        assert!(
            errors
                .iter()
                .any(|e| e.key == "baseline.a" && e.reason.contains("Hurwitz")),
            "a = {a}: {errors:#?}"
        );
    }
    // A 2×2 input matrix that is singular to 1e-14: numerically not invertible.
    let nearly_singular = StateLoopConfig {
        baseline: StateBaselineConfig::SlowActuator(SlowActuatorConfig {
            a: vec![vec![-1.0, 0.0], vec![0.0, -2.0]],
            b: vec![vec![1.0, 1.0], vec![1.0, 1.0 + 1e-14]],
            a_m: vec![vec![-5.0, 0.0], vec![0.0, -5.0]],
            b_m: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            epsilon: vec![0.1, 0.1],
            lambda: vec![-1.0, -1.0],
            law_input_gain: SlowActuatorLawInput::B,
        }),
        augmentation: None,
    };
    let errors = nearly_singular.validate(T);
    assert!(
        errors
            .iter()
            .any(|e| e.key == "baseline.b" && e.reason.contains("conditioned")),
        "{errors:#?}"
    );
    let mut config = slow(-1.0, 1.0);
    config.augmentation = Some(AugmentationConfig {
        law: mrac(10.0, vec![vec![1.0]]),
        basis: BasisConfig {
            terms: vec![BasisTerm::State, BasisTerm::SigmaPiAero],
            dynamic_pressure_ref: None,
        },
    });
    let errors = config.validate(T);
    assert!(
        errors
            .iter()
            .any(|e| e.key == "augmentation.basis.terms[1]"),
        "{errors:#?}"
    );
    let mut c = StateLoopController::new(&slow(-1.0, 1.0), T).expect("valid");
    assert!(c.set_epsilon(0, 0.5));
    assert_eq!(c.epsilon(0), Some(0.5));
    c.reset();
    assert_eq!(c.epsilon(0), Some(0.1));
}

/// The largest real part of the frozen-regressor MRAC loop `ė = A_m e + B_plant y`,
/// `ẏ = −g (P B_law)ᵀ e`, computed here from its definition (P of `A_m = −5 I`, `Q = I` is
/// `0.1 I`), independently of the law's own check.
fn frozen_abscissa(
    b_plant: &nalgebra::DMatrix<f64>,
    b_law: &nalgebra::DMatrix<f64>,
    g: f64,
) -> f64 {
    use nalgebra::DMatrix;
    let n = b_plant.nrows();
    let a_m = DMatrix::<f64>::identity(n, n) * -5.0;
    let p = DMatrix::<f64>::identity(n, n) * 0.1;
    let mut m = DMatrix::zeros(2 * n, 2 * n);
    m.view_mut((0, 0), (n, n)).copy_from(&a_m);
    m.view_mut((0, n), (n, n)).copy_from(b_plant);
    m.view_mut((n, 0), (n, n))
        .copy_from(&((&p * b_law).transpose() * -g));
    m.complex_eigenvalues()
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn the_slow_actuator_law_on_b_is_refused_where_it_is_no_lyapunov_design() {
    use aeroloop_components::adaptive::{
        ErrorDynamics, ErrorPropagation, SlowActuatorConfig, SlowActuatorLawInput,
    };
    use nalgebra::DMatrix;
    // Issue 14's case: A = [[−0.5, 2], [−2, −0.5]] (Hurwitz, lightly damped), B = I, εΛ = −0.1 I.
    let a = DMatrix::from_row_slice(2, 2, &[-0.5, 2.0, -2.0, -0.5]);
    let b1 = a
        .clone()
        .lu()
        .solve(&DMatrix::identity(2, 2))
        .expect("A invertible")
        * -0.1;
    let eye = DMatrix::<f64>::identity(2, 2);
    // Why: in slow time the weight error enters through B₁. At Γ‖Φ‖² = 1e4 the loop designed on B
    // is unstable (+2.08), the one designed on B₁ stable (−0.53).
    let on_b = frozen_abscissa(&b1, &eye, 1e4);
    let on_b1 = frozen_abscissa(&b1, &b1, 1e4);
    assert!((on_b - 2.08).abs() < 0.01, "on B: {on_b}");
    assert!((on_b1 + 0.53).abs() < 0.01, "on B₁: {on_b1}");
    let config = |gain| StateLoopConfig {
        baseline: StateBaselineConfig::SlowActuator(SlowActuatorConfig {
            a: vec![vec![-0.5, 2.0], vec![-2.0, -0.5]],
            b: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            a_m: vec![vec![-5.0, 0.0], vec![0.0, -5.0]],
            b_m: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            epsilon: vec![0.1, 0.1],
            lambda: vec![-1.0, -1.0],
            law_input_gain: gain,
        }),
        augmentation: Some(AugmentationConfig {
            law: mrac(1.0, vec![vec![1.0, 0.0], vec![0.0, 1.0]]),
            basis: BasisConfig {
                terms: vec![BasisTerm::Bias],
                dynamic_pressure_ref: None,
            },
        }),
    };
    let errors = config(SlowActuatorLawInput::B).validate(T);
    assert!(
        errors.iter().any(|e| e.key == "baseline.law_input_gain"
            && e.reason.contains("symmetric positive definite")
            && e.reason.contains("\"b1\"")),
        "{errors:#?}"
    );
    assert_eq!(config(SlowActuatorLawInput::B1).validate(T), []);

    // Where B⁻¹B₁ is symmetric positive definite (a diagonal A) the B form stands, and the Γ·T
    // check models it in slow time: the weight error through B₁, the law on B.
    let diagonal = |gamma: f64| StateLoopConfig {
        baseline: StateBaselineConfig::SlowActuator(SlowActuatorConfig {
            a: vec![vec![-1.0, 0.0], vec![0.0, -2.0]],
            b: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            a_m: vec![vec![-5.0, 0.0], vec![0.0, -5.0]],
            b_m: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            epsilon: vec![0.1, 0.1],
            lambda: vec![-1.0, -1.0],
            law_input_gain: SlowActuatorLawInput::B,
        }),
        augmentation: Some(AugmentationConfig {
            law: mrac(gamma, vec![vec![1.0, 0.0], vec![0.0, 1.0]]),
            basis: BasisConfig {
                terms: vec![BasisTerm::Bias],
                dynamic_pressure_ref: None,
            },
        }),
    };
    let radii = |gamma: f64| {
        let (rho, phi) = diagonal(gamma).euler_check(T).expect("a radius");
        let a_m = DMatrix::<f64>::identity(2, 2) * -5.0;
        // B₁ = A⁻¹ B εΛ = diag(−1, −2)⁻¹ · (−0.1) = diag(0.1, 0.05).
        let b1_diag = DMatrix::from_row_slice(2, 2, &[0.1, 0.0, 0.0, 0.05]);
        let law = mrac(gamma, vec![vec![1.0, 0.0], vec![0.0, 1.0]]);
        let slow_time = law
            .euler_spectral_radius(
                &ErrorDynamics::new(a_m.clone(), eye.clone()).with_plant_input(b1_diag),
                T,
                phi,
                ErrorPropagation::Exact,
            )
            .expect("radius");
        let fast_time = law
            .euler_spectral_radius(
                &ErrorDynamics::new(a_m, eye.clone()),
                T,
                phi,
                ErrorPropagation::Exact,
            )
            .expect("radius");
        (rho, slow_time, fast_time)
    };
    // Γ = 1e4: the (A_m, B) model would refuse it (radius ≥ 1), the slow-time loop takes it.
    let (rho, slow, fast) = radii(1e4);
    assert_eq!(rho, slow, "the check flies the slow-time model");
    assert!(fast >= 1.0 && slow < 1.0, "fast {fast}, slow {slow}");
    assert_eq!(diagonal(1e4).validate(T), []);
    // Γ = 1e5: unstable in slow time too, and refused.
    let (rho, _, _) = radii(1e5);
    assert!(rho >= 1.0, "{rho}");
    let errors = diagonal(1e5).validate(T);
    assert!(
        errors.iter().any(|e| e.key == "augmentation.law.gamma"),
        "{errors:#?}"
    );
}

#[test]
fn the_lqr_reference_is_the_exact_sampled_nominal_loop_so_the_error_is_zero_on_the_nominal_plant() {
    // ẋ = −x + u, a unit step. With the continuous loop's zero-order hold as the reference the
    // error was O(T) (max |e_ξ| 0.0074, 0.0037, 0.0018 at T = 0.02, 0.01, 0.005: issue 14); the
    // exact sampled loop tracks the nominal plant to rounding.
    let config = StateLoopConfig {
        baseline: StateBaselineConfig::LqrIntegral(LqrIntegralConfig {
            a: vec![vec![-1.0]],
            b: vec![vec![1.0]],
            c: vec![vec![1.0]],
            q: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            r: vec![vec![1.0]],
        }),
        augmentation: Some(AugmentationConfig {
            law: mrac(1.0, vec![vec![1.0, 0.0], vec![0.0, 1.0]]),
            basis: BasisConfig {
                terms: vec![BasisTerm::State],
                dynamic_pressure_ref: None,
            },
        }),
    };
    for period in [0.02, 0.01, 0.005] {
        let mut c = StateLoopController::new(&config, period).expect("valid");
        // The nominal plant, exactly under the held command: x⁺ = e^{−T} x + (1 − e^{−T}) u.
        let decay = (-period).exp();
        let mut x = 0.0_f64;
        let mut worst = 0.0_f64;
        let steps = (10.0 / period) as usize;
        for k in 0..steps {
            c.step(k as f64 * period, &[x], &[1.0]).expect("lengths");
            worst = c.error().iter().fold(worst, |w, e| w.max(e.abs()));
            x = decay * x + (1.0 - decay) * c.command()[0];
        }
        assert!(worst < 1e-12, "T = {period}: max |e| = {worst:e}");
        // And the loop did move: x follows the step (a constant r, the integral settles C x → r).
        assert!((x - 1.0).abs() < 0.05, "T = {period}: x = {x}");
    }
}
