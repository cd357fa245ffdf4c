//! R-S-T pole placement: the designed polynomials place the requested poles, the loop tracks a
//! step with zero steady-state error with the integrator, and a common factor is refused.
use aeroloop_components::redesign::{
    design_rst, poles_polynomial, solve_diophantine, ArxModel, BuildError, DesignError,
    DiophantineError, PoleSpec, Poly, RstConfig, RstController,
};
use nalgebra::Complex;

const TS: f64 = 0.1;

/// A = 1 − 1.5 q⁻¹ + 0.7 q⁻², B = q⁻¹ + 0.5 q⁻², delay `d`.
fn model(d: usize) -> ArxModel {
    ArxModel::from_coefficients(&[-1.5, 0.7], &[1.0, 0.5], d).unwrap()
}

fn poles() -> Vec<PoleSpec> {
    vec![
        PoleSpec::Continuous {
            omega_rad_s: 2.0,
            zeta: 0.7,
        },
        PoleSpec::DiscreteReal { z: 0.3 },
    ]
}

fn config(integrator: bool) -> RstConfig {
    RstConfig {
        sample_period_s: TS,
        closed_loop_poles: poles(),
        tracking_poles: vec![PoleSpec::Continuous {
            omega_rad_s: 1.5,
            zeta: 0.9,
        }],
        integrator,
    }
}

fn requested_roots(specs: &[PoleSpec]) -> Vec<Complex<f64>> {
    specs
        .iter()
        .flat_map(|s| s.discrete_poles(TS).into_iter().take(s.count()))
        .collect()
}

/// Checks that `A S + q⁻ᵈ B R` equals `P` to 1e-9 and that its roots are the requested poles
/// (and `z = 0` for the degrees `P` leaves free); returns the largest root error.
fn check_characteristic(m: &ArxModel, s: &Poly, r: &Poly, p: &Poly, specs: &[PoleSpec]) -> f64 {
    let char = m.a().mul(s).unwrap().add(&m.b().mul(r).unwrap());
    for i in 0..=char.degree().max(p.degree()) {
        assert!(
            (char.coefficient(i) - p.coefficient(i)).abs() < 1e-9,
            "coefficient {i}: {} vs {}",
            char.coefficient(i),
            p.coefficient(i)
        );
    }
    let mut wanted = requested_roots(specs);
    wanted.resize(char.degree(), Complex::new(0.0, 0.0));
    let mut got = char.roots().unwrap();
    assert_eq!(got.len(), wanted.len());
    let mut worst = 0.0f64;
    for w in wanted {
        let (i, d) = got
            .iter()
            .enumerate()
            .map(|(i, g)| (i, (g - w).norm()))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        worst = worst.max(d);
        got.swap_remove(i);
    }
    assert!(worst < 1e-4, "root error {worst}"); // roots at 0 of multiplicity k: ~eps^(1/k)
    worst
}

#[test]
fn closed_loop_polynomial_is_the_requested_one() {
    for (d, integrator) in [(0, true), (0, false), (2, true), (2, false)] {
        let m = model(d);
        let p = poles_polynomial(&poles(), TS).unwrap();
        let design = design_rst(&m, &p, integrator).unwrap();
        let worst = check_characteristic(&m, &design.s, &design.r, &p, &poles());
        println!("d = {d}, integrator = {integrator}: worst root error {worst:.2e}");
        assert!((design.s.coefficient(0) - 1.0).abs() < 1e-12);
        assert_eq!(design.s.degree(), 2 + d - 1 + usize::from(integrator));
        assert_eq!(design.r.degree(), 2 - 1 + usize::from(integrator));
        if integrator {
            assert!(
                design.s.eval(1.0).abs() < 1e-12,
                "S(1) = 0: integrator in S"
            );
        }
        // T = P / B(1).
        let b1 = m.b().eval(1.0);
        for i in 0..=p.degree() {
            assert!((design.t.coefficient(i) * b1 - p.coefficient(i)).abs() < 1e-12);
        }
    }
}

/// Simulates `A y = q⁻ᵈ B u + v` (an input disturbance `v` from sample `k_dist`) under the
/// controller; returns y and the controller's y*.
fn simulate(
    plant: &ArxModel,
    rst: &mut RstController,
    steps: usize,
    disturbance: f64,
    k_dist: usize,
) -> (Vec<f64>, Vec<f64>) {
    let (a, b) = (plant.a().coefficients(), plant.b().coefficients());
    let (mut ys, mut us, mut stars) = (vec![0.0; steps], vec![0.0; steps], vec![0.0; steps]);
    for t in 0..steps {
        let mut y = 0.0;
        for (i, &ai) in a.iter().enumerate().skip(1) {
            if t >= i {
                y -= ai * ys[t - i];
            }
        }
        for (i, &bi) in b.iter().enumerate().skip(1) {
            if t >= i {
                let v = if t - i >= k_dist { disturbance } else { 0.0 };
                y += bi * (us[t - i] + v);
            }
        }
        ys[t] = y;
        let out = rst.step(1.0, y);
        assert!(!out.rejected);
        us[t] = out.u;
        stars[t] = out.y_star;
    }
    (ys, stars)
}

