//! Polynomials in the delay operator `q⁻¹` with a fixed maximum degree, and the Diophantine
//! (Bezout) equation `A S + B R = P` solved through the Sylvester matrix.
//!
//! Why fixed-size: a redesign runs inside the loop whenever the estimate has moved, so it must not
//! allocate; a [`Poly`] is a `Copy` array of [`POLY_MAX_DEGREE`]` + 1` coefficients and the
//! Sylvester matrix a stack `SMatrix` of twice that size (padded with the identity), so
//! [`solve_diophantine`] and everything built on it allocate nothing. Only [`Poly::roots`]
//! (an analysis helper, through the companion matrix's eigenvalues) allocates.
//!
//! Convention: `P(q⁻¹) = p0 + p1 q⁻¹ + … + pn q⁻ⁿ` is stored as `[p0, p1, …, pn]`; its *roots*
//! (the poles it stands for) are those of `p0 zⁿ + p1 zⁿ⁻¹ + … + pn` in `z`.
use nalgebra::{Complex, DMatrix, SMatrix, SVector};

/// Highest degree a [`Poly`] can hold.
pub const POLY_MAX_DEGREE: usize = 16;
/// Coefficients a [`Poly`] can hold.
pub const POLY_CAPACITY: usize = POLY_MAX_DEGREE + 1;
/// Size of the (padded) Sylvester matrix: `deg A + deg B ≤ 2 · POLY_MAX_DEGREE`.
const SYLVESTER: usize = 2 * POLY_MAX_DEGREE;
/// [`solve_diophantine`] refuses a Sylvester matrix whose 1-norm condition number exceeds this:
/// `A` and `B` then have a (near) common factor and `R`, `S` would be huge and meaningless.
pub const SYLVESTER_MAX_CONDITION: f64 = 1e10;

/// Why a polynomial operation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PolyError {
    /// The result would exceed [`POLY_MAX_DEGREE`].
    #[error("degree {degree} exceeds the maximum {POLY_MAX_DEGREE}")]
    DegreeOverflow {
        /// The degree the operation called for.
        degree: usize,
    },
    /// The roots given to [`Poly::from_roots`] are not closed under conjugation, so the
    /// polynomial would have complex coefficients.
    #[error("the roots are not closed under complex conjugation")]
    NotConjugateClosed,
    /// The constant coefficient `p0` is zero (or non-finite): the roots in `z` are not defined
    /// by this degree.
    #[error("the leading coefficient p0 is zero or non-finite")]
    ZeroLeading,
}

/// Why [`solve_diophantine`] failed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DiophantineError {
    /// The Sylvester matrix of `A` and `B` is singular or ill-conditioned: `A` and `B` have a
    /// (near) common factor, which no `R`, `S` can move.
    #[error("the Sylvester matrix is singular or ill-conditioned (condition {condition:e}): A and B have a common factor")]
    Singular {
        /// 1-norm condition estimate (infinite when the LU factorisation broke down).
        condition: f64,
    },
    /// `deg P` exceeds `deg A + deg B − 1`, the most the minimal-degree solution can place.
    #[error("deg P = {p_degree} exceeds deg A + deg B - 1 = {max}")]
    PTooHigh {
        /// `deg P`.
        p_degree: usize,
        /// `deg A + deg B − 1`.
        max: usize,
    },
    /// `deg A + deg B = 0`: nothing to solve for.
    #[error("A and B are both constant")]
    Empty,
    /// A coefficient of `A`, `B` or `P` is non-finite.
    #[error("a coefficient is non-finite")]
    NonFinite,
}

/// A real polynomial in `q⁻¹` of formal degree at most [`POLY_MAX_DEGREE`] (`Copy`, no heap).
///
/// The formal degree is the length it was built with minus one (a zero highest coefficient is
/// kept: `B = 0 + b1 q⁻¹` has degree 1 even when `b1 = 0`), because the Diophantine degrees follow
/// the model structure, not the values of one estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Poly {
    c: [f64; POLY_CAPACITY],
    len: usize,
}

impl Default for Poly {
    fn default() -> Self {
        Poly::one()
    }
}

