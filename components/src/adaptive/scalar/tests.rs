use super::*;
use crate::adaptive::reference::ReferenceConfig;
use crate::linear::{ScalarPlant, ScalarPlantConfig};

/// Study 001's controller: slow-actuator command, OCM, `g = b₁`.
fn study() -> ScalarControllerConfig {
    ScalarControllerConfig {
        a: -1.0,
        b: 1.0,
        a_m: -5.0,
        b_m: 1.0,
        epsilon: 0.1,
        lambda: -1.0,
        x_m0: 0.0,
        reference: ReferenceConfig::default(),
        command: CommandForm::SlowActuator,
        law: AdaptiveLaw::Ocm,
        gamma: 1000.0,
        nu: Some(0.5),
        law_input_gain: LawGain::B1,
        epsilon_source: EpsilonSource::Config,
    }
}

fn mrac(c: ScalarControllerConfig) -> ScalarControllerConfig {
    ScalarControllerConfig {
        law: AdaptiveLaw::Mrac,
        nu: None,
        ..c
    }
}

/// Builds a controller and checks one command: `(x, t)` → expected `u_c` (`command(t, x)`).
fn check(c: &ScalarControllerConfig, x: f64, t: f64, u_c: f64) {
    let mut k = ScalarController::new(c).unwrap();
    let out = k.command(t, x);
    assert!((out.u_c - u_c).abs() < 1e-12, "u_c {} vs {u_c}", out.u_c);
}

#[test]
fn command_gains_are_the_papers() {
    // Slow-actuator form with the study's numbers: (a/b)(a_m/(ελ) − 1) = −49, a b_m/(bελ) = 10.
    check(&study(), 1.0, 0.0, -49.0);
    let t = std::f64::consts::FRAC_PI_2; // r = 1
    check(&study(), 0.0, t, 10.0);
    // Unmodified: (a_m − a)/b = −4, b_m/b = 1.
    let unmod = ScalarControllerConfig {
        command: CommandForm::Unmodified,
        ..study()
    };
    check(&unmod, 1.0, 0.0, -4.0);
    check(&unmod, 0.0, t, 1.0);
}

#[test]
fn mrac_and_ocm_updates_are_forward_euler_of_the_laws() {
    let (dt, x, t) = (1e-3, 0.3, 0.4);
    let p = 0.1; // −1/(2 a_m)
    for gain in [LawGain::B1, LawGain::B] {
        let g = if gain == LawGain::B1 { 0.1 } else { 1.0 };
        // MRAC: Θ₁ = −dt Γ Φ e p g with e = x_m0 − x = −x.
        let mut k = ScalarController::new(&ScalarControllerConfig {
            law_input_gain: gain,
            epsilon_source: EpsilonSource::Config,
            ..mrac(study())
        })
        .unwrap();
        let out = k.step(t, dt, x);
        let phi = [x, out.r];
        for (w, f) in k.weights().iter().zip(phi) {
            let want = -dt * 1000.0 * f * (-x) * p * g;
            assert!((w - want).abs() < 1e-15);
        }
        // OCM, second step (Θ ≠ 0): Θ₂ = Θ₁ − dt Γ Φ (e p g − ν ΦᵀΘ₁ p g²/a_m).
        let mut k = ScalarController::new(&ScalarControllerConfig {
            law_input_gain: gain,
            epsilon_source: EpsilonSource::Config,
            ..study()
        })
        .unwrap();
        let _ = k.step(t, dt, x);
        let th1 = [k.weights()[0], k.weights()[1]];
        let out = k.step(t + dt, dt, x);
        let phi = [x, out.r];
        let ptt = phi[0] * th1[0] + phi[1] * th1[1];
        assert!((out.u_ad_norm - ptt.abs()).abs() < 1e-15);
        let s = out.e * p * g - 0.5 * ptt * p * g * g / -5.0;
        for ((w, w1), f) in k.weights().iter().zip(th1).zip(phi) {
            let want = w1 - dt * 1000.0 * f * s;
            assert!((w - want).abs() < 1e-15);
        }
    }
}

#[test]
fn reference_model_follows_its_closed_form_for_100_s() {
    // ẋ_m = −5 x_m + sin t from x_m(0) = 0.3:
    // x_m = (5 sin t − cos t)/26 + (0.3 + 1/26) e^{−5t}.
    let c = ScalarControllerConfig {
        x_m0: 0.3,
        ..study()
    };
    let mut k = ScalarController::new(&c).unwrap();
    let dt = 1e-3;
    for i in 0..100_000 {
        let t = i as f64 * dt;
        let exact = (5.0 * t.sin() - t.cos()) / 26.0 + (0.3 + 1.0 / 26.0) * (-5.0 * t).exp();
        let out = k.step(t, dt, 0.0);
        assert!((out.x_m - exact).abs() < 1e-12, "t = {t}");
        assert!((out.r - t.sin()).abs() < 1e-15);
    }
}

