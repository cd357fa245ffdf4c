//! Study 001's scalar loop as nodes: the plant ([`PlantNode`]), the adaptive controller
//! ([`ControllerNode`]) and the first-order actuator ([`ActuatorNode`]), one surface and one
//! state each.
//!
//! Why together: the three are the benchmark of study 001 and are only ever flown with each
//! other (one state `x`, one command `u_c`, one surface `u`); each is a thin adapter of a core in
//! its family ([`crate::linear::ScalarPlant`], [`crate::adaptive::scalar::ScalarController`],
//! [`crate::actuators::FirstOrderActuator`]).
use super::common::{
    command_non_finite, publish_measured, publish_telemetry, send_command, set_sensor_faults,
    CommandWatch, PartFaults,
};
use crate::actuators::{FirstOrderActuator, FirstOrderActuatorConfig};
use crate::adaptive::scalar::{EpsilonSource, ScalarController, ScalarControllerConfig};
use crate::config::InvalidConfig;
use crate::linear::{ScalarPlant, ScalarPlantConfig};
use crate::sensors::{SensorSet, SensorSetConfig};
use aeroloop_schemas::{
    ControllerTelemetry, FrameTime, Inputs, NodeRole, Outputs, PartFault, Sample, StepCore,
    SurfacePositions,
};

/// The scalar plant as a node: surface 0's position in, `y = [x]` out.
///
/// Contract: the first step outputs `x0` without integrating; every later step integrates
/// `[time.t − time.dt, time.t]` with the surface position held (the latest released
/// `inputs.surfaces`, i.e. the actuator's previous frame; 0.0 before a first one) and outputs
/// `x(time.t)`.
#[derive(Debug, Clone)]
pub struct PlantNode {
    core: ScalarPlant,
    u: f64,
    started: bool,
    sensors: Option<SensorSet>,
    /// The sensor faults injected from outside.
    part_faults: PartFaults,
}

impl PlantNode {
    /// A plant node, or every problem of `config`.
    pub fn new(config: &ScalarPlantConfig) -> Result<Self, InvalidConfig> {
        Ok(PlantNode {
            core: ScalarPlant::new(config)?,
            u: 0.0,
            started: false,
            sensors: None,
            part_faults: PartFaults::new(true),
        })
    }

    /// Measures `x` (output name `"x"`) through `config`'s sensors instead of publishing it
    /// exactly; every problem of `config` otherwise.
    pub fn with_sensors(mut self, config: &SensorSetConfig) -> Result<Self, InvalidConfig> {
        self.sensors = Some(SensorSet::new(config, &["x"])?);
        Ok(self)
    }
}

impl StepCore for PlantNode {
    fn role(&self) -> NodeRole {
        NodeRole::Plant
    }

    fn set_part_faults(&mut self, faults: &[PartFault]) {
        set_sensor_faults(&mut self.part_faults, &mut self.sensors, faults);
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        if let Some(&u) = inputs
            .surfaces
            .as_ref()
            .and_then(|s| s.effective_values().first())
        {
            self.u = u;
        }
        let x = if self.started {
            self.core.step(time.t - time.dt, time.dt, self.u)
        } else {
            self.started = true;
            self.core.state()
        };
        publish_measured(
            &mut self.sensors,
            &mut self.part_faults,
            time.t,
            &[x],
            outputs,
        );
    }
}

/// The scalar adaptive controller as a node: `inputs.estimate` (state 0) → `outputs.command`
/// (surface 0) and `outputs.telemetry`.
///
/// Contract: no estimate released yet (or an empty one): no output, no adaptation. At every later
/// step the weights and reference model first advance over `time.dt` (with the error of the
/// previous step), then the command at `time.t` is computed. A non-finite command is not output:
/// an [`event_code::OUTPUT_NON_FINITE`](aeroloop_schemas::event_code::OUTPUT_NON_FINITE) event is raised instead (the actuator holds the last
/// valid command), and neither is the telemetry.
#[derive(Debug, Clone)]
pub struct ControllerNode {
    core: ScalarController,
    started: bool,
    /// Take ε from the estimate's `params[0]` when present (`epsilon_source = "estimator"`).
    epsilon_from_estimate: bool,
}

