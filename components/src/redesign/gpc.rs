//! Generalised predictive control (study 004 eqs. 25–27; Clarke, Mohtadi & Tuffs 1987).
//!
//! What the input history holds: the CARIMA predictor (eq. 25) forms the free response from
//! the past moves `Δu(t−1), Δu(t−2), …` and the previous input `u(t−1)` that the next move is
//! added to (the `P Δu_past` of eq. 27). Those must be the inputs the **plant received**, not the
//! ones the controller asked for: the receding-horizon move is only optimal for the horizon the
//! predictor sees, and a predictor fed inputs the plant never got mispredicts by their
//! difference filtered through `q⁻ᵈB/A` — a persistent bias for as long as the host changes the
//! input (a dither added to the command, a limit outside GPC). [`GpcController::step`] records
//! its own (clipped) move, which is the applied one when the host applies `u` unchanged; a host
//! that changes it reports what it applied with [`GpcController::record_applied`] on the same
//! sample, which rewrites that move as `u − u(t−1)` and `u(t−1)` as `u` for the next step.
use super::{shift_in, ArxModel, BuildError, DesignError, Poly, Redesign, POLY_CAPACITY};
use crate::config::{into_result, Checks, ConfigError};
use serde::{Deserialize, Serialize};

fn default_ny() -> usize {
    20
}

/// The longest output horizon a [`GpcConfig`] takes. Each redesign costs `O(n_u² n_y)` inside a
/// step (the MIAC controller redesigns as it identifies), so the horizon is bounded where that
/// stays well inside a frame; published GPC horizons are tens of samples (Clarke et al. 1987).
pub const GPC_MAX_NY: usize = 200;
fn default_nu() -> usize {
    10
}
fn default_lambda() -> f64 {
    0.1
}
fn neg_inf() -> f64 {
    f64::NEG_INFINITY
}
fn inf() -> f64 {
    f64::INFINITY
}

/// Config of a [`GpcController`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct GpcConfig {
    /// Output (prediction) horizon `n_y` (default 20, at most [`GPC_MAX_NY`]): `y(t+1) … y(t+n_y)`
    /// are costed.
    #[serde(default = "default_ny")]
    pub ny: usize,
    /// Control horizon `n_u` (default 10, `1 ≤ n_u ≤ n_y`): moves `Δu(t) … Δu(t+n_u−1)`.
    #[serde(default = "default_nu")]
    pub nu: usize,
    /// Input-increment weighting `λ ≥ 0` (default 0.1).
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// Lower input limit (default −∞).
    #[serde(default = "neg_inf")]
    pub u_min: f64,
    /// Upper input limit (default +∞).
    #[serde(default = "inf")]
    pub u_max: f64,
    /// Rate limit `|Δu| ≤ du_max` per sample (> 0; default +∞).
    #[serde(default = "inf")]
    pub du_max: f64,
    /// `u(−1)`, the input the controller takes over from (default 0; within the limits).
    #[serde(default)]
    pub u_initial: f64,
}

impl Default for GpcConfig {
    fn default() -> Self {
        GpcConfig {
            ny: default_ny(),
            nu: default_nu(),
            lambda: default_lambda(),
            u_min: f64::NEG_INFINITY,
            u_max: f64::INFINITY,
            du_max: f64::INFINITY,
            u_initial: 0.0,
        }
    }
}

impl GpcConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if self.ny == 0 || self.ny > GPC_MAX_NY {
            c.fail(
                "ny",
                &format!("must satisfy 1 <= ny <= {GPC_MAX_NY}, got {}", self.ny),
            );
        }
        if self.nu == 0 || self.nu > self.ny {
            c.fail(
                "nu",
                &format!("must satisfy 1 <= nu <= ny, got {}", self.nu),
            );
        }
        c.non_negative("lambda", self.lambda);
        if self.u_min.is_nan() || self.u_min == f64::INFINITY {
            c.fail("u_min", "must be a number below +inf");
        }
        if self.u_max.is_nan() || self.u_max == f64::NEG_INFINITY || self.u_max <= self.u_min {
            c.fail("u_max", "must be a number above u_min");
        }
        if self.du_max.is_nan() || self.du_max <= 0.0 {
            c.fail("du_max", "must be > 0 (inf for no rate limit)");
        }
        c.finite_and(
            "u_initial",
            self.u_initial,
            self.u_initial >= self.u_min && self.u_initial <= self.u_max,
            "must lie within [u_min, u_max]",
        );
        c.finish()
    }
}

