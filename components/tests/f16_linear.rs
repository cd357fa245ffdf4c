//! F-16 linearisation: step-size stability, prediction of the nonlinear response, the classical
//! modes and the effect of an aft CG shift.
use aeroloop_components::f16::model::{ALPHA, ELEVATOR, N_STATES, Q, THETA, VT};
use aeroloop_components::f16::{
    linearise, trim, F16Config, FlightModes, Linearisation, LinearisationConfig, Trim, TrimRequest,
    TrimSolverConfig, F16,
};

fn trimmed(xcg: f64, vt: f64, h: f64) -> (F16, Trim) {
    let m = match F16::new(&F16Config { xcg }) {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    };
    match trim(
        &m,
        &TrimRequest::wings_level(vt, h),
        &TrimSolverConfig::default(),
    ) {
        Ok(t) => (m, t),
        Err(e) => panic!("trim at xcg {xcg}: {e}"),
    }
}

fn lin(m: &F16, t: &Trim, step: f64) -> Linearisation {
    match linearise(m, &t.state, &t.control, &LinearisationConfig { step }) {
        Ok(l) => l,
        Err(e) => panic!("{e}"),
    }
}

/// Linearises and names the modes, printing them.
fn check(xcg: f64, vt: f64, h: f64) -> FlightModes {
    let (m, t) = trimmed(xcg, vt, h);
    let modes = match lin(&m, &t, 1e-5).modes() {
        Ok(md) => md,
        Err(e) => panic!("{e}"),
    };
    let p = |name: &str, md: &aeroloop_components::f16::SecondOrderMode| {
        println!(
            "  {name:<13} λ = {:.4} {:+.4}j, {:.4} {:+.4}j: ωn {:.4} rad/s, ζ {:.4}",
            md.eigenvalues[0].re,
            md.eigenvalues[0].im,
            md.eigenvalues[1].re,
            md.eigenvalues[1].im,
            md.natural_frequency_rad_s(),
            md.damping_ratio()
        );
    };
    println!("xcg {xcg}, Vt {vt} ft/s, h {h} ft:");
    p("short period", &modes.short_period);
    p("phugoid", &modes.phugoid);
    p("Dutch roll", &modes.dutch_roll);
    println!(
        "  roll          λ = {:.4} (τ {:.3} s)\n  spiral        λ = {:.5} (τ {:.1} s)",
        modes.roll.eigenvalue,
        modes.roll.time_constant_s(),
        modes.spiral.eigenvalue,
        modes.spiral.time_constant_s()
    );
    modes
}

#[test]
fn two_step_sizes_agree() {
    let (m, t) = trimmed(0.35, 502.0, 0.0);
    let (l1, l2) = (lin(&m, &t, 1e-4), lin(&m, &t, 1e-6));
    let scale_a = l1.a.amax();
    let scale_b = l1.b.amax();
    let da = (&l1.a - &l2.a).amax();
    let db = (&l1.b - &l2.b).amax();
    println!("max |A| {scale_a:.3e}, max ΔA {da:.3e}; max |B| {scale_b:.3e}, max ΔB {db:.3e}");
    assert!(da <= 1e-6 * scale_a, "A differs by {da}");
    assert!(db <= 1e-6 * scale_b, "B differs by {db}");
    // Column by column relative agreement on the longitudinal block too.
    let (a1, _) = l1.longitudinal();
    let (a2, _) = l2.longitudinal();
    println!("longitudinal A (step 1e-4):{a1:.5}");
    assert!((&a1 - &a2).amax() <= 1e-6 * a1.amax());
}

