//! Recursive least squares over `y(t+1) = θᵀ φ(t)`: plain, with constant forgetting, and with
//! directional forgetting — one core, [`Rls`], with the [`Forgetting`] chosen in its config.
//!
//! Equations (study 004, eqs. 10–23; Landau, Lozano & M'Saad, *Adaptive Control*, ch. 3):
//! - a-priori error `ε⁰(t+1) = y(t+1) − θ̂ᵀ(t) φ(t)`;
//! - **no forgetting**: `θ̂(t+1) = θ̂(t) + F(t) φ ε⁰ / (1 + φᵀ F φ)`,
//!   `F(t+1) = F − F φ φᵀ F / (1 + φᵀ F φ)`, i.e. `F⁻¹(t+1) = F⁻¹(t) + φ φᵀ`;
//! - **constant forgetting**: the same `θ̂` update and `F⁻¹(t+1) = λ1 F⁻¹(t) + λ2 φ φᵀ`, applied as
//!   `F(t+1) = (F − F φ φᵀ F / (λ1/λ2 + φᵀ F φ)) / λ1`;
//! - **directional forgetting** (Kulhavý 1987, "Restricted exponential forgetting in real-time
//!   identification", *Automatica* 23(5); in the form of study 004 eqs. 16–23): with the
//!   information matrix `R = F⁻¹`, only the part of `R` that the new regressor measures again,
//!   `R_φ = R φ φᵀ R / (φᵀ R φ)` (rank one, the projection of `R` on the direction `φ`), is
//!   multiplied by `μ`; the rest, `R − R_φ` (which satisfies `(R − R_φ) φ = 0`), is kept whole:
//!   `R(t+1) = R − (1 − μ) R_φ + φ φᵀ`. In covariance form (Sherman–Morrison, study 004 eq. 18)
//!   `F̄ = F + ((1 − μ)/μ) φ φᵀ / (φᵀ F⁻¹ φ)`, then `F(t+1) = F̄ − F̄ φ φᵀ F̄ / (1 + φᵀ F̄ φ)` and
//!   `θ̂(t+1) = θ̂ + F̄ φ ε⁰ / (1 + φᵀ F̄ φ)` (eqs. 16–17, 20). Information along directions the
//!   data do not revisit is never forgotten, so `F` cannot wind up when excitation stops.
//!   **Dead zone**: when `‖φ‖₂ ≤ ε` (the measure of study 004 eqs. 18–19 and 22–23) the sample is
//!   skipped altogether — neither forgetting nor the least-squares update (the study keeps the
//!   plain update below `ε`; skipping it too keeps noise on a near-zero regressor from moving `θ̂`
//!   through a large `F`, and differs from the study by at most the information `φφᵀ`, `‖φ‖ ≤ ε`).
//!
//! Numerics: `F` is kept as UD factors (Bierman), so it is symmetric by construction and positive
//! definite while the diagonal factors are positive (they are floored at 1e-150). Bound: after
//! each update, when `trace F > n · max_trace_per_parameter`, `F` is scaled down uniformly to that
//! trace (clipping by scaling: it keeps the shape and thus the directions the data informed) and
//! the step says so. That bound is what stops constant forgetting from overflowing without
//! excitation; directional forgetting never reaches it on its own.
use super::ud::Ud;
use super::{AdaptationStep, BuildError, Status};
use crate::config::{into_result, Checks, ConfigError};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

/// How [`Rls`] forgets old data.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Forgetting {
    /// Plain recursive least squares: `F⁻¹ ← F⁻¹ + φ φᵀ` (the gain decays to zero).
    None,
    /// Constant forgetting: `F⁻¹ ← λ1 F⁻¹ + λ2 φ φᵀ`.
    Exponential {
        /// Forgetting factor `λ1 ∈ (0, 1]` (memory about `1 / (1 − λ1)` samples).
        lambda1: f64,
        /// Weight of the new sample `λ2 > 0` (default 1).
        #[serde(default = "one")]
        lambda2: f64,
    },
    /// Directional forgetting (Kulhavý 1987; study 004 eqs. 16–23): forget, by `μ`, only the part
    /// of the information matrix along the new regressor, and skip samples with `‖φ‖₂ ≤ threshold`.
    Directional {
        /// Forgetting factor along the new information, `μ ∈ (0, 1]` (default 0.99).
        #[serde(default = "default_mu")]
        mu: f64,
        /// Dead-zone threshold `ε ≥ 0` on `‖φ‖₂` (default 0.001).
        #[serde(default = "default_threshold")]
        threshold: f64,
    },
}