impl Poly {
    /// The polynomial with these coefficients `[p0, p1, …]` (an empty slice is the zero
    /// polynomial of degree 0).
    pub fn new(coefficients: &[f64]) -> Result<Self, PolyError> {
        if coefficients.len() > POLY_CAPACITY {
            return Err(PolyError::DegreeOverflow {
                degree: coefficients.len() - 1,
            });
        }
        let mut c = [0.0; POLY_CAPACITY];
        c[..coefficients.len()].copy_from_slice(coefficients);
        Ok(Poly {
            c,
            len: coefficients.len().max(1),
        })
    }

    /// Zero with `len` coefficients (at least one); `len ≤ POLY_CAPACITY` is the caller's.
    fn zeros(len: usize) -> Self {
        Poly {
            c: [0.0; POLY_CAPACITY],
            len: len.clamp(1, POLY_CAPACITY),
        }
    }

    /// `1`.
    #[must_use]
    pub fn one() -> Self {
        let mut c = [0.0; POLY_CAPACITY];
        c[0] = 1.0;
        Poly { c, len: 1 }
    }

    /// `1 − q⁻¹`, the integrator (difference operator `Δ`).
    #[must_use]
    pub fn delta() -> Self {
        let mut c = [0.0; POLY_CAPACITY];
        c[0] = 1.0;
        c[1] = -1.0;
        Poly { c, len: 2 }
    }

    /// The coefficients `[p0 … pn]`.
    #[must_use]
    pub fn coefficients(&self) -> &[f64] {
        &self.c[..self.len]
    }

    /// Formal degree `n`.
    #[must_use]
    pub fn degree(&self) -> usize {
        self.len - 1
    }

    /// Coefficient of `q⁻ⁱ` (zero beyond the degree).
    #[must_use]
    pub fn coefficient(&self, i: usize) -> f64 {
        if i < self.len {
            self.c[i]
        } else {
            0.0
        }
    }

