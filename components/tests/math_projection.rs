//! The projection operator: bounds kept, interior untouched (issue 3, part 1).
use aeroloop_components::math::{IntervalProjection, Projection, ProjectionError};
use nalgebra::SVector;

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn projected(p: &Projection, theta: &[f64], y: &[f64]) -> Vec<f64> {
    let mut out = y.to_vec();
    p.project_in_place(theta, &mut out).expect("lengths");
    out
}

/// Integrates `θ̇ = Γ Proj(θ, y(θ))` by explicit Euler and returns the largest `‖θ‖` seen.
fn drive(
    p: &Projection,
    theta0: &[f64],
    gamma: f64,
    dt: f64,
    steps: usize,
    y: impl Fn(&[f64]) -> Vec<f64>,
) -> (Vec<f64>, f64) {
    let mut theta = theta0.to_vec();
    let mut worst = norm(&theta);
    for _ in 0..steps {
        let d = projected(p, &theta, &y(&theta));
        for (t, di) in theta.iter_mut().zip(&d) {
            *t += gamma * dt * di;
        }
        worst = worst.max(norm(&theta));
    }
    (theta, worst)
}

#[test]
fn inside_the_inner_ball_y_is_untouched() {
    let p = Projection::new(2.0, 0.1).expect("valid");
    // ‖θ‖ ≤ θ_max/√(1+ε) ⇔ f ≤ 0.
    let inner = 2.0 / 1.1f64.sqrt();
    for theta in [[0.0, 0.0, 0.0], [0.5, -0.3, 1.0], [inner - 1e-9, 0.0, 0.0]] {
        assert!(p.convex_function(&theta) <= 0.0);
        let y = [3.0, -7.0, 0.25];
        assert_eq!(projected(&p, &theta, &y), y.to_vec());
    }
    assert!(
        (p.convex_function(&[2.0, 0.0, 0.0]) - 1.0).abs() < 1e-15,
        "f = 1 on ‖θ‖ = θ_max"
    );
    assert!(
        p.convex_function(&[inner, 0.0, 0.0]).abs() < 1e-14,
        "f = 0 on the inner sphere"
    );
}

#[test]
fn in_the_band_only_the_outward_radial_component_is_scaled_by_one_minus_f() {
    let p = Projection::new(1.0, 0.2).expect("valid");
    let theta = [0.0, 0.95, 0.0];
    let f = p.convex_function(&theta);
    assert!(f > 0.0 && f < 1.0);
    // Outward radial + tangential: radial × (1 − f), tangential kept.
    let out = projected(&p, &theta, &[0.4, 2.0, -0.1]);
    let expected = [0.4, 2.0 * (1.0 - f), -0.1];
    for (o, e) in out.iter().zip(expected) {
        assert!((o - e).abs() < 1e-15);
    }
    // Inward y is never touched.
    let y = [0.4, -2.0, -0.1];
    assert_eq!(projected(&p, &theta, &y), y.to_vec());
}

#[test]
fn on_and_beyond_the_bound_the_projected_direction_does_not_point_outward() {
    // ḟ = ∇fᵀ Proj ∝ θᵀ Proj: zero on ‖θ‖ = θ_max, negative beyond (pulls back).
    let p = Projection::new(1.5, 0.1).expect("valid");
    let y = [1.0, 2.0, -0.5, 0.3];
    let dir = [0.3, 0.5, -0.2, 0.8];
    let unit: Vec<f64> = dir.iter().map(|d| d / norm(&dir)).collect();
    for r in [1.5, 1.6, 3.0] {
        let theta: Vec<f64> = unit.iter().map(|u| u * r).collect();
        let d = dot(&theta, &projected(&p, &theta, &y));
        if r == 1.5 {
            assert!(d.abs() < 1e-12, "tangent on the bound: {d}");
        } else {
            assert!(d < 0.0, "points inward at ‖θ‖ = {r}: {d}");
        }
    }
}

