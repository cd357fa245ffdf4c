//! The adaptive inner-loop library (issue 3, parts 2–7): reference models, baselines, basis
//! functions and the adaptive laws of studies 000, 001 and 003, each a pure step core.
//!
//! Why this module exists: every study flies the same structure — a reference model that says
//! how the aircraft should respond, a fixed baseline that makes the nominal plant do it, and an
//! adaptive augmentation `u_ad = Θᵀ Φ` that cancels the matched uncertainty the baseline does not
//! know about (study 000 Fig. 1, Eqs. (1)–(3), (18)–(24); study 001 Eqs. (83)–(89)). The pieces
//! are written once here and composed by config, so a scenario can fly "baseline alone" and
//! "baseline + law X" on the same plant and compare.
//!
//! What it holds:
//! - [`reference`](mod@reference): the per-axis second-order handling-qualities model of study
//!   000 (Eqs. (20)–(23), [`SecondOrderReferenceModel`]) and a general `ẋ_m = A_m x_m + B_m r`
//!   ([`LinearReferenceModel`]), both discretised exactly (zero-order hold) at the controller rate,
//!   and study 001's sine reference ([`ReferenceConfig`](reference::ReferenceConfig));
//! - [`baseline`]: PI + dynamic inversion with pseudo-inverse allocation (study 000 Eq. (24),
//!   [`PiDynamicInversion`]), LQR with integral action ([`LqrIntegral`]), fixed state feedback
//!   ([`StateFeedback`]);
//! - [`basis`]: the basis vector `Φ` by name — study 000 Eq. (19) and the sigma-pi set of study
//!   001 Eqs. (86)–(88) ([`Basis`]);
//! - [`law`]: MRAC, σ-modification, e-modification and the optimal control modification (study
//!   000 Table 1 and Eq. (10); study 003's Lyapunov function), with the safeguards every law
//!   carries: projection or a norm clip on the weights, disable-on-divergence, and an on/off
//!   window in scenario time ([`AdaptiveLaw`]);
//! - [`inner_loop`]: study 000's architecture assembled (second-order reference + PI/DI +
//!   optional augmentation) as one core ([`InnerLoopController`]);
//! - [`state_loop`]: the full-state loop whose reference model is its baseline's nominal closed
//!   loop, including study 001's slow-actuator matching in vector form ([`StateLoopController`]);
//! - [`scalar`]: study 001's scalar controller — slow-actuator or unmodified command, MRAC or
//!   OCM — in closed form for one state ([`scalar::ScalarController`]);
//! - [`l1`]: study 002's L1 adaptive controller with its L1-gain condition
//!   ([`l1::L1Controller`]);
//! - [`anti_windup`]: study 003's anti-windup MRAC of Karason & Annaswamy
//!   ([`anti_windup::AntiWindupMrac`]).
//!
//! What they share — matrices as configs write them, the repeated config checks, the
//! forward-Euler map, and the safeguards (the gain `Γ`, the weight bound, the divergence trip, the
//! window) — is written once in `common`.
//!
//! Conventions (all cores): the tracking error is `e = x_m − x`; the adaptive term is
//! **subtracted** from what the baseline demands (`v − u_ad` for dynamic inversion,
//! `u_bl − u_ad` for the others), so the error dynamics are `ė = A_m e + B (Θ − Θ*)ᵀ Φ` for a
//! matched uncertainty `Θ*ᵀ Φ`.
//!
//! **A correction to study 000's Eq. (30).** With `A_m = [[0, I], [−K_i, −K_p]]`, `B = [0; I]`
//! and `Q = 2I` (Eqs. (26)–(28)), the OCM term evaluates to `Bᵀ P A_m⁻¹ B = −K_i⁻²`, not the
//! printed `−K_i⁻¹` (which holds for `Q₁₁ = 2 K_i`, `Q₂₂ = 2I`). So the laws never hard-code it:
//! [`AdaptiveLaw::new`] computes `P` with [`crate::math::solve_lyapunov_p`] and
//! `W = Bᵀ P A_m⁻¹ B` from it, for whatever `A_m`, `B`, `Q` the configuration gives; the test
//! `ocm_term_matches_the_corrected_eq_30` (`tests/adaptive_laws.rs`) checks both cases.
//!
//! Discretisation (stated once, tested in `tests/adaptive_laws.rs`): reference models and the
//! LQR plant model are exact under a zero-order hold; the PI and LQR integrators and the weights
//! are **forward Euler** at the controller period, `Θ_{k+1} = Θ_k + T Θ̇(Θ_k, e_k, Φ_k)`, with
//! the projection (or the norm clip) applied at every step; the command at `t_k` uses `Θ_k`.
//!
//! Design decision: sizes are run-time (`DMatrix`/`DVector`, sized in `new`) and every `step`
//! works in place on preallocated buffers (`gemv`, `copy_from`, loops), so no step allocates
//! (`tests/adaptive_no_alloc.rs` counts). The alternative, const-generic sizes
//! (`SMatrix<f64, N, K>`), was rejected: the basis length is chosen by name in a scenario file,
//! so the sizes are not known at compile time, and every composition would be generic over five
//! dimensions.
//!
//! ```
//! use aeroloop_components::adaptive::{ErrorDynamics, AdaptiveLaw, AdaptiveLawConfig,
//!     LawConfig, GainConfig, WeightBoundConfig, DivergenceConfig};
//! use nalgebra::DMatrix;
//! // Scalar plant, a_m = −5, b = 1, Q = 1, OCM with ν = 0.5 and Γ = 100 on Φ = [x].
//! let config = AdaptiveLawConfig {
//!     law: LawConfig::Ocm { nu: 0.5 },
//!     gamma: GainConfig::Scalar(100.0),
//!     q: vec![vec![1.0]],
//!     bound: WeightBoundConfig::Projection { theta_max: 10.0, epsilon: 0.1 },
//!     divergence: DivergenceConfig { max_weight_norm: 9.0, max_u_ad: 1e3 },
//!     enable_at_s: 0.0,
//!     disable_at_s: None,
//!     theta0: None,
//!     regressor_norm: None,
//! };
//! let model = ErrorDynamics::new(DMatrix::from_element(1, 1, -5.0), DMatrix::from_element(1, 1, 1.0));
//! let mut law = AdaptiveLaw::new(&config, &model, 1, 0.01)?;
//! // W = Bᵀ P A_m⁻¹ B = p b² / a_m with p = 1/10.
//! assert!((law.ocm_term()[(0, 0)] - (0.1 / -5.0)).abs() < 1e-12);
//! let status = law.step(0.0, &[0.2], &[1.0])?;
//! assert!(status.active && !status.diverged);
//! assert_eq!(law.u_ad(), &[0.0]); // Θ₀ = 0: the first command carries no adaptation
//! assert!(law.weights()[(0, 0)] < 0.0); // Θ̇ = −Γ Φ e p b < 0
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod anti_windup;
pub mod baseline;
pub mod basis;
mod common;
pub mod inner_loop;
pub mod l1;
pub mod law;
pub mod reference;
pub mod scalar;
pub mod slow_surface;
pub mod state_loop;

