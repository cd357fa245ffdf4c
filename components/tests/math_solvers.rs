//! Lyapunov and Riccati solvers against closed-form and published answers (issue 3, part 1).
use aeroloop_components::math::{
    care_residual, lqr, lyapunov_residual, solve_care, solve_lyapunov, solve_lyapunov_p,
    CareSolver, LyapunovError, RiccatiError, LYAPUNOV_MAX_DIM,
};
use nalgebra::{Cholesky, DMatrix};

const RESIDUAL: f64 = 1e-9;

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

fn eye(n: usize) -> DMatrix<f64> {
    DMatrix::identity(n, n)
}

/// `max |a − b|` over entries, with matching shapes asserted.
fn max_diff(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    assert_eq!(a.shape(), b.shape());
    (a - b).amax()
}

/// Solves `A X + X Aᵀ + Q = 0`, asserts the residual and the symmetry, returns `X`.
fn check_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let x = solve_lyapunov(a, q).expect("solvable");
    let r = lyapunov_residual(a, &x, q);
    assert!(r < RESIDUAL, "residual {r:e}");
    assert_eq!(x, x.transpose(), "symmetrised");
    x
}

/// Solves the CARE, asserts the residual (ours and recomputed) and a Hurwitz closed loop.
fn check_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let s = solve_care(a, b, q, r).expect("solvable");
    let res = care_residual(a, b, q, r, &s.p).expect("R > 0");
    assert!(res < RESIDUAL, "CARE residual {res:e}");
    assert!((s.residual - res).abs() < 1e-15);
    let a_cl = a - b * &s.k;
    let max_re = a_cl
        .complex_eigenvalues()
        .iter()
        .map(|l| l.re)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(max_re < 0.0, "A − BK not Hurwitz: {max_re}");
    (s.p, s.k)
}

/// A deterministic, well-scaled "random" matrix (LCG), for residual checks on dense cases.
fn pseudo_random(rows: usize, cols: usize, seed: u64) -> DMatrix<f64> {
    let mut s = seed;
    DMatrix::from_fn(rows, cols, |_, _| {
        s = s
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    })
}

// ---------------------------------------------------------------- Lyapunov

#[test]
fn lyapunov_of_a_diagonal_a_has_the_closed_form() {
    // A = diag(a_i): X_ij = −Q_ij / (a_i + a_j), so X_ii = Q_ii / (−2 a_i).
    let a_diag = [-1.0, -2.0, -5.0, -0.3];
    let a = DMatrix::from_diagonal(&nalgebra::DVector::from_row_slice(&a_diag));
    let q = m(
        4,
        4,
        &[
            1.0, 0.5, 0.0, 0.2, //
            0.5, 4.0, 1.0, 0.0, //
            0.0, 1.0, 10.0, 0.3, //
            0.2, 0.0, 0.3, 2.0,
        ],
    );
    let x = check_lyapunov(&a, &q);
    for i in 0..4 {
        for j in 0..4 {
            let expected = -q[(i, j)] / (a_diag[i] + a_diag[j]);
            assert!((x[(i, j)] - expected).abs() < 1e-14, "X[{i},{j}]");
        }
    }
}

#[test]
fn lyapunov_of_a_dense_stable_a_has_a_small_residual_and_x_positive_definite() {
    for (n, seed) in [(3, 1), (6, 2), (12, 3), (LYAPUNOV_MAX_DIM, 4)] {
        // Shift a random matrix so that it is Hurwitz.
        let r = pseudo_random(n, n, seed);
        let a = &r - eye(n) * (r.norm() + 0.5);
        let x = check_lyapunov(&a, &eye(n));
        assert!(
            Cholesky::new(x).is_some(),
            "X > 0 for Hurwitz A, Q > 0 (n = {n})"
        );
    }
}

#[test]
fn lyapunov_p_form_solves_p_am_plus_am_t_p_equals_minus_q() {
    let a_m = m(2, 2, &[0.0, 1.0, -4.0, -2.0]);
    let q = m(2, 2, &[3.0, 0.5, 0.5, 1.0]);
    let p = solve_lyapunov_p(&a_m, &q).expect("Hurwitz");
    let r = (&p * &a_m + a_m.transpose() * &p + &q).norm();
    assert!(r < RESIDUAL, "residual {r:e}");
    assert!((lyapunov_residual(&a_m.transpose(), &p, &q) - r).abs() < 1e-15);
}

