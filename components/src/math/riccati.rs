//! The continuous algebraic Riccati equation (CARE) and the LQR gain, by Newton–Kleinman.
//!
//! The equation: `Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0`, with the stabilising solution `P ≥ 0` and
//! the LQR gain `K = R⁻¹ Bᵀ P` (`u = −K x` minimises `∫ xᵀQx + uᵀRu dt`; `A − B K` Hurwitz).
//!
//! Method (Kleinman, "On an iterative technique for Riccati equation computations", IEEE TAC
//! 13(1), 1968): from a gain `K_0` with `A − B K_0` Hurwitz, repeat
//! 1. solve the Lyapunov equation `(A − B K_k)ᵀ P_k + P_k (A − B K_k) + Q + K_kᵀ R K_k = 0`;
//! 2. `K_{k+1} = R⁻¹ Bᵀ P_k`.
//!
//! Every iterate stabilises, `P_k` decreases monotonically to the stabilising solution, and the
//! convergence is quadratic near it (it is Newton's method on the Riccati map), provided `(A, B)`
//! is stabilisable, `(Q, A)` detectable, `Q ≥ 0`, `R > 0`. The iteration stops when
//! `‖P_k − P_{k−1}‖_F ≤ tol · max(1, ‖P_k‖_F)` (default tol 1e-10 — after a Newton step of that
//! size the remaining error is at round-off) or fails after the iteration cap (default 100).
//! The absolute residual then sits at round-off relative to the size of the terms (measured:
//! 3.7e-10 for a dense unstable 20-state case with `‖P‖_F ≈ 4.8·10³`, 8e-15 relative).
//!
//! Initial gain, in order: the one given ([`CareSolver::initial_gain`], checked); `K_0 = 0` when
//! `A` is Hurwitz; otherwise Bass's method (Armstrong, "An extension of Bass' algorithm for
//! stabilizing linear continuous constant systems", IEEE TAC 20(1), 1975): with
//! `β = 1 + ρ(A)` (ρ the spectral radius) every eigenvalue of `A + βI` has a positive real part;
//! solve `(A + βI) Z + Z (A + βI)ᵀ = 2 B Bᵀ`, so `Z = 2∫₀^∞ e^{−(A+βI)t} B Bᵀ e^{−(A+βI)ᵀt} dt`,
//! positive definite iff `(A, B)` is controllable; `K_0 = Bᵀ Z⁻¹` gives
//! `(A − B K_0) Z + Z (A − B K_0)ᵀ = −2β Z`, so every eigenvalue of `A − B K_0` has real part `−β`.
//!
//! Limits: `n ≤` [`LYAPUNOV_MAX_DIM`] (each iteration is one Kronecker-form Lyapunov solve,
//! `O(n⁶)`); Bass's method needs `(A, B)` controllable, so a system that is only stabilisable
//! with an unstable `A` needs a user-given `K_0`; Newton from a far `K_0` takes a few linear-rate
//! iterations before the quadratic phase (10–20 for the strongly unstable cases tested). A
//! Hamiltonian (Schur / sign-function) method was rejected: it needs an ordered real Schur form,
//! which nalgebra lacks.
use super::{
    all_finite, asymmetry, is_symmetric, solve_lyapunov, solve_lyapunov_p, spectral_abscissa,
    spectral_radius, symmetrise, RiccatiError, LYAPUNOV_MAX_DIM,
};
use nalgebra::{Cholesky, DMatrix, SymmetricEigen};

/// The stabilising solution of a CARE and what it took.
#[derive(Debug, Clone, PartialEq)]
pub struct CareSolution {
    /// `P = Pᵀ ≥ 0`, the stabilising solution.
    pub p: DMatrix<f64>,
    /// The LQR gain `K = R⁻¹ Bᵀ P` (`m × n`; the control is `u = −K x`).
    pub k: DMatrix<f64>,
    /// Newton–Kleinman iterations done.
    pub iterations: usize,
    /// `‖Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q‖_F` at the solution.
    pub residual: f64,
}

/// A Newton–Kleinman CARE solver with its settings (builder; [`CareSolver::solve`] runs it).
///
/// ```
/// use aeroloop_components::math::CareSolver;
/// use nalgebra::DMatrix;
/// // Scalar ẋ = x + u (unstable), q = r = 1: p = 1 + √2.
/// let one = DMatrix::from_element(1, 1, 1.0);
/// let s = CareSolver::new().tolerance(1e-12).solve(&one, &one, &one, &one)?;
/// assert!((s.p[(0, 0)] - (1.0 + 2f64.sqrt())).abs() < 1e-12);
/// # Ok::<(), aeroloop_components::math::RiccatiError>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct CareSolver {
    tolerance: f64,
    max_iterations: usize,
    initial_gain: Option<DMatrix<f64>>,
}

impl Default for CareSolver {
    fn default() -> Self {
        Self::new()
    }
}

