//! The scalar nodes and the estimator node against their cores and the time convention.
use super::{ActuatorNode, ControllerNode, EstimatorNode, PlantNode};
use crate::actuators::{FirstOrderActuator, FirstOrderActuatorConfig};
use crate::adaptive::reference::ReferenceConfig;
use crate::adaptive::scalar::{
    AdaptiveLaw, CommandForm, EpsilonSource, LawGain, ScalarController, ScalarControllerConfig,
};
use crate::estimator::PassThroughEstimatorConfig;
use crate::linear::{ScalarPlant, ScalarPlantConfig};
use aeroloop_schemas::{
    event_code, ActuatorCommand, Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, Sensors,
    StepCore, SurfacePositions, Topic, Validate,
};

fn plant_config() -> ScalarPlantConfig {
    ScalarPlantConfig {
        a: -1.0,
        b: 1.0,
        theta_star: 0.1,
        x0: 0.5,
        disturbance_amplitude: 0.05,
        disturbance_frequency_rad_s: 10.0,
    }
}

fn actuator_config() -> FirstOrderActuatorConfig {
    FirstOrderActuatorConfig {
        epsilon: 0.1,
        lambda: -1.0,
        u0: 0.2,
        command_timeout: None,
    }
}

fn controller_config() -> ScalarControllerConfig {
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

/// Runs one step of `node` at frame `k` (dt = 1 ms) and returns its outputs.
fn run(node: &mut dyn StepCore, k: u64, inputs: &Inputs) -> Outputs {
    let time = FrameTime {
        frame: k,
        t: k as f64 * 1e-3,
        dt: 1e-3,
    };
    let mut out = Outputs::default();
    node.step(&time, inputs, &mut out);
    out
}

fn surfaces(u: f64) -> Inputs {
    let mut s = SurfacePositions::blank(NodeRole::Actuator);
    s.set(&[u], &[0.0]).unwrap();
    Inputs {
        surfaces: Some(s),
        ..Default::default()
    }
}

fn estimate(x: f64) -> Inputs {
    let mut e = Estimate::blank(NodeRole::Estimator);
    e.set(&[x]).unwrap();
    Inputs {
        estimate: Some(e),
        ..Default::default()
    }
}

#[test]
fn plant_outputs_x0_then_integrates_the_previous_interval() {
    let mut node = PlantNode::new(&plant_config()).unwrap();
    let mut core = ScalarPlant::new(&plant_config()).unwrap();
    let s0 = run(&mut node, 0, &Inputs::default()).sensors.unwrap();
    assert_eq!(s0.values(), &[0.5]);
    assert_eq!(s0.header.schema_id, Topic::Sensors as u16);
    assert_eq!(s0.header.source, NodeRole::Plant as u16);
    // Before any surface sample the input is 0.0.
    let s1 = run(&mut node, 1, &Inputs::default()).sensors.unwrap();
    assert_eq!(s1.values(), &[core.step(0.0, 1e-3, 0.0)]);
    let s2 = run(&mut node, 2, &surfaces(3.0)).sensors.unwrap();
    assert_eq!(s2.values(), &[core.step(1e-3, 1e-3, 3.0)]);
    // The position is held when no sample is released.
    let s3 = run(&mut node, 3, &Inputs::default()).sensors.unwrap();
    assert_eq!(s3.values(), &[core.step(2e-3, 1e-3, 3.0)]);
}

#[test]
fn estimator_passes_sensors_through() {
    let mut node = EstimatorNode::new(&PassThroughEstimatorConfig::default()).unwrap();
    assert_eq!(run(&mut node, 0, &Inputs::default()).estimate, None);
    let mut s = Sensors::blank(NodeRole::Plant);
    s.set(&[1.5, -2.0]).unwrap();
    let inputs = Inputs {
        sensors: Some(s),
        ..Default::default()
    };
    let est = run(&mut node, 1, &inputs).estimate.unwrap();
    assert_eq!(est.values(), &[1.5, -2.0]);
    assert_eq!(est.header.source, NodeRole::Estimator as u16);
}

#[test]
fn controller_matches_its_core_and_waits_for_an_estimate() {
    let mut node = ControllerNode::new(&controller_config()).unwrap();
    let mut core = ScalarController::new(&controller_config()).unwrap();
    assert_eq!(run(&mut node, 0, &Inputs::default()), Outputs::default());
    // First estimate at frame 1: the core starts there (x_m = x_m0 at t = 1 ms).
    for k in 1..50u64 {
        let x = 0.1 * (k as f64).sin();
        let out = run(&mut node, k, &estimate(x));
        let want = core.step(k as f64 * 1e-3, 1e-3, x);
        let cmd = out.command.unwrap();
        assert_eq!(cmd.values(), &[want.u_c]);
        assert!(cmd.validate().is_ok());
        let tel = out.telemetry.unwrap();
        assert_eq!((tel.len, tel.r_len, tel.adaptation_on), (1, 1, 1));
        assert_eq!((tel.x_m[0], tel.e[0], tel.r[0]), (want.x_m, want.e, want.r));
        assert_eq!(
            (tel.theta_norm, tel.u_ad_norm),
            (want.theta_norm, want.u_ad_norm)
        );
        assert_eq!(tel.header.schema_id, Topic::ControllerTelemetry as u16);
    }
}

#[test]
fn controller_withholds_a_non_finite_command() {
    let mut node = ControllerNode::new(&controller_config()).unwrap();
    let out = run(&mut node, 0, &estimate(f64::NAN));
    assert_eq!((out.command, out.telemetry), (None, None));
    let ev = out.events.as_slice()[0];
    assert_eq!(ev.code, event_code::OUTPUT_NON_FINITE);
    assert_eq!(ev.header.source, NodeRole::Controller as u16);
    assert_eq!(ev.header.schema_id, Topic::Event as u16);
    assert!(ev.value.is_finite());
}

#[test]
fn actuator_advances_with_the_held_command_then_latches() {
    let mut node = ActuatorNode::new(&actuator_config()).unwrap();
    let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
    cmd.set(&[1.0]).unwrap();
    let inputs = Inputs {
        command: Some(cmd),
        ..Default::default()
    };
    let s0 = run(&mut node, 0, &inputs).surfaces.unwrap();
    assert_eq!(
        (s0.values(), s0.rate[0], s0.saturated),
        (&[0.2][..], 0.0, 0)
    );
    assert_eq!(s0.header.source, NodeRole::Actuator as u16);
    // Frame 1 integrates [0, 1 ms] with the command latched at frame 0.
    let mut core = FirstOrderActuator::new(&actuator_config()).unwrap();
    let want = core.step(1e-3, 1.0);
    let s1 = run(&mut node, 1, &Inputs::default()).surfaces.unwrap();
    assert_eq!((s1.u[0], s1.rate[0]), (want.position, want.rate));
    assert!(s1.u[0] > 0.2);

    // A command released at frame 1 acts from frame 2 on.
    let mut node = ActuatorNode::new(&actuator_config()).unwrap();
    let _ = run(&mut node, 0, &Inputs::default());
    let s1 = run(&mut node, 1, &inputs).surfaces.unwrap();
    assert_eq!(s1.values(), &[0.2]);
    let s2 = run(&mut node, 2, &Inputs::default()).surfaces.unwrap();
    assert!(s2.u[0] > 0.2);
}

#[test]
fn nodes_refuse_bad_configs() {
    let bad_plant = ScalarPlantConfig {
        b: 0.0,
        ..plant_config()
    };
    assert_eq!(PlantNode::new(&bad_plant).unwrap_err().errors[0].key, "b");
    let bad_act = FirstOrderActuatorConfig {
        lambda: 1.0,
        ..actuator_config()
    };
    assert_eq!(
        ActuatorNode::new(&bad_act).unwrap_err().errors[0].key,
        "lambda"
    );
    let bad_ctl = ScalarControllerConfig {
        gamma: -1.0,
        ..controller_config()
    };
    assert_eq!(
        ControllerNode::new(&bad_ctl).unwrap_err().errors[0].key,
        "gamma"
    );
}

#[test]
fn the_command_watch_holds_then_commands_the_safe_state_then_the_fresh_command() {
    use super::common::CommandWatch;
    use crate::actuators::CommandTimeoutConfig;
    let config = CommandTimeoutConfig {
        timeout_s: 0.05,
        safe_command: Some(vec![0.25, -0.5]),
    };
    let mut watch = CommandWatch::new(&config, &[0.0, 0.0]);
    let mut out = Outputs::default();
    let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
    cmd.set(&[1.0, 2.0]).expect("two entries");
    let at = |t: f64| FrameTime {
        frame: (t * 1000.0).round() as u64,
        t,
        dt: 0.001,
    };
    // Made at 0.01 s: fresh up to 0.06 s (age 0.05 is not past the timeout).
    cmd.header.sample_time_ns = 10_000_000;
    for t in [0.01, 0.03, 0.06] {
        let got = watch.command(&at(t), Some(&cmd), &mut out.events);
        assert_eq!(got, Some(&[1.0, 2.0][..]), "t = {t}");
    }
    assert!(out.events.as_slice().is_empty());
    // Held past the timeout: the safe command, one event.
    for t in [0.061, 0.2] {
        let got = watch.command(&at(t), Some(&cmd), &mut out.events);
        assert_eq!(got, Some(&[0.25, -0.5][..]), "t = {t}");
    }
    let events = out.events.as_slice();
    assert_eq!(events.len(), 1);
    assert_eq!(events[0].code, event_code::SAFE_STATE);
    assert!((events[0].value - 0.051).abs() < 1e-12);
    // A fresh command: back to it, and how long the safe state lasted.
    cmd.header.sample_time_ns = 300_000_000;
    cmd.set(&[3.0, 4.0]).expect("two entries");
    let got = watch.command(&at(0.3), Some(&cmd), &mut out.events);
    assert_eq!(got, Some(&[3.0, 4.0][..]));
    let events = out.events.as_slice();
    assert_eq!(events[1].code, event_code::COMMAND_RESTORED);
    assert!((events[1].value - 0.239).abs() < 1e-12);
    // No command at all by the timeout: the safe state too.
    let mut never = CommandWatch::new(&config, &[0.0, 0.0]);
    assert_eq!(
        never.command(&at(0.051), None, &mut out.events),
        Some(&[0.25, -0.5][..])
    );
}
