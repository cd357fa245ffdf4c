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
//! a zero-order hold ([`LinearReferenceModel`]); `e_Δ`, `K`, `λ̂` and `x_c` are **forward Euler** at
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
use super::law::{GainConfig, WeightBoundConfig};
use super::reference::{LinearReferenceConfig, LinearReferenceModel};
use super::{checked_matrix, to_matrix, Rows};
use crate::config::{Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, eigenvalues, solve_lyapunov_p, LengthMismatch, Projection};
use nalgebra::{Cholesky, DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// The range of `|λ̂_i|` (the designer's range of the unknown input effectiveness).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LambdaBounds {
    /// Smallest `|λ̂_i|` (> 0).
    pub min: f64,
    /// Largest `|λ̂_i|` (> `min`).
    pub max: f64,
}

/// When adaptation is declared divergent and tripped off.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AntiWindupDivergence {
    /// Trip when `‖K‖_F` exceeds this (> 0).
    pub max_gain_norm: f64,
    /// Trip when any unsaturated `|u_i|` exceeds this (> 0).
    pub max_command: f64,
}

/// The error-integral augmentation with its saturation and reset (slides 30–32).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IntegralConfig {
    /// `H` in `ẋ_c = H x_p − r` (`n_c × n_p`; `n_c` = the number of references).
    pub h: Rows,
    /// `|sat(x_c)_i| ≤ limit[i]` (> 0), one per integral state.
    pub limit: Vec<f64>,
    /// Reset `x_c ← sat(x_c)` at an extremum of `x_c` while `‖u‖_∞ ≥ reset_u0`.
    #[serde(default)]
    pub reset: bool,
    /// The command magnitude above which a reset may happen (≥ 0).
    #[serde(default)]
    pub reset_u0: f64,
}

fn yes() -> bool {
    true
}

/// The anti-windup MRAC law (module docs). Dimensions: `n` states (`n_p` measured plus `n_c`
/// integral states), `m` inputs, `n_r` references, `N = n + n_r` regressor entries.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AntiWindupConfig {
    /// `ẋ_m = A_m x_m + B_m r` (`A_m` `n × n` Hurwitz, `B_m` `n × n_r`).
    pub reference: LinearReferenceConfig,
    /// `B` (`n × m`), the known input directions (`Λ` scales them).
    pub b: Rows,
    /// `sign λ_i`, each `1` or `−1` (`m` entries).
    pub lambda_sign: Vec<f64>,
    /// `λ̂(0)` (`m` entries, the known signs, within `lambda_bounds`; default `sign λ`, its
    /// magnitude 1 clamped into the bounds).
    #[serde(default)]
    pub lambda0: Option<Vec<f64>>,
    /// The range of `|λ̂_i|`.
    pub lambda_bounds: LambdaBounds,
    /// `Q` (`n × n` symmetric positive definite) of `A_mᵀ P + P A_m = −Q`.
    pub q: Rows,
    /// `Γ` over `ω = [x; r]`: scalar, diagonal (`N`) or full (`N × N`) symmetric positive definite.
    pub gamma: GainConfig,
    /// `Γ_λ`: scalar, diagonal (`m`) or full (`m × m`) symmetric positive definite.
    pub gamma_lambda: GainConfig,
    /// Lower magnitude limits of the controller's actuator model (`m`).
    pub u_min: Vec<f64>,
    /// Upper magnitude limits (`m`, each > `u_min`).
    pub u_max: Vec<f64>,
    /// Rate limits, 1/s (`m`, each > 0; absent: no rate limit).
    #[serde(default)]
    pub rate_max: Option<Vec<f64>>,
    /// `true`: Karason–Annaswamy (adapt on `e_u`); `false`: plain MRAC on `e`.
    #[serde(default = "yes")]
    pub anti_windup: bool,
    /// `K(0)` (`N` rows of `m`: the rows of `K_x` then `K_r`; default zero).
    #[serde(default)]
    pub k0: Option<Rows>,
    /// The bound on each column of `K`.
    pub bound: WeightBoundConfig,
    /// The divergence trip.
    pub divergence: AntiWindupDivergence,
    /// The largest `‖ω‖ = ‖[x; r]‖` the forward-Euler check covers (> 0).
    pub regressor_max: f64,
    /// Adaptation starts at this scenario time, s (default 0).
    #[serde(default)]
    pub enable_at_s: f64,
    /// Adaptation stops at this scenario time, s (default never).
    #[serde(default)]
    pub disable_at_s: Option<f64>,
    /// The error-integral augmentation and its reset (default none).
    #[serde(default)]
    pub integral: Option<IntegralConfig>,
}

/// The matrices of a valid config.
struct Parts {
    a_m: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    h: Option<DMatrix<f64>>,
    n_r: usize,
}

fn symmetric_positive_definite(m: &DMatrix<f64>) -> bool {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    m.is_square()
        && (m - m.transpose()).amax() <= 1e-10 * scale
        && Cholesky::new(m.clone()).is_some()
}

