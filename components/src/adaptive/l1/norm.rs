//! The L1 norm of a stable system by integrating its impulse response, and the L1-gain
//! condition `‖G‖_L1 (L_g + L_x) < 1` of study 002 (Eq. (26) in the limit of Remark 2, `L_x` of
//! Eq. (23)) with `G(s) = H(s)(I − C(s))`, `H = (sI − A_m)⁻¹ B1`, evaluated on a grid of `ω`.
use super::config::{omega_grid, L1Design};
use crate::math::{solve_lyapunov_p, spectral_abscissa, spectral_radius};
use nalgebra::DMatrix;

/// Why [`l1_norm`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum L1NormError {
    /// Shapes do not fit (`A` square `n×n`, `B` `n×m`, `C` `p×n`, none empty) or an entry is not
    /// finite.
    #[error("A must be square n×n, B n×m and C p×n, all finite and non-empty")]
    Shape,
    /// `A` is not Hurwitz: the impulse response does not decay, the L1 norm is infinite.
    #[error("A is not Hurwitz (largest real part {max_real_part}): the L1 norm is infinite")]
    NotStable {
        /// The largest real part of the eigenvalues of `A`.
        max_real_part: f64,
    },
    /// The tolerance is not finite and > 0.
    #[error("the tolerance must be finite and > 0, got {0}")]
    Tolerance(f64),
    /// The step or horizon caps were reached before the tolerance was met.
    #[error("no convergence to {tolerance:e} (estimated error {estimate:e})")]
    NoConvergence {
        /// The tolerance asked for.
        tolerance: f64,
        /// The last error estimate.
        estimate: f64,
    },
    /// A solver step failed (Lyapunov for the tail bound, or the matrix exponential).
    #[error("{0}")]
    Solver(String),
}

/// The L1 norm of a stable system and how it was computed.
#[derive(Debug, Clone, PartialEq)]
pub struct L1Norm {
    /// `‖G‖_L1 = max_r Σ_j ∫₀^∞ |g_rj(t)| dt`.
    pub norm: f64,
    /// `∫₀^∞ |g_rj|` per output `r` and input `j`.
    pub entries: DMatrix<f64>,
    /// The error bound met: quadrature estimate (Richardson) plus the tail bound.
    pub error_estimate: f64,
    /// The horizon integrated, s.
    pub horizon_s: f64,
    /// The final step, s.
    pub step_s: f64,
}

/// Most samples of one [`l1_norm`], over all its step halvings, before
/// [`L1NormError::NoConvergence`]. `aeroloop check` evaluates the norm at every point of the `ω`
/// grid, so this bounds what a stiff or barely stable design costs there (about a second at
/// most per point) instead of letting it integrate for minutes.
const MAX_SAMPLES: usize = 2_000_000;