#[test]
fn exact_model_tracks_the_reference_model_times_b_over_b1() {
    let m = model(1);
    let mut rst = RstController::new(&config(true), &m).unwrap();
    let (ys, stars) = simulate(&m, &mut rst, 200, 0.0, usize::MAX);
    // y = q⁻ᵈ B / B(1) · y*.
    let (b, b1) = (m.b().coefficients(), m.b().eval(1.0));
    let mut worst = 0.0f64;
    for t in 0..ys.len() {
        let want: f64 = (1..b.len())
            .filter(|&i| t >= i)
            .map(|i| b[i] * stars[t - i] / b1)
            .sum();
        worst = worst.max((ys[t] - want).abs());
    }
    println!("max |y − q⁻ᵈB/B(1) y*| = {worst:.2e}");
    assert!(worst < 1e-9);
    assert!((ys[199] - 1.0).abs() < 1e-9);
}

#[test]
fn integrator_gives_zero_steady_state_error_under_disturbance_and_mismatch() {
    let design_model = model(0);
    // The true plant differs by 10 % in the gain and has a shifted pole.
    let plant = ArxModel::from_coefficients(&[-1.45, 0.68], &[1.1, 0.55], 0).unwrap();
    let mut with = RstController::new(&config(true), &design_model).unwrap();
    let (ys, _) = simulate(&plant, &mut with, 400, 0.3, 150);
    let e_with = (ys[399] - 1.0).abs();
    let mut without = RstController::new(&config(false), &design_model).unwrap();
    let (ys2, _) = simulate(&plant, &mut without, 400, 0.3, 150);
    let e_without = (ys2[399] - 1.0).abs();
    assert!((ys2[399] - ys2[398]).abs() < 1e-9, "settled, not diverging");
    println!("steady-state error: with integrator {e_with:.2e}, without {e_without:.3}");
    assert!(e_with < 1e-9);
    assert!(e_without > 1e-2);
}

#[test]
fn a_common_factor_is_refused_with_the_typed_error() {
    // A = (1 − 0.5 q⁻¹)(1 − 0.3 q⁻¹), B = q⁻¹ (1 − 0.5 q⁻¹).
    let m = ArxModel::from_coefficients(&[-0.8, 0.15], &[1.0, -0.5], 0).unwrap();
    let p = poles_polynomial(&poles()[..2], TS).unwrap();
    let e = solve_diophantine(m.a(), m.b(), &p).unwrap_err();
    assert!(matches!(e, DiophantineError::Singular { .. }), "{e:?}");
    println!("common factor: {e}");
    let e = RstController::new(&config(true), &m).unwrap_err();
    assert!(matches!(
        e,
        BuildError::Design(DesignError::Diophantine(DiophantineError::Singular { .. }))
    ));
    // A near-common factor just beyond the threshold's reach still designs.
    let near = ArxModel::from_coefficients(&[-0.8, 0.15], &[1.0, -0.45], 0).unwrap();
    assert!(RstController::new(&config(true), &near).is_ok());
}

#[test]
fn too_many_poles_and_bad_configs_are_refused() {
    let mut c = config(false);
    c.closed_loop_poles
        .push(PoleSpec::DiscretePair { re: 0.2, im: 0.1 });
    assert!(matches!(
        RstController::new(&c, &model(0)),
        Err(BuildError::Design(DesignError::Diophantine(
            DiophantineError::PTooHigh {
                p_degree: 5,
                max: 3
            }
        )))
    ));
    let bad = RstConfig {
        sample_period_s: 0.0,
        closed_loop_poles: vec![
            PoleSpec::Continuous {
                omega_rad_s: -1.0,
                zeta: f64::NAN,
            },
            PoleSpec::DiscreteReal { z: 1.0 },
        ],
        tracking_poles: vec![],
        integrator: true,
    };
    let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
    assert_eq!(
        keys,
        [
            "sample_period_s",
            "closed_loop_poles[0].omega_rad_s",
            "closed_loop_poles[0].zeta",
            "closed_loop_poles[1].z"
        ]
    );
    let toml_ok = r#"
        sample_period_s = 0.02
        closed_loop_poles = [{ kind = "continuous", omega_rad_s = 3.0, zeta = 0.7 }, { kind = "discrete_real", z = 0.2 }]
    "#;
    let c: RstConfig = toml::from_str(toml_ok).unwrap();
    assert!(c.integrator && c.validate().is_empty());
    assert!(toml::from_str::<RstConfig>(&format!("{toml_ok}\nfoo = 1")).is_err());
}

#[test]
fn non_finite_samples_are_refused() {
    let mut rst = RstController::new(&config(true), &model(0)).unwrap();
    let u0 = rst.step(1.0, 0.0).u;
    let out = rst.step(f64::NAN, 0.0);
    assert!(out.rejected && out.u == u0);
    let out = rst.step(1.0, f64::INFINITY);
    assert!(out.rejected && out.u == u0);
}
