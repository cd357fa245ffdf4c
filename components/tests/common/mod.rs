//! The study-001 loop, driven through the `StepCore` interface as the in-process runner would.
#![allow(dead_code)] // Each test binary uses its own part of this module.

use aeroloop_components::{
    ActuatorNode, AdaptiveLaw, CommandForm, ControllerNode, EstimatorNode,
    FirstOrderActuatorConfig, LawGain, PassThroughEstimatorConfig, PlantNode, ReferenceConfig,
    ScalarControllerConfig, ScalarPlantConfig,
};
use aeroloop_schemas::{FrameTime, Inputs, Outputs, StepCore};

/// Base tick, s.
pub const DT: f64 = 1e-3;

pub fn plant() -> ScalarPlantConfig {
    ScalarPlantConfig {
        a: -1.0,
        b: 1.0,
        theta_star: 0.1,
        x0: 0.0,
        disturbance_amplitude: 0.05,
        disturbance_frequency_rad_s: 10.0,
    }
}

pub fn actuator() -> FirstOrderActuatorConfig {
    FirstOrderActuatorConfig {
        epsilon: 0.1,
        lambda: -1.0,
        u0: 0.0,
        command_timeout: None,
    }
}

/// The study's controller with the given command form, law and law input gain.
pub fn controller(command: CommandForm, law: AdaptiveLaw, gain: LawGain) -> ScalarControllerConfig {
    ScalarControllerConfig {
        a: -1.0,
        b: 1.0,
        a_m: -5.0,
        b_m: 1.0,
        epsilon: 0.1,
        lambda: -1.0,
        x_m0: 0.0,
        reference: ReferenceConfig::default(),
        command,
        law,
        gamma: 1000.0,
        nu: (law == AdaptiveLaw::Ocm).then_some(0.5),
        law_input_gain: gain,
        epsilon_source: aeroloop_components::EpsilonSource::Config,
    }
}

/// The four nodes of the loop, in data-flow order.
pub struct Loop {
    pub plant: PlantNode,
    pub estimator: EstimatorNode,
    pub controller: ControllerNode,
    pub actuator: ActuatorNode,
    /// What each link holds (the last sample released on it).
    pub held: Inputs,
    /// The controller and estimator run every `control_every`-th tick.
    pub control_every: u64,
    pub frame: u64,
    out: Outputs,
}

impl Loop {
    pub fn new(ctl: &ScalarControllerConfig, control_every: u64) -> Self {
        Loop {
            plant: PlantNode::new(&plant()).expect("valid plant"),
            estimator: EstimatorNode::new(&PassThroughEstimatorConfig::default())
                .expect("estimator"),
            controller: ControllerNode::new(ctl).expect("valid controller"),
            actuator: ActuatorNode::new(&actuator()).expect("valid actuator"),
            held: Inputs::default(),
            control_every,
            frame: 0,
            out: Outputs::default(),
        }
    }

    /// Runs one base tick; returns the controller's output of the tick, if it ran:
    /// `(u_c, e)`.
    pub fn tick(&mut self) -> Option<(f64, f64)> {
        let k = self.frame;
        self.frame += 1;
        let t = k as f64 * DT;
        let fast = FrameTime {
            frame: k,
            t,
            dt: DT,
        };
        let slow = FrameTime {
            frame: k,
            t,
            dt: DT * self.control_every as f64,
        };
        // Plant: integrates with the surfaces of the previous tick.
        step(&mut self.plant, &fast, &mut self.held, &mut self.out);
        let mut result = None;
        if k.is_multiple_of(self.control_every) {
            step(&mut self.estimator, &slow, &mut self.held, &mut self.out);
            step(&mut self.controller, &slow, &mut self.held, &mut self.out);
            if let (Some(c), Some(tel)) = (self.out.command, self.out.telemetry) {
                result = Some((c.u_c[0], tel.e[0]));
            }
        }
        step(&mut self.actuator, &fast, &mut self.held, &mut self.out);
        result
    }
}

/// One node's step: clears the outputs, steps, and releases what it produced on its links.
fn step(node: &mut dyn StepCore, time: &FrameTime, held: &mut Inputs, out: &mut Outputs) {
    out.clear();
    node.step(time, held, out);
    if out.sensors.is_some() {
        held.sensors = out.sensors;
    }
    if out.estimate.is_some() {
        held.estimate = out.estimate;
    }
    if out.command.is_some() {
        held.command = out.command;
    }
    if out.surfaces.is_some() {
        held.surfaces = out.surfaces;
    }
}