/// `‖G‖_L1` of `G(s) = C (sI − A)⁻¹ B` (strictly proper, `A` Hurwitz) to the tolerance `tol`
/// (absolute, on every entry integral), by integrating the impulse response `g(t) = C e^{At} B`.
///
/// Method: `g` is sampled exactly (`e^{Ah}` once, then repeated products); `∫|g|` by the
/// trapezoid rule on step `h` and on `2h`, the difference / 3 (Richardson) estimating the
/// quadrature error, `h` halved until it is below `tol/2`. The integration stops at the first `T`
/// where the tail bound `∫_T^∞ |c_r z(t)| dt ≤ ‖c_r‖ · 2 λmax(P) √(z(T)ᵀ P z(T) / λmin(P))`
/// (`Aᵀ P + P A = −I`, so `‖z‖` decays at least as `e^{−t/(2 λmax)}`) is below `tol/2`.
///
/// # Errors
/// [`L1NormError`].
pub fn l1_norm(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    tol: f64,
) -> Result<L1Norm, L1NormError> {
    let n = a.nrows();
    let ok = n > 0
        && a.is_square()
        && b.nrows() == n
        && b.ncols() > 0
        && c.ncols() == n
        && c.nrows() > 0
        && a.iter()
            .chain(b.iter())
            .chain(c.iter())
            .all(|v| v.is_finite());
    if !ok {
        return Err(L1NormError::Shape);
    }
    if !(tol.is_finite() && tol > 0.0) {
        return Err(L1NormError::Tolerance(tol));
    }
    let max_real_part = spectral_abscissa(a);
    if max_real_part >= 0.0 {
        return Err(L1NormError::NotStable { max_real_part });
    }
    // Tail bound from the Lyapunov function of ż = A z with −I on the right.
    let p = solve_lyapunov_p(a, &DMatrix::identity(n, n))
        .map_err(|e| L1NormError::Solver(e.to_string()))?;
    let ev = p.clone().symmetric_eigen().eigenvalues;
    let (lmin, lmax) = (ev.min(), ev.max());
    if lmin.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(L1NormError::Solver("P is not positive definite".into()));
    }
    let c_norms: Vec<f64> = (0..c.nrows()).map(|r| c.row(r).norm()).collect();
    let spectral_radius = spectral_radius(a).unwrap_or(1.0).max(1e-12);
    let (p_out, m) = (c.nrows(), b.ncols());
    let mut h = 0.05 / spectral_radius;
    let mut last_estimate = f64::INFINITY;
    let mut samples = 0usize;
    for _ in 0..12 {
        // Integrate with step h; keep the 2h trapezoid alongside (even samples).
        let phi = (a * h).exp();
        if !phi.iter().all(|v| v.is_finite()) {
            return Err(L1NormError::Solver("e^{Ah} overflowed".into()));
        }
        let mut fine = DMatrix::<f64>::zeros(p_out, m);
        let mut coarse = DMatrix::<f64>::zeros(p_out, m);
        let mut z = b.clone();
        let mut g_prev = c * &z;
        let mut g_prev2 = g_prev.clone();
        let mut k = 0usize;
        let mut next = z.clone();
        let mut g = g_prev.clone();
        let horizon_done = loop {
            next.gemm(1.0, &phi, &z, 0.0);
            std::mem::swap(&mut z, &mut next);
            g.gemm(1.0, c, &z, 0.0);
            k += 1;
            for (f, (gn, gp)) in fine.iter_mut().zip(g.iter().zip(g_prev.iter())) {
                *f += 0.5 * h * (gn.abs() + gp.abs());
            }
            if k.is_multiple_of(2) {
                for (f, (gn, gp)) in coarse.iter_mut().zip(g.iter().zip(g_prev2.iter())) {
                    *f += h * (gn.abs() + gp.abs());
                }
                g_prev2.copy_from(&g);
                // The tail bound, checked at even samples so both rules cover [0, T].
                let mut worst_tail = 0.0f64;
                for j in 0..m {
                    let zj = z.column(j);
                    let v = (zj.transpose() * &p * zj)[(0, 0)].max(0.0);
                    let s = 2.0 * lmax * (v / lmin).sqrt();
                    for cn in &c_norms {
                        worst_tail = worst_tail.max(cn * s);
                    }
                }
                if worst_tail <= 0.5 * tol {
                    break Some(worst_tail);
                }
            }
            std::mem::swap(&mut g_prev, &mut g);
            if samples + k >= MAX_SAMPLES {
                break None;
            }
        };
        let Some(tail) = horizon_done else {
            return Err(L1NormError::NoConvergence {
                tolerance: tol,
                estimate: last_estimate,
            });
        };
        samples += k;
        let quad = (&fine - &coarse).amax() / 3.0;
        last_estimate = quad + tail;
        if quad <= 0.5 * tol {
            let norm = (0..p_out).map(|r| fine.row(r).sum()).fold(0.0, f64::max);
            return Ok(L1Norm {
                norm,
                entries: fine,
                error_estimate: last_estimate,
                horizon_s: k as f64 * h,
                step_s: h,
            });
        }
        h *= 0.5;
    }
    Err(L1NormError::NoConvergence {
        tolerance: tol,
        estimate: last_estimate,
    })
}

