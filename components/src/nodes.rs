//! The cores as [`StepCore`]s: the adapters the runtime drives.
//!
//! Why separate adapters rather than cores implementing [`StepCore`] directly: the cores' maths
//! is tested with plain numbers (closed forms, hand-computed updates), and the mapping between
//! samples and core calls — which surface is read, what happens before a first sample, which
//! interval a frame integrates over — is one concern of its own, written once here.
//!
//! Time convention shared by the nodes: a node's step at frame time `t` with period `dt`
//! covers `[t − dt, t]`. The plant and actuator integrate that interval with their input held
//! from before; the controller advances its weights and reference model over it (with the error of
//! its previous step) before computing the command at `t`. Each node's first step integrates
//! nothing and outputs its initial state. The shell stamps the headers; the nodes fill payloads.
use crate::actuator::{FirstOrderActuator, FirstOrderActuatorConfig};
use crate::config::{ConfigError, InvalidConfig};
use crate::controller::{EpsilonSource, ScalarController, ScalarControllerConfig};
use crate::estimator::{
    ident_events, IdentChannel, IdentInput, PassThroughEstimator, PassThroughEstimatorConfig,
};
use crate::ident::{BuildError, EpsilonEstimator, EpsilonStatus};
use crate::plant::{ScalarPlant, ScalarPlantConfig};
use crate::sensors::{SensorSet, SensorSetConfig};
use aeroloop_schemas::{
    estimate_flags, event_code, severity, ActuatorCommand, ControllerTelemetry, Estimate, Event,
    FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore, SurfacePositions, Topic, MAX_PARAMS,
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
}

