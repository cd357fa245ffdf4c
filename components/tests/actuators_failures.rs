//! Each failure mode does what its name says, from its onset and not before.
use aeroloop_components::actuators::{
    ActiveFailure, ActuatorModelConfig, FailureConfig, FailureMode, HardOverDirection, Surface,
    SurfaceConfig, SurfaceOutput,
};

const DT: f64 = 0.001;
const ONSET: f64 = 1.0;

fn config(model: ActuatorModelConfig) -> SurfaceConfig {
    SurfaceConfig {
        name: "elevator".into(),
        model,
        min_deg: -25.0,
        max_deg: 25.0,
        rate_limit_deg_s: 60.0,
        initial_deg: 0.0,
    }
}

fn first_order(lambda: f64) -> ActuatorModelConfig {
    ActuatorModelConfig::FirstOrder {
        lambda_per_s: lambda,
        delay_s: 0.0,
    }
}

fn failure(mode: FailureMode) -> FailureConfig {
    FailureConfig {
        surface: "elevator".into(),
        at_s: ONSET,
        mode,
    }
}

/// Runs a failed surface and a healthy twin under `command` for `n` frames; asserts that they
/// agree exactly before the onset and that the failure is reported exactly from it; returns
/// `(frame end time, failed output)` for every frame.
fn check(
    model: ActuatorModelConfig,
    mode: FailureMode,
    command: impl Fn(f64) -> f64,
    n: usize,
) -> Vec<(f64, SurfaceOutput)> {
    let mut failed = Surface::new(&config(model), &[failure(mode)], DT).expect("valid");
    let mut healthy = Surface::new(&config(model), &[], DT).expect("valid");
    let mut out = Vec::new();
    for k in 0..n {
        let t = k as f64 * DT;
        let f = failed.step(t, DT, command(t)).expect("step");
        let h = healthy.step(t, DT, command(t)).expect("step");
        if t < ONSET - 1e-9 {
            assert_eq!(f, h, "differs before the onset at t = {t}");
        } else {
            let motion = mode.is_motion();
            assert_eq!(f.failure.is_some(), motion, "t = {t}");
        }
        out.push((t + DT, f));
    }
    out
}

fn sine(t: f64) -> f64 {
    10.0 * (3.0 * t).sin()
}

#[test]
fn jam_holds_the_position_it_had_at_the_onset() {
    let model = ActuatorModelConfig::SecondOrder {
        omega_n_rad_s: 40.0,
        zeta: 0.7,
        delay_s: 0.0,
    };
    let run = check(model, FailureMode::Jam { angle_deg: None }, sine, 3000);
    let at_onset = run[999].1.position; // the frame ending at t = 1.0
    assert!((run[999].0 - ONSET).abs() < 1e-9);
    assert_ne!(run[998].1.position, at_onset, "was moving just before");
    for (t, o) in &run[1000..] {
        assert_eq!(o.position, at_onset, "t = {t}");
        assert_eq!(o.rate, 0.0);
        assert_eq!(o.failure, Some(ActiveFailure::Jam));
    }
    println!("jam: held {at_onset:.6}° from t = 1 s to 3 s while commanded 10 sin 3t");
}

#[test]
fn jam_at_an_angle_moves_there_at_the_rate_limit_and_holds_it() {
    let run = check(
        first_order(20.0),
        FailureMode::Jam {
            angle_deg: Some(2.5),
        },
        |_| 0.0,
        2000,
    );
    // From 0° to 2.5° at 60 °/s: 2.5/60 = 41.7 ms, i.e. 41 full frames and a partial one.
    for (i, (t, o)) in run[1000..].iter().enumerate() {
        let expected = (60.0 * DT * (i + 1) as f64).min(2.5);
        assert!(
            (o.position - expected).abs() < 1e-12,
            "t = {t}: {}",
            o.position
        );
    }
    let reached = run[1000..]
        .iter()
        .find(|(_, o)| o.position == 2.5)
        .map(|(t, _)| *t);
    println!("jam at 2.5°: reached at t = {reached:?} (1 + 2.5/60 = 1.0417)");
    assert!(run[1100..].iter().all(|(_, o)| o.position == 2.5));
}

#[test]
fn loss_of_effectiveness_scales_what_the_plant_sees_only() {
    let run = check(
        first_order(20.0),
        FailureMode::LossOfEffectiveness { factor: 0.4 },
        sine,
        2000,
    );
    for (t, o) in &run {
        let k = if *t <= ONSET + 1e-9 { 1.0 } else { 0.4 };
        assert_eq!(o.effectiveness, k, "t = {t}");
        assert!((o.effective - k * o.position).abs() < 1e-15);
    }
    // The surface itself moves exactly as the healthy twin (checked in `check` before the onset,
    // here after it).
    let mut healthy = Surface::new(&config(first_order(20.0)), &[], DT).expect("valid");
    for (k, (_, o)) in run.iter().enumerate() {
        let tk = k as f64 * DT;
        let h = healthy.step(tk, DT, sine(tk)).expect("step");
        assert_eq!(h.position, o.position, "k = {k}");
    }
    println!(
        "loss of effectiveness: at t = 2 s position {:.4}°, effective {:.4}°",
        run[1999].1.position, run[1999].1.effective
    );
}

