//! The adaptive laws of study 000's Table 1, with the safeguards every law carries.
//!
//! On the error dynamics `ė = A_m e + B (Θ − Θ*)ᵀ Φ` ([`ErrorDynamics`]), with `P` solving
//! `P A_m + A_mᵀ P = −Q` (study 000 Eq. (11), [`crate::math::solve_lyapunov_p`]),
//! `s = Bᵀ P e` (so `eᵀ P B = sᵀ`) and `u_ad = Θᵀ Φ`:
//!
//! | law | update | source |
//! |---|---|---|
//! | MRAC | `Θ̇ = −Γ Φ eᵀ P B` | study 000 Table 1; study 003 |
//! | σ-modification | `Θ̇ = −Γ (Φ eᵀ P B + σ Θ)` | Table 1 |
//! | e-modification | `Θ̇ = −Γ (Φ eᵀ P B + μ ‖eᵀ P B‖ Θ)` | Table 1 |
//! | OCM | `Θ̇ = −Γ Φ (eᵀ P B − ν Φᵀ Θ Bᵀ P A_m⁻¹ B)` | Eq. (10), Table 1 |
//!
//! `Γ` is a scalar, a diagonal or a full symmetric positive-definite matrix (`N × N`, `N` basis
//! functions); `Θ` is `N × k` (`k` inputs of `B`). For MRAC on a matched uncertainty
//! `V = eᵀ P e + tr((Θ − Θ*)ᵀ Γ⁻¹ (Θ − Θ*))` has `V̇ = −eᵀ Q e ≤ 0` (study 003). The OCM term
//! `W = Bᵀ P A_m⁻¹ B` is computed from `P` at construction, never hard-coded: for study 000's
//! PI/DI loop with `Q = 2I` it is `−K_i⁻²`, not the printed Eq. (30)'s `−K_i⁻¹` (see the parent
//! module's docs).
//!
//! Safeguards (all laws):
//! - **weight bound**, applied at every step to each column `θ_j` of `Θ` (the weights of one
//!   input): the projection operator of [`crate::math::Projection`] on the update direction,
//!   `θ̇_j = Proj(θ_j, −(Γ Y)_j)` (for a scalar `Γ` this is exactly `Γ Proj(θ_j, −Y_j)`; applied
//!   to the direction it keeps `‖θ_j‖ ≤ θ_max` for any positive-definite `Γ`), or a norm clip
//!   after the step (`θ_j ← θ_j · max_norm/‖θ_j‖` when over);
//! - **disable on divergence**: when `u_ad` or `Θ` is non-finite, `|u_ad|_∞ > max_u_ad` or
//!   `‖Θ‖_F > max_weight_norm`, adaptation trips off for good (until [`AdaptiveLaw::reset`]):
//!   `u_ad = 0` from that step on, so the baseline alone flies, and the step's
//!   [`AdaptiveStatus::diverged`](super::AdaptiveStatus::diverged) event is raised once;
//! - **on/off by scenario time**: adaptation runs for `enable_at_s ≤ t < disable_at_s`;
//!   outside, `u_ad = 0` and `Θ` is frozen.
//!
//! Discretisation: forward Euler at the controller period `T`,
//! `Θ_{k+1} = Θ_k + T Θ̇(Θ_k, e_k, Φ_k)`, the bound applied per step; the command at `t_k` uses
//! `Θ_k`. `tests/adaptive_laws.rs` checks it against the closed form of a scalar case
//! (first-order convergence in `T`).
//!
//! Files: `config` (the law's config, its checks and the forward-Euler check of `Γ·T`, with the
//! [`ErrorDynamics`] it is made on), `core` (the step core). The gain, the bound, the divergence
//! trip and the window are the folder's shared pieces (`adaptive/common.rs`), which the
//! anti-windup law and L1 use as well.
mod config;
mod core;

pub use self::config::{
    AdaptiveLawConfig, ErrorDynamics, ErrorPropagation, LawConfig, EULER_CHECK_REGRESSOR_NORM,
};
pub use self::core::{AdaptiveLaw, AdaptiveLawError};
