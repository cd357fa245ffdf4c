//! Control math shared by the laws (issue 3, part 1): written once, tested against known answers.
//!
//! What it holds:
//! - [`lyapunov`]: the continuous Lyapunov equation `A X + X Aᵀ + Q = 0`, and the form the
//!   adaptive laws use, `P A_m + A_mᵀ P = −Q` ([`solve_lyapunov_p`]);
//! - [`riccati`]: the continuous algebraic Riccati equation and the LQR gain, by Newton–Kleinman;
//! - [`discretise`]: zero-order-hold discretisation by the augmented matrix exponential;
//! - [`filters`]: first- and second-order low-pass filters in state-space form, discretised
//!   exactly at construction, with a non-allocating per-step `step`;
//! - [`projection`]: the projection operator of the L1 literature (vector and scalar interval);
//! - [`allocation`]: pseudo-inverse control allocation, plain and weighted.
//!
//! Why by hand: nalgebra 0.33 has LU, Cholesky, Schur, SVD and the matrix exponential, but no
//! Lyapunov or Riccati solver, and the crates that have one bring LAPACK (a C/Fortran toolchain)
//! with them. The matrices of an inner loop are small (a few axes, at most ~20 states), so the
//! simplest correct methods are enough: the Kronecker form for Lyapunov and Newton–Kleinman (a
//! sequence of Lyapunov solves) for Riccati. Every solver states its size limit.
//!
//! Design decision: configuration-time operations take and return `DMatrix<f64>` and fail with a
//! typed error, one enum per operation ([`LyapunovError`], [`RiccatiError`], [`DiscretiseError`],
//! [`FilterError`], [`ProjectionError`], [`AllocationError`]); per-step operations
//! ([`FirstOrderLowPass::step`], [`Projection::project_in_place`],
//! [`PseudoInverseAllocation::allocate`]...) work on fixed-size state or caller-provided slices and
//! never allocate; the only way they can fail — slices of the wrong length — is [`LengthMismatch`].
//! The alternative, generic code over nalgebra's dimension and storage types everywhere, was
//! rejected: the signatures become unreadable and the laws size their buffers at run time anyway.
//!
//! ```
//! use aeroloop_components::math::{lqr, solve_lyapunov};
//! use nalgebra::DMatrix;
//! // Double integrator, Q = I, R = 1: K = [1, √3].
//! let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
//! let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
//! let k = lqr(&a, &b, &DMatrix::identity(2, 2), &DMatrix::identity(1, 1))?;
//! assert!((k[(0, 0)] - 1.0).abs() < 1e-9 && (k[(0, 1)] - 3f64.sqrt()).abs() < 1e-9);
//! // Diagonal A: X_ii = Q_ii / (−2 a_i).
//! let x = solve_lyapunov(&DMatrix::from_diagonal_element(1, 1, -2.0), &DMatrix::identity(1, 1))?;
//! assert!((x[(0, 0)] - 0.25).abs() < 1e-15);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod allocation;
pub mod discretise;
pub mod filters;
pub mod lyapunov;
pub mod projection;
pub mod riccati;

pub use allocation::{PseudoInverseAllocation, ALLOCATION_RANK_TOLERANCE};
pub use discretise::{zoh, ZohModel};
pub use filters::{DiscreteFilter, FilterBank, FirstOrderLowPass, SecondOrderLowPass};
pub use lyapunov::{lyapunov_residual, solve_lyapunov, solve_lyapunov_p, LYAPUNOV_MAX_DIM};
pub use projection::{IntervalProjection, Projection};
pub use riccati::{care_residual, lqr, solve_care, CareSolution, CareSolver};

use nalgebra::{Complex, DMatrix, DVector, Schur};

