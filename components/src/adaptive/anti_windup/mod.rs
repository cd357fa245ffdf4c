//! Anti-windup MRAC of Karason & Annaswamy (study 003, "Anti-windup solutions: 1. magnitude
//! saturation" and "2. adaptive reset control"; S. Karason and A. M. Annaswamy, IEEE TAC 1994).
//!
//! Why it exists: a plain MRAC law adapts on the tracking error `e`. When the actuator saturates,
//! part of `e` is caused by the missing control `Δu = sat(u) − u`, not by wrong gains, yet the law
//! keeps adapting on it: the gains wind up, and on an unstable plant the state can leave the
//! region from which the bounded control can bring it back. Karason & Annaswamy remove from `e`
//! the part the saturation explains, with an auxiliary error driven by `Δu`:
//!
//! | | equation (study 003, slide 28) |
//! |---|---|
//! | plant | `ẋ = A x + B Λ sat(u)`, `Λ = diag(λ)` unknown, `sign λ` known |
//! | reference model | `ẋ_m = A_m x_m + B_m r` |
//! | control | `u = K_xᵀ x + K_rᵀ r = Kᵀ ω`, `ω = [x; r]` |
//! | saturation error | `Δu = sat(u) − u` |
//! | auxiliary error | `ė_Δ = A_m e_Δ + B diag(λ̂) Δu`, `e_u = e − e_Δ`, `e = x − x_m` |
//! | gains | `K̇ = −Γ ω (Bᵀ P e_u)ᵀ diag(sign λ)` (the slide's `−Γ diag(sign λ) Bᵀ P e_u xᵀ` for `u = K x`) |
//! | λ̂ | `λ̂̇ = Γ_λ diag(Δu) Bᵀ P e_u` |
//!
//! with `A_mᵀ P + P A_m = −Q` ([`crate::math::solve_lyapunov_p`]). With ideal gains
//! `A + B Λ K_x*ᵀ = A_m`, `B Λ K_r*ᵀ = B_m`, the error `e_u` obeys
//! `ė_u = A_m e_u + B Λ K̃ᵀ ω − B diag(Δu) λ̃` (`K̃ = K − K*`, `λ̃ = λ̂ − λ`), and
//! `V = e_uᵀ P e_u + tr(K̃ᵀ Γ⁻¹ K̃ |Λ|) + λ̃ᵀ Γ_λ⁻¹ λ̃` has `V̇ = −e_uᵀ Q e_u` whatever `Δu` is —
//! the saturation no longer feeds the gains. With `anti_windup = false` the core is plain MRAC on
//! `e` (`e_Δ ≡ 0`, `λ̂` unused), for the comparison.
//!
//! **Sign convention.** This core keeps the slides' `e = x − x_m` so the equations above read as
//! printed; the rest of the library (and the telemetry) uses `x_m − x` — the node flips the sign
//! when it publishes.
//!
//! **The controller's model of the actuator.** `sat` is the configured magnitude limit
//! `u_min ≤ u ≤ u_max`, optionally with a rate limit `|u̇| ≤ rate_max` applied as a slew limit on the
//! command the controller sends (`|u_k − u_{k−1}| ≤ rate_max · T`). `Δu` is the total deficit of
//! the sent command, so a rate-limited command is explained by `e_Δ` like a magnitude-limited one;
//! this is exact when the real actuator applies the same limits. (The slides' section 3 designs a
//! separate rate-saturation law with a first-order actuator model and an `Â_Δ` adaptation; that
//! law is not implemented here.) The command sent is `sat(u)`; the actuator saturates again, which
//! changes nothing when the limits agree.
//!
//! **Integrator reset (slides 30–32).** Optional (`integral`): the plant is augmented with the
//! error-integral state `ẋ_c = H x_p − r` (so `x = [x_p; x_c]`, `B = [B_p; 0]`, `B_m = [·; −I]`),
//! which the controller integrates itself. The control feeds back `sat(x_c)` (limit
//! `|x_c,i| ≤ limit_i`): `u = K_pᵀ x_p + K_cᵀ sat(x_c) + K_rᵀ r`. The deficit that enters `e_Δ` and
//! the `λ̂` law is then `Δu + K_cᵀ Δc` with `Δc = sat(x_c) − x_c` (slide 31), while `K̇` uses the
//! unsaturated `x`. Reset: when an integral state has an extremum (`ẋ_c,i` changes sign between two
//! steps — the slide's condition (i), printed `x_c(t_r) = 0` in the OCR'd text, where a zero of
//! `x_c` itself would make the reset a no-op) while the last unsaturated command is large,
//! `‖u‖_∞ ≥ reset_u0` (condition (ii)), `x_c` jumps to `sat(x_c)`. What the slides leave open and
//! is chosen here: the limit is a constant per state (the slides allow `f_c(x_c, u)`), and at a
//! reset `e_Δ` absorbs the jump of `e` (`e_Δ,c += Δc`) so that `e_u` stays continuous — a reset is
//! not a parameter error and must not kick the gains.
//!
//! **Discretisation** (tested in `tests/anti_windup_core.rs`): the reference model is exact under
//! a zero-order hold ([`LinearReferenceModel`](super::LinearReferenceModel)); `e_Δ`, `K`, `λ̂` and `x_c` are **forward Euler** at
//! the controller period `T`: `z_{k+1} = z_k + T ż(z_k, …)`, all right-hand sides evaluated with
//! the values at `t_k`; the command at `t_k` uses `K_k`. Validation refuses a period for which
//! forward Euler is unstable: `ρ(I + T A_m) ≥ 1` (key `reference.a_m`), or the frozen-regressor
//! adaptive loop `d/dt [e; v] = [[A_m, B Λ], [−g sign(Λ) Bᵀ P, 0]] [e; v]` (`v = K̃ᵀ ω`,
//! `g = ωᵀ Γ ω`, exact for a frozen `ω`) having an eigenvalue `s` with `Re s < 0` but
//! `|1 + T s| ≥ 1`, for `|Λ| = λ_max` and any `g ≤ λ_max(Γ) · regressor_max²` (key `gamma`). For the
//! scalar case with `a_m = −1`, `p = 1/2`, `b = λ = 1` that is exactly `γ · regressor_max² · T < 2`.
//! The `λ̂` loop (active only while saturated) is not part of this check.
//!
//! Safeguards, like [`super::AdaptiveLaw`]: each column of `K` is bounded (projection of the
//! update direction, or a norm clip); `|λ̂_i|` is kept in `[lambda_min, lambda_max]` with the
//! known sign (so `e_Δ` never flips); divergence (`K`, `λ̂` or `u` non-finite, `‖K‖_F` or `|u_i|`
//! over their limits) trips adaptation off for good and returns `K` and `λ̂` to their initial
//! values — the nominal controller flies; adaptation runs only for `enable_at_s ≤ t < disable_at_s`
//! (outside, `K` and `λ̂` are frozen; `e_Δ` and `x_c` are still integrated).
//!
//! Files: `config` (the config and every check above, the forward-Euler ones included), `core`
//! (the step core). The gain, the bound on `K` and the divergence trip are the MRAC family's
//! (`adaptive/common.rs`).
mod config;
mod core;

pub use self::config::{AntiWindupConfig, AntiWindupDivergence, IntegralConfig, LambdaBounds};
pub use self::core::{AntiWindupError, AntiWindupMrac, AntiWindupStatus};
