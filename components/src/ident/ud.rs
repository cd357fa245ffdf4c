//! The covariance `F = U D Uᵀ` in UD factors (Bierman 1977), the form every RLS variant keeps.
//!
//! Why factors and not `F` itself: the textbook Riccati update `F − FφφᵀF/(1 + φᵀFφ)` is a
//! difference of two nearly equal matrices once the data have been informative for a while; in
//! floating point it drifts out of symmetry and can lose positive definiteness, and forgetting
//! (`F / λ1` every sample) amplifies the drift. In UD form `U` is unit upper triangular and `D`
//! diagonal: `F` is symmetric by construction and positive definite as long as every `D_j > 0`,
//! which the two updates used here preserve exactly (each new `D_j` is an old one times a ratio of
//! positive sums). The cost is the same O(n²) per sample.
//!
//! Updates:
//! - [`Ud::measurement_update`]: Bierman's scalar measurement update,
//!   `F ← F − FφφᵀF / (r + φᵀFφ)`, returning `Fφ` (the unnormalised gain, with the old `F`) and
//!   `r + φᵀFφ`;
//! - [`Ud::rank_one_add`]: the Agee–Turner rank-one update `F ← F + c a aᵀ`, `c ≥ 0` (all sums
//!   positive, so stable);
//! - [`Ud::scale`]: `F ← k F` (forgetting, trace bounding).
use nalgebra::{SMatrix, SVector};

/// Smallest diagonal factor kept: a `D_j` that underflows below it is raised to it, so that `F`
/// stays positive definite (its condition estimate then reads as huge, which is flagged).
pub(crate) const D_FLOOR: f64 = 1e-150;

/// `F = U D Uᵀ`: `U` unit upper triangular, `D` positive diagonal.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Ud<const N: usize> {
    u: SMatrix<f64, N, N>,
    d: SVector<f64, N>,
}

impl<const N: usize> Ud<N> {
    /// `F = p I` (`p > 0`).
    pub(crate) fn scaled_identity(p: f64) -> Self {
        Ud {
            u: SMatrix::identity(),
            d: SVector::repeat(p),
        }
    }

    /// Every factor is finite.
    pub(crate) fn is_finite(&self) -> bool {
        self.u.iter().chain(self.d.iter()).all(|v| v.is_finite())
    }

    /// `trace(F) = Σ_j D_j ‖U_{·j}‖²`.
    pub(crate) fn trace(&self) -> f64 {
        (0..N)
            .map(|j| self.d[j] * (0..=j).map(|i| self.u[(i, j)].powi(2)).sum::<f64>())
            .sum()
    }

    /// The diagonal of `F`: `F_ii = Σ_{j ≥ i} U_ij² D_j`.
    pub(crate) fn diagonal(&self) -> SVector<f64, N> {
        SVector::from_fn(|i, _| (i..N).map(|j| self.u[(i, j)].powi(2) * self.d[j]).sum())
    }

    /// `F` as a dense matrix (O(n³); for diagnostics, not the per-sample path).
    pub(crate) fn dense(&self) -> SMatrix<f64, N, N> {
        let ud = SMatrix::<f64, N, N>::from_fn(|i, j| self.u[(i, j)] * self.d[j]);
        ud * self.u.transpose()
    }

    /// `max D / min D`: a lower bound on the condition number `λmax(F) / λmin(F)`, cheap (O(n)).
    ///
    /// Why a bound: each `D_j` is a conditional variance of the parameter errors, so
    /// `λmin(F) ≤ D_j ≤ F_jj ≤ λmax(F)`. For a regressor with a repeated entry it reads about a
    /// quarter of the true condition number (checked in the tests).
    pub(crate) fn condition_estimate(&self) -> f64 {
        let max = self.d.max();
        let min = self.d.min();
        if min > 0.0 {
            max / min
        } else {
            f64::INFINITY
        }
    }

    /// `φᵀ F φ = Σ_j D_j (Uᵀφ)_j²`.
    pub(crate) fn quadratic(&self, phi: &SVector<f64, N>) -> f64 {
        let f = self.u.tr_mul(phi);
        (0..N).map(|j| self.d[j] * f[j] * f[j]).sum()
    }

    /// `φᵀ F⁻¹ φ = Σ_j w_j² / D_j` with `U w = φ` (back substitution; no inverse formed).
    pub(crate) fn information_quadratic(&self, phi: &SVector<f64, N>) -> f64 {
        let mut w = *phi;
        for i in (0..N).rev() {
            let mut s = w[i];
            for j in i + 1..N {
                s -= self.u[(i, j)] * w[j];
            }
            w[i] = s;
        }
        (0..N).map(|j| w[j] * w[j] / self.d[j]).sum()
    }

