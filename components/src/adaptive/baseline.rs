//! The fixed baselines the adaptive laws augment.
//!
//! - [`PiDynamicInversion`]: study 000's rate loop, Eq. (24) with the PI law of Fig. 1:
//!   `ẋ_d = ẋ_m + K_p (x_m − x) + K_i ∫(x_m − x)`,
//!   `u_c = B₁ᵀ (B₁ B₁ᵀ)⁻¹ (ẋ_d − A₁₁ x − A₁₂ z − u_ad)` — the pseudo-inverse allocation of
//!   [`crate::math::PseudoInverseAllocation`], so more surfaces than axes are allowed.
//! - [`LqrIntegral`]: LQR with integral action (study 002's baseline): the plant
//!   `ẋ = A x + B u` augmented with `ξ̇ = r − C x` (the integral of the tracking error of the
//!   commanded outputs `y = C x`), `K = [K_x K_ξ]` from [`crate::math::lqr`] on the augmented
//!   pair, `u = −K_x x − K_ξ ξ − u_ad`.
//! - [`StateFeedback`]: `u = −K x + K_r r − u_ad` (study 000 Eq. (36), with `K_x = −K`).
//!
//! Why the adaptive term is an argument, not a part: each baseline subtracts `u_ad` in the space
//! where the uncertainty is matched (the pseudo-control for dynamic inversion, `u` otherwise),
//! and passing it in keeps the baseline a fixed linear map that a test can check on its own; the
//! "baseline alone" run passes zeros.
//!
//! Discretisation: the integrators (`∫(x_m − x)` and `ξ`) are forward Euler at the controller
//! period: the command at `t_k` uses the integral up to `t_k`, which is then advanced with the
//! error at `t_k`. Call contract of each baseline: `new(config, period_s)` validates and builds;
//! `step(...)` writes the command for `t_k` and advances the integrator (if any); `reset()` zeroes
//! the integrator. `step` does not allocate; it fails only on slices of the wrong length
//! (nothing changes then).
use super::common::{check_period, checked_matrix, checked_square, positive_entries, Rows};
use crate::config::{Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, lqr, LengthMismatch, PseudoInverseAllocation, RiccatiError};
use nalgebra::{DMatrix, DVector, DVectorView};
use serde::{Deserialize, Serialize};

/// PI + dynamic inversion with pseudo-inverse allocation (study 000 Eq. (24)).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PiDynamicInversionConfig {
    /// Proportional gains `K_p` (one per axis, > 0; study 000: `2ζω`).
    pub k_p: Vec<f64>,
    /// Integral gains `K_i` (one per axis, > 0; study 000: `ω²`).
    pub k_i: Vec<f64>,
    /// `A₁₁` (`k × k`): the rate dynamics' dependence on the rates.
    pub a11: Rows,
    /// `A₁₂` (`k × n_z`): their dependence on the other states `z`; absent when there is no `z`.
    #[serde(default)]
    pub a12: Option<Rows>,
    /// `B₁` (`k × m`, `m ≥ k`, full row rank): the surfaces' effect on the rate derivatives.
    pub b1: Rows,
    /// Optional surface weights `W = diag(w)` (`m` entries > 0): the allocation minimises
    /// `uᵀ W u` instead of `uᵀ u` (a large weight spares a surface).
    #[serde(default)]
    pub surface_weights: Option<Vec<f64>>,
}

struct PiDiParts {
    a11: DMatrix<f64>,
    a12: DMatrix<f64>,
    allocation: PseudoInverseAllocation,
}

