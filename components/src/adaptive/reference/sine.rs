//! Study 001's sine reference and the first-order reference model, propagated exactly.
//!
//! Why exact: with `r = A sin(ωt)` the reference model `ẋ_m = a_m x_m + b_m r` has a closed-form
//! solution, so `x_m` can be propagated over any interval without truncation error. The tracking
//! error `e = x_m − x` then measures the loop alone, not the integrator of the model it tracks,
//! and a change of the controller's rate (1 ms → 10 ms) does not change the model.
use crate::config::{Checks, ConfigError};
use serde::{Deserialize, Serialize};

fn default_amplitude() -> f64 {
    1.0
}

fn default_frequency() -> f64 {
    1.0
}

/// The reference input `r(t) = amplitude · sin(frequency_rad_s · t)`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    /// Amplitude (default 1).
    #[serde(default = "default_amplitude")]
    pub amplitude: f64,
    /// Angular frequency, rad/s (default 1).
    #[serde(default = "default_frequency")]
    pub frequency_rad_s: f64,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        ReferenceConfig {
            amplitude: default_amplitude(),
            frequency_rad_s: default_frequency(),
        }
    }
}

impl ReferenceConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.finite("amplitude", self.amplitude);
        c.non_negative("frequency_rad_s", self.frequency_rad_s);
        c.finish()
    }

    /// `r(t)`.
    #[must_use]
    pub fn at(&self, t: f64) -> f64 {
        self.amplitude * (self.frequency_rad_s * t).sin()
    }
}

/// `ẋ_m = a_m x_m + b_m r(t)` with `r = A sin(ωt)`, propagated by its closed form:
/// `x_m(t + dt) = x_p(t + dt) + e^{a_m dt} (x_m(t) − x_p(t))` with the particular solution
/// `x_p(t) = C sin ωt + D cos ωt`, `C = −b_m A a_m / (ω² + a_m²)`, `D = −b_m A ω / (ω² + a_m²)`.
///
/// Requires `a_m < 0` (checked by the controller's config), so that `ω² + a_m² > 0`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SineReferenceModel {
    a_m: f64,
    omega: f64,
    c_sin: f64,
    d_cos: f64,
    x_m: f64,
}

impl SineReferenceModel {
    pub(crate) fn new(a_m: f64, b_m: f64, reference: &ReferenceConfig, x_m0: f64) -> Self {
        let (amp, w) = (reference.amplitude, reference.frequency_rad_s);
        let den = w * w + a_m * a_m;
        SineReferenceModel {
            a_m,
            omega: w,
            c_sin: -b_m * amp * a_m / den,
            d_cos: -b_m * amp * w / den,
            x_m: x_m0,
        }
    }

    fn particular(&self, t: f64) -> f64 {
        let (s, c) = (self.omega * t).sin_cos();
        self.c_sin * s + self.d_cos * c
    }

    #[must_use]
    pub(crate) fn state(&self) -> f64 {
        self.x_m
    }

    pub(crate) fn set_state(&mut self, x_m: f64) {
        self.x_m = x_m;
    }

    /// Advances `x_m` from `t` to `t + dt`.
    pub(crate) fn advance(&mut self, t: f64, dt: f64) {
        let xp0 = self.particular(t);
        self.x_m = self.particular(t + dt) + (self.a_m * dt).exp() * (self.x_m - xp0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_an_rk4_solution_of_the_model() {
        // Independent check of the closed form: a fine RK4 of ẋ_m = a_m x_m + b_m A sin(ωt).
        let r = ReferenceConfig {
            amplitude: 2.0,
            frequency_rad_s: 3.0,
        };
        let (a_m, b_m, x0) = (-5.0, 1.5, 0.7);
        let mut m = SineReferenceModel::new(a_m, b_m, &r, x0);
        let f = |x: f64, t: f64| a_m * x + b_m * r.at(t);
        let (mut x, h) = (x0, 1e-4);
        for k in 0..50_000 {
            let t = k as f64 * h;
            let k1 = f(x, t);
            let k2 = f(x + 0.5 * h * k1, t + 0.5 * h);
            let k3 = f(x + 0.5 * h * k2, t + 0.5 * h);
            let k4 = f(x + h * k3, t + h);
            x += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
            m.advance(t, h);
            assert!((m.state() - x).abs() < 1e-12, "t = {t}");
        }
    }

    #[test]
    fn one_long_step_equals_many_short_ones() {
        let r = ReferenceConfig::default();
        let mut a = SineReferenceModel::new(-5.0, 1.0, &r, 0.0);
        let mut b = a.clone();
        a.advance(0.0, 1.0);
        for k in 0..100 {
            b.advance(k as f64 * 0.01, 0.01);
        }
        assert!((a.state() - b.state()).abs() < 1e-13);
    }

    #[test]
    fn validation_names_the_key() {
        let bad = ReferenceConfig {
            amplitude: f64::NAN,
            frequency_rad_s: -1.0,
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["amplitude", "frequency_rad_s"]);
    }
}