/// Time for the step response from the onset to reach 1 − e⁻¹ of a unit step.
fn time_constant(run: &[(f64, SurfaceOutput)]) -> f64 {
    let target = 1.0 - (-1.0f64).exp();
    let (i, _) = run
        .iter()
        .enumerate()
        .find(|(_, (t, o))| *t > ONSET && o.position >= target)
        .expect("reaches 63%");
    // Linear interpolation between the frames around the crossing.
    let (t0, y0) = (run[i - 1].0, run[i - 1].1.position);
    let (t1, y1) = (run[i].0, run[i].1.position);
    t0 + (target - y0) / (y1 - y0) * (t1 - t0) - ONSET
}

#[test]
fn slow_down_multiplies_the_bandwidth_by_epsilon() {
    let (lambda, epsilon) = (20.0, 0.1);
    let step_at_onset = |t: f64| if t >= ONSET - 1e-9 { 1.0 } else { 0.0 };
    let run = check(
        first_order(lambda),
        FailureMode::SlowDown { epsilon },
        step_at_onset,
        3000,
    );
    for (t, o) in &run[1000..] {
        let exact = 1.0 - (-epsilon * lambda * (t - ONSET)).exp();
        assert!((o.position - exact).abs() < 1e-12, "t = {t}");
        assert_eq!(o.failure, Some(ActiveFailure::SlowDown));
    }
    let tau = time_constant(&run);
    let mut healthy = Surface::new(&config(first_order(lambda)), &[], DT).expect("valid");
    let nominal: Vec<_> = (0..3000)
        .map(|k| {
            let t = k as f64 * DT;
            (t + DT, healthy.step(t, DT, step_at_onset(t)).expect("step"))
        })
        .collect();
    let tau0 = time_constant(&nominal);
    println!("slow-down: τ = {tau:.5} s (1/(ελ) = 0.5), healthy τ = {tau0:.5} s (0.05)");
    assert!((tau - 1.0 / (epsilon * lambda)).abs() < 1e-4);
    assert!((tau0 - 1.0 / lambda).abs() < 1e-4);
    assert!((tau / tau0 - 1.0 / epsilon).abs() < 0.01);

    // Second order: the response after the onset is the one of ω_n·ε.
    let (w, zeta) = (40.0, 0.5);
    let model = ActuatorModelConfig::SecondOrder {
        omega_n_rad_s: w,
        zeta,
        delay_s: 0.0,
    };
    let run = check(
        model,
        FailureMode::SlowDown { epsilon },
        step_at_onset,
        3000,
    );
    let we = w * epsilon;
    let wd = we * (1.0 - zeta * zeta).sqrt();
    for (t, o) in &run[1000..] {
        let s = t - ONSET;
        let exact = 1.0
            - (-zeta * we * s).exp() / (1.0 - zeta * zeta).sqrt() * (wd * s + zeta.acos()).sin();
        assert!((o.position - exact).abs() < 1e-10, "t = {t}");
    }
}

#[test]
fn hard_over_drives_to_the_limit_at_the_rate_limit() {
    let run = check(
        first_order(20.0),
        FailureMode::HardOver {
            toward: HardOverDirection::Max,
        },
        |_| 0.0,
        2000,
    );
    let mut reached = None;
    for (i, (t, o)) in run[1000..].iter().enumerate() {
        let expected = (60.0 * DT * (i + 1) as f64).min(25.0);
        assert!(
            (o.position - expected).abs() < 1e-9,
            "t = {t}: {}",
            o.position
        );
        assert!(o.position <= 25.0);
        if o.position == 25.0 && reached.is_none() {
            reached = Some(*t);
        }
        assert_eq!(o.failure, Some(ActiveFailure::HardOver));
    }
    let reached = reached.expect("reaches the stop");
    println!("hard-over: at the +25° stop at t = {reached:.4} s (1 + 25/60 = 1.4167)");
    assert!((reached - (ONSET + 25.0 / 60.0)).abs() <= DT);
}