    /// Every coefficient is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.coefficients().iter().all(|x| x.is_finite())
    }

    /// `self · other`.
    pub fn mul(&self, other: &Poly) -> Result<Poly, PolyError> {
        let degree = self.degree() + other.degree();
        if degree > POLY_MAX_DEGREE {
            return Err(PolyError::DegreeOverflow { degree });
        }
        let mut c = [0.0; POLY_CAPACITY];
        for (i, &x) in self.coefficients().iter().enumerate() {
            for (j, &y) in other.coefficients().iter().enumerate() {
                c[i + j] += x * y;
            }
        }
        Ok(Poly { c, len: degree + 1 })
    }

    /// `self + other` (degree the larger of the two).
    #[must_use]
    pub fn add(&self, other: &Poly) -> Poly {
        let len = self.len.max(other.len);
        let mut c = [0.0; POLY_CAPACITY];
        for (i, ci) in c.iter_mut().enumerate().take(len) {
            *ci = self.coefficient(i) + other.coefficient(i);
        }
        Poly { c, len }
    }

    /// `k · self`.
    #[must_use]
    pub fn scale(&self, k: f64) -> Poly {
        let mut p = *self;
        p.c.iter_mut().for_each(|x| *x *= k);
        p
    }

    /// `q⁻ᵈ · self`.
    pub fn delay(&self, d: usize) -> Result<Poly, PolyError> {
        let degree = self.degree() + d;
        if degree > POLY_MAX_DEGREE {
            return Err(PolyError::DegreeOverflow { degree });
        }
        let mut c = [0.0; POLY_CAPACITY];
        c[d..d + self.len].copy_from_slice(self.coefficients());
        Ok(Poly { c, len: degree + 1 })
    }

    /// `P(x) = Σ pᵢ xⁱ` at `q⁻¹ = x` (Horner); `P(1)` is the static gain factor.
    #[must_use]
    pub fn eval(&self, x: f64) -> f64 {
        self.coefficients()
            .iter()
            .rev()
            .fold(0.0, |acc, &p| acc * x + p)
    }

    /// `P(z⁻¹) = Σ pᵢ z⁻ⁱ` at a complex `z` (zero at the roots of `P`).
    #[must_use]
    pub fn eval_z(&self, z: Complex<f64>) -> Complex<f64> {
        let w = z.inv();
        self.coefficients()
            .iter()
            .rev()
            .fold(Complex::new(0.0, 0.0), |acc, &p| acc * w + p)
    }

    /// `∏ (1 − zᵢ q⁻¹)`: the monic polynomial with these roots; complex roots must come with
    /// their conjugates (checked to `1e-9` relative on the resulting coefficients).
    pub fn from_roots(roots: &[Complex<f64>]) -> Result<Poly, PolyError> {
        if roots.len() > POLY_MAX_DEGREE {
            return Err(PolyError::DegreeOverflow {
                degree: roots.len(),
            });
        }
        let mut c = [Complex::new(0.0, 0.0); POLY_CAPACITY];
        c[0] = Complex::new(1.0, 0.0);
        for (k, z) in roots.iter().enumerate() {
            // Multiply the degree-k polynomial by (1 − z q⁻¹), from the top down.
            for i in (1..=k + 1).rev() {
                let prev = c[i - 1];
                c[i] -= z * prev;
            }
        }
        let scale = c.iter().map(|x| x.norm()).fold(1.0, f64::max);
        if c.iter()
            .any(|x| x.im.abs() > 1e-9 * scale || !x.re.is_finite())
        {
            return Err(PolyError::NotConjugateClosed);
        }
        let mut out = [0.0; POLY_CAPACITY];
        for (o, x) in out.iter_mut().zip(c.iter()) {
            *o = x.re;
        }
        Ok(Poly {
            c: out,
            len: roots.len() + 1,
        })
    }

    /// The roots in `z` (eigenvalues of the companion matrix of `p0 zⁿ + … + pn`), in no
    /// particular order. Allocates: an analysis helper, not for the per-sample path.
    pub fn roots(&self) -> Result<Vec<Complex<f64>>, PolyError> {
        let p0 = self.c[0];
        if p0 == 0.0 || !self.is_finite() {
            return Err(PolyError::ZeroLeading);
        }
        let n = self.degree();
        if n == 0 {
            return Ok(Vec::new());
        }
        let mut m = DMatrix::<f64>::zeros(n, n);
        for j in 0..n {
            m[(0, j)] = -self.c[j + 1] / p0;
        }
        for i in 1..n {
            m[(i, i - 1)] = 1.0;
        }
        Ok(m.complex_eigenvalues().iter().copied().collect())
    }

    /// All roots strictly inside the unit circle (Schur–Cohn / Jury step-down recursion,
    /// no allocation); `false` when `p0 = 0` or a coefficient is non-finite.
    #[must_use]
    pub fn is_stable(&self) -> bool {
        if self.c[0] == 0.0 || !self.is_finite() {
            return false;
        }
        let mut a = self.c;
        let mut n = self.degree();
        while n > 0 {
            let k = a[n] / a[0];
            if k.is_nan() || k.abs() >= 1.0 {
                return false;
            }
            let mut b = [0.0; POLY_CAPACITY];
            for i in 0..n {
                b[i] = a[i] - k * a[n - i];
            }
            a = b;
            n -= 1;
        }
        true
    }
}

