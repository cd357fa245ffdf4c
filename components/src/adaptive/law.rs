//! The adaptive laws of study 000's Table 1, with the safeguards every law carries.
//!
//! On the error dynamics `ė = A_m e + B (Θ − Θ*)ᵀ Φ` ([`ErrorDynamics`]), with `P` solving
//! `P A_m + A_mᵀ P = −Q` (study 000 Eq. (11), [`crate::math::solve_lyapunov_p`]),
//! `s = Bᵀ P e` (so `eᵀ P B = sᵀ`) and `u_ad = Θᵀ Φ`:
//!
//! | law | update | source |
//! |---|---|---|
//! | MRAC | `Θ̇ = −Γ Φ eᵀ P B` | study 000 Table 1; study 003 |
//! | σ-modification | `Θ̇ = −Γ (Φ eᵀ P B + σ Θ)` | Table 1 |
//! | e-modification | `Θ̇ = −Γ (Φ eᵀ P B + μ ‖eᵀ P B‖ Θ)` | Table 1 |
//! | OCM | `Θ̇ = −Γ Φ (eᵀ P B − ν Φᵀ Θ Bᵀ P A_m⁻¹ B)` | Eq. (10), Table 1 |
//!
//! `Γ` is a scalar, a diagonal or a full symmetric positive-definite matrix (`N × N`, `N` basis
//! functions); `Θ` is `N × k` (`k` inputs of `B`). For MRAC on a matched uncertainty
//! `V = eᵀ P e + tr((Θ − Θ*)ᵀ Γ⁻¹ (Θ − Θ*))` has `V̇ = −eᵀ Q e ≤ 0` (study 003). The OCM term
//! `W = Bᵀ P A_m⁻¹ B` is computed from `P` at construction, never hard-coded: for study 000's
//! PI/DI loop with `Q = 2I` it is `−K_i⁻²`, not the printed Eq. (30)'s `−K_i⁻¹` (see the parent
//! module's docs).
//!
//! Safeguards (all laws):
//! - **weight bound**, applied at every step to each column `θ_j` of `Θ` (the weights of one
//!   input): the projection operator of [`crate::math::Projection`] on the update direction,
//!   `θ̇_j = Proj(θ_j, −(Γ Y)_j)` (for a scalar `Γ` this is exactly `Γ Proj(θ_j, −Y_j)`; applied
//!   to the direction it keeps `‖θ_j‖ ≤ θ_max` for any positive-definite `Γ`), or a norm clip
//!   after the step (`θ_j ← θ_j · max_norm/‖θ_j‖` when over);
//! - **disable on divergence**: when `u_ad` or `Θ` is non-finite, `|u_ad|_∞ > max_u_ad` or
//!   `‖Θ‖_F > max_weight_norm`, adaptation trips off for good (until [`AdaptiveLaw::reset`]):
//!   `u_ad = 0` from that step on, so the baseline alone flies, and the step's
//!   [`AdaptiveStatus::diverged`] event is raised once;
//! - **on/off by scenario time**: adaptation runs for `enable_at_s ≤ t < disable_at_s`;
//!   outside, `u_ad = 0` and `Θ` is frozen.
//!
//! Discretisation: forward Euler at the controller period `T`,
//! `Θ_{k+1} = Θ_k + T Θ̇(Θ_k, e_k, Φ_k)`, the bound applied per step; the command at `t_k` uses
//! `Θ_k`. `tests/adaptive_laws.rs` checks it against the closed form of a scalar case
//! (first-order convergence in `T`).
use super::{checked_matrix, Rows};
use crate::config::{Checks, ConfigError, InvalidConfig};
use crate::math::{
    check_len, solve_lyapunov_p, spectral_abscissa, LengthMismatch, LyapunovError, Projection,
};
use nalgebra::{Cholesky, DMatrix, DVector, DVectorView};
use serde::{Deserialize, Serialize};

