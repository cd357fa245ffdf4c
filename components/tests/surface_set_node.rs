//! The surface-set actuator node publishes each surface's position and, apart, the deflection
//! the plant sees: after a loss of effectiveness the effective deflection is `factor · position`
//! while the position keeps following the command, so the failure reaches every plant model and
//! the measured position stays true; before it, the two are equal.
use aeroloop_components::actuators::SurfaceSetConfig;
use aeroloop_components::SurfaceSetNode;
use aeroloop_schemas::{ActuatorCommand, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore};

/// One first-order elevator (20 /s) starting at `initial_deg`, losing effectiveness to `factor`
/// at `at_s`.
fn elevator(initial_deg: f64, at_s: f64, factor: f64) -> SurfaceSetConfig {
    toml::from_str(&format!(
        r#"
virtual_controls = ["elevator"]
effective_controls = ["elevator"]
allocation = [[1.0]]
effect = [[1.0]]
surfaces = [{{ name = "elevator", model = {{ kind = "first_order", lambda_per_s = 20.0 }}, min_deg = -25.0, max_deg = 25.0, rate_limit_deg_s = 1000.0, initial_deg = {initial_deg:?} }}]
failures = [{{ surface = "elevator", at_s = {at_s:?}, mode = {{ kind = "loss_of_effectiveness", factor = {factor:?} }} }}]
"#
    ))
    .expect("config parses")
}

/// Inputs holding the elevator command `deg`.
fn commanded(deg: f64) -> Inputs {
    let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
    cmd.set(&[deg]).expect("capacity");
    Inputs {
        command: Some(cmd),
        ..Inputs::default()
    }
}

#[test]
fn a_loss_of_effectiveness_reaches_the_published_deflection() {
    let config = elevator(0.0, 0.5, 0.4);
    let dt = 0.001;
    let mut node = SurfaceSetNode::new(&config, dt).expect("valid");
    let inputs = commanded(10.0);
    let mut published = Vec::new();
    for k in 0..1000u64 {
        let time = FrameTime {
            frame: k,
            t: k as f64 * dt,
            dt,
        };
        let mut out = Outputs::default();
        node.step(&time, &inputs, &mut out);
        let s = out.surfaces.expect("surfaces");
        published.push((s.values()[0], s.effective_values()[0]));
    }
    // The first frame latches the command, the next integrates [0, dt] with it: the position of
    // the first-order surface is 10 (1 − e^{−20 t}).
    let position = |t: f64| 10.0 * (1.0 - (-20.0 * t).exp());
    let (before, after) = (0.4, 0.9);
    let at = |t: f64| published[(t / dt).round() as usize];
    let (position_before, effective_before) = at(before);
    assert!((position_before - position(before)).abs() < 1e-9);
    assert_eq!(effective_before, position_before);
    let (position_after, effective_after) = at(after);
    assert!(
        (position_after - position(after)).abs() < 1e-9,
        "the surface still moves as commanded: {position_after} vs {}",
        position(after)
    );
    assert!(
        (effective_after - 0.4 * position(after)).abs() < 1e-9,
        "{effective_after} vs {}",
        0.4 * position(after)
    );
}

#[test]
fn the_first_frame_publishes_the_initial_effective_deflection() {
    let config = elevator(4.0, 0.0, 0.25);
    let mut node = SurfaceSetNode::new(&config, 0.001).expect("valid");
    let mut out = Outputs::default();
    let time = FrameTime {
        frame: 0,
        t: 0.0,
        dt: 0.001,
    };
    node.step(&time, &Inputs::default(), &mut out);
    let s = out.surfaces.expect("surfaces");
    assert_eq!(s.values(), &[4.0]);
    assert_eq!(s.effective_values(), &[1.0]);
}

#[test]
fn a_surface_fault_injected_from_outside_is_said_when_it_begins_and_ends() {
    use aeroloop_schemas::{event_code, part_fault, PartFault};
    let config = elevator(0.0, 100.0, 1.0);
    let dt = 0.001;
    let mut node = SurfaceSetNode::new(&config, dt).expect("valid");
    let inputs = commanded(10.0);
    let jam = PartFault {
        kind: part_fault::JAM,
        index: 0,
        _pad: 0,
        value: 0.0,
    };
    // A sensor's fault is the plant's: the actuator passes it over.
    let stuck = PartFault {
        kind: part_fault::STUCK,
        ..jam
    };
    let mut said = Vec::new();
    let mut positions = Vec::new();
    for k in 0..300u64 {
        let faults: &[PartFault] = if (100..200).contains(&k) {
            &[stuck, jam]
        } else {
            &[stuck]
        };
        node.set_part_faults(faults);
        let mut out = Outputs::default();
        let time = FrameTime {
            frame: k,
            t: k as f64 * dt,
            dt,
        };
        node.step(&time, &inputs, &mut out);
        for e in out.events.as_slice() {
            assert_eq!(e.code, event_code::PART_FAULT);
            said.push((k, e.text().to_string()));
        }
        positions.push(out.surfaces.expect("published").values()[0]);
    }
    assert_eq!(
        said,
        [
            (100, "surface elevator: jam".to_string()),
            (200, "surface elevator: jam ended".to_string())
        ]
    );
    // Held where it was from the first frame under the jam, moving before and after.
    assert!(positions[100..200].iter().all(|p| *p == positions[99]));
    assert!(positions[98] != positions[99] && positions[210] != positions[200]);
}

#[test]
fn a_step_over_several_periods_moves_the_surfaces_through_each_of_them() {
    // A real-time frame the actuator did not step (an overrun) makes the next step's dt two
    // periods: the surfaces move on through both with the command held — exactly as two steps
    // would — instead of refusing the frame.
    let config = elevator(0.0, 100.0, 1.0);
    let dt = 0.001;
    let mut skipping = SurfaceSetNode::new(&config, dt).expect("valid");
    let mut every = SurfaceSetNode::new(&config, dt).expect("valid");
    let inputs = commanded(10.0);
    let step = |node: &mut SurfaceSetNode, k: u64, periods: u64| {
        let mut out = Outputs::default();
        let time = FrameTime {
            frame: k,
            t: k as f64 * dt,
            dt: periods as f64 * dt,
        };
        node.step(&time, &inputs, &mut out);
        out
    };
    for k in 0..10 {
        step(&mut skipping, k, 1);
        step(&mut every, k, 1);
    }
    // Frame 10 skipped by one of them; frame 11 two periods after its last step.
    step(&mut every, 10, 1);
    let both = step(&mut every, 11, 1);
    let once = step(&mut skipping, 11, 2);
    assert!(once.events.as_slice().is_empty());
    let (a, b) = (
        once.surfaces.expect("published"),
        both.surfaces.expect("published"),
    );
    assert_eq!(a.values(), b.values());
    assert_eq!(a.rate, b.rate);
    // A dt that is no whole number of periods is refused, said, and nothing published.
    let odd = step(&mut skipping, 12, 1);
    assert!(odd.surfaces.is_some());
    let mut out = Outputs::default();
    let time = FrameTime {
        frame: 13,
        t: 0.0135,
        dt: 0.0015,
    };
    skipping.step(&time, &inputs, &mut out);
    assert!(out.surfaces.is_none());
    assert_eq!(out.events.as_slice().len(), 1);
    assert!(out.events.as_slice()[0]
        .text()
        .contains("not a whole number of periods"));
}
