//! The pass-through estimator: the estimate is the measured state.
//!
//! Why a block that does nothing: the loop's shape (plant → estimator → controller) and its
//! links, delays and logs are fixed now, so that the real estimators of the studies (the RLS
//! estimate of ε in study 001, filters for noisy sensors) replace this one without touching the
//! wiring.
use crate::config::ConfigError;
use aeroloop_schemas::MAX_STATES;
use serde::{Deserialize, Serialize};

/// The pass-through estimator has no parameters; the empty table is still typed, so that a
/// misspelt key is an error.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PassThroughEstimatorConfig {}

impl PassThroughEstimatorConfig {
    /// Every problem of this config: there can be none.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        Vec::new()
    }
}

/// Estimate = measurement: `x̂ = y`.
///
/// Call contract: [`PassThroughEstimator::step`]`(y)` copies at most [`MAX_STATES`] measurements
/// (the rest are dropped) into the estimator's buffer and returns them. No allocation, no clock.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct PassThroughEstimator {
    x: [f64; MAX_STATES],
    len: usize,
}

impl PassThroughEstimator {
    /// A pass-through estimator.
    #[must_use]
    pub fn new(_config: &PassThroughEstimatorConfig) -> Self {
        Self::default()
    }

    /// The estimate for the measurements `y`.
    #[must_use]
    pub fn step(&mut self, y: &[f64]) -> &[f64] {
        self.len = y.len().min(MAX_STATES);
        self.x[..self.len].copy_from_slice(&y[..self.len]);
        &self.x[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimate_is_the_measurement() {
        let mut e = PassThroughEstimator::new(&PassThroughEstimatorConfig {});
        assert_eq!(e.step(&[1.0, -2.0]), &[1.0, -2.0]);
        assert_eq!(e.step(&[3.0; MAX_STATES + 2]).len(), MAX_STATES);
        assert!(toml::from_str::<PassThroughEstimatorConfig>("gain = 1").is_err());
    }
}