/// Which law updates the weights, with its own parameter.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LawConfig {
    /// `Θ̇ = −Γ Φ eᵀ P B`.
    Mrac,
    /// `Θ̇ = −Γ (Φ eᵀ P B + σ Θ)`.
    SigmaModification {
        /// `σ` (> 0).
        sigma: f64,
    },
    /// `Θ̇ = −Γ (Φ eᵀ P B + μ ‖eᵀ P B‖ Θ)`.
    EModification {
        /// `μ` (> 0).
        mu: f64,
    },
    /// `Θ̇ = −Γ Φ (eᵀ P B − ν Φᵀ Θ Bᵀ P A_m⁻¹ B)` (`ν = 1` is the optimal solution).
    Ocm {
        /// `ν` (> 0).
        nu: f64,
    },
}

/// The adaptive gain `Γ`: `gamma = 100.0`, `gamma = [1.0, 2.0]` (diagonal) or
/// `gamma = [[1.0, 0.1], [0.1, 1.0]]` (full, symmetric positive definite).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum GainConfig {
    /// `Γ = γ I`, `γ > 0`.
    Scalar(f64),
    /// `Γ = diag(γ)`, every `γ_i > 0`, one per basis function.
    Diagonal(Vec<f64>),
    /// A full `N × N` symmetric positive-definite `Γ` (Cholesky must succeed).
    Matrix(Rows),
}

/// The bound on the weights (one is required: every law carries one).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WeightBoundConfig {
    /// The projection operator on each column: `‖θ_j‖ ≤ theta_max`, bent within the band
    /// `theta_max/√(1+ε) < ‖θ_j‖` (see [`crate::math::Projection`]).
    Projection {
        /// `θ_max` (> 0).
        theta_max: f64,
        /// `ε` (> 0, e.g. 0.1).
        epsilon: f64,
    },
    /// A hard clip of each column's norm to `max_norm` after every step.
    NormClip {
        /// The largest `‖θ_j‖` (> 0).
        max_norm: f64,
    },
}

/// When adaptation is declared divergent and tripped off.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DivergenceConfig {
    /// Trip when `‖Θ‖_F` exceeds this (> 0).
    pub max_weight_norm: f64,
    /// Trip when any `|u_ad_i|` exceeds this (> 0).
    pub max_u_ad: f64,
}

/// One adaptive law with its safeguards.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AdaptiveLawConfig {
    /// The law and its parameter.
    pub law: LawConfig,
    /// `Γ`.
    pub gamma: GainConfig,
    /// `Q` of the Lyapunov equation (`P A_m + A_mᵀ P = −Q`; symmetric positive definite, the
    /// size of `A_m`; study 000 uses `2I`).
    pub q: Rows,
    /// The weight bound.
    pub bound: WeightBoundConfig,
    /// The divergence trip.
    pub divergence: DivergenceConfig,
    /// Adaptation starts at this scenario time, s (default 0).
    #[serde(default)]
    pub enable_at_s: f64,
    /// Adaptation stops at this scenario time, s (> `enable_at_s`; default never).
    #[serde(default)]
    pub disable_at_s: Option<f64>,
    /// Initial weights `Θ₀` (`N` rows of `k`; default zero).
    #[serde(default)]
    pub theta0: Option<Rows>,
    /// The regressor norm `‖Φ‖` at which validation checks that forward Euler can integrate
    /// the law at the controller period (> 0; default [`EULER_CHECK_REGRESSOR_NORM`], a bias
    /// term alone). Set it to the largest `‖Φ‖` expected in flight to have the check cover it.
    #[serde(default)]
    pub regressor_norm: Option<f64>,
}

/// `true` when `m` is symmetric (relative 1e-10) and Cholesky succeeds.
fn symmetric_positive_definite(m: &DMatrix<f64>) -> bool {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    let symmetric = (m - m.transpose()).amax() <= 1e-10 * scale;
    symmetric && Cholesky::new(m.clone()).is_some()
}

