//! The estimator block: the state estimate is the measurement, and the node can identify the plant
//! online — study 001's actuator slowness `ε` (`[estimator.epsilon]`) or study 004's SISO ARX
//! channels (`[[estimator.ident]]`).
//!
//! Why the state estimate stays a pass-through: the loop's shape (plant → estimator →
//! controller), its links, delays and logs are fixed, and the identifiers ride on the same sample
//! (`params`, `param_variance`, `excitation`, `estimate_flags`), so a controller that redesigns
//! itself (study 004's MIAC) or adapts to ε̂ (study 001) needs no other wiring.
//!
//! The identifiers themselves live in [`crate::ident`] (the ε estimator,
//! [`IdentChannel`](crate::ident::IdentChannel)); this
//! module holds the pass-through estimate and the config that chooses what rides on it.
use crate::config::{Checks, ConfigError};
use crate::ident::{EpsilonEstimatorConfig, IdentChannelConfig};
use aeroloop_schemas::{MAX_PARAMS, MAX_STATES};
use serde::{Deserialize, Serialize};

/// The estimator's config: the state estimate is the measurement; optionally the node also
/// identifies the actuator slowness ε online (`[estimator.epsilon]`, study 001 eqs. 96–97) and
/// publishes ε̂ as `params[0]`, or identifies SISO ARX channels (`[[estimator.ident]]`, study 004)
/// and publishes their `θ̂` one after the other in `params`. The tables are typed, so a misspelt
/// key is an error.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PassThroughEstimatorConfig {
    /// The online ε estimator, from surface 0's position and rate and the command it followed.
    #[serde(default)]
    pub epsilon: Option<EpsilonEstimatorConfig>,
    /// Identification channels; their parameters fill `params` in this order.
    #[serde(default)]
    pub ident: Vec<IdentChannelConfig>,
    /// The estimate is each measurement's deviation from the plant's trim (an F-16 plant's
    /// trimmed state), so an inner loop reads the `z = [Δα, Δβ, …]` of study 000's Eq. (24) and
    /// can invert the coupling A₁₂ z. The wiring hands the trim to the node
    /// ([`crate::EstimatorNode::with_offsets`]); identification channels still read the
    /// measurements themselves.
    #[serde(default)]
    pub subtract_trim: bool,
}

impl PassThroughEstimatorConfig {
    /// Every problem of this config.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if let Some(e) = &self.epsilon {
            c.nested("epsilon", e.validate());
        }
        for (i, ch) in self.ident.iter().enumerate() {
            c.nested(&format!("ident[{i}]"), ch.validate());
        }
        let total: usize = self.ident.iter().map(IdentChannelConfig::parameters).sum();
        if total > MAX_PARAMS {
            c.fail(
                "ident",
                &format!("the channels have {total} parameters; an estimate holds {MAX_PARAMS}"),
            );
        }
        if self.epsilon.is_some() && !self.ident.is_empty() {
            c.fail(
                "ident",
                "epsilon and ident both publish params: configure one of them",
            );
        }
        c.finish()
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
    /// Subtracted from each measurement (zero: the estimate is the measurement).
    offsets: [f64; MAX_STATES],
}

impl PassThroughEstimator {
    /// A pass-through estimator.
    #[must_use]
    pub fn new(_config: &PassThroughEstimatorConfig) -> Self {
        Self::default()
    }

    /// The estimator with `offsets` subtracted from the measurements (at most [`MAX_STATES`];
    /// measurements past the offsets given are passed as they are).
    #[must_use]
    pub fn with_offsets(mut self, offsets: &[f64]) -> Self {
        let n = offsets.len().min(MAX_STATES);
        self.offsets = [0.0; MAX_STATES];
        self.offsets[..n].copy_from_slice(&offsets[..n]);
        self
    }

    /// The offsets subtracted.
    #[must_use]
    pub fn offsets(&self) -> &[f64; MAX_STATES] {
        &self.offsets
    }

    /// The estimate for the measurements `y`: `y − offsets`.
    #[must_use]
    pub fn step(&mut self, y: &[f64]) -> &[f64] {
        self.len = y.len().min(MAX_STATES);
        for ((x, y), o) in self.x[..self.len].iter_mut().zip(y).zip(&self.offsets) {
            *x = y - o;
        }
        &self.x[..self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ident::{Forgetting, IdentInput};

    #[test]
    fn estimate_is_the_measurement() {
        let mut e = PassThroughEstimator::new(&PassThroughEstimatorConfig::default());
        assert_eq!(e.step(&[1.0, -2.0]), &[1.0, -2.0]);
        let mut d =
            PassThroughEstimator::new(&PassThroughEstimatorConfig::default()).with_offsets(&[0.5]);
        assert_eq!(
            d.step(&[1.0, -2.0]),
            &[0.5, -2.0],
            "the deviation from the offset"
        );
        assert_eq!(e.step(&[3.0; MAX_STATES + 2]).len(), MAX_STATES);
        assert!(toml::from_str::<PassThroughEstimatorConfig>("gain = 1").is_err());
    }

    #[test]
    fn ident_config_parses_with_defaults_and_names_bad_keys() {
        let c: PassThroughEstimatorConfig =
            toml::from_str("[[ident]]\noutput = 1\nna = 2\nnb = 2\n").unwrap();
        let ch = &c.ident[0];
        assert_eq!(
            (ch.input, ch.input_index, ch.delay),
            (IdentInput::Command, 0, 0)
        );
        assert_eq!(
            ch.rls.forgetting,
            Forgetting::Directional {
                mu: 0.99,
                threshold: 0.001
            }
        );
        assert!(c.validate().is_empty());
        assert!(toml::from_str::<PassThroughEstimatorConfig>(
            "[[ident]]\noutput = 1\nna = 2\nnb = 2\nforgeting = 1\n"
        )
        .is_err());
        let bad: PassThroughEstimatorConfig = toml::from_str(
            "[[ident]]\noutput = 99\nna = 5\nnb = 0\ninitial_theta = [1.0]\n\
             rls = { initial_covariance = -1.0 }\n\
             output_trim = { trim = 0.0, time_constant_s = 0.0 }\n\
             [[ident]]\noutput = 0\nna = 4\nnb = 4\n",
        )
        .unwrap();
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(
            keys,
            [
                "ident[0].output",
                "ident[0].nb",
                "ident[0].rls.initial_covariance",
                "ident[0].initial_theta",
                "ident[0].output_trim.time_constant_s",
                "ident"
            ]
        );
        let both: PassThroughEstimatorConfig = toml::from_str(
            "[epsilon]\nlambda = -1.0\ninitial_epsilon = 0.3\ninitial_gain = 10.0\n\
             [[ident]]\noutput = 0\nna = 1\nnb = 1\n",
        )
        .unwrap();
        assert_eq!(both.validate()[0].key, "ident");
    }
}
