//! The adaptive law's config and its checks: the law and its parameter, `Γ`, `Q`, the bound, the
//! divergence trip, the time window, and the forward-Euler stability check of `Γ·T` on the error
//! dynamics the law is designed on ([`ErrorDynamics`]).
use crate::adaptive::common::{
    check_gain_with_bound, check_positive_definite, check_window, checked_matrix,
    forward_euler_map, positive_entries, to_matrix, DivergenceConfig, GainConfig, Rows,
    WeightBoundConfig,
};
use crate::config::{Checks, ConfigError};
use crate::math::{solve_lyapunov_p, spectral_radius};
use nalgebra::DMatrix;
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
        // A trip the bound keeps the weights from ever reaching is no guard (issue 14): refused,
        // as the L1 controller refuses its own.
        let reach = self.bound.largest_frobenius_norm(n_inputs);
        let max = self.divergence.max_weight_norm;
        if n_inputs > 0 && max.is_finite() && reach.is_finite() && max >= reach {
            c.fail(
                "divergence.max_weight_norm",
                &format!(
                    "{max} can never trip: the bound keeps every column of Θ ({n_inputs} of them) within {}, so ‖Θ‖_F ≤ √{n_inputs} · {} = {reach:.4}; choose a value below it",
                    self.bound.column_norm(),
                    self.bound.column_norm()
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
            GainConfig::Diagonal(d) => positive_entries(c, "gamma", d, None),
            GainConfig::Matrix(rows) => {
                if let Some(g) = checked_matrix(c, "gamma", rows, (None, None), "square") {
                    check_positive_definite(c, "gamma", &g);
                }
            }
        }
        if let Some(q) = checked_matrix(c, "q", &self.q, (None, None), "square") {
            check_positive_definite(c, "q", &q);
        }
        self.bound.check(c);
        check_gain_with_bound(c, "gamma", &self.gamma, &self.bound);
        self.divergence.check(c);
        if let Some(phi) = self.regressor_norm {
            c.positive("regressor_norm", phi);
        }
        check_window(c, self.enable_at_s, self.disable_at_s);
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
        let ErrorDynamics { a_m, b, plant_b } = dynamics;
        let (ne, k) = b.shape();
        if !a_m.is_square() || a_m.nrows() != ne || k == 0 || self.q.len() != ne {
            return None;
        }
        // The law updates on its own B; the weight error acts through the plant's input.
        let plant_b = match plant_b {
            Some(pb) if pb.shape() == b.shape() => pb,
            Some(_) => return None,
            None => b,
        };
        let q = to_matrix(&self.q).ok().filter(|q| q.shape() == (ne, ne))?;
        let p = solve_lyapunov_p(a_m, &q).ok()?;
        let w = (&p * b).transpose() * a_m.clone().lu().solve(b)?;
        let gamma = match &self.gamma {
            GainConfig::Scalar(g) => *g,
            GainConfig::Diagonal(d) => d.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            GainConfig::Matrix(rows) => to_matrix(rows)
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
        m.view_mut((0, ne), (ne, k)).copy_from(plant_b);
        m.view_mut((ne, 0), (k, ne))
            .copy_from(&((&p * b).transpose() * -g));
        let mut m22 = w.transpose() * (g * nu);
        for i in 0..k {
            m22[(i, i)] -= sigma * gamma;
        }
        m.view_mut((ne, ne), (k, k)).copy_from(&m22);
        // The one-period map: identity plus T times the continuous system (all Euler), then,
        // for exact error propagation, the error rows replaced by the zero-order hold of
        // (A_m, B).
        let mut map = forward_euler_map(&m, period_s);
        if error == ErrorPropagation::Exact {
            let d = crate::math::zoh(a_m, plant_b, period_s).ok()?;
            map.view_mut((0, 0), (ne, ne)).copy_from(&d.ad);
            map.view_mut((0, ne), (ne, k)).copy_from(&d.bd);
        }
        spectral_radius(&map)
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
    /// `B` (`n_e × k`): the input matrix the law is designed on.
    pub b: DMatrix<f64>,
    /// The input through which the weight error really enters the error dynamics, where it is
    /// not the law's `B` (`n_e × k`): study 001's slow-actuator loop designed on `B` is flown, in
    /// slow time, through `B₁ = A⁻¹ B ε Λ`. Only the forward-Euler check reads it (`None`: `B`).
    pub plant_b: Option<DMatrix<f64>>,
}

impl ErrorDynamics {
    /// The pair as given.
    #[must_use]
    pub fn new(a_m: DMatrix<f64>, b: DMatrix<f64>) -> Self {
        ErrorDynamics {
            a_m,
            b,
            plant_b: None,
        }
    }

    /// The same law's dynamics, with the weight error entering through `plant_b` instead of `B`.
    #[must_use]
    pub fn with_plant_input(mut self, plant_b: DMatrix<f64>) -> Self {
        self.plant_b = Some(plant_b);
        self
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
        ErrorDynamics::new(a_m, b)
    }
}