impl AdaptiveLawConfig {
    /// Every problem of this config that does not depend on the plant (empty when valid): the
    /// law's parameter, `Γ` positive (definite: key `gamma`), `Q` symmetric positive definite
    /// (key `q`), the bound, the divergence limits, the time window.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        self.check_common(&mut c);
        c.finish()
    }

    /// Every problem of this config for a law with `n_basis` basis functions on error dynamics
    /// with `n_error` states and `n_inputs` inputs: [`AdaptiveLawConfig::validate`] plus the
    /// sizes of `gamma`, `q` and `theta0`.
    #[must_use]
    pub fn validate_for(
        &self,
        n_basis: usize,
        n_error: usize,
        n_inputs: usize,
    ) -> Vec<ConfigError> {
        let mut c = Checks::default();
        self.check_common(&mut c);
        match &self.gamma {
            GainConfig::Scalar(_) => {}
            GainConfig::Diagonal(d) if d.len() != n_basis => c.fail(
                "gamma",
                &format!(
                    "must have one entry per basis function ({n_basis}), got {}",
                    d.len()
                ),
            ),
            GainConfig::Diagonal(_) => {}
            GainConfig::Matrix(rows) => {
                let shape = to_shape(rows);
                if shape != (n_basis, n_basis) {
                    c.fail(
                        "gamma",
                        &format!(
                            "must be {n_basis}×{n_basis} (one row and column per basis function), got {}×{}",
                            shape.0, shape.1
                        ),
                    );
                }
            }
        }
        if to_shape(&self.q) != (n_error, n_error) {
            let s = to_shape(&self.q);
            c.fail(
                "q",
                &format!(
                    "must be {n_error}×{n_error} like A_m of the error dynamics, got {}×{}",
                    s.0, s.1
                ),
            );
        }
        if let Some(t0) = &self.theta0 {
            let _ = checked_matrix(
                &mut c,
                "theta0",
                t0,
                (Some(n_basis), Some(n_inputs)),
                "basis functions × inputs",
            );
        }
        c.finish()
    }

    fn check_common(&self, c: &mut Checks) {
        match self.law {
            LawConfig::Mrac => {}
            LawConfig::SigmaModification { sigma } => c.positive("law.sigma", sigma),
            LawConfig::EModification { mu } => c.positive("law.mu", mu),
            LawConfig::Ocm { nu } => c.positive("law.nu", nu),
        }
        match &self.gamma {
            GainConfig::Scalar(g) => c.positive("gamma", *g),
            GainConfig::Diagonal(d) => {
                if d.is_empty() {
                    c.fail("gamma", "must not be empty");
                }
                for (i, &g) in d.iter().enumerate() {
                    c.positive(&format!("gamma[{i}]"), g);
                }
            }
            GainConfig::Matrix(rows) => {
                if let Some(g) = checked_matrix(c, "gamma", rows, (None, None), "square") {
                    if !g.is_square() || !symmetric_positive_definite(&g) {
                        c.fail(
                            "gamma",
                            "must be symmetric positive definite (its Cholesky factorisation fails)",
                        );
                    }
                }
            }
        }
        if let Some(q) = checked_matrix(c, "q", &self.q, (None, None), "square") {
            if !q.is_square() || !symmetric_positive_definite(&q) {
                c.fail(
                    "q",
                    "must be symmetric positive definite (its Cholesky factorisation fails)",
                );
            }
        }
        match self.bound {
            WeightBoundConfig::Projection { theta_max, epsilon } => {
                c.positive("bound.theta_max", theta_max);
                c.positive("bound.epsilon", epsilon);
            }
            WeightBoundConfig::NormClip { max_norm } => c.positive("bound.max_norm", max_norm),
        }
        c.positive(
            "divergence.max_weight_norm",
            self.divergence.max_weight_norm,
        );
        c.positive("divergence.max_u_ad", self.divergence.max_u_ad);
        if let Some(phi) = self.regressor_norm {
            c.positive("regressor_norm", phi);
        }
        c.finite("enable_at_s", self.enable_at_s);
        if let Some(off) = self.disable_at_s {
            c.finite_and(
                "disable_at_s",
                off,
                off > self.enable_at_s,
                "must be later than enable_at_s",
            );
        }
    }
}

