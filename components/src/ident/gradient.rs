//! The normalised gradient adaptation of study 004 (Landau et al., *Adaptive Control*, §3.2):
//! `θ̂(t+1) = θ̂(t) + F φ ε⁰ / (1 + φᵀ F φ)` with a constant gain `F = γ I`.
//!
//! Why keep it next to RLS: it costs O(n) per sample and has no covariance to wind up, so it is the
//! fallback when RLS is too expensive or its covariance cannot be trusted; the price is slow
//! convergence when the regressor's entries are correlated (an ARX regressor always is). Having no
//! covariance it has no built-in measure of excitation, so it carries an [`ExcitationMonitor`].
use super::{AdaptationStep, BuildError, Status};
use crate::config::{into_result, Checks, ConfigError};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

fn default_gain() -> f64 {
    100.0
}
fn default_window() -> f64 {
    100.0
}
fn default_max_condition() -> f64 {
    1.0e4
}

/// Parameters of a [`NormalisedGradient`] identifier.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct NormalisedGradientConfig {
    /// Adaptation gain `γ` (> 0) of `F = γ I` (default 100; large γ tends to the projection
    /// algorithm `θ̂ += φ ε⁰ / ‖φ‖²`).
    #[serde(default = "default_gain")]
    pub gain: f64,
    /// Memory of the excitation monitor in samples (≥ 1; default 100).
    #[serde(default = "default_window")]
    pub excitation_window: f64,
    /// Condition estimate of the windowed information matrix above which the step flags the
    /// regressor (> 1; default 1e4).
    #[serde(default = "default_max_condition")]
    pub max_condition: f64,
}

impl Default for NormalisedGradientConfig {
    fn default() -> Self {
        NormalisedGradientConfig {
            gain: default_gain(),
            excitation_window: default_window(),
            max_condition: default_max_condition(),
        }
    }
}

impl NormalisedGradientConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("gain", self.gain);
        c.finite_and(
            "excitation_window",
            self.excitation_window,
            self.excitation_window >= 1.0,
            "must be >= 1",
        );
        c.finite_and(
            "max_condition",
            self.max_condition,
            self.max_condition > 1.0,
            "must be > 1",
        );
        c.finish()
    }
}

/// A windowed information matrix `Rw ← ρ Rw + (1 − ρ) φ φᵀ` (`ρ = 1 − 1/window`) and its
/// condition estimate: the ratio of the largest to the smallest pivot of `Rw = L D Lᵀ`, a lower
/// bound on `λmax(Rw) / λmin(Rw)` (each pivot is a Schur complement, between `λmin` and `λmax`).
///
/// Call contract: [`ExcitationMonitor::push`] adds a regressor (non-finite ones are ignored and
/// reported `false`); [`ExcitationMonitor::condition_estimate`] is `∞` until every direction has
/// been excited (a pivot below `1e-12 · trace Rw`). O(n³/6) per estimate, no allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcitationMonitor<const N: usize> {
    rho: f64,
    info: SMatrix<f64, N, N>,
}

impl<const N: usize> ExcitationMonitor<N> {
    /// An empty monitor with the given memory in samples (clamped to ≥ 1).
    #[must_use]
    pub fn new(window: f64) -> Self {
        ExcitationMonitor {
            rho: 1.0 - 1.0 / window.max(1.0),
            info: SMatrix::zeros(),
        }
    }

    /// Adds `φ`; returns whether it was accepted (finite).
    pub fn push(&mut self, phi: &SVector<f64, N>) -> bool {
        if !phi.iter().all(|v| v.is_finite()) {
            return false;
        }
        self.info = self.info * self.rho + phi * phi.transpose() * (1.0 - self.rho);
        true
    }

    /// The windowed information matrix.
    #[must_use]
    pub fn information(&self) -> &SMatrix<f64, N, N> {
        &self.info
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.info = SMatrix::zeros();
    }

    /// Largest over smallest pivot of `L D Lᵀ` (`∞` when a pivot is negligible).
    #[must_use]
    pub fn condition_estimate(&self) -> f64 {
        let tol = 1e-12 * self.info.trace();
        if tol <= 0.0 || !tol.is_finite() {
            return f64::INFINITY;
        }
        let mut l = SMatrix::<f64, N, N>::zeros();
        let mut d = SVector::<f64, N>::zeros();
        for j in 0..N {
            let mut dj = self.info[(j, j)];
            for k in 0..j {
                dj -= l[(j, k)] * l[(j, k)] * d[k];
            }
            if dj <= tol {
                return f64::INFINITY;
            }
            d[j] = dj;
            for i in j + 1..N {
                let mut s = self.info[(i, j)];
                for k in 0..j {
                    s -= l[(i, k)] * l[(j, k)] * d[k];
                }
                l[(i, j)] = s / dj;
            }
        }
        d.max() / d.min()
    }
}

