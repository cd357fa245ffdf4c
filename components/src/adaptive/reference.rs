//! Reference models: what the inner loop should make the aircraft do.
//!
//! - [`SecondOrderReferenceModel`]: study 000's handling-qualities model, Eqs. (20)–(22), one
//!   second-order system per axis, `(s² + 2ζω s + ω²) y_m = g δ` (bank, pitch, sideslip from
//!   lateral stick, longitudinal stick, pedal). The inner loop tracks rates, so the model
//!   delivers the angle `y_m`, the rate `x_m = ẏ_m` (Eq. (23): `p_m = φ̇_m`, `q_m = θ̇_m`) and the
//!   acceleration `ẋ_m = ÿ_m` that the PI/DI baseline feeds forward (Eq. (24)). Study 000's yaw
//!   axis has `r_m = −β̇_m`; put that sign into the axis gain `g`.
//! - [`LinearReferenceModel`]: a general `ẋ_m = A_m x_m + B_m r` (study 000 Eq. (3)); its
//!   validation refuses a non-Hurwitz `A_m`.
//!
//! Why exact discretisation: the pilot input is held over a control frame, so the zero-order-hold
//! model ([`crate::math::zoh`], computed once in `new`) *is* the continuous model at the sample
//! instants; the tracking error then measures the loop, not an integrator of the model.
//!
//! Call contract of both models: `new(config, period_s)` validates and discretises for that
//! period and starts at the initial state; `step(input)` returns the sample at the current
//! instant `t_k` (state, and its derivative with `input` applied) and leaves the state at
//! `t_{k+1} = t_k + period_s` (input held); `reset()` returns to the initial state. `step` does
//! not allocate; it fails only on an input of the wrong length (nothing changes then).
use super::{check_period, checked_matrix, checked_square, Rows};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, spectral_abscissa, zoh, LengthMismatch};
use nalgebra::{DMatrix, DVector, DVectorView, Matrix2, Vector2};
use serde::{Deserialize, Serialize};

/// One axis of the second-order model: `(s² + 2ζω s + ω²) y_m = g δ`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SecondOrderAxisConfig {
    /// Natural frequency `ω` (> 0), rad/s (study 001's GTM: 2.0, 1.5, 1.0 for p, q, r).
    pub omega_rad_s: f64,
    /// Damping ratio `ζ` (> 0; study 001: `1/√2`).
    pub zeta: f64,
    /// Input gain `g` (finite; negative for the yaw axis's `r_m = −β̇_m`).
    pub gain: f64,
}

/// The per-axis second-order reference model of study 000, Eqs. (20)–(23).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SecondOrderReferenceConfig {
    /// One entry per axis (at least one), in the order of the rate vector `x`.
    pub axes: Vec<SecondOrderAxisConfig>,
}

impl SecondOrderReferenceConfig {
    /// Every problem of this config (empty when valid); keys `axes[i].omega_rad_s`...
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if self.axes.is_empty() {
            c.fail("axes", "must list at least one axis");
        }
        for (i, a) in self.axes.iter().enumerate() {
            c.positive(&format!("axes[{i}].omega_rad_s"), a.omega_rad_s);
            c.positive(&format!("axes[{i}].zeta"), a.zeta);
            c.finite(&format!("axes[{i}].gain"), a.gain);
        }
        c.finish()
    }

    /// The proportional gains study 000 pairs with this model, `K_p = diag(2ζω)`.
    #[must_use]
    pub fn k_p(&self) -> Vec<f64> {
        self.axes
            .iter()
            .map(|a| 2.0 * a.zeta * a.omega_rad_s)
            .collect()
    }

    /// The integral gains study 000 pairs with this model, `K_i = diag(ω²)`.
    #[must_use]
    pub fn k_i(&self) -> Vec<f64> {
        self.axes.iter().map(|a| a.omega_rad_s.powi(2)).collect()
    }
}

