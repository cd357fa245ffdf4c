//! Bad configuration is refused with the key and the reason: non-Hurwitz `A_m`, `Γ` not
//! positive definite, dimension mismatches, a basis that does not fit the plant; and a scenario
//! table parses (with unknown keys refused).
use aeroloop_components::adaptive::{
    AdaptiveLaw, AdaptiveLawConfig, AdaptiveLawError, AugmentationConfig, BasisConfig, BasisTerm,
    DivergenceConfig, ErrorDynamics, ErrorPropagation, GainConfig, InnerLoopConfig,
    InnerLoopController, LawConfig, LinearReferenceConfig, LinearReferenceModel, LqrIntegralConfig,
    PiDynamicInversionConfig, PlantDimensions, SecondOrderAxisConfig, SecondOrderReferenceConfig,
    WeightBoundConfig,
};
use aeroloop_components::ConfigError;
use nalgebra::DMatrix;

/// Asserts that `errors` holds one for `key` whose reason contains `reason`.
#[track_caller]
fn check(errors: &[ConfigError], key: &str, reason: &str) {
    assert!(
        errors
            .iter()
            .any(|e| e.key == key && e.reason.contains(reason)),
        "no error `{key}`: …{reason}… in {errors:#?}"
    );
}

fn eye(n: usize, v: f64) -> Vec<Vec<f64>> {
    (0..n)
        .map(|i| (0..n).map(|j| if i == j { v } else { 0.0 }).collect())
        .collect()
}