/// The regressor norm `‖Φ‖` at which [`AdaptiveLawConfig::validate_discretisation`] checks the
/// forward-Euler adaptive loop: 1, what a bias term alone contributes.
pub const EULER_CHECK_REGRESSOR_NORM: f64 = 1.0;

/// How the error states `e` advance over one controller period in the stability check of
/// [`AdaptiveLawConfig::euler_spectral_radius`] (the weights always advance by forward Euler).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ErrorPropagation {
    /// Forward Euler too: `e_{k+1} = e_k + T (A_m e_k + B y_k)` — the PI rate loop, whose
    /// integrators are forward Euler (a conservative model of its continuous part).
    Euler,
    /// Exactly under a zero-order hold of `y`: `e_{k+1} = e^{A_m T} e_k + Γ_d y_k` — loops whose
    /// plant and reference model both advance exactly (the full-state loop).
    Exact,
}

impl AdaptiveLawConfig {
    /// The spectral radius of the sampled map of the adaptive loop linearised with a frozen
    /// regressor of norm `‖Φ‖ = phi` along `Γ`'s stiffest direction, at period `period_s`.
    ///
    /// Why this model: with `y = (Θ − Θ*)ᵀ Φ` and `Φ` frozen along the eigenvector of `Γ`'s
    /// largest eigenvalue `γ`, the error dynamics and the law close into the linear system
    /// `ė = A_m e + B y`, `ẏ = −g Bᵀ P e + (g ν Wᵀ − σ γ I) y` with `g = γ ‖Φ‖²`
    /// (`ν = 0` but for OCM, `σ = 0` but for σ-modification; e-modification's term vanishes at
    /// `e = 0` and is left out). The weights advance by forward Euler at `T` and the error by
    /// `error` ([`ErrorPropagation`]); the sampled loop is stable only when every eigenvalue of
    /// its one-period map lies inside the unit circle — the returned radius must be below 1 (all
    /// Euler: `|1 + T λ| < 1` for every eigenvalue `λ` of the continuous system). Larger signals
    /// (a bigger `‖Φ‖`) need a smaller `Γ T`; the divergence trip covers those at run time.
    /// `None` when the config or the dynamics are not valid enough to form the system.
    #[must_use]
    pub fn euler_spectral_radius(
        &self,
        dynamics: &ErrorDynamics,
        period_s: f64,
        phi: f64,
        error: ErrorPropagation,
    ) -> Option<f64> {
        let ErrorDynamics { a_m, b } = dynamics;
        let (ne, k) = b.shape();
        if !a_m.is_square() || a_m.nrows() != ne || k == 0 || self.q.len() != ne {
            return None;
        }
        let q = super::to_matrix(&self.q)
            .ok()
            .filter(|q| q.shape() == (ne, ne))?;
        let p = solve_lyapunov_p(a_m, &q).ok()?;
        let w = (&p * b).transpose() * a_m.clone().lu().solve(b)?;
        let gamma = match &self.gamma {
            GainConfig::Scalar(g) => *g,
            GainConfig::Diagonal(d) => d.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            GainConfig::Matrix(rows) => super::to_matrix(rows)
                .ok()
                .filter(DMatrix::is_square)?
                .symmetric_eigenvalues()
                .max(),
        };
        if !(gamma.is_finite() && gamma > 0.0 && period_s > 0.0) {
            return None;
        }
        let (nu, sigma) = match self.law {
            LawConfig::Ocm { nu } => (nu, 0.0),
            LawConfig::SigmaModification { sigma } => (0.0, sigma),
            LawConfig::Mrac | LawConfig::EModification { .. } => (0.0, 0.0),
        };
        let g = gamma * phi * phi;
        let mut m = DMatrix::zeros(ne + k, ne + k);
        m.view_mut((0, 0), (ne, ne)).copy_from(a_m);
        m.view_mut((0, ne), (ne, k)).copy_from(b);
        m.view_mut((ne, 0), (k, ne))
            .copy_from(&((&p * b).transpose() * -g));
        let mut m22 = w.transpose() * (g * nu);
        for i in 0..k {
            m22[(i, i)] -= sigma * gamma;
        }
        m.view_mut((ne, ne), (k, k)).copy_from(&m22);
        let n = ne + k;
        // The one-period map: identity plus T times the continuous system (all Euler), then,
        // for exact error propagation, the error rows replaced by the zero-order hold of
        // (A_m, B).
        let mut map = DMatrix::identity(n, n) + &m * period_s;
        if error == ErrorPropagation::Exact {
            let d = crate::math::zoh(a_m, b, period_s).ok()?;
            map.view_mut((0, 0), (ne, ne)).copy_from(&d.ad);
            map.view_mut((0, ne), (ne, k)).copy_from(&d.bd);
        }
        let ev = crate::math::eigenvalues(&map)?;
        Some(ev.iter().fold(0.0, |r: f64, l| r.max(l.norm())))
    }

