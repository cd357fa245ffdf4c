//! L1 adaptive control of study 002 (Wang, Hovakimyan, Wise, Lavretsky, AIAA 2008-6658): state
//! predictor, projection-based adaptive laws, the filtered control law, and the L1-gain condition.
//!
//! Why L1 and not another MRAC: MRAC with a fast adaptive gain puts the adaptation's high-frequency
//! content straight into the command. L1 estimates as fast as the CPU allows against a *predictor*
//! (not the reference model) and passes the estimate to the command only through a low-pass filter
//! `C(s)`; the filter bandwidth alone then sets the robustness / performance trade-off (study 002,
//! §IV.D and Tables 2–3: the time-delay margin depends on `C(s)`, not on Γ).
//!
//! The plant (Eqs. (6)–(7), (58)): `ẋ = A x + B1 [ω u + K0(t, x)] + B2 z_c` with `ω = diag(ω_i)`
//! unknown in `[ω_l, ω_u] ⊂ (0, ∞)` (loss of control effectiveness). `x = [x_p; x_c]` is the
//! *extended* state: the plant states measured by the estimator, then the baseline controller's own
//! states (e.g. the integrators of an LQR-PI), which this core integrates itself from the rows of
//! `A` and `B2` (their rows of `B1` must be zero: the command does not drive the controller).
//! - baseline (Eqs. (5), (14)): `u_L = K_x x + K_z z_c`, given or `K_x = −K_lqr` from
//!   [`crate::math::lqr`]; `A_m = A + B1 K_x` (Hurwitz), `B_m = B2 + B1 K_z`;
//! - state predictor (Eq. (27)):
//!   `x̂̇ = A_m x̂ + B_m z_c + B1 (ω̂ u_ad + θ̂ ‖x‖∞ + σ̂ + k̂_xᵀ x + k̂_zᵀ z_c)`, `x̂(0) = x(0)`;
//! - adaptive laws (after Eq. (27)), `x̃ = x̂ − x`, `s = B1ᵀ P x̃` (so `x̃ᵀ P B1 = sᵀ`):
//!   `ω̂̇_i = Γ Proj(ω̂_i, −s_i u_ad,i)`, `θ̂̇_i = Γ Proj(θ̂_i, −s_i ‖x‖∞)`,
//!   `σ̂̇_i = Γ Proj(σ̂_i, −s_i)`, `k̂̇_x,i = Γ Proj(k̂_x,i, −s_i x)`, `k̂̇_z,i = Γ Proj(k̂_z,i, −s_i z_c)`
//!   with `P A_m + A_mᵀ P = −Q` ([`crate::math::solve_lyapunov_p`]); the projection is
//!   [`crate::math::IntervalProjection`] on `ω̂_i ∈ [ω_l, ω_u]`, `θ̂_i ∈ [−θ_b, θ_b]`,
//!   `σ̂_i ∈ [−σ_b, σ_b]` and [`crate::math::Projection`] on each column `‖k̂_x,i‖ ≤ L_x`,
//!   `‖k̂_z,i‖ ≤ L_z` (Eq. (28): the compact sets);
//! - control law (Eqs. (30)–(31)): `u_ad(s) = −k D(s) r̂(s)`,
//!   `r̂ = ω̂ u_ad + θ̂ ‖x‖∞ + σ̂ + k̂_xᵀ x + k̂_zᵀ z_c`, per axis with the same strictly proper
//!   `D(s)`, giving `C_i(s) = ω_i k_i D(s) / (1 + ω_i k_i D(s))` (Eq. (20)); `D = 1/s` gives
//!   `C = ω k / (s + ω k)` (Eqs. (21)–(22)); any other `D(s) = N(s)/Den(s)` with a pole at 0
//!   (so `C(0) = 1`) is the shaped filter, e.g. the paper's `C1` (see below);
//! - the L1-gain condition (Eq. (26) in the limit of Remark 2): `‖G‖_L1 (L_g + L_x) < 1` with
//!   `G(s) = H(s)(I − C(s))`, `H = (sI − A_m)⁻¹ B1`, `L_g` the Lipschitz bound of `K0` (the
//!   config's `lipschitz`) and `L_x = max(|ω_l − 1|, |ω_u − 1|) ‖K_x‖_L1` (Eq. (23)) from the
//!   design: a failure turns the baseline into uncertainty, `k_x = (ω − I) K_x` (Eq. (17)). `L_z`
//!   multiplies only `‖z_c‖∞` in Eq. (26) and vanishes from the limit; it is reported, not
//!   required. `‖G‖_L1` is evaluated on a grid of [`OMEGA_GRID`] points of `[ω_l, ω_u]` (ends
//!   included), so the condition is checked there, not proven between the points
//!   ([`l1_norm`], [`L1Design::l1_condition`]). The stability of `C_i(s)` over the whole of
//!   `[ω_l k_i, ω_u k_i]`, on the other hand, is exact
//!   ([`FilterRealisation::imaginary_axis_gains`]).
//!
//! **Discretisation** (a stated choice, tested in `tests/l1_core.rs`). The controller runs every
//! `T`; the command `u = u_L + u_ad` is computed at `t_k` and held over `[t_k, t_k + T)`.
//! - `D(s)` is realised in controllable canonical form and discretised **exactly** under the
//!   zero-order hold ([`crate::math::zoh`]) with `r̂_k` held. Because `u_ad` is itself held, the
//!   sampled loop `u_ad = −k D (ω u_ad + …)` is the exact sampled-data loop; for `D = 1/s` its pole
//!   is `1 − ω k T` instead of `e^{−ω k T}` (the continuous `C(s)`): an `O((ω k T)²)` per-step
//!   difference, `< 0.4 %` of the step response at `ω k T = 0.02`;
//! - the predictor is exact ZOH with its inputs held over each **sub-step** `h = T / substeps`;
//! - the laws are **forward Euler** with step `h` (rates evaluated at `x̃_j`), the projection
//!   applied to the rate, then each estimate clipped back to its set (an Euler step can overshoot
//!   the boundary by `O(Γ h)`); the predictor step that follows uses the *updated* estimates.
//!   Why this order: for a large Γ the predictor/law loop is a lightly damped oscillation of
//!   frequency `≈ √(Γ B1ᵀ P B1)` (its damping comes only from `A_m`), which a fully explicit
//!   Euler step amplifies unless `h ω² < 2 |damping|`: for the pitch example of the tests the
//!   explicit order was unstable already at Γ = 10⁵, `h = 0.1 ms` (spectral radius 1.0005). The
//!   semi-implicit (symplectic-Euler) order is stable up to `h ω ≈ 2`: there, up to Γ ≈ 10⁶ at
//!   `h = 1 ms` (Γ = 3·10⁶ is refused, 3.54);
//! - sub-steps (`substeps > 1`) run predictor and laws several times per frame with `x`, `z_c` and
//!   `u_ad` held: the measured state only changes at frames, but the fast predictor/law loop — the
//!   one that a large Γ makes stiff — gets a smaller step.
//!
//! Forward-Euler stability of the law is checked at validation: with a frozen regressor `φ`
//! (`‖φ‖ ≤ ρ`, the config's `regressor_bound`), `ς = θ̃ᵀ φ` obeys the σ̂ law with gain `Γ ρ²`, and
//! the discrete loop `ς_{j+1} = ς_j − h Γ ρ² B1ᵀ P x̃_j`, `x̃_{j+1} = A_d x̃_j + B_d1 ς_{j+1}` must have
//! spectral radius `< 1`; otherwise `gamma` is refused (raise `substeps` or lower Γ). The check
//! is necessary, not sufficient: the measured state is sampled once per frame, which puts a floor
//! under `x̃` that the laws then chase — in the pitch example at `T = 1 ms`, Γ = 10⁷ with 10
//! sub-steps passes the check but trips the divergence guard, and the prediction error stops
//! shrinking beyond Γ ≈ 10⁶ ("adaptation as fast as the CPU permits" is bounded by the sampling).
//!
//! **A correction to study 002's `D1(s)`.** With `k = 20`, the printed
//! `D1 = (6s+1)²/(s(3.2s² + 28.8s + 28.05))` does not give the printed
//! `C1 = (6s+1)² / ((0.05s+1)(8s+1)²)`: from `k D1 = C1/(1 − C1)`,
//! `(0.05s+1)(8s+1)² − (6s+1)² = s(3.2s² + 28.8s + 4.05)`, so
//! `D1 = (6s+1)² / (20 s (3.2s² + 28.8s + 4.05))` — constant term 4.05, not 28.05, and a factor
//! `1/k`. `tests/l1_core.rs` checks the step response of both against `C1`'s closed form.
//!
//! Safeguards, like [`super::AdaptiveLaw`]'s: every estimate stays in its projection set; a
//! non-finite or over-limit `u_ad` or estimate norm trips adaptation off for good (`u_ad = 0`, the
//! baseline alone flies, [`AdaptiveStatus::diverged`](super::AdaptiveStatus::diverged) once); adaptation runs for
//! `enable_at_s ≤ t < disable_at_s`, and outside that window `u_ad = 0`, the estimates are frozen,
//! the filter is at rest and the predictor follows the measured state; the first active frame
//! copies the state of *that* frame into `x̂`, so switching on starts from `x̃ = 0`. The weight-norm
//! trip's `max_weight_norm` must lie below the largest norm the projection sets allow
//! ([`L1Config::estimate_norm_bound`]), or it could never fire.
//!
//! Design decision: run-time sizes (`DMatrix`, slices) preallocated in `new`, loops in `step`
//! (no allocation: `tests/l1_no_alloc.rs`), as in [`super::law`]. The rejected alternative —
//! rebuilding the closed-loop `C(s)` with the current `ω̂` and its matrix exponential every step —
//! allocates and is not what the held command does.
//!
//! Files: `config` (the config, its checks and the design, built in named steps — plant,
//! baseline, laws, filter, reference — with the forward-Euler check), `norm` (the L1 norm and the
//! L1-gain condition), `core` (the step core). The window, the divergence trip and the column clip
//! are the adaptive family's (`adaptive/common.rs`).
//!
//! ```
//! use aeroloop_components::adaptive::l1::{l1_norm};
//! use nalgebra::DMatrix;
//! // H = 1/(s + 1): impulse response e^{−t}, ‖H‖_L1 = 1.
//! let a = DMatrix::from_element(1, 1, -1.0);
//! let b = DMatrix::from_element(1, 1, 1.0);
//! let c = DMatrix::from_element(1, 1, 1.0);
//! let norm = l1_norm(&a, &b, &c, 1e-6)?;
//! assert!((norm.norm - 1.0).abs() < 1e-5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
mod config;
mod core;
mod norm;

pub use self::config::{
    euler_spectral_radius, realise_filter, FilterRealisation, L1BaselineConfig, L1BoundsConfig,
    L1Config, L1Design, L1FilterConfig, L1TelemetryKind, CHECK_TOLERANCE, OMEGA_GRID,
};
pub use self::core::{L1Controller, L1Output};
pub use self::norm::{l1_norm, L1Condition, L1Norm, L1NormError};
