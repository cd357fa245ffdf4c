//! The ε estimator of study 001 on a simulated slow actuator `u̇ = ε λ (u − u_c)`.
//!
//! The actuator is the crate's exact first-order actuator (ε = 0.1, λ = −1, the study's scalar
//! benchmark), sampled at 100 Hz, driven by `u_c(t) = sin t + 0.5 sin 3.1t`; each sample hands the
//! estimator the position, the command held over the last interval and the rate at the sample.
use aeroloop_components::ident::{EpsilonEstimator, EpsilonEstimatorConfig, EpsilonStatus};
use aeroloop_components::{FirstOrderActuator, FirstOrderActuatorConfig};

const DT: f64 = 0.01;

fn command(t: f64) -> f64 {
    t.sin() + 0.5 * (3.1 * t).sin()
}

fn estimator(forgetting_rate: f64) -> EpsilonEstimator {
    EpsilonEstimator::new(&EpsilonEstimatorConfig {
        lambda: -1.0,
        initial_epsilon: 1.0, // ten times the truth
        initial_gain: 1000.0,
        forgetting_rate,
        max_gain: 1e3,
        min_epsilon: 1e-4,
        max_epsilon: 100.0,
        min_excitation: 1e-8,
    })
    .unwrap()
}

/// Runs for `seconds`; `epsilon_of(t)` is the true ε. Returns the estimate after each sample.
fn run(est: &mut EpsilonEstimator, seconds: f64, epsilon_of: impl Fn(f64) -> f64) -> Vec<f64> {
    let mut act = FirstOrderActuator::new(&FirstOrderActuatorConfig {
        epsilon: epsilon_of(0.0),
        lambda: -1.0,
        u0: 0.0,
        command_timeout: None,
    })
    .unwrap();
    let mut eps = epsilon_of(0.0);
    let n = (seconds / DT).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * DT;
        if epsilon_of(t) != eps {
            // A failure: the same position, a new slowness.
            eps = epsilon_of(t);
            let u = act.position();
            act = FirstOrderActuator::new(&FirstOrderActuatorConfig {
                epsilon: eps,
                lambda: -1.0,
                u0: u,
                command_timeout: None,
            })
            .unwrap();
        }
        let u_c = command(t);
        let s = act.step(DT, u_c);
        let e = est.step(DT, s.position, u_c, s.rate);
        assert_eq!(e.status, EpsilonStatus::Updated);
        out.push(e.epsilon);
    }
    out
}

fn first_time_within(history: &[f64], truth: f64, rel: f64, from: usize) -> Option<f64> {
    let k = history[from..]
        .iter()
        .rposition(|e| (e - truth).abs() > rel * truth)
        .map_or(0, |k| k + 1);
    (from + k < history.len()).then(|| (from + k) as f64 * DT)
}

/// Starting from ε̂ = 1 (ten times the truth), `R(0) = 1000`. Measured: within 1 % of ε = 0.1
/// from t = 1.91 s on; error 7.6e-5 at 20 s. The regression is exact at the sample instants, so
/// the remaining error is the prior's, `(ε̂(0) − ε) / (1 + R(0) ∫ψ²)`, falling as 1/t.
#[test]
fn converges_to_the_true_epsilon() {
    let mut est = estimator(0.0);
    let h = run(&mut est, 20.0, |_| 0.1);
    let t1 = first_time_within(&h, 0.1, 0.01, 0).unwrap();
    println!(
        "within 1 % from t = {t1} s; final error {:.2e}",
        (h[h.len() - 1] - 0.1).abs()
    );
    assert!(t1 < 3.0, "{t1}");
    assert!((est.epsilon() - 0.1).abs() < 2e-4);
    assert!(
        est.gain() > 0.0 && est.gain() < 0.2,
        "R decreased: {}",
        est.gain()
    );
}

/// The impaired elevator of study 001 (ε drops to 0.01 at t = 20 s). With forgetting
/// (β = 2 /s) the estimate is within 5 % of the new value 2.88 s after the failure (for good);
/// without it, 10 s later, it is still 0.067, 6.7 times the truth. (Measured; asserted with
/// margin.)
#[test]
fn with_forgetting_it_follows_an_actuator_failure() {
    let eps = |t: f64| if t < 20.0 { 0.1 } else { 0.01 };
    let mut fast = estimator(2.0);
    let h = run(&mut fast, 40.0, eps);
    let t_fast = first_time_within(&h, 0.01, 0.05, 2000).unwrap() - 20.0;
    let mut frozen = estimator(0.0);
    let h0 = run(&mut frozen, 40.0, eps);
    let after_10s = h0[2999];
    println!("forgetting: within 5 % after {t_fast:.2} s; none: ε̂ = {after_10s:.4} 10 s after");
    assert!(t_fast < 5.0, "{t_fast}");
    assert!(after_10s > 0.04, "{after_10s}");
}

/// Study 001's printed law, `ε̂̇ = R Δu (u̇ − Δu λ ε̂)`, integrated with the same exact scheme:
/// with λ = −1 it moves the estimate away from the truth (measured: from 0.2 to 11.4 in 20 s,
/// truth 0.1), which is why the core uses `ψ = λΔu` in front of the bracket.
#[test]
fn the_printed_law_diverges_for_a_stable_actuator() {
    let mut act = FirstOrderActuator::new(&FirstOrderActuatorConfig {
        epsilon: 0.1,
        lambda: -1.0,
        u0: 0.0,
        command_timeout: None,
    })
    .unwrap();
    let (mut eps_hat, mut info) = (0.2, 0.1);
    for k in 0..2000 {
        let u_c = command(k as f64 * DT);
        let s = act.step(DT, u_c);
        let du = s.position - u_c;
        // The printed law: gain direction Δu, residual u̇ − Δu λ ε̂.
        info += du * du * DT;
        let lambda = -1.0;
        eps_hat = (eps_hat + DT * du * (s.rate - du * lambda * eps_hat) / info).min(100.0);
    }
    assert!(eps_hat > 5.0, "printed law: {eps_hat}");
    let mut est = estimator(0.0);
    let h = run(&mut est, 20.0, |_| 0.1);
    assert!((h[h.len() - 1] - 0.1).abs() < 2e-4);
}