/// Checks a gain of size `len` and returns its largest eigenvalue when valid.
fn check_gain(c: &mut Checks, key: &str, g: &GainConfig, len: Option<usize>) -> Option<f64> {
    match g {
        GainConfig::Scalar(v) => {
            c.positive(key, *v);
            (v.is_finite() && *v > 0.0).then_some(*v)
        }
        GainConfig::Diagonal(d) => {
            if let Some(len) = len.filter(|l| *l != d.len()) {
                c.fail(key, &format!("must have {len} entries, got {}", d.len()));
                return None;
            }
            if d.is_empty() {
                c.fail(key, "must not be empty");
                return None;
            }
            let mut ok = true;
            for (i, &v) in d.iter().enumerate() {
                ok &= v.is_finite() && v > 0.0;
                c.positive(&format!("{key}[{i}]"), v);
            }
            ok.then(|| d.iter().copied().fold(0.0, f64::max))
        }
        GainConfig::Matrix(rows) => {
            let m = checked_matrix(c, key, rows, (len, len), "square, one row per entry")?;
            if !symmetric_positive_definite(&m) {
                c.fail(
                    key,
                    "must be symmetric positive definite (its Cholesky factorisation fails)",
                );
                return None;
            }
            Some(SymmetricEigen::new(m).eigenvalues.max())
        }
    }
}

