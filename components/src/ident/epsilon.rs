//! Continuous-time least squares for the actuator slowness `ε` of study 001.
//!
//! The actuator is `u̇ = ε λ (u − u_c)` with `λ` known and `ε > 0` unknown; with `Δu = u − u_c`
//! and the regressor `ψ = λ Δu` it is the linear regression `u̇ = ψ ε`. Study 001 (eqs. 96–97)
//! estimates `ε` by continuous recursive least squares, `ε̂̇ = R Δu (u̇ − Δu λ ε̂)`,
//! `Ṙ = −R Δu Δuᵀ R`. **Implemented form**: `ε̂̇ = R ψ (u̇ − ψ ε̂)`, `Ṙ = −R ψ² R` (optionally
//! with forgetting, `Ṙ = β R − R ψ² R`). The printed form puts `Δu` instead of `ψ = λΔu` in front
//! of the bracket; then `ε̂̇ = R λ Δu² (ε − ε̂)`, which for every stable actuator (`λ < 0`, the
//! study's `λ = −1`) drives `ε̂` *away* from `ε` (a test shows it). With `ψ` the law is the
//! gradient flow of `∫ (u̇ − ψ ε̂)²` and converges; the two differ only by the sign and scale of
//! `λ`, and agree for `λ = 1`.
//!
//! Discretisation (exact for a sample held over the step): in information form, `I = R⁻¹` and
//! `b = I ε̂` obey the linear equations `İ = −β I + ψ²`, `ḃ = −β b + ψ u̇`, whose exact solution
//! with `ψ, u̇` constant over `dt` is, with `w = (1 − e^{−β dt}) / β` (`w = dt` for `β = 0`),
//! `I' = e^{−β dt} I + ψ² w` and `ε̂' = ε̂ + w ψ (u̇ − ψ ε̂) / I'`. No step-size limit, `R` stays
//! positive; it is bounded above by `max_gain` (`I' ≥ 1/max_gain`, only active with forgetting:
//! without it `R` only decreases from `R(0) ≤ max_gain`). The estimate is then projected on
//! `[min_epsilon, max_epsilon]` (`b` recomputed from the projected value), so that a controller
//! dividing by `ε̂ λ` never sees zero or a sign change.
use crate::config::{into_result, Checks, ConfigError};
use serde::{Deserialize, Serialize};

use super::BuildError;

fn default_max_gain() -> f64 {
    1.0e6
}
fn default_min_epsilon() -> f64 {
    1.0e-4
}
fn default_max_epsilon() -> f64 {
    100.0
}
fn default_min_excitation() -> f64 {
    1.0e-8
}

/// Parameters of an [`EpsilonEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct EpsilonEstimatorConfig {
    /// The known actuator eigenvalue `λ` (nonzero; `< 0` for a stable actuator).
    pub lambda: f64,
    /// Initial estimate `ε̂(0)`, within `[min_epsilon, max_epsilon]`.
    pub initial_epsilon: f64,
    /// Initial gain `R(0)` (> 0, ≤ `max_gain`).
    pub initial_gain: f64,
    /// Forgetting rate `β ≥ 0` in 1/s (default 0: study 001's law).
    #[serde(default)]
    pub forgetting_rate: f64,
    /// Upper bound on `R` (default 1e6).
    #[serde(default = "default_max_gain")]
    pub max_gain: f64,
    /// Lower bound of the projection (> 0; default 1e-4).
    #[serde(default = "default_min_epsilon")]
    pub min_epsilon: f64,
    /// Upper bound of the projection (> `min_epsilon`; default 100).
    #[serde(default = "default_max_epsilon")]
    pub max_epsilon: f64,
    /// `ψ² = (λ Δu)²` below which the step reports the sample as unexcited (≥ 0; default 1e-8).
    #[serde(default = "default_min_excitation")]
    pub min_excitation: f64,
}

