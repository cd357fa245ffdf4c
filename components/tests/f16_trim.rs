//! F-16 trim: the published trims of Stevens & Lewis, convergence across the envelope, and the
//! refusal of impossible and out-of-envelope requests.
use aeroloop_components::f16::model::{ALPHA, BETA, P, PHI, Q, R, THETA, VT};
use aeroloop_components::f16::{
    trim, F16Config, Manoeuvre, Trim, TrimError, TrimRequest, TrimSolverConfig, F16,
};

fn model(xcg: f64) -> F16 {
    match F16::new(&F16Config { xcg }) {
        Ok(m) => m,
        Err(e) => panic!("model at xcg {xcg}: {e}"),
    }
}

/// Trims and checks that the state derivatives at the trim vanish: the scaled residual
/// `[V̇t/Vt, α̇, β̇, ṗ, q̇, ṙ]` and the raw V̇t (ft/s²) below 1e-8.
fn check(m: &F16, rq: &TrimRequest) -> Trim {
    let t = match trim(m, rq, &TrimSolverConfig::default()) {
        Ok(t) => t,
        Err(e) => panic!("{rq:?} at xcg {}: {e}", m.xcg()),
    };
    let xd = m.derivatives(&t.state, &t.control);
    let scaled = [
        xd[VT] / t.state[VT],
        xd[ALPHA],
        xd[BETA],
        xd[P],
        xd[Q],
        xd[R],
    ];
    let worst = scaled.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    println!(
        "Vt {:6.1} h {:6.0} γ {:5.1} xcg {:.2} {:?}: throttle {:.4} elevator {:8.4}° α {:7.4}° \
         aileron {:.2e} rudder {:.2e} | residual {:.1e} ({} it)",
        rq.vt_ft_s,
        rq.altitude_ft,
        rq.flight_path_deg,
        m.xcg(),
        rq.manoeuvre,
        t.control[0],
        t.control[1],
        t.state[ALPHA].to_degrees(),
        t.control[2],
        t.control[3],
        worst,
        t.iterations
    );
    assert!(worst < 1e-8, "scaled derivatives {scaled:?}");
    assert!(xd[VT].abs() < 1e-8, "V̇t = {}", xd[VT]);
    assert!((t.residual - worst).abs() <= 1e-12 + 1e-6 * worst);
    t
}

fn close(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, book {want}, tolerance {tol}"
    );
}

#[test]
fn reproduces_stevens_lewis_table_3_6_3_wings_level() {
    // Table 3.6-3, Vt = 502 ft/s, h = 0, level: (xcg, throttle, elevator °, α rad).
    let book = [
        (0.35, 0.1385, -0.7588, 0.03691),
        (0.30, 0.1485, -1.931, 0.03936),
        (0.38, 0.1325, -0.05590, 0.03544),
    ];
    for (xcg, throttle, elevator, alpha) in book {
        let t = check(&model(xcg), &TrimRequest::wings_level(502.0, 0.0));
        println!(
            "  book: throttle {throttle} elevator {elevator} α {alpha} rad; ours: {:.5} {:.5} {:.5} rad",
            t.control[0], t.control[1], t.state[ALPHA]
        );
        close("throttle", t.control[0], throttle, 2e-4);
        close("elevator", t.control[1], elevator, 2e-3);
        close("alpha", t.state[ALPHA], alpha, 5e-5);
        close("theta = alpha", t.state[THETA], t.state[ALPHA], 1e-12);
        assert!(
            t.state[BETA].abs() < 1e-9 && t.control[2].abs() < 1e-6 && t.control[3].abs() < 1e-6
        );
    }
}

#[test]
fn reproduces_stevens_lewis_table_3_6_3_coordinated_turn() {
    // Fourth column: xcg = 0.30, ψ̇ = 0.3 rad/s, Vt = 502 ft/s, h = 0.
    let rq = TrimRequest::wings_level(502.0, 0.0).manoeuvre(Manoeuvre::CoordinatedTurn {
        turn_rate_rad_s: 0.3,
    });
    let t = check(&model(0.30), &rq);
    let (x, u) = (&t.state, &t.control);
    println!("  turn state {x:?}\n  turn controls {u:?}");
    close("alpha", x[ALPHA], 0.2485, 5e-4);
    close("beta", x[BETA], 4.8e-4, 5e-5);
    close("phi", x[PHI], 1.367, 5e-4);
    close("theta", x[THETA], 0.05185, 5e-5);
    close("p", x[P], -0.01555, 1e-5);
    close("q", x[Q], 0.2934, 5e-5);
    close("r", x[R], 0.06071, 5e-6);
    close("throttle", u[0], 0.8499, 5e-4);
    close("elevator", u[1], -6.256, 2e-3);
    close("aileron", u[2], 0.09891, 5e-5);
    close("rudder", u[3], -0.4218, 5e-4);
    // A coordinated turn: no lateral acceleration, and the heading turns at the requested rate.
    let m = model(0.30);
    assert!(m.outputs(x, u).lateral_accel_g.abs() < 1e-8);
    close("ψ̇", m.derivatives(x, u)[5], 0.3, 1e-9);
}

