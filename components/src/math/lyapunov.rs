//! The continuous Lyapunov equation, by the Kronecker (vectorised) form.
//!
//! Why the Kronecker form: with `vec` stacking columns, `vec(A X Bᵀ) = (B ⊗ A) vec X`, so
//! `A X + X Aᵀ + Q = 0` is the linear system `(I ⊗ A + A ⊗ I) vec X = −vec Q` of order `n²`,
//! solved by LU with partial pivoting. It costs `O(n⁶)` flops and `O(n⁴)` memory, which is
//! nothing for an inner loop (n ≤ 20: a 400 × 400 system, ~2·10⁷ flops, 1.3 MB) and has no
//! iteration to converge. Bartels–Stewart (Schur form, `O(n³)`) was rejected for now: nalgebra's
//! real Schur form is there, but the quasi-triangular back-substitution with 2 × 2 blocks is more
//! code to get right than the problem sizes justify. Above [`LYAPUNOV_MAX_DIM`] the solver
//! refuses ([`LyapunovError::TooLarge`]) rather than silently taking seconds.
//!
//! Uniqueness: the Kronecker matrix has eigenvalues `λ_i + λ_j` (Horn & Johnson, *Topics in
//! Matrix Analysis*, Thm. 4.4.5), so the solution is unique iff no two eigenvalues of `A` sum to
//! zero; the solver checks that from the eigenvalues before solving ([`LyapunovError::Singular`])
//! and checks the residual after ([`LyapunovError::IllConditioned`]).
use super::{all_finite, asymmetry, eigenvalues, is_symmetric, symmetrise, LyapunovError};
use nalgebra::{DMatrix, DVector};

/// The largest order `n` of `A` the Kronecker-form solver accepts (the linear system is
/// `n² × n²`: 400 × 400 at the limit).
pub const LYAPUNOV_MAX_DIM: usize = 20;

/// `|λ_i + λ_j|` at or below this times `max(‖A‖_F, tiny)` counts as zero: the equation is
/// singular.
const SINGULARITY_TOLERANCE: f64 = 1e-10;

/// A solution whose relative residual exceeds this is refused as ill-conditioned.
const RESIDUAL_TOLERANCE: f64 = 1e-8;

/// Solves the continuous Lyapunov equation `A X + X Aᵀ + Q = 0` for `X` (symmetric).
///
/// `A` must be square of order `n ≤` [`LYAPUNOV_MAX_DIM`], `Q` symmetric `n × n`, both finite.
/// The solution is unique iff no two eigenvalues of `A` sum to zero; when `A` is Hurwitz and
/// `Q ≥ 0` it is `X = ∫₀^∞ e^{At} Q e^{Aᵀt} dt ≥ 0`. The result is symmetrised, `(X + Xᵀ)/2`.
///
/// Method: Kronecker form `(I ⊗ A + A ⊗ I) vec X = −vec Q`, LU (see the module docs).
///
/// # Errors
/// [`LyapunovError`]: empty, non-square, mismatched, too large, non-finite or asymmetric input;
/// singular (`λ_i + λ_j ≈ 0`); ill-conditioned; non-finite result.
pub fn solve_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>, LyapunovError> {
    let n = check_inputs(a, q)?;
    check_spectrum(a)?;
    let eye = DMatrix::<f64>::identity(n, n);
    let kron = eye.kronecker(a) + a.kronecker(&eye);
    // nalgebra stores column-major, so the slice of Q is vec Q.
    let rhs = -DVector::from_column_slice(q.as_slice());
    let vec_x = kron
        .lu()
        .solve(&rhs)
        .ok_or(LyapunovError::Singular { min_sum: 0.0 })?;
    let x = symmetrise(&DMatrix::from_column_slice(n, n, vec_x.as_slice()));
    if !all_finite(&x) {
        return Err(LyapunovError::NonFiniteResult);
    }
    let scale = q.norm().max(a.norm() * x.norm()).max(f64::MIN_POSITIVE);
    let relative_residual = lyapunov_residual(a, &x, q) / scale;
    if relative_residual.is_nan() || relative_residual > RESIDUAL_TOLERANCE {
        return Err(LyapunovError::IllConditioned { relative_residual });
    }
    Ok(x)
}

/// Solves `P A_m + A_mᵀ P = −Q` for `P`: the form of the adaptive laws (the `P` of
/// `Θ̇ = −Γ Φ eᵀ P B`, study 000's Eq. (11)), i.e. [`solve_lyapunov`] with `A = A_mᵀ`.
///
/// For a Hurwitz `A_m` and `Q > 0`, `P = ∫₀^∞ e^{A_mᵀt} Q e^{A_m t} dt > 0`, and
/// `V = eᵀ P e` decreases along `ė = A_m e` as `V̇ = −eᵀ Q e`.
///
/// # Errors
/// As [`solve_lyapunov`].
pub fn solve_lyapunov_p(
    a_m: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<DMatrix<f64>, LyapunovError> {
    solve_lyapunov(&a_m.transpose(), q)
}

/// The Frobenius norm of the residual `A X + X Aᵀ + Q` (0 for an exact solution). For the `P`
/// form pass `A = A_mᵀ`. Shapes must agree (it is a checking helper for tests and callers that
/// already hold a solution; it panics like nalgebra's products on mismatched shapes).
#[must_use]
pub fn lyapunov_residual(a: &DMatrix<f64>, x: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    (a * x + x * a.transpose() + q).norm()
}

/// Shapes, size limit, finiteness and symmetry of `(A, Q)`; returns `n`.
fn check_inputs(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<usize, LyapunovError> {
    let (rows, cols) = a.shape();
    if rows == 0 {
        return Err(LyapunovError::Empty);
    }
    if rows != cols {
        return Err(LyapunovError::NotSquare { rows, cols });
    }
    let n = rows;
    if q.shape() != (n, n) {
        return Err(LyapunovError::DimensionMismatch {
            n,
            rows: q.nrows(),
            cols: q.ncols(),
        });
    }
    if n > LYAPUNOV_MAX_DIM {
        return Err(LyapunovError::TooLarge {
            n,
            max: LYAPUNOV_MAX_DIM,
        });
    }
    if !all_finite(a) {
        return Err(LyapunovError::NonFiniteInput { name: "A" });
    }
    if !all_finite(q) {
        return Err(LyapunovError::NonFiniteInput { name: "Q" });
    }
    if !is_symmetric(q) {
        return Err(LyapunovError::NotSymmetric {
            asymmetry: asymmetry(q),
        });
    }
    Ok(n)
}

/// Refuses `A` with `λ_i + λ_j ≈ 0` for some `i, j` (including `i = j`: an eigenvalue at 0).
fn check_spectrum(a: &DMatrix<f64>) -> Result<(), LyapunovError> {
    // If the Schur iteration fails, fall through: the LU and the residual check still guard.
    let Some(ev) = eigenvalues(a) else {
        return Ok(());
    };
    let mut min_sum = f64::INFINITY;
    for (i, li) in ev.iter().enumerate() {
        for lj in ev.iter().skip(i) {
            min_sum = min_sum.min((li + lj).norm());
        }
    }
    if min_sum <= SINGULARITY_TOLERANCE * a.norm().max(f64::MIN_POSITIVE) {
        return Err(LyapunovError::Singular { min_sum });
    }
    Ok(())
}