/// What [`L1Design::l1_condition`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct L1Condition {
    /// `max over ω ∈ [ω_l, ω_u]^m` of `‖G‖_L1`, evaluated on [`OMEGA_GRID`](super::OMEGA_GRID) evenly spaced points
    /// of `[ω_l, ω_u]` (both ends included) per input: a grid, not a bound between its points.
    pub g_norm: f64,
    /// `L_g`, the Lipschitz bound of the nonlinearity given.
    pub l_g: f64,
    /// `L_x` of the design (Eq. (23), [`L1Design::l_x`]).
    pub l_x: f64,
    /// `L_z` of the design (Eq. (23), [`L1Design::l_z`]): reported only, it drops out of
    /// Remark 2's condition.
    pub l_z: f64,
    /// `‖G‖_L1 · (L_g + L_x)`.
    pub product: f64,
    /// `product < 1`: Remark 2, the limit of Eq. (26) for a globally Lipschitz `K0`,
    /// `‖G‖_L1 < 1/L` with `L = L_g + L_x`.
    pub holds: bool,
}

impl L1Design {
    /// The realisation `(A_G, B_G, C_G)` of `G(s) = H(s)(I − C(s))` for effectiveness `omega`
    /// (one per input): state `[x; η_1; …; η_m]`,
    /// `A_G = [[A_m, −B1 diag(C_c,i)], [0, diag(A_c,i)]]`, `B_G = [B1; diag(B_c,i)]`,
    /// `C_G = [I 0]`, with `(A_c,i, B_c,i, C_c,i)` the closed loop `C_i` of the filter at
    /// `ω_i k_i`. Column `j` of `G` uses only `ω_j`.
    #[must_use]
    pub fn g_realisation(&self, omega: &[f64]) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (n, m) = self.b1.shape();
        let d = self.filter.order();
        let size = n + m * d;
        let mut a = DMatrix::zeros(size, size);
        let mut b = DMatrix::zeros(size, m);
        let mut c = DMatrix::zeros(n, size);
        a.view_mut((0, 0), (n, n)).copy_from(&self.a_m);
        b.view_mut((0, 0), (n, m)).copy_from(&self.b1);
        for i in 0..n {
            c[(i, i)] = 1.0;
        }
        for (j, (&w, &k)) in omega.iter().zip(&self.k).enumerate().take(m) {
            let cl = self.filter.closed_loop(w * k);
            let o = n + j * d;
            a.view_mut((o, o), (d, d)).copy_from(&cl.a);
            b.view_mut((o, j), (d, 1)).copy_from(&cl.b);
            // 1 − C_j: output −C_c η + w feeds H's column j.
            let coupling = -(self.b1.column(j) * &cl.c);
            a.view_mut((0, o), (n, d)).copy_from(&coupling);
        }
        (a, b, c)
    }

    /// `‖G‖_L1` at effectiveness `omega` to tolerance `tol`.
    ///
    /// # Errors
    /// [`L1NormError`] (e.g. an unstable `C(s)` at this `ω`).
    pub fn g_norm(&self, omega: &[f64], tol: f64) -> Result<L1Norm, L1NormError> {
        let (a, b, c) = self.g_realisation(omega);
        l1_norm(&a, &b, &c, tol)
    }

    /// `‖G‖_L1 (L_g + L_x) < 1` over `ω ∈ [ω_l, ω_u]^m` (Remark 2) for the nonlinearity's
    /// Lipschitz bound `l_g`, with `L_x` from the design ([`L1Design::l_x`]). Each column of `G`
    /// depends on its own `ω_j` only, so the worst row sum is `max_r Σ_j max_{ω_j} ∫|g_rj|`,
    /// evaluated on [`OMEGA_GRID`](super::OMEGA_GRID) evenly spaced points of `[ω_l, ω_u]` (both ends included).
    ///
    /// # Errors
    /// [`L1NormError`].
    pub fn l1_condition(&self, l_g: f64, tol: f64) -> Result<L1Condition, L1NormError> {
        let (n, m) = self.b1.shape();
        let mut worst = DMatrix::<f64>::zeros(n, m);
        let (lo, hi) = self.omega_bounds;
        for w in omega_grid(lo, hi) {
            let norm = self.g_norm(&vec![w; m], tol)?;
            for (x, y) in worst.iter_mut().zip(norm.entries.iter()) {
                *x = x.max(*y);
            }
        }
        let g_norm = (0..n).map(|r| worst.row(r).sum()).fold(0.0, f64::max);
        let l_x = self.l_x();
        let product = g_norm * (l_g + l_x);
        Ok(L1Condition {
            g_norm,
            l_g,
            l_x,
            l_z: self.l_z(),
            product,
            holds: product < 1.0,
        })
    }
}
