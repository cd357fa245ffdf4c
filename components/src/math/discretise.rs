//! Zero-order-hold discretisation by the augmented matrix exponential.
//!
//! With the input held over each period `T`, `ẋ = A x + B u` is exactly
//! `x_{k+1} = A_d x_k + B_d u_k`, `A_d = e^{AT}`, `B_d = ∫₀ᵀ e^{As} ds B`. Both come from one
//! exponential (Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC
//! 23(3), 1978):
//!
//! ```text
//! exp( [A B; 0 0] T ) = [A_d B_d; 0 I]
//! ```
//!
//! Why the augmented form: it needs no `A⁻¹` (the textbook `B_d = A⁻¹(e^{AT} − I)B` fails for
//! the singular `A` of integrators, which every inner loop has). The exponential is nalgebra's
//! `Matrix::exp` (0.33: Padé approximants with scaling and squaring, after Al-Mohy & Higham,
//! SIAM J. Matrix Anal. Appl. 31(3), 2009), so no Padé code is written here. nalgebra's `exp`
//! unwraps an LU internally; it cannot fail for finite input, which is checked first.
use super::{all_finite, DiscretiseError};
use nalgebra::DMatrix;

/// A zero-order-hold discrete model `x_{k+1} = A_d x_k + B_d u_k`.
#[derive(Debug, Clone, PartialEq)]
pub struct ZohModel {
    /// `A_d = e^{AT}` (`n × n`).
    pub ad: DMatrix<f64>,
    /// `B_d = ∫₀ᵀ e^{As} ds B` (`n × m`).
    pub bd: DMatrix<f64>,
}

/// Discretises `ẋ = A x + B u` with a zero-order hold of period `period` seconds.
///
/// `A` square `n × n`, `B` `n × m` (`m` may be 0), both finite; `period` finite and > 0.
///
/// # Errors
/// [`DiscretiseError`]: empty, non-square or mismatched input, non-finite entries, a bad period,
/// or overflow of the exponential.
pub fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, period: f64) -> Result<ZohModel, DiscretiseError> {
    let (n, cols) = a.shape();
    if n == 0 {
        return Err(DiscretiseError::Empty);
    }
    if n != cols {
        return Err(DiscretiseError::NotSquare { rows: n, cols });
    }
    if b.nrows() != n {
        return Err(DiscretiseError::DimensionMismatch { n, rows: b.nrows() });
    }
    if !all_finite(a) {
        return Err(DiscretiseError::NonFiniteInput { name: "A" });
    }
    if !all_finite(b) {
        return Err(DiscretiseError::NonFiniteInput { name: "B" });
    }
    if !(period.is_finite() && period > 0.0) {
        return Err(DiscretiseError::InvalidPeriod { period });
    }
    let m = b.ncols();
    // Van Loan 1978: exp([A B; 0 0] T) = [A_d B_d; 0 I].
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * period));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * period));
    if !all_finite(&aug) {
        return Err(DiscretiseError::NonFiniteResult);
    }
    let e = aug.exp();
    let ad = e.view((0, 0), (n, n)).into_owned();
    let bd = e.view((0, n), (n, m)).into_owned();
    if !all_finite(&ad) || !all_finite(&bd) {
        return Err(DiscretiseError::NonFiniteResult);
    }
    Ok(ZohModel { ad, bd })
}
