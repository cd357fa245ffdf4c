//! Position and rate limits hold exactly, and the flags are set exactly when a limit acts.
use aeroloop_components::actuators::{
    study_000_fourth_order, ActuatorModelConfig, Surface, SurfaceConfig,
};

const DT: f64 = 0.01;

fn config(model: ActuatorModelConfig, limit: f64, rate: f64) -> SurfaceConfig {
    SurfaceConfig {
        name: "elevator".into(),
        model,
        min_deg: -limit,
        max_deg: limit,
        rate_limit_deg_s: rate,
        initial_deg: 0.0,
    }
}

/// A demanding command: steps beyond the limits both ways and a fast sine.
fn command(t: f64) -> f64 {
    match t {
        t if t < 0.5 => 30.0,
        t if t < 1.0 => -40.0,
        t if t < 1.5 => 3.0,
        t => 15.0 * (12.0 * t).sin(),
    }
}

/// Runs `s` over 3 s of `command`; asserts the limits on every frame; returns how many frames
/// flagged position and rate limiting.
fn check(s: &mut Surface, limit: f64, rate: f64) -> (usize, usize) {
    let (mut np, mut nr) = (0, 0);
    let mut prev = 0.0;
    for k in 0..300 {
        let t = k as f64 * DT;
        let out = s.step(t, DT, command(t)).expect("step");
        assert!(out.position.abs() <= limit, "t = {t}: {}", out.position);
        let du = (out.position - prev).abs();
        assert!(du <= rate * DT * (1.0 + 1e-12), "t = {t}: |Δu| = {du}");
        assert!(out.rate.abs() <= rate * (1.0 + 1e-12));
        np += usize::from(out.position_saturated);
        nr += usize::from(out.rate_saturated);
        prev = out.position;
    }
    (np, nr)
}

#[test]
fn first_order_limits_and_flags_match_an_independent_limiter() {
    let (lambda, limit, rate) = (50.0, 10.0, 20.0);
    let mut s = Surface::new(
        &config(
            ActuatorModelConfig::FirstOrder {
                lambda_per_s: lambda,
                delay_s: 0.0,
            },
            limit,
            rate,
        ),
        &[],
        DT,
    )
    .expect("valid");
    let mut prev: f64 = 0.0;
    let (mut np, mut nr, mut n_max) = (0, 0, 0);
    for k in 0..300 {
        let t = k as f64 * DT;
        let u_c = command(t);
        let out = s.step(t, DT, u_c).expect("step");
        // The limiter, written independently: clamp the command, exact lag from the previous
        // (limited) position, clamp to the position and per-frame rate bounds.
        let c = u_c.clamp(-limit, limit);
        let candidate = c + (prev - c) * (-lambda * DT).exp();
        let expected = candidate
            .clamp(prev - rate * DT, prev + rate * DT)
            .clamp(-limit, limit);
        assert!((out.position - expected).abs() < 1e-12, "t = {t}");
        assert!(out.position.abs() <= limit);
        assert!((out.position - prev).abs() <= rate * DT * (1.0 + 1e-12));
        let position_limiting = u_c.abs() > limit || candidate.abs() > limit;
        let rate_limiting = (candidate - prev).abs() > rate * DT;
        assert_eq!(out.position_saturated, position_limiting, "t = {t}");
        assert_eq!(out.rate_saturated, rate_limiting, "t = {t}");
        np += usize::from(position_limiting);
        nr += usize::from(rate_limiting);
        n_max += usize::from(out.position.abs() == limit);
        prev = out.position;
    }
    // The command is clamped first, so a first-order lag approaches a stop without touching it.
    println!("first order: {np} frames position-limited, {nr} rate-limited, {n_max} at a stop");
    assert!(np > 50 && nr > 50);
}

#[test]
fn second_order_overshoot_is_stopped_at_the_limit() {
    // ζ = 0.2 overshoots by 53%: a 20° step would reach ≈ 30.5° without the 22° stop.
    let mut s = Surface::new(
        &config(
            ActuatorModelConfig::SecondOrder {
                omega_n_rad_s: 30.0,
                zeta: 0.2,
                delay_s: 0.0,
            },
            22.0,
            1e4,
        ),
        &[],
        DT,
    )
    .expect("valid");
    let mut flagged = 0;
    let mut peak: f64 = 0.0;
    for k in 0..200 {
        let t = k as f64 * DT;
        let out = s.step(t, DT, 20.0).expect("step");
        assert!(out.position <= 22.0);
        peak = peak.max(out.position);
        if out.position_saturated {
            flagged += 1;
            assert_eq!(out.position, 22.0, "flagged off the stop at t = {t}");
        } else {
            assert!(out.position < 22.0, "at the stop without a flag at t = {t}");
        }
        assert!(!out.rate_saturated);
    }
    println!("second order: peak {peak}, {flagged} frames on the stop");
    assert_eq!(peak, 22.0);
    assert!(flagged >= 1);
}

#[test]
fn every_model_respects_both_limits() {
    let models = [
        ActuatorModelConfig::FirstOrder {
            lambda_per_s: 40.0,
            delay_s: 0.02,
        },
        ActuatorModelConfig::SecondOrder {
            omega_n_rad_s: 50.0,
            zeta: 0.3,
            delay_s: 0.015,
        },
        study_000_fourth_order(),
    ];
    for model in models {
        let mut s = Surface::new(&config(model, 25.0, 60.0), &[], DT).expect("valid");
        let (np, nr) = check(&mut s, 25.0, 60.0);
        println!("{model:?}: {np} position-limited, {nr} rate-limited frames");
        assert!(np > 0 && nr > 0);
    }
}
