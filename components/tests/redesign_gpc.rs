//! GPC: the receding-horizon move equals the closed form (by hand, and an independent dense
//! computation in the input domain), also when the host applies inputs other than GPC's own and
//! reports them (`record_applied`: the prediction is from the inputs the plant got), limits are
//! never exceeded, and the loop tracks a setpoint.
use aeroloop_components::redesign::{ArxModel, GpcConfig, GpcController, GPC_MAX_NY};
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

/// The receding-horizon first move and the free response, dense in the input domain from the
/// plant's true history `ys[..=t]`, `us[..t]` (the inputs it received): simulate the plant over
/// the horizon with `u` held at `u(t−1)` (free response `f`) and with a unit step of `u` at
/// `t+k` (column `k` of `H`), then solve `(HᵀH + λI) Δu = Hᵀ (r − f)`.
fn dense_gpc(
    m: &ArxModel,
    ys: &[f64],
    us: &[f64],
    t: usize,
    r: f64,
    (ny, nu, lambda): (usize, usize, f64),
) -> (DVector<f64>, f64) {
    let horizon = |moves: &[f64]| -> Vec<f64> {
        let (mut y, mut u) = (ys.to_vec(), us.to_vec());
        let mut level = if t > 0 { us[t - 1] } else { 0.0 };
        for j in 0..=ny {
            level += moves.get(j).copied().unwrap_or(0.0);
            u[t + j] = level;
            if j > 0 {
                y[t + j] = plant_output(m, &y, &u, t + j);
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
    (f, moves[0])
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
        let (f, first) = dense_gpc(&m, &ys, &us, t, r, (ny, nu, lambda));
        let out = gpc.step(r, ys[t]);
        for (j, fj) in gpc.free_response().iter().enumerate() {
            assert!(
                (fj - f[j]).abs() < 1e-9,
                "t {t}: f_{} {fj} vs {}",
                j + 1,
                f[j]
            );
        }
        worst = worst.max((out.du_unconstrained - first).abs());
        assert!(!out.limited);
        us[t] = out.u;
    }
    println!("max |Δu_gpc − Δu_dense| over {n} samples = {worst:.2e}");
    assert!(worst < 1e-9);
}

#[test]
fn an_applied_input_other_than_gpcs_enters_the_hand_formula() {
    // y(t+1) = 0.8 y(t) + 0.5 u(t) + 0.3 u(t−1); n_y = n_u = 1: g1 = 0.5 and
    // f1 = 1.8 y(t) − 0.8 y(t−1) + 0.3 Δu(t−1), so the next move depends on the last applied
    // move and is added to the last applied input: u(t) = u_a(t−1) + K (r − f1).
    let m = ArxModel::from_coefficients(&[-0.8], &[0.5, 0.3], 0).unwrap();
    let lambda = 0.2;
    let cfg = GpcConfig {
        ny: 1,
        nu: 1,
        lambda,
        ..GpcConfig::default()
    };
    let mut gpc = GpcController::new(&cfg, &m).unwrap();
    let k = 0.5 / (0.25 + lambda);
    let (y0, y1, y2) = (0.3, 0.7, 0.4);
    let r = 1.0;
    // t = 0: u(−1) = 0; the host applies 0.25 instead of GPC's command.
    let _ = gpc.step(r, y0);
    assert!(gpc.record_applied(0.25));
    assert_eq!((gpc.last_input(), gpc.past_moves()[0]), (0.25, 0.25));
    // t = 1: GPC's move from the applied history; the host applies −0.4.
    let out = gpc.step(r, y1);
    let f1 = 1.8 * y1 - 0.8 * y0 + 0.3 * 0.25;
    assert!((out.du - k * (r - f1)).abs() < 1e-14, "{out:?}");
    assert!((out.u - (0.25 + k * (r - f1))).abs() < 1e-14, "{out:?}");
    assert!(gpc.record_applied(-0.4));
    // A second report on the same sample replaces the first (measured from u(0) = 0.25).
    assert!(gpc.record_applied(-0.5));
    assert_eq!(gpc.past_moves()[..2], [-0.75, 0.25]);
    // t = 2: Δu(1) = −0.5 − 0.25 = −0.75.
    let out = gpc.step(r, y2);
    let f1 = 1.8 * y2 - 0.8 * y1 + 0.3 * -0.75;
    assert!((out.du - k * (r - f1)).abs() < 1e-14, "{out:?}");
    assert!((out.u - (-0.5 + k * (r - f1))).abs() < 1e-14, "{out:?}");
}

#[test]
fn with_perturbed_applied_inputs_the_move_equals_the_dense_solution_on_those_inputs() {
    // The plant receives GPC's command plus a ±0.2 perturbation (a dither held 3 samples) and
    // then a rate clip of 0.15 around the last applied input — the MIAC node's shape; GPC is
    // told each applied input. Its free response and move must equal the dense computation
    // from the plant's true history at every sample. A second GPC fed the same outputs but not
    // told (its own moves in its history) must not, or the test proves nothing.
    let m = ArxModel::from_coefficients(&[-1.2, 0.35], &[0.4, 0.2], 1).unwrap();
    let (ny, nu, lambda) = (20, 10, 0.3);
    let cfg = GpcConfig {
        ny,
        nu,
        lambda,
        u_min: -2.0,
        u_max: 2.0,
        ..GpcConfig::default()
    };
    let mut gpc = GpcController::new(&cfg, &m).unwrap();
    let mut untold = GpcController::new(&cfg, &m).unwrap();
    let n = 60;
    let (mut ys, mut us) = (vec![0.0; n + ny + 1], vec![0.0; n + ny + 1]);
    let (mut worst, mut worst_untold, mut clipped) = (0.0f64, 0.0f64, 0);
    for t in 0..n {
        ys[t] = plant_output(&m, &ys, &us, t);
        let r = if t < 30 { 1.0 } else { -0.5 };
        let (f, first) = dense_gpc(&m, &ys, &us, t, r, (ny, nu, lambda));
        let out = gpc.step(r, ys[t]);
        for (j, fj) in gpc.free_response().iter().enumerate() {
            assert!(
                (fj - f[j]).abs() < 1e-9,
                "t {t}: f_{} {fj} vs {}",
                j + 1,
                f[j]
            );
        }
        worst = worst.max((out.du_unconstrained - first).abs());
        let untold_out = untold.step(r, ys[t]);
        worst_untold = worst_untold.max((untold_out.du_unconstrained - first).abs());
        // What the plant gets: the expected next input level is the last applied input plus
        // the move (independent of GPC's own u).
        let prev = if t > 0 { us[t - 1] } else { 0.0 };
        assert!((out.u - (prev + first)).abs() < 1e-9, "t {t}");
        let perturbation = if (t / 3) % 2 == 0 { 0.2 } else { -0.2 };
        let wanted = out.u + perturbation;
        let applied = wanted.clamp(prev - 0.15, prev + 0.15).clamp(-2.0, 2.0);
        clipped += usize::from(applied != wanted);
        assert!(gpc.record_applied(applied));
        assert_eq!(gpc.last_input(), applied);
        assert_eq!(gpc.past_moves()[0], applied - prev);
        us[t] = applied;
    }
    println!(
        "perturbed inputs: max |Δu_gpc − Δu_dense| {worst:.2e} (told), {worst_untold:.2e} \
         (not told); rate clip bound on {clipped} of {n} samples"
    );
    assert!(worst < 1e-9);
    assert!(
        worst_untold > 1e-2,
        "the perturbation must matter: {worst_untold}"
    );
    assert!(clipped > 5, "the clip was exercised: {clipped}");
}

#[test]
fn record_applied_refuses_what_it_cannot_record_and_changes_nothing() {
    let m = ArxModel::from_coefficients(&[-0.8], &[0.5, 0.3], 0).unwrap();
    let cfg = GpcConfig {
        u_min: -1.0,
        u_max: 1.0,
        ..GpcConfig::default()
    };
    let mut gpc = GpcController::new(&cfg, &m).unwrap();
    assert!(!gpc.record_applied(0.1), "no step yet");
    let _ = gpc.step(1.0, 0.2);
    let before = gpc.clone();
    for u in [f64::NAN, f64::INFINITY, 1.5, -1.0 - 1e-12] {
        assert!(!gpc.record_applied(u), "{u}");
        assert_eq!(gpc, before, "{u}");
    }
    // A rate beyond du_max is what the plant got: recorded. The limits themselves are inside.
    assert!(gpc.record_applied(-1.0));
    assert_eq!(gpc.past_moves()[0], -1.0);
    // After a rejected sample there is nothing to amend (the histories did not advance).
    let out = gpc.step(f64::NAN, 0.0);
    assert!(out.rejected && out.u == -1.0);
    assert!(!gpc.record_applied(0.5));
    assert_eq!(gpc.last_input(), -1.0);
    // After a reset neither.
    let _ = gpc.step(1.0, 0.2);
    gpc.reset();
    assert!(!gpc.record_applied(0.5));
    assert_eq!(
        (gpc.last_input(), gpc.past_moves()[0]),
        (cfg.u_initial, 0.0)
    );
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
    // A horizon past the bound is refused by key before anything of its size is allocated.
    let long = GpcConfig {
        ny: GPC_MAX_NY + 1,
        ..GpcConfig::default()
    };
    let errors = long.validate();
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(errors[0].key, "ny");
    assert!(GpcConfig {
        ny: GPC_MAX_NY,
        ..GpcConfig::default()
    }
    .validate()
    .is_empty());
    let m = ArxModel::from_coefficients(&[-0.8], &[0.5], 0).unwrap();
    let mut gpc = GpcController::new(&GpcConfig::default(), &m).unwrap();
    let u = gpc.step(1.0, 0.0).u;
    let out = gpc.step(f64::NAN, 0.0);
    assert!(out.rejected && out.u == u);
}
