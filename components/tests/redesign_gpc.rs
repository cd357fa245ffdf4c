//! GPC: the receding-horizon move equals the closed form (by hand, and an independent dense
//! computation in the input domain), limits are never exceeded, and the loop tracks a setpoint.
use aeroloop_components::redesign::{ArxModel, GpcConfig, GpcController};
use nalgebra::{DMatrix, DVector};

/// Simulates `A y = q⁻ᵈ B u` one sample: `y(t)` from the past `ys`, `us` (index = time).
fn plant_output(m: &ArxModel, ys: &[f64], us: &[f64], t: usize) -> f64 {
    let (a, b) = (m.a().coefficients(), m.b().coefficients());
    let mut y = 0.0;
    for (i, &ai) in a.iter().enumerate().skip(1) {
        if t >= i {
            y -= ai * ys[t - i];
        }
    }
    for (i, &bi) in b.iter().enumerate().skip(1) {
        if t >= i {
            y += bi * us[t - i];
        }
    }
    y
}

#[test]
fn one_step_horizon_matches_the_hand_formula() {
    // y(t+1) = 0.8 y(t) + 0.5 u(t); n_y = n_u = 1: Δu = g1 (r − f1) / (g1² + λ), g1 = 0.5,
    // f1 = 1.8 y(t) − 0.8 y(t−1) (Ã = 1 − 1.8 q⁻¹ + 0.8 q⁻²).
    let m = ArxModel::from_coefficients(&[-0.8], &[0.5], 0).unwrap();
    let lambda = 0.2;
    let cfg = GpcConfig {
        ny: 1,
        nu: 1,
        lambda,
        ..GpcConfig::default()
    };
    let mut gpc = GpcController::new(&cfg, &m).unwrap();
    let k = 0.5 / (0.25 + lambda);
    assert!((gpc.gain()[0] - k).abs() < 1e-15);
    let (y1, y2) = (0.3, 0.7);
    let _ = gpc.step(1.0, y1);
    let out = gpc.step(1.0, y2);
    let f1 = 1.8 * y2 - 0.8 * y1;
    assert!((out.du - k * (1.0 - f1)).abs() < 1e-14, "{out:?}");
}

#[test]
fn unconstrained_move_equals_an_independent_dense_solution() {
    // Second order with a delay, n_y = 20, n_u = 10.
    let m = ArxModel::from_coefficients(&[-1.2, 0.35], &[0.4, 0.2], 1).unwrap();
    let (ny, nu, lambda) = (20, 10, 0.3);
    let cfg = GpcConfig {
        ny,
        nu,
        lambda,
        ..GpcConfig::default()
    };
    let mut gpc = GpcController::new(&cfg, &m).unwrap();
    let n = 40;
    let (mut ys, mut us) = (vec![0.0; n + ny + 1], vec![0.0; n + ny + 1]);
    let mut worst = 0.0f64;
    for t in 0..n {
        ys[t] = plant_output(&m, &ys, &us, t);
        let r = if t < 15 { 1.0 } else { -0.5 };
        // Dense, in the input domain: simulate the plant over the horizon from the true history
        // with u held at u(t−1) (free response) and with a unit step of u at t+k (columns of H).
        let horizon = |moves: &[f64]| -> Vec<f64> {
            let (mut y, mut u) = (ys.clone(), us.clone());
            let mut level = if t > 0 { us[t - 1] } else { 0.0 };
            for j in 0..=ny {
                level += moves.get(j).copied().unwrap_or(0.0);
                u[t + j] = level;
                if j > 0 {
                    y[t + j] = plant_output(&m, &y, &u, t + j);
                }
            }
            (1..=ny).map(|j| y[t + j]).collect()
        };
        let f = DVector::from_vec(horizon(&[]));
        let mut h = DMatrix::zeros(ny, nu);
        for k in 0..nu {
            let mut mv = vec![0.0; nu];
            mv[k] = 1.0;
            let col = DVector::from_vec(horizon(&mv)) - &f;
            h.set_column(k, &col);
        }
        let lhs = h.transpose() * &h + DMatrix::identity(nu, nu) * lambda;
        let moves = lhs.try_inverse().unwrap() * h.transpose() * (DVector::repeat(ny, r) - &f);
        let out = gpc.step(r, ys[t]);
        for (j, fj) in gpc.free_response().iter().enumerate() {
            assert!(
                (fj - f[j]).abs() < 1e-9,
                "t {t}: f_{} {fj} vs {}",
                j + 1,
                f[j]
            );
        }
        worst = worst.max((out.du_unconstrained - moves[0]).abs());
        assert!(!out.limited);
        us[t] = out.u;
    }
    println!("max |Δu_gpc − Δu_dense| over {n} samples = {worst:.2e}");
    assert!(worst < 1e-9);
}