fn one() -> f64 {
    1.0
}
fn default_mu() -> f64 {
    0.99
}
fn default_threshold() -> f64 {
    0.001
}
fn default_p0() -> f64 {
    1000.0
}
fn default_trace_bound() -> f64 {
    1.0e4
}
fn default_max_condition() -> f64 {
    1.0e4
}

impl Default for Forgetting {
    /// Directional forgetting with study 004's best tuning, `μ = 0.99, ε = 0.001`.
    fn default() -> Self {
        Forgetting::Directional {
            mu: default_mu(),
            threshold: default_threshold(),
        }
    }
}

/// Parameters of an [`Rls`] identifier.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RlsConfig {
    /// Initial covariance `F(0) = p0 I` (> 0; default 1000: "knows nothing").
    #[serde(default = "default_p0")]
    pub initial_covariance: f64,
    /// How old data are forgotten (default: directional, `μ = 0.99, ε = 0.001`).
    #[serde(default)]
    pub forgetting: Forgetting,
    /// Bound on `trace F / n` (≥ `initial_covariance`; default 1e4); above it `F` is scaled down.
    #[serde(default = "default_trace_bound")]
    pub max_trace_per_parameter: f64,
    /// Condition estimate of `F` above which the step flags the regressor as ill-conditioned
    /// (> 1; default 1e4).
    #[serde(default = "default_max_condition")]
    pub max_condition: f64,
}

impl Default for RlsConfig {
    fn default() -> Self {
        RlsConfig {
            initial_covariance: default_p0(),
            forgetting: Forgetting::default(),
            max_trace_per_parameter: default_trace_bound(),
            max_condition: default_max_condition(),
        }
    }
}

