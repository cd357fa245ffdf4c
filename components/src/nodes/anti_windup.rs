//! Study 003's anti-windup MRAC (Karason & Annaswamy) as the controller node (STUB: being written; refused at `check` until done).
use crate::config::{ConfigError, InvalidConfig};
use aeroloop_schemas::{FrameTime, Inputs, NodeRole, Outputs, StepCore};
use serde::{Deserialize, Serialize};

/// The node's config (`[controller] kind = "anti_windup"`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AntiWindupNodeConfig {}

impl AntiWindupNodeConfig {
    /// Every problem of this config for a controller running every `period_s` seconds.
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let _ = period_s;
        vec![ConfigError::new("kind", "\"anti_windup\" is not implemented yet")]
    }
}

/// The node.
#[derive(Debug, Clone)]
pub struct AntiWindupNode {}

impl AntiWindupNode {
    /// A node running every `period_s` seconds, or every problem of `config`.
    pub fn new(config: &AntiWindupNodeConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let errors = config.validate(period_s);
        if !errors.is_empty() {
            return Err(InvalidConfig { errors });
        }
        Ok(AntiWindupNode {})
    }
}

impl StepCore for AntiWindupNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, _time: &FrameTime, _inputs: &Inputs, _outputs: &mut Outputs) {}
}
