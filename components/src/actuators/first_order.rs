//! The first-order actuator of study 001, integrated exactly under a zero-order hold.
//!
//! Why beside the surface models: it is an actuator model like those of [`super::Surface`] —
//! `u̇ = ελ(u − u_c)` is their first-order model written in study 001's slow-actuator form (time
//! scale ε, eigenvalue λ) — without limits or failures, since study 001's benchmark has none.
//!
//! Why exact: `u̇ = ελ(u − u_c)` is linear with a command held over the frame, so the exact
//! update `u ← u_c + (u − u_c) e^{ελ dt}` costs one `exp` and has no step-size limit. A slow
//! actuator (small ε) is the point of the study; an approximate integrator would add its own lag.
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use serde::{Deserialize, Serialize};

/// Parameters of the actuator `u̇ = ε λ (u − u_c)`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FirstOrderActuatorConfig {
    /// Time-scale separation `ε` (> 0; small means slow).
    pub epsilon: f64,
    /// Actuator eigenvalue `λ` (< 0, so that `ελ < 0` and the actuator is stable).
    pub lambda: f64,
    /// Initial position `u(0)`, also the command held until a first command arrives.
    #[serde(default)]
    pub u0: f64,
    /// What to do when the command goes stale (default: hold it for ever).
    #[serde(default)]
    pub command_timeout: Option<super::CommandTimeoutConfig>,
}

impl FirstOrderActuatorConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("epsilon", self.epsilon);
        c.finite_and(
            "lambda",
            self.lambda,
            self.lambda < 0.0,
            "must be < 0 (u̇ = ελ(u − u_c) is stable only for ελ < 0)",
        );
        c.finite("u0", self.u0);
        if let Some(t) = &self.command_timeout {
            c.nested("", t.validate(1));
        }
        c.finish()
    }
}

/// Position and rate of the actuator at the end of a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorState {
    /// Position `u`.
    pub position: f64,
    /// Rate `u̇ = ελ(u − u_c)`, with the command the step held.
    pub rate: f64,
}

/// The first-order actuator of study 001: `u̇ = ε λ (u − u_c)`.
///
/// Call contract:
/// - [`FirstOrderActuator::new`] validates the config and starts at `u = u0`.
/// - [`FirstOrderActuator::step`]`(dt, u_c)` holds `u_c` over `dt ≥ 0`, applies the exact update
///   `u ← u_c + (u − u_c) e^{ελ dt}` and returns the new position and the rate `ελ(u − u_c)` at
///   the end of the interval. No allocation, no clock.
/// - [`FirstOrderActuator::reset`] returns to `u0`.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrderActuator {
    pole: f64,
    u0: f64,
    u: f64,
}

impl FirstOrderActuator {
    /// An actuator at `u0`, or every problem of `config`.
    pub fn new(config: &FirstOrderActuatorConfig) -> Result<Self, InvalidConfig> {
        into_result(config.validate())?;
        Ok(FirstOrderActuator {
            pole: config.epsilon * config.lambda,
            u0: config.u0,
            u: config.u0,
        })
    }

    /// The current position.
    #[must_use]
    pub fn position(&self) -> f64 {
        self.u
    }

    /// The initial position.
    #[must_use]
    pub fn initial_position(&self) -> f64 {
        self.u0
    }

    /// Back to the initial position.
    pub fn reset(&mut self) {
        self.u = self.u0;
    }

    /// Holds `u_c` over `dt` and returns the new position and rate.
    #[must_use]
    pub fn step(&mut self, dt: f64, u_c: f64) -> ActuatorState {
        self.u = u_c + (self.u - u_c) * (self.pole * dt).exp();
        ActuatorState {
            position: self.u,
            rate: self.pole * (self.u - u_c),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> FirstOrderActuatorConfig {
        FirstOrderActuatorConfig {
            epsilon: 0.1,
            lambda: -1.0,
            u0: 0.25,
            command_timeout: None,
        }
    }

    #[test]
    fn step_response_matches_the_closed_form() {
        let mut act = FirstOrderActuator::new(&config()).unwrap();
        let (u_c, dt) = (2.0, 1e-3);
        for k in 1..=20_000 {
            let t = k as f64 * dt;
            let s = act.step(dt, u_c);
            let exact = u_c + (0.25 - u_c) * (-0.1 * t).exp();
            assert!((s.position - exact).abs() < 1e-12, "t = {t}");
            assert!((s.rate - (-0.1) * (exact - u_c)).abs() < 1e-12);
        }
        // One big step is exact too (no step-size limit).
        act.reset();
        let s = act.step(20.0, u_c);
        assert!((s.position - (u_c + (0.25 - u_c) * (-2.0f64).exp())).abs() < 1e-12);
    }

    #[test]
    fn validation_names_every_bad_key() {
        let bad = FirstOrderActuatorConfig {
            epsilon: 0.0,
            lambda: 1.0,
            u0: f64::NAN,
            command_timeout: None,
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["epsilon", "lambda", "u0"]);
        let nan_eps = FirstOrderActuatorConfig {
            epsilon: f64::NAN,
            ..config()
        };
        assert_eq!(nan_eps.validate()[0].key, "epsilon");
        assert!(FirstOrderActuator::new(&bad).is_err());
        assert!(config().validate().is_empty());
    }

    #[test]
    fn config_rejects_unknown_keys() {
        let c: FirstOrderActuatorConfig = toml::from_str("epsilon = 0.1\nlambda = -1.0").unwrap();
        assert_eq!(c.u0, 0.0);
        assert!(
            toml::from_str::<FirstOrderActuatorConfig>("epsilon = 0.1\nlambda = -1\nx = 1")
                .is_err()
        );
    }
}