impl PiDynamicInversionConfig {
    /// Every problem of this config (empty when valid): shapes (keys `a11`, `a12`, `b1`,
    /// `k_p`, `k_i`, `surface_weights`), positivity, and a `B₁` that cannot be allocated
    /// (fewer surfaces than axes, rank-deficient: key `b1`).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let _ = self.parts(&mut c);
        c.finish()
    }

    /// The number of axes `k` (rows of `A₁₁`), when `a11` is a matrix.
    #[must_use]
    pub fn axes(&self) -> usize {
        self.a11.len()
    }

    /// The number of other states `n_z` (columns of `A₁₂`, 0 without it).
    #[must_use]
    pub fn other_states(&self) -> usize {
        self.a12
            .as_ref()
            .and_then(|r| r.first())
            .map_or(0, Vec::len)
    }

    /// The number of surfaces `m` (columns of `B₁`).
    #[must_use]
    pub fn surfaces(&self) -> usize {
        self.b1.first().map_or(0, Vec::len)
    }

    fn parts(&self, c: &mut Checks) -> Option<PiDiParts> {
        let a11 = checked_matrix(c, "a11", &self.a11, (None, None), "axes × axes");
        let a11 = a11.filter(|a| {
            if !a.is_square() {
                c.fail(
                    "a11",
                    &format!(
                        "must be square (axes × axes), got {}×{}",
                        a.nrows(),
                        a.ncols()
                    ),
                );
            }
            a.is_square()
        });
        let k = a11.as_ref().map(DMatrix::nrows);
        positive_entries(c, "k_p", &self.k_p, k);
        positive_entries(c, "k_i", &self.k_i, k);
        let a12 = match &self.a12 {
            Some(rows) => checked_matrix(c, "a12", rows, (k, None), "axes × other states"),
            None => Some(DMatrix::zeros(k.unwrap_or(0), 0)),
        };
        let b1 = checked_matrix(c, "b1", &self.b1, (k, None), "axes × surfaces");
        let m = b1.as_ref().map(DMatrix::ncols);
        if let Some(w) = &self.surface_weights {
            positive_entries(c, "surface_weights", w, m);
        }
        let b1 = b1?;
        let allocation = match &self.surface_weights {
            Some(w) if w.len() == b1.ncols() => PseudoInverseAllocation::weighted(
                &b1,
                &DMatrix::from_diagonal(&DVector::from_column_slice(w)),
            ),
            _ => PseudoInverseAllocation::new(&b1),
        };
        let allocation = match allocation {
            Ok(a) => Some(a),
            Err(e) => {
                c.fail("b1", &format!("cannot be allocated: {e}"));
                None
            }
        };
        Some(PiDiParts {
            a11: a11?,
            a12: a12?,
            allocation: allocation?,
        })
    }
}

/// Study 000's PI + dynamic-inversion rate loop (Eq. (24)) with pseudo-inverse allocation.
///
/// Call contract:
/// - [`PiDynamicInversion::new`] validates; the integral `∫(x_m − x)` starts at 0.
/// - [`PiDynamicInversion::tracking_error`]`(x, x_m, e)` writes the error vector of the adaptive
///   laws, `e = [∫(x_m − x); x_m − x]` (Eq. (25)), at `t_k` without changing anything.
/// - [`PiDynamicInversion::step`]`(x, z, x_m, ẋ_m, u_ad, u_c)` writes
///   `u_c = M (ẋ_d − A₁₁ x − A₁₂ z − u_ad)`, `M = B₁ᵀ(B₁B₁ᵀ)⁻¹` (so `B₁ u_c` is the
///   pseudo-control `v`, [`PiDynamicInversion::pseudo_control`]), then advances the integral by
///   forward Euler with `x_m − x` of this step.
/// - [`PiDynamicInversion::reset`] zeroes the integral.
///
/// The error dynamics this loop gives a matched uncertainty are
/// [`super::ErrorDynamics::pi_rate_loop`] (Eqs. (25)–(27)).
#[derive(Debug, Clone, PartialEq)]
pub struct PiDynamicInversion {
    k_p: DVector<f64>,
    k_i: DVector<f64>,
    a11: DMatrix<f64>,
    a12: DMatrix<f64>,
    allocation: PseudoInverseAllocation,
    period_s: f64,
    integral: DVector<f64>,
    v: DVector<f64>,
}

impl PiDynamicInversion {
    /// The loop with zero integral, or every problem of `config` and `period_s`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key.
    pub fn new(config: &PiDynamicInversionConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let mut c = Checks::default();
        let parts = config.parts(&mut c);
        check_period(&mut c, "period_s", period_s);
        let errors = c.finish();
        let Some(p) = parts.filter(|_| errors.is_empty()) else {
            return Err(InvalidConfig { errors });
        };
        let k = p.a11.nrows();
        Ok(PiDynamicInversion {
            k_p: DVector::from_column_slice(&config.k_p),
            k_i: DVector::from_column_slice(&config.k_i),
            a11: p.a11,
            a12: p.a12,
            allocation: p.allocation,
            period_s,
            integral: DVector::zeros(k),
            v: DVector::zeros(k),
        })
    }