#[test]
fn reproduces_stevens_lewis_table_3_6_2_level_flight_speeds() {
    // Table 3.6-2 (h = 0, xcg = 0.35): Vt, throttle, α (deg), elevator (deg) as printed.
    let book = [
        (140.0, 0.736, 40.3, -1.36),
        (150.0, 0.619, 34.6, 0.173),
        (200.0, 0.287, 19.7, 0.723),
        (300.0, 0.122, 8.49, -0.591),
        (400.0, 0.108, 4.16, -0.591),
        (500.0, 0.137, 2.14, -0.756),
        (600.0, 0.2, 1.04, -0.846),
        (800.0, 0.378, -0.045, -0.943),
    ];
    let m = model(0.35);
    for (vt, throttle, alpha, elevator) in book {
        let t = check(&m, &TrimRequest::wings_level(vt, 0.0));
        close("throttle", t.control[0], throttle, 1e-3);
        close("alpha", t.state[ALPHA].to_degrees(), alpha, 0.05);
        close("elevator", t.control[1], elevator, 0.05);
    }
}

#[test]
fn trims_converge_across_speeds_altitudes_cg_and_manoeuvres() {
    for xcg in [0.25, 0.30, 0.35, 0.40, 0.45] {
        let m = model(xcg);
        for (vt, h) in [
            (250.0, 0.0),
            (502.0, 0.0),
            (700.0, 10_000.0),
            (600.0, 25_000.0),
            (900.0, 40_000.0),
        ] {
            check(&m, &TrimRequest::wings_level(vt, h));
        }
    }
    let m = model(0.35);
    // Climb and descent: θ = α + γ, ḣ = Vt sin γ.
    for gamma in [-3.0, 5.0, 15.0] {
        let t = check(
            &m,
            &TrimRequest::wings_level(500.0, 5_000.0).flight_path(gamma),
        );
        close(
            "θ − α",
            t.state[THETA] - t.state[ALPHA],
            f64::to_radians(gamma),
            1e-12,
        );
        let hdot = m.derivatives(&t.state, &t.control)[11];
        close("ḣ", hdot, 500.0 * f64::to_radians(gamma).sin(), 1e-9);
    }
    // Pull-up: q as requested, θ̇ = q.
    let t = check(
        &m,
        &TrimRequest::wings_level(502.0, 0.0).manoeuvre(Manoeuvre::PullUp {
            pitch_rate_rad_s: 0.1,
        }),
    );
    close("q", t.state[Q], 0.1, 1e-15);
    close("θ̇", m.derivatives(&t.state, &t.control)[THETA], 0.1, 1e-12);
    // Left turn at altitude.
    let t = check(
        &m,
        &TrimRequest::wings_level(600.0, 20_000.0).manoeuvre(Manoeuvre::CoordinatedTurn {
            turn_rate_rad_s: -0.1,
        }),
    );
    assert!(t.state[PHI] < -0.5);
}

fn impossible(m: &F16, rq: &TrimRequest) -> TrimError {
    match trim(m, rq, &TrimSolverConfig::default()) {
        Ok(t) => panic!("{rq:?} is impossible but was trimmed: {t:?}"),
        Err(e) => {
            println!("{rq:?}: {e}");
            e
        }
    }
}

