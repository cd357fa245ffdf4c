//! The full-state loop (LQR with integral action or fixed state feedback, its closed loop as the
//! reference model, optional adaptive augmentation) as the controller node:
//! `[controller] kind = "state_loop"`.
//!
//! Same conventions as the inner-loop node: the states are picked from the estimate by index,
//! the references come from a pilot schedule, no estimate yet means no output, a non-finite
//! command is withheld with an event, and adaptation tripping off raises one event.
use super::common::{estimate_states, norm, publish_command, publish_telemetry, PilotInput};
use crate::adaptive::{
    AugmentationConfig, SlowActuatorLawInput, StateBaselineConfig, StateLoopConfig,
    StateLoopController,
};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use aeroloop_schemas::{
    ControllerTelemetry, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore, MAX_PARAMS,
    MAX_STATES, MAX_SURFACES,
};
use serde::{Deserialize, Serialize};

/// The node's config.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StateLoopNodeConfig {
    /// Estimate entries of the plant state `x`, in the design plant's order.
    pub state_indices: Vec<usize>,
    /// Pilot inputs; `axis` is the reference input (`0..p`).
    #[serde(default)]
    pub pilot: Vec<PilotInput>,
    /// The baseline.
    pub baseline: StateBaselineConfig,
    /// The adaptive augmentation; absent: the baseline alone.
    #[serde(default)]
    pub augmentation: Option<AugmentationConfig>,
    /// For `baseline.kind = "slow_actuator"`: inputs whose slowness ε is taken from the
    /// estimator's identified parameters (study 001's online ε̂), e.g.
    /// `[{ input = 0, param = 0 }]`; the configured `epsilon` holds until a valid estimate comes.
    #[serde(default)]
    pub epsilon_estimates: Vec<EpsilonEstimate>,
}

/// One input's ε̂: which estimate parameter carries it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct EpsilonEstimate {
    /// The command input (`0..m`).
    pub input: usize,
    /// The entry of the estimate's `params`.
    pub param: usize,
}

impl StateLoopNodeConfig {
    /// The loop the node steps, as its config (for `aeroloop design`'s Γ·T check).
    #[must_use]
    pub fn loop_config(&self) -> StateLoopConfig {
        StateLoopConfig {
            baseline: self.baseline.clone(),
            augmentation: self.augmentation.clone(),
        }
    }

    /// Every problem of this config for a controller running every `period_s` seconds.
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let loop_errors = self.loop_config().validate(period_s);
        let loop_ok = loop_errors.is_empty();
        c.nested("", loop_errors);
        if !loop_ok {
            return c.finish();
        }
        let Ok(core) = StateLoopController::new(&self.loop_config(), period_s) else {
            return c.finish();
        };
        if self.state_indices.len() != core.states() {
            c.fail(
                "state_indices",
                &format!(
                    "has {} entries, the design plant {} states",
                    self.state_indices.len(),
                    core.states()
                ),
            );
        }
        if let Some(i) = self.state_indices.iter().find(|i| **i >= MAX_STATES) {
            c.fail(
                "state_indices",
                &format!("index {i} is beyond an estimate's {MAX_STATES} entries"),
            );
        }
        if core.states() > MAX_STATES {
            c.fail(
                "state_indices",
                &format!(
                    "the design plant has {} states, an estimate holds {MAX_STATES}",
                    core.states()
                ),
            );
        }
        if core.references() > MAX_STATES {
            c.fail(
                "baseline",
                &format!(
                    "has {} reference inputs, the node carries at most {MAX_STATES}",
                    core.references()
                ),
            );
        }
        if core.inputs() > MAX_SURFACES {
            c.fail(
                "baseline",
                &format!(
                    "commands {} inputs, a command sample holds {MAX_SURFACES}",
                    core.inputs()
                ),
            );
        }
        for (i, e) in self.epsilon_estimates.iter().enumerate() {
            if core.epsilon(0).is_none() {
                c.fail(
                    &format!("epsilon_estimates[{i}]"),
                    "only the slow_actuator baseline uses ε",
                );
                break;
            }
            if e.input >= core.inputs() {
                c.fail(
                    &format!("epsilon_estimates[{i}].input"),
                    &format!(
                        "input {} does not exist (the loop has {})",
                        e.input,
                        core.inputs()
                    ),
                );
            }
            if e.param >= MAX_PARAMS {
                c.fail(
                    &format!("epsilon_estimates[{i}].param"),
                    &format!("parameter {} is beyond an estimate's {MAX_PARAMS}", e.param),
                );
            }
        }
        if !self.epsilon_estimates.is_empty() {
            if let StateBaselineConfig::SlowActuator(slow) = &self.baseline {
                if slow.law_input_gain == SlowActuatorLawInput::B1 {
                    c.fail(
                        "epsilon_estimates",
                        "cannot be used with law_input_gain = \"b1\": the law's B₁ = A⁻¹ B ε Λ would move with ε̂ (use \"b\")",
                    );
                }
            }
        }
        let references = core.references();
        PilotInput::check_schedule(&mut c, "pilot", &self.pilot, references, |axis| {
            format!("reference {axis} does not exist (the loop has {references})")
        });
        c.finish()
    }
}

/// The node. Telemetry: `x_m` and `e` (the reference state and the error, `ξ` appended for
/// LQR), the references as `r`, ‖Θ‖, ‖u_ad‖, adaptation on.
#[derive(Debug, Clone)]
pub struct StateLoopNode {
    core: StateLoopController,
    config: StateLoopNodeConfig,
    was_active: bool,
}

impl StateLoopNode {
    /// A node running every `period_s` seconds, or every problem of `config`.
    pub fn new(config: &StateLoopNodeConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        into_result(config.validate(period_s))?;
        Ok(StateLoopNode {
            core: StateLoopController::new(&config.loop_config(), period_s)?,
            config: config.clone(),
            was_active: false,
        })
    }

    /// The controller core it steps (for `aeroloop design`).
    #[must_use]
    pub fn core(&self) -> &StateLoopController {
        &self.core
    }
}

impl StepCore for StateLoopNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let n = self.config.state_indices.len();
        let mut x = [0.0; MAX_STATES];
        let Some(est) = estimate_states(inputs, &self.config.state_indices, &mut x, outputs) else {
            return;
        };
        for e in &self.config.epsilon_estimates {
            // A missing or non-positive ε̂ keeps the last ε (`set_epsilon` refuses it).
            if let Some(&eps) = est.parameters().get(e.param) {
                let _ = self.core.set_epsilon(e.input, eps);
            }
        }
        let p = self.core.references().min(MAX_STATES);
        let mut r = [0.0; MAX_STATES];
        PilotInput::sum_into(&self.config.pilot, time.t, &mut r);
        let Ok(out) = self.core.step(time.t, &x[..n], &r[..p]) else {
            return;
        };
        let Some(weight_norm) = publish_command(
            outputs,
            self.core.command(),
            out.command_finite,
            out.adaptation,
            &mut self.was_active,
            "state loop u non-finite",
        ) else {
            return;
        };
        let mut tel = ControllerTelemetry::blank(NodeRole::Controller);
        let x_m = self.core.reference_state();
        let e = self.core.error();
        let ne = x_m.len().min(MAX_STATES);
        tel.len = ne as u32;
        tel.x_m[..ne].copy_from_slice(&x_m[..ne]);
        tel.e[..ne].copy_from_slice(&e[..ne]);
        let nr = p.min(MAX_SURFACES);
        publish_telemetry(
            outputs,
            tel,
            &r[..nr],
            weight_norm,
            norm(self.core.u_ad()),
            self.was_active,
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
