//! The estimator as a node: the pass-through state estimate, with study 001's online ε estimator
//! or study 004's identification channels riding on the same sample.
use super::common::node_event;
use crate::config::{into_result, ConfigError, InvalidConfig};
use crate::estimator::{PassThroughEstimator, PassThroughEstimatorConfig};
use crate::ident::{
    ident_events, ident_flags, BuildError, EpsilonEstimator, EpsilonStatus, IdentChannel,
    IdentInput,
};
use aeroloop_schemas::{
    estimate_flags, event_code, severity, Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample,
    StepCore, Topic, MAX_PARAMS,
};

/// The estimator as a node: `inputs.sensors` → `outputs.estimate`, same values; with an ε
/// estimator configured, also ε̂ in `params[0]` (its gain R in `param_variance[0]`, `ψ²` in
/// `excitation`); with identification channels, their `θ̂` one after the other in `params`, the
/// covariance diagonals in `param_variance`, the smallest excitation `φᵀFφ` of the frame in
/// `excitation`, and in `estimate_flags` the OR of the channels' flags plus each channel's own
/// ill-conditioned and unstable bits keyed by its parameter offset (layout:
/// [`crate::ident::ident_flags`]).
///
/// Contract: no sensors released yet: no output. The ε estimator learns from surface 0's
/// position `u` and rate `u̇` (the actuator's output of the previous frame) and the command `u_c`
/// it followed (the controller's last command released by then), over `time.dt`; until both are
/// released it publishes its initial ε̂ and flags the estimate unexcited. An identification
/// channel takes `y(t+1)` from this frame's sensors and `u(t)` from the command or surfaces its
/// lag-1 links released (see [`crate::ident::IdentChannel`] for the alignment); its sample time is this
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
        into_result(config.validate())?;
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

    /// The node whose estimate is the measurements less `offsets` (the plant's trim, for
    /// [`PassThroughEstimatorConfig::subtract_trim`]).
    #[must_use]
    pub fn with_offsets(mut self, offsets: &[f64]) -> Self {
        self.core = self.core.with_offsets(offsets);
        self
    }

    /// Steps every identification channel and writes their results into `est`.
    fn identify(
        &mut self,
        time: &FrameTime,
        inputs: &Inputs,
        est: &mut Estimate,
        outputs: &mut Outputs,
    ) {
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
            let s = ch.step(time.dt, y, u);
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
                    let step = eps.step(time.dt, u, u_c, u_dot);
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