fn law(gamma: GainConfig, q: Vec<Vec<f64>>) -> AdaptiveLawConfig {
    AdaptiveLawConfig {
        law: LawConfig::Ocm { nu: 1.0 },
        gamma,
        q,
        bound: WeightBoundConfig::Projection {
            theta_max: 10.0,
            epsilon: 0.1,
        },
        divergence: DivergenceConfig {
            // Below θ_max = 10: a trip one column can reach.
            max_weight_norm: 9.0,
            max_u_ad: 100.0,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        theta0: None,
        regressor_norm: None,
    }
}

/// 2 axes, 3 surfaces, no `z`; OCM on `[state, bias]` (3 functions).
fn inner_loop() -> InnerLoopConfig {
    InnerLoopConfig {
        slow_surface: None,
        period_s: 0.01,
        reference: SecondOrderReferenceConfig {
            axes: vec![
                SecondOrderAxisConfig {
                    omega_rad_s: 2.0,
                    zeta: 0.7,
                    gain: 1.0,
                };
                2
            ],
        },
        baseline: PiDynamicInversionConfig {
            k_p: vec![2.8, 2.8],
            k_i: vec![4.0, 4.0],
            a11: vec![vec![-1.0, 0.0], vec![0.0, -1.0]],
            a12: None,
            b1: vec![vec![1.0, -1.0, 0.2], vec![1.0, 1.0, 0.0]],
            surface_weights: None,
        },
        augmentation: Some(AugmentationConfig {
            law: law(GainConfig::Scalar(10.0), eye(4, 2.0)),
            basis: BasisConfig {
                terms: vec![BasisTerm::State, BasisTerm::Bias],
                dynamic_pressure_ref: None,
            },
        }),
    }
}

#[test]
fn the_reference_inner_loop_is_valid() {
    assert_eq!(inner_loop().validate(), []);
    assert!(InnerLoopController::new(&inner_loop()).is_ok());
}

#[test]
fn a_non_hurwitz_reference_model_is_refused() {
    let config = LinearReferenceConfig {
        a_m: vec![vec![0.0, 1.0], vec![-1.0, 0.0]], // ±j: marginal
        b_m: vec![vec![0.0], vec![1.0]],
        x_m0: None,
    };
    let errors = config.validate();
    check(&errors, "a_m", "must be Hurwitz");
    assert!(LinearReferenceModel::new(&config, 0.01).is_err());
    let unstable = LinearReferenceConfig {
        a_m: vec![vec![0.5]],
        ..config
    };
    check(&unstable.validate(), "a_m", "largest real part is 0.5");
    // The law refuses non-Hurwitz error dynamics with a typed error.
    let err = AdaptiveLaw::new(
        &law(GainConfig::Scalar(1.0), eye(1, 1.0)),
        &ErrorDynamics::new(
            DMatrix::from_element(1, 1, 0.5),
            DMatrix::from_element(1, 1, 1.0),
        ),
        1,
        0.01,
    )
    .expect_err("not Hurwitz");
    assert!(matches!(err, AdaptiveLawError::NotHurwitz { max_real_part } if max_real_part == 0.5));
}

#[test]
fn a_gamma_that_is_not_positive_definite_is_refused() {
    let not_pd = law(
        GainConfig::Matrix(vec![vec![1.0, 2.0], vec![2.0, 1.0]]),
        eye(1, 1.0),
    );
    check(&not_pd.validate(), "gamma", "positive definite");
    let asymmetric = law(
        GainConfig::Matrix(vec![vec![1.0, 0.5], vec![0.0, 1.0]]),
        eye(1, 1.0),
    );
    check(
        &asymmetric.validate(),
        "gamma",
        "symmetric positive definite",
    );
    check(
        &law(GainConfig::Scalar(-1.0), eye(1, 1.0)).validate(),
        "gamma",
        "must be > 0",
    );
    check(
        &law(GainConfig::Diagonal(vec![1.0, 0.0]), eye(1, 1.0)).validate(),
        "gamma[1]",
        "must be > 0",
    );
    // Within the inner loop, the key is dotted from the table.
    let mut config = inner_loop();
    if let Some(aug) = &mut config.augmentation {
        aug.law.gamma = GainConfig::Matrix(vec![
            vec![1.0, 0.0, 0.0],
            vec![0.0, -1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ]);
    }
    check(&config.validate(), "augmentation.law.gamma", "Cholesky");
    let err = InnerLoopController::new(&config).expect_err("refused");
    assert!(err.to_string().contains("augmentation.law.gamma"), "{err}");
    // Q too.
    check(
        &law(GainConfig::Scalar(1.0), eye(2, -1.0)).validate(),
        "q",
        "positive definite",
    );
}

#[test]
fn dimension_mismatches_are_refused() {
    let mut config = inner_loop();
    config.baseline.b1 = vec![vec![1.0, 0.0, 0.0]];
    check(&config.validate(), "baseline.b1", "must be 2×3");
    let mut config = inner_loop();
    config.baseline.k_p = vec![1.0];
    check(&config.validate(), "baseline.k_p", "must have 2 entries");
    let mut config = inner_loop();
    config.baseline.b1 = vec![vec![1.0], vec![2.0]];
    check(
        &config.validate(),
        "baseline.b1",
        "need at least as many surfaces as axes",
    );
    let mut config = inner_loop();
    config.baseline.b1 = vec![vec![1.0, 2.0, 0.0], vec![2.0, 4.0, 0.0]];
    check(&config.validate(), "baseline.b1", "rank-deficient");
    let mut config = inner_loop();
    config.reference.axes.pop();
    check(
        &config.validate(),
        "reference.axes",
        "one axis per baseline axis (2)",
    );
    let mut config = inner_loop();
    if let Some(aug) = &mut config.augmentation {
        aug.law.gamma = GainConfig::Diagonal(vec![1.0; 4]);
        aug.law.q = eye(2, 2.0);
        aug.law.theta0 = Some(vec![vec![0.0; 2]; 2]);
    }
    let errors = config.validate();
    check(
        &errors,
        "augmentation.law.gamma",
        "one entry per basis function (3)",
    );
    check(&errors, "augmentation.law.q", "must be 4×4");
    check(&errors, "augmentation.law.theta0", "must be 3×2");
    let ragged = LqrIntegralConfig {
        a: vec![vec![0.0, 1.0], vec![0.0]],
        b: vec![vec![0.0], vec![1.0]],
        c: vec![vec![1.0, 0.0]],
        q: eye(3, 1.0),
        r: eye(1, 1.0),
    };
    check(&ragged.validate(), "a", "row 1 has 1 entries");
    let bad_r = LqrIntegralConfig {
        a: vec![vec![0.0, 1.0], vec![0.0, 0.0]],
        r: eye(1, -1.0),
        ..ragged
    };
    check(&bad_r.validate(), "r", "positive definite");
}

#[test]
fn a_basis_that_does_not_fit_the_plant_is_refused() {
    let mut config = inner_loop();
    if let Some(aug) = &mut config.augmentation {
        aug.basis.terms = vec![
            BasisTerm::State,
            BasisTerm::OtherStates,
            BasisTerm::Bias,
            BasisTerm::Bias,
        ];
    }
    let errors = config.validate();
    check(
        &errors,
        "augmentation.basis.terms[1]",
        "needs other states z, but the plant has none",
    );
    check(&errors, "augmentation.basis.terms[3]", "listed twice");
    let basis = BasisConfig {
        terms: vec![BasisTerm::SigmaPiCommands],
        dynamic_pressure_ref: Some(0.0),
    };
    let errors = basis.validate_for(PlantDimensions {
        states: 3,
        ..PlantDimensions::default()
    });
    check(&errors, "terms[0]", "surface commands u");
    check(&errors, "dynamic_pressure_ref", "must be > 0");
    let huge = BasisConfig {
        terms: vec![BasisTerm::RateProducts],
        dynamic_pressure_ref: None,
    };
    check(
        &huge.validate_for(PlantDimensions {
            states: 30,
            ..PlantDimensions::default()
        }),
        "terms",
        "at most 512",
    );
}

#[test]
fn law_parameters_and_windows_are_checked() {
    let mut c = law(GainConfig::Scalar(1.0), eye(1, 1.0));
    c.law = LawConfig::SigmaModification { sigma: 0.0 };
    c.bound = WeightBoundConfig::NormClip { max_norm: -1.0 };
    c.divergence.max_u_ad = f64::NAN;
    c.enable_at_s = 5.0;
    c.disable_at_s = Some(1.0);
    let errors = c.validate();
    check(&errors, "law.sigma", "must be > 0");
    check(&errors, "bound.max_norm", "must be > 0");
    check(&errors, "divergence.max_u_ad", "finite");
    check(&errors, "disable_at_s", "later than enable_at_s");
}

#[test]
fn a_non_scalar_gamma_with_the_projection_is_refused() {
    // Proj(θ, −ΓY) keeps the bound but not V̇ ≤ 0 unless Γ = γI.
    for gamma in [
        GainConfig::Diagonal(vec![1.0, 2.0]),
        GainConfig::Matrix(vec![vec![2.0, 0.1], vec![0.1, 2.0]]),
    ] {
        let c = law(gamma.clone(), eye(1, 1.0));
        check(
            &c.validate(),
            "gamma",
            "non-scalar Γ with bound = projection",
        );
        // With the clip it stands.
        let mut clipped = c.clone();
        clipped.bound = WeightBoundConfig::NormClip { max_norm: 5.0 };
        assert_eq!(clipped.validate(), [], "{gamma:?}");
    }
    // γ I in any spelling is scalar.
    for gamma in [
        GainConfig::Diagonal(vec![3.0, 3.0]),
        GainConfig::Matrix(vec![vec![3.0, 0.0], vec![0.0, 3.0]]),
    ] {
        assert_eq!(law(gamma.clone(), eye(1, 1.0)).validate(), [], "{gamma:?}");
    }
}

#[test]
fn a_divergence_trip_the_bound_keeps_out_of_reach_is_refused() {
    // Three columns each within θ_max = 10 (projection) or max_norm = 10 (clip): ‖Θ‖_F ≤ √3·10 =
    // 17.32. A trip at 1000 (the F-16 scenarios had it against 34.6) can never fire.
    for bound in [
        WeightBoundConfig::Projection {
            theta_max: 10.0,
            epsilon: 0.1,
        },
        WeightBoundConfig::NormClip { max_norm: 10.0 },
    ] {
        let mut c = law(GainConfig::Scalar(1.0), eye(6, 2.0));
        c.bound = bound;
        c.divergence.max_weight_norm = 1000.0;
        let errors = c.validate_for(4, 6, 3);
        check(
            &errors,
            "divergence.max_weight_norm",
            "can never trip: the bound keeps every column of Θ (3 of them) within 10, so ‖Θ‖_F ≤ √3 · 10 = 17.3205",
        );
        c.divergence.max_weight_norm = 17.33;
        assert!(!c.validate_for(4, 6, 3).is_empty(), "just above the reach");
        c.divergence.max_weight_norm = 17.3;
        assert_eq!(
            c.validate_for(4, 6, 3),
            [],
            "just below: a trip that can fire"
        );
        // One column: the reach is the column bound itself.
        c.divergence.max_weight_norm = 10.0;
        assert!(!c.validate_for(4, 6, 1).is_empty());
    }
}

const SCENARIO: &str = r#"
period_s = 0.01

[[reference.axes]]
omega_rad_s = 2.0
zeta = 0.7071
gain = 1.0

[[reference.axes]]
omega_rad_s = 1.5
zeta = 0.7071
gain = 1.0

[baseline]
k_p = [2.83, 2.12]
k_i = [4.0, 2.25]
a11 = [[-1.0, 0.0], [0.0, -1.0]]
b1 = [[1.0, -1.0, 0.2], [1.0, 1.0, 0.0]]

[augmentation.law]
law = { kind = "ocm", nu = 1.0 }
gamma = 10.0
q = [[2.0, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0], [0.0, 0.0, 0.0, 2.0]]
bound = { kind = "projection", theta_max = 10.0, epsilon = 0.1 }
divergence = { max_weight_norm = 9.0, max_u_ad = 50.0 }
enable_at_s = 5.0
disable_at_s = 20.0

[augmentation.basis]
terms = ["state", "rate_products", "commands", "bias", "sigma_pi_aero"]
dynamic_pressure_ref = 10000.0
"#;

#[test]
fn a_scenario_table_parses_and_unknown_keys_are_refused() {
    let config: InnerLoopConfig = toml::from_str(SCENARIO).expect("parses");
    assert_eq!(config.validate(), []);
    let ctl = InnerLoopController::new(&config).expect("valid");
    assert_eq!(ctl.basis_len(), 2 + 4 + 3 + 1 + 6);
    let typo = SCENARIO.replace("enable_at_s", "enable_at");
    let err = toml::from_str::<InnerLoopConfig>(&typo).expect_err("unknown key");
    assert!(err.to_string().contains("enable_at"), "{err}");
    let matrix_gamma = SCENARIO.replace("gamma = 10.0", "gamma = [[1.0, 0.0], [0.0, 1.0]]");
    let config: InnerLoopConfig = toml::from_str(&matrix_gamma).expect("parses");
    check(
        &config.validate(),
        "augmentation.law.gamma",
        "must be 16×16",
    );
}

/// Issue 3 part 7: a `Γ` that forward Euler cannot integrate at the controller period is refused
/// at validation, naming `gamma` and the stable range; the deploy file's `Γ = 10` passes.
#[test]
fn a_gamma_too_large_for_the_controller_period_is_refused() {
    let mut config = inner_loop();
    assert!(config.validate().is_empty(), "{:#?}", config.validate());
    if let Some(aug) = &mut config.augmentation {
        aug.law.gamma = GainConfig::Scalar(10_000.0);
    }
    let errors = config.validate();
    check(&errors, "augmentation.law.gamma", "forward-Euler");
    check(
        &errors,
        "augmentation.law.gamma",
        "controller period 0.01 s",
    );
    // The same Γ at a ten times faster controller is fine.
    config.period_s = 0.001;
    assert!(config.validate().is_empty(), "{:#?}", config.validate());
}

/// The frozen-regressor model against a hand-derived case: scalar MRAC on `ė = a e + y`,
/// `ẏ = −g p e` (`p = q / (−2a)`), whose eigenvalues solve `λ² − a λ + g p = 0`.
#[test]
fn the_euler_radius_matches_the_closed_form_of_a_scalar_loop() {
    let (a, q, t) = (-2.0, 2.0, 0.01);
    let dynamics = ErrorDynamics::new(
        DMatrix::from_element(1, 1, a),
        DMatrix::from_element(1, 1, 1.0),
    );
    let mut config = law(GainConfig::Scalar(1.0), vec![vec![q]]);
    config.law = LawConfig::Mrac;
    let p = q / (-2.0 * a);
    for gamma in [1.0, 100.0, 5000.0, 60_000.0] {
        config.gamma = GainConfig::Scalar(gamma);
        let g = gamma * p;
        let disc = a * a - 4.0 * g;
        let radius = if disc >= 0.0 {
            let (l1, l2) = ((a + disc.sqrt()) / 2.0, (a - disc.sqrt()) / 2.0);
            (1.0 + t * l1).abs().max((1.0 + t * l2).abs())
        } else {
            let (re, im) = (a / 2.0, (-disc).sqrt() / 2.0);
            (1.0 + t * re).hypot(t * im)
        };
        let got = config
            .euler_spectral_radius(&dynamics, t, 1.0, ErrorPropagation::Euler)
            .expect("a valid scalar loop");
        assert!(
            (got - radius).abs() < 1e-9,
            "Γ = {gamma}: {got} vs {radius}"
        );
    }
    // |1 + Tλ|² = 1 + T a + T² g p for the complex pair: unstable once g p > −a / T.
    config.gamma = GainConfig::Scalar(0.99 * (-a / t) / p);
    assert!(config
        .validate_discretisation(&dynamics, t, ErrorPropagation::Euler)
        .is_empty());
    config.gamma = GainConfig::Scalar(1.01 * (-a / t) / p);
    check(
        &config.validate_discretisation(&dynamics, t, ErrorPropagation::Euler),
        "gamma",
        "forward-Euler",
    );
}

/// With exact error propagation (the full-state loop's plant and model advance exactly), the
/// one-period map of the scalar MRAC loop is `[[e^{aT}, (e^{aT} − 1)/a], [−T g p, 1]]`; its
/// eigenvalues solve `μ² − (e^{aT} + 1) μ + e^{aT} + T g p (e^{aT} − 1)/a = 0`. A fast `A_m`
/// that Euler would refuse (`a T = −3`) is then accepted.
#[test]
fn the_exact_error_map_matches_its_closed_form_and_accepts_a_fast_model() {
    let (a, q, t) = (-300.0, 2.0, 0.01);
    let dynamics = ErrorDynamics::new(
        DMatrix::from_element(1, 1, a),
        DMatrix::from_element(1, 1, 1.0),
    );
    let mut config = law(GainConfig::Scalar(100.0), vec![vec![q]]);
    config.law = LawConfig::Mrac;
    let p = q / (-2.0 * a);
    let g = 100.0;
    let ead = (a * t).exp();
    let (tr, det) = (ead + 1.0, ead + t * g * p * (ead - 1.0) / a);
    let disc = tr * tr - 4.0 * det;
    let radius = if disc >= 0.0 {
        ((tr + disc.sqrt()) / 2.0)
            .abs()
            .max(((tr - disc.sqrt()) / 2.0).abs())
    } else {
        det.sqrt()
    };
    let got = config
        .euler_spectral_radius(&dynamics, t, 1.0, ErrorPropagation::Exact)
        .expect("valid");
    assert!((got - radius).abs() < 1e-9, "{got} vs {radius}");
    assert!(got < 1.0);
    assert!(config
        .validate_discretisation(&dynamics, t, ErrorPropagation::Exact)
        .is_empty());
    check(
        &config.validate_discretisation(&dynamics, t, ErrorPropagation::Euler),
        "gamma",
        "A_m itself is too fast",
    );
}

/// The check runs at the configured regressor norm: a Γ that is stable for ‖Φ‖ = 1 is refused
/// once the scenario says its regressor reaches ‖Φ‖ = 40 (the loop gain is Γ‖Φ‖² = 16,000).
#[test]
fn the_euler_check_covers_the_configured_regressor_norm() {
    let mut config = inner_loop();
    assert!(config.validate().is_empty());
    if let Some(aug) = &mut config.augmentation {
        aug.law.regressor_norm = Some(40.0);
    }
    check(&config.validate(), "augmentation.law.gamma", "‖Φ‖ = 40");
    if let Some(aug) = &mut config.augmentation {
        aug.law.regressor_norm = Some(0.0);
    }
    check(&config.validate(), "augmentation.law.regressor_norm", "> 0");
}
