//! Filters' step responses against the analytic ones (issue 3, part 1).
use aeroloop_components::math::{
    DiscreteFilter, DiscretiseError, FilterBank, FilterError, FirstOrderLowPass, SecondOrderLowPass,
};

/// Steps `filter` with a unit step for `n` periods of `dt` and asserts each sample against the
/// analytic response `y(t)` at `t = k·dt`.
fn check_step_response(
    filter: &mut dyn DiscreteFilter,
    dt: f64,
    n: usize,
    y: impl Fn(f64) -> f64,
    tol: f64,
) {
    for k in 1..=n {
        let t = k as f64 * dt;
        let got = filter.step(1.0);
        assert!(
            (got - y(t)).abs() < tol,
            "t = {t}: y = {got}, expected {}",
            y(t)
        );
    }
}

#[test]
fn first_order_step_response_is_one_minus_exp() {
    for (wk, dt) in [(20.0, 0.01), (1.0, 0.1), (500.0, 0.01)] {
        let mut f = FirstOrderLowPass::new(wk, dt).expect("valid");
        check_step_response(&mut f, dt, 1000, |t| -(-wk * t).exp_m1(), 1e-13);
        let (ad, bd) = f.coefficients();
        assert!((ad - (-wk * dt).exp()).abs() < 1e-15);
        assert!((ad + bd - 1.0).abs() < 1e-15, "unit DC gain");
    }
}

#[test]
fn second_order_step_responses_match_the_analytic_ones() {
    let dt = 0.01;
    // Underdamped (study 001's pitch axis: ω = 1.5, ζ = 1/√2):
    // y = 1 − e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t), ẏ = ω/√(1−ζ²) e^{−ζωt} sin ω_d t.
    for (w, z) in [
        (1.5, std::f64::consts::FRAC_1_SQRT_2),
        (2.0, 0.2),
        (10.0, 0.9),
    ] {
        let wd = w * (1.0f64 - z * z).sqrt();
        let y = |t: f64| 1.0 - (-z * w * t).exp() * ((wd * t).cos() + z * w / wd * (wd * t).sin());
        let rate = |t: f64| w * w / wd * (-z * w * t).exp() * (wd * t).sin();
        let mut f = SecondOrderLowPass::new(w, z, dt).expect("valid");
        for k in 1..=2000 {
            let t = k as f64 * dt;
            let got = f.step(1.0);
            assert!((got - y(t)).abs() < 1e-12, "ζ = {z}, t = {t}");
            assert!((f.rate() - rate(t)).abs() < 1e-11, "ẏ, ζ = {z}, t = {t}");
        }
    }
    // Critically damped: y = 1 − e^{−ωt}(1 + ωt).
    let w = 4.0;
    let mut f = SecondOrderLowPass::new(w, 1.0, dt).expect("valid");
    check_step_response(
        &mut f,
        dt,
        1000,
        |t| 1.0 - (-w * t).exp() * (1.0 + w * t),
        1e-12,
    );
    // Overdamped, poles s₁,₂ = −ω(ζ ∓ √(ζ²−1)): y = 1 + (s₂ e^{s₁t} − s₁ e^{s₂t}) / (s₁ − s₂).
    let (w, z) = (3.0f64, 2.0f64);
    let (s1, s2) = (
        -w * (z - (z * z - 1.0).sqrt()),
        -w * (z + (z * z - 1.0).sqrt()),
    );
    let mut f = SecondOrderLowPass::new(w, z, dt).expect("valid");
    check_step_response(
        &mut f,
        dt,
        1000,
        |t| 1.0 + (s2 * (s1 * t).exp() - s1 * (s2 * t).exp()) / (s1 - s2),
        1e-12,
    );
}

#[test]
fn dc_gain_is_one_and_reset_puts_the_filter_at_rest() {
    let mut f = SecondOrderLowPass::new(2.0, 0.7, 0.01).expect("valid");
    let mut y = 0.0;
    for _ in 0..5000 {
        y = f.step(3.0);
    }
    assert!((y - 3.0).abs() < 1e-9);
    f.reset(-1.0);
    assert_eq!((f.output(), f.rate()), (-1.0, 0.0));
    // At rest at −1 with input −1: stays exactly there (A_d [1,0]ᵀ + B_d = [1,0]ᵀ to round-off).
    assert!((f.step(-1.0) + 1.0).abs() < 1e-15);
    let mut g = FirstOrderLowPass::new(5.0, 0.01).expect("valid");
    g.reset(2.0);
    assert!((g.step(2.0) - 2.0).abs() < 1e-15);
}

#[test]
fn a_bank_steps_each_channel_like_the_single_filter() {
    let (w, dt) = ([2.0, 1.5, 1.0], 0.01);
    let mut bank = FilterBank::new(
        w.iter()
            .map(|&wk| FirstOrderLowPass::new(wk, dt).expect("valid"))
            .collect(),
    );
    let mut single: Vec<_> = w
        .iter()
        .map(|&wk| FirstOrderLowPass::new(wk, dt).expect("valid"))
        .collect();
    let mut y = [0.0; 3];
    for k in 0..100 {
        let u = [1.0, -2.0, (k as f64 * 0.1).sin()];
        bank.step(&u, &mut y).expect("lengths");
        for i in 0..3 {
            assert_eq!(y[i], single[i].step(u[i]));
        }
    }
    assert_eq!(bank.len(), 3);
    let err = bank.step(&[1.0, 2.0], &mut y).expect_err("short input");
    assert_eq!((err.what, err.expected, err.found), ("input", 3, 2));
    let err = bank
        .step(&[1.0; 3], &mut [0.0; 4])
        .expect_err("long output");
    assert_eq!((err.what, err.expected, err.found), ("output", 3, 4));
    bank.reset();
    assert!(bank.channels().iter().all(|f| f.output() == 0.0));
}

#[test]
fn filters_refuse_bad_parameters_with_typed_errors() {
    for w in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            FirstOrderLowPass::new(w, 0.01),
            Err(FilterError::InvalidFrequency { .. })
        ));
        assert!(matches!(
            SecondOrderLowPass::new(w, 0.7, 0.01),
            Err(FilterError::InvalidFrequency { .. })
        ));
    }
    for z in [0.0, -0.5, f64::NAN] {
        assert!(matches!(
            SecondOrderLowPass::new(1.0, z, 0.01),
            Err(FilterError::InvalidDamping { .. })
        ));
    }
    assert!(matches!(
        FirstOrderLowPass::new(1.0, 0.0),
        Err(FilterError::Discretise(
            DiscretiseError::InvalidPeriod { .. }
        ))
    ));
}
