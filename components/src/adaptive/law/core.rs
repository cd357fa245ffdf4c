//! The adaptive law core (call contract on [`AdaptiveLaw`]).
use super::config::{AdaptiveLawConfig, ErrorDynamics, LawConfig};
use crate::adaptive::common::{add_scaled, AdaptiveStatus, Bound, Gain, Safeguard};
use crate::config::InvalidConfig;
use crate::math::{check_len, solve_lyapunov_p, spectral_abscissa, LengthMismatch, LyapunovError};
use nalgebra::{DMatrix, DVector, DVectorView};

/// Why an [`AdaptiveLaw`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AdaptiveLawError {
    /// The config is invalid (every problem, with its key).
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// `A_m` is not square, or `B` does not have its rows, or either is empty or non-finite.
    #[error("error dynamics: A_m must be square and B have as many rows (got A_m {a_rows}×{a_cols}, B {b_rows}×{b_cols}), all finite")]
    Shape {
        /// Rows of `A_m`.
        a_rows: usize,
        /// Columns of `A_m`.
        a_cols: usize,
        /// Rows of `B`.
        b_rows: usize,
        /// Columns of `B`.
        b_cols: usize,
    },
    /// `A_m` is not Hurwitz.
    #[error("error dynamics: A_m must be Hurwitz (largest eigenvalue real part {max_real_part})")]
    NotHurwitz {
        /// The largest real part of the eigenvalues of `A_m`.
        max_real_part: f64,
    },
    /// The Lyapunov equation for `P` could not be solved.
    #[error("Lyapunov equation for P: {0}")]
    Lyapunov(#[source] LyapunovError),
    /// The controller period is not finite and > 0.
    #[error("the period must be finite and > 0 s, got {0}")]
    Period(f64),
    /// The basis is empty.
    #[error("the basis must have at least one function")]
    EmptyBasis,
}

#[derive(Debug, Clone, PartialEq)]
enum Law {
    Mrac,
    Sigma(f64),
    E(f64),
    Ocm(f64),
}

/// One adaptive law of study 000's Table 1 with its safeguards (module docs).
///
/// Call contract:
/// - [`AdaptiveLaw::new`]`(config, error_dynamics, n_basis, period_s)` validates, solves
///   `P A_m + A_mᵀ P = −Q`, computes `P B` and `W = Bᵀ P A_m⁻¹ B`, and preallocates every buffer;
///   `Θ = Θ₀`.
/// - [`AdaptiveLaw::step`]`(t, e, Φ)` for the interval `[t, t + T]`: when active, writes
///   `u_ad = Θ_kᵀ Φ` ([`AdaptiveLaw::u_ad`]) then advances `Θ` by forward Euler with the bound;
///   when inactive or tripped, `u_ad = 0` and `Θ` is unchanged. No allocation. The caller
///   subtracts `u_ad` in its baseline. Successive calls are one period apart.
/// - [`AdaptiveLaw::reset`] returns to `Θ₀` and clears the trip.
#[derive(Debug, Clone, PartialEq)]
pub struct AdaptiveLaw {
    law: Law,
    gamma: Gain,
    bound: Bound,
    safeguard: Safeguard,
    period_s: f64,
    p: DMatrix<f64>,
    pb: DMatrix<f64>,
    w: DMatrix<f64>,
    theta0: DMatrix<f64>,
    theta: DMatrix<f64>,
    // Work buffers, sized in `new`.
    s: DVector<f64>,
    g: DVector<f64>,
    u_ad: DVector<f64>,
    y: DMatrix<f64>,
    theta_dot: DMatrix<f64>,
}

