//! Zero-order-hold discretisation against closed forms (issue 3, part 1).
use aeroloop_components::math::{zoh, DiscretiseError};
use nalgebra::DMatrix;

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

/// Discretises and asserts `(A_d, B_d)` against the expected matrices to `tol`.
fn check(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    t: f64,
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    tol: f64,
) {
    let d = zoh(a, b, t).expect("valid");
    assert!((&d.ad - ad).amax() < tol, "A_d = {} expected {ad}", d.ad);
    assert!((&d.bd - bd).amax() < tol, "B_d = {} expected {bd}", d.bd);
}

#[test]
fn scalar_system_has_ad_exp_at_and_bd_exp_minus_one_b_over_a() {
    for (a, b, t) in [
        (-2.0f64, 3.0f64, 0.1f64),
        (0.5, -1.0, 0.01),
        (-50.0, 50.0, 0.01),
        (1e-3, 1.0, 2.0),
    ] {
        let e = (a * t).exp();
        check(
            &m(1, 1, &[a]),
            &m(1, 1, &[b]),
            t,
            &m(1, 1, &[e]),
            &m(1, 1, &[(a * t).exp_m1() * b / a]),
            1e-14 * e.max(1.0),
        );
    }
}

#[test]
fn double_integrator_has_bd_t_squared_over_two_and_t() {
    // A = [[0, 1], [0, 0]] is singular: A_d = [[1, T], [0, 1]], B_d = [T²/2; T].
    for t in [0.01, 0.1, 1.0] {
        check(
            &m(2, 2, &[0.0, 1.0, 0.0, 0.0]),
            &m(2, 1, &[0.0, 1.0]),
            t,
            &m(2, 2, &[1.0, t, 0.0, 1.0]),
            &m(2, 1, &[t * t / 2.0, t]),
            1e-15,
        );
    }
}

#[test]
fn harmonic_oscillator_is_a_rotation() {
    // A = [[0, ω], [−ω, 0]], B = [0; 1]: A_d = [[cos, sin], [−sin, cos]](ωT),
    // B_d = ∫₀ᵀ [sin ωs; cos ωs] ds = [(1 − cos ωT)/ω; sin ωT / ω].
    let (w, t) = (3.0f64, 0.2);
    let (s, c) = (w * t).sin_cos();
    check(
        &m(2, 2, &[0.0, w, -w, 0.0]),
        &m(2, 1, &[0.0, 1.0]),
        t,
        &m(2, 2, &[c, s, -s, c]),
        &m(2, 1, &[(1.0 - c) / w, s / w]),
        1e-15,
    );
}

#[test]
fn two_steps_of_t_are_one_step_of_2t() {
    // Semigroup: A_d(2T) = A_d(T)², B_d(2T) = A_d(T) B_d(T) + B_d(T).
    let a = m(3, 3, &[-1.0, 2.0, 0.0, -3.0, -0.5, 1.0, 0.0, 0.4, -2.0]);
    let b = m(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.5, -0.5]);
    let one = zoh(&a, &b, 0.05).expect("valid");
    let two = zoh(&a, &b, 0.1).expect("valid");
    assert!((&two.ad - &one.ad * &one.ad).amax() < 1e-14);
    assert!((&two.bd - (&one.ad * &one.bd + &one.bd)).amax() < 1e-14);
}

#[test]
fn zoh_refuses_bad_inputs_with_typed_errors() {
    let a = m(1, 1, &[-1.0]);
    let b = m(1, 1, &[1.0]);
    assert_eq!(
        zoh(&DMatrix::zeros(2, 3), &DMatrix::zeros(2, 1), 0.1),
        Err(DiscretiseError::NotSquare { rows: 2, cols: 3 })
    );
    assert_eq!(
        zoh(&a, &DMatrix::zeros(2, 1), 0.1),
        Err(DiscretiseError::DimensionMismatch { n: 1, rows: 2 })
    );
    assert_eq!(
        zoh(&DMatrix::zeros(0, 0), &DMatrix::zeros(0, 1), 0.1),
        Err(DiscretiseError::Empty)
    );
    for period in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            zoh(&a, &b, period),
            Err(DiscretiseError::InvalidPeriod { .. })
        ));
    }
    assert_eq!(
        zoh(&m(1, 1, &[f64::NAN]), &b, 0.1),
        Err(DiscretiseError::NonFiniteInput { name: "A" })
    );
    assert_eq!(
        zoh(&a, &m(1, 1, &[f64::INFINITY]), 0.1),
        Err(DiscretiseError::NonFiniteInput { name: "B" })
    );
    // e^{1000·10} overflows.
    assert_eq!(
        zoh(
            &m(2, 2, &[1000.0, 1.0, 0.0, 1000.0]),
            &m(2, 1, &[0.0, 1.0]),
            10.0
        ),
        Err(DiscretiseError::NonFiniteResult)
    );
}