pub use baseline::{
    LqrIntegral, LqrIntegralConfig, PiDynamicInversion, PiDynamicInversionConfig, StateFeedback,
    StateFeedbackConfig,
};
pub use basis::{Basis, BasisConfig, BasisInputs, BasisTerm, PlantDimensions, MAX_BASIS_LEN};
pub use common::{AdaptiveStatus, DivergenceConfig, GainConfig, Rows, WeightBoundConfig};
pub use inner_loop::{
    AugmentationConfig, InnerLoopConfig, InnerLoopController, InnerLoopInputs, InnerLoopOutput,
};
pub use law::{
    AdaptiveLaw, AdaptiveLawConfig, AdaptiveLawError, ErrorDynamics, ErrorPropagation, LawConfig,
    EULER_CHECK_REGRESSOR_NORM,
};
pub use reference::{
    LinearReferenceConfig, LinearReferenceModel, LinearReferenceSample, SecondOrderAxis,
    SecondOrderAxisConfig, SecondOrderReferenceConfig, SecondOrderReferenceModel,
    SecondOrderSample,
};
pub use slow_surface::{SlowSurface, SlowSurfaceConfig};
pub use state_loop::{
    SlowActuatorConfig, SlowActuatorLawInput, StateBaselineConfig, StateFeedbackDesignConfig,
    StateLoopConfig, StateLoopController, StateLoopOutput,
};
