//! The Stevens & Lewis F-16 as the plant node (STUB: being written; refused at `check` until done).
use crate::config::{ConfigError, InvalidConfig};
use crate::sensors::SensorSetConfig;
use aeroloop_schemas::{FrameTime, Inputs, NodeRole, Outputs, StepCore};
use serde::{Deserialize, Serialize};

/// The plant's config (`[plant] kind = "f16"`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct F16PlantConfig {}

impl F16PlantConfig {
    /// Every problem of this config.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        vec![ConfigError::new("kind", "\"f16\" is not implemented yet")]
    }

    /// The names of the published outputs, in order (what `[sensors]` sources refer to).
    #[must_use]
    pub fn output_names(&self) -> Vec<String> {
        Vec::new()
    }
}

/// The node.
#[derive(Debug, Clone)]
pub struct F16PlantNode {}

impl F16PlantNode {
    /// A plant node, or every problem of `config`.
    pub fn new(config: &F16PlantConfig) -> Result<Self, InvalidConfig> {
        let errors = config.validate();
        if !errors.is_empty() {
            return Err(InvalidConfig { errors });
        }
        Ok(F16PlantNode {})
    }

    /// Measures the outputs through `config`'s sensors instead of publishing them exactly.
    pub fn with_sensors(self, config: &SensorSetConfig) -> Result<Self, InvalidConfig> {
        let _ = config;
        Ok(self)
    }
}

impl StepCore for F16PlantNode {
    fn role(&self) -> NodeRole {
        NodeRole::Plant
    }

    fn step(&mut self, _time: &FrameTime, _inputs: &Inputs, _outputs: &mut Outputs) {}
}