impl AntiWindupConfig {
    /// Every problem of this config for a controller running every `period_s` seconds (empty
    /// when valid); keys are relative to the config (`reference.a_m`, `gamma`, `u_max[0]`, …).
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let _ = self.check(&mut c, period_s);
        c.finish()
    }

    /// The number of measured plant states `n_p` (`n` minus the integral states), when the
    /// matrices are well formed.
    #[must_use]
    pub fn plant_states(&self) -> Option<usize> {
        let n = self.reference.a_m.len();
        let n_c = self.integral.as_ref().map_or(0, |i| i.h.len());
        n.checked_sub(n_c)
    }

    /// The number of references `n_r` (columns of `B_m`).
    #[must_use]
    pub fn references(&self) -> usize {
        self.reference.b_m.first().map_or(0, Vec::len)
    }

    fn check(&self, c: &mut Checks, period_s: f64) -> Option<Parts> {
        c.positive("period_s", period_s);
        c.nested("reference", self.reference.validate());
        let a_m = to_matrix(&self.reference.a_m)
            .ok()
            .filter(|a| a.is_square() && is_hurwitz(a));
        let n = a_m.as_ref().map(DMatrix::nrows);
        let b_m = to_matrix(&self.reference.b_m)
            .ok()
            .filter(|b| n == Some(b.nrows()));
        let n_r = b_m.as_ref().map(DMatrix::ncols);
        let b = checked_matrix(c, "b", &self.b, (n, None), "states × inputs, like a_m");
        let m = b.as_ref().map(DMatrix::ncols);
        let q = checked_matrix(c, "q", &self.q, (n, n), "states × states, like a_m");
        let q = q.filter(|q| {
            let ok = symmetric_positive_definite(q);
            if !ok {
                c.fail(
                    "q",
                    "must be symmetric positive definite (its Cholesky factorisation fails)",
                );
            }
            ok
        });
        let per_input = |c: &mut Checks, key: &str, v: &[f64]| -> bool {
            match m {
                Some(m) if v.len() != m => {
                    c.fail(
                        key,
                        &format!("must have one entry per input ({m}), got {}", v.len()),
                    );
                    false
                }
                _ => true,
            }
        };
        if per_input(c, "lambda_sign", &self.lambda_sign) {
            for (i, &s) in self.lambda_sign.iter().enumerate() {
                if s != 1.0 && s != -1.0 {
                    c.fail(
                        &format!("lambda_sign[{i}]"),
                        &format!("must be 1 or -1, got {s}"),
                    );
                }
            }
        }
        let LambdaBounds { min: lo, max: hi } = self.lambda_bounds;
        c.positive("lambda_bounds.min", lo);
        c.finite_and(
            "lambda_bounds.max",
            hi,
            hi > lo,
            "must be > lambda_bounds.min",
        );
        if let Some(l0) = &self.lambda0 {
            if per_input(c, "lambda0", l0) {
                for (i, (&l, &s)) in l0.iter().zip(&self.lambda_sign).enumerate() {
                    if !(l.is_finite() && l * s > 0.0 && (lo..=hi).contains(&l.abs())) {
                        c.fail(
                            &format!("lambda0[{i}]"),
                            &format!("must have sign {s} and magnitude in [{lo}, {hi}], got {l}"),
                        );
                    }
                }
            }
        }
        let big_n = n.zip(n_r).map(|(n, r)| n + r);
        let gamma_max = check_gain(c, "gamma", &self.gamma, big_n);
        let _ = check_gain(c, "gamma_lambda", &self.gamma_lambda, m);
        let mut limits_ok = per_input(c, "u_min", &self.u_min) & per_input(c, "u_max", &self.u_max);
        if self.u_min.len() != self.u_max.len() {
            c.fail("u_max", "must have as many entries as u_min");
            limits_ok = false;
        }
        if limits_ok {
            for (i, (&lo, &hi)) in self.u_min.iter().zip(&self.u_max).enumerate() {
                if c.finite(&format!("u_min[{i}]"), lo) {
                    c.finite_and(
                        &format!("u_max[{i}]"),
                        hi,
                        hi > lo,
                        &format!("must be > u_min[{i}] = {lo}"),
                    );
                }
            }
        }
        if let Some(rate) = &self.rate_max {
            if per_input(c, "rate_max", rate) {
                for (i, &r) in rate.iter().enumerate() {
                    c.positive(&format!("rate_max[{i}]"), r);
                }
            }
        }
        if let Some(k0) = &self.k0 {
            let _ = checked_matrix(
                c,
                "k0",
                k0,
                (big_n, m),
                "one row per entry of [x; r], one column per input",
            );
        }
        match self.bound {
            WeightBoundConfig::Projection { theta_max, epsilon } => {
                c.positive("bound.theta_max", theta_max);
                c.positive("bound.epsilon", epsilon);
            }
            WeightBoundConfig::NormClip { max_norm } => c.positive("bound.max_norm", max_norm),
        }
        c.positive("divergence.max_gain_norm", self.divergence.max_gain_norm);
        c.positive("divergence.max_command", self.divergence.max_command);
        c.positive("regressor_max", self.regressor_max);
        c.finite("enable_at_s", self.enable_at_s);
        if let Some(off) = self.disable_at_s {
            c.finite_and(
                "disable_at_s",
                off,
                off > self.enable_at_s,
                "must be later than enable_at_s",
            );
        }
        let h = self.check_integral(c, a_m.as_ref(), b_m.as_ref(), b.as_ref());
        let (a_m, b, q, n_r) = (a_m?, b?, q?, n_r?);
        if self.integral.is_some() && h.is_none() {
            return None;
        }
        // Forward Euler of ė_Δ = A_m e_Δ at T.
        if period_s.is_finite() && period_s > 0.0 {
            let rho =
                spectral_radius(&(DMatrix::identity(a_m.nrows(), a_m.nrows()) + &a_m * period_s));
            if rho >= 1.0 {
                c.fail(
                    "reference.a_m",
                    &format!(
                        "forward Euler of ė_Δ = A_m e_Δ at T = {period_s} s is unstable (ρ(I + T A_m) = {rho:.4} ≥ 1): use a faster controller or a slower A_m"
                    ),
                );
            }
        }
        let sign_ok = self.lambda_sign.len() == b.ncols()
            && self.lambda_sign.iter().all(|s| *s == 1.0 || *s == -1.0);
        if let (Some(g), true, true) = (gamma_max, sign_ok, hi.is_finite() && hi > lo && lo > 0.0) {
            if period_s.is_finite()
                && period_s > 0.0
                && self.regressor_max.is_finite()
                && self.regressor_max > 0.0
            {
                if let Ok(p) = solve_lyapunov_p(&a_m, &q) {
                    let g_max = g * self.regressor_max * self.regressor_max;
                    if let Some(s) = euler_unstable_adaptive_loop(
                        &a_m,
                        &b,
                        &p,
                        &self.lambda_sign,
                        hi,
                        g_max,
                        period_s,
                    ) {
                        c.fail(
                            "gamma",
                            &format!(
                                "forward Euler of the adaptive loop is unstable at T = {period_s} s: with ‖ω‖ up to regressor_max = {} and |λ| = {hi}, the loop has the eigenvalue {:.3}{:+.3}i with |1 + T s| = {:.4} ≥ 1; lower Γ or regressor_max, or run the controller faster",
                                self.regressor_max, s.0, s.1, s.2
                            ),
                        );
                    }
                }
            }
        }
        Some(Parts { a_m, b, q, h, n_r })
    }

    fn check_integral(
        &self,
        c: &mut Checks,
        a_m: Option<&DMatrix<f64>>,
        b_m: Option<&DMatrix<f64>>,
        b: Option<&DMatrix<f64>>,
    ) -> Option<DMatrix<f64>> {
        let integral = self.integral.as_ref()?;
        let n = a_m.map(DMatrix::nrows);
        let n_c = integral.h.len();
        let n_p = n.and_then(|n| n.checked_sub(n_c)).filter(|p| *p > 0);
        if n.is_some() && n_p.is_none() {
            c.fail(
                "integral.h",
                &format!(
                    "has {n_c} rows but a_m only {} states: the plant needs at least one",
                    n.unwrap_or(0)
                ),
            );
        }
        let h = checked_matrix(
            c,
            "integral.h",
            &integral.h,
            (None, n_p),
            "integral states × plant states",
        )?;
        if let Some(n_r) = b_m.map(DMatrix::ncols) {
            if n_r != n_c {
                c.fail("integral.h", &format!("has {n_c} rows but there are {n_r} references (ẋ_c = H x_p − r needs one per integral state)"));
            }
        }
        if integral.limit.len() != n_c {
            c.fail(
                "integral.limit",
                &format!("must have {n_c} entries, got {}", integral.limit.len()),
            );
        }
        for (i, &l) in integral.limit.iter().enumerate() {
            c.positive(&format!("integral.limit[{i}]"), l);
        }
        c.non_negative("integral.reset_u0", integral.reset_u0);
        let (a_m, b_m, n_p) = (a_m?, b_m?, n_p?);
        // The integrator rows are known exactly: ẋ_c = H x_p − r, with no control input.
        let tol = 1e-12;
        let mut a_ok = true;
        let mut bm_ok = b_m.ncols() == n_c;
        for i in 0..n_c {
            for j in 0..a_m.ncols() {
                let want = if j < n_p { h[(i, j)] } else { 0.0 };
                a_ok &= (a_m[(n_p + i, j)] - want).abs() <= tol;
            }
            for j in 0..b_m.ncols() {
                let want = if i == j { -1.0 } else { 0.0 };
                bm_ok &= (b_m[(n_p + i, j)] - want).abs() <= tol;
            }
        }
        if !a_ok {
            c.fail("reference.a_m", "the integral rows (the last rows of integral.h's count) must be [H 0]: the integrator ẋ_c = H x_p − r is known exactly");
        }
        if !bm_ok {
            c.fail(
                "reference.b_m",
                "the integral rows must be −I: the integrator ẋ_c = H x_p − r is known exactly",
            );
        }
        if let Some(b) = b.filter(|b| b.nrows() == a_m.nrows()) {
            if (n_p..a_m.nrows()).any(|i| b.row(i).iter().any(|v| *v != 0.0)) {
                c.fail(
                    "b",
                    "the integral rows must be zero: the control does not drive the integrator",
                );
            }
        }
        (a_ok && bm_ok).then_some(h)
    }
}