/// Why [`solve_lyapunov`] or [`solve_lyapunov_p`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LyapunovError {
    /// `A` has no rows.
    #[error("A is empty")]
    Empty,
    /// `A` is not square.
    #[error("A must be square, got {rows}×{cols}")]
    NotSquare {
        /// Rows of `A`.
        rows: usize,
        /// Columns of `A`.
        cols: usize,
    },
    /// `Q` is not the size of `A`.
    #[error("Q must be {n}×{n} like A, got {rows}×{cols}")]
    DimensionMismatch {
        /// The order of `A`.
        n: usize,
        /// Rows of `Q`.
        rows: usize,
        /// Columns of `Q`.
        cols: usize,
    },
    /// `A` is larger than the Kronecker-form solver accepts ([`LYAPUNOV_MAX_DIM`]).
    #[error("A is {n}×{n}; the Kronecker-form solver accepts at most {max}×{max}")]
    TooLarge {
        /// The order of `A`.
        n: usize,
        /// The largest accepted order.
        max: usize,
    },
    /// An entry of `A` or `Q` is NaN or infinite.
    #[error("{name} has a non-finite entry")]
    NonFiniteInput {
        /// `"A"` or `"Q"`.
        name: &'static str,
    },
    /// `Q` is not symmetric (the symmetrised solution would solve a different equation).
    #[error("Q must be symmetric (largest |Q_ij − Q_ji| = {asymmetry:e})")]
    NotSymmetric {
        /// The largest `|Q_ij − Q_ji|`.
        asymmetry: f64,
    },
    /// Two eigenvalues of `A` sum to (nearly) zero, `λ_i + λ_j ≈ 0`: the equation has no unique
    /// solution (e.g. `A` has an eigenvalue at 0 or a pair `±jω`).
    #[error("singular: eigenvalues of A sum to {min_sum:e} (λi + λj = 0 has no unique solution)")]
    Singular {
        /// The smallest `|λ_i + λ_j|` found.
        min_sum: f64,
    },
    /// The linear system was solved but the solution does not satisfy the equation to 1e-8
    /// (relative): `A` is too close to singular for this solver.
    #[error("ill-conditioned: relative residual {relative_residual:e} after solving")]
    IllConditioned {
        /// `‖A X + X Aᵀ + Q‖_F / max(‖Q‖_F, ‖A‖_F ‖X‖_F)`.
        relative_residual: f64,
    },
    /// The solution has a NaN or infinite entry (overflow).
    #[error("the solution has a non-finite entry")]
    NonFiniteResult,
}

/// Why [`CareSolver::solve`] (and [`solve_care`], [`lqr`]) failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    /// `A` has no rows, or `B` no columns.
    #[error("A or B is empty")]
    Empty,
    /// A matrix has the wrong shape.
    #[error("{name} must be {expected_rows}×{expected_cols}, got {rows}×{cols}")]
    DimensionMismatch {
        /// `"A"`, `"B"`, `"Q"`, `"R"` or `"initial gain"`.
        name: &'static str,
        /// The rows it must have.
        expected_rows: usize,
        /// The columns it must have.
        expected_cols: usize,
        /// The rows it has.
        rows: usize,
        /// The columns it has.
        cols: usize,
    },
    /// `A` is larger than the inner Lyapunov solver accepts ([`LYAPUNOV_MAX_DIM`]).
    #[error("A is {n}×{n}; the solver accepts at most {max}×{max}")]
    TooLarge {
        /// The order of `A`.
        n: usize,
        /// The largest accepted order.
        max: usize,
    },
    /// An input has a NaN or infinite entry.
    #[error("{name} has a non-finite entry")]
    NonFiniteInput {
        /// `"A"`, `"B"`, `"Q"`, `"R"` or `"initial gain"`.
        name: &'static str,
    },
    /// `Q` or `R` is not symmetric.
    #[error("{name} must be symmetric (largest asymmetry {asymmetry:e})")]
    NotSymmetric {
        /// `"Q"` or `"R"`.
        name: &'static str,
        /// The largest `|M_ij − M_ji|`.
        asymmetry: f64,
    },
    /// `R` is not positive definite (its Cholesky factorisation fails).
    #[error("R must be positive definite")]
    RNotPositiveDefinite,
    /// `Q` has a negative eigenvalue (it must be positive semi-definite).
    #[error("Q must be positive semi-definite (smallest eigenvalue {min_eigenvalue:e})")]
    QNotPositiveSemidefinite {
        /// The smallest eigenvalue of `Q`.
        min_eigenvalue: f64,
    },
    /// The initial gain given does not stabilise `A − B K0`.
    #[error("the initial gain does not stabilise A − B K0 (largest real part {max_real_part})")]
    InitialGainNotStabilising {
        /// The largest real part of the eigenvalues of `A − B K0`.
        max_real_part: f64,
    },
    /// `A` is not Hurwitz and Bass's method found no stabilising gain: `(A, B)` is not
    /// controllable. It may still be stabilisable (an uncontrollable part that is stable):
    /// then pass a stabilising gain with [`CareSolver::initial_gain`].
    #[error("(A, B) is not controllable and A is not Hurwitz: not stabilisable, or pass a stabilising initial gain")]
    NotStabilisable,
    /// The iteration converged but `A − B K` is not Hurwitz: `(Q, A)` is not detectable (an
    /// unstable mode that `Q` does not see), so no stabilising solution exists.
    #[error("the solution does not stabilise A − B K (largest real part {max_real_part}): (Q, A) not detectable")]
    NotDetectable {
        /// The largest real part of the eigenvalues of `A − B K`.
        max_real_part: f64,
    },
    /// The iteration cap was reached before the relative change of `P` fell below the tolerance.
    #[error("no convergence in {iterations} iterations (last relative change {change:e})")]
    NoConvergence {
        /// Iterations done.
        iterations: usize,
        /// The last `‖P_k − P_{k−1}‖_F / max(1, ‖P_k‖_F)`.
        change: f64,
    },
    /// An inner Lyapunov solve failed (an iterate lost stability, or ill-conditioning).
    #[error("inner Lyapunov solve: {0}")]
    Lyapunov(#[source] LyapunovError),
    /// The solution has a NaN or infinite entry.
    #[error("the solution has a non-finite entry")]
    NonFiniteResult,
}

