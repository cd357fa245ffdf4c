//! Study 003's anti-windup MRAC (Karason & Annaswamy) as the controller node.
//!
//! Why a node of its own rather than an option of the inner loop: the law adapts the whole
//! state-feedback gain `K` of `u = Kᵀ [x; r]` (no separate baseline) and needs the controller's
//! model of the actuator limits, which the inner loop does not have. The law itself is
//! [`crate::adaptive::anti_windup::AntiWindupMrac`]; this adapter picks the state entries out of
//! the estimate, builds the reference `r` from pilot inputs, sends `sat(u)` and reports.
use super::common::{
    adaptation_off, command_non_finite, estimate_states, publish_telemetry, send_command,
    PilotInput,
};
use crate::adaptive::anti_windup::{AntiWindupConfig, AntiWindupMrac};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use aeroloop_schemas::{
    ControllerTelemetry, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore, MAX_STATES,
    MAX_SURFACES,
};
use serde::{Deserialize, Serialize};

/// The node's config (`[controller] kind = "anti_windup"`): which estimate entries are the plant
/// state `x_p`, the pilot inputs that make up `r` (`axis` indexes `r`), and the law
/// (`[controller.law]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AntiWindupNodeConfig {
    /// Estimate entries of `x_p`, in the order of the law's states.
    pub state_indices: Vec<usize>,
    /// Pilot inputs summed into `r`.
    #[serde(default)]
    pub pilot: Vec<PilotInput>,
    /// The law.
    pub law: AntiWindupConfig,
}

impl AntiWindupNodeConfig {
    /// Every problem of this config for a controller running every `period_s` seconds.
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.nested("law", self.law.validate(period_s));
        if let Some(n_p) = self.law.plant_states() {
            if n_p > MAX_STATES {
                c.fail(
                    "law.reference.a_m",
                    &format!("{n_p} plant states exceed an estimate's {MAX_STATES} entries"),
                );
            }
            if self.state_indices.len() != n_p {
                c.fail(
                    "state_indices",
                    &format!(
                        "has {} entries but the law has {n_p} plant states",
                        self.state_indices.len()
                    ),
                );
            }
        }
        for &i in &self.state_indices {
            if i >= MAX_STATES {
                c.fail(
                    "state_indices",
                    &format!("index {i} is beyond an estimate's {MAX_STATES} entries"),
                );
            }
        }
        let n_r = self.law.references();
        if n_r > MAX_SURFACES {
            c.fail(
                "law.reference.b_m",
                &format!("{n_r} references exceed the telemetry's {MAX_SURFACES}"),
            );
        }
        if self.law.b.first().map_or(0, Vec::len) > MAX_SURFACES {
            c.fail(
                "law.b",
                &format!("more inputs than a command's {MAX_SURFACES}"),
            );
        }
        PilotInput::check_schedule(&mut c, "pilot", &self.pilot, n_r, |axis| {
            format!("reference {axis} does not exist (the law has {n_r})")
        });
        c.finish()
    }
}

/// The anti-windup MRAC controller node.
///
/// Contract: runs every `period_s` (the law is built for it). No estimate yet: no output. Each
/// step picks `x_p` from the estimate, sums the pilot inputs into `r`, steps the law and sends
/// `sat(u)` (the command after the controller's model of the actuator limits). Telemetry: the
/// plant part of `x_m` and `e = x_m − x` (the library's sign; the law works with `x − x_m`), `r`,
/// `theta_norm = ‖K‖_F`, `u_ad_norm = ‖Δu‖ = ‖sat(u) − u‖`, and whether adaptation ran. The
/// divergence trip raises [`event_code::ADAPTATION_OFF`](aeroloop_schemas::event_code::ADAPTATION_OFF) once; a non-finite command is withheld
/// with [`event_code::OUTPUT_NON_FINITE`](aeroloop_schemas::event_code::OUTPUT_NON_FINITE); an estimate too short for `state_indices` is not used
/// ([`event_code::INPUT_REJECTED`](aeroloop_schemas::event_code::INPUT_REJECTED)).
#[derive(Debug, Clone)]
pub struct AntiWindupNode {
    core: AntiWindupMrac,
    config: AntiWindupNodeConfig,
}

impl AntiWindupNode {
    /// A node running every `period_s` seconds, or every problem of `config`.
    pub fn new(config: &AntiWindupNodeConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        into_result(config.validate(period_s))?;
        let core = AntiWindupMrac::new(&config.law, period_s).map_err(|e| InvalidConfig {
            errors: vec![ConfigError::new("law", e.to_string())],
        })?;
        Ok(AntiWindupNode {
            core,
            config: config.clone(),
        })
    }

    /// The law (for inspection).
    #[must_use]
    pub fn core(&self) -> &AntiWindupMrac {
        &self.core
    }
}

impl StepCore for AntiWindupNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let n_p = self.config.state_indices.len();
        let mut x = [0.0; MAX_STATES];
        if estimate_states(inputs, &self.config.state_indices, &mut x, outputs).is_none() {
            return;
        }
        let n_r = self.core.references();
        let mut r = [0.0; MAX_SURFACES];
        PilotInput::sum_into(&self.config.pilot, time.t, &mut r);
        let Ok(status) = self.core.step(time.t, &x[..n_p], &r[..n_r]) else {
            return;
        };
        if status.diverged {
            adaptation_off(outputs, status.gain_norm);
        }
        let u = self.core.command();
        if u.iter().any(|v| !v.is_finite()) {
            command_non_finite(outputs, "anti-windup u non-finite");
            return;
        }
        if !send_command(outputs, u) {
            return;
        }
        let mut tel = ControllerTelemetry::blank(NodeRole::Controller);
        let (x_m, e) = (self.core.reference_state(), self.core.error());
        tel.len = n_p as u32;
        for i in 0..n_p {
            tel.x_m[i] = x_m[i];
            tel.e[i] = -e[i];
        }
        publish_telemetry(
            outputs,
            tel,
            &r[..n_r],
            status.gain_norm,
            status.delta_u_norm,
            status.active,
        );
    }

    /// The backup law: the baseline, adaptation off for good.
    fn fall_back(&mut self) -> bool {
        self.core.switch_off();
        true
    }
}