impl AdaptiveLaw {
    /// The law at `Θ₀`, or why it cannot be built.
    ///
    /// # Errors
    /// [`AdaptiveLawError`]: an invalid config (with keys), bad or non-Hurwitz error dynamics,
    /// a failed Lyapunov solve, a bad period, an empty basis.
    pub fn new(
        config: &AdaptiveLawConfig,
        dynamics: &ErrorDynamics,
        n_basis: usize,
        period_s: f64,
    ) -> Result<Self, AdaptiveLawError> {
        let ErrorDynamics { a_m, b, .. } = dynamics;
        let (ne, k) = b.shape();
        if a_m.nrows() == 0
            || !a_m.is_square()
            || a_m.nrows() != ne
            || k == 0
            || a_m.iter().chain(b.iter()).any(|v| !v.is_finite())
        {
            return Err(AdaptiveLawError::Shape {
                a_rows: a_m.nrows(),
                a_cols: a_m.ncols(),
                b_rows: ne,
                b_cols: k,
            });
        }
        if n_basis == 0 {
            return Err(AdaptiveLawError::EmptyBasis);
        }
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(AdaptiveLawError::Period(period_s));
        }
        let errors = config.validate_for(n_basis, ne, k);
        if !errors.is_empty() {
            return Err(InvalidConfig { errors }.into());
        }
        let max_real_part = spectral_abscissa(a_m);
        if max_real_part >= 0.0 {
            return Err(AdaptiveLawError::NotHurwitz { max_real_part });
        }
        // Validated above: rectangular, finite, the right shapes.
        let q = DMatrix::from_fn(ne, ne, |i, j| config.q[i][j]);
        let p = solve_lyapunov_p(a_m, &q).map_err(AdaptiveLawError::Lyapunov)?;
        let pb = &p * b;
        // Hurwitz ⇒ invertible.
        let a_inv_b = a_m
            .clone()
            .lu()
            .solve(b)
            .ok_or(AdaptiveLawError::NotHurwitz { max_real_part })?;
        let w = pb.transpose() * a_inv_b;
        let gamma = Gain::new(&config.gamma, n_basis);
        let bound = Bound::new(config.bound)?;
        let theta0 = config.theta0.as_ref().map_or_else(
            || DMatrix::zeros(n_basis, k),
            |rows| DMatrix::from_fn(n_basis, k, |i, j| rows[i][j]),
        );
        Ok(AdaptiveLaw {
            law: match config.law {
                LawConfig::Mrac => Law::Mrac,
                LawConfig::SigmaModification { sigma } => Law::Sigma(sigma),
                LawConfig::EModification { mu } => Law::E(mu),
                LawConfig::Ocm { nu } => Law::Ocm(nu),
            },
            gamma,
            bound,
            safeguard: Safeguard::new(
                config.enable_at_s,
                config.disable_at_s,
                config.divergence.max_weight_norm,
                config.divergence.max_u_ad,
            ),
            period_s,
            p,
            pb,
            w,
            theta: theta0.clone(),
            theta0,
            s: DVector::zeros(k),
            g: DVector::zeros(k),
            u_ad: DVector::zeros(k),
            y: DMatrix::zeros(n_basis, k),
            theta_dot: DMatrix::zeros(n_basis, k),
        })
    }

    /// The number of basis functions `N`.
    #[must_use]
    pub fn basis_len(&self) -> usize {
        self.theta.nrows()
    }

    /// The number of inputs `k` (length of `u_ad`).
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.theta.ncols()
    }

    /// The number of error states (length of `e`).
    #[must_use]
    pub fn error_len(&self) -> usize {
        self.p.nrows()
    }

    /// `Γ` as a matrix (for `aeroloop design`; it allocates, and no step calls it).
    #[must_use]
    pub fn gamma(&self) -> DMatrix<f64> {
        let n = self.basis_len();
        match &self.gamma {
            Gain::Scalar(g) => DMatrix::identity(n, n) * *g,
            Gain::Diagonal(d) => DMatrix::from_diagonal(d),
            Gain::Full(m) => m.clone(),
        }
    }

    /// `P`, the solution of `P A_m + A_mᵀ P = −Q`.
    #[must_use]
    pub fn p(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// The OCM term `W = Bᵀ P A_m⁻¹ B` (`k × k`), as computed from `P`.
    #[must_use]
    pub fn ocm_term(&self) -> &DMatrix<f64> {
        &self.w
    }

    /// The weights `Θ` (`N × k`).
    #[must_use]
    pub fn weights(&self) -> &DMatrix<f64> {
        &self.theta
    }

    /// The adaptive command `u_ad` of the last step (zeros when inactive or tripped).
    #[must_use]
    pub fn u_ad(&self) -> &[f64] {
        self.u_ad.as_slice()
    }

    /// Whether the divergence trip has fired.
    #[must_use]
    pub fn is_tripped(&self) -> bool {
        self.safeguard.is_tripped()
    }

    /// Adaptation off for good (the trip latched, `u_ad = 0`): what is left is the baseline —
    /// the backup law of a restarted controller.
    pub fn switch_off(&mut self) {
        let _ = self.trip();
    }

    /// What the law has learned, for a successor's warm start: `Θ` column by column, then 1 if
    /// the trip latched (0 if not). Returns the entries written, `None` when `out` is too short.
    /// No allocation.
    pub fn save(&self, out: &mut [f64]) -> Option<usize> {
        let n = self.theta.len();
        let slot = out.get_mut(..=n)?;
        slot[..n].copy_from_slice(self.theta.as_slice());
        slot[n] = if self.safeguard.is_tripped() {
            1.0
        } else {
            0.0
        };
        Some(n + 1)
    }

    /// Takes up what [`AdaptiveLaw::save`] wrote: returns whether it did. Refused, the law left
    /// as it was, when the length is not this law's, a weight is not finite, the trip flag is
    /// neither 0 nor 1, or the weights of an untripped law are beyond its divergence limit (a
    /// tripped law's are kept as they were: adaptation stays off). No allocation.
    pub fn restore(&mut self, state: &[f64]) -> bool {
        let Some((&flag, weights)) = state.split_last() else {
            return false;
        };
        let tripped = flag == 1.0;
        if weights.len() != self.theta.len()
            || !(tripped || flag == 0.0)
            || weights.iter().any(|w| !w.is_finite())
        {
            return false;
        }
        let norm = weights.iter().map(|w| w * w).sum::<f64>().sqrt();
        if !tripped && self.safeguard.norm_diverged(norm) {
            return false;
        }
        self.theta.as_mut_slice().copy_from_slice(weights);
        self.u_ad.fill(0.0);
        if tripped {
            self.safeguard.trip();
        } else {
            self.safeguard.clear();
        }
        true
    }

    /// Back to `Θ₀`, trip cleared.
    pub fn reset(&mut self) {
        self.theta.copy_from(&self.theta0);
        self.safeguard.clear();
        self.u_ad.fill(0.0);
    }

    fn status(&self, active: bool, diverged: bool) -> AdaptiveStatus {
        self.safeguard.status(active, diverged, self.theta.norm())
    }

    fn trip(&mut self) -> AdaptiveStatus {
        self.safeguard.trip();
        self.u_ad.fill(0.0);
        self.status(false, true)
    }

    /// One step at scenario time `t` with the error `e` (`error_len()`) and basis `Φ`
    /// (`basis_len()`): see the type's call contract. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `e` or `phi` has the wrong length (nothing changes).
    pub fn step(
        &mut self,
        t: f64,
        e: &[f64],
        phi: &[f64],
    ) -> Result<AdaptiveStatus, LengthMismatch> {
        let n = self.theta.nrows();
        check_len("e", self.p.nrows(), e.len())?;
        check_len("phi", n, phi.len())?;
        if !self.safeguard.active(t) {
            self.u_ad.fill(0.0);
            return Ok(self.status(false, false));
        }
        let phi = DVectorView::from_slice(phi, n);
        let e = DVectorView::from_slice(e, e.len());
        // u_ad = Θᵀ Φ with the weights before the update.
        self.u_ad.gemv_tr(1.0, &self.theta, &phi, 0.0);
        if self.safeguard.signal_diverged(&self.u_ad) {
            return Ok(self.trip());
        }
        // s = Bᵀ P e = (P B)ᵀ e.
        self.s.gemv_tr(1.0, &self.pb, &e, 0.0);
        // Y, with Θ̇ = −Γ Y.
        match self.law {
            Law::Mrac => outer(&mut self.y, &phi, &self.s),
            Law::Sigma(sigma) => {
                outer(&mut self.y, &phi, &self.s);
                add_scaled(&mut self.y, sigma, &self.theta);
            }
            Law::E(mu) => {
                outer(&mut self.y, &phi, &self.s);
                let mu_s = mu * self.s.norm();
                add_scaled(&mut self.y, mu_s, &self.theta);
            }
            Law::Ocm(nu) => {
                // eᵀPB − ν ΦᵀΘ W  =  (s − ν Wᵀ u_ad)ᵀ.
                self.g.copy_from(&self.s);
                self.g.gemv_tr(-nu, &self.w, &self.u_ad, 1.0);
                outer(&mut self.y, &phi, &self.g);
            }
        }
        // Θ̇ = −Γ Y, then one bounded forward-Euler step (`Bound::advance`).
        self.gamma.mul_columns_negated(&self.y, &mut self.theta_dot);
        self.bound
            .advance(&mut self.theta, &mut self.theta_dot, self.period_s)?;
        if self.safeguard.norm_diverged(self.theta.norm()) {
            return Ok(self.trip());
        }
        Ok(self.status(true, false))
    }
}

/// `y = a bᵀ` in place.
fn outer(y: &mut DMatrix<f64>, a: &DVectorView<'_, f64>, b: &DVector<f64>) {
    for (j, &bj) in b.iter().enumerate() {
        for (i, &ai) in a.iter().enumerate() {
            y[(i, j)] = ai * bj;
        }
    }
}