    /// The number of axes `k`.
    #[must_use]
    pub fn axes(&self) -> usize {
        self.a11.nrows()
    }

    /// The number of other states `n_z`.
    #[must_use]
    pub fn other_states(&self) -> usize {
        self.a12.ncols()
    }

    /// The number of surfaces `m`.
    #[must_use]
    pub fn surfaces(&self) -> usize {
        self.allocation.surfaces()
    }

    /// The proportional gains `K_p`.
    #[must_use]
    pub fn k_p(&self) -> &[f64] {
        self.k_p.as_slice()
    }

    /// `A₁₁`.
    #[must_use]
    pub fn a11(&self) -> &DMatrix<f64> {
        &self.a11
    }

    /// `A₁₂` (`k × 0` without other states).
    #[must_use]
    pub fn a12(&self) -> &DMatrix<f64> {
        &self.a12
    }

    /// The desired rate derivative `ẋ_d = ẋ_m + K_p (x_m − x) + K_i ∫(x_m − x)` at `t_k` (before
    /// the step advances the integral), per axis into `out`; the caller checked the lengths.
    pub fn desired_rate_derivative(&self, x: &[f64], x_m: &[f64], xdot_m: &[f64], out: &mut [f64]) {
        for i in 0..self.axes() {
            out[i] = xdot_m[i] + self.k_p[i] * (x_m[i] - x[i]) + self.k_i[i] * self.integral[i];
        }
    }

    /// The integral gains `K_i`.
    #[must_use]
    pub fn k_i(&self) -> &[f64] {
        self.k_i.as_slice()
    }

    /// The allocator (its matrix `M = B₁ᵀ(B₁B₁ᵀ)⁻¹`).
    #[must_use]
    pub fn allocation(&self) -> &PseudoInverseAllocation {
        &self.allocation
    }

    /// The pseudo-control `v = ẋ_d − A₁₁ x − A₁₂ z − u_ad` of the last step (`B₁ u_c = v`).
    #[must_use]
    pub fn pseudo_control(&self) -> &[f64] {
        self.v.as_slice()
    }

    /// The integral `∫(x_m − x)` (at `t_{k+1}` after a step).
    #[must_use]
    pub fn integral(&self) -> &[f64] {
        self.integral.as_slice()
    }

    /// Writes `e = [∫(x_m − x); x_m − x]` at `t_k` (`2k` entries; Eq. (25)). No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] on a slice of the wrong length (`e` untouched).
    pub fn tracking_error(
        &self,
        x: &[f64],
        x_m: &[f64],
        e: &mut [f64],
    ) -> Result<(), LengthMismatch> {
        let k = self.axes();
        check_len("x", k, x.len())?;
        check_len("x_m", k, x_m.len())?;
        check_len("e", 2 * k, e.len())?;
        let (ei, ep) = e.split_at_mut(k);
        ei.copy_from_slice(self.integral.as_slice());
        for ((d, xm), xi) in ep.iter_mut().zip(x_m).zip(x) {
            *d = xm - xi;
        }
        Ok(())
    }

    /// Writes the surface commands `u_c` for `t_k` and advances the integral. No allocation.
    ///
    /// `x`, `x_m`, `xdot_m`, `u_ad`: one per axis; `z`: one per other state; `u_c`: one per
    /// surface.
    ///
    /// # Errors
    /// [`LengthMismatch`] on a slice of the wrong length (nothing changes).
    pub fn step(
        &mut self,
        x: &[f64],
        z: &[f64],
        x_m: &[f64],
        xdot_m: &[f64],
        u_ad: &[f64],
        u_c: &mut [f64],
    ) -> Result<(), LengthMismatch> {
        let k = self.axes();
        check_len("x", k, x.len())?;
        check_len("z", self.other_states(), z.len())?;
        check_len("x_m", k, x_m.len())?;
        check_len("xdot_m", k, xdot_m.len())?;
        check_len("u_ad", k, u_ad.len())?;
        check_len("u_c", self.surfaces(), u_c.len())?;
        let xv = DVectorView::from_slice(x, k);
        let zv = DVectorView::from_slice(z, z.len());
        // v = −A₁₁ x − A₁₂ z, then + ẋ_m + K_p(x_m − x) + K_i ∫ − u_ad per axis.
        self.v.gemv(-1.0, &self.a11, &xv, 0.0);
        if !z.is_empty() {
            self.v.gemv(-1.0, &self.a12, &zv, 1.0);
        }
        for i in 0..k {
            let err = x_m[i] - x[i];
            self.v[i] += xdot_m[i] + self.k_p[i] * err + self.k_i[i] * self.integral[i] - u_ad[i];
        }
        self.allocation.allocate(self.v.as_slice(), u_c)?;
        for i in 0..k {
            self.integral[i] += self.period_s * (x_m[i] - x[i]);
        }
        Ok(())
    }

