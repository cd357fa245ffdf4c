//! The pass-through estimator: the estimate is the measured state.
//!
//! Why a block that does nothing: the loop's shape (plant → estimator → controller) and its
//! links, delays and logs are fixed now, so that the real estimators of the studies (the RLS
//! estimate of ε in study 001, filters for noisy sensors) replace this one without touching the
//! wiring.
use crate::config::ConfigError;
use aeroloop_schemas::MAX_STATES;
use serde::{Deserialize, Serialize};

/// The estimator's config: the state estimate is the measurement; optionally the node also
/// identifies the actuator slowness ε online (`[estimator.epsilon]`, study 001 eqs. 96–97) and
/// publishes ε̂ as `params[0]` of its estimate. The table is typed, so a misspelt key is an error.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PassThroughEstimatorConfig {
    /// The online ε estimator, from surface 0's position and rate and the command it followed.
    #[serde(default)]
    pub epsilon: Option<crate::ident::EpsilonEstimatorConfig>,
}

impl PassThroughEstimatorConfig {
    /// Every problem of this config.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        self.epsilon
            .as_ref()
            .map(|e| {
                e.validate()
                    .into_iter()
                    .map(|err| err.within("epsilon"))
                    .collect()
            })
            .unwrap_or_default()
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
        let mut e = PassThroughEstimator::new(&PassThroughEstimatorConfig::default());
        assert_eq!(e.step(&[1.0, -2.0]), &[1.0, -2.0]);
        assert_eq!(e.step(&[3.0; MAX_STATES + 2]).len(), MAX_STATES);
        assert!(toml::from_str::<PassThroughEstimatorConfig>("gain = 1").is_err());
    }
}