/// Why [`zoh`] failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DiscretiseError {
    /// `A` has no rows.
    #[error("A is empty")]
    Empty,
    /// `A` is not square.
    #[error("A must be square, got {rows}×{cols}")]
    NotSquare {
        /// Rows of `A`.
        rows: usize,
        /// Columns of `A`.
        cols: usize,
    },
    /// `B` does not have as many rows as `A`.
    #[error("B must have {n} rows like A, got {rows}")]
    DimensionMismatch {
        /// The order of `A`.
        n: usize,
        /// Rows of `B`.
        rows: usize,
    },
    /// An entry of `A` or `B` is NaN or infinite.
    #[error("{name} has a non-finite entry")]
    NonFiniteInput {
        /// `"A"` or `"B"`.
        name: &'static str,
    },
    /// The sampling period is not finite and > 0.
    #[error("the period must be finite and > 0, got {period}")]
    InvalidPeriod {
        /// The period given, in seconds.
        period: f64,
    },
    /// The exponential overflowed (`A T` far too unstable).
    #[error("the discretised matrices have a non-finite entry (overflow)")]
    NonFiniteResult,
}

/// Why a filter could not be built ([`FirstOrderLowPass::new`], [`SecondOrderLowPass::new`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FilterError {
    /// The bandwidth (or natural frequency) is not finite and > 0.
    #[error("the frequency must be finite and > 0 rad/s, got {value}")]
    InvalidFrequency {
        /// The value given, in rad/s.
        value: f64,
    },
    /// The damping ratio is not finite and > 0.
    #[error("the damping ratio must be finite and > 0, got {value}")]
    InvalidDamping {
        /// The value given.
        value: f64,
    },
    /// The discretisation failed (the period is not finite and > 0, or overflow).
    #[error("discretisation: {0}")]
    Discretise(#[source] DiscretiseError),
}

/// Why a projection operator could not be built ([`Projection::new`],
/// [`IntervalProjection::new`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProjectionError {
    /// The bound `θ_max` is not finite and > 0.
    #[error("the bound θ_max must be finite and > 0, got {value}")]
    InvalidBound {
        /// The value given.
        value: f64,
    },
    /// The interval is not finite with `lower < upper`.
    #[error("the interval must be finite with lower < upper, got [{lower}, {upper}]")]
    InvalidInterval {
        /// The lower end given.
        lower: f64,
        /// The upper end given.
        upper: f64,
    },
    /// The tolerance `ε` is not finite and > 0.
    #[error("the tolerance ε must be finite and > 0, got {value}")]
    InvalidEpsilon {
        /// The value given.
        value: f64,
    },
}