    /// The problem, if any, of integrating this law by forward Euler at `period_s` on
    /// `dynamics` (issue 3 part 7): refused (key `gamma`) when the frozen-regressor loop of
    /// [`AdaptiveLawConfig::euler_spectral_radius`] at `‖Φ‖ = regressor_norm` (default 1) is not
    /// stable, with the largest scalar `Γ` that is (bisection) in the message.
    #[must_use]
    pub fn validate_discretisation(
        &self,
        dynamics: &ErrorDynamics,
        period_s: f64,
        error: ErrorPropagation,
    ) -> Vec<ConfigError> {
        let phi = self
            .regressor_norm
            .filter(|p| p.is_finite() && *p > 0.0)
            .unwrap_or(EULER_CHECK_REGRESSOR_NORM);
        let Some(rho) = self.euler_spectral_radius(dynamics, period_s, phi, error) else {
            return Vec::new();
        };
        if rho < 1.0 {
            return Vec::new();
        }
        // The largest stable Γ along the same direction: scale Γ by `s` ∈ (0, 1).
        let radius_at = |s: f64| {
            let mut scaled = self.clone();
            scaled.gamma = match &self.gamma {
                GainConfig::Scalar(g) => GainConfig::Scalar(g * s),
                GainConfig::Diagonal(d) => GainConfig::Diagonal(d.iter().map(|g| g * s).collect()),
                GainConfig::Matrix(rows) => GainConfig::Matrix(
                    rows.iter()
                        .map(|r| r.iter().map(|g| g * s).collect())
                        .collect(),
                ),
            };
            scaled
                .euler_spectral_radius(dynamics, period_s, phi, error)
                .unwrap_or(f64::INFINITY)
        };
        let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if radius_at(mid) < 1.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let advice = if lo > 0.0 && radius_at(lo) < 1.0 {
            format!("below {:.4} times this Γ", lo)
        } else {
            "no Γ: A_m itself is too fast for this period".to_string()
        };
        vec![ConfigError::new(
            "gamma",
            format!(
                "is too large for forward-Euler integration at the controller period {period_s} s: \
                 the adaptive loop linearised at ‖Φ‖ = {phi} has a sampled eigenvalue of modulus {rho:.3} ≥ 1 \
                 (stable {advice})"
            ),
        )]
    }
}

/// The shape of a list of rows (columns of the first row).
fn to_shape(rows: &[Vec<f64>]) -> (usize, usize) {
    (rows.len(), rows.first().map_or(0, Vec::len))
}