impl RlsConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("initial_covariance", self.initial_covariance);
        match self.forgetting {
            Forgetting::None => {}
            Forgetting::Exponential { lambda1, lambda2 } => {
                c.finite_and(
                    "forgetting.lambda1",
                    lambda1,
                    lambda1 > 0.0 && lambda1 <= 1.0,
                    "must be in (0, 1]",
                );
                c.positive("forgetting.lambda2", lambda2);
            }
            Forgetting::Directional { mu, threshold } => {
                c.finite_and(
                    "forgetting.mu",
                    mu,
                    mu > 0.0 && mu <= 1.0,
                    "must be in (0, 1]",
                );
                c.non_negative("forgetting.threshold", threshold);
            }
        }
        c.finite_and(
            "max_trace_per_parameter",
            self.max_trace_per_parameter,
            self.max_trace_per_parameter >= self.initial_covariance,
            "must be >= initial_covariance",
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

/// Recursive least squares with a chosen [`Forgetting`], for `N` parameters.
///
/// Call contract:
/// - [`Rls::new`] validates the config and starts at `θ̂ = 0` (or the value given to
///   [`Rls::with_initial_theta`]), `F = p0 I`.
/// - [`Rls::step`]`(φ(t), y(t+1))` applies one update (module docs for the equations) and returns
///   the [`AdaptationStep`]: the a-priori and a-posteriori errors, the excitation `φᵀFφ`, a
///   condition estimate of `F` and the flags. A non-finite `φ` or `y`, or an update that would
///   overflow, leaves `θ̂` and `F` exactly as they were (status says which). No allocation, no
///   clock; O(n²) per sample.
/// - [`Rls::reset`] returns to the initial `θ̂` and `F`.
///
/// Guarantees after every step: `F` symmetric positive definite (UD factors), finite, and
/// `trace F ≤ n · max_trace_per_parameter`.
#[derive(Debug, Clone, PartialEq)]
pub struct Rls<const N: usize> {
    config: RlsConfig,
    theta0: SVector<f64, N>,
    theta: SVector<f64, N>,
    cov: Ud<N>,
}

impl<const N: usize> Rls<N> {
    /// An identifier at `θ̂ = 0`, `F = p0 I`, or every problem of `config`.
    pub fn new(config: &RlsConfig) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        if N == 0 {
            return Err(BuildError::NoParameters);
        }
        Ok(Rls {
            config: *config,
            theta0: SVector::zeros(),
            theta: SVector::zeros(),
            cov: Ud::scaled_identity(config.initial_covariance),
        })
    }

    /// Starts (and resets) at `theta0` instead of zero.
    #[must_use]
    pub fn with_initial_theta(mut self, theta0: SVector<f64, N>) -> Self {
        self.theta0 = theta0;
        self.theta = theta0;
        self
    }

    /// Back to the initial estimate and covariance.
    pub fn reset(&mut self) {
        self.theta = self.theta0;
        self.cov = Ud::scaled_identity(self.config.initial_covariance);
    }

    /// The config it was built from.
    #[must_use]
    pub fn config(&self) -> &RlsConfig {
        &self.config
    }

    /// The current estimate `θ̂`.
    #[must_use]
    pub fn theta(&self) -> &SVector<f64, N> {
        &self.theta
    }

    /// The diagonal of the covariance `F` (what an estimator node publishes; O(n²)).
    #[must_use]
    pub fn covariance_diagonal(&self) -> SVector<f64, N> {
        self.cov.diagonal()
    }

    /// `trace F` (O(n²)).
    #[must_use]
    pub fn covariance_trace(&self) -> f64 {
        self.cov.trace()
    }

    /// The covariance `F` as a dense matrix (O(n³); diagnostics).
    #[must_use]
    pub fn covariance(&self) -> SMatrix<f64, N, N> {
        self.cov.dense()
    }

    /// The cheap condition estimate the steps report: `max D / min D` of the UD factors, a lower
    /// bound on `λmax(F) / λmin(F)`.
    #[must_use]
    pub fn condition_estimate(&self) -> f64 {
        self.cov.condition_estimate()
    }

    /// The exact condition number `λmax(F) / λmin(F)` by a symmetric eigen-decomposition
    /// (O(n³) and allocates; diagnostics, not for the per-sample path).
    #[must_use]
    pub fn condition_number(&self) -> f64 {
        let dense = self.cov.dense();
        let eig =
            nalgebra::DMatrix::from_column_slice(N, N, dense.as_slice()).symmetric_eigenvalues();
        let min = eig.min();
        if min > 0.0 {
            eig.max() / min
        } else {
            f64::INFINITY
        }
    }

    /// One update with the regressor `φ(t)` and the new output `y(t+1)`.
    #[must_use]
    pub fn step(&mut self, phi: &SVector<f64, N>, y: f64) -> AdaptationStep {
        let regressor_norm = phi.norm();
        let condition = self.cov.condition_estimate();
        let mut out = AdaptationStep {
            status: Status::Updated,
            prior_error: f64::NAN,
            posterior_error: f64::NAN,
            excitation: f64::NAN,
            regressor_norm,
            condition,
            ill_conditioned: condition > self.config.max_condition,
            covariance_bounded: false,
        };
        if !y.is_finite() || !phi.iter().all(|v| v.is_finite()) {
            out.status = Status::RejectedNonFinite;
            return out;
        }
        if !regressor_norm.is_finite() {
            out.status = Status::RejectedOverflow;
            return out;
        }
        let prior = y - self.theta.dot(phi);
        out.prior_error = prior;
        out.excitation = self.cov.quadratic(phi);
        out.posterior_error = prior;

        let mut cov = self.cov.clone();
        let gain = match self.config.forgetting {
            Forgetting::None => {
                let (b, alpha) = cov.measurement_update(phi, 1.0);
                b / alpha
            }
            Forgetting::Exponential { lambda1, lambda2 } => {
                let r = lambda1 / lambda2;
                let (b, alpha) = cov.measurement_update(phi, r);
                cov.scale(1.0 / lambda1);
                b / (1.0 + alpha - r)
            }
            Forgetting::Directional { mu, threshold } => {
                if regressor_norm <= threshold {
                    out.status = Status::DeadZone;
                    return out;
                }
                let info = cov.information_quadratic(phi);
                if info > 0.0 && info.is_finite() && mu < 1.0 {
                    cov.rank_one_add((1.0 - mu) / mu / info, phi);
                }
                let (b, alpha) = cov.measurement_update(phi, 1.0);
                b / alpha
            }
        };
        let theta = self.theta + gain * prior;
        let bound = N as f64 * self.config.max_trace_per_parameter;
        let trace = cov.trace();
        if trace > bound {
            cov.scale(bound / trace);
            out.covariance_bounded = true;
        }
        cov.floor();
        if !cov.is_finite() || !theta.iter().all(|v| v.is_finite()) {
            out.status = Status::RejectedOverflow;
            out.covariance_bounded = false;
            return out;
        }
        self.theta = theta;
        self.cov = cov;
        out.posterior_error = y - self.theta.dot(phi);
        out.condition = self.cov.condition_estimate();
        out.ill_conditioned = out.condition > self.config.max_condition;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validation_names_every_bad_key() {
        let bad = RlsConfig {
            initial_covariance: 0.0,
            forgetting: Forgetting::Exponential {
                lambda1: 1.5,
                lambda2: f64::NAN,
            },
            max_trace_per_parameter: 1.0,
            max_condition: 1.0,
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(
            keys,
            [
                "initial_covariance",
                "forgetting.lambda1",
                "forgetting.lambda2",
                "max_condition"
            ]
        );
        let bad_df = RlsConfig {
            forgetting: Forgetting::Directional {
                mu: 0.0,
                threshold: -1.0,
            },
            max_trace_per_parameter: 10.0,
            ..RlsConfig::default()
        };
        let keys: Vec<_> = bad_df.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(
            keys,
            [
                "forgetting.mu",
                "forgetting.threshold",
                "max_trace_per_parameter"
            ]
        );
        assert!(RlsConfig::default().validate().is_empty());
        assert!(Rls::<2>::new(&bad).is_err());
        assert!(matches!(
            Rls::<0>::new(&RlsConfig::default()),
            Err(BuildError::NoParameters)
        ));
    }

    #[test]
    fn config_parses_with_defaults_and_rejects_unknown_keys() {
        let c: RlsConfig = toml::from_str("").unwrap();
        assert_eq!(c, RlsConfig::default());
        let c: RlsConfig =
            toml::from_str("forgetting = { kind = \"exponential\", lambda1 = 0.98 }").unwrap();
        assert_eq!(
            c.forgetting,
            Forgetting::Exponential {
                lambda1: 0.98,
                lambda2: 1.0
            }
        );
        assert!(toml::from_str::<RlsConfig>("gain = 1").is_err());
        assert!(toml::from_str::<RlsConfig>(
            "forgetting = { kind = \"directional\", mu = 0.9, bogus = 1 }"
        )
        .is_err());
        assert!(toml::from_str::<RlsConfig>("forgetting = { kind = \"nope\" }").is_err());
    }

    #[test]
    fn one_sample_matches_the_dense_equations() {
        // Study 004 eqs. 16–20 written densely, against the UD core, for each forgetting.
        let phi = SVector::<f64, 3>::new(0.4, -1.2, 0.7);
        let y = 0.9;
        let p0 = 2.0;
        for forgetting in [
            Forgetting::None,
            Forgetting::Exponential {
                lambda1: 0.9,
                lambda2: 0.8,
            },
            Forgetting::Directional {
                mu: 0.9,
                threshold: 0.001,
            },
        ] {
            let config = RlsConfig {
                initial_covariance: p0,
                forgetting,
                ..RlsConfig::default()
            };
            let theta0 = SVector::<f64, 3>::new(0.1, 0.2, -0.3);
            // Two samples so that F is not a multiple of I in the second one.
            let mut rls = Rls::<3>::new(&config).unwrap().with_initial_theta(theta0);
            let phi1 = SVector::<f64, 3>::new(1.0, 0.5, -0.25);
            let _ = rls.step(&phi1, 0.3);
            let f = rls.covariance();
            let th = *rls.theta();
            let prior = y - th.dot(&phi);
            let (f_next, th_next) = match forgetting {
                Forgetting::None => {
                    let s = (phi.transpose() * f * phi)[0];
                    (
                        f - f * phi * phi.transpose() * f / (1.0 + s),
                        th + f * phi * prior / (1.0 + s),
                    )
                }
                Forgetting::Exponential { lambda1, lambda2 } => {
                    let s = (phi.transpose() * f * phi)[0];
                    let inv = f.try_inverse().unwrap() * lambda1 + phi * phi.transpose() * lambda2;
                    (inv.try_inverse().unwrap(), th + f * phi * prior / (1.0 + s))
                }
                Forgetting::Directional { mu, .. } => {
                    let r = f.try_inverse().unwrap();
                    let rp = (phi.transpose() * r * phi)[0];
                    let fbar = f + phi * phi.transpose() * ((1.0 - mu) / mu / rp);
                    let sb = (phi.transpose() * fbar * phi)[0];
                    // The information form (eqs. 21–22) must agree with the covariance form.
                    let r_next = r - r * phi * phi.transpose() * r * ((1.0 - mu) / rp)
                        + phi * phi.transpose();
                    let f_next = fbar - fbar * phi * phi.transpose() * fbar / (1.0 + sb);
                    assert!((r_next.try_inverse().unwrap() - f_next).abs().max() < 1e-10);
                    (f_next, th + fbar * phi * prior / (1.0 + sb))
                }
            };
            let s = rls.step(&phi, y);
            assert_eq!(s.status, Status::Updated);
            assert!(
                (rls.covariance() - f_next).abs().max() < 1e-10,
                "{forgetting:?}"
            );
            assert!(
                (rls.theta() - th_next).abs().max() < 1e-12,
                "{forgetting:?}"
            );
            assert!((s.prior_error - prior).abs() < 1e-15);
            assert!((s.posterior_error - (y - th_next.dot(&phi))).abs() < 1e-12);
            rls.reset();
            assert_eq!(rls.theta(), &theta0);
            assert!((rls.covariance_trace() - 3.0 * p0).abs() < 1e-12);
        }
    }
}
