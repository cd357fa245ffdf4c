//! The linear plant against closed forms: `e^{At}`, RK4's order, the uncertainty terms and
//! scheduled changes of A and B.
use aeroloop_components::linear::{
    LinearPlant, LinearPlantConfig, PlantChangeConfig, UnmatchedConfig,
};
use nalgebra::{DMatrix, DVector};

/// A 2-state plant with distinct real eigenvalues (−1, −3), two inputs, two outputs.
fn config() -> LinearPlantConfig {
    LinearPlantConfig {
        a: vec![vec![0.0, 1.0], vec![-3.0, -4.0]],
        b: vec![vec![0.0, 0.5], vec![1.0, 0.2]],
        c: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
        d: vec![],
        states: vec!["alpha".into(), "q".into()],
        inputs: vec!["de".into(), "df".into()],
        outputs: vec!["alpha_m".into(), "q_m".into()],
        x0: vec![1.0, -0.5],
        basis: None,
        theta_star: vec![],
        unmatched: None,
        changes: vec![],
    }
}

fn dm(rows: &[Vec<f64>]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

/// `x(t) = e^{At} x0 + A⁻¹ (e^{At} − I) B u` for constant `u`.
fn exact(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    x0: &DVector<f64>,
    u: &DVector<f64>,
    t: f64,
) -> DVector<f64> {
    let n = a.nrows();
    let e = (a * t).exp();
    let a_inv = a.clone().try_inverse().expect("A is invertible");
    &e * x0 + a_inv * (&e - DMatrix::identity(n, n)) * b * u
}

/// Steps `plant` from `t0` to `t_end` at `dt` with `u` held; returns the state.
fn run(plant: &mut LinearPlant, u: &[f64], t0: f64, t_end: f64, dt: f64) -> DVector<f64> {
    let n = ((t_end - t0) / dt).round() as usize;
    for k in 0..n {
        plant.step(t0 + k as f64 * dt, dt, u).expect("sizes fit");
    }
    DVector::from_column_slice(plant.state())
}

/// Max-norm error of the plant against the closed form at `t_end`, step `dt`.
fn error_at(dt: f64, t_end: f64) -> f64 {
    let c = config();
    let u = [0.7, -0.3];
    let mut plant = LinearPlant::new(&c).expect("valid");
    let x = run(&mut plant, &u, 0.0, t_end, dt);
    let x_exact = exact(
        &dm(&c.a),
        &dm(&c.b),
        &DVector::from_column_slice(&c.x0),
        &DVector::from_column_slice(&u),
        t_end,
    );
    (x - x_exact).amax()
}

#[test]
fn matches_the_matrix_exponential_closed_form() {
    let err = error_at(0.01, 2.0);
    println!("closed form, dt = 0.01, t = 2 s: max error {err:.3e}");
    assert!(err < 1e-9, "error {err}");
}

#[test]
fn rk4_error_is_fourth_order() {
    let e1 = error_at(0.02, 2.0);
    let e2 = error_at(0.01, 2.0);
    let e3 = error_at(0.005, 2.0);
    let (r1, r2) = (e1 / e2, e2 / e3);
    println!("RK4 errors {e1:.3e}, {e2:.3e}, {e3:.3e}; ratios {r1:.2}, {r2:.2}");
    assert!(
        (14.0..18.0).contains(&r1) && (14.0..18.0).contains(&r2),
        "ratios {r1} {r2}"
    );
}

#[test]
fn output_is_c_x_plus_d_u() {
    let mut c = config();
    c.c = vec![vec![1.0, 2.0], vec![0.5, -1.0], vec![0.0, 3.0]];
    c.outputs = vec![];
    c.d = vec![vec![0.1, 0.0], vec![0.0, 0.2], vec![1.0, 1.0]];
    let plant = LinearPlant::new(&c).expect("valid");
    assert_eq!(plant.output_names(), ["output0", "output1", "output2"]);
    let u = [2.0, -1.0];
    let mut y = [0.0; 3];
    plant.output(&u, &mut y).expect("sizes fit");
    let want =
        dm(&c.c) * DVector::from_column_slice(&c.x0) + dm(&c.d) * DVector::from_column_slice(&u);
    for (got, want) in y.iter().zip(want.iter()) {
        assert!((got - want).abs() < 1e-15, "{got} vs {want}");
    }
}

#[test]
fn matched_uncertainty_adds_exactly_b_theta_phi() {
    let mut c = config();
    // Φ = [alpha, q, 1] (the default), Θ* is 3 × 2.
    c.theta_star = vec![vec![0.3, -0.1], vec![0.0, 0.4], vec![0.05, 0.02]];
    let nominal = LinearPlant::new(&config()).expect("valid");
    let uncertain = LinearPlant::new(&c).expect("valid");
    assert_eq!(uncertain.basis_names(), ["alpha", "q", "bias"]);
    let (x, u) = ([0.8, -1.3], [0.2, 0.6]);
    let (mut f0, mut f1) = ([0.0; 2], [0.0; 2]);
    nominal.derivative(&x, &u, 0.0, &mut f0).expect("sizes fit");
    uncertain
        .derivative(&x, &u, 0.0, &mut f1)
        .expect("sizes fit");
    let phi = DVector::from_column_slice(&[x[0], x[1], 1.0]);
    let added = dm(&c.b) * dm(&c.theta_star).transpose() * phi;
    for i in 0..2 {
        let diff = f1[i] - f0[i] - added[i];
        println!(
            "state {i}: added {:.6}, measured {:.6}",
            added[i],
            f1[i] - f0[i]
        );
        assert!(diff.abs() < 1e-15, "state {i}: {diff}");
    }
    // The whole trajectory equals the closed form with A + B Θ*ᵀ[I 0] and input u + Θ*ᵀ e_bias.
    let theta_t = dm(&c.theta_star).transpose();
    let a_eff = dm(&c.a) + dm(&c.b) * theta_t.columns(0, 2);
    let u_eff = DVector::from_column_slice(&u) + theta_t.column(2);
    let mut plant = LinearPlant::new(&c).expect("valid");
    let x_end = run(&mut plant, &u, 0.0, 1.0, 0.001);
    let err = (x_end
        - exact(
            &a_eff,
            &dm(&c.b),
            &DVector::from_column_slice(&c.x0),
            &u_eff,
            1.0,
        ))
    .amax();
    println!("matched uncertainty trajectory error {err:.3e}");
    assert!(err < 1e-12);
}

#[test]
fn basis_is_chosen_by_name_and_unmatched_term_enters_through_b_u() {
    let mut c = config();
    c.basis = Some(vec!["q".into(), "bias".into()]);
    c.theta_star = vec![vec![1.0, 0.0], vec![0.0, 0.0]];
    c.unmatched = Some(UnmatchedConfig {
        b_u: vec![vec![1.0], vec![0.0]],
        theta_u: vec![vec![0.25], vec![-0.5]],
    });
    let plant = LinearPlant::new(&c).expect("valid");
    let mut phi = [0.0; 2];
    plant.basis(&[3.0, 7.0], &mut phi).expect("sizes fit");
    assert_eq!(phi, [7.0, 1.0]);
    let (x, u) = ([3.0, 7.0], [0.0, 0.0]);
    let mut f = [0.0; 2];
    plant.derivative(&x, &u, 0.0, &mut f).expect("sizes fit");
    // A x = [7, −37]; B Θ*ᵀΦ = B [7, 0] = [0, 7]; B_u Θ_uᵀΦ = [0.25·7 − 0.5, 0] = [1.25, 0].
    assert_eq!(f, [7.0 + 1.25, -37.0 + 7.0]);
}

/// Steps two plants side by side up to `t_c` and checks they agree bit for bit, then checks the
/// changed one against the piecewise closed form at `t_end`.
fn check_change(
    change: PlantChangeConfig,
    a2: DMatrix<f64>,
    b2: DMatrix<f64>,
    t_c: f64,
    dt: f64,
) -> f64 {
    let u = [0.4, 0.1];
    let nominal_config = config();
    let mut changed_config = config();
    changed_config.changes = vec![change];
    let mut nominal = LinearPlant::new(&nominal_config).expect("valid");
    let mut changed = LinearPlant::new(&changed_config).expect("valid");
    assert_eq!(changed.a_at(t_c), a2);
    assert_eq!(changed.b_at(t_c), b2);
    assert_eq!(changed.a_at(t_c - 1e-9), dm(&nominal_config.a));
    let mut t = 0.0;
    let mut k = 0;
    while t + dt <= t_c {
        let xn = nominal.step(t, dt, &u).expect("sizes fit").to_vec();
        let xc = changed.step(t, dt, &u).expect("sizes fit").to_vec();
        assert_eq!(xn, xc, "before the change, at t = {t}");
        k += 1;
        t = k as f64 * dt;
    }
    let x_c = exact(
        &dm(&nominal_config.a),
        &dm(&nominal_config.b),
        &DVector::from_column_slice(&nominal_config.x0),
        &DVector::from_column_slice(&u),
        t_c,
    );
    let t_end = 2.0;
    let x_end = run(&mut changed, &u, t, t_end, dt);
    let want = exact(&a2, &b2, &x_c, &DVector::from_column_slice(&u), t_end - t_c);
    (x_end - want).amax()
}

#[test]
fn an_a_matrix_change_acts_at_its_time_and_not_before() {
    let delta = vec![vec![0.0, 0.0], vec![2.5, 1.0]];
    let a2 = dm(&config().a) + dm(&delta);
    let change = PlantChangeConfig {
        t: 1.0,
        delta_a: delta,
        b_scale: vec![],
        delta_b: vec![],
    };
    let err = check_change(change, a2, dm(&config().b), 1.0, 1.0 / 128.0);
    println!("[A] change at a frame boundary: error {err:.3e}");
    assert!(err < 1e-9);
}

#[test]
fn a_b_matrix_change_inside_a_frame_splits_the_step() {
    // t_c = 1.003 falls inside the frame [1.0, 1.01): the step is split there.
    let change = PlantChangeConfig {
        t: 1.003,
        delta_a: vec![],
        b_scale: vec![0.0, 0.5],
        delta_b: vec![vec![0.1, 0.0], vec![0.0, 0.0]],
    };
    let b = dm(&config().b);
    let b2 = DMatrix::from_row_slice(2, 2, &[0.1, 0.25, 0.0, 0.1]);
    assert_eq!(
        b2,
        DMatrix::from_row_slice(
            2,
            2,
            &[
                b[(0, 0)] * 0.0 + 0.1,
                b[(0, 1)] * 0.5,
                b[(1, 0)] * 0.0,
                b[(1, 1)] * 0.5
            ]
        )
    );
    let err = check_change(change, dm(&config().a), b2, 1.003, 0.01);
    println!("[B] change inside a frame: error {err:.3e}");
    assert!(err < 1e-8);
}

#[test]
fn changes_are_cumulative_in_time_order() {
    let mut c = config();
    c.changes = vec![
        PlantChangeConfig {
            t: 2.0,
            delta_a: vec![],
            b_scale: vec![0.5, 0.5],
            delta_b: vec![],
        },
        PlantChangeConfig {
            t: 1.0,
            delta_a: vec![],
            b_scale: vec![],
            delta_b: vec![vec![1.0, 0.0], vec![0.0, 0.0]],
        },
    ];
    let plant = LinearPlant::new(&c).expect("valid");
    assert_eq!(plant.b_at(0.5), dm(&c.b));
    assert_eq!(plant.b_at(1.0)[(0, 0)], 1.0);
    assert_eq!(plant.b_at(2.0)[(0, 0)], 0.5); // (0 + 1) · 0.5
    assert_eq!(plant.b_at(2.0)[(1, 1)], 0.1);
}

#[test]
fn step_refuses_inputs_of_the_wrong_length() {
    let mut plant = LinearPlant::new(&config()).expect("valid");
    let err = plant.step(0.0, 0.01, &[1.0]).expect_err("one input short");
    assert_eq!((err.what, err.expected, err.found), ("u", 2, 1));
    assert_eq!(plant.state(), [1.0, -0.5]);
    plant.set_state(&[0.0, 0.0]).expect("sizes fit");
    plant.reset();
    assert_eq!(plant.state(), [1.0, -0.5]);
}

#[test]
fn the_largest_plant_fits_the_schema_capacity() {
    let n = aeroloop_schemas::MAX_STATES;
    let m = aeroloop_schemas::MAX_SURFACES;
    let c = LinearPlantConfig {
        a: (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| if i == j { -1.0 - i as f64 } else { 0.0 })
                    .collect()
            })
            .collect(),
        b: vec![vec![1.0; m]; n],
        c: (0..n)
            .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
            .collect(),
        ..config_defaults()
    };
    let mut plant = LinearPlant::new(&c).expect("valid");
    let x = run(&mut plant, &vec![1.0; m], 0.0, 10.0, 0.01);
    // Diagonal: x_i → m / (1 + i).
    for i in 0..n {
        assert!(
            (x[i] - m as f64 / (1.0 + i as f64)).abs() < 1e-3,
            "x[{i}] = {}",
            x[i]
        );
    }
}

fn config_defaults() -> LinearPlantConfig {
    LinearPlantConfig {
        states: vec![],
        inputs: vec![],
        outputs: vec![],
        x0: vec![],
        ..config()
    }
}