#[test]
fn impossible_trims_are_reported_not_returned() {
    let m = model(0.35);
    // A 20° climb at 40,000 ft needs more than maximum thrust.
    let e = impossible(
        &m,
        &TrimRequest::wings_level(600.0, 40_000.0).flight_path(20.0),
    );
    assert!(
        matches!(e, TrimError::Infeasible { variable: "throttle", value, .. } if value > 1.0),
        "{e}"
    );
    assert!(e.to_string().contains("more than maximum thrust"));
    // Level flight at 300 ft/s at 40,000 ft: on the back side of the drag curve, the induced drag
    // exceeds maximum thrust. (This model, without compressibility drag, holds level flight up
    // to Mach 1 at every altitude: the speed limit of the envelope is the Mach limit.)
    let e = impossible(&m, &TrimRequest::wings_level(300.0, 40_000.0));
    assert!(
        matches!(e, TrimError::Infeasible { variable: "throttle", value, .. } if value > 1.0),
        "{e}"
    );
    // A 10° descent at 500 ft/s would need less than idle thrust.
    let e = impossible(
        &m,
        &TrimRequest::wings_level(500.0, 5_000.0).flight_path(-10.0),
    );
    assert!(
        matches!(e, TrimError::Infeasible { variable: "throttle", value, .. } if value < 0.0),
        "{e}"
    );
    // 130 ft/s at sea level needs α beyond the tables (the book extrapolates to 45.6°).
    let e = impossible(&m, &TrimRequest::wings_level(130.0, 0.0));
    assert!(
        matches!(
            e,
            TrimError::Infeasible {
                variable: "alpha_deg",
                ..
            }
        ),
        "{e}"
    );
    // 200 ft/s at 30,000 ft: no α gives the lift.
    let e = impossible(&m, &TrimRequest::wings_level(200.0, 30_000.0));
    assert!(
        matches!(
            e,
            TrimError::Infeasible { .. } | TrimError::NotConverged { .. }
        ),
        "{e}"
    );
}

#[test]
fn out_of_envelope_requests_are_refused_with_clear_messages() {
    let m = model(0.35);
    let cases = [
        (TrimRequest::wings_level(50.0, 0.0), "vt_ft_s"),
        (TrimRequest::wings_level(f64::NAN, 0.0), "vt_ft_s"),
        (TrimRequest::wings_level(502.0, -100.0), "altitude_ft"),
        (TrimRequest::wings_level(502.0, 60_000.0), "altitude_ft"),
        (TrimRequest::wings_level(1000.0, 40_000.0), "vt_ft_s"), // Mach 1.03
        (
            TrimRequest::wings_level(502.0, 0.0).flight_path(45.0),
            "flight_path_deg",
        ),
        (
            TrimRequest::wings_level(502.0, 0.0).manoeuvre(Manoeuvre::CoordinatedTurn {
                turn_rate_rad_s: 2.0,
            }),
            "manoeuvre.turn_rate_rad_s",
        ),
    ];
    for (rq, key) in cases {
        let e = impossible(&m, &rq);
        match e {
            TrimError::OutOfEnvelope(inv) => assert_eq!(inv.errors[0].key, key, "{inv}"),
            other => panic!("{rq:?}: expected OutOfEnvelope, got {other}"),
        }
    }
    let bad = TrimSolverConfig {
        tolerance: 0.0,
        max_iterations: 0,
    };
    let e = trim(&m, &TrimRequest::wings_level(502.0, 0.0), &bad);
    assert!(matches!(e, Err(TrimError::Solver(inv)) if inv.errors.len() == 2));
}

#[test]
fn configs_parse_strictly_and_validate() {
    let rq: TrimRequest = match toml::from_str(
        "vt_ft_s = 502.0\naltitude_ft = 0.0\n[manoeuvre]\nkind = \"coordinated_turn\"\nturn_rate_rad_s = 0.3\n",
    ) {
        Ok(r) => r,
        Err(e) => panic!("{e}"),
    };
    assert_eq!(
        rq.manoeuvre,
        Manoeuvre::CoordinatedTurn {
            turn_rate_rad_s: 0.3
        }
    );
    assert!(rq.validate().is_empty());
    assert!(
        toml::from_str::<TrimRequest>("vt_ft_s = 502.0\naltitude_ft = 0.0\nspeed = 1.0\n").is_err()
    );
    assert!(toml::from_str::<F16Config>("xcg = 0.35\nweight = 1\n").is_err());
    let errs = F16Config { xcg: 1.5 }.validate();
    assert_eq!(errs.len(), 1);
    println!("{}", errs[0]);
    assert!(matches!(
        F16::new(&F16Config { xcg: f64::NAN }),
        Err(aeroloop_components::f16::F16Error::Config(_))
    ));
}