/// What one [`GpcController::step`] produced.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub struct GpcOutput {
    /// The control `u(t) = u(t−1) + Δu(t)`, within `[u_min, u_max]` (a host that applies another
    /// input reports it with [`GpcController::record_applied`]).
    pub u: f64,
    /// The move `Δu(t)`, within `±du_max`.
    pub du: f64,
    /// The unconstrained receding-horizon move (eq. 27, first row).
    pub du_unconstrained: f64,
    /// A limit clipped the move.
    pub limited: bool,
    /// `r` or `y` was non-finite: nothing was updated and `u` is the previous control.
    pub rejected: bool,
}

/// GPC over the CARIMA model `A y(t) = q⁻ᵈ B u(t) + e(t)/Δ`, redesignable online.
///
/// Prediction: with `Ã = Δ A`, `y(t+j) = f_j + Σ_k g_{j−k+1} Δu(t+k−1)`, where the free
/// response `f_j` runs `Ã ŷ = q⁻ᵈ B Δu` forward from the measured outputs and past moves with
/// the future moves at zero (the CARIMA j-step predictor for noise polynomial 1, the `P Δu_past
/// + Q y_past` of eq. 27), and `g_m` is the step response of `q⁻ᵈ B / A` (`H_{jk} = g_{j−k+1}`,
/// `n_y × n_u` lower-triangular Toeplitz). The cost `Σ (y(t+j) − r)² + λ Σ Δu²` (setpoint held
/// over the horizon) is minimised by `Δu = (HᵀH + λI)⁻¹ Hᵀ (r − f)`; only the first move is
/// applied, so the design keeps the gain row `K = e₁ᵀ (HᵀH + λI)⁻¹ Hᵀ` and the step is
/// `Δu(t) = K (r − f)`.
///
/// Constraints, by **clipping** (not a QP): the applied move is clipped to
/// `[max(−du_max, u_min − u(t−1)), min(du_max, u_max − u(t−1))]`, which is never empty because
/// `u(t−1)` is within the limits, so inputs and rates always respect the limits exactly; the
/// predictor is fed the applied move (or the host's, through [`GpcController::record_applied`]).
/// The price: under active limits the move is not the
/// constrained optimum over the horizon (a QP over the `n_u` moves would be).
///
/// Call contract: [`GpcController::new`] validates, sizes every buffer from the horizons and
/// designs from the initial model; [`GpcController::step`]`(r(t), y(t))` returns `u(t)` (a
/// non-finite sample is refused, the previous `u` returned). [`Redesign::redesign`] recomputes
/// `K` into a scratch buffer and swaps it in only when the whole design succeeded (model
/// orders must stay those of the initial model). [`GpcController::record_applied`]`(u)`, after an
/// accepted step and before the next, replaces that sample's input by the one the plant got
/// (within `[u_min, u_max]`; finite). None of them allocates.
#[derive(Debug, Clone, PartialEq)]
pub struct GpcController {
    config: GpcConfig,
    model: ArxModel,
    a_tilde: Poly,
    /// `K`, length `n_y`.
    k: Vec<f64>,
    /// Scratch: the next `K`.
    k_next: Vec<f64>,
    /// Scratch: step response `g_1 … g_{n_y}`.
    g: Vec<f64>,
    /// Scratch: `HᵀH + λI` then its Cholesky factor, `n_u × n_u` row-major.
    m: Vec<f64>,
    /// Scratch: `(HᵀH + λI)⁻¹ e₁`.
    z: Vec<f64>,
    /// The last free response `f_1 … f_{n_y}`.
    f: Vec<f64>,
    /// `y(t), y(t−1), …`.
    y: [f64; POLY_CAPACITY],
    /// `Δu(t−1), Δu(t−2), …` of the inputs applied to the plant.
    du: [f64; POLY_CAPACITY],
    /// The input applied on the last sample, `u(t−1)` of the next step.
    u_prev: f64,
    /// The input before the last accepted step's (what its move is measured from), while
    /// [`GpcController::record_applied`] may still amend that step; `None` otherwise.
    amendable_from: Option<f64>,
}