#[test]
fn input_and_rate_limits_are_never_exceeded() {
    let m = ArxModel::from_coefficients(&[-1.5, 0.7], &[0.5, 0.3], 0).unwrap();
    let cfg = GpcConfig {
        lambda: 0.01,
        u_min: -0.4,
        u_max: 0.6,
        du_max: 0.05,
        ..GpcConfig::default()
    };
    let mut gpc = GpcController::new(&cfg, &m).unwrap();
    let (mut ys, mut us) = (vec![0.0; 600], vec![0.0; 600]);
    let (mut limited, mut prev) = (0, 0.0);
    for t in 0..600 {
        ys[t] = plant_output(&m, &ys, &us, t);
        let r = match t / 150 {
            0 => 3.0,
            1 => -3.0,
            2 => 0.5,
            _ => -0.2,
        };
        let out = gpc.step(r, ys[t]);
        assert!(
            (cfg.u_min..=cfg.u_max).contains(&out.u),
            "t {t}: u = {}",
            out.u
        );
        assert!(
            (out.u - prev).abs() <= cfg.du_max + 1e-15,
            "t {t}: Δu = {}",
            out.u - prev
        );
        limited += usize::from(out.limited);
        prev = out.u;
        us[t] = out.u;
    }
    println!("limits active in {limited} of 600 samples");
    assert!(limited > 50);
    // The reachable setpoint of the third segment is tracked despite the limits before it.
    assert!((ys[449] - 0.5).abs() < 1e-3, "y = {}", ys[449]);
}

#[test]
fn receding_horizon_loop_tracks_a_setpoint_against_mismatch_and_disturbance() {
    let design = ArxModel::from_coefficients(&[-1.2, 0.35], &[0.4, 0.2], 1).unwrap();
    let plant = ArxModel::from_coefficients(&[-1.15, 0.33], &[0.45, 0.18], 1).unwrap();
    let mut gpc = GpcController::new(&GpcConfig::default(), &design).unwrap();
    let (mut ys, mut us) = (vec![0.0; 300], vec![0.0; 300]);
    for t in 0..300 {
        // An output disturbance of 0.2 from t = 150.
        let y = plant_output(&plant, &ys, &us, t);
        ys[t] = y;
        let measured = y + if t >= 150 { 0.2 } else { 0.0 };
        us[t] = gpc.step(1.0, measured).u;
        if t == 149 || t == 299 {
            println!("t = {t}: y = {measured:.9}");
            assert!((measured - 1.0).abs() < 1e-6);
        }
    }
}

#[test]
fn configs_and_bad_samples() {
    let c: GpcConfig = toml::from_str("lambda = 0.5\nu_max = 2.0").unwrap();
    assert_eq!((c.ny, c.nu, c.u_min), (20, 10, f64::NEG_INFINITY));
    assert!(c.validate().is_empty());
    assert!(toml::from_str::<GpcConfig>("n_y = 3").is_err());
    let bad = GpcConfig {
        ny: 3,
        nu: 4,
        lambda: -1.0,
        u_min: 1.0,
        u_max: 0.0,
        du_max: 0.0,
        u_initial: 5.0,
    };
    let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["nu", "lambda", "u_max", "du_max", "u_initial"]);
    let m = ArxModel::from_coefficients(&[-0.8], &[0.5], 0).unwrap();
    let mut gpc = GpcController::new(&GpcConfig::default(), &m).unwrap();
    let u = gpc.step(1.0, 0.0).u;
    let out = gpc.step(f64::NAN, 0.0);
    assert!(out.rejected && out.u == u);
}
