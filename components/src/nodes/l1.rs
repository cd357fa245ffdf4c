//! Study 002's L1 adaptive controller as the controller node: the estimate in (the measured
//! states picked by index), the command `z_c` from a schedule of steps and doublets, the surface
//! commands `u = u_L + u_ad` and telemetry out.
//!
//! Why a thin adapter: everything that can be tested without samples lives in the core
//! ([`crate::adaptive::l1::L1Controller`]); this file only decides which estimate entry is which
//! state, what the command is at `t`, and what goes into the telemetry sample.
use super::multi::PilotInput;
use super::node_event;
use crate::adaptive::l1::{L1Config, L1Controller, L1TelemetryKind};
use crate::config::{Checks, ConfigError, InvalidConfig};
use aeroloop_schemas::{
    event_code, severity, ActuatorCommand, ControllerTelemetry, FrameTime, Inputs, NodeRole,
    Outputs, Sample, StepCore, MAX_STATES, MAX_SURFACES,
};
use serde::{Deserialize, Serialize};

/// The node's config (`[controller] kind = "l1"`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct L1NodeConfig {
    /// The controller.
    pub l1: L1Config,
    /// Estimate entries of the measured states `x_p`, in order (`measured_states` of them).
    pub state_indices: Vec<usize>,
    /// The command `z_c`: steps and doublets, `axis` indexing the commands (columns of `b2`).
    #[serde(default)]
    pub reference: Vec<PilotInput>,
    /// What the telemetry carries (default the reference model).
    #[serde(default)]
    pub telemetry: L1TelemetryKind,
}

impl L1NodeConfig {
    /// Every problem of this config for a controller running every `period_s` seconds.
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let inner = self.l1.validate(period_s);
        let inner_ok = inner.is_empty();
        c.nested("l1", inner);
        let n = self.l1.a.len();
        let m = self.l1.b1.first().map_or(0, Vec::len);
        let q = self.l1.b2.first().map_or(0, Vec::len);
        let np = self.l1.measured_states.unwrap_or(n);
        if inner_ok {
            if self.state_indices.len() != np {
                c.fail(
                    "state_indices",
                    &format!(
                        "has {} entries for {np} measured states",
                        self.state_indices.len()
                    ),
                );
            }
            if np > MAX_STATES {
                c.fail(
                    "l1.measured_states",
                    &format!("{np} exceed a telemetry sample's {MAX_STATES}"),
                );
            }
            if m > MAX_SURFACES {
                c.fail(
                    "l1.b1",
                    &format!("{m} inputs exceed a command's {MAX_SURFACES}"),
                );
            }
            if q > MAX_SURFACES {
                c.fail(
                    "l1.b2",
                    &format!("{q} commands exceed a telemetry sample's {MAX_SURFACES}"),
                );
            }
        }
        for (i, &idx) in self.state_indices.iter().enumerate() {
            if idx >= MAX_STATES {
                c.fail(
                    &format!("state_indices[{i}]"),
                    &format!("index {idx} is beyond an estimate's {MAX_STATES} entries"),
                );
            }
        }
        PilotInput::check_schedule(&mut c, "reference", &self.reference, q, |axis| {
            format!("command {axis} does not exist (b2 has {q} columns)")
        });
        c.finish()
    }
}

/// The L1 controller node.
///
/// Contract: runs every `period_s` (the controller's rate group). No estimate yet: no output. An
/// estimate too short for `state_indices`: no output, an [`event_code::INPUT_REJECTED`] event. A
/// non-finite command is withheld with an [`event_code::OUTPUT_NON_FINITE`] event; adaptation
/// tripping off raises [`event_code::ADAPTATION_OFF`] once. Telemetry: `x_m` and `e` over the
/// measured states (see [`L1TelemetryKind`]), `r = z_c`, `theta_norm` the norm of every
/// estimate (`ω̂ − ω̂(0)`, `θ̂`, `σ̂`, `k̂_x`, `k̂_z`), `‖u_ad‖`, adaptation on.
#[derive(Debug, Clone)]
pub struct L1Node {
    core: L1Controller,
    indices: Vec<usize>,
    reference: Vec<PilotInput>,
    telemetry: L1TelemetryKind,
}

impl L1Node {
    /// A node running every `period_s` seconds, or every problem of `config`.
    pub fn new(config: &L1NodeConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let errors = config.validate(period_s);
        if !errors.is_empty() {
            return Err(InvalidConfig { errors });
        }
        let core = L1Controller::new(&config.l1, period_s).map_err(|e| InvalidConfig {
            errors: e.errors.into_iter().map(|e| e.within("l1")).collect(),
        })?;
        Ok(L1Node {
            core,
            indices: config.state_indices.clone(),
            reference: config.reference.clone(),
            telemetry: config.telemetry,
        })
    }

    /// The core.
    #[must_use]
    pub fn core(&self) -> &L1Controller {
        &self.core
    }
}

impl StepCore for L1Node {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let Some(est) = inputs.estimate.as_ref() else {
            return;
        };
        let values = est.values();
        let (_, m, q, np) = self.core.dimensions();
        let mut x = [0.0; MAX_STATES];
        for (slot, &i) in x.iter_mut().zip(&self.indices) {
            match values.get(i) {
                Some(v) => *slot = *v,
                None => {
                    outputs.events.push(node_event(
                        NodeRole::Controller,
                        severity::WARNING,
                        event_code::INPUT_REJECTED,
                        values.len() as f64,
                        "estimate too short",
                    ));
                    return;
                }
            }
        }
        let mut z = [0.0; MAX_SURFACES];
        PilotInput::sum_into(&self.reference, time.t, &mut z);
        let Ok(out) = self.core.step(time.t, &x[..np], &z[..q]) else {
            return;
        };
        if out.status.diverged {
            outputs.events.push(node_event(
                NodeRole::Controller,
                severity::WARNING,
                event_code::ADAPTATION_OFF,
                out.status.weight_norm,
                "adaptation off: divergence",
            ));
        }
        if !out.command_finite {
            outputs.events.push(node_event(
                NodeRole::Controller,
                severity::ERROR,
                event_code::OUTPUT_NON_FINITE,
                0.0,
                "l1 u non-finite",
            ));
            return;
        }
        let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
        if cmd.set(&self.core.command()[..m]).is_err() {
            return;
        }
        outputs.command = Some(cmd);
        let mut tel = ControllerTelemetry::blank(NodeRole::Controller);
        let shown = match self.telemetry {
            L1TelemetryKind::Reference => self.core.reference(),
            L1TelemetryKind::Predictor => self.core.predictor(),
        };
        tel.len = np as u32;
        for i in 0..np {
            tel.x_m[i] = shown[i];
            tel.e[i] = shown[i] - x[i];
        }
        tel.r_len = q as u32;
        tel.r[..q].copy_from_slice(&z[..q]);
        tel.theta_norm = out.status.weight_norm;
        tel.u_ad_norm = self.core.u_ad().iter().map(|v| v * v).sum::<f64>().sqrt();
        tel.adaptation_on = u32::from(out.status.active);
        outputs.telemetry = Some(tel);
    }
}
