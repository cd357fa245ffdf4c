//! The F-16 plant node: it starts at its trim and stays there, a scheduled CG change alters the
//! dynamics exactly from its onset (checked against the closed-form pitching-moment transfer),
//! bad surface samples are held with an event, surfaces map through `effect`, and the outputs go
//! through `[sensors]`; bad configs are refused with the offending key.
use aeroloop_components::f16::{trim, F16Config, TrimRequest, TrimSolverConfig, F16, STATE_NAMES};
use aeroloop_components::sensors::SensorSetConfig;
use aeroloop_components::{F16PlantConfig, F16PlantNode};
use aeroloop_schemas::{
    event_code, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore, SurfacePositions,
};

const DT: f64 = 1e-3;

/// Study 000's test point (Mach 0.5 at 15,000 ft) with `extra` TOML lines.
fn config(extra: &str) -> F16PlantConfig {
    let text = format!("xcg = 0.35\ntrim = {{ vt_ft_s = 528.1, altitude_ft = 15000.0 }}\n{extra}");
    match toml::from_str(&text) {
        Ok(c) => c,
        Err(e) => panic!("{text}: {e}"),
    }
}

fn node(c: &F16PlantConfig) -> F16PlantNode {
    match F16PlantNode::new(c) {
        Ok(n) => n,
        Err(e) => panic!("{e}"),
    }
}

fn model(xcg: f64) -> F16 {
    match F16::new(&F16Config { xcg }) {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    }
}

fn surfaces(values: &[f64]) -> Option<SurfacePositions> {
    let mut s = SurfacePositions::blank(NodeRole::Actuator);
    let rates = vec![0.0; values.len()];
    assert!(s.set(values, &rates).is_ok());
    Some(s)
}

/// One step at frame `k` (t = k·DT) with `surfaces` released; returns the outputs.
fn step(n: &mut F16PlantNode, k: u64, surfaces: Option<SurfacePositions>) -> Outputs {
    let time = FrameTime {
        frame: k,
        t: k as f64 * DT,
        dt: DT,
    };
    let inputs = Inputs {
        surfaces,
        ..Inputs::default()
    };
    let mut out = Outputs::default();
    n.step(&time, &inputs, &mut out);
    out
}

fn published(out: &Outputs) -> Vec<f64> {
    match out.sensors.as_ref() {
        Some(s) => s.values().to_vec(),
        None => panic!("no sensors published"),
    }
}

fn keys(c: &F16PlantConfig) -> Vec<String> {
    c.validate().into_iter().map(|e| e.key).collect()
}

#[test]
fn an_untouched_trimmed_aircraft_stays_at_trim_for_10_s() {
    let c = config("");
    let mut n = node(&c);
    let x0 = n.trim().state;
    // The node's trim is the library's trim of the same request (computed independently here).
    let direct = match trim(
        &model(0.35),
        &TrimRequest::wings_level(528.1, 15_000.0),
        &TrimSolverConfig::default(),
    ) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    assert_eq!(x0, direct.state);
    assert_eq!(published(&step(&mut n, 0, None)), x0.to_vec());
    let zero = surfaces(&[0.0, 0.0, 0.0]);
    let mut last = Vec::new();
    for k in 1..=10_000 {
        last = published(&step(&mut n, k, zero));
    }
    let drift = |i: usize| (last[i] - x0[i]).abs();
    println!(
        "drift after 10 s: Vt {:.2e} ft/s, α {:.2e} rad, θ {:.2e} rad, q {:.2e} rad/s, h {:.2e} ft, \
         β {:.2e}, p {:.2e}, r {:.2e}, power {:.2e} %",
        drift(0),
        drift(1),
        drift(4),
        drift(7),
        drift(11),
        drift(2),
        drift(6),
        drift(8),
        drift(12)
    );
    assert!(drift(0) < 1e-6, "Vt");
    for i in [1, 2, 3, 4, 5, 6, 7, 8] {
        assert!(drift(i) < 1e-8, "{}: {}", STATE_NAMES[i], drift(i));
    }
    assert!(drift(11) < 1e-5, "altitude");
    assert!(drift(12) < 1e-9, "power");
    // Level flight at ψ = 0: 10 s at Vt covers Vt·10 ft north, nothing east.
    assert!((last[9] - 528.1 * 10.0).abs() < 1e-5, "north {}", last[9]);
    assert!(last[10].abs() < 1e-9, "east {}", last[10]);
}

