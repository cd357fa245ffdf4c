//! Regressor builders for SISO model structures, in Landau's sign convention.
//!
//! With `A(q⁻¹) = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ`, `B(q⁻¹) = b1 q⁻¹ + … + b_nb q⁻ⁿᵇ`, delay `d`,
//! `C(q⁻¹) = 1 + c1 q⁻¹ + … + c_nc q⁻ⁿᶜ`:
//! - **ARX** `A y = q⁻ᵈ B u + e`: `y(t+1) = θᵀ φ(t)` with `θ = [a1 … a_na, b1 … b_nb]` and
//!   `φ(t) = [−y(t) … −y(t−na+1), u(t−d) … u(t−d−nb+1)]`;
//! - **ARMAX** `A y = q⁻ᵈ B u + C e`, identified by extended least squares (ELS):
//!   `θ = [a, b, c]`, `φ(t) = [−y(t) …, u(t−d) …, ε(t) … ε(t−nc+1)]`, where `ε` is the
//!   a-posteriori residual `ε(t) = y(t) − θ̂ᵀ(t) φ(t−1)` (which stands in for the unmeasured `e`);
//! - **extended output error** (Landau's output error with extended prediction model, XOLOE,
//!   used by study 004): the same but with the a-posteriori prediction `ŷ = y − ε` in place of
//!   `y`: `φ(t) = [−ŷ(t) …, u(t−d) …, ε(t) …]`, `θ = [a, b, h]`, and `c_i = h_i + a_i`
//!   (`a_i = 0` beyond `na`). For plain output-error noise (`C = A`), `h → 0`.
//!
//! `θ` in this convention gives the polynomials an R-S-T or GPC design needs, without sign
//! juggling. The histories start at zero (right for deviations from trim) and live in buffers
//! sized at construction; [`ArxRegressor::push`] and [`ArmaxRegressor::push`] shift them in place.
//! A non-finite sample is stored as is: the regressors that contain it are non-finite, the
//! identifiers refuse them, and it leaves the window after `na`, `d + nb` or `nc` samples.
use super::BuildError;
use crate::config::{into_result, ConfigError};
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

/// Orders of an ARX structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ArxConfig {
    /// Order of `A` (number of past outputs).
    pub na: usize,
    /// Order of `B` (number of past inputs, ≥ 1).
    pub nb: usize,
    /// Pure delay `d` in samples beyond the one of `B` (default 0).
    #[serde(default)]
    pub delay: usize,
}

impl ArxConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut e = Vec::new();
        if self.nb == 0 {
            e.push(ConfigError::new(
                "nb",
                "must be >= 1 (no input, nothing to control)",
            ));
        }
        e
    }

    /// Number of parameters `na + nb`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.na + self.nb
    }
}

/// Shifts `v` one place towards the end and puts `x` first (no allocation).
fn shift_in(v: &mut [f64], x: f64) {
    if let Some(last) = v.len().checked_sub(1) {
        v.copy_within(0..last, 1);
        v[0] = x;
    }
}

/// Builds `φ(t)` of an ARX structure with `N = na + nb` parameters.
///
/// Call contract: [`ArxRegressor::new`] checks the orders against `N`; each
/// [`ArxRegressor::push`]`(y(t), u(t))` records the samples of time `t`, after which
/// [`ArxRegressor::regressor`] is `φ(t)`. To identify: `φ = regressor()` at `t`, then at `t + 1`
/// `identifier.step(&φ, y(t+1))` and `push(y(t+1), u(t+1))`. No allocation after `new`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArxRegressor<const N: usize> {
    config: ArxConfig,
    y: Vec<f64>,
    u: Vec<f64>,
    pushed: usize,
}