/// Whether `a` is Hurwitz (the reference config reports it otherwise).
fn is_hurwitz(a: &DMatrix<f64>) -> bool {
    eigenvalues(a).is_some_and(|ev| ev.iter().all(|l| l.re < 0.0))
}

fn spectral_radius(a: &DMatrix<f64>) -> f64 {
    eigenvalues(a).map_or(f64::INFINITY, |ev| {
        ev.iter().map(|l| l.norm()).fold(0.0, f64::max)
    })
}

/// The first eigenvalue `s` (re, im, |1 + T s|) of the frozen-regressor loop (module docs) that is
/// stable in continuous time but not under forward Euler at `dt`, for `g` on a geometric grid up
/// to `g_max`.
fn euler_unstable_adaptive_loop(
    a_m: &DMatrix<f64>,
    b: &DMatrix<f64>,
    p: &DMatrix<f64>,
    sign: &[f64],
    lambda_max: f64,
    g_max: f64,
    dt: f64,
) -> Option<(f64, f64, f64)> {
    let (n, m) = b.shape();
    let mut mat = DMatrix::zeros(n + m, n + m);
    mat.view_mut((0, 0), (n, n)).copy_from(a_m);
    let bpt = b.transpose() * p;
    let scale = a_m.norm().max(f64::MIN_POSITIVE);
    const POINTS: usize = 40;
    for k in 0..POINTS {
        // g from g_max down to g_max · 1e−4.
        let g = g_max * 10f64.powf(-4.0 * k as f64 / (POINTS - 1) as f64);
        for i in 0..n {
            for j in 0..m {
                mat[(i, n + j)] = b[(i, j)] * sign[j] * lambda_max;
            }
        }
        for j in 0..m {
            for i in 0..n {
                mat[(n + j, i)] = -g * sign[j] * bpt[(j, i)];
            }
        }
        let ev = eigenvalues(&mat)?;
        for s in ev.iter() {
            let z = (1.0 + dt * s.re).hypot(dt * s.im);
            if s.re < -1e-9 * scale && z >= 1.0 {
                return Some((s.re, s.im, z));
            }
        }
    }
    None
}

/// Why an [`AntiWindupMrac`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AntiWindupError {
    /// The config is invalid (every problem, with its key).
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// The Lyapunov equation for `P` could not be solved.
    #[error("Lyapunov equation for P: {0}")]
    Lyapunov(String),
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AntiWindupStatus {
    /// `K` and `λ̂` were adapted this step.
    pub active: bool,
    /// Event: the divergence trip fired on this step (raised once).
    pub diverged: bool,
    /// The trip is latched.
    pub tripped: bool,
    /// The command was limited (`Δu ≠ 0`).
    pub saturated: bool,
    /// Event: an integral state was reset this step.
    pub reset: bool,
    /// `‖K‖_F` after the step.
    pub gain_norm: f64,
    /// `‖Δu‖` of this step's command.
    pub delta_u_norm: f64,
}