impl GpcController {
    /// A controller designed from `model`, or why not.
    pub fn new(config: &GpcConfig, model: &ArxModel) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        let (ny, nu) = (config.ny, config.nu);
        let mut c = GpcController {
            config: *config,
            model: *model,
            a_tilde: Poly::one(),
            k: vec![0.0; ny],
            k_next: vec![0.0; ny],
            g: vec![0.0; ny],
            m: vec![0.0; nu * nu],
            z: vec![0.0; nu],
            f: vec![0.0; ny],
            y: [0.0; POLY_CAPACITY],
            du: [0.0; POLY_CAPACITY],
            u_prev: config.u_initial,
            amendable_from: None,
        };
        c.design(model)?;
        Ok(c)
    }

    /// Computes `K` for `model` and commits it with the model only on success.
    fn design(&mut self, model: &ArxModel) -> Result<(), DesignError> {
        if !model.is_finite() {
            return Err(DesignError::NonFinite);
        }
        let a_tilde = model.a().mul(&Poly::delta())?;
        let (ny, nu, lambda) = (self.config.ny, self.config.nu, self.config.lambda);
        let (at, b) = (a_tilde.coefficients(), model.b());
        // Step response of q⁻ᵈB/A = impulse response of q⁻ᵈB/Ã: g_m = b_m − Σ ã_i g_{m−i}.
        for m in 0..ny {
            let mut v = b.coefficient(m + 1);
            for (i, &a) in at.iter().enumerate().skip(1) {
                if i <= m {
                    v -= a * self.g[m - i];
                }
            }
            self.g[m] = v;
        }
        // M = HᵀH + λI with H_{jk} = g_{j−k} (0-based, zero above the diagonal).
        let g = &self.g;
        for k in 0..nu {
            for l in 0..=k {
                let s: f64 = (k..ny).map(|j| g[j - k] * g[j - l]).sum();
                self.m[k * nu + l] = s + if k == l { lambda } else { 0.0 };
                self.m[l * nu + k] = self.m[k * nu + l];
            }
        }
        cholesky_in_place(&mut self.m, nu)?;
        // z = M⁻¹ e₁: L w = e₁, Lᵀ z = w.
        let l = &self.m;
        for i in 0..nu {
            let s: f64 = (0..i).map(|j| l[i * nu + j] * self.z[j]).sum();
            self.z[i] = (if i == 0 { 1.0 } else { 0.0 } - s) / l[i * nu + i];
        }
        for i in (0..nu).rev() {
            let s: f64 = (i + 1..nu).map(|j| l[j * nu + i] * self.z[j]).sum();
            self.z[i] = (self.z[i] - s) / l[i * nu + i];
        }
        // K_j = Σ_k H_{jk} z_k.
        for j in 0..ny {
            self.k_next[j] = (0..nu.min(j + 1)).map(|k| g[j - k] * self.z[k]).sum();
        }
        if !self.k_next.iter().all(|x| x.is_finite()) {
            return Err(DesignError::GpcSingular);
        }
        std::mem::swap(&mut self.k, &mut self.k_next);
        self.model = *model;
        self.a_tilde = a_tilde;
        Ok(())
    }

    /// One sample: `u(t)` from the setpoint `r(t)` (held over the horizon) and `y(t)`.
    pub fn step(&mut self, r: f64, y: f64) -> GpcOutput {
        if !(r.is_finite() && y.is_finite()) {
            // Nothing entered the histories, so there is no sample to amend either.
            self.amendable_from = None;
            return GpcOutput {
                u: self.u_prev,
                du: 0.0,
                du_unconstrained: 0.0,
                limited: false,
                rejected: true,
            };
        }
        shift_in(&mut self.y, y);
        let at = self.a_tilde.coefficients();
        let b = self.model.b().coefficients();
        // Free response: ŷ(t+j) = −Σ ã_i ŷ(t+j−i) + Σ b_i Δu(t+j−i), future moves zero.
        for j in 1..=self.config.ny {
            let mut v = 0.0;
            for (i, &a) in at.iter().enumerate().skip(1) {
                v -= a * if i < j {
                    self.f[j - i - 1]
                } else {
                    self.y[i - j]
                };
            }
            for (i, &bi) in b.iter().enumerate().skip(j + 1) {
                // i > j: Δu(t+j−i) is a past move, Δu(t−1−(i−j−1)).
                v += bi * self.du[i - j - 1];
            }
            self.f[j - 1] = v;
        }
        let du_unconstrained: f64 = self.k.iter().zip(&self.f).map(|(k, f)| k * (r - f)).sum();
        let c = &self.config;
        let lo = (-c.du_max).max(c.u_min - self.u_prev);
        let hi = c.du_max.min(c.u_max - self.u_prev);
        let clipped = du_unconstrained.clamp(lo, hi);
        let limited = clipped != du_unconstrained;
        // Clamp again: rounding in u(t−1) + Δu must not step over an amplitude limit.
        let u = (self.u_prev + clipped).clamp(c.u_min, c.u_max);
        let du = if limited { u - self.u_prev } else { clipped };
        shift_in(&mut self.du, du);
        self.amendable_from = Some(self.u_prev);
        self.u_prev = u;
        GpcOutput {
            u,
            du,
            du_unconstrained,
            limited,
            rejected: false,
        }
    }

    /// Records `u` as the input actually applied on the last step's sample (module docs): that
    /// sample's move becomes `u − u(t−1)` and the next step starts from `u`. Returns false and
    /// changes nothing when there is no step to amend (none yet, the last one was rejected, or
    /// a [`GpcController::reset`] since), or `u` is non-finite or outside `[u_min, u_max]` (the
    /// next step's clip interval holds `u(t−1)` only if `u(t−1)` is within the limits). A rate
    /// beyond `du_max` is recorded as applied: the plant got it. May be called again on the same
    /// sample (the last call counts). No allocation.
    #[must_use]
    pub fn record_applied(&mut self, u: f64) -> bool {
        let c = &self.config;
        let Some(before) = self.amendable_from else {
            return false;
        };
        if !(u.is_finite() && u >= c.u_min && u <= c.u_max) {
            return false;
        }
        self.du[0] = u - before;
        self.u_prev = u;
        true
    }

    /// Zero histories; `u(t−1)` back to `u_initial` (the design stays).
    pub fn reset(&mut self) {
        self.y = [0.0; POLY_CAPACITY];
        self.du = [0.0; POLY_CAPACITY];
        self.f.fill(0.0);
        self.u_prev = self.config.u_initial;
        self.amendable_from = None;
    }

    /// The input applied on the last sample: `u(t−1)` of the next step.
    #[must_use]
    pub fn last_input(&self) -> f64 {
        self.u_prev
    }

    /// The past moves `Δu(t−1), Δu(t−2), …` the predictor uses (of the applied inputs;
    /// [`POLY_CAPACITY`] entries, zero before the first sample).
    #[must_use]
    pub fn past_moves(&self) -> &[f64] {
        &self.du
    }

    /// The config the controller was built with.
    #[must_use]
    pub fn config(&self) -> &GpcConfig {
        &self.config
    }

    /// The gain row `K = e₁ᵀ (HᵀH + λI)⁻¹ Hᵀ` (length `n_y`).
    #[must_use]
    pub fn gain(&self) -> &[f64] {
        &self.k
    }

    /// The free response `f_1 … f_{n_y}` of the last step.
    #[must_use]
    pub fn free_response(&self) -> &[f64] {
        &self.f
    }

    /// The model of the current design.
    #[must_use]
    pub fn model(&self) -> &ArxModel {
        &self.model
    }
}