impl<const N: usize> ArxRegressor<N> {
    /// A builder with zero histories, or why the orders do not fit `N`.
    pub fn new(config: &ArxConfig) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        if config.parameters() != N {
            return Err(BuildError::Dimension {
                structure: config.parameters(),
                parameters: N,
            });
        }
        Ok(ArxRegressor {
            config: *config,
            y: vec![0.0; config.na],
            u: vec![0.0; config.delay + config.nb],
            pushed: 0,
        })
    }

    /// Records `y(t)` and `u(t)`.
    pub fn push(&mut self, y: f64, u: f64) {
        shift_in(&mut self.y, y);
        shift_in(&mut self.u, u);
        self.pushed = self.pushed.saturating_add(1);
    }

    /// Every history slot holds a pushed sample (not an initial zero).
    #[must_use]
    pub fn filled(&self) -> bool {
        self.pushed >= self.y.len().max(self.u.len())
    }

    /// Zero histories.
    pub fn reset(&mut self) {
        self.y.fill(0.0);
        self.u.fill(0.0);
        self.pushed = 0;
    }

    /// `φ(t) = [−y(t) … −y(t−na+1), u(t−d) … u(t−d−nb+1)]`.
    #[must_use]
    pub fn regressor(&self) -> SVector<f64, N> {
        let na = self.config.na;
        let d = self.config.delay;
        SVector::from_fn(|i, _| {
            if i < na {
                -self.y[i]
            } else {
                self.u[d + i - na]
            }
        })
    }

    /// `θ` split into `(a, b)`.
    #[must_use]
    pub fn split<'a>(&self, theta: &'a SVector<f64, N>) -> (&'a [f64], &'a [f64]) {
        theta.as_slice().split_at(self.config.na)
    }
}

/// Which noise-model regressor an [`ArmaxRegressor`] builds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ArmaxForm {
    /// Extended least squares: past outputs `y` in the regressor, `θ = [a, b, c]`.
    ExtendedLeastSquares,
    /// Extended output error (XOLOE, study 004): past a-posteriori predictions `ŷ = y − ε`,
    /// `θ = [a, b, h]`, `c_i = h_i + a_i`.
    #[default]
    ExtendedOutputError,
}

/// Orders and form of an ARMAX structure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ArmaxConfig {
    /// Order of `A`.
    pub na: usize,
    /// Order of `B` (≥ 1).
    pub nb: usize,
    /// Order of `C` (or of `H` in the output-error form); ≥ 1, else use ARX.
    pub nc: usize,
    /// Pure delay `d` in samples (default 0).
    #[serde(default)]
    pub delay: usize,
    /// Extended least squares or extended output error (default).
    #[serde(default)]
    pub form: ArmaxForm,
}

impl ArmaxConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut e = Vec::new();
        if self.nb == 0 {
            e.push(ConfigError::new(
                "nb",
                "must be >= 1 (no input, nothing to control)",
            ));
        }
        if self.nc == 0 {
            e.push(ConfigError::new("nc", "must be >= 1 (nc = 0 is ARX)"));
        }
        e
    }

    /// Number of parameters `na + nb + nc`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.na + self.nb + self.nc
    }
}

/// Builds `φ(t)` of an ARMAX structure (ELS or extended output error) with `N = na + nb + nc`.
///
/// Call contract: as [`ArxRegressor`], but [`ArmaxRegressor::push`]`(y(t), u(t), ε(t))` also takes
/// the a-posteriori residual of the update that consumed `y(t)` (the
/// [`AdaptationStep::posterior_error`](super::AdaptationStep::posterior_error); zero before the
/// first update). No allocation after `new`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmaxRegressor<const N: usize> {
    config: ArmaxConfig,
    y: Vec<f64>,
    u: Vec<f64>,
    e: Vec<f64>,
    pushed: usize,
}

