//! Pseudo-inverse control allocation: more surfaces than axes.
//!
//! For `B` (`k` axes × `m` surfaces, `m ≥ k`, full row rank) and a demanded `v` (`k`), the
//! allocation `u = Bᵀ (B Bᵀ)⁻¹ v` is the minimum-norm `u` with `B u = v` (the right
//! Moore–Penrose inverse; study 000's Eq. (24), `u_c = B₁ᵀ (B₁ B₁ᵀ)⁻¹ (…)`). The weighted form
//! `u = W⁻¹ Bᵀ (B W⁻¹ Bᵀ)⁻¹ v` minimises `uᵀ W u` instead (`W` symmetric positive definite; a
//! large `W_ii` spares surface `i`). Both follow from the Lagrangian of
//! `min uᵀWu s.t. Bu = v` (e.g. Durham, Bordignon & Beck, *Aircraft Control Allocation*,
//! Wiley 2017, §3).
//!
//! Why a matrix built once: `B` is fixed per configuration, so the `m × k` allocation matrix is
//! computed at construction (Cholesky of the `k × k` Gram matrix `B W⁻¹ Bᵀ`) and the per-step
//! [`PseudoInverseAllocation::allocate`] is one matrix–vector product into the caller's slice. An
//! SVD pseudo-inverse would also handle rank deficiency silently (dropping an axis); here that is
//! an error, since an axis no surface combination moves is a configuration mistake.
use super::{all_finite, check_len, is_symmetric, symmetrise, AllocationError, LengthMismatch};
use nalgebra::{Cholesky, DMatrix, SymmetricEigen};

/// `B W⁻¹ Bᵀ` with `λ_min / λ_max` at or below this is rank-deficient
/// ([`AllocationError::RankDeficient`]); it bounds the condition number of `B` (unweighted) at
/// 10⁶.
pub const ALLOCATION_RANK_TOLERANCE: f64 = 1e-12;

/// A pseudo-inverse allocator `u = M v`, `M = W⁻¹ Bᵀ (B W⁻¹ Bᵀ)⁻¹` (`W = I` when unweighted).
///
/// Call contract: [`PseudoInverseAllocation::new`] / [`PseudoInverseAllocation::weighted`]
/// validate `B` (and `W`) and compute `M`; [`PseudoInverseAllocation::allocate`] writes `u = M v`
/// without allocating; then `B u = v` to round-off.
#[derive(Debug, Clone, PartialEq)]
pub struct PseudoInverseAllocation {
    matrix: DMatrix<f64>,
}

impl PseudoInverseAllocation {
    /// The minimum-norm allocator `M = Bᵀ (B Bᵀ)⁻¹` for `B` (axes × surfaces).
    ///
    /// # Errors
    /// [`AllocationError`]: empty or non-finite `B`, fewer surfaces than axes, rank-deficient `B`.
    pub fn new(b: &DMatrix<f64>) -> Result<Self, AllocationError> {
        check_b(b)?;
        let bt = b.transpose();
        Self::from_weighted_parts(b, bt)
    }

    /// The weighted allocator `M = W⁻¹ Bᵀ (B W⁻¹ Bᵀ)⁻¹`, minimising `uᵀ W u` subject to
    /// `B u = v`; `W` symmetric positive definite, surfaces × surfaces.
    ///
    /// # Errors
    /// As [`PseudoInverseAllocation::new`], plus a `W` of the wrong shape, non-finite, or not
    /// symmetric positive definite.
    pub fn weighted(b: &DMatrix<f64>, w: &DMatrix<f64>) -> Result<Self, AllocationError> {
        check_b(b)?;
        let m = b.ncols();
        if w.shape() != (m, m) {
            return Err(AllocationError::WeightShape {
                surfaces: m,
                rows: w.nrows(),
                cols: w.ncols(),
            });
        }
        if !all_finite(w) {
            return Err(AllocationError::NonFiniteInput { name: "W" });
        }
        if !is_symmetric(w) {
            return Err(AllocationError::WeightNotPositiveDefinite);
        }
        let w_chol =
            Cholesky::new(symmetrise(w)).ok_or(AllocationError::WeightNotPositiveDefinite)?;
        // W⁻¹ Bᵀ, m × k.
        let w_inv_bt = w_chol.solve(&b.transpose());
        Self::from_weighted_parts(b, w_inv_bt)
    }

    /// `M = (W⁻¹Bᵀ) (B W⁻¹ Bᵀ)⁻¹` from `W⁻¹ Bᵀ`.
    fn from_weighted_parts(
        b: &DMatrix<f64>,
        w_inv_bt: DMatrix<f64>,
    ) -> Result<Self, AllocationError> {
        let gram = symmetrise(&(b * &w_inv_bt)); // k × k, symmetric ≥ 0
        let ev = SymmetricEigen::try_new(gram.clone(), f64::EPSILON, 10_000)
            .ok_or(AllocationError::RankDeficient { ratio: 0.0 })?
            .eigenvalues;
        let (lo, hi) = ev.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &l| {
            (lo.min(l), hi.max(l))
        });
        let ratio = if hi > 0.0 { lo / hi } else { 0.0 };
        // NaN (from a NaN eigenvalue) also counts as rank-deficient.
        if ratio.is_nan() || ratio <= ALLOCATION_RANK_TOLERANCE {
            return Err(AllocationError::RankDeficient { ratio });
        }
        let g_chol = Cholesky::new(gram).ok_or(AllocationError::RankDeficient { ratio })?;
        // M = W⁻¹Bᵀ G⁻¹ = (G⁻¹ (W⁻¹Bᵀ)ᵀ)ᵀ, G symmetric.
        let matrix = g_chol.solve(&w_inv_bt.transpose()).transpose();
        if !all_finite(&matrix) {
            return Err(AllocationError::RankDeficient { ratio });
        }
        Ok(PseudoInverseAllocation { matrix })
    }

    /// The allocation matrix `M` (surfaces × axes).
    #[must_use]
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.matrix
    }

    /// The number of axes `k` (length of `v`).
    #[must_use]
    pub fn axes(&self) -> usize {
        self.matrix.ncols()
    }

    /// The number of surfaces `m` (length of `u`).
    #[must_use]
    pub fn surfaces(&self) -> usize {
        self.matrix.nrows()
    }

    /// Writes `u = M v`. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `v` is not `axes()` long or `u` not `surfaces()` long (`u` is left
    /// untouched).
    pub fn allocate(&self, v: &[f64], u: &mut [f64]) -> Result<(), LengthMismatch> {
        check_len("v", self.axes(), v.len())?;
        check_len("u", self.surfaces(), u.len())?;
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = self
                .matrix
                .row(i)
                .iter()
                .zip(v)
                .map(|(mij, vj)| mij * vj)
                .sum();
        }
        Ok(())
    }
}

fn check_b(b: &DMatrix<f64>) -> Result<(), AllocationError> {
    let (axes, surfaces) = b.shape();
    if axes == 0 || surfaces == 0 {
        return Err(AllocationError::Empty);
    }
    if surfaces < axes {
        return Err(AllocationError::FewerSurfacesThanAxes { axes, surfaces });
    }
    if !all_finite(b) {
        return Err(AllocationError::NonFiniteInput { name: "B" });
    }
    Ok(())
}