impl ControllerNode {
    /// A controller node, or every problem of `config`.
    pub fn new(config: &ScalarControllerConfig) -> Result<Self, InvalidConfig> {
        Ok(ControllerNode {
            core: ScalarController::new(config)?,
            started: false,
            epsilon_from_estimate: config.epsilon_source == EpsilonSource::Estimator,
        })
    }

    /// The controller core it steps (for `aeroloop design`).
    #[must_use]
    pub fn core(&self) -> &ScalarController {
        &self.core
    }
}

impl StepCore for ControllerNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let Some(estimate) = inputs.estimate.as_ref() else {
            return;
        };
        let Some(&x) = estimate.values().first() else {
            return;
        };
        if self.started {
            self.core.advance(time.dt);
        }
        if self.epsilon_from_estimate {
            // ε̂ of study 001's actuator estimator; a missing or non-positive one keeps the last ε.
            if let Some(&eps) = estimate.parameters().first() {
                let _ = self.core.set_epsilon(eps);
            }
        }
        self.started = true;
        let out = self.core.command(time.t, x);
        if !out.u_c.is_finite() {
            command_non_finite(outputs, "controller u_c non-finite");
            return;
        }
        // A command that does not fit is not published; the telemetry still is.
        let _ = send_command(outputs, &[out.u_c]);
        let mut tel = ControllerTelemetry::blank(NodeRole::Controller);
        tel.len = 1;
        tel.x_m[0] = out.x_m;
        tel.e[0] = out.e;
        publish_telemetry(
            outputs,
            tel,
            &[out.r],
            out.theta_norm,
            out.u_ad_norm,
            self.core.is_adapting(),
        );
    }

    /// The backup law: the baseline, adaptation off for good.
    fn fall_back(&mut self) -> bool {
        self.core.switch_off_adaptation();
        true
    }

    fn save_state(&self, out: &mut [f64]) -> Option<usize> {
        self.core.save_state(out)
    }

    fn warm_start(&mut self, values: &[f64]) -> bool {
        self.core.warm_start(values)
    }
}

/// The first-order actuator as a node: `inputs.command` (surface 0) → `outputs.surfaces`.
///
/// Contract: the first step outputs `u0` (rate 0). Every later step advances over
/// `[time.t − time.dt, time.t]` with the command held from before (starting at `u0`), outputs
/// position and rate, and only then latches the command released this frame for the next
/// interval. `saturated` is always 0 (no limits in this model).
#[derive(Debug, Clone)]
pub struct ActuatorNode {
    core: FirstOrderActuator,
    u_c: f64,
    started: bool,
    /// The safe state after a stale command (`command_timeout`), if configured.
    watch: Option<CommandWatch>,
}

impl ActuatorNode {
    /// An actuator node, or every problem of `config`.
    pub fn new(config: &FirstOrderActuatorConfig) -> Result<Self, InvalidConfig> {
        let core = FirstOrderActuator::new(config)?;
        let u0 = core.initial_position();
        Ok(ActuatorNode {
            u_c: u0,
            core,
            started: false,
            watch: config
                .command_timeout
                .as_ref()
                .map(|t| CommandWatch::new(t, &[u0])),
        })
    }
}

impl StepCore for ActuatorNode {
    fn role(&self) -> NodeRole {
        NodeRole::Actuator
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let (position, rate) = if self.started {
            let s = self.core.step(time.dt, self.u_c);
            (s.position, s.rate)
        } else {
            self.started = true;
            (self.core.position(), 0.0)
        };
        let command = match &mut self.watch {
            Some(w) => w.command(time, inputs.command.as_ref(), &mut outputs.events),
            None => inputs.command.as_ref().map(|c| c.values()),
        };
        if let Some(&u_c) = command.and_then(|c| c.first()) {
            self.u_c = u_c;
        }
        let mut s = SurfacePositions::blank(NodeRole::Actuator);
        if s.set(&[position], &[rate]).is_ok() {
            outputs.surfaces = Some(s);
        }
    }
}