/// The error dynamics `ė = A_m e + B (Θ − Θ*)ᵀ Φ` the law is designed on.
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorDynamics {
    /// `A_m` (`n_e × n_e`, Hurwitz).
    pub a_m: DMatrix<f64>,
    /// `B` (`n_e × k`).
    pub b: DMatrix<f64>,
}

impl ErrorDynamics {
    /// The pair as given.
    #[must_use]
    pub fn new(a_m: DMatrix<f64>, b: DMatrix<f64>) -> Self {
        ErrorDynamics { a_m, b }
    }

    /// Study 000's PI/DI rate loop, Eqs. (26)–(27): for `e = [∫(x_m − x); x_m − x]`,
    /// `A_m = [[0, I], [−K_i, −K_p]]`, `B = [0; I]` (`K_p`, `K_i` diagonal, one per axis).
    #[must_use]
    pub fn pi_rate_loop(k_p: &[f64], k_i: &[f64]) -> Self {
        let k = k_p.len().min(k_i.len());
        let mut a_m = DMatrix::zeros(2 * k, 2 * k);
        let mut b = DMatrix::zeros(2 * k, k);
        for i in 0..k {
            a_m[(i, k + i)] = 1.0;
            a_m[(k + i, i)] = -k_i[i];
            a_m[(k + i, k + i)] = -k_p[i];
            b[(k + i, i)] = 1.0;
        }
        ErrorDynamics { a_m, b }
    }
}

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

/// What one step of an adaptive law did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveStatus {
    /// Adaptation ran this step (inside the time window, not tripped): `u_ad = Θᵀ Φ`.
    pub active: bool,
    /// Event: the divergence trip fired on this step (raised once; `u_ad = 0` from this step).
    pub diverged: bool,
    /// The trip is latched (this step or an earlier one).
    pub tripped: bool,
    /// `‖Θ‖_F` after the step.
    pub weight_norm: f64,
}

#[derive(Debug, Clone, PartialEq)]
enum Law {
    Mrac,
    Sigma(f64),
    E(f64),
    Ocm(f64),
}

#[derive(Debug, Clone, PartialEq)]
enum Gamma {
    Scalar(f64),
    Diagonal(DVector<f64>),
    Full(DMatrix<f64>),
}

