//! Study 004's model identification adaptive controller (R-S-T / GPC redesigned from the estimate) as the controller node (STUB: being written; refused at `check` until done).
use crate::config::{ConfigError, InvalidConfig};
use aeroloop_schemas::{FrameTime, Inputs, NodeRole, Outputs, StepCore};
use serde::{Deserialize, Serialize};

/// The node's config (`[controller] kind = "miac"`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MiacNodeConfig {}

impl MiacNodeConfig {
    /// Every problem of this config for a controller running every `period_s` seconds.
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let _ = period_s;
        vec![ConfigError::new("kind", "\"miac\" is not implemented yet")]
    }
}

/// The node.
#[derive(Debug, Clone)]
pub struct MiacNode {}

impl MiacNode {
    /// A node running every `period_s` seconds, or every problem of `config`.
    pub fn new(config: &MiacNodeConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let errors = config.validate(period_s);
        if !errors.is_empty() {
            return Err(InvalidConfig { errors });
        }
        Ok(MiacNode {})
    }
}

impl StepCore for MiacNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, _time: &FrameTime, _inputs: &Inputs, _outputs: &mut Outputs) {}
}
