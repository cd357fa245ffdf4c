//! The study-001 scalar plant, integrated with fixed-step RK4.
//!
//! Why in `linear`: it is the first-order member of the family, `ẋ = (a + θ*) x + b u + v(t)` —
//! linear in the state with a matched uncertainty, like [`super::LinearPlant`] — kept as its
//! own small core because study 001's benchmark is written for exactly this scalar form (and its
//! disturbance `v(t)` is a known sine).
//!
//! Why RK4 rather than an exact discretisation: the plant is linear today, but plants are where
//! nonlinear models arrive next (aircraft dynamics), and the disturbance `v(t)` is time-varying
//! within a frame. A fixed-step RK4 with the input held over the frame handles both, costs four
//! derivative evaluations, and its error (order dt⁴) is far below everything the studies measure.
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use serde::{Deserialize, Serialize};

/// Parameters of the scalar plant `ẋ = a x + b u + θ* x + v(t)`, `v(t) = A_v sin(ω_v t)`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScalarPlantConfig {
    /// Nominal state coefficient `a`.
    pub a: f64,
    /// Input coefficient `b` (nonzero).
    pub b: f64,
    /// The unknown (to the controller) uncertainty `θ*`, entering as `θ* x`.
    pub theta_star: f64,
    /// Initial state `x(0)`.
    #[serde(default)]
    pub x0: f64,
    /// Disturbance amplitude `A_v`.
    #[serde(default)]
    pub disturbance_amplitude: f64,
    /// Disturbance frequency `ω_v`, rad/s.
    #[serde(default)]
    pub disturbance_frequency_rad_s: f64,
}

impl ScalarPlantConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.finite("a", self.a);
        c.nonzero("b", self.b);
        c.finite("theta_star", self.theta_star);
        c.finite("x0", self.x0);
        c.finite("disturbance_amplitude", self.disturbance_amplitude);
        c.finite(
            "disturbance_frequency_rad_s",
            self.disturbance_frequency_rad_s,
        );
        c.finish()
    }
}

/// The scalar plant of study 001: `ẋ = a x + b u + θ* x + v(t)`, `v(t) = A_v sin(ω_v t)`.
///
/// Call contract:
/// - [`ScalarPlant::new`] validates the config and starts at `x = x0`.
/// - [`ScalarPlant::step`]`(t, dt, u)` integrates over `[t, t + dt]` with `u` held (zero-order
///   hold), `v` evaluated at the RK4 stage times `t, t + dt/2, t + dt`, and returns `x(t + dt)`.
///   Any `dt ≥ 0` is accepted (`dt = 0` returns the state unchanged); the caller keeps `t`
///   consistent from call to call. Pure arithmetic: no allocation, no clock.
/// - [`ScalarPlant::reset`] returns to `x0`.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarPlant {
    alpha: f64,
    b: f64,
    amplitude: f64,
    omega: f64,
    x0: f64,
    x: f64,
}

