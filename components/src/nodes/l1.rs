//! Study 002's L1 adaptive controller as the controller node: the estimate in (the measured
//! states picked by index), the command `z_c` from a schedule of steps and doublets, the surface
//! commands `u = u_L + u_ad` and telemetry out.
//!
//! Why a thin adapter: everything that can be tested without samples lives in the core
//! ([`crate::adaptive::l1::L1Controller`]); this file only decides which estimate entry is which
//! state, what the command is at `t`, and what goes into the telemetry sample.
use super::common::{
    adaptation_off, command_non_finite, estimate_states, norm, publish_telemetry, send_command,
    PilotInput,
};
use crate::adaptive::l1::{L1Config, L1Controller, L1TelemetryKind};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use aeroloop_schemas::{
    ControllerTelemetry, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore, MAX_STATES,
    MAX_SURFACES,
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
/// estimate too short for `state_indices`: no output, an [`event_code::INPUT_REJECTED`](aeroloop_schemas::event_code::INPUT_REJECTED) event. A
/// non-finite command is withheld with an [`event_code::OUTPUT_NON_FINITE`](aeroloop_schemas::event_code::OUTPUT_NON_FINITE) event; adaptation
/// tripping off raises [`event_code::ADAPTATION_OFF`](aeroloop_schemas::event_code::ADAPTATION_OFF) once. Telemetry: `x_m` and `e` over the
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
        into_result(config.validate(period_s))?;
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
        let (_, m, q, np) = self.core.dimensions();
        let mut x = [0.0; MAX_STATES];
        if estimate_states(inputs, &self.indices, &mut x, outputs).is_none() {
            return;
        }
        let mut z = [0.0; MAX_SURFACES];
        PilotInput::sum_into(&self.reference, time.t, &mut z);
        let Ok(out) = self.core.step(time.t, &x[..np], &z[..q]) else {
            return;
        };
        if out.status.diverged {
            adaptation_off(outputs, out.status.weight_norm);
        }
        if !out.command_finite {
            command_non_finite(outputs, "l1 u non-finite");
            return;
        }
        if !send_command(outputs, &self.core.command()[..m]) {
            return;
        }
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
        publish_telemetry(
            outputs,
            tel,
            &z[..q],
            out.status.weight_norm,
            norm(self.core.u_ad()),
            out.status.active,
        );
    }

    /// The backup law: the baseline, adaptation off for good.
    fn fall_back(&mut self) -> bool {
        self.core.switch_off();
        true
    }
}