#[test]
fn step_is_command_then_advance_and_reset_restarts() {
    let mut a = ScalarController::new(&study()).unwrap();
    let mut b = a.clone();
    for i in 0..100 {
        let (t, x) = (i as f64 * 0.01, (i as f64 * 0.1).cos());
        let oa = a.step(t, 0.01, x);
        let ob = b.command(t, x);
        b.advance(0.01);
        assert_eq!(oa, ob);
    }
    a.reset();
    assert_eq!(a.weights(), &[0.0, 0.0]);
    assert_eq!(a.command(0.0, 0.0).x_m, 0.0);
}

#[test]
fn mrac_with_an_ideal_actuator_learns_theta_star() {
    // Sign check of the whole derivation: unmodified command, u = u_c (no actuator),
    // plant ẋ = a x + b u + θ* x. Then ė = a_m e + b Θ̃ x and MRAC drives Θ → θ*/b.
    let plant = ScalarPlantConfig {
        a: -1.0,
        b: 2.0,
        theta_star: 0.6,
        x0: 0.0,
        disturbance_amplitude: 0.0,
        disturbance_frequency_rad_s: 0.0,
    };
    let ctl = ScalarControllerConfig {
        b: 2.0,
        command: CommandForm::Unmodified,
        gamma: 50.0,
        law_input_gain: LawGain::B,
        epsilon_source: EpsilonSource::Config,
        ..mrac(study())
    };
    let mut p = ScalarPlant::new(&plant).unwrap();
    let mut k = ScalarController::new(&ctl).unwrap();
    let (dt, mut x, mut e_late) = (1e-3, 0.0, 0.0f64);
    for i in 0..100_000 {
        let t = i as f64 * dt;
        let out = k.step(t, dt, x);
        if t > 90.0 {
            e_late = e_late.max(out.e.abs());
        }
        x = p.step(t, dt, out.u_c);
    }
    assert!((k.weights()[0] - 0.3).abs() < 1e-3, "Θ = {:?}", k.weights());
    assert!(e_late < 1e-3, "late |e| {e_late}");
}

#[test]
fn validation_names_every_bad_key() {
    let bad = ScalarControllerConfig {
        a: 0.0,
        b: 0.0,
        a_m: 0.0,
        b_m: f64::NAN,
        epsilon: -0.1,
        lambda: 0.0,
        x_m0: f64::INFINITY,
        reference: ReferenceConfig {
            amplitude: f64::NAN,
            frequency_rad_s: -1.0,
        },
        command: CommandForm::SlowActuator,
        law: AdaptiveLaw::Ocm,
        gamma: 0.0,
        nu: Some(-0.5),
        law_input_gain: LawGain::B1,
        epsilon_source: EpsilonSource::Config,
    };
    let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
    let want = [
        "a",
        "b",
        "a_m",
        "b_m",
        "epsilon",
        "lambda",
        "x_m0",
        "reference.amplitude",
        "reference.frequency_rad_s",
        "gamma",
        "nu",
    ];
    assert_eq!(keys, want);
    assert_eq!(
        ScalarController::new(&bad).unwrap_err().errors.len(),
        want.len()
    );
    assert!(study().validate().is_empty());
    assert!(mrac(study()).validate().is_empty());

    // ν is required by OCM and rejected by MRAC.
    let no_nu = ScalarControllerConfig {
        nu: None,
        ..study()
    };
    assert_eq!(no_nu.validate()[0].key, "nu");
    let mrac_nu = ScalarControllerConfig {
        law: AdaptiveLaw::Mrac,
        ..study()
    };
    assert_eq!(mrac_nu.validate()[0].key, "nu");

    // a = 0 is fine for the unmodified command with g = b, not otherwise.
    let a0 = ScalarControllerConfig {
        a: 0.0,
        command: CommandForm::Unmodified,
        law_input_gain: LawGain::B,
        epsilon_source: EpsilonSource::Config,
        ..study()
    };
    assert!(a0.validate().is_empty());
    let a0_b1 = ScalarControllerConfig {
        law_input_gain: LawGain::B1,
        epsilon_source: EpsilonSource::Config,
        ..a0
    };
    assert_eq!(a0_b1.validate()[0].key, "a");
}