/// Normalised gradient identifier for `N` parameters:
/// `θ̂(t+1) = θ̂(t) + γ φ ε⁰ / (1 + γ φᵀφ)`.
///
/// Call contract:
/// - [`NormalisedGradient::new`] validates the config and starts at `θ̂ = 0` (or
///   [`NormalisedGradient::with_initial_theta`]).
/// - [`NormalisedGradient::step`]`(φ(t), y(t+1))` applies one update and returns the
///   [`AdaptationStep`]; its condition is the [`ExcitationMonitor`]'s. A non-finite sample, or an
///   update that would overflow, leaves the state unchanged. No allocation, no clock.
/// - [`NormalisedGradient::reset`] returns to the initial estimate and empties the monitor.
///
/// Its gain matrix `F = γ I` never changes, so it is bounded and positive definite trivially.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalisedGradient<const N: usize> {
    config: NormalisedGradientConfig,
    theta0: SVector<f64, N>,
    theta: SVector<f64, N>,
    monitor: ExcitationMonitor<N>,
}

impl<const N: usize> NormalisedGradient<N> {
    /// An identifier at `θ̂ = 0`, or every problem of `config`.
    pub fn new(config: &NormalisedGradientConfig) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        if N == 0 {
            return Err(BuildError::NoParameters);
        }
        Ok(NormalisedGradient {
            config: *config,
            theta0: SVector::zeros(),
            theta: SVector::zeros(),
            monitor: ExcitationMonitor::new(config.excitation_window),
        })
    }

    /// Starts (and resets) at `theta0` instead of zero.
    #[must_use]
    pub fn with_initial_theta(mut self, theta0: SVector<f64, N>) -> Self {
        self.theta0 = theta0;
        self.theta = theta0;
        self
    }

    /// Back to the initial estimate, monitor emptied.
    pub fn reset(&mut self) {
        self.theta = self.theta0;
        self.monitor.reset();
    }

    /// The current estimate `θ̂`.
    #[must_use]
    pub fn theta(&self) -> &SVector<f64, N> {
        &self.theta
    }

    /// The excitation monitor.
    #[must_use]
    pub fn monitor(&self) -> &ExcitationMonitor<N> {
        &self.monitor
    }

    /// One update with the regressor `φ(t)` and the new output `y(t+1)`.
    #[must_use]
    pub fn step(&mut self, phi: &SVector<f64, N>, y: f64) -> AdaptationStep {
        let regressor_norm = phi.norm();
        let mut out = AdaptationStep {
            status: Status::Updated,
            prior_error: f64::NAN,
            posterior_error: f64::NAN,
            excitation: f64::NAN,
            regressor_norm,
            condition: f64::NAN,
            ill_conditioned: true,
            covariance_bounded: false,
        };
        let finite = y.is_finite() && phi.iter().all(|v| v.is_finite());
        let theta = if finite {
            let prior = y - self.theta.dot(phi);
            let excitation = self.config.gain * regressor_norm * regressor_norm;
            out.prior_error = prior;
            out.excitation = excitation;
            Some(self.theta + phi * (self.config.gain * prior / (1.0 + excitation)))
        } else {
            None
        };
        match theta {
            None => out.status = Status::RejectedNonFinite,
            Some(t) if !out.excitation.is_finite() || !t.iter().all(|v| v.is_finite()) => {
                out.status = Status::RejectedOverflow;
            }
            Some(t) => {
                self.theta = t;
                let _ = self.monitor.push(phi);
                out.posterior_error = y - self.theta.dot(phi);
            }
        }
        out.condition = self.monitor.condition_estimate();
        out.ill_conditioned = out.condition > self.config.max_condition;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_and_parsing() {
        let bad = NormalisedGradientConfig {
            gain: -1.0,
            excitation_window: 0.5,
            max_condition: f64::NAN,
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["gain", "excitation_window", "max_condition"]);
        assert!(NormalisedGradient::<2>::new(&bad).is_err());
        let c: NormalisedGradientConfig = toml::from_str("gain = 5.0").unwrap();
        assert_eq!(c.gain, 5.0);
        assert!(toml::from_str::<NormalisedGradientConfig>("gamma = 5.0").is_err());
    }

    #[test]
    fn one_step_is_the_normalised_gradient_formula() {
        let mut ng = NormalisedGradient::<2>::new(&NormalisedGradientConfig {
            gain: 2.0,
            ..Default::default()
        })
        .unwrap();
        let phi = SVector::<f64, 2>::new(1.0, -0.5);
        let s = ng.step(&phi, 1.0);
        // ε⁰ = 1, φᵀFφ = 2 · 1.25 = 2.5: θ̂ = 2 φ / 3.5.
        assert!((ng.theta() - phi * (2.0 / 3.5)).abs().max() < 1e-15);
        assert!((s.posterior_error - 1.0 / 3.5).abs() < 1e-15);
        // One direction only so far: the monitor cannot see both.
        assert!(s.ill_conditioned && s.condition.is_infinite());
    }

    #[test]
    fn monitor_bound_is_below_the_true_condition() {
        let mut m = ExcitationMonitor::<3>::new(10.0);
        for k in 0..50 {
            let x = k as f64;
            let _ = m.push(&SVector::<f64, 3>::new(
                x.sin(),
                (1.3 * x).cos(),
                0.1 * (0.7 * x).sin(),
            ));
        }
        let eig = m.information().symmetric_eigenvalues();
        let cond = eig.max() / eig.min();
        let est = m.condition_estimate();
        assert!(est.is_finite() && est <= cond * (1.0 + 1e-9) && est > cond / 20.0);
        assert!(!m.push(&SVector::<f64, 3>::new(f64::NAN, 0.0, 0.0)));
    }
}