#[derive(Debug, Clone, PartialEq)]
enum Bound {
    Projection(Projection),
    NormClip(f64),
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
    gamma: Gamma,
    bound: Bound,
    max_weight_norm: f64,
    max_u_ad: f64,
    enable_at_s: f64,
    disable_at_s: f64,
    period_s: f64,
    p: DMatrix<f64>,
    pb: DMatrix<f64>,
    w: DMatrix<f64>,
    theta0: DMatrix<f64>,
    theta: DMatrix<f64>,
    tripped: bool,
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
        let ErrorDynamics { a_m, b } = dynamics;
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
        let gamma = match &config.gamma {
            GainConfig::Scalar(g) => Gamma::Scalar(*g),
            GainConfig::Diagonal(d) => Gamma::Diagonal(DVector::from_column_slice(d)),
            GainConfig::Matrix(rows) => {
                Gamma::Full(DMatrix::from_fn(n_basis, n_basis, |i, j| rows[i][j]))
            }
        };
        let bound = match config.bound {
            WeightBoundConfig::Projection { theta_max, epsilon } => {
                Bound::Projection(Projection::new(theta_max, epsilon).map_err(|e| {
                    InvalidConfig {
                        errors: vec![ConfigError::new("bound", e.to_string())],
                    }
                })?)
            }
            WeightBoundConfig::NormClip { max_norm } => Bound::NormClip(max_norm),
        };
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
            max_weight_norm: config.divergence.max_weight_norm,
            max_u_ad: config.divergence.max_u_ad,
            enable_at_s: config.enable_at_s,
            disable_at_s: config.disable_at_s.unwrap_or(f64::INFINITY),
            period_s,
            p,
            pb,
            w,
            theta: theta0.clone(),
            theta0,
            tripped: false,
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
        self.tripped
    }

    /// Back to `Θ₀`, trip cleared.
    pub fn reset(&mut self) {
        self.theta.copy_from(&self.theta0);
        self.tripped = false;
        self.u_ad.fill(0.0);
    }

    fn status(&self, active: bool, diverged: bool) -> AdaptiveStatus {
        AdaptiveStatus {
            active,
            diverged,
            tripped: self.tripped,
            weight_norm: self.theta.norm(),
        }
    }

    fn trip(&mut self) -> AdaptiveStatus {
        self.tripped = true;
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
        let (n, k) = self.theta.shape();
        check_len("e", self.p.nrows(), e.len())?;
        check_len("phi", n, phi.len())?;
        let in_window = t >= self.enable_at_s && t < self.disable_at_s;
        if self.tripped || !in_window {
            self.u_ad.fill(0.0);
            return Ok(self.status(false, false));
        }
        let phi = DVectorView::from_slice(phi, n);
        let e = DVectorView::from_slice(e, e.len());
        // u_ad = Θᵀ Φ with the weights before the update.
        self.u_ad.gemv_tr(1.0, &self.theta, &phi, 0.0);
        if self
            .u_ad
            .iter()
            .any(|v| !v.is_finite() || v.abs() > self.max_u_ad)
        {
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
        // Θ̇ = −Γ Y, column by column (gemv: no packing buffer).
        match &self.gamma {
            Gamma::Scalar(g) => {
                self.theta_dot.copy_from(&self.y);
                self.theta_dot.scale_mut(-g);
            }
            Gamma::Diagonal(d) => {
                for j in 0..k {
                    for i in 0..n {
                        self.theta_dot[(i, j)] = -d[i] * self.y[(i, j)];
                    }
                }
            }
            Gamma::Full(gm) => {
                for j in 0..k {
                    self.theta_dot
                        .column_mut(j)
                        .gemv(-1.0, gm, &self.y.column(j), 0.0);
                }
            }
        }
        let dt = self.period_s;
        match &self.bound {
            Bound::Projection(proj) => {
                let theta = self.theta.as_slice();
                let dot = self.theta_dot.as_mut_slice();
                for j in 0..k {
                    let cols = j * n..(j + 1) * n;
                    // Same length by construction.
                    proj.project_in_place(&theta[cols.clone()], &mut dot[cols])?;
                }
                add_scaled(&mut self.theta, dt, &self.theta_dot);
                // The continuous projection keeps ‖θ_j‖ ≤ θ_max; a forward-Euler step of size
                // Γ·dt·‖y‖ larger than the projection band can still overshoot it (large Γ, large
                // Φ). Pulling the column back onto the ball restores the bound exactly in discrete
                // time; inside the ball it changes nothing.
                clip_columns(&mut self.theta, proj.theta_max());
            }
            Bound::NormClip(max) => {
                add_scaled(&mut self.theta, dt, &self.theta_dot);
                clip_columns(&mut self.theta, *max);
            }
        }
        let norm = self.theta.norm();
        if !norm.is_finite() || norm > self.max_weight_norm {
            return Ok(self.trip());
        }
        Ok(self.status(true, false))
    }
}

/// Scales every column of `theta` whose norm exceeds `max` back onto the ball of radius `max`.
fn clip_columns(theta: &mut DMatrix<f64>, max: f64) {
    for mut col in theta.column_iter_mut() {
        let norm = col.norm();
        if norm > max {
            col.scale_mut(max / norm);
        }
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

/// `y += a x` in place (same shapes by construction).
fn add_scaled(y: &mut DMatrix<f64>, a: f64, x: &DMatrix<f64>) {
    for (yi, xi) in y.iter_mut().zip(x.iter()) {
        *yi += a * xi;
    }
}
