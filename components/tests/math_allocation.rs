//! Pseudo-inverse control allocation: `B u = v` with the minimum-norm `u` (issue 3, part 1).
use aeroloop_components::math::{AllocationError, PseudoInverseAllocation};
use nalgebra::{DMatrix, DVector};

fn m(rows: usize, cols: usize, data: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, data)
}

/// An F-18-like effectiveness matrix: 3 axes (p, q, r) × 5 surfaces (left/right aileron,
/// left/right stabilator, rudder); the stabilators act on roll too.
fn b_f18() -> DMatrix<f64> {
    m(
        3,
        5,
        &[
            -8.0, 8.0, -3.0, 3.0, 0.6, //
            0.2, 0.2, -12.0, -12.0, 0.0, //
            -0.4, 0.4, 0.0, 0.0, -4.0,
        ],
    )
}

/// Allocates `v` and asserts `B u = v`; returns `u`.
fn check(alloc: &PseudoInverseAllocation, b: &DMatrix<f64>, v: &[f64]) -> DVector<f64> {
    let mut u = vec![0.0; alloc.surfaces()];
    alloc.allocate(v, &mut u).expect("lengths");
    let u = DVector::from_vec(u);
    let err = (b * &u - DVector::from_row_slice(v)).amax();
    assert!(err < 1e-12, "B u − v = {err:e}");
    u
}

#[test]
fn allocation_reproduces_v_with_the_minimum_norm_u_of_the_svd_pseudo_inverse() {
    let b = b_f18();
    let alloc = PseudoInverseAllocation::new(&b).expect("full rank");
    assert_eq!((alloc.axes(), alloc.surfaces()), (3, 5));
    let pinv = b.clone().pseudo_inverse(1e-12).expect("SVD");
    assert!(
        (alloc.matrix() - &pinv).amax() < 1e-12,
        "M = SVD pseudo-inverse"
    );
    for v in [[1.0, 0.0, 0.0], [0.0, -2.0, 0.5], [0.3, 0.7, -1.1]] {
        let u = check(&alloc, &b, &v);
        // Any other solution u + n (B n = 0) is longer, and u ⟂ null(B).
        for z in [[1.0, 0.0, 0.0, 0.0, 0.0], [0.2, -0.5, 1.0, 0.3, 0.9]] {
            let n = (DMatrix::identity(5, 5) - alloc.matrix() * &b) * DVector::from_row_slice(&z);
            assert!((&b * &n).amax() < 1e-12);
            assert!(n.norm() > 1e-3, "a genuine null-space direction");
            assert!(u.dot(&n).abs() < 1e-12);
            assert!((&u + &n).norm() > u.norm());
        }
    }
}

#[test]
fn a_square_invertible_b_gives_its_inverse() {
    let b = m(2, 2, &[2.0, 1.0, -1.0, 3.0]);
    let alloc = PseudoInverseAllocation::new(&b).expect("invertible");
    let inv = b.clone().try_inverse().expect("invertible");
    assert!((alloc.matrix() - inv).amax() < 1e-14);
}

