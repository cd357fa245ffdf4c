//! Study 001's singular-perturbation command for a slow surface of the inner loop (Eqs. (95)–(109)
//! of the paper's flight application).
//!
//! One surface `j` of the PI + dynamic-inversion loop has a slow actuator, `u̇_j = ελ(u_j − u_jc)`
//! (`λ < 0` its healthy eigenvalue, `0 < ε ≤ 1`). Dynamic inversion assumes the surface is where it
//! is commanded; a slow one is not, and the pitch loop lags. The paper takes the slow surface's row
//! of `B₁⁻¹ ẋ = B₁⁻¹(A₁₁x + A₁₂z + f) + u` as quasi-steady (Eq. (98)), differentiates it (Eq. (99))
//! and asks `ẋ = ẋ_d`, which gives that surface's command (Eq. (100)),
//!
//! `u_jc = (ελ)⁻¹ W_j (A₁₁ ẋ_d + A₁₂ ż) − W_j (A₁₁x + A₁₂z + u_ad)`,   `W = B₁⁻¹`,
//!
//! while the other surfaces keep dynamic inversion. The rates then obey `M ẋ = M ẋ_d + N W Θ̃ᵀΦ`
//! with `M`'s rows `W_i` (`i ≠ j`) and `W_j A₁₁`, `N = diag(1, …, ελ, …, 1)`, so the weight error
//! enters the error dynamics through `G = M⁻¹ N W` instead of `I` (the paper's `E`, Eqs.
//! (101)–(105)): the adaptive law is designed on `B = [0; G]` (Eq. (109)).
//!
//! `ż` is the backward difference of the other states over the loop's period (zero at the first
//! step). The law's `G` is built on the configured ε (the design's); the command divides by the
//! configured ε too until an estimate ε̂ is given ([`SlowSurface::set_epsilon`], the node's
//! `epsilon_source = "estimator"`), and may be engaged only while that ε is small
//! (`engage_below_epsilon`).
use crate::config::{Checks, ConfigError};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// The slow surface, as the inner loop's `slow_surface` table gives it.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SlowSurfaceConfig {
    /// The slow surface: its column of `b1` (0-based).
    pub surface: usize,
    /// Its slowness `ε` as the design assumes it (0 < ε ≤ 1).
    pub epsilon: f64,
    /// Its healthy bandwidth `−λ`, 1/s (> 0).
    pub lambda_per_s: f64,
    /// From when the command is the singular-perturbation one, s (≥ 0; default 0): before it the
    /// surface is dynamic inversion's, as the healthy surface needs — the quasi-steady command
    /// flown on a fast surface leaves its axis with almost no feedback (`(ελ)⁻¹` small). The
    /// paper switches by its online estimate of ε; here the time the impairment is declared
    /// stands in for it. The law is designed on `B = [0; G]` from the start.
    #[serde(default)]
    pub engage_at_s: f64,
    /// Engaged only while the ε in use is below this (0 < x ≤ 1): with ε estimated online (the
    /// node's `epsilon_source = "estimator"`), the command turns singular-perturbation when the
    /// estimate says the surface has become slow, as the paper's does. Absent: by time alone.
    #[serde(default)]
    pub engage_below_epsilon: Option<f64>,
}

impl SlowSurfaceConfig {
    /// `ελ` (< 0).
    #[must_use]
    pub fn eps_lambda(&self) -> f64 {
        -self.epsilon * self.lambda_per_s
    }