impl<const N: usize> ArmaxRegressor<N> {
    /// A builder with zero histories, or why the orders do not fit `N`.
    pub fn new(config: &ArmaxConfig) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        if config.parameters() != N {
            return Err(BuildError::Dimension {
                structure: config.parameters(),
                parameters: N,
            });
        }
        Ok(ArmaxRegressor {
            config: *config,
            y: vec![0.0; config.na],
            u: vec![0.0; config.delay + config.nb],
            e: vec![0.0; config.nc],
            pushed: 0,
        })
    }

    /// Records `y(t)`, `u(t)` and the a-posteriori residual `ε(t)`.
    pub fn push(&mut self, y: f64, u: f64, residual: f64) {
        let out = match self.config.form {
            ArmaxForm::ExtendedLeastSquares => y,
            ArmaxForm::ExtendedOutputError => y - residual,
        };
        shift_in(&mut self.y, out);
        shift_in(&mut self.u, u);
        shift_in(&mut self.e, residual);
        self.pushed = self.pushed.saturating_add(1);
    }

    /// Every history slot holds a pushed sample.
    #[must_use]
    pub fn filled(&self) -> bool {
        self.pushed >= self.y.len().max(self.u.len()).max(self.e.len())
    }

    /// Zero histories.
    pub fn reset(&mut self) {
        self.y.fill(0.0);
        self.u.fill(0.0);
        self.e.fill(0.0);
        self.pushed = 0;
    }

    /// `φ(t) = [−y(t) or −ŷ(t) …, u(t−d) …, ε(t) … ε(t−nc+1)]`.
    #[must_use]
    pub fn regressor(&self) -> SVector<f64, N> {
        let na = self.config.na;
        let nb = self.config.nb;
        let d = self.config.delay;
        SVector::from_fn(|i, _| {
            if i < na {
                -self.y[i]
            } else if i < na + nb {
                self.u[d + i - na]
            } else {
                self.e[i - na - nb]
            }
        })
    }

    /// `θ` split into `(a, b, c or h)`.
    #[must_use]
    pub fn split<'a>(&self, theta: &'a SVector<f64, N>) -> (&'a [f64], &'a [f64], &'a [f64]) {
        let (a, rest) = theta.as_slice().split_at(self.config.na);
        let (b, c) = rest.split_at(self.config.nb);
        (a, b, c)
    }

    /// The noise polynomial coefficient `c_i` (1-based `i ≤ nc`) of `θ`: `θ`'s own entry for ELS,
    /// `h_i + a_i` for extended output error; `None` outside `1..=nc`.
    #[must_use]
    pub fn c_coefficient(&self, theta: &SVector<f64, N>, i: usize) -> Option<f64> {
        let (a, _, h) = self.split(theta);
        let hi = *h.get(i.checked_sub(1)?)?;
        Some(match self.config.form {
            ArmaxForm::ExtendedLeastSquares => hi,
            ArmaxForm::ExtendedOutputError => hi + a.get(i - 1).copied().unwrap_or(0.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arx_regressor_holds_the_delayed_samples() {
        let cfg = ArxConfig {
            na: 2,
            nb: 2,
            delay: 1,
        };
        let mut r = ArxRegressor::<4>::new(&cfg).unwrap();
        for t in 0..5 {
            assert!(!r.filled() || t >= 3);
            r.push(10.0 + t as f64, 100.0 + t as f64);
        }
        // t = 4: [−y(4), −y(3), u(3), u(2)].
        assert_eq!(r.regressor().as_slice(), &[-14.0, -13.0, 103.0, 102.0]);
        assert!(r.filled());
        let th = SVector::<f64, 4>::new(1.0, 2.0, 3.0, 4.0);
        assert_eq!(r.split(&th), (&[1.0, 2.0][..], &[3.0, 4.0][..]));
        r.reset();
        assert_eq!(r.regressor(), SVector::<f64, 4>::zeros());
        assert!(matches!(
            ArxRegressor::<3>::new(&cfg),
            Err(BuildError::Dimension {
                structure: 4,
                parameters: 3
            })
        ));
        assert_eq!(
            ArxConfig {
                na: 1,
                nb: 0,
                delay: 0
            }
            .validate()[0]
                .key,
            "nb"
        );
        assert!(toml::from_str::<ArxConfig>("na = 1\nnb = 1\nnk = 2").is_err());
    }

    #[test]
    fn armax_regressor_uses_residuals_and_predictions() {
        for form in [
            ArmaxForm::ExtendedLeastSquares,
            ArmaxForm::ExtendedOutputError,
        ] {
            let cfg = ArmaxConfig {
                na: 1,
                nb: 1,
                nc: 2,
                delay: 0,
                form,
            };
            let mut r = ArmaxRegressor::<4>::new(&cfg).unwrap();
            r.push(1.0, 2.0, 0.5);
            r.push(3.0, 4.0, 0.25);
            let y = match form {
                ArmaxForm::ExtendedLeastSquares => 3.0,
                ArmaxForm::ExtendedOutputError => 2.75,
            };
            assert_eq!(r.regressor().as_slice(), &[-y, 4.0, 0.25, 0.5]);
            let th = SVector::<f64, 4>::new(-0.5, 1.0, 0.2, 0.1);
            let c1 = r.c_coefficient(&th, 1).unwrap();
            match form {
                ArmaxForm::ExtendedLeastSquares => assert_eq!(c1, 0.2),
                ArmaxForm::ExtendedOutputError => assert!((c1 - (-0.3)).abs() < 1e-15),
            }
            assert_eq!(r.c_coefficient(&th, 2), Some(0.1));
            assert_eq!(r.c_coefficient(&th, 0), None);
            assert_eq!(r.c_coefficient(&th, 3), None);
        }
    }
}