#[test]
fn driven_outward_theta_stays_inside_the_bound() {
    let theta_max = 2.0;
    let p = Projection::new(theta_max, 0.1).expect("valid");
    // Constant outward drive (Euler step Γ dt ‖y‖ ≈ 0.06).
    let (theta, worst) = drive(&p, &[0.1, 0.0, 0.0], 100.0, 1e-4, 20_000, |_| {
        vec![5.0, 3.0, -1.0]
    });
    assert!(worst <= theta_max * (1.0 + 1e-3), "‖θ‖ reached {worst}");
    assert!(norm(&theta) > 0.99 * theta_max, "it does reach the bound");
    // A drive that grows with θ: the Euler step Γ dt ‖y‖ (≈ 0.02 at the bound) must stay below
    // the band width θ_max (1 − 1/√(1+ε)) ≈ 0.093, else one step can jump across the band (the
    // continuous-time invariance does not survive arbitrarily coarse integration).
    let (_, worst) = drive(&p, &[0.5, 0.5, 0.5], 100.0, 1e-5, 200_000, |t| {
        t.iter().map(|x| 10.0 * x + 1.0).collect()
    });
    assert!(worst <= theta_max * (1.0 + 1e-3), "‖θ‖ reached {worst}");
    // Without projection the same drive leaves the ball.
    let theta_free = 0.1 + 100.0 * 1e-4 * 20_000.0 * 5.0;
    assert!(theta_free > theta_max);
}

#[test]
fn fixed_size_and_slice_versions_agree_and_lengths_are_checked() {
    let p = Projection::new(1.0, 0.5).expect("valid");
    let theta = SVector::<f64, 3>::new(0.6, 0.6, 0.3);
    let y = SVector::<f64, 3>::new(1.0, 0.2, 0.3);
    let out = p.project(&theta, &y);
    assert_eq!(
        out.as_slice(),
        projected(&p, theta.as_slice(), y.as_slice()).as_slice()
    );
    assert_ne!(out, y, "this θ is in the band and y points outward");
    let err = p
        .project_in_place(&[1.0, 2.0], &mut [0.0; 3])
        .expect_err("length");
    assert_eq!((err.what, err.expected, err.found), ("y", 2, 3));
}

#[test]
fn interval_version_keeps_theta_in_bounds_and_leaves_the_interior_alone() {
    // ω̂ ∈ [0.1, 1.0] (study 002: loss of effectiveness).
    let (lo, hi) = (0.1, 1.0);
    let p = IntervalProjection::new(lo, hi, 0.1).expect("valid");
    assert_eq!(p.bounds(), (lo, hi));
    assert!(
        (p.convex_function(lo) - 1.0).abs() < 1e-12 && (p.convex_function(hi) - 1.0).abs() < 1e-12
    );
    assert_eq!(p.project(0.55, 7.0), 7.0, "centre: untouched");
    assert_eq!(
        p.project(0.98, -3.0),
        -3.0,
        "inward near the top: untouched"
    );
    assert!(
        p.project(hi, 3.0).abs() < 1e-13,
        "outward on the bound: stopped"
    );
    assert!(
        p.project(hi + 0.05, 3.0) < 0.0,
        "outward beyond: pulled back"
    );
    // Driven outward both ways (Euler step Γ dt |y| = 0.005, below the band width ≈ 0.021).
    for y in [5.0, -5.0] {
        let (mut theta, mut worst) = (0.55f64, 0.0f64);
        for _ in 0..200_000 {
            theta += 1e-5 * 100.0 * p.project(theta, y);
            worst = worst.max((theta - 0.55).abs());
        }
        assert!(
            worst <= 0.45 * (1.0 + 1e-3),
            "left the interval by {}",
            worst - 0.45
        );
        assert!(
            (theta - 0.55).abs() > 0.99 * 0.45,
            "it does reach the bound"
        );
    }
}

#[test]
fn projection_refuses_bad_parameters_with_typed_errors() {
    for v in [0.0, -1.0, f64::NAN] {
        assert!(matches!(
            Projection::new(v, 0.1),
            Err(ProjectionError::InvalidBound { .. })
        ));
        assert!(matches!(
            Projection::new(1.0, v),
            Err(ProjectionError::InvalidEpsilon { .. })
        ));
        assert!(matches!(
            IntervalProjection::new(0.0, 1.0, v),
            Err(ProjectionError::InvalidEpsilon { .. })
        ));
    }
    for (lo, hi) in [(1.0, 1.0), (2.0, 1.0), (f64::NEG_INFINITY, 0.0)] {
        assert!(matches!(
            IntervalProjection::new(lo, hi, 0.1),
            Err(ProjectionError::InvalidInterval { .. })
        ));
    }
}