#[test]
fn the_linear_model_predicts_the_nonlinear_response_to_a_small_elevator_input() {
    let (m, t) = trimmed(0.35, 502.0, 0.0);
    let l = lin(&m, &t, 1e-5);
    let dt = 0.01;
    let mut x = t.state;
    let mut dx = nalgebra::DVector::<f64>::zeros(N_STATES);
    let mut worst = [0.0f64; 4];
    let mut peak = [0.0f64; 4];
    let idx = [VT, ALPHA, THETA, Q];
    for k in 0..200 {
        // A 0.1° elevator doublet: +0.1° for 0.5 s, −0.1° for 0.5 s, then back to trim.
        let time = k as f64 * dt;
        let de = if time < 0.5 {
            0.1
        } else if time < 1.0 {
            -0.1
        } else {
            0.0
        };
        let mut u = t.control;
        u[ELEVATOR] += de;
        x = m.rk4_step(dt, &x, &u);
        let mut du = nalgebra::DVector::<f64>::zeros(4);
        du[ELEVATOR] = de;
        let f = |d: &nalgebra::DVector<f64>| &l.a * d + &l.b * &du;
        let k1 = f(&dx);
        let k2 = f(&(&dx + &k1 * (0.5 * dt)));
        let k3 = f(&(&dx + &k2 * (0.5 * dt)));
        let k4 = f(&(&dx + &k3 * dt));
        dx += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
        for (n, &i) in idx.iter().enumerate() {
            let nonlinear = x[i] - t.state[i];
            peak[n] = peak[n].max(nonlinear.abs());
            worst[n] = worst[n].max((nonlinear - dx[i]).abs());
        }
    }
    for (n, name) in ["Vt", "alpha", "theta", "q"].iter().enumerate() {
        println!(
            "{name}: peak deviation {:.4e}, linear-vs-nonlinear error {:.3e} ({:.2} %)",
            peak[n],
            worst[n],
            100.0 * worst[n] / peak[n]
        );
        assert!(peak[n] > 0.0);
        assert!(
            worst[n] <= 0.02 * peak[n],
            "{name}: error {} vs peak {}",
            worst[n],
            peak[n]
        );
    }
}

#[test]
fn modes_have_plausible_frequencies_and_damping() {
    // Statically stable CG (xcg = 0.30): classical short period and phugoid.
    let md = check(0.30, 502.0, 0.0);
    let sp = md.short_period;
    assert!(sp.eigenvalues[0].im.abs() > 0.0, "short period oscillatory");
    assert!((1.0..6.0).contains(&sp.natural_frequency_rad_s()));
    assert!((0.2..1.0).contains(&sp.damping_ratio()));
    let ph = md.phugoid;
    assert!((0.03..0.3).contains(&ph.natural_frequency_rad_s()));
    assert!((0.0..0.5).contains(&ph.damping_ratio()));
    for md in [md, check(0.35, 502.0, 0.0), check(0.35, 700.0, 20_000.0)] {
        let dr = md.dutch_roll;
        assert!((1.5..6.0).contains(&dr.natural_frequency_rad_s()));
        assert!((0.03..0.5).contains(&dr.damping_ratio()));
        assert!(
            (-8.0..-1.0).contains(&md.roll.eigenvalue),
            "roll {}",
            md.roll.eigenvalue
        );
        assert!(
            md.spiral.eigenvalue.abs() < 0.1,
            "spiral {}",
            md.spiral.eigenvalue
        );
    }
}

#[test]
fn an_aft_cg_shift_makes_the_short_period_less_stable() {
    // Nominal xcg = 0.35 is already statically unstable in this model (the book's relaxed static
    // stability): the short period is two real roots, one slightly unstable.
    let fwd = check(0.30, 502.0, 0.0).short_period;
    let nom = check(0.35, 502.0, 0.0).short_period;
    let aft = check(0.40, 502.0, 0.0).short_period;
    println!(
        "short-period max Re λ: xcg 0.30 {:.4}, 0.35 {:.4}, 0.40 {:.4}",
        fwd.max_real_part(),
        nom.max_real_part(),
        aft.max_real_part()
    );
    assert!(fwd.max_real_part() < 0.0, "xcg 0.30 stable");
    assert!(nom.max_real_part() < aft.max_real_part());
    assert!(fwd.max_real_part() < nom.max_real_part());
    assert!(
        aft.max_real_part() > 0.5,
        "xcg 0.40: a clearly unstable real root"
    );
    assert!(aft.damping_ratio() < fwd.damping_ratio());
}