#[test]
fn a_cg_change_changes_the_derivatives_from_its_onset() {
    let t_change = 0.5;
    let c = config(&format!("changes = [{{ t = {t_change}, xcg = 0.40 }}]"));
    let mut n = node(&c);
    let x0 = n.trim().state;
    let u0 = n.trim().control;
    let (nominal, aft) = (model(0.35), model(0.40));
    let _ = step(&mut n, 0, None);
    let onset = (t_change / DT).round() as u64;
    // Up to the onset the node follows the nominal model (an equilibrium: it stays at trim).
    let mut x = x0;
    for k in 1..=onset {
        x = nominal.rk4_step(DT, &x, &u0);
        assert_eq!(published(&step(&mut n, k, None)), x.to_vec(), "frame {k}");
    }
    assert!(
        (x[7] - x0[7]).abs() < 1e-10,
        "q stays at trim before the change: {}",
        x[7]
    );
    // The interval starting at the onset is integrated with the aft-CG model.
    let after = published(&step(&mut n, onset + 1, None));
    assert_eq!(after, aft.rk4_step(DT, &x, &u0).to_vec());
    assert_eq!(n.model().xcg(), 0.40);
    // Closed form: at a wings-level trim (q = 0, β = 0) moving the CG only adds CZ·(x_ref − x_cg)
    // to Cm, and the trim's Z balance gives CZ = −W cos θ / (q̄ S), so
    // Δq̇ = q̄ S c̄ CZ (x_ref − x_cg) / Jyy = W cos θ c̄ (x_cg − x_ref) / Jyy.
    let k = &aft.data().constants;
    let qdot =
        k.weight_lbf * x0[4].cos() * k.chord_ft * (0.40 - k.xcg_reference_mac) / k.jyy_slugft2;
    let measured = aft.derivatives(&x, &u0)[7];
    println!("q̇ after the CG change: {measured:.6} rad/s², closed form {qdot:.6}");
    assert!(qdot > 0.1, "an aft CG pitches the nose up: {qdot}");
    assert!(
        (measured - qdot).abs() < 1e-6 * qdot,
        "{measured} vs {qdot}"
    );
    assert!(nominal.derivatives(&x, &u0)[7].abs() < 1e-9);
    // The first step's pitch rate is q̇·dt to first order.
    assert!(
        (after[7] - qdot * DT).abs() < 1e-3 * qdot * DT,
        "q {}",
        after[7]
    );
}

#[test]
fn bad_surface_samples_are_held_with_an_event() {
    let c = config("");
    let mut n = node(&c);
    let u0 = n.trim().control;
    let _ = step(&mut n, 0, None);
    // A valid sample: elevator +1° from trim, rudder −0.5°.
    let out = step(&mut n, 1, surfaces(&[1.0, 0.0, -0.5]));
    assert!(out.events.as_slice().is_empty());
    let held = [u0[0], u0[1] + 1.0, u0[2], u0[3] - 0.5];
    assert_eq!(*n.controls(), held);
    for (k, bad) in [(2, vec![3.0, 0.0]), (3, vec![f64::NAN, 0.0, 0.0])] {
        let x = *n.state();
        let out = step(&mut n, k, surfaces(&bad));
        let events = out.events.as_slice();
        assert_eq!(events.len(), 1, "{bad:?}");
        assert_eq!(events[0].code, event_code::INPUT_REJECTED);
        assert_eq!(*n.controls(), held, "{bad:?}: the last controls are held");
        // ... and the plant integrates with them.
        assert_eq!(
            published(&out),
            model(0.35).rk4_step(DT, &x, &held).to_vec()
        );
    }
    // No sample released at all: the controls are held silently.
    let out = step(&mut n, 4, None);
    assert!(out.events.as_slice().is_empty());
    assert_eq!(*n.controls(), held);
}

#[test]
fn a_split_elevator_reaches_the_plant_through_effect() {
    // The effect matrix of actuators::f16_split_elevator (k_asym = −0.35).
    let c =
        config("effect = [[0.5, 0.5, 0.0, 0.0], [-0.175, 0.175, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]");
    assert!(c.validate().is_empty());
    let mut n = node(&c);
    let u0 = n.trim().control;
    let _ = step(&mut n, 0, None);
    // Left half jammed at +2.5°, right at −2.5° holding the mean: no net elevator, and an
    // equivalent aileron of k_asym·(δL − δR)/2 = −0.35·2.5 = −0.875°.
    let out = step(&mut n, 1, surfaces(&[2.5, -2.5, 0.0, 0.0]));
    assert!(out.events.as_slice().is_empty());
    let u = *n.controls();
    assert_eq!(u[0], u0[0], "throttle held at trim");
    assert!((u[1] - u0[1]).abs() < 1e-12);
    assert!((u[2] - (u0[2] - 0.875)).abs() < 1e-12, "aileron {}", u[2]);
    assert_eq!(u[3], u0[3]);
    // Three values for four surfaces are refused.
    let out = step(&mut n, 2, surfaces(&[1.0, 1.0, 0.0]));
    assert_eq!(out.events.as_slice().len(), 1);
}