#[test]
fn config_parses_from_toml() {
    let text = r#"
        a = -1.0
        b = 1.0
        a_m = -5.0
        b_m = 1.0
        epsilon = 0.1
        lambda = -1.0
        command = "slow_actuator"
        law = "ocm"
        gamma = 1000.0
        nu = 0.5
        law_input_gain = "b1"
    "#;
    let c: ScalarControllerConfig = toml::from_str(text).unwrap();
    assert_eq!(c, study());
    let b: ScalarControllerConfig = toml::from_str(
        &text
            .replace("\"b1\"", "\"b\"")
            .replace("\"ocm\"", "\"mrac\"")
            .replace("nu = 0.5", ""),
    )
    .unwrap();
    assert_eq!((b.law_input_gain, b.law), (LawGain::B, AdaptiveLaw::Mrac));
    let with_ref = format!("{text}\n[reference]\nfrequency_rad_s = 2.0\n");
    let r: ScalarControllerConfig = toml::from_str(&with_ref).unwrap();
    assert_eq!(
        (r.reference.amplitude, r.reference.frequency_rad_s),
        (1.0, 2.0)
    );
    assert!(toml::from_str::<ScalarControllerConfig>(&format!("{text}\nsigma = 1.0")).is_err());
    assert!(toml::from_str::<ScalarControllerConfig>(&text.replace("\"b1\"", "\"B1\"")).is_err());
    assert!(toml::from_str::<ScalarControllerConfig>(&format!(
        "{text}\n[reference]\nphase = 1.0\n"
    ))
    .is_err());
}

#[test]
fn switched_off_the_command_is_the_nominal_law_and_the_weights_stay_zero() {
    // The backup law of a restarted controller: after adaptation is switched off the command is
    // the nominal slow-actuator law u_c = −49 x + 10 r (the study's gains, above) however large
    // the error, while the same controller adapting moves its weights.
    let (mut on, mut off) = (
        ScalarController::new(&study()).unwrap(),
        ScalarController::new(&study()).unwrap(),
    );
    off.switch_off_adaptation();
    assert!(on.is_adapting() && !off.is_adapting());
    let dt = 1e-3;
    for k in 0..2000 {
        let t = k as f64 * dt;
        let x = 0.5 + 0.3 * (3.0 * t).sin();
        let _ = on.step(t, dt, x);
        let out = off.step(t, dt, x);
        let r = ReferenceConfig::default().at(t);
        assert!(
            (out.u_c - (-49.0 * x + 10.0 * r)).abs() < 1e-9,
            "t = {t}: {} vs the nominal law",
            out.u_c
        );
    }
    assert!(off.weights().iter().all(|w| *w == 0.0));
    assert!(
        on.weights().iter().any(|w| w.abs() > 1e-3),
        "{:?}",
        on.weights()
    );
}

#[test]
fn a_warm_start_takes_up_the_weights_and_whether_it_adapts() {
    let mut a = ScalarController::new(&study()).unwrap();
    for i in 0..300 {
        let t = i as f64 * 0.01;
        let _ = a.step(t, 0.01, (t * 2.0).sin());
    }
    let mut state = [0.0; 8];
    let n = a.save_state(&mut state).expect("fits");
    assert_eq!(n, 3);
    assert_eq!(state[2], 1.0, "adapting");
    let mut b = ScalarController::new(&study()).unwrap();
    assert!(b.warm_start(&state[..n]));
    assert_eq!(b.weights(), a.weights());
    assert!(a.weights().iter().any(|w| *w != 0.0));
    // Refused, nothing changed: wrong length, a NaN, a flag neither 0 nor 1.
    for bad in [&state[..2], &[f64::NAN, 0.0, 1.0][..], &[0.1, 0.2, 0.5][..]] {
        let mut c = ScalarController::new(&study()).unwrap();
        assert!(!c.warm_start(bad), "{bad:?}");
        assert_eq!(c.weights(), &[0.0, 0.0]);
        assert!(c.is_adapting());
    }
    // The state of a controller on its backup law: the successor does not adapt either.
    a.switch_off_adaptation();
    let n = a.save_state(&mut state).expect("fits");
    let mut d = ScalarController::new(&study()).unwrap();
    assert!(d.warm_start(&state[..n]));
    assert!(!d.is_adapting());
    assert_eq!(d.weights(), &[0.0, 0.0]);
    assert_eq!(a.save_state(&mut [0.0; 2]), None);
}