    /// Zeroes the integral.
    pub fn reset(&mut self) {
        self.integral.fill(0.0);
    }
}

/// LQR with integral action on the commanded outputs (study 002's baseline).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LqrIntegralConfig {
    /// Design plant `A` (`n × n`).
    pub a: Rows,
    /// Design plant `B` (`n × m`).
    pub b: Rows,
    /// Commanded outputs `y = C x` (`p × n`): their tracking error is integrated.
    pub c: Rows,
    /// State weight of the augmented plant `[x; ξ]` (`(n+p) × (n+p)`, symmetric ≥ 0).
    pub q: Rows,
    /// Control weight (`m × m`, symmetric > 0).
    pub r: Rows,
}

impl LqrIntegralConfig {
    /// Every problem of this config (empty when valid): shapes, and an LQR design that fails
    /// (named by the key it blames: `r` not positive definite, `q` not positive semi-definite or
    /// not detectable, `b` not stabilising, otherwise `a`).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let _ = self.design(&mut c);
        c.finish()
    }

    /// `(A_aug, B_aug, C, K)` or `None` with the problems recorded.
    #[allow(clippy::type_complexity)] // reason: a private tuple of the four design matrices
    fn design(
        &self,
        c: &mut Checks,
    ) -> Option<(DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
        let a = checked_square(c, "a", &self.a);
        let n = a.as_ref().map(DMatrix::nrows);
        let b = checked_matrix(c, "b", &self.b, (n, None), "states × inputs");
        let cm = checked_matrix(c, "c", &self.c, (None, n), "outputs × states");
        let m = b.as_ref().map(DMatrix::ncols);
        let p = cm.as_ref().map(DMatrix::nrows);
        let na = n.zip(p).map(|(n, p)| n + p);
        let q = checked_matrix(c, "q", &self.q, (na, na), "(states + outputs) square");
        let r = checked_matrix(c, "r", &self.r, (m, m), "inputs × inputs");
        let (a, b, cm, q, r) = (a?, b?, cm?, q?, r?);
        let (n, m, p) = (a.nrows(), b.ncols(), cm.nrows());
        let mut a_aug = DMatrix::zeros(n + p, n + p);
        a_aug.view_mut((0, 0), (n, n)).copy_from(&a);
        a_aug.view_mut((n, 0), (p, n)).copy_from(&(-&cm));
        let mut b_aug = DMatrix::zeros(n + p, m);
        b_aug.view_mut((0, 0), (n, m)).copy_from(&b);
        match lqr(&a_aug, &b_aug, &q, &r) {
            Ok(k) => Some((a_aug, b_aug, cm, k)),
            Err(e) => {
                let key = match &e {
                    RiccatiError::RNotPositiveDefinite => "r",
                    RiccatiError::NotSymmetric { name, .. } if *name == "R" => "r",
                    RiccatiError::QNotPositiveSemidefinite { .. }
                    | RiccatiError::NotSymmetric { .. }
                    | RiccatiError::NotDetectable { .. } => "q",
                    RiccatiError::NotStabilisable => "b",
                    _ => "a",
                };
                c.fail(
                    key,
                    &format!("the LQR design of the augmented plant failed: {e}"),
                );
                None
            }
        }
    }
}