/// Study 000's error dynamics, per axis with study 001's reference model.
fn study_000_am(omegas: &[f64], zeta: f64) -> (DMatrix<f64>, DMatrix<f64>, Vec<f64>, Vec<f64>) {
    let k = omegas.len();
    let kp: Vec<f64> = omegas.iter().map(|w| 2.0 * zeta * w).collect();
    let ki: Vec<f64> = omegas.iter().map(|w| w * w).collect();
    // A_m = [[0, I], [−K_i, −K_p]], B = [0; I]; e = [∫(x_m − x); x_m − x].
    let mut a_m = DMatrix::zeros(2 * k, 2 * k);
    let mut b = DMatrix::zeros(2 * k, k);
    for i in 0..k {
        a_m[(i, k + i)] = 1.0;
        a_m[(k + i, i)] = -ki[i];
        a_m[(k + i, k + i)] = -kp[i];
        b[(k + i, i)] = 1.0;
    }
    (a_m, b, kp, ki)
}

#[test]
fn study_000_p_matches_eq_28_and_bt_p_am_inv_b_is_minus_ki_squared_inverse() {
    // Study 001's reference model: ω = 2.0, 1.5, 1.0 rad/s, ζ = 1/√2.
    let omegas = [2.0, 1.5, 1.0];
    let (a_m, b, kp, ki) = study_000_am(&omegas, std::f64::consts::FRAC_1_SQRT_2);
    let k = omegas.len();
    let p = solve_lyapunov_p(&a_m, &(eye(2 * k) * 2.0)).expect("Hurwitz");
    let r = (&p * &a_m + a_m.transpose() * &p + eye(2 * k) * 2.0).norm();
    assert!(r < RESIDUAL, "residual {r:e}");

    // Eq. (28) of study 000 (hand-checked): per axis
    // P = [[(K_i + 1) K_p⁻¹ + K_p K_i⁻¹, K_i⁻¹], [K_i⁻¹, K_p⁻¹ (1 + K_i⁻¹)]].
    for i in 0..k {
        let expected = [
            ((ki[i] + 1.0) / kp[i] + kp[i] / ki[i], i, i),
            (1.0 / ki[i], i, k + i),
            (1.0 / ki[i], k + i, i),
            ((1.0 + 1.0 / ki[i]) / kp[i], k + i, k + i),
        ];
        for (value, row, col) in expected {
            assert!((p[(row, col)] - value).abs() < 1e-12, "P[{row},{col}]");
        }
    }

    // Bᵀ P A_m⁻¹ B. With A_m⁻¹ = [[−K_i⁻¹K_p, −K_i⁻¹], [I, 0]] (Eq. (29)), A_m⁻¹ B = [−K_i⁻¹; 0]
    // and Bᵀ P = [K_i⁻¹, K_p⁻¹(1 + K_i⁻¹)], so Bᵀ P A_m⁻¹ B = −K_i⁻² — not the −K_i⁻¹ printed in
    // Eq. (30), which holds only for K_i = I (here the yaw axis, ω = 1) or for Q₁₁ = 2K_i.
    let a_m_inv = a_m.clone().try_inverse().expect("Hurwitz, so invertible");
    let s = b.transpose() * &p * &a_m_inv * &b;
    let minus_ki_inv_sq = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        k,
        ki.iter().map(|v| -1.0 / (v * v)),
    ));
    assert!(
        max_diff(&s, &minus_ki_inv_sq) < 1e-12,
        "Bᵀ P A_m⁻¹ B = −K_i⁻²: {s}"
    );
    assert!(
        (s[(0, 0)] - (-1.0 / ki[0])).abs() > 0.1,
        "differs from −K_i⁻¹ for ω = 2"
    );
    assert!(
        (s[(2, 2)] - (-1.0 / ki[2])).abs() < 1e-12,
        "agrees for ω = 1"
    );

    // With Q = diag(2 K_i, 2 I) the printed −K_i⁻¹ holds.
    let mut q = eye(2 * k) * 2.0;
    for i in 0..k {
        q[(i, i)] = 2.0 * ki[i];
    }
    let p = solve_lyapunov_p(&a_m, &q).expect("Hurwitz");
    let s = b.transpose() * &p * &a_m_inv * &b;
    let minus_ki_inv = DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(
        k,
        ki.iter().map(|v| -1.0 / v),
    ));
    assert!(
        max_diff(&s, &minus_ki_inv) < 1e-12,
        "Q₁₁ = 2K_i: Bᵀ P A_m⁻¹ B = −K_i⁻¹"
    );
}