impl CareSolver {
    /// Default settings: tolerance 1e-10 on the relative change of `P`, at most 100 iterations,
    /// initial gain chosen automatically (0 for a Hurwitz `A`, else Bass's method).
    #[must_use]
    pub fn new() -> Self {
        CareSolver {
            tolerance: 1e-10,
            max_iterations: 100,
            initial_gain: None,
        }
    }

    /// Stop when `‖P_k − P_{k−1}‖_F ≤ tolerance · max(1, ‖P_k‖_F)`. Non-positive or NaN
    /// values fall back to the default, 1e-10.
    #[must_use]
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = if tolerance > 0.0 { tolerance } else { 1e-10 };
        self
    }

    /// Give up after this many iterations (at least 1).
    #[must_use]
    pub fn max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations.max(1);
        self
    }

    /// Start from this gain (`m × n`, `A − B K_0` must be Hurwitz); needed when `A` is unstable
    /// and `(A, B)` stabilisable but not controllable.
    #[must_use]
    pub fn initial_gain(mut self, k0: DMatrix<f64>) -> Self {
        self.initial_gain = Some(k0);
        self
    }

    /// Solves `Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q = 0` (`A: n×n`, `B: n×m`, `Q: n×n` symmetric ≥ 0,
    /// `R: m×m` symmetric > 0) for the stabilising `P` and the gain `K = R⁻¹ Bᵀ P`.
    ///
    /// # Errors
    /// [`RiccatiError`]: bad shapes, non-finite or asymmetric inputs, `R` not positive definite,
    /// `Q` indefinite, a bad initial gain, not stabilisable / not detectable, no convergence, or
    /// an inner Lyapunov failure.
    pub fn solve(
        &self,
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
    ) -> Result<CareSolution, RiccatiError> {
        let (n, m) = check_inputs(a, b, q, r)?;
        let q = symmetrise(q);
        let r = symmetrise(r);
        let r_chol = Cholesky::new(r.clone()).ok_or(RiccatiError::RNotPositiveDefinite)?;
        // R⁻¹ Bᵀ, m × n.
        let r_inv_bt = r_chol.solve(&b.transpose());

        let mut k = match &self.initial_gain {
            Some(k0) => {
                if k0.shape() != (m, n) {
                    return Err(RiccatiError::DimensionMismatch {
                        name: "initial gain",
                        expected_rows: m,
                        expected_cols: n,
                        rows: k0.nrows(),
                        cols: k0.ncols(),
                    });
                }
                if !all_finite(k0) {
                    return Err(RiccatiError::NonFiniteInput {
                        name: "initial gain",
                    });
                }
                let max_real_part = spectral_abscissa(&(a - b * k0));
                if max_real_part >= 0.0 || max_real_part.is_nan() {
                    return Err(RiccatiError::InitialGainNotStabilising { max_real_part });
                }
                k0.clone()
            }
            None if spectral_abscissa(a) < 0.0 => DMatrix::zeros(m, n),
            None => bass_gain(a, b)?,
        };

        let mut p_prev: Option<DMatrix<f64>> = None;
        let mut change = f64::INFINITY;
        for iteration in 1..=self.max_iterations {
            // Kleinman 1968, step 1: (A − B K)ᵀ P + P (A − B K) + Q + Kᵀ R K = 0.
            let a_cl = a - b * &k;
            let q_k = symmetrise(&(&q + k.transpose() * &r * &k));
            let p = solve_lyapunov_p(&a_cl, &q_k).map_err(RiccatiError::Lyapunov)?;
            // Step 2: K = R⁻¹ Bᵀ P.
            k = &r_inv_bt * &p;
            if let Some(prev) = &p_prev {
                change = (&p - prev).norm() / p.norm().max(1.0);
                if change <= self.tolerance {
                    return finish(a, b, &q, &r_inv_bt, p, k, iteration);
                }
            }
            p_prev = Some(p);
        }
        Err(RiccatiError::NoConvergence {
            iterations: self.max_iterations,
            change,
        })
    }
}

/// [`CareSolver::new`]`().solve(a, b, q, r)`: the stabilising CARE solution with default settings.
///
/// # Errors
/// As [`CareSolver::solve`].
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<CareSolution, RiccatiError> {
    CareSolver::new().solve(a, b, q, r)
}

/// The LQR gain `K = R⁻¹ Bᵀ P` (`m × n`, control `u = −K x`) minimising `∫ xᵀQx + uᵀRu dt`
/// for `ẋ = A x + B u`, with default solver settings.
///
/// # Errors
/// As [`CareSolver::solve`].
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    solve_care(a, b, q, r).map(|s| s.k)
}