    /// Its own problems (keys relative to the table).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.finite_and(
            "epsilon",
            self.epsilon,
            self.epsilon > 0.0 && self.epsilon <= 1.0,
            "must lie in (0, 1] (the fraction of the healthy bandwidth)",
        );
        c.positive("lambda_per_s", self.lambda_per_s);
        c.non_negative("engage_at_s", self.engage_at_s);
        if let Some(x) = self.engage_below_epsilon {
            c.finite_and(
                "engage_below_epsilon",
                x,
                x > 0.0 && x <= 1.0,
                "must lie in (0, 1]",
            );
        }
        c.finish()
    }

    /// The parts for the loop with `a11`, `a12` and the allocation `w = B₁⁻¹` (square `B₁`), or
    /// why not (said against the key it concerns).
    pub(crate) fn parts(
        &self,
        a11: &DMatrix<f64>,
        a12: &DMatrix<f64>,
        w: &DMatrix<f64>,
    ) -> Result<SlowSurfaceParts, (String, String)> {
        let k = a11.nrows();
        if w.nrows() != k || w.ncols() != k {
            return Err((
                "surface".into(),
                format!(
                    "the singular-perturbation command needs as many surfaces as axes ({k}), got {}",
                    w.nrows()
                ),
            ));
        }
        if self.surface >= k {
            return Err((
                "surface".into(),
                format!("{} is not a surface (0..{k})", self.surface),
            ));
        }
        let j = self.surface;
        let w_j = w.row(j).transpose();
        let w_j_a11 = (w.row(j) * a11).transpose();
        let w_j_a12 = (w.row(j) * a12).transpose();
        let mut m = w.clone();
        m.set_row(j, &w_j_a11.transpose());
        let Some(m_inv) = m.try_inverse().filter(|x| x.iter().all(|v| v.is_finite())) else {
            return Err((
                "surface".into(),
                "its row of B₁⁻¹ A₁₁ is dependent on the other surfaces' rows of B₁⁻¹: the quasi-steady command is not defined".into(),
            ));
        };
        let mut n = DMatrix::identity(k, k);
        n[(j, j)] = self.eps_lambda();
        let g = m_inv * n * w;
        Ok(SlowSurfaceParts {
            j,
            w_j: DVector::from_column_slice(w_j.as_slice()),
            w_j_a11: DVector::from_column_slice(w_j_a11.as_slice()),
            w_j_a12: DVector::from_column_slice(w_j_a12.as_slice()),
            g,
        })
    }
}

/// The command's constant parts.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SlowSurfaceParts {
    j: usize,
    w_j: DVector<f64>,
    w_j_a11: DVector<f64>,
    w_j_a12: DVector<f64>,
    /// `G = M⁻¹ N W`: where the weight error enters `ẋ`.
    pub(crate) g: DMatrix<f64>,
}

/// The slow surface's command, with the previous `z` for `ż`. No allocation per step.
#[derive(Debug, Clone, PartialEq)]
pub struct SlowSurface {
    parts: SlowSurfaceParts,
    engage_at_s: f64,
    engage_below_epsilon: Option<f64>,
    /// The ε the command divides by (the design's until [`SlowSurface::set_epsilon`]).
    epsilon: f64,
    /// The design's ε, which [`SlowSurface::reset`] returns to.
    design_epsilon: f64,
    lambda: f64,
    period_s: f64,
    z_prev: Vec<f64>,
    started: bool,
}

impl SlowSurface {
    pub(crate) fn new(
        config: &SlowSurfaceConfig,
        parts: SlowSurfaceParts,
        n_z: usize,
        period_s: f64,
    ) -> Self {
        SlowSurface {
            parts,
            engage_at_s: config.engage_at_s,
            engage_below_epsilon: config.engage_below_epsilon,
            epsilon: config.epsilon,
            design_epsilon: config.epsilon,
            lambda: -config.lambda_per_s,
            period_s,
            z_prev: vec![0.0; n_z],
            started: false,
        }
    }

    /// The surface it commands.
    #[must_use]
    pub fn surface(&self) -> usize {
        self.parts.j
    }

    /// Whether the command at `t` is the singular-perturbation one (else dynamic inversion's).
    #[must_use]
    pub fn engaged(&self, t: f64) -> bool {
        t >= self.engage_at_s && self.engage_below_epsilon.is_none_or(|b| self.epsilon < b)
    }

    /// The ε the command divides by.
    #[must_use]
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// Takes an estimate ε̂ for the command's `(ε̂λ)⁻¹` (the law's `G` stays the design's); a
    /// non-finite or non-positive one is ignored (whether it was taken).
    pub fn set_epsilon(&mut self, epsilon: f64) -> bool {
        let ok = epsilon.is_finite() && epsilon > 0.0;
        if ok {
            self.epsilon = epsilon;
        }
        ok
    }

    /// `G` (`k × k`): the weight error's input to the rates.
    #[must_use]
    pub fn weight_error_input(&self) -> &DMatrix<f64> {
        &self.parts.g
    }

    /// `u_jc` of Eq. (100) for the desired rate derivative `xdot_d`; the caller checked the
    /// lengths (`x`, `xdot_d`, `u_ad`: axes; `z`: other states).
    pub(crate) fn command(&mut self, x: &[f64], z: &[f64], xdot_d: &[f64], u_ad: &[f64]) -> f64 {
        let p = &self.parts;
        let dot = |a: &DVector<f64>, b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let zdot_term = if self.started {
            p.w_j_a12
                .iter()
                .zip(z.iter().zip(&self.z_prev))
                .map(|(w, (z, z0))| w * (z - z0) / self.period_s)
                .sum::<f64>()
        } else {
            0.0
        };
        self.z_prev.copy_from_slice(z);
        self.started = true;
        (dot(&p.w_j_a11, xdot_d) + zdot_term) / (self.epsilon * self.lambda)
            - dot(&p.w_j_a11, x)
            - dot(&p.w_j_a12, z)
            - dot(&p.w_j, u_ad)
    }

