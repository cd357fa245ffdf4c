//! Online identification for indirect adaptive control (issue 4, parts 1–2; study 004 and the
//! actuator estimator of study 001).
//!
//! Why: model identification adaptive control (study 004) identifies a SISO model of each channel
//! online, `y(t+1) = θᵀ φ(t)`, and redesigns a controller from `θ̂`; study 001's slow-actuator
//! controller needs an online estimate of the actuator slowness `ε`. What it holds:
//! - parameter adaptation algorithms, step cores returning an [`AdaptationStep`]:
//!   [`NormalisedGradient`] `θ̂(t+1) = θ̂(t) + F φ ε⁰ / (1 + φᵀ F φ)`; [`Rls`] with
//!   [`Forgetting::None`] (`F ← F − F φ φᵀ F / (1 + φᵀ F φ)`), [`Forgetting::Exponential`]
//!   (`F⁻¹ ← λ1 F⁻¹ + λ2 φ φᵀ`) and [`Forgetting::Directional`] (Kulhavý 1987, study 004
//!   eqs. 16–23: only the information along the new regressor is forgotten, with a dead zone);
//! - [`EpsilonEstimator`]: the continuous-time least squares of study 001 (eqs. 96–97) for
//!   `u̇ = ε λ (u − u_c)`, integrated exactly for a held sample (see its module for a sign issue
//!   in the printed law);
//! - model structures: [`ArxRegressor`], [`ArmaxRegressor`] (extended least squares or extended
//!   output error, the a-posteriori residual as the `C` regressor), [`OffTrim`] (deviations from a
//!   fixed or slowly updated trim estimate) and the [`Prbs`] dither;
//! - [`IdentChannel`]: study 004's SISO ARX channel as the estimator node runs it (off-trim,
//!   regressor and RLS composed, with the estimate flags of [`ident_flags`] and the events of
//!   [`ident_events`]).
//!
//! Robustness, the same for every algorithm: a sample with a non-finite regressor or output, or an
//! update that would overflow, is refused and leaves the state exactly as it was
//! ([`Status::RejectedNonFinite`], [`Status::RejectedOverflow`]); each step reports an excitation
//! measure and a condition estimate and flags an ill-conditioned (e.g. rank-deficient) regressor;
//! RLS keeps `F` symmetric positive definite (UD factors, Bierman) and bounded
//! (`trace F ≤ n · max_trace_per_parameter`, by scaling).
//!
//! Design decision: one [`Rls`] core with the forgetting as a config enum, over fixed-size
//! nalgebra types (`SVector<f64, N>`), with the covariance in UD factors. The alternatives were
//! one type per variant (three copies of the same numerics) and the plain covariance update with
//! symmetrisation (`F ← (F + Fᵀ)/2`), rejected because symmetrising does not restore positive
//! definiteness once round-off has eaten it, which forgetting makes likely on long flights;
//! UD keeps it by construction at the same O(n²) cost.
//!
//! ```
//! use aeroloop_components::ident::{ArxConfig, ArxRegressor, Rls, RlsConfig};
//! // y(t+1) = 0.5 y(t) + 2 u(t): θ = [a1, b1] = [−0.5, 2] in A = 1 + a1 q⁻¹, B = b1 q⁻¹.
//! let mut phi_of = ArxRegressor::<2>::new(&ArxConfig { na: 1, nb: 1, delay: 0 })?;
//! let mut rls = Rls::<2>::new(&RlsConfig::default())?;
//! let (mut y, mut u) = (0.0, 1.0);
//! for t in 0..50 {
//!     phi_of.push(y, u);
//!     let phi = phi_of.regressor();
//!     y = 0.5 * y + 2.0 * u; // the plant
//!     let _ = rls.step(&phi, y);
//!     u = if (t * 7) % 3 == 0 { 1.0 } else { -1.0 };
//! }
//! assert!((rls.theta()[0] + 0.5).abs() < 1e-3 && (rls.theta()[1] - 2.0).abs() < 1e-3);
//! # Ok::<(), aeroloop_components::ident::BuildError>(())
//! ```

mod channel;
mod epsilon;
mod gradient;
mod off_trim;
mod prbs;
mod regressor;
mod rls;
mod ud;

pub use channel::{
    ident_events, ident_flags, ChannelStep, IdentChannel, IdentChannelConfig, IdentInput,
};
pub use epsilon::{EpsilonEstimator, EpsilonEstimatorConfig, EpsilonStatus, EpsilonStep};
pub use gradient::{ExcitationMonitor, NormalisedGradient, NormalisedGradientConfig};
pub use off_trim::{OffTrim, OffTrimConfig};
pub use prbs::{Prbs, PrbsConfig, PRBS_POLYNOMIALS};
pub use regressor::{ArmaxConfig, ArmaxForm, ArmaxRegressor, ArxConfig, ArxRegressor};
pub use rls::{Forgetting, Rls, RlsConfig};

use crate::config::InvalidConfig;

/// Why an identification core or model structure could not be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum BuildError {
    /// The config failed validation (every problem listed).
    #[error(transparent)]
    InvalidConfig(#[from] InvalidConfig),
    /// The model structure's number of parameters differs from the const generic `N`.
    #[error("the structure has {structure} parameters but the type holds {parameters}")]
    Dimension {
        /// Parameters the orders call for (`na + nb`, `na + nb + nc`).
        structure: usize,
        /// The type's `N`.
        parameters: usize,
    },
    /// `N = 0`: nothing to identify.
    #[error("an identifier needs at least one parameter")]
    NoParameters,
}

/// What became of one sample of a parameter adaptation algorithm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// `θ̂` (and `F`) were updated.
    Updated,
    /// Directional forgetting's dead zone: `‖φ‖₂ ≤ ε`, nothing changed.
    DeadZone,
    /// `φ` or `y` was non-finite: nothing changed.
    RejectedNonFinite,
    /// The update would have produced a non-finite `θ̂` or `F`: nothing changed.
    RejectedOverflow,
}

/// One sample's result of a parameter adaptation algorithm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptationStep {
    /// What became of the sample.
    pub status: Status,
    /// A-priori prediction error `ε⁰(t+1) = y(t+1) − θ̂ᵀ(t) φ(t)` (NaN when rejected as
    /// non-finite).
    pub prior_error: f64,
    /// A-posteriori error `ε(t+1) = y(t+1) − θ̂ᵀ(t+1) φ(t)`; equals `prior_error` when the state
    /// did not change (NaN when rejected as non-finite). The ARMAX regressors take it.
    pub posterior_error: f64,
    /// Excitation of the sample, `φᵀ F φ` with the gain before the update (NaN when rejected as
    /// non-finite): how much the sample can teach; small means "already known" or "no signal".
    pub excitation: f64,
    /// `‖φ‖₂` (the dead-zone measure of directional forgetting).
    pub regressor_norm: f64,
    /// Condition estimate after the step: for [`Rls`] a lower bound on `λmax(F)/λmin(F)` (the
    /// ratio of the UD diagonal factors); for [`NormalisedGradient`] that of its
    /// [`ExcitationMonitor`]. Large means some parameter direction is poorly excited.
    pub condition: f64,
    /// `condition` exceeds the config's `max_condition`: the regressor is ill-conditioned or
    /// rank-deficient over the data seen, and the estimate is not to be trusted for a redesign.
    pub ill_conditioned: bool,
    /// The trace bound was active: `F` was scaled down to it in this step.
    pub covariance_bounded: bool,
}