#[test]
fn lyapunov_refuses_bad_inputs_with_typed_errors() {
    let q2 = eye(2);
    assert_eq!(
        solve_lyapunov(&DMatrix::zeros(2, 3), &q2),
        Err(LyapunovError::NotSquare { rows: 2, cols: 3 })
    );
    assert_eq!(
        solve_lyapunov(&(-eye(2)), &eye(3)),
        Err(LyapunovError::DimensionMismatch {
            n: 2,
            rows: 3,
            cols: 3
        })
    );
    assert_eq!(
        solve_lyapunov(&DMatrix::zeros(0, 0), &DMatrix::zeros(0, 0)),
        Err(LyapunovError::Empty)
    );
    let n = LYAPUNOV_MAX_DIM + 1;
    assert_eq!(
        solve_lyapunov(&(-eye(n)), &eye(n)),
        Err(LyapunovError::TooLarge {
            n,
            max: LYAPUNOV_MAX_DIM
        })
    );
    assert_eq!(
        solve_lyapunov(&m(2, 2, &[-1.0, f64::NAN, 0.0, -1.0]), &q2),
        Err(LyapunovError::NonFiniteInput { name: "A" })
    );
    assert_eq!(
        solve_lyapunov(&(-eye(2)), &m(2, 2, &[1.0, f64::INFINITY, 0.0, 1.0])),
        Err(LyapunovError::NonFiniteInput { name: "Q" })
    );
    assert!(matches!(
        solve_lyapunov(&(-eye(2)), &m(2, 2, &[1.0, 0.5, 0.0, 1.0])),
        Err(LyapunovError::NotSymmetric { asymmetry }) if asymmetry == 0.5
    ));
    // λ = 0 (integrator), λ = ±j (oscillator), λ = {1, −1}: λi + λj = 0.
    for a in [
        m(2, 2, &[0.0, 1.0, 0.0, -1.0]),
        m(2, 2, &[0.0, 1.0, -1.0, 0.0]),
        m(2, 2, &[1.0, 0.0, 0.0, -1.0]),
    ] {
        assert!(
            matches!(solve_lyapunov(&a, &q2), Err(LyapunovError::Singular { .. })),
            "singular for {a}"
        );
    }
}

// ---------------------------------------------------------------- Riccati

/// Scalar CARE `2ap − p²b²/r + q = 0`: the stabilising root is
/// `p = (a r + √(a² r² + b² q r)) / b²`, `k = b p / r`, closed loop `a − bk = −√(a² + b² q / r)`.
#[test]
fn scalar_riccati_has_the_closed_form() {
    for (a, b, q, r) in [
        (-1.0, 1.0, 1.0, 1.0),
        (1.0, 1.0, 1.0, 1.0), // unstable: Bass's initial gain
        (2.5, 0.5, 3.0, 0.2),
        (-3.0, 2.0, 0.0, 1.0), // q = 0, stable a: p = 0
        (0.7, -1.5, 4.0, 10.0),
    ] {
        let am = DMatrix::from_element(1, 1, a);
        let bm = DMatrix::from_element(1, 1, b);
        let (p, k) = check_care(
            &am,
            &bm,
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, r),
        );
        let p_exact = (a * r + (a * a * r * r + b * b * q * r).sqrt()) / (b * b);
        assert!(
            (p[(0, 0)] - p_exact).abs() < 1e-10 * p_exact.max(1.0),
            "p for {a},{b},{q},{r}"
        );
        assert!((k[(0, 0)] - b * p_exact / r).abs() < 1e-10 * p_exact.max(1.0));
    }
}

#[test]
fn double_integrator_lqr_is_k_1_sqrt3() {
    // ẋ = [[0, 1], [0, 0]] x + [0; 1] u, Q = I, R = 1: P = [[√3, 1], [1, √3]], K = [1, √3]
    // (A is not Hurwitz: the initial gain comes from Bass's method).
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let (p, k) = check_care(&a, &b, &eye(2), &eye(1));
    let s3 = 3f64.sqrt();
    assert!(max_diff(&k, &m(1, 2, &[1.0, s3])) < 1e-12, "K = {k}");
    assert!(
        max_diff(&p, &m(2, 2, &[s3, 1.0, 1.0, s3])) < 1e-12,
        "P = {p}"
    );
    assert_eq!(lqr(&a, &b, &eye(2), &eye(1)).expect("solvable"), k);
}