    /// Back to the state after construction: no `ż` yet, the design's ε.
    pub fn reset(&mut self) {
        self.z_prev.fill(0.0);
        self.started = false;
        self.epsilon = self.design_epsilon;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scalar_case_is_the_papers_scalar_slow_actuator_command() {
        // One axis: u_c = (1/(ελ)) (a/b) ẋ_d − (a/b) x − u_ad/b, study 001's scalar command
        // (a/b)(a_m/(ελ) − 1) x + … with ẋ_d = a_m x + b_m r; G = ελ/a.
        let (a, b) = (-1.0, 2.0);
        let cfg = SlowSurfaceConfig {
            surface: 0,
            epsilon: 0.1,
            lambda_per_s: 1.0,
            engage_at_s: 0.0,
            engage_below_epsilon: None,
        };
        // The scalar loop's parts: A₁₁ = a, no other states, W = 1/b.
        let scalar_parts = |cfg: &SlowSurfaceConfig| {
            cfg.parts(
                &DMatrix::from_element(1, 1, a),
                &DMatrix::zeros(1, 0),
                &DMatrix::from_element(1, 1, 1.0 / b),
            )
            .expect("parts")
        };
        let parts = scalar_parts(&cfg);
        let el = cfg.eps_lambda();
        assert!((parts.g[(0, 0)] - el / a).abs() < 1e-15);
        let mut s = SlowSurface::new(&cfg, parts, 0, 0.01);
        let (x, xdot_d, u_ad) = (0.3, -0.7, 0.05);
        let u = s.command(&[x], &[], &[xdot_d], &[u_ad]);
        let expected = (a / b) * xdot_d / el - (a / b) * x - u_ad / b;
        assert!((u - expected).abs() < 1e-12, "{u} vs {expected}");
        // An estimate ε̂ moves the command's (ε̂λ)⁻¹ and, with engage_below_epsilon, the
        // engagement.
        let gated_cfg = SlowSurfaceConfig {
            engage_below_epsilon: Some(0.5),
            epsilon: 1.0,
            ..cfg.clone()
        };
        let mut gated = SlowSurface::new(&gated_cfg, scalar_parts(&gated_cfg), 0, 0.01);
        assert!(!gated.engaged(1.0), "ε = 1 is not slow");
        assert!(gated.set_epsilon(0.2) && gated.engaged(1.0));
        assert!(!gated.set_epsilon(-1.0) && !gated.set_epsilon(f64::NAN));
        assert_eq!(gated.epsilon(), 0.2);
        let mut was = gated.clone();
        was.reset();
        assert_eq!(was.epsilon(), 1.0, "reset returns to the design's ε");
        let u = gated.command(&[x], &[], &[xdot_d], &[u_ad]);
        let expected = (a / b) * xdot_d / (-0.2) - (a / b) * x - u_ad / b;
        assert!((u - expected).abs() < 1e-12, "{u} vs {expected}");
    }

    #[test]
    fn the_fast_surfaces_keep_dynamic_inversion_and_g_is_the_identity_off_the_slow_row() {
        // Three axes, surface 1 slow: G's rows and columns other than 1 are the identity's when
        // B₁ and A₁₁ are diagonal; the slow entry is ελ / a₁₁.
        let a11 = DMatrix::from_diagonal(&DVector::from_vec(vec![-2.0, -1.5, -0.5]));
        let w = DMatrix::from_diagonal(&DVector::from_vec(vec![1.0 / 0.7, -1.0 / 0.2, 1.0 / 0.06]));
        let cfg = SlowSurfaceConfig {
            surface: 1,
            epsilon: 0.01,
            lambda_per_s: 50.0,
            engage_at_s: 0.0,
            engage_below_epsilon: None,
        };
        let parts = cfg.parts(&a11, &DMatrix::zeros(3, 0), &w).expect("parts");
        let mut expected = DMatrix::identity(3, 3);
        expected[(1, 1)] = cfg.eps_lambda() / -1.5;
        assert!((&parts.g - &expected).abs().max() < 1e-12, "{}", parts.g);
        let dependent = cfg.parts(&DMatrix::zeros(3, 3), &DMatrix::zeros(3, 0), &w);
        assert!(dependent.is_err());
        let bad = SlowSurfaceConfig { surface: 3, ..cfg };
        assert!(bad.parts(&a11, &DMatrix::zeros(3, 0), &w).is_err());
    }
}