#[derive(Debug, Clone, PartialEq)]
enum Gain {
    Scalar(f64),
    Diagonal(DVector<f64>),
    Full(DMatrix<f64>),
}

impl Gain {
    fn new(g: &GainConfig, len: usize) -> Self {
        match g {
            GainConfig::Scalar(v) => Gain::Scalar(*v),
            GainConfig::Diagonal(d) => Gain::Diagonal(DVector::from_column_slice(d)),
            GainConfig::Matrix(rows) => Gain::Full(DMatrix::from_fn(len, len, |i, j| rows[i][j])),
        }
    }

    /// `out = Γ y` for a vector (no allocation).
    fn apply(&self, y: &DVector<f64>, out: &mut DVector<f64>) {
        match self {
            Gain::Scalar(g) => {
                out.copy_from(y);
                out.scale_mut(*g);
            }
            Gain::Diagonal(d) => out.zip_zip_apply(y, d, |o, yi, di| *o = di * yi),
            Gain::Full(m) => out.gemv(1.0, m, y, 0.0),
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Bound {
    Projection(Projection),
    NormClip(f64),
}

#[derive(Debug, Clone, PartialEq)]
struct Integral {
    h: DMatrix<f64>,
    limit: DVector<f64>,
    reset: bool,
    reset_u0: f64,
    xc: DVector<f64>,
    xc_dot: DVector<f64>,
    xc_dot_prev: DVector<f64>,
    has_prev: bool,
}

/// The anti-windup MRAC law of Karason & Annaswamy (module docs).
///
/// Call contract:
/// - [`AntiWindupMrac::new`]`(config, period_s)` validates (including the forward-Euler checks),
///   solves `A_mᵀ P + P A_m = −Q`, discretises the reference model and preallocates every buffer;
///   `K = K₀`, `λ̂ = λ̂₀`, `e_Δ = 0`, `x_c = 0`, the last command `0` (the rate limit starts from it).
/// - [`AntiWindupMrac::step`]`(t, x_p, r)` for `[t, t + T]`: computes `u = Kᵀ ω` with the values at
///   `t`, limits it ([`AntiWindupMrac::command`] is `sat(u)`, what to send), then advances
///   `x_m`, `e_Δ`, `K`, `λ̂` and `x_c` to `t + T` (forward Euler; exact ZOH for `x_m`). Successive
///   calls are one period apart. No allocation, no I/O.
/// - [`AntiWindupMrac::reset`] returns to the initial state and clears the trip.
#[derive(Debug, Clone, PartialEq)]
pub struct AntiWindupMrac {
    reference: LinearReferenceModel,
    a_m: DMatrix<f64>,
    b: DMatrix<f64>,
    p: DMatrix<f64>,
    pb: DMatrix<f64>,
    sign: DVector<f64>,
    lambda_lo: f64,
    lambda_hi: f64,
    lambda0: DVector<f64>,
    lambda_hat: DVector<f64>,
    gamma: Gain,
    gamma_lambda: Gain,
    u_min: DVector<f64>,
    u_max: DVector<f64>,
    rate_max: Option<DVector<f64>>,
    anti_windup: bool,
    k0: DMatrix<f64>,
    k: DMatrix<f64>,
    bound: Bound,
    max_gain_norm: f64,
    max_command: f64,
    enable_at_s: f64,
    disable_at_s: f64,
    period_s: f64,
    integral: Option<Integral>,
    n_p: usize,
    tripped: bool,
    e_delta: DVector<f64>,
    u_prev: DVector<f64>,
    u_prev_inf: f64,
    // Work buffers, sized in `new`.
    x: DVector<f64>,
    x_m: DVector<f64>,
    e: DVector<f64>,
    e_u: DVector<f64>,
    omega: DVector<f64>,
    omega_bar: DVector<f64>,
    u: DVector<f64>,
    u_lin: DVector<f64>,
    u_sent: DVector<f64>,
    deficit: DVector<f64>,
    s: DVector<f64>,
    gs: DVector<f64>,
    lam_dot: DVector<f64>,
    gw: DVector<f64>,
    e_dot: DVector<f64>,
    k_dot: DMatrix<f64>,
}

impl AntiWindupMrac {
    /// The law at its initial state, or why it cannot be built.
    ///
    /// # Errors
    /// [`AntiWindupError`]: an invalid config (with keys) or a failed Lyapunov solve.
    pub fn new(config: &AntiWindupConfig, period_s: f64) -> Result<Self, AntiWindupError> {
        let mut c = Checks::default();
        let parts = config.check(&mut c, period_s);
        let errors = c.finish();
        let Some(Parts { a_m, b, q, h, n_r }) = parts.filter(|_| errors.is_empty()) else {
            return Err(InvalidConfig { errors }.into());
        };
        let p = solve_lyapunov_p(&a_m, &q).map_err(|e| AntiWindupError::Lyapunov(e.to_string()))?;
        let reference = LinearReferenceModel::new(&config.reference, period_s).map_err(|e| {
            AntiWindupError::Config(InvalidConfig {
                errors: e
                    .errors
                    .into_iter()
                    .map(|e| e.within("reference"))
                    .collect(),
            })
        })?;
        let (n, m) = b.shape();
        let big_n = n + n_r;
        let sign = DVector::from_column_slice(&config.lambda_sign);
        let lambda0 = config.lambda0.as_ref().map_or_else(
            || &sign * 1f64.clamp(config.lambda_bounds.min, config.lambda_bounds.max),
            |l| DVector::from_column_slice(l),
        );
        let k0 = config.k0.as_ref().map_or_else(
            || DMatrix::zeros(big_n, m),
            |rows| DMatrix::from_fn(big_n, m, |i, j| rows[i][j]),
        );
        let bound = match config.bound {
            WeightBoundConfig::Projection { theta_max, epsilon } => {
                Bound::Projection(Projection::new(theta_max, epsilon).map_err(|e| {
                    InvalidConfig {
                        errors: vec![ConfigError::new("bound", e.to_string())],
                    }
                })?)
            }
            WeightBoundConfig::NormClip { max_norm } => Bound::NormClip(max_norm),
        };
        let integral = match (&config.integral, h) {
            (Some(ic), Some(h)) => {
                let n_c = h.nrows();
                Some(Integral {
                    h,
                    limit: DVector::from_column_slice(&ic.limit),
                    reset: ic.reset,
                    reset_u0: ic.reset_u0,
                    xc: DVector::zeros(n_c),
                    xc_dot: DVector::zeros(n_c),
                    xc_dot_prev: DVector::zeros(n_c),
                    has_prev: false,
                })
            }
            _ => None,
        };
        let n_p = n - integral.as_ref().map_or(0, |i| i.xc.len());
        Ok(AntiWindupMrac {
            reference,
            pb: &p * &b,
            p,
            a_m,
            b,
            sign,
            lambda_lo: config.lambda_bounds.min,
            lambda_hi: config.lambda_bounds.max,
            lambda_hat: lambda0.clone(),
            lambda0,
            gamma: Gain::new(&config.gamma, big_n),
            gamma_lambda: Gain::new(&config.gamma_lambda, m),
            u_min: DVector::from_column_slice(&config.u_min),
            u_max: DVector::from_column_slice(&config.u_max),
            rate_max: config.rate_max.as_deref().map(DVector::from_column_slice),
            anti_windup: config.anti_windup,
            k: k0.clone(),
            k0,
            bound,
            max_gain_norm: config.divergence.max_gain_norm,
            max_command: config.divergence.max_command,
            enable_at_s: config.enable_at_s,
            disable_at_s: config.disable_at_s.unwrap_or(f64::INFINITY),
            period_s,
            integral,
            n_p,
            tripped: false,
            e_delta: DVector::zeros(n),
            u_prev: DVector::zeros(m),
            u_prev_inf: 0.0,
            x: DVector::zeros(n),
            x_m: DVector::zeros(n),
            e: DVector::zeros(n),
            e_u: DVector::zeros(n),
            omega: DVector::zeros(big_n),
            omega_bar: DVector::zeros(big_n),
            u: DVector::zeros(m),
            u_lin: DVector::zeros(m),
            u_sent: DVector::zeros(m),
            deficit: DVector::zeros(m),
            s: DVector::zeros(m),
            gs: DVector::zeros(m),
            lam_dot: DVector::zeros(m),
            gw: DVector::zeros(big_n),
            e_dot: DVector::zeros(n),
            k_dot: DMatrix::zeros(big_n, m),
        })
    }

    /// Measured plant states `n_p` (the length of `x_p` in [`AntiWindupMrac::step`]).
    #[must_use]
    pub fn plant_states(&self) -> usize {
        self.n_p
    }

    /// References `n_r`.
    #[must_use]
    pub fn references(&self) -> usize {
        self.reference.inputs()
    }

    /// Inputs `m`.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }

    /// `P`, the solution of `A_mᵀ P + P A_m = −Q`.
    #[must_use]
    pub fn p(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// The gains `K` (`N × m`: rows of `K_x`, then of `K_r`).
    #[must_use]
    pub fn gains(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// `λ̂`.
    #[must_use]
    pub fn lambda_hat(&self) -> &[f64] {
        self.lambda_hat.as_slice()
    }

    /// The command to send, `sat(u)`, of the last step.
    #[must_use]
    pub fn command(&self) -> &[f64] {
        self.u_sent.as_slice()
    }

    /// The unsaturated command `u` of the last step.
    #[must_use]
    pub fn unsaturated(&self) -> &[f64] {
        self.u.as_slice()
    }

    /// `x = [x_p; x_c]` at the last step's `t`.
    #[must_use]
    pub fn state(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// `x_m` at the last step's `t`.
    #[must_use]
    pub fn reference_state(&self) -> &[f64] {
        self.x_m.as_slice()
    }

    /// `e = x − x_m` at the last step's `t` (the slides' sign).
    #[must_use]
    pub fn error(&self) -> &[f64] {
        self.e.as_slice()
    }

    /// `e_u = e − e_Δ` at the last step's `t` (what the law adapted on).
    #[must_use]
    pub fn error_u(&self) -> &[f64] {
        self.e_u.as_slice()
    }

    /// `e_Δ`, now (after the last step: at `t + T`).
    #[must_use]
    pub fn e_delta(&self) -> &[f64] {
        self.e_delta.as_slice()
    }

    /// The integral states `x_c`, now (empty without the augmentation).
    #[must_use]
    pub fn integral_state(&self) -> &[f64] {
        self.integral.as_ref().map_or(&[], |i| i.xc.as_slice())
    }

    /// Whether the divergence trip has fired.
    #[must_use]
    pub fn is_tripped(&self) -> bool {
        self.tripped
    }

    /// Back to the initial state, trip cleared.
    pub fn reset(&mut self) {
        self.reference.reset();
        self.k.copy_from(&self.k0);
        self.lambda_hat.copy_from(&self.lambda0);
        self.e_delta.fill(0.0);
        self.u_prev.fill(0.0);
        self.u_prev_inf = 0.0;
        self.tripped = false;
        if let Some(i) = self.integral.as_mut() {
            i.xc.fill(0.0);
            i.has_prev = false;
        }
    }

    /// One step at scenario time `t` with the measured plant state `x_p` (`plant_states()`) and
    /// the reference `r` (`references()`): see the type's call contract. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `x_p` or `r` has the wrong length (nothing changes).
    pub fn step(
        &mut self,
        t: f64,
        x_p: &[f64],
        r: &[f64],
    ) -> Result<AntiWindupStatus, LengthMismatch> {
        let n = self.x.len();
        let n_p = self.n_p;
        let n_r = self.reference.inputs();
        check_len("x_p", n_p, x_p.len())?;
        check_len("r", n_r, r.len())?;
        let dt = self.period_s;
        // x = [x_p; x_c], with the integrator's reset decided first (it changes x at t).
        let mut did_reset = false;
        if let Some(ig) = self.integral.as_mut() {
            for (i, (dot, ri)) in ig.xc_dot.iter_mut().zip(r).enumerate() {
                let hx: f64 = x_p.iter().enumerate().map(|(j, x)| ig.h[(i, j)] * x).sum();
                *dot = hx - ri;
            }
            if ig.reset && ig.has_prev && self.u_prev_inf >= ig.reset_u0 {
                for i in 0..ig.xc.len() {
                    let extremum = ig.xc_dot[i] * ig.xc_dot_prev[i] <= 0.0;
                    let over = ig.xc[i].abs() > ig.limit[i];
                    if extremum && over {
                        let jump = ig.xc[i].clamp(-ig.limit[i], ig.limit[i]) - ig.xc[i];
                        ig.xc[i] += jump;
                        // e jumps by the same amount: keep e_u continuous (module docs).
                        if self.anti_windup {
                            self.e_delta[n_p + i] += jump;
                        }
                        did_reset = true;
                    }
                }
            }
        }
        self.x.rows_mut(0, n_p).copy_from_slice(x_p);
        if let Some(ig) = self.integral.as_ref() {
            self.x.rows_mut(n_p, n - n_p).copy_from(&ig.xc);
        }
        let sample = self.reference.step(r)?;
        self.x_m.copy_from_slice(sample.state);
        self.e.copy_from(&self.x);
        self.e -= &self.x_m;
        // ω = [x; r] adapts K; ω̄ = [x_p; sat(x_c); r] forms the command.
        self.omega.rows_mut(0, n).copy_from(&self.x);
        self.omega.rows_mut(n, n_r).copy_from_slice(r);
        self.omega_bar.copy_from(&self.omega);
        if let Some(ig) = self.integral.as_ref() {
            for i in 0..ig.xc.len() {
                self.omega_bar[n_p + i] = ig.xc[i].clamp(-ig.limit[i], ig.limit[i]);
            }
        }
        self.u.gemv_tr(1.0, &self.k, &self.omega_bar, 0.0);
        let mut diverged = false;
        if !self.tripped
            && self
                .u
                .iter()
                .any(|v| !v.is_finite() || v.abs() > self.max_command)
        {
            self.trip();
            diverged = true;
            self.u.gemv_tr(1.0, &self.k, &self.omega_bar, 0.0);
        }
        self.u_lin.gemv_tr(1.0, &self.k, &self.omega, 0.0);
        // The controller's actuator model: slew limit from the last command, then magnitude.
        for i in 0..self.u.len() {
            let mut v = self.u[i];
            if let Some(rate) = self.rate_max.as_ref() {
                let step = rate[i] * dt;
                v = v.clamp(self.u_prev[i] - step, self.u_prev[i] + step);
            }
            self.u_sent[i] = v.clamp(self.u_min[i], self.u_max[i]);
        }
        // The deficit the plant sees relative to K ᵀω: Δu + K_cᵀ Δc (slide 31).
        self.deficit.copy_from(&self.u_sent);
        self.deficit -= &self.u_lin;
        let delta_u_norm = self.u_sent.metric_distance(&self.u);
        self.e_u.copy_from(&self.e);
        if self.anti_windup {
            self.e_u -= &self.e_delta;
        }
        let in_window = t >= self.enable_at_s && t < self.disable_at_s;
        let active = in_window && !self.tripped;
        if active {
            // s = Bᵀ P e_u.
            self.s.gemv_tr(1.0, &self.pb, &self.e_u, 0.0);
            // K̇ = −Γ ω (diag(sign λ) s)ᵀ.
            self.gs.copy_from(&self.s);
            self.gs.component_mul_assign(&self.sign);
            self.gamma.apply(&self.omega, &mut self.gw);
            for j in 0..self.k_dot.ncols() {
                for i in 0..self.k_dot.nrows() {
                    self.k_dot[(i, j)] = -self.gw[i] * self.gs[j];
                }
            }
            if self.anti_windup {
                // λ̂̇ = Γ_λ diag(Δu) Bᵀ P e_u (Δu: the whole deficit).
                self.gs.copy_from(&self.s);
                self.gs.component_mul_assign(&self.deficit);
                self.gamma_lambda.apply(&self.gs, &mut self.lam_dot);
            }
        }
        // e_Δ with λ̂_k (before λ̂ moves): ė_Δ = A_m e_Δ + B diag(λ̂) Δu.
        if self.anti_windup {
            self.gs.copy_from(&self.lambda_hat);
            self.gs.component_mul_assign(&self.deficit);
            self.e_dot.gemv(1.0, &self.a_m, &self.e_delta, 0.0);
            self.e_dot.gemv(1.0, &self.b, &self.gs, 1.0);
            self.e_delta.axpy(dt, &self.e_dot, 1.0);
        }
        if active {
            self.advance_gains(dt)?;
            if self.anti_windup {
                self.lambda_hat.axpy(dt, &self.lam_dot, 1.0);
                for i in 0..self.lambda_hat.len() {
                    let mag =
                        (self.lambda_hat[i] * self.sign[i]).clamp(self.lambda_lo, self.lambda_hi);
                    self.lambda_hat[i] = if self.lambda_hat[i].is_finite() {
                        mag * self.sign[i]
                    } else {
                        f64::NAN
                    };
                }
            }
            let norm = self.k.norm();
            if !norm.is_finite()
                || norm > self.max_gain_norm
                || self.lambda_hat.iter().any(|v| !v.is_finite())
            {
                self.trip();
                diverged = true;
            }
        }
        if let Some(ig) = self.integral.as_mut() {
            ig.xc.axpy(dt, &ig.xc_dot, 1.0);
            ig.xc_dot_prev.copy_from(&ig.xc_dot);
            ig.has_prev = true;
        }
        self.u_prev.copy_from(&self.u_sent);
        self.u_prev_inf = self.u.amax();
        Ok(AntiWindupStatus {
            active: active && !diverged,
            diverged,
            tripped: self.tripped,
            saturated: delta_u_norm > 0.0,
            reset: did_reset,
            gain_norm: self.k.norm(),
            delta_u_norm,
        })
    }

    fn advance_gains(&mut self, dt: f64) -> Result<(), LengthMismatch> {
        let (rows, cols_n) = self.k.shape();
        match &self.bound {
            Bound::Projection(proj) => {
                let k = self.k.as_slice();
                let dot = self.k_dot.as_mut_slice();
                for j in 0..cols_n {
                    let cols = j * rows..(j + 1) * rows;
                    proj.project_in_place(&k[cols.clone()], &mut dot[cols])?;
                }
                self.k.zip_apply(&self.k_dot, |k, d| *k += dt * d);
                // Forward Euler can step past the projection's ball; pull back onto it.
                clip_columns(&mut self.k, proj.theta_max());
            }
            Bound::NormClip(max) => {
                self.k.zip_apply(&self.k_dot, |k, d| *k += dt * d);
                clip_columns(&mut self.k, *max);
            }
        }
        Ok(())
    }

    fn trip(&mut self) {
        self.tripped = true;
        self.k.copy_from(&self.k0);
        self.lambda_hat.copy_from(&self.lambda0);
    }
}

/// Scales every column of `k` whose norm exceeds `max` back onto the ball of radius `max`.
fn clip_columns(k: &mut DMatrix<f64>, max: f64) {
    for mut col in k.column_iter_mut() {
        let norm = col.norm();
        if norm > max {
            col.scale_mut(max / norm);
        }
    }
}