/// The minimal-degree solution `(S, R)` of `A S + B R = P`.
///
/// Degrees (Landau): with `n_A = deg A`, `n_B = deg B` (formal degrees; for a plant with delay
/// `d`, `B` here is `q⁻ᵈ B(q⁻¹)`, so `n_B = deg B + d`), the unknowns are
/// `S = s0 + … + s_{n_B−1} q^{−(n_B−1)}` and `R = r0 + … + r_{n_A−1} q^{−(n_A−1)}`; the
/// `n_A + n_B` coefficients of `q⁰ … q^{−(n_A+n_B−1)}` give the square Sylvester system
/// `M x = p`, `x = [s0 …, r0 …]`, solved by LU with partial pivoting. It has a unique solution
/// for every `P` with `deg P ≤ n_A + n_B − 1` exactly when `A` and `B` are coprime. Fixed parts
/// (an integrator `H_S = 1 − q⁻¹` in `S`) are handled by the caller: solve with `A H_S` and
/// multiply `S'` by `H_S` afterwards. With `a0 = 1`, `b0 = 0` and `p0 = 1`, `s0 = 1`.
///
/// Errors: [`DiophantineError::Singular`] when the 1-norm condition number of `M` exceeds
/// [`SYLVESTER_MAX_CONDITION`] (a common factor), [`DiophantineError::PTooHigh`] when `P` has
/// more poles than the structure can place. No allocation.
pub fn solve_diophantine(a: &Poly, b: &Poly, p: &Poly) -> Result<(Poly, Poly), DiophantineError> {
    if !(a.is_finite() && b.is_finite() && p.is_finite()) {
        return Err(DiophantineError::NonFinite);
    }
    let (na, nb) = (a.degree(), b.degree());
    let n = na + nb;
    if n == 0 {
        return Err(DiophantineError::Empty);
    }
    // Trailing (highest-power) zero coefficients of P do not count towards its degree.
    let p_degree = p
        .coefficients()
        .iter()
        .rposition(|&x| x != 0.0)
        .unwrap_or(0);
    if p_degree > n - 1 {
        return Err(DiophantineError::PTooHigh {
            p_degree,
            max: n - 1,
        });
    }
    let mut m = SMatrix::<f64, SYLVESTER, SYLVESTER>::identity();
    let mut rhs = SVector::<f64, SYLVESTER>::zeros();
    for row in 0..n {
        for j in 0..nb {
            m[(row, j)] = if row >= j {
                a.coefficient(row - j)
            } else {
                0.0
            };
        }
        for j in 0..na {
            m[(row, nb + j)] = if row >= j {
                b.coefficient(row - j)
            } else {
                0.0
            };
        }
        rhs[row] = p.coefficient(row);
    }
    let norm1 = |x: &SMatrix<f64, SYLVESTER, SYLVESTER>| {
        (0..n)
            .map(|j| (0..n).map(|i| x[(i, j)].abs()).sum::<f64>())
            .fold(0.0, f64::max)
    };
    let lu = m.lu();
    let singular = DiophantineError::Singular {
        condition: f64::INFINITY,
    };
    let inv = lu.try_inverse().ok_or(singular)?;
    let condition = norm1(&m) * norm1(&inv);
    if condition.is_nan() || condition > SYLVESTER_MAX_CONDITION {
        return Err(DiophantineError::Singular { condition });
    }
    let x = inv * rhs;
    if !x.iter().all(|v| v.is_finite()) {
        return Err(singular);
    }
    let mut s = Poly::zeros(nb);
    s.c[..nb].copy_from_slice(&x.as_slice()[..nb]);
    let mut r = Poly::zeros(na);
    r.c[..na].copy_from_slice(&x.as_slice()[nb..n]);
    Ok((s, r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn multiplication_evaluation_and_roots_agree() {
        let p = Poly::from_roots(&[Complex::new(0.5, 0.0), Complex::new(-0.25, 0.0)]).unwrap();
        assert_eq!(p.coefficients(), &[1.0, -0.25, -0.125]);
        let q = Poly::new(&[1.0, -0.5])
            .unwrap()
            .mul(&Poly::new(&[1.0, 0.25]).unwrap());
        assert_eq!(q.unwrap(), p);
        assert!(p.eval_z(Complex::new(0.5, 0.0)).norm() < 1e-15);
        assert!((p.eval(1.0) - 0.625).abs() < 1e-15);
        assert!(p.is_stable());
        assert!(!Poly::new(&[1.0, -1.1]).unwrap().is_stable());
        assert!(!Poly::delta().is_stable());
        let pair = [Complex::new(0.3, 0.4), Complex::new(0.3, -0.4)];
        let p2 = Poly::from_roots(&pair).unwrap();
        assert!(
            (p2.coefficient(1) + 0.6).abs() < 1e-15 && (p2.coefficient(2) - 0.25).abs() < 1e-15
        );
        assert_eq!(
            Poly::from_roots(&pair[..1]),
            Err(PolyError::NotConjugateClosed)
        );
        let mut roots = p2.roots().unwrap();
        roots.sort_by(|a, b| a.im.total_cmp(&b.im));
        assert!((roots[0] - pair[1]).norm() < 1e-12 && (roots[1] - pair[0]).norm() < 1e-12);
        assert!(matches!(
            Poly::new(&[1.0; 10])
                .unwrap()
                .mul(&Poly::new(&[1.0; 10]).unwrap()),
            Err(PolyError::DegreeOverflow { degree: 18 })
        ));
    }
}