impl ScalarPlant {
    /// A plant at `x0`, or every problem of `config`.
    pub fn new(config: &ScalarPlantConfig) -> Result<Self, InvalidConfig> {
        into_result(config.validate())?;
        Ok(ScalarPlant {
            alpha: config.a + config.theta_star,
            b: config.b,
            amplitude: config.disturbance_amplitude,
            omega: config.disturbance_frequency_rad_s,
            x0: config.x0,
            x: config.x0,
        })
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> f64 {
        self.x
    }

    /// Back to the initial state.
    pub fn reset(&mut self) {
        self.x = self.x0;
    }

    fn derivative(&self, x: f64, u: f64, t: f64) -> f64 {
        self.alpha * x + self.b * u + self.amplitude * (self.omega * t).sin()
    }

    /// Integrates over `[t, t + dt]` with `u` held and returns `x(t + dt)`.
    #[must_use]
    pub fn step(&mut self, t: f64, dt: f64, u: f64) -> f64 {
        let x = self.x;
        let h = 0.5 * dt;
        let k1 = self.derivative(x, u, t);
        let k2 = self.derivative(x + h * k1, u, t + h);
        let k3 = self.derivative(x + h * k2, u, t + h);
        let k4 = self.derivative(x + dt * k3, u, t + dt);
        self.x = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        self.x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> ScalarPlantConfig {
        ScalarPlantConfig {
            a: -1.0,
            b: 1.0,
            theta_star: 0.1,
            x0: 0.5,
            disturbance_amplitude: 0.05,
            disturbance_frequency_rad_s: 10.0,
        }
    }

    /// Closed form of `ẋ = α x + b u + A sin(ω t)` from `x(0) = x0` with `u` constant:
    /// `x(t) = x_p(t) + e^{α t} (x0 − x_p(0))`, `x_p = −b u/α + C sin ωt + D cos ωt`,
    /// `C = −A α/(ω² + α²)`, `D = −A ω/(ω² + α²)`.
    fn exact(c: &ScalarPlantConfig, u: f64, t: f64) -> f64 {
        let alpha = c.a + c.theta_star;
        let (amp, w) = (c.disturbance_amplitude, c.disturbance_frequency_rad_s);
        let den = w * w + alpha * alpha;
        let (cs, dc) = (-amp * alpha / den, -amp * w / den);
        let xp = |t: f64| -c.b * u / alpha + cs * (w * t).sin() + dc * (w * t).cos();
        xp(t) + (alpha * t).exp() * (c.x0 - xp(0.0))
    }

    /// Max error against the closed form over `[0, t_end]` at step `dt`.
    fn max_error(c: &ScalarPlantConfig, u: f64, dt: f64, t_end: f64) -> f64 {
        let mut p = ScalarPlant::new(c).unwrap();
        let n = (t_end / dt).round() as usize;
        (0..n)
            .map(|k| {
                let t = k as f64 * dt;
                (p.step(t, dt, u) - exact(c, u, t + dt)).abs()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn constant_input_matches_the_closed_form() {
        let c = ScalarPlantConfig {
            disturbance_amplitude: 0.0,
            ..config()
        };
        assert!(max_error(&c, 2.0, 1e-3, 10.0) < 1e-12);
    }

    #[test]
    fn sine_forcing_matches_the_closed_form_at_fourth_order() {
        // A strong, fast forcing so that the truncation error stands well above rounding.
        let c = ScalarPlantConfig {
            disturbance_amplitude: 5.0,
            disturbance_frequency_rad_s: 20.0,
            ..config()
        };
        let coarse = max_error(&c, 1.0, 0.02, 5.0);
        let fine = max_error(&c, 1.0, 0.01, 5.0);
        assert!(fine < 1e-5, "fine error {fine}");
        // Halving dt divides a fourth-order method's error by about 2⁴ = 16.
        let ratio = coarse / fine;
        assert!((13.0..19.0).contains(&ratio), "error ratio {ratio}");
        // The study's own disturbance at 1 ms: nothing left to see.
        assert!(max_error(&config(), 1.0, 1e-3, 10.0) < 1e-12);
    }

    #[test]
    fn zero_dt_and_reset_keep_the_state() {
        let mut p = ScalarPlant::new(&config()).unwrap();
        assert_eq!(p.step(1.0, 0.0, 3.0), 0.5);
        let _ = p.step(1.0, 0.1, 3.0);
        assert_ne!(p.state(), 0.5);
        p.reset();
        assert_eq!(p.state(), 0.5);
    }

    #[test]
    fn validation_names_every_bad_key() {
        let bad = ScalarPlantConfig {
            a: f64::NAN,
            b: 0.0,
            theta_star: f64::INFINITY,
            x0: f64::NAN,
            disturbance_amplitude: f64::NAN,
            disturbance_frequency_rad_s: f64::NEG_INFINITY,
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(
            keys,
            [
                "a",
                "b",
                "theta_star",
                "x0",
                "disturbance_amplitude",
                "disturbance_frequency_rad_s"
            ]
        );
        assert!(config().validate().is_empty());
        let err = ScalarPlant::new(&bad).unwrap_err();
        assert_eq!(err.errors.len(), 6);
    }

    #[test]
    fn config_parses_with_defaults_and_rejects_unknown_keys() {
        let c: ScalarPlantConfig = toml::from_str("a = -1.0\nb = 1.0\ntheta_star = 0.1").unwrap();
        assert_eq!((c.x0, c.disturbance_amplitude), (0.0, 0.0));
        assert!(
            toml::from_str::<ScalarPlantConfig>("a = 1.0\nb = 1.0\ntheta_star = 0.0\nc = 1.0")
                .is_err()
        );
    }
}