#[test]
fn mimo_unstable_riccati_has_a_small_residual_and_agrees_from_any_stabilising_start() {
    // 6 states, 2 inputs, dense and unstable.
    let a = pseudo_random(6, 6, 11) * 2.0;
    let b = pseudo_random(6, 2, 12);
    let q = {
        let c = pseudo_random(6, 6, 13);
        &c * c.transpose() + eye(6) * 0.1
    };
    let r = m(2, 2, &[2.0, 0.3, 0.3, 1.0]);
    let (p, k) = check_care(&a, &b, &q, &r);
    assert!(Cholesky::new(p.clone()).is_some(), "P > 0 for Q > 0");
    // Restart from the optimal gain inflated by 1.5 (still stabilising: gain margin of LQR).
    let s = CareSolver::new()
        .initial_gain(&k * 1.5)
        .solve(&a, &b, &q, &r)
        .expect("solvable");
    assert!(max_diff(&s.p, &p) < 1e-9 * p.amax());
    // Newton converges quadratically: few iterations from a near start.
    assert!(s.iterations <= 10, "{} iterations", s.iterations);
}

#[test]
fn dense_unstable_riccati_of_ten_states_has_a_round_off_residual() {
    // 10 states, 3 inputs, dense and unstable (n = 20 takes ~30 s in a debug build: measured
    // separately, absolute residual 3.7e-10 with ‖P‖_F ≈ 4.8e3, relative 8e-15).
    let n = 10;
    let (a, b, q, r) = (
        pseudo_random(n, n, 21) * 1.5,
        pseudo_random(n, 3, 22),
        eye(n),
        eye(3),
    );
    let (p, _) = check_care(&a, &b, &q, &r);
    let res = care_residual(&a, &b, &q, &r, &p).expect("R > 0");
    let scale =
        (&p * &b * b.transpose() * &p).norm() + 2.0 * (a.transpose() * &p).norm() + q.norm();
    assert!(res / scale < 1e-14, "relative residual {:e}", res / scale);
}

#[test]
fn riccati_refuses_bad_inputs_with_typed_errors() {
    let one = DMatrix::from_element(1, 1, 1.0);
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    assert_eq!(
        solve_care(&a, &b, &eye(2), &(-one.clone())),
        Err(RiccatiError::RNotPositiveDefinite)
    );
    assert!(matches!(
        solve_care(&a, &b, &m(2, 2, &[1.0, 0.0, 0.0, -1.0]), &one),
        Err(RiccatiError::QNotPositiveSemidefinite { min_eigenvalue }) if min_eigenvalue == -1.0
    ));
    assert!(matches!(
        solve_care(&a, &b, &m(2, 2, &[1.0, 0.2, 0.0, 1.0]), &one),
        Err(RiccatiError::NotSymmetric { name: "Q", .. })
    ));
    assert!(matches!(
        solve_care(&a, &m(3, 1, &[0.0, 1.0, 0.0]), &eye(2), &one),
        Err(RiccatiError::DimensionMismatch { name: "B", .. })
    ));
    assert!(matches!(
        solve_care(&a, &b, &eye(2), &eye(2)),
        Err(RiccatiError::DimensionMismatch { name: "R", .. })
    ));
    assert_eq!(
        solve_care(&a, &m(2, 1, &[0.0, f64::NAN]), &eye(2), &one),
        Err(RiccatiError::NonFiniteInput { name: "B" })
    );
    // Unstable mode 2 that no input reaches: not stabilisable.
    assert_eq!(
        solve_care(
            &m(2, 2, &[1.0, 0.0, 0.0, 2.0]),
            &m(2, 1, &[1.0, 0.0]),
            &eye(2),
            &one
        ),
        Err(RiccatiError::NotStabilisable)
    );
    // K0 = 0 does not stabilise the double integrator.
    assert!(matches!(
        CareSolver::new()
            .initial_gain(DMatrix::zeros(1, 2))
            .solve(&a, &b, &eye(2), &one),
        Err(RiccatiError::InitialGainNotStabilising { .. })
    ));
    assert!(matches!(
        CareSolver::new()
            .initial_gain(DMatrix::zeros(2, 2))
            .solve(&a, &b, &eye(2), &one),
        Err(RiccatiError::DimensionMismatch {
            name: "initial gain",
            ..
        })
    ));
    // One iteration cannot measure a change: no convergence.
    assert!(matches!(
        CareSolver::new()
            .max_iterations(1)
            .solve(&a, &b, &eye(2), &one),
        Err(RiccatiError::NoConvergence { iterations: 1, .. })
    ));
    let n = LYAPUNOV_MAX_DIM + 1;
    assert!(matches!(
        solve_care(&(-eye(n)), &DMatrix::zeros(n, 1), &eye(n), &one),
        Err(RiccatiError::TooLarge { .. })
    ));
}