/// LQR with integral action: `u = −K_x x − K_ξ ξ − u_ad`, `ξ̇ = r − C x`.
///
/// Call contract: [`LqrIntegral::new`] designs `K` (configuration time, allocates) with `ξ = 0`;
/// [`LqrIntegral::step`]`(x, r, u_ad, u)` writes `u` for `t_k` then advances `ξ` by forward
/// Euler; [`LqrIntegral::reset`] zeroes `ξ`. For a constant `r` and a closed loop that settles,
/// `ξ` settles, so `C x → r`: the integral removes the steady tracking error whatever the
/// mismatch between the design plant and the real one, as long as the loop stays stable.
#[derive(Debug, Clone, PartialEq)]
pub struct LqrIntegral {
    a_aug: DMatrix<f64>,
    b_aug: DMatrix<f64>,
    k: DMatrix<f64>,
    c: DMatrix<f64>,
    period_s: f64,
    xi: DVector<f64>,
    aug: DVector<f64>,
    u: DVector<f64>,
    y: DVector<f64>,
}

impl LqrIntegral {
    /// The designed controller with `ξ = 0`, or every problem of `config` and `period_s`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key.
    pub fn new(config: &LqrIntegralConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let mut c = Checks::default();
        let design = config.design(&mut c);
        check_period(&mut c, "period_s", period_s);
        let errors = c.finish();
        let Some((a_aug, b_aug, cm, k)) = design.filter(|_| errors.is_empty()) else {
            return Err(InvalidConfig { errors });
        };
        let (na, m, p) = (a_aug.nrows(), b_aug.ncols(), cm.nrows());
        Ok(LqrIntegral {
            a_aug,
            b_aug,
            k,
            c: cm,
            period_s,
            xi: DVector::zeros(p),
            aug: DVector::zeros(na),
            u: DVector::zeros(m),
            y: DVector::zeros(p),
        })
    }

    /// The gain `K = [K_x K_ξ]` (`m × (n+p)`).
    #[must_use]
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// The closed-loop matrix of the augmented design plant, `A_aug − B_aug K` (Hurwitz): the
    /// `A_m` of an adaptive augmentation on this baseline, with `B = B_aug`.
    #[must_use]
    pub fn closed_loop(&self) -> DMatrix<f64> {
        &self.a_aug - &self.b_aug * &self.k
    }

    /// The exact sampled nominal loop at the controller period, `[x; ξ]_{k+1} = Φ [x; ξ]_k + Γ r_k`:
    /// the design plant under a zero-order hold of `u_k = −K_x x_k − K_ξ ξ_k` (`A_d`, `B_d`) and
    /// `ξ` by forward Euler, `ξ_{k+1} = ξ_k + T (r_k − C x_k)` — what this controller does, so
    /// `Φ = [[A_d − B_d K_x, −B_d K_ξ], [−T C, I]]`, `Γ = [0; T I]`. The reference model of an
    /// augmentation steps with it, so the tracking error is zero on the nominal plant (the zero-
    /// order hold of the continuous closed loop differs from it by O(T): issue 14). `None` when the
    /// plant cannot be discretised.
    #[must_use]
    pub fn sampled_closed_loop(&self) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        let (n, p, m) = (self.c.ncols(), self.c.nrows(), self.b_aug.ncols());
        let t = self.period_s;
        let a = self.a_aug.view((0, 0), (n, n)).into_owned();
        let b = self.b_aug.view((0, 0), (n, m)).into_owned();
        let d = crate::math::zoh(&a, &b, t).ok()?;
        let k_x = self.k.view((0, 0), (m, n));
        let k_xi = self.k.view((0, n), (m, p));
        let mut phi = DMatrix::zeros(n + p, n + p);
        phi.view_mut((0, 0), (n, n))
            .copy_from(&(&d.ad - &d.bd * k_x));
        phi.view_mut((0, n), (n, p)).copy_from(&(-(&d.bd * k_xi)));
        phi.view_mut((n, 0), (p, n)).copy_from(&(&self.c * -t));
        phi.view_mut((n, n), (p, p)).fill_with_identity();
        let mut gamma = DMatrix::zeros(n + p, p);
        gamma.view_mut((n, 0), (p, p)).fill_with_identity();
        gamma *= t;
        Some((phi, gamma))
    }

    /// The augmented input matrix `B_aug = [B; 0]`.
    #[must_use]
    pub fn augmented_input(&self) -> &DMatrix<f64> {
        &self.b_aug
    }

    /// The integral state `ξ` (at `t_{k+1}` after a step).
    #[must_use]
    pub fn integral(&self) -> &[f64] {
        self.xi.as_slice()
    }

    /// Writes `u = −K_x x − K_ξ ξ − u_ad` and advances `ξ += T (r − C x)`. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] on a slice of the wrong length (nothing changes).
    pub fn step(
        &mut self,
        x: &[f64],
        r: &[f64],
        u_ad: &[f64],
        u: &mut [f64],
    ) -> Result<(), LengthMismatch> {
        let n = self.c.ncols();
        let p = self.c.nrows();
        let m = self.b_aug.ncols();
        check_len("x", n, x.len())?;
        check_len("r", p, r.len())?;
        check_len("u_ad", m, u_ad.len())?;
        check_len("u", m, u.len())?;
        self.aug.rows_mut(0, n).copy_from_slice(x);
        self.aug.rows_mut(n, p).copy_from(&self.xi);
        self.u.gemv(-1.0, &self.k, &self.aug, 0.0);
        for ((ui, &v), &ad) in u.iter_mut().zip(self.u.iter()).zip(u_ad) {
            *ui = v - ad;
        }
        let xv = DVectorView::from_slice(x, n);
        self.y.gemv(1.0, &self.c, &xv, 0.0);
        for ((xi, ri), yi) in self.xi.iter_mut().zip(r).zip(self.y.iter()) {
            *xi += self.period_s * (ri - yi);
        }
        Ok(())
    }

    /// Zeroes `ξ`.
    pub fn reset(&mut self) {
        self.xi.fill(0.0);
    }
}

