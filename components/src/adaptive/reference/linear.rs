//! The general linear reference model `ẋ_m = A_m x_m + B_m r` (study 000 Eq. (3)).
use crate::adaptive::common::{check_period, checked_matrix, checked_square, Rows};
use crate::config::{Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, spectral_abscissa, zoh, LengthMismatch};
use nalgebra::{DMatrix, DVector, DVectorView};
use serde::{Deserialize, Serialize};

/// The general reference model `ẋ_m = A_m x_m + B_m r` (study 000 Eq. (3)).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinearReferenceConfig {
    /// `A_m` (`n × n`, rows), Hurwitz: every eigenvalue has a negative real part.
    pub a_m: Rows,
    /// `B_m` (`n × r`, rows).
    pub b_m: Rows,
    /// Initial state `x_m(0)` (`n` entries; default zero).
    #[serde(default)]
    pub x_m0: Option<Vec<f64>>,
}

impl LinearReferenceConfig {
    /// Every problem of this config (empty when valid): shapes, finiteness, and a non-Hurwitz
    /// `A_m` (key `"a_m"`, with the largest real part found).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        self.matrices(&mut c);
        c.finish()
    }

    fn matrices(&self, c: &mut Checks) -> Option<(DMatrix<f64>, DMatrix<f64>, DVector<f64>)> {
        let a = checked_square(c, "a_m", &self.a_m);
        let n = a.as_ref().map(DMatrix::nrows);
        let b = checked_matrix(c, "b_m", &self.b_m, (n, None), "as many rows as a_m");
        let a = a.filter(|a| {
            let abscissa = spectral_abscissa(a);
            let ok = abscissa < 0.0;
            if !ok {
                c.fail(
                    "a_m",
                    &format!(
                        "must be Hurwitz (every eigenvalue with real part < 0); the largest real part is {abscissa}"
                    ),
                );
            }
            ok
        });
        let x0 = match (&self.x_m0, n) {
            (Some(x0), Some(n)) if x0.len() != n => {
                c.fail(
                    "x_m0",
                    &format!("must have {n} entries like a_m, got {}", x0.len()),
                );
                None
            }
            (Some(x0), _) if x0.iter().any(|v| !v.is_finite()) => {
                c.fail("x_m0", "must be finite");
                None
            }
            (Some(x0), _) => Some(DVector::from_column_slice(x0)),
            (None, n) => Some(DVector::zeros(n.unwrap_or(0))),
        };
        Some((a?, b?, x0?))
    }
}

/// One sample of the general model at `t_k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearReferenceSample<'a> {
    /// `x_m(t_k)`.
    pub state: &'a [f64],
    /// `ẋ_m(t_k) = A_m x_m + B_m r_k`.
    pub derivative: &'a [f64],
}

/// The general reference model `ẋ_m = A_m x_m + B_m r`, exact under a zero-order hold.
///
/// Call contract: see the module docs. `step(r)` takes the `r` inputs of `B_m`.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearReferenceModel {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    ad: DMatrix<f64>,
    bd: DMatrix<f64>,
    x0: DVector<f64>,
    x: DVector<f64>,
    sample: DVector<f64>,
    derivative: DVector<f64>,
}

impl LinearReferenceModel {
    /// The model at `x_m0`, discretised for `period_s`, or every problem of `config` and
    /// `period_s`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key.
    pub fn new(config: &LinearReferenceConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let mut c = Checks::default();
        let parts = config.matrices(&mut c);
        check_period(&mut c, "period_s", period_s);
        let errors = c.finish();
        let Some((a, b, x0)) = parts.filter(|_| errors.is_empty()) else {
            return Err(InvalidConfig { errors });
        };
        let d = zoh(&a, &b, period_s).map_err(|e| InvalidConfig {
            errors: vec![ConfigError::new(
                "a_m",
                format!("cannot be discretised: {e}"),
            )],
        })?;
        let n = a.nrows();
        Ok(LinearReferenceModel {
            a,
            b,
            ad: d.ad,
            bd: d.bd,
            x: x0.clone(),
            x0,
            sample: DVector::zeros(n),
            derivative: DVector::zeros(n),
        })
    }

    /// `(A_m, B_m)` as configured (for `aeroloop design`).
    #[must_use]
    pub fn continuous(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        (&self.a, &self.b)
    }

    /// The model stepping with the sampled map `(A_d, B_d)` given instead of its own zero-order
    /// hold (a loop whose sampled behaviour is not the hold of its continuous one: LQR with a
    /// forward-Euler integrator); the continuous pair still gives the derivative. `None` when the
    /// shapes are not the model's.
    #[must_use]
    pub fn with_sampled_map(mut self, ad: DMatrix<f64>, bd: DMatrix<f64>) -> Option<Self> {
        if ad.shape() != self.ad.shape() || bd.shape() != self.bd.shape() {
            return None;
        }
        self.ad = ad;
        self.bd = bd;
        Some(self)
    }

    /// `(A_d, B_d)`, the sampled map the model steps with: its zero-order hold, or the map given
    /// to [`LinearReferenceModel::with_sampled_map`].
    #[must_use]
    pub fn discrete(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        (&self.ad, &self.bd)
    }

    /// The order `n` of the model.
    #[must_use]
    pub fn order(&self) -> usize {
        self.x.len()
    }

    /// The number of inputs `r`.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }

    /// Returns `x_m(t_k)` and `ẋ_m(t_k)` for the input `r` and advances to `t_{k+1}` with `r`
    /// held. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `r` is not `inputs()` long (nothing changes).
    pub fn step(&mut self, r: &[f64]) -> Result<LinearReferenceSample<'_>, LengthMismatch> {
        check_len("r", self.inputs(), r.len())?;
        let r = DVectorView::from_slice(r, r.len());
        self.sample.copy_from(&self.x);
        self.derivative.gemv(1.0, &self.a, &self.sample, 0.0);
        self.derivative.gemv(1.0, &self.b, &r, 1.0);
        self.x.gemv(1.0, &self.ad, &self.sample, 0.0);
        self.x.gemv(1.0, &self.bd, &r, 1.0);
        Ok(LinearReferenceSample {
            state: self.sample.as_slice(),
            derivative: self.derivative.as_slice(),
        })
    }

    /// The current state (`x_m(t_{k+1})` after a step).
    #[must_use]
    pub fn state(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// Back to `x_m0`.
    pub fn reset(&mut self) {
        self.x.copy_from(&self.x0);
    }
}