impl PlantNode {
    /// A plant node, or every problem of `config`.
    pub fn new(config: &ScalarPlantConfig) -> Result<Self, InvalidConfig> {
        Ok(PlantNode {
            core: ScalarPlant::new(config)?,
            u: 0.0,
            started: false,
            sensors: None,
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

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        if let Some(&u) = inputs
            .surfaces
            .as_ref()
            .and_then(|s| s.effective_values().first())
        {
            self.u = u;
        }
        let x = if self.started {
            self.core.step(self.u, time.t - time.dt, time.dt)
        } else {
            self.started = true;
            self.core.state()
        };
        multi::publish_measured(&mut self.sensors, time.t, &[x], outputs);
    }
}

/// The estimator as a node: `inputs.sensors` → `outputs.estimate`, same values; with an ε
/// estimator configured, also ε̂ in `params[0]` (its gain R in `param_variance[0]`, `ψ²` in
/// `excitation`); with identification channels, their `θ̂` one after the other in `params`, the
/// covariance diagonals in `param_variance`, the smallest excitation `φᵀFφ` of the frame in
/// `excitation`, and in `estimate_flags` the OR of the channels' flags plus each channel's own
/// ill-conditioned and unstable bits keyed by its parameter offset (layout:
/// [`crate::estimator::ident_flags`]).
///
/// Contract: no sensors released yet: no output. The ε estimator learns from surface 0's
/// position `u` and rate `u̇` (the actuator's output of the previous frame) and the command `u_c`
/// it followed (the controller's last command released by then), over `time.dt`; until both are
/// released it publishes its initial ε̂ and flags the estimate unexcited. An identification
/// channel takes `y(t+1)` from this frame's sensors and `u(t)` from the command or surfaces its
/// lag-1 links released (see [`crate::estimator`] for the alignment); its sample time is this
/// node's period. A refused (non-finite or missing) sample raises
/// [`event_code::INPUT_REJECTED`], a channel turning ill-conditioned or unstable
/// [`ident_events::ILL_CONDITIONED`] or [`ident_events::UNSTABLE_MODEL`] — each when the
/// condition starts.
#[derive(Debug, Clone, Default)]
pub struct EstimatorNode {
    core: PassThroughEstimator,
    epsilon: Option<EpsilonEstimator>,
    channels: Vec<IdentChannel>,
}

impl EstimatorNode {
    /// An estimator node, or every problem of `config`.
    pub fn new(config: &PassThroughEstimatorConfig) -> Result<Self, InvalidConfig> {
        let errors = config.validate();
        if !errors.is_empty() {
            return Err(InvalidConfig { errors });
        }
        let epsilon = match &config.epsilon {
            Some(c) => Some(EpsilonEstimator::new(c).map_err(|e| {
                match e {
                    BuildError::InvalidConfig(errors) => InvalidConfig {
                        errors: errors
                            .errors
                            .into_iter()
                            .map(|e| e.within("epsilon"))
                            .collect(),
                    },
                    other => InvalidConfig {
                        errors: vec![ConfigError::new("epsilon", other.to_string())],
                    },
                }
            })?),
            None => None,
        };
        let mut channels = Vec::with_capacity(config.ident.len());
        for (i, c) in config.ident.iter().enumerate() {
            channels.push(IdentChannel::new(c).map_err(|errors| {
                InvalidConfig {
                    errors: errors
                        .into_iter()
                        .map(|e| e.within(&format!("ident[{i}]")))
                        .collect(),
                }
            })?);
        }
        Ok(EstimatorNode {
            core: PassThroughEstimator::new(config),
            epsilon,
            channels,
        })
    }

    /// Steps every identification channel and writes their results into `est`.
    fn identify(
        &mut self,
        time: &FrameTime,
        inputs: &Inputs,
        est: &mut Estimate,
        outputs: &mut Outputs,
    ) {
        use crate::estimator::ident_flags;
        let sensors = inputs.sensors.as_ref();
        let (mut theta, mut variance) = ([0.0; MAX_PARAMS], [0.0; MAX_PARAMS]);
        let (mut n, mut flags, mut excitation) = (0usize, 0u32, f64::INFINITY);
        for (i, ch) in self.channels.iter_mut().enumerate() {
            let c = ch.config();
            let y = sensors
                .and_then(|s| s.values().get(c.output).copied())
                .unwrap_or(f64::NAN);
            let u = match c.input {
                IdentInput::Command => inputs
                    .command
                    .as_ref()
                    .map(|s| s.values().get(c.input_index).copied().unwrap_or(f64::NAN)),
                IdentInput::Surface => inputs
                    .surfaces
                    .as_ref()
                    .map(|s| s.values().get(c.input_index).copied().unwrap_or(f64::NAN)),
            };
            let input_topic = match c.input {
                IdentInput::Command => Topic::ActuatorCommand,
                IdentInput::Surface => Topic::SurfacePositions,
            };
            let y_bad = !y.is_finite();
            let s = ch.step(y, u, time.dt);
            let p = ch.theta().len();
            theta[n..n + p].copy_from_slice(ch.theta());
            variance[n..n + p].copy_from_slice(ch.variance());
            flags |= s.flags;
            // This channel's own condition, keyed by its parameter offset `n`.
            if s.flags & ident_flags::ILL_CONDITIONED != 0 {
                flags |= ident_flags::ill_conditioned_at(n);
            }
            if s.flags & ident_flags::UNSTABLE_MODEL != 0 {
                flags |= ident_flags::unstable_model_at(n);
            }
            n += p;
            excitation = excitation.min(s.excitation);
            if s.rejected_started {
                let topic = if y_bad { Topic::Sensors } else { input_topic };
                outputs.events.push(node_event(
                    NodeRole::Estimator,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    f64::from(topic as u16),
                    "ident: sample refused",
                ));
            }
            if s.ill_conditioned_started {
                let cond = s.update.map_or(0.0, |u| u.condition);
                outputs.events.push(node_event(
                    NodeRole::Estimator,
                    severity::WARNING,
                    ident_events::ILL_CONDITIONED,
                    if cond.is_finite() {
                        cond.min(1e300)
                    } else {
                        1e300
                    },
                    "ident: ill-conditioned",
                ));
            }
            if s.unstable_started {
                outputs.events.push(node_event(
                    NodeRole::Estimator,
                    severity::WARNING,
                    ident_events::UNSTABLE_MODEL,
                    i as f64,
                    "ident: unstable model",
                ));
            }
        }
        if est.set_params(&theta[..n], &variance[..n]).is_err() {
            return;
        }
        est.excitation = if excitation.is_finite() {
            excitation
        } else {
            0.0
        };
        est.estimate_flags = flags;
    }
}

/// An event with its header's source set (the shell stamps the rest).
pub(crate) fn node_event(
    role: NodeRole,
    severity: u16,
    code: u32,
    value: f64,
    text: &str,
) -> Event {
    let mut e = Event::new(severity, code, value, text);
    e.header = Event::blank(role).header;
    e
}

impl StepCore for EstimatorNode {
    fn role(&self) -> NodeRole {
        NodeRole::Estimator
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let Some(sensors) = inputs.sensors.as_ref() else {
            return;
        };
        let mut est = Estimate::blank(NodeRole::Estimator);
        if est.set(self.core.step(sensors.values())).is_err() {
            return;
        }
        if let Some(eps) = self.epsilon.as_mut() {
            let surface = inputs
                .surfaces
                .as_ref()
                .and_then(|s| Some((*s.values().first()?, s.rate[0])));
            let command = inputs
                .command
                .as_ref()
                .and_then(|c| c.values().first().copied());
            let (value, gain, excitation, flags) = match (surface, command) {
                (Some((u, u_dot)), Some(u_c)) => {
                    let step = eps.step(u, u_c, u_dot, time.dt);
                    let mut flags = 0;
                    if step.unexcited {
                        flags |= estimate_flags::UNEXCITED;
                    }
                    if step.status == EpsilonStatus::RejectedNonFinite {
                        flags |= estimate_flags::REJECTED;
                    }
                    if step.projected {
                        flags |= estimate_flags::BOUNDED;
                    }
                    let excitation = if step.excitation.is_finite() {
                        step.excitation
                    } else {
                        0.0
                    };
                    (step.epsilon, step.gain, excitation, flags)
                }
                _ => (eps.epsilon(), eps.gain(), 0.0, estimate_flags::UNEXCITED),
            };
            if est.set_params(&[value], &[gain]).is_err() {
                return;
            }
            est.excitation = excitation;
            est.estimate_flags = flags;
        }
        if !self.channels.is_empty() {
            self.identify(time, inputs, &mut est, outputs);
        }
        outputs.estimate = Some(est);
    }
}

/// The scalar adaptive controller as a node: `inputs.estimate` (state 0) → `outputs.command`
/// (surface 0) and `outputs.telemetry`.
///
/// Contract: no estimate released yet (or an empty one): no output, no adaptation. At every later
/// step the weights and reference model first advance over `time.dt` (with the error of the
/// previous step), then the command at `time.t` is computed. A non-finite command is not output:
/// an [`event_code::OUTPUT_NON_FINITE`] event is raised instead (the actuator holds the last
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
        let out = self.core.command(x, time.t);
        if !out.u_c.is_finite() {
            let mut ev = Event::new(
                severity::ERROR,
                event_code::OUTPUT_NON_FINITE,
                0.0,
                "controller u_c non-finite",
            );
            ev.header = Event::blank(NodeRole::Controller).header;
            outputs.events.push(ev);
            return;
        }
        let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
        if cmd.set(&[out.u_c]).is_ok() {
            outputs.command = Some(cmd);
        }
        let mut tel = ControllerTelemetry::blank(NodeRole::Controller);
        tel.len = 1;
        tel.r_len = 1;
        tel.x_m[0] = out.x_m;
        tel.e[0] = out.e;
        tel.r[0] = out.r;
        tel.theta_norm = out.theta_norm;
        tel.u_ad_norm = out.u_ad_norm;
        tel.adaptation_on = 1;
        outputs.telemetry = Some(tel);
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
}

impl ActuatorNode {
    /// An actuator node, or every problem of `config`.
    pub fn new(config: &FirstOrderActuatorConfig) -> Result<Self, InvalidConfig> {
        let core = FirstOrderActuator::new(config)?;
        Ok(ActuatorNode {
            u_c: core.initial_position(),
            core,
            started: false,
        })
    }
}

impl StepCore for ActuatorNode {
    fn role(&self) -> NodeRole {
        NodeRole::Actuator
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let (position, rate) = if self.started {
            let s = self.core.step(self.u_c, time.dt);
            (s.position, s.rate)
        } else {
            self.started = true;
            (self.core.position(), 0.0)
        };
        if let Some(&u_c) = inputs.command.as_ref().and_then(|c| c.values().first()) {
            self.u_c = u_c;
        }
        let mut s = SurfacePositions::blank(NodeRole::Actuator);
        if s.set(&[position], &[rate]).is_ok() {
            outputs.surfaces = Some(s);
        }
    }
}

mod anti_windup;
mod f16;
mod l1;
mod miac;
mod multi;
mod state_loop;
pub use anti_windup::{AntiWindupNode, AntiWindupNodeConfig};
pub use f16::{F16PlantConfig, F16PlantNode};
pub use l1::{L1Node, L1NodeConfig};
pub use miac::{MiacNode, MiacNodeConfig};
pub use multi::{
    AirDataIndices, InnerLoopNode, InnerLoopNodeConfig, LinearPlantNode, PilotInput, PilotShape,
    SurfaceSetNode,
};
pub use state_loop::{StateLoopNode, StateLoopNodeConfig};

#[cfg(test)]
mod tests;