/// Fixed state feedback `u = −K x + K_r r` (study 000 Eq. (36)).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StateFeedbackConfig {
    /// `K` (`m × n`).
    pub k: Rows,
    /// `K_r` (`m × p`).
    pub k_r: Rows,
}

impl StateFeedbackConfig {
    /// Every problem of this config (empty when valid): finite matrices, `k_r` with as many rows
    /// as `k`.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let _ = self.matrices(&mut c);
        c.finish()
    }

    fn matrices(&self, c: &mut Checks) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
        let k = checked_matrix(c, "k", &self.k, (None, None), "inputs × states");
        let m = k.as_ref().map(DMatrix::nrows);
        let kr = checked_matrix(c, "k_r", &self.k_r, (m, None), "inputs × references");
        Some((k?, kr?))
    }
}

/// Fixed state feedback `u = −K x + K_r r − u_ad`.
///
/// Call contract: [`StateFeedback::new`] validates; [`StateFeedback::step`] writes `u`; there is
/// no state (nothing to reset). With the model-matching conditions `A_m = A − B K`,
/// `B_m = B K_r` (study 000 Eqs. (38)–(39)) the error dynamics of a matched uncertainty are
/// `ė = A_m e + B (Θ − Θ*)ᵀ Φ`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateFeedback {
    k: DMatrix<f64>,
    k_r: DMatrix<f64>,
    u: DVector<f64>,
}

impl StateFeedback {
    /// The gain `K` (`m × n`).
    #[must_use]
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// The law, or every problem of `config`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key.
    pub fn new(config: &StateFeedbackConfig) -> Result<Self, InvalidConfig> {
        let mut c = Checks::default();
        let m = config.matrices(&mut c);
        let errors = c.finish();
        let Some((k, k_r)) = m.filter(|_| errors.is_empty()) else {
            return Err(InvalidConfig { errors });
        };
        let u = DVector::zeros(k.nrows());
        Ok(StateFeedback { k, k_r, u })
    }

    /// Writes `u = −K x + K_r r − u_ad`. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] on a slice of the wrong length (`u` untouched).
    pub fn step(
        &mut self,
        x: &[f64],
        r: &[f64],
        u_ad: &[f64],
        u: &mut [f64],
    ) -> Result<(), LengthMismatch> {
        let m = self.k.nrows();
        check_len("x", self.k.ncols(), x.len())?;
        check_len("r", self.k_r.ncols(), r.len())?;
        check_len("u_ad", m, u_ad.len())?;
        check_len("u", m, u.len())?;
        let xv = DVectorView::from_slice(x, x.len());
        let rv = DVectorView::from_slice(r, r.len());
        self.u.gemv(-1.0, &self.k, &xv, 0.0);
        self.u.gemv(1.0, &self.k_r, &rv, 1.0);
        for ((ui, &v), &ad) in u.iter_mut().zip(self.u.iter()).zip(u_ad) {
            *ui = v - ad;
        }
        Ok(())
    }
}
