//! Step responses of the actuator models against their analytic (or independently integrated)
//! responses, with limits far away.
use aeroloop_components::actuators::{
    ActuatorModelConfig, SecondOrderSection, Surface, SurfaceConfig,
};

const DT: f64 = 1e-3;

fn surface(model: ActuatorModelConfig) -> Surface {
    let config = SurfaceConfig {
        name: "s".into(),
        model,
        min_deg: -1e6,
        max_deg: 1e6,
        rate_limit_deg_s: 1e9,
        initial_deg: 0.0,
    };
    Surface::new(&config, &[], DT).expect("valid surface")
}

/// Steps `s` with a unit command from t = 0 for `n` frames; checks every sample against `exact`
/// (a function of the frame's end time) within `tol`; returns the largest error.
fn check(s: &mut Surface, n: usize, tol: f64, exact: impl Fn(f64) -> f64) -> f64 {
    let mut worst: f64 = 0.0;
    for k in 0..n {
        let t = k as f64 * DT;
        let out = s.step(t, DT, 1.0).expect("step");
        let e = (out.position - exact(t + DT)).abs();
        assert!(
            e <= tol,
            "t = {}: {} vs {}",
            t + DT,
            out.position,
            exact(t + DT)
        );
        worst = worst.max(e);
    }
    worst
}

#[test]
fn first_order_matches_one_minus_exp() {
    let lambda = 20.2;
    let mut s = surface(ActuatorModelConfig::FirstOrder {
        lambda_per_s: lambda,
        delay_s: 0.0,
    });
    let worst = check(&mut s, 1000, 1e-12, |t| 1.0 - (-lambda * t).exp());
    println!("first order: max error {worst:.2e}");
}

fn second_order_step(w: f64, zeta: f64, t: f64) -> f64 {
    let wd = w * (1.0 - zeta * zeta).sqrt();
    let phi = zeta.acos();
    1.0 - (-zeta * w * t).exp() / (1.0 - zeta * zeta).sqrt() * (wd * t + phi).sin()
}

#[test]
fn second_order_matches_the_underdamped_formula() {
    for &(w, zeta) in &[(40.0, 0.7), (30.0, 0.2), (80.0, 0.05)] {
        let mut s = surface(ActuatorModelConfig::SecondOrder {
            omega_n_rad_s: w,
            zeta,
            delay_s: 0.0,
        });
        let worst = check(&mut s, 2000, 1e-10, |t| second_order_step(w, zeta, t));
        println!("second order ω = {w}, ζ = {zeta}: max error {worst:.2e}");
    }
}

/// The cascade `H₁H₂` driven by a unit step at t = 0, by RK4 at 1e-5 s (independent of the
/// implementation's matrix exponentials).
fn cascade_rk4(s1: SecondOrderSection, s2: SecondOrderSection, t_end: f64) -> Vec<(f64, f64)> {
    let f = |x: [f64; 4]| {
        let (w1, z1, w2, z2) = (s1.omega_n_rad_s, s1.zeta, s2.omega_n_rad_s, s2.zeta);
        [
            x[1],
            w1 * w1 * (1.0 - x[0]) - 2.0 * z1 * w1 * x[1],
            x[3],
            w2 * w2 * (x[0] - x[2]) - 2.0 * z2 * w2 * x[3],
        ]
    };
    let h = 1e-5;
    let mut x = [0.0; 4];
    let mut out = vec![(0.0, 0.0)];
    let n = (t_end / h).round() as usize;
    for k in 1..=n {
        let add = |x: [f64; 4], k: [f64; 4], a: f64| {
            [
                x[0] + a * k[0],
                x[1] + a * k[1],
                x[2] + a * k[2],
                x[3] + a * k[3],
            ]
        };
        let k1 = f(x);
        let k2 = f(add(x, k1, h / 2.0));
        let k3 = f(add(x, k2, h / 2.0));
        let k4 = f(add(x, k3, h));
        for i in 0..4 {
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out.push((k as f64 * h, x[2]));
    }
    out
}

fn fourth_order_case(delay: f64) {
    let s1 = SecondOrderSection {
        omega_n_rad_s: 40.0,
        zeta: 0.7,
    };
    let s2 = SecondOrderSection {
        omega_n_rad_s: 80.0,
        zeta: 0.5,
    };
    let mut s = surface(ActuatorModelConfig::FourthOrder {
        section1: s1,
        section2: s2,
        delay_s: delay,
    });
    let reference = cascade_rk4(s1, s2, 0.5);
    let lookup = |tau: f64| {
        let i = (tau / 1e-5).round() as usize;
        assert!((reference[i].0 - tau).abs() < 1e-9, "grid: {tau}");
        reference[i].1
    };
    let mut worst: f64 = 0.0;
    let mut first_motion = None;
    for k in 0..400 {
        let t_end = (k + 1) as f64 * DT;
        let out = s.step(k as f64 * DT, DT, 1.0).expect("step");
        if t_end <= delay + 1e-12 {
            assert_eq!(out.position, 0.0, "moved before the delay at t = {t_end}");
        } else {
            first_motion.get_or_insert(t_end);
            let e = (out.position - lookup(t_end - delay)).abs();
            assert!(
                e < 1e-9,
                "t = {t_end}: {} vs {}",
                out.position,
                lookup(t_end - delay)
            );
            worst = worst.max(e);
        }
    }
    println!(
        "fourth order, d = {delay}: still until d, first motion at t = {:?}, max error vs RK4 \
         cascade {worst:.2e}",
        first_motion
    );
}

#[test]
fn fourth_order_with_delay_is_still_until_d_then_matches_the_cascade() {
    fourth_order_case(0.01); // 10 frames
    fourth_order_case(0.0125); // 12.5 frames: the command switches inside a frame
    fourth_order_case(0.0);
}

#[test]
fn reset_returns_to_rest() {
    let mut s = surface(ActuatorModelConfig::SecondOrder {
        omega_n_rad_s: 40.0,
        zeta: 0.7,
        delay_s: 0.005,
    });
    let first: Vec<f64> = (0..50)
        .map(|k| s.step(k as f64 * DT, DT, 1.0).expect("step").position)
        .collect();
    s.reset();
    assert_eq!(s.position(), 0.0);
    let again: Vec<f64> = (0..50)
        .map(|k| s.step(k as f64 * DT, DT, 1.0).expect("step").position)
        .collect();
    assert_eq!(first, again);
}