/// `‖Aᵀ P + P A − P B R⁻¹ Bᵀ P + Q‖_F`, or `None` when `R` is not positive definite. Shapes
/// must agree (a checking helper; it panics like nalgebra's products on mismatched shapes).
#[must_use]
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<f64> {
    let r_inv_bt = Cholesky::new(r.clone())?.solve(&b.transpose());
    Some(residual(a, b, q, &r_inv_bt, p))
}

fn residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r_inv_bt: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    (a.transpose() * p + p * a - p * b * r_inv_bt * p + q).norm()
}

/// Checks the converged solution and packs it.
fn finish(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r_inv_bt: &DMatrix<f64>,
    p: DMatrix<f64>,
    k: DMatrix<f64>,
    iterations: usize,
) -> Result<CareSolution, RiccatiError> {
    if !all_finite(&p) || !all_finite(&k) {
        return Err(RiccatiError::NonFiniteResult);
    }
    let max_real_part = spectral_abscissa(&(a - b * &k));
    if max_real_part.is_nan() || max_real_part >= 0.0 {
        return Err(RiccatiError::NotDetectable { max_real_part });
    }
    let residual = residual(a, b, q, r_inv_bt, &p);
    Ok(CareSolution {
        p,
        k,
        iterations,
        residual,
    })
}

/// Bass's stabilising gain `K_0 = Bᵀ Z⁻¹`, `(A + βI) Z + Z (A + βI)ᵀ = 2 B Bᵀ`,
/// `β = 1 + ρ(A)` (Armstrong 1975; see the module docs).
fn bass_gain(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>, RiccatiError> {
    let n = a.nrows();
    let rho = spectral_radius(a).unwrap_or_else(|| a.norm());
    let beta = 1.0 + rho;
    let shifted = a + DMatrix::<f64>::identity(n, n) * beta;
    let bbt = b * b.transpose();
    // solve_lyapunov solves S Z + Z Sᵀ + Q = 0: Q = −2 B Bᵀ.
    let z = solve_lyapunov(&shifted, &(bbt * -2.0)).map_err(RiccatiError::Lyapunov)?;
    // Z must be positive definite (controllability Gramian of (−(A+βI), B)); a numerically
    // singular one means (A, B) is not controllable.
    let ev = SymmetricEigen::try_new(z.clone(), f64::EPSILON, 10_000)
        .ok_or(RiccatiError::NotStabilisable)?
        .eigenvalues;
    let (lo, hi) = ev.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &l| {
        (lo.min(l), hi.max(l))
    });
    if lo.is_nan() || lo <= 1e-12 * hi {
        return Err(RiccatiError::NotStabilisable);
    }
    let z_chol = Cholesky::new(z).ok_or(RiccatiError::NotStabilisable)?;
    // K_0 = Bᵀ Z⁻¹ = (Z⁻¹ B)ᵀ (Z symmetric).
    let k0 = z_chol.solve(b).transpose();
    if spectral_abscissa(&(a - b * &k0)) >= 0.0 {
        return Err(RiccatiError::NotStabilisable);
    }
    Ok(k0)
}

/// Shapes, size, finiteness, symmetry of `Q` and `R`, `Q ≥ 0`; returns `(n, m)`.
fn check_inputs(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(usize, usize), RiccatiError> {
    let n = a.nrows();
    let m = b.ncols();
    if n == 0 || m == 0 {
        return Err(RiccatiError::Empty);
    }
    let shape = |name, mat: &DMatrix<f64>, rows, cols| {
        if mat.shape() == (rows, cols) {
            Ok(())
        } else {
            Err(RiccatiError::DimensionMismatch {
                name,
                expected_rows: rows,
                expected_cols: cols,
                rows: mat.nrows(),
                cols: mat.ncols(),
            })
        }
    };
    shape("A", a, n, n)?;
    shape("B", b, n, m)?;
    shape("Q", q, n, n)?;
    shape("R", r, m, m)?;
    if n > LYAPUNOV_MAX_DIM {
        return Err(RiccatiError::TooLarge {
            n,
            max: LYAPUNOV_MAX_DIM,
        });
    }
    for (name, mat) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        if !all_finite(mat) {
            return Err(RiccatiError::NonFiniteInput { name });
        }
    }
    for (name, mat) in [("Q", q), ("R", r)] {
        if !is_symmetric(mat) {
            return Err(RiccatiError::NotSymmetric {
                name,
                asymmetry: asymmetry(mat),
            });
        }
    }
    // If the symmetric QR iteration fails (it does not for finite input), skip the check.
    let min_eigenvalue = SymmetricEigen::try_new(symmetrise(q), f64::EPSILON, 10_000)
        .map_or(0.0, |e| {
            e.eigenvalues.iter().fold(f64::INFINITY, |lo, &l| lo.min(l))
        });
    if min_eigenvalue < -1e-12 * q.amax() {
        return Err(RiccatiError::QNotPositiveSemidefinite { min_eigenvalue });
    }
    Ok((n, m))
}
