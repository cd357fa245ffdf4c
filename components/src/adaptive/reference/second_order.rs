//! Study 000's per-axis second-order handling-qualities model, Eqs. (20)–(23).
use crate::adaptive::common::check_period;
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, zoh, LengthMismatch};
use nalgebra::{DMatrix, Matrix2, Vector2};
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

/// One axis of a [`SecondOrderReferenceModel`]: `ω²`, `2ζω`, its gain, and its zero-order-hold
/// discretisation `(A_d, B_d)` at the controller period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderAxis {
    /// `ω²`.
    pub omega2: f64,
    /// `2ζω`.
    pub two_zeta_omega: f64,
    /// The pilot input's gain.
    pub gain: f64,
    /// `A_d`.
    pub ad: Matrix2<f64>,
    /// `B_d`.
    pub bd: Vector2<f64>,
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

    /// Axis `i` as the model steps it (for `aeroloop design`).
    #[must_use]
    pub fn axis(&self, i: usize) -> Option<SecondOrderAxis> {
        Some(SecondOrderAxis {
            omega2: *self.omega2.get(i)?,
            two_zeta_omega: *self.two_zeta_omega.get(i)?,
            gain: *self.gain.get(i)?,
            ad: *self.ad.get(i)?,
            bd: *self.bd.get(i)?,
        })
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