impl EpsilonEstimatorConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.nonzero("lambda", self.lambda);
        c.finite_and(
            "initial_epsilon",
            self.initial_epsilon,
            self.initial_epsilon >= self.min_epsilon && self.initial_epsilon <= self.max_epsilon,
            "must be within [min_epsilon, max_epsilon]",
        );
        c.finite_and(
            "initial_gain",
            self.initial_gain,
            self.initial_gain > 0.0 && self.initial_gain <= self.max_gain,
            "must be > 0 and <= max_gain",
        );
        c.non_negative("forgetting_rate", self.forgetting_rate);
        c.positive("max_gain", self.max_gain);
        c.positive("min_epsilon", self.min_epsilon);
        c.finite_and(
            "max_epsilon",
            self.max_epsilon,
            self.max_epsilon > self.min_epsilon,
            "must be > min_epsilon",
        );
        c.non_negative("min_excitation", self.min_excitation);
        c.finish()
    }
}

/// What became of one sample of the [`EpsilonEstimator`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EpsilonStatus {
    /// The estimate was integrated over the step.
    Updated,
    /// A non-finite `u`, `u_c`, `u̇` or `dt`, or `dt < 0`: nothing changed.
    RejectedNonFinite,
}

/// One step's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpsilonStep {
    /// What became of the sample.
    pub status: EpsilonStatus,
    /// The estimate `ε̂` after the step.
    pub epsilon: f64,
    /// The gain `R` after the step.
    pub gain: f64,
    /// `ψ² = (λ Δu)²`, the information rate of the sample (NaN when rejected).
    pub excitation: f64,
    /// `ψ²` was below `min_excitation` (or the sample was rejected): `ε̂` did not learn.
    pub unexcited: bool,
    /// `u̇ − ψ ε̂` with the estimate before the step (NaN when rejected).
    pub residual: f64,
    /// The projection on `[min_epsilon, max_epsilon]` was active.
    pub projected: bool,
}

/// Least-squares estimator of the actuator slowness `ε` in `u̇ = ε λ (u − u_c)` (study 001).
///
/// Call contract:
/// - [`EpsilonEstimator::new`] validates the config; `ε̂ = initial_epsilon`, `R = initial_gain`.
/// - [`EpsilonEstimator::step`]`(dt, u, u_c, u̇)` takes one sample of position, command and rate
///   at the same instant, holds it over `dt ≥ 0` and integrates the law exactly (module docs).
///   A non-finite sample leaves the state unchanged. No allocation, no clock.
/// - [`EpsilonEstimator::reset`] returns to the initial estimate and gain.
#[derive(Debug, Clone, PartialEq)]
pub struct EpsilonEstimator {
    config: EpsilonEstimatorConfig,
    epsilon: f64,
    info: f64,
}