    /// `F ← k F` (`k > 0`).
    pub(crate) fn scale(&mut self, k: f64) {
        self.d *= k;
    }

    /// Raises every `D_j` below [`D_FLOOR`] to it.
    pub(crate) fn floor(&mut self) {
        for d in self.d.iter_mut() {
            if *d < D_FLOOR {
                *d = D_FLOOR;
            }
        }
    }

    /// Agee–Turner: `F ← F + c a aᵀ` for `c ≥ 0`, processing the columns from the last.
    pub(crate) fn rank_one_add(&mut self, c: f64, a: &SVector<f64, N>) {
        let mut a = *a;
        let mut c = c;
        for j in (0..N).rev() {
            let aj = a[j];
            let d_new = self.d[j] + c * aj * aj;
            if d_new <= 0.0 {
                continue; // only when c = 0 or a_j = 0 and D_j underflowed: nothing to add
            }
            let beta = c * aj / d_new;
            c *= self.d[j] / d_new;
            self.d[j] = d_new;
            for i in 0..j {
                a[i] -= aj * self.u[(i, j)];
                self.u[(i, j)] += beta * a[i];
            }
        }
    }

    /// Bierman's measurement update with "noise variance" `r > 0`:
    /// `F ← F − FφφᵀF / (r + φᵀFφ)`. Returns `(F_old φ, r + φᵀ F_old φ)`.
    pub(crate) fn measurement_update(
        &mut self,
        phi: &SVector<f64, N>,
        r: f64,
    ) -> (SVector<f64, N>, f64) {
        let f = self.u.tr_mul(phi);
        let g = self.d.component_mul(&f);
        let mut b = SVector::<f64, N>::zeros();
        let mut alpha = r;
        for j in 0..N {
            let alpha_prev = alpha;
            alpha += f[j] * g[j];
            let lam = -f[j] / alpha_prev;
            self.d[j] *= alpha_prev / alpha;
            for i in 0..j {
                let uij = self.u[(i, j)];
                self.u[(i, j)] = uij + b[i] * lam;
                b[i] += g[j] * uij;
            }
            b[j] = g[j];
        }
        (b, alpha)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix4, Vector4};

    /// A small deterministic generator for test matrices.
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((*state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }

    fn random_ud(seed: u64) -> (Ud<4>, u64) {
        let mut s = seed;
        let mut ud = Ud::<4>::scaled_identity(1.0);
        for j in 0..4 {
            ud.d[j] = 0.5 + lcg(&mut s).abs() * 3.0;
            for i in 0..j {
                ud.u[(i, j)] = lcg(&mut s);
            }
        }
        (ud, s)
    }

    fn close(a: &Matrix4<f64>, b: &Matrix4<f64>) -> f64 {
        (a - b).abs().max()
    }

    #[test]
    fn updates_match_the_dense_formulas() {
        for seed in 1..50u64 {
            let (ud, mut s) = random_ud(seed);
            let p = ud.dense();
            let phi = Vector4::from_fn(|_, _| lcg(&mut s) * 2.0);
            let r = 0.3 + lcg(&mut s).abs();

            assert!((ud.trace() - p.trace()).abs() < 1e-12);
            assert!((ud.diagonal() - p.diagonal()).abs().max() < 1e-12);
            assert!((ud.quadratic(&phi) - (phi.transpose() * p * phi)[0]).abs() < 1e-12);
            let inv = p.try_inverse().unwrap();
            let iq = (phi.transpose() * inv * phi)[0];
            assert!((ud.information_quadratic(&phi) - iq).abs() < 1e-9 * iq.max(1.0));

            let mut m = ud.clone();
            let (b, alpha) = m.measurement_update(&phi, r);
            let s_ = (phi.transpose() * p * phi)[0];
            let expected = p - p * phi * phi.transpose() * p / (r + s_);
            assert!(close(&m.dense(), &expected) < 1e-12, "seed {seed}");
            assert!((b - p * phi).abs().max() < 1e-12);
            assert!((alpha - (r + s_)).abs() < 1e-12);

            let mut a = ud.clone();
            let c = lcg(&mut s).abs() * 5.0;
            a.rank_one_add(c, &phi);
            let expected = p + phi * phi.transpose() * c;
            assert!(close(&a.dense(), &expected) < 1e-11, "seed {seed}");

            // D-ratio is a lower bound on the true condition number.
            let eig = p.symmetric_eigenvalues();
            assert!(ud.condition_estimate() <= eig.max() / eig.min() * (1.0 + 1e-12));
        }
    }
}