#[test]
fn weighted_allocation_minimises_u_w_u_and_spares_heavy_surfaces() {
    let b = b_f18();
    let w_diag = [1.0, 1.0, 4.0, 4.0, 0.5];
    let w = DMatrix::from_diagonal(&DVector::from_row_slice(&w_diag));
    let alloc = PseudoInverseAllocation::weighted(&b, &w).expect("valid");
    // Closed form: with u = W^{-1/2} ũ, min ‖ũ‖ s.t. (B W^{-1/2}) ũ = v ⇒ u = W^{-1/2} pinv(B W^{-1/2}) v.
    let w_inv_sqrt = DMatrix::from_diagonal(&DVector::from_iterator(
        5,
        w_diag.iter().map(|x| 1.0 / x.sqrt()),
    ));
    let expected = &w_inv_sqrt * (&b * &w_inv_sqrt).pseudo_inverse(1e-12).expect("SVD");
    assert!((alloc.matrix() - &expected).amax() < 1e-12);
    let v = [0.3, 0.7, -1.1];
    let u_w = check(&alloc, &b, &v);
    let u = check(&PseudoInverseAllocation::new(&b).expect("valid"), &b, &v);
    let cost = |u: &DVector<f64>| (u.transpose() * &w * u)[(0, 0)];
    assert!(
        cost(&u_w) < cost(&u),
        "weighted u has the lower weighted cost"
    );
    // Every other solution u_w + n (B n = 0) costs more: u_w is the constrained minimum.
    for z in [[1.0, 0.0, 0.0, 0.0, 0.0], [0.2, -0.5, 1.0, 0.3, 0.9]] {
        let n = (DMatrix::identity(5, 5) - alloc.matrix() * &b) * DVector::from_row_slice(&z);
        assert!((&b * &n).amax() < 1e-12 && n.norm() > 1e-3);
        assert!(cost(&(&u_w + &n)) > cost(&u_w));
    }
    // A heavy weight on the ailerons shifts a roll demand onto the stabilators.
    let mut heavy = DMatrix::identity(5, 5);
    heavy[(0, 0)] = 100.0;
    heavy[(1, 1)] = 100.0;
    let roll = [1.0, 0.0, 0.0];
    let u_h = check(
        &PseudoInverseAllocation::weighted(&b, &heavy).expect("valid"),
        &b,
        &roll,
    );
    let u_p = check(&PseudoInverseAllocation::new(&b).expect("valid"), &b, &roll);
    assert!(
        u_h[0].abs() < u_p[0].abs() && u_h[2].abs() > u_p[2].abs(),
        "{u_h} vs {u_p}"
    );
    // W = I is the plain allocator.
    let plain = PseudoInverseAllocation::weighted(&b, &DMatrix::identity(5, 5)).expect("valid");
    assert!(
        (plain.matrix() - PseudoInverseAllocation::new(&b).expect("valid").matrix()).amax() < 1e-14
    );
}

#[test]
fn allocation_refuses_bad_inputs_with_typed_errors() {
    // Rows 1 and 2 proportional: rank 2 for 3 axes.
    let rank_deficient = m(
        3,
        4,
        &[1.0, 2.0, 0.0, 1.0, 2.0, 4.0, 0.0, 2.0, 0.0, 0.0, 1.0, 1.0],
    );
    assert!(matches!(
        PseudoInverseAllocation::new(&rank_deficient),
        Err(AllocationError::RankDeficient { .. })
    ));
    // An axis no surface moves.
    assert!(matches!(
        PseudoInverseAllocation::new(&m(2, 3, &[1.0, 0.0, 1.0, 0.0, 0.0, 0.0])),
        Err(AllocationError::RankDeficient { .. })
    ));
    assert_eq!(
        PseudoInverseAllocation::new(&DMatrix::zeros(3, 2)),
        Err(AllocationError::FewerSurfacesThanAxes {
            axes: 3,
            surfaces: 2
        })
    );
    assert_eq!(
        PseudoInverseAllocation::new(&DMatrix::zeros(0, 2)),
        Err(AllocationError::Empty)
    );
    assert_eq!(
        PseudoInverseAllocation::new(&m(1, 2, &[1.0, f64::NAN])),
        Err(AllocationError::NonFiniteInput { name: "B" })
    );
    let b = b_f18();
    assert_eq!(
        PseudoInverseAllocation::weighted(&b, &DMatrix::identity(3, 3)),
        Err(AllocationError::WeightShape {
            surfaces: 5,
            rows: 3,
            cols: 3
        })
    );
    let mut w = DMatrix::identity(5, 5);
    w[(2, 2)] = -1.0;
    assert_eq!(
        PseudoInverseAllocation::weighted(&b, &w),
        Err(AllocationError::WeightNotPositiveDefinite)
    );
    w[(2, 2)] = 1.0;
    w[(0, 1)] = 0.5;
    assert_eq!(
        PseudoInverseAllocation::weighted(&b, &w),
        Err(AllocationError::WeightNotPositiveDefinite),
        "asymmetric"
    );
    let alloc = PseudoInverseAllocation::new(&b).expect("valid");
    let err = alloc
        .allocate(&[1.0; 2], &mut [0.0; 5])
        .expect_err("short v");
    assert_eq!((err.what, err.expected, err.found), ("v", 3, 2));
    let err = alloc
        .allocate(&[1.0; 3], &mut [0.0; 4])
        .expect_err("short u");
    assert_eq!((err.what, err.expected, err.found), ("u", 5, 4));
}
