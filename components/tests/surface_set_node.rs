//! The surface-set actuator node publishes what the plant sees: after a loss of effectiveness
//! the published deflection is `factor · position` (the surface itself keeps moving as
//! commanded), so the failure reaches every plant model; before it, the position exactly.
use aeroloop_components::actuators::SurfaceSetConfig;
use aeroloop_components::SurfaceSetNode;
use aeroloop_schemas::{ActuatorCommand, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore};

#[test]
fn a_loss_of_effectiveness_reaches_the_published_deflection() {
    let config: SurfaceSetConfig = toml::from_str(
        r#"
virtual_controls = ["elevator"]
effective_controls = ["elevator"]
allocation = [[1.0]]
effect = [[1.0]]
surfaces = [{ name = "elevator", model = { kind = "first_order", lambda_per_s = 20.0 }, min_deg = -25.0, max_deg = 25.0, rate_limit_deg_s = 1000.0 }]
failures = [{ surface = "elevator", at_s = 0.5, mode = { kind = "loss_of_effectiveness", factor = 0.4 } }]
"#,
    )
    .expect("config parses");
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
        published.push(out.surfaces.expect("surfaces").values()[0]);
    }
    // The first frame latches the command, the next integrates [0, dt] with it: the position of
    // the first-order surface is 10 (1 − e^{−20 t}).
    let position = |t: f64| 10.0 * (1.0 - (-20.0 * t).exp());
    let (before, after) = (0.4, 0.9);
    let at = |t: f64| published[(t / dt).round() as usize];
    assert!(
        (at(before) - position(before)).abs() < 1e-9,
        "{} vs {}",
        at(before),
        position(before)
    );
    assert!(
        (at(after) - 0.4 * position(after)).abs() < 1e-9,
        "{} vs {}",
        at(after),
        0.4 * position(after)
    );
}