impl EpsilonEstimator {
    /// An estimator at its initial values, or every problem of `config`.
    pub fn new(config: &EpsilonEstimatorConfig) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        Ok(EpsilonEstimator {
            config: *config,
            epsilon: config.initial_epsilon,
            info: 1.0 / config.initial_gain,
        })
    }

    /// The current estimate `ε̂`.
    #[must_use]
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// The current gain `R`.
    #[must_use]
    pub fn gain(&self) -> f64 {
        1.0 / self.info
    }

    /// Back to the initial estimate and gain.
    pub fn reset(&mut self) {
        self.epsilon = self.config.initial_epsilon;
        self.info = 1.0 / self.config.initial_gain;
    }

    /// Integrates the law over `dt` with the sample `(u, u_c, u̇)` held.
    #[must_use]
    pub fn step(&mut self, dt: f64, u: f64, u_c: f64, u_dot: f64) -> EpsilonStep {
        let psi = self.config.lambda * (u - u_c);
        if !(psi.is_finite() && u_dot.is_finite() && dt.is_finite() && dt >= 0.0) {
            return EpsilonStep {
                status: EpsilonStatus::RejectedNonFinite,
                epsilon: self.epsilon,
                gain: self.gain(),
                excitation: f64::NAN,
                unexcited: true,
                residual: f64::NAN,
                projected: false,
            };
        }
        let beta = self.config.forgetting_rate;
        let (decay, w) = if beta > 0.0 {
            let decay = (-beta * dt).exp();
            (decay, -(-beta * dt).exp_m1() / beta)
        } else {
            (1.0, dt)
        };
        let residual = u_dot - psi * self.epsilon;
        let info = (decay * self.info + psi * psi * w).max(1.0 / self.config.max_gain);
        let raw = self.epsilon + w * psi * residual / info;
        let epsilon = raw.clamp(self.config.min_epsilon, self.config.max_epsilon);
        // `raw` can only be non-finite through overflow of ψ²·w; then keep the old state.
        if raw.is_finite() && info.is_finite() {
            self.epsilon = epsilon;
            self.info = info;
        }
        let excitation = psi * psi;
        EpsilonStep {
            status: EpsilonStatus::Updated,
            epsilon: self.epsilon,
            gain: self.gain(),
            excitation,
            unexcited: excitation < self.config.min_excitation,
            residual,
            projected: raw != epsilon,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> EpsilonEstimatorConfig {
        EpsilonEstimatorConfig {
            lambda: -1.0,
            initial_epsilon: 1.0,
            initial_gain: 10.0,
            forgetting_rate: 0.0,
            max_gain: 1e6,
            min_epsilon: 1e-4,
            max_epsilon: 100.0,
            min_excitation: 1e-8,
        }
    }

    #[test]
    fn validation_names_every_bad_key() {
        let bad = EpsilonEstimatorConfig {
            lambda: 0.0,
            initial_epsilon: 1000.0,
            initial_gain: -1.0,
            forgetting_rate: -1.0,
            max_gain: f64::INFINITY,
            min_epsilon: 0.0,
            max_epsilon: 0.0,
            min_excitation: f64::NAN,
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(
            keys,
            [
                "lambda",
                "initial_epsilon",
                "initial_gain",
                "forgetting_rate",
                "max_gain",
                "min_epsilon",
                "max_epsilon",
                "min_excitation"
            ]
        );
        assert!(config().validate().is_empty());
        assert!(toml::from_str::<EpsilonEstimatorConfig>(
            "lambda = -1.0\ninitial_epsilon = 1.0\ninitial_gain = 1.0\nepsilon = 0.1"
        )
        .is_err());
    }

    /// The held-sample update against a fine RK4 integration of the continuous law
    /// `ε̂̇ = R ψ (u̇ − ψ ε̂)`, `Ṙ = β R − R² ψ²`.
    #[test]
    fn discretisation_is_exact_for_a_held_sample() {
        for beta in [0.0, 0.7] {
            let cfg = EpsilonEstimatorConfig {
                forgetting_rate: beta,
                ..config()
            };
            let (u, u_c, u_dot, dt) = (0.3, 1.1, 0.05, 0.5);
            let psi = cfg.lambda * (u - u_c);
            let mut est = EpsilonEstimator::new(&cfg).unwrap();
            let s = est.step(dt, u, u_c, u_dot);
            let f = |e: f64, r: f64| (r * psi * (u_dot - psi * e), beta * r - r * r * psi * psi);
            let (mut e, mut r) = (1.0, 10.0);
            let n = 20_000;
            let h = dt / n as f64;
            for _ in 0..n {
                let k1 = f(e, r);
                let k2 = f(e + 0.5 * h * k1.0, r + 0.5 * h * k1.1);
                let k3 = f(e + 0.5 * h * k2.0, r + 0.5 * h * k2.1);
                let k4 = f(e + h * k3.0, r + h * k3.1);
                e += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
                r += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
            }
            assert!(
                (s.epsilon - e).abs() < 1e-10,
                "β {beta}: {} vs {e}",
                s.epsilon
            );
            assert!((s.gain - r).abs() < 1e-9, "β {beta}: {} vs {r}", s.gain);
        }
    }

    #[test]
    fn bad_samples_change_nothing() {
        let mut est = EpsilonEstimator::new(&config()).unwrap();
        let before = est.clone();
        for (u, u_c, u_dot, dt) in [
            (f64::NAN, 0.0, 0.0, 0.01),
            (0.0, f64::INFINITY, 0.0, 0.01),
            (0.0, 1.0, f64::NAN, 0.01),
            (0.0, 1.0, 0.1, -0.01),
            (0.0, 1.0, 0.1, f64::NAN),
        ] {
            let s = est.step(dt, u, u_c, u_dot);
            assert_eq!(s.status, EpsilonStatus::RejectedNonFinite);
        }
        assert_eq!(est, before);
        // Zero Δu: no information, flagged, estimate unchanged.
        let s = est.step(0.01, 1.0, 1.0, 0.0);
        assert!(s.unexcited && s.epsilon == 1.0);
    }
}