/// Why a [`PseudoInverseAllocation`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AllocationError {
    /// `B` has no rows or no columns.
    #[error("B is empty")]
    Empty,
    /// `B` has fewer columns (surfaces) than rows (axes): `B Bᵀ` is singular.
    #[error("B has {surfaces} surfaces (columns) for {axes} axes (rows); need at least as many surfaces as axes")]
    FewerSurfacesThanAxes {
        /// Rows of `B`.
        axes: usize,
        /// Columns of `B`.
        surfaces: usize,
    },
    /// An entry of `B` or `W` is NaN or infinite.
    #[error("{name} has a non-finite entry")]
    NonFiniteInput {
        /// `"B"` or `"W"`.
        name: &'static str,
    },
    /// `B W⁻¹ Bᵀ` is singular to working precision: `B` is rank-deficient (two axes driven by
    /// proportional surface combinations, or an axis no surface moves).
    #[error("B is rank-deficient: λmin/λmax of B W⁻¹ Bᵀ = {ratio:e} (tolerance {ALLOCATION_RANK_TOLERANCE:e})")]
    RankDeficient {
        /// Smallest over largest eigenvalue of `B W⁻¹ Bᵀ`.
        ratio: f64,
    },
    /// The weight `W` is not surfaces × surfaces.
    #[error("W must be {surfaces}×{surfaces}, got {rows}×{cols}")]
    WeightShape {
        /// Columns of `B`.
        surfaces: usize,
        /// Rows of `W`.
        rows: usize,
        /// Columns of `W`.
        cols: usize,
    },
    /// The weight `W` is not symmetric positive definite.
    #[error("W must be symmetric positive definite")]
    WeightNotPositiveDefinite,
}

/// A per-step operation was handed slices of the wrong length (a programming error: the sizes
/// are fixed when the operator is built). Nothing was written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{what}: expected length {expected}, got {found}")]
pub struct LengthMismatch {
    /// Which argument (`"input"`, `"output"`, `"theta"`, `"y"`...).
    pub what: &'static str,
    /// The length the operator was built for.
    pub expected: usize,
    /// The length given.
    pub found: usize,
}

/// `Err` unless `found == expected`.
pub(crate) fn check_len(
    what: &'static str,
    expected: usize,
    found: usize,
) -> Result<(), LengthMismatch> {
    if expected == found {
        Ok(())
    } else {
        Err(LengthMismatch {
            what,
            expected,
            found,
        })
    }
}

/// Every entry finite.
pub(crate) fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// The largest `|M_ij − M_ji|` of a square matrix.
pub(crate) fn asymmetry(m: &DMatrix<f64>) -> f64 {
    let n = m.nrows();
    let mut worst = 0.0f64;
    for i in 0..n {
        for j in (i + 1)..n {
            worst = worst.max((m[(i, j)] - m[(j, i)]).abs());
        }
    }
    worst
}

/// `(M + Mᵀ) / 2`.
pub(crate) fn symmetrise(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// Asymmetry tolerated in an input that must be symmetric, relative to its largest entry.
pub(crate) const SYMMETRY_TOLERANCE: f64 = 1e-10;

/// Whether `m` is symmetric to [`SYMMETRY_TOLERANCE`] (relative to its largest entry).
pub(crate) fn is_symmetric(m: &DMatrix<f64>) -> bool {
    asymmetry(m) <= SYMMETRY_TOLERANCE * m.amax().max(f64::MIN_POSITIVE)
}

/// The eigenvalues of a square matrix by the real Schur form, or `None` when the QR iteration
/// does not converge (it always does in practice for finite input).
pub(crate) fn eigenvalues(a: &DMatrix<f64>) -> Option<DVector<Complex<f64>>> {
    Schur::try_new(a.clone(), f64::EPSILON, 10_000).map(|s| s.complex_eigenvalues())
}

/// The largest real part of the eigenvalues of `a` (the spectral abscissa), `+∞` when the
/// eigenvalues cannot be computed (treated as "not known to be stable").
pub(crate) fn spectral_abscissa(a: &DMatrix<f64>) -> f64 {
    eigenvalues(a).map_or(f64::INFINITY, |ev| {
        ev.iter().map(|l| l.re).fold(f64::NEG_INFINITY, f64::max)
    })
}

/// The largest modulus of the eigenvalues of `a` (the spectral radius), `None` when the
/// eigenvalues cannot be computed. A sampled map `x ← a x` is stable only when it is below 1.
pub(crate) fn spectral_radius(a: &DMatrix<f64>) -> Option<f64> {
    eigenvalues(a).map(|ev| ev.iter().map(|l| l.norm()).fold(0.0, f64::max))
}