/// One sample of the second-order model at `t_k`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderSample<'a> {
    /// The angles `y_m` (bank, pitch, sideslip...).
    pub position: &'a [f64],
    /// The reference rates `x_m = ẏ_m`.
    pub rate: &'a [f64],
    /// The reference accelerations `ẋ_m = ÿ_m = −ω² y_m − 2ζω ẏ_m + g δ`.
    pub acceleration: &'a [f64],
}

/// Study 000's per-axis handling-qualities model (Eqs. (20)–(23)), exact under a zero-order hold.
///
/// Call contract: see the module docs. `step(δ)` takes one pilot input per axis.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrderReferenceModel {
    ad: Vec<Matrix2<f64>>,
    bd: Vec<Vector2<f64>>,
    omega2: Vec<f64>,
    two_zeta_omega: Vec<f64>,
    gain: Vec<f64>,
    state: Vec<Vector2<f64>>,
    position: Vec<f64>,
    rate: Vec<f64>,
    acceleration: Vec<f64>,
}

impl SecondOrderReferenceModel {
    /// The model at rest, discretised for `period_s`, or every problem of `config` (and
    /// `period_s`, key `"period_s"`).
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key.
    pub fn new(config: &SecondOrderReferenceConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let mut errors = config.validate();
        let mut c = Checks::default();
        check_period(&mut c, "period_s", period_s);
        errors.extend(c.finish());
        into_result(errors)?;
        let k = config.axes.len();
        let mut model = SecondOrderReferenceModel {
            ad: Vec::with_capacity(k),
            bd: Vec::with_capacity(k),
            omega2: Vec::with_capacity(k),
            two_zeta_omega: Vec::with_capacity(k),
            gain: Vec::with_capacity(k),
            state: vec![Vector2::zeros(); k],
            position: vec![0.0; k],
            rate: vec![0.0; k],
            acceleration: vec![0.0; k],
        };
        for (i, axis) in config.axes.iter().enumerate() {
            let w2 = axis.omega_rad_s * axis.omega_rad_s;
            let tzw = 2.0 * axis.zeta * axis.omega_rad_s;
            let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w2, -tzw]);
            let b = DMatrix::from_row_slice(2, 1, &[0.0, axis.gain]);
            let d = zoh(&a, &b, period_s).map_err(|e| InvalidConfig {
                errors: vec![ConfigError::new(
                    format!("axes[{i}]"),
                    format!("cannot be discretised: {e}"),
                )],
            })?;
            model.ad.push(Matrix2::new(
                d.ad[(0, 0)],
                d.ad[(0, 1)],
                d.ad[(1, 0)],
                d.ad[(1, 1)],
            ));
            model.bd.push(Vector2::new(d.bd[(0, 0)], d.bd[(1, 0)]));
            model.omega2.push(w2);
            model.two_zeta_omega.push(tzw);
            model.gain.push(axis.gain);
        }
        Ok(model)
    }

    /// The number of axes.
    #[must_use]
    pub fn axes(&self) -> usize {
        self.state.len()
    }

    /// Returns the sample at `t_k` with the pilot input `delta` (one per axis) and advances the
    /// state to `t_{k+1}` with `delta` held. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `delta` is not one per axis (nothing changes).
    pub fn step(&mut self, delta: &[f64]) -> Result<SecondOrderSample<'_>, LengthMismatch> {
        check_len("delta", self.axes(), delta.len())?;
        for (i, &d) in delta.iter().enumerate() {
            let s = self.state[i];
            self.position[i] = s[0];
            self.rate[i] = s[1];
            self.acceleration[i] =
                -self.omega2[i] * s[0] - self.two_zeta_omega[i] * s[1] + self.gain[i] * d;
            self.state[i] = self.ad[i] * s + self.bd[i] * d;
        }
        Ok(SecondOrderSample {
            position: &self.position,
            rate: &self.rate,
            acceleration: &self.acceleration,
        })
    }

    /// Back to rest (`y_m = ẏ_m = 0` on every axis).
    pub fn reset(&mut self) {
        self.state.iter_mut().for_each(|s| *s = Vector2::zeros());
    }
}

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
