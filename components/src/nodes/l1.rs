//! Study 002's L1 adaptive controller as the controller node (STUB: being written; refused at `check` until done).
use crate::config::{ConfigError, InvalidConfig};
use aeroloop_schemas::{FrameTime, Inputs, NodeRole, Outputs, StepCore};
use serde::{Deserialize, Serialize};

/// The node's config (`[controller] kind = "l1"`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct L1NodeConfig {}

impl L1NodeConfig {
    /// Every problem of this config for a controller running every `period_s` seconds.
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let _ = period_s;
        vec![ConfigError::new("kind", "\"l1\" is not implemented yet")]
    }
}

/// The node.
#[derive(Debug, Clone)]
pub struct L1Node {}

impl L1Node {
    /// A node running every `period_s` seconds, or every problem of `config`.
    pub fn new(config: &L1NodeConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let errors = config.validate(period_s);
        if !errors.is_empty() {
            return Err(InvalidConfig { errors });
        }
        Ok(L1Node {})
    }
}

impl StepCore for L1Node {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, _time: &FrameTime, _inputs: &Inputs, _outputs: &mut Outputs) {}
}