impl Redesign for GpcController {
    fn redesign(&mut self, model: &ArxModel) -> Result<(), DesignError> {
        let (na, nb) = (model.a().degree(), model.b().degree());
        if (na, nb) != (self.model.a().degree(), self.model.b().degree()) {
            return Err(DesignError::StructureChanged { na, nb });
        }
        self.design(model)
    }
}

/// `m = L Lᵀ` in place (lower triangle holds `L`), refusing a pivot below `1e-12 · max diag`.
fn cholesky_in_place(m: &mut [f64], n: usize) -> Result<(), DesignError> {
    let scale = (0..n).map(|i| m[i * n + i].abs()).fold(0.0, f64::max);
    let tol = 1e-12 * scale.max(f64::MIN_POSITIVE);
    for j in 0..n {
        let d = m[j * n + j] - (0..j).map(|k| m[j * n + k] * m[j * n + k]).sum::<f64>();
        if d.is_nan() || d <= tol {
            return Err(DesignError::GpcSingular);
        }
        let ljj = d.sqrt();
        m[j * n + j] = ljj;
        for i in j + 1..n {
            let s = m[i * n + j] - (0..j).map(|k| m[i * n + k] * m[j * n + k]).sum::<f64>();
            m[i * n + j] = s / ljj;
        }
    }
    Ok(())
}