#[test]
fn outputs_go_through_the_sensors() {
    let c = config("");
    assert_eq!(c.output_names(), STATE_NAMES.to_vec());
    let sensors: SensorSetConfig = match toml::from_str(
        r#"sensors = [
            { name = "q_gyro", source = "q_rad_s", bias = 0.01 },
            { name = "alpha_vane", source = "alpha_rad", quantum = 0.01 },
            { name = "baro", source = "altitude_ft", delay_samples = 1 },
        ]"#,
    ) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let mut n = match node(&c).with_sensors(&sensors) {
        Ok(n) => n,
        Err(e) => panic!("{e}"),
    };
    let x0 = n.trim().state;
    let first = published(&step(&mut n, 0, None));
    assert_eq!(first.len(), 3);
    assert!((first[0] - (x0[7] + 0.01)).abs() < 1e-15);
    assert!((first[1] - (x0[1] / 0.01).round() * 0.01).abs() < 1e-15);
    // A pitch input: q moves, the gyro shows it plus its bias.
    let out = step(&mut n, 1, surfaces(&[-2.0, 0.0, 0.0]));
    let second = published(&step(&mut n, 2, surfaces(&[-2.0, 0.0, 0.0])));
    assert!(out.sensors.is_some());
    assert!((second[0] - (n.state()[7] + 0.01)).abs() < 1e-15);
    assert!(n.state()[7] > 0.0, "trailing edge up pitches up");
    // A source that is not an output is refused, naming it.
    let bad: SensorSetConfig =
        match toml::from_str(r#"sensors = [{ name = "g", source = "nz_g" }]"#) {
            Ok(s) => s,
            Err(e) => panic!("{e}"),
        };
    match node(&c).with_sensors(&bad) {
        Ok(_) => panic!("an unknown source was accepted"),
        Err(e) => assert!(e.to_string().contains("nz_g"), "{e}"),
    }
}

#[test]
fn bad_configs_are_refused_naming_the_key() {
    // Outside the envelope (the thrust tables end at 50,000 ft) and an impossible trim.
    let c: F16PlantConfig =
        match toml::from_str("trim = { vt_ft_s = 528.1, altitude_ft = 60000.0 }") {
            Ok(c) => c,
            Err(e) => panic!("{e}"),
        };
    assert_eq!(keys(&c), ["trim.altitude_ft"]);
    let c: F16PlantConfig = match toml::from_str(
        "trim = { vt_ft_s = 600.0, altitude_ft = 40000.0, flight_path_deg = 20.0 }",
    ) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    };
    let errors = c.validate();
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].key, "trim");
    assert!(
        errors[0].reason.contains("maximum thrust"),
        "{}",
        errors[0].reason
    );
    assert!(F16PlantNode::new(&c).is_err());
    // CG, effect shape, change schedule, solver.
    assert_eq!(
        keys(&F16PlantConfig {
            xcg: 1.5,
            ..config("")
        }),
        ["xcg"]
    );
    assert_eq!(
        keys(&config(
            "effect = [[1.0, 0.0, 0.0], [0.0, 1.0], [0.0, 0.0, 1.0]]"
        )),
        ["effect[1]"]
    );
    assert_eq!(keys(&config("effect = [[1.0, 0.0, 0.0]]")), ["effect"]);
    assert_eq!(
        keys(&config(
            "changes = [{ t = 13.0, xcg = 0.40 }, { t = 12.0, xcg = 1.2 }]"
        )),
        ["changes[1].t", "changes[1].xcg"]
    );
    assert_eq!(
        keys(&config("solver = { tolerance = 0.0 }")),
        ["solver.tolerance"]
    );
    // Unknown keys are errors, not ignored.
    assert!(toml::from_str::<F16PlantConfig>(
        "trim = { vt_ft_s = 528.1, altitude_ft = 0.0 }\nxcgg = 0.3"
    )
    .is_err());
}