#[test]
fn float_goes_to_the_float_angle_with_its_own_lag() {
    let lambda_f = 5.0;
    let run = check(
        first_order(20.0),
        FailureMode::Float {
            angle_deg: 0.0,
            lambda_per_s: lambda_f,
        },
        |_| 10.0,
        3000,
    );
    let start = run[999].1.position; // ≈ 10° (settled)
    assert!((start - 10.0).abs() < 1e-6);
    for (t, o) in &run[1000..] {
        // The float rate (at most 5·10 = 50 °/s) stays below the 60 °/s limit.
        let exact = start * (-lambda_f * (t - ONSET)).exp();
        assert!((o.position - exact).abs() < 1e-12, "t = {t}");
        assert_eq!(o.failure, Some(ActiveFailure::Float));
    }
    println!(
        "float: from {start:.4}° to {:.2e}° at t = 3 s (10·e^(−10) = 4.5e-4)",
        run[2999].1.position
    );
}

#[test]
fn later_failures_replace_earlier_motion_failures() {
    let failures = [
        FailureConfig {
            surface: "elevator".into(),
            at_s: 0.5,
            mode: FailureMode::SlowDown { epsilon: 0.5 },
        },
        FailureConfig {
            surface: "elevator".into(),
            at_s: 1.0,
            mode: FailureMode::Jam { angle_deg: None },
        },
    ];
    let mut s = Surface::new(&config(first_order(20.0)), &failures, DT).expect("valid");
    let mut held = None;
    for k in 0..2000 {
        let t = k as f64 * DT;
        let o = s.step(t, DT, sine(t)).expect("step");
        let expected = match t {
            t if t < 0.5 - 1e-9 => None,
            t if t < 1.0 - 1e-9 => Some(ActiveFailure::SlowDown),
            _ => Some(ActiveFailure::Jam),
        };
        assert_eq!(o.failure, expected, "t = {t}");
        if expected == Some(ActiveFailure::Jam) {
            assert_eq!(*held.get_or_insert(o.position), o.position);
        }
    }
}

/// A surface under `fault` injected from outside in frames `from..until` (`set_injected`), and a
/// twin with the scenario's `mode` scheduled at the same onset; returns both outputs per frame.
fn injected_against_scheduled(
    fault: aeroloop_components::actuators::InjectedSurfaceFault,
    mode: FailureMode,
    from: usize,
    until: usize,
) -> Vec<(SurfaceOutput, SurfaceOutput)> {
    let model = first_order(20.0);
    let mut injected = Surface::new(&config(model), &[], DT).expect("valid");
    let onset = FailureConfig {
        surface: "elevator".into(),
        at_s: from as f64 * DT,
        mode,
    };
    let mut scheduled = Surface::new(&config(model), &[onset], DT).expect("valid");
    (0..2000)
        .map(|k| {
            if k == from {
                injected.set_injected(Some(fault));
            } else if k == until {
                injected.set_injected(None);
            } else if k > from && k < until {
                injected.set_injected(Some(fault));
            }
            let t = k as f64 * DT;
            (
                injected.step(t, DT, sine(t)).expect("step"),
                scheduled.step(t, DT, sine(t)).expect("step"),
            )
        })
        .collect()
}

#[test]
fn a_failure_injected_from_outside_is_the_scheduled_one_while_in_force_and_lifts_after() {
    use aeroloop_components::actuators::InjectedSurfaceFault;
    let cases = [
        (
            InjectedSurfaceFault::Jam,
            FailureMode::Jam { angle_deg: None },
        ),
        (
            InjectedSurfaceFault::HardOver(HardOverDirection::Max),
            FailureMode::HardOver {
                toward: HardOverDirection::Max,
            },
        ),
        (
            InjectedSurfaceFault::Loss(0.3),
            FailureMode::LossOfEffectiveness { factor: 0.3 },
        ),
    ];
    for (fault, mode) in cases {
        let run = injected_against_scheduled(fault, mode, 500, 1000);
        // The same surface, frame for frame, until the injected fault is lifted.
        for (k, (i, s)) in run[..1000].iter().enumerate() {
            assert_eq!(i, s, "{fault:?}: frame {k}");
        }
        // Then it follows the command again: no failure reported, full effectiveness, and it
        // moves where the scheduled twin stays failed.
        assert!(run[1000..]
            .iter()
            .all(|(i, _)| i.failure.is_none() && i.effectiveness == 1.0));
        if mode.is_motion() {
            let moved = run[1100].0.position - run[1000].0.position;
            assert!(moved.abs() > 0.1, "{fault:?}: moved {moved}");
        }
    }
    // A jam holds where the surface was when it began; a hard-over drives at the rate limit.
    let jam = injected_against_scheduled(
        InjectedSurfaceFault::Jam,
        FailureMode::Jam { angle_deg: None },
        500,
        1000,
    );
    assert!(jam[500..1000]
        .iter()
        .all(|(i, _)| i.position == jam[499].0.position));
}
