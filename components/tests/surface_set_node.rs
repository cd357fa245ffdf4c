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

#[test]
fn a_loss_of_effectiveness_reaches_the_published_deflection() {
    let config = elevator(0.0, 0.5, 0.4);
    let dt = 0.001;
    let mut node = SurfaceSetNode::new(&config, dt).expect("valid");
    let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
    cmd.set(&[10.0]).expect("capacity");
    let inputs = Inputs {
        command: Some(cmd),
        ..Inputs::default()
    };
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
