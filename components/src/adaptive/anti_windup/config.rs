//! The anti-windup law's config and its checks, including the forward-Euler checks of `A_m` and
//! of the frozen-regressor adaptive loop (the parent module states them).
use crate::adaptive::common::{
    check_positive_definite, check_window, checked_matrix, forward_euler_map, positive_entries,
    to_matrix, GainConfig, Rows, WeightBoundConfig,
};
use crate::adaptive::reference::LinearReferenceConfig;
use crate::config::{Checks, ConfigError};
use crate::math::{eigenvalues, solve_lyapunov_p, spectral_radius};
use nalgebra::{DMatrix, SymmetricEigen};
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
pub(super) struct Parts {
    pub(super) a_m: DMatrix<f64>,
    pub(super) b: DMatrix<f64>,
    pub(super) q: DMatrix<f64>,
    pub(super) h: Option<DMatrix<f64>>,
    pub(super) n_r: usize,
}

/// Checks a gain of size `len` and returns its largest eigenvalue when valid.
fn check_gain(c: &mut Checks, key: &str, g: &GainConfig, len: Option<usize>) -> Option<f64> {
    match g {
        GainConfig::Scalar(v) => {
            c.positive(key, *v);
            (v.is_finite() && *v > 0.0).then_some(*v)
        }
        GainConfig::Diagonal(d) => {
            positive_entries(c, key, d, len);
            let ok = len.is_none_or(|l| l == d.len())
                && !d.is_empty()
                && d.iter().all(|v| v.is_finite() && *v > 0.0);
            ok.then(|| d.iter().copied().fold(0.0, f64::max))
        }
        GainConfig::Matrix(rows) => {
            let m = checked_matrix(c, key, rows, (len, len), "square, one row per entry")?;
            if !check_positive_definite(c, key, &m) {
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

    pub(super) fn check(&self, c: &mut Checks, period_s: f64) -> Option<Parts> {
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
        let q = q.filter(|q| check_positive_definite(c, "q", q));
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
        self.bound.check(c);
        crate::adaptive::common::check_gain_with_bound(c, "gamma", &self.gamma, &self.bound);
        c.positive("divergence.max_gain_norm", self.divergence.max_gain_norm);
        // A trip the bound keeps ‖K‖_F from ever reaching is no guard (issue 14): refused.
        if let Some(m) = m.filter(|m| *m > 0) {
            let reach = self.bound.largest_frobenius_norm(m);
            let max = self.divergence.max_gain_norm;
            if max.is_finite() && reach.is_finite() && max >= reach {
                c.fail(
                    "divergence.max_gain_norm",
                    &format!(
                        "{max} can never trip: the bound keeps every column of K ({m} of them) within {}, so ‖K‖_F ≤ √{m} · {} = {reach:.4}; choose a value below it",
                        self.bound.column_norm(),
                        self.bound.column_norm()
                    ),
                );
            }
        }
        c.positive("divergence.max_command", self.divergence.max_command);
        c.positive("regressor_max", self.regressor_max);
        check_window(c, self.enable_at_s, self.disable_at_s);
        let h = self.check_integral(c, a_m.as_ref(), b_m.as_ref(), b.as_ref());
        let (a_m, b, q, n_r) = (a_m?, b?, q?, n_r?);
        if self.integral.is_some() && h.is_none() {
            return None;
        }
        // Forward Euler of ė_Δ = A_m e_Δ at T.
        if period_s.is_finite() && period_s > 0.0 {
            let rho = spectral_radius(&forward_euler_map(&a_m, period_s)).unwrap_or(f64::INFINITY);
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
