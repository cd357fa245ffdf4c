//! Study 001's damage on the F-16 ([`F16Damage`]): at a trim, a moment increment changes the
//! angular accelerations by exactly what the book's moment equations give for it, a lighter
//! aircraft at the trim's lift accelerates upward by what the force equations give, and no damage
//! changes nothing.
use aeroloop_components::f16::model::{ALPHA, P, Q, R, VT};
use aeroloop_components::f16::{
    air_data, trim, F16Config, F16Damage, Trim, TrimRequest, TrimSolverConfig, F16,
};

fn healthy() -> F16 {
    F16::new(&F16Config { xcg: 0.35 }).expect("model")
}

fn level_trim(m: &F16) -> Trim {
    trim(
        m,
        &TrimRequest::wings_level(502.0, 0.0),
        &TrimSolverConfig::default(),
    )
    .expect("trim")
}

#[test]
fn a_moment_increment_moves_the_angular_accelerations_by_the_moment_equations() {
    let m = healthy();
    let t = level_trim(&m);
    let before = m.derivatives(&t.state, &t.control);
    let c = m.data().constants.clone();
    let qsb = air_data(t.state[VT], 0.0).qbar_psf * c.wing_area_ft2 * c.span_ft;
    for factor in [1.0, 0.88] {
        let damage = F16Damage {
            rolling_moment: -0.01,
            yawing_moment: 0.002,
            roll_inertia_factor: factor,
            ..F16Damage::default()
        };
        let d = healthy().with_damage(&damage).expect("damaged");
        let after = d.derivatives(&t.state, &t.control);
        // At rest (p = q = r = 0, the trim's moments balanced): ṗ = (Jzz L + Jxz N)/Γ,
        // ṙ = (Jxz L + Jxx N)/Γ, Γ = Jxx Jzz − Jxz², L and N the increments' moments.
        let jxx = c.jxx_slugft2 * factor;
        let (jzz, jxz) = (c.jzz_slugft2, c.jxz_slugft2);
        let gam = jxx * jzz - jxz * jxz;
        let (l, n) = (qsb * damage.rolling_moment, qsb * damage.yawing_moment);
        let expected_p = (jzz * l + jxz * n) / gam;
        let expected_r = (jxz * l + jxx * n) / gam;
        assert!(
            (after[P] - expected_p).abs() < 1e-8,
            "factor {factor}: ṗ {} against {expected_p}",
            after[P]
        );
        assert!(
            (after[R] - expected_r).abs() < 1e-8,
            "factor {factor}: ṙ {} against {expected_r}",
            after[R]
        );
        assert!(
            expected_p.abs() > 0.1,
            "a real roll acceleration: {expected_p}"
        );
        // The pitch equation carries neither increment (nor Jxx at rest).
        assert!((after[Q] - before[Q]).abs() < 1e-12);
        assert_eq!(d.damage(), &damage);
    }
}

#[test]
fn a_lighter_aircraft_at_the_trims_lift_accelerates_up_by_the_force_equations() {
    let m = healthy();
    let t = level_trim(&m);
    let before = m.derivatives(&t.state, &t.control);
    let f = 0.988;
    let damage = F16Damage {
        mass_factor: f,
        ..F16Damage::default()
    };
    let d = healthy().with_damage(&damage).expect("damaged");
    let after = d.derivatives(&t.state, &t.control);
    // Level flight (θ = α, β = 0): the aerodynamic and thrust accelerations grow by 1/f, gravity
    // does not, so α̇ changes by −(1/f − 1) g cos(θ − α)/Vt = −(1/f − 1) g/Vt.
    let g = m.data().constants.g_ft_s2;
    let expected = -(1.0 / f - 1.0) * g / t.state[VT];
    assert!(
        (after[ALPHA] - before[ALPHA] - expected).abs() < 1e-9,
        "Δα̇ {} against {expected}",
        after[ALPHA] - before[ALPHA]
    );
    for i in [P, Q, R] {
        assert_eq!(after[i], before[i], "the moments do not see the mass");
    }
}

#[test]
fn no_damage_flies_the_book_model_bit_for_bit_and_bad_damage_is_refused_by_key() {
    let m = healthy();
    let t = level_trim(&m);
    let d = healthy()
        .with_damage(&F16Damage::default())
        .expect("undamaged");
    let x = {
        let mut x = t.state;
        x[P] = 0.3;
        x[Q] = -0.1;
        x[R] = 0.05;
        x
    };
    assert_eq!(m.derivatives(&x, &t.control), d.derivatives(&x, &t.control));
    let bad = F16Damage {
        rolling_moment: 0.5,
        mass_factor: 0.2,
        ..F16Damage::default()
    };
    let e = healthy()
        .with_damage(&bad)
        .expect_err("refused")
        .to_string();
    assert!(
        e.contains("rolling_moment") && e.contains("mass_factor"),
        "{e}"
    );
}
