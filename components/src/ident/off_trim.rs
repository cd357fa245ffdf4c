//! Off-trim handling: identify deviations from a trim estimate, not totals.
//!
//! Why: study 004 found that RLS on the total input and output of the nonlinear F-16 took minutes
//! to converge and off-trim values took seconds — a linear model `A y = B u` has no constant
//! term, so with totals the estimator spends its information explaining the operating point.
//! [`OffTrim`] subtracts a trim estimate: fixed (the trim the flight condition was entered with),
//! or **slowly updated** by a first-order low-pass `trim ← trim + (1 − e^{−dt/τ}) (x − trim)`, so
//! that it follows slow drifts of the operating point (fuel burn, a re-trim after a failure) while
//! a dither much faster than `τ` stays in the deviation. Which one is set by `time_constant_s`.
//! The deviation of a sample is taken with the trim *before* that sample updates it, so that a
//! sample never explains itself.
use super::BuildError;
use crate::config::{into_result, Checks, ConfigError};
use serde::{Deserialize, Serialize};

/// Parameters of an [`OffTrim`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OffTrimConfig {
    /// The initial (or fixed) trim value.
    pub trim: f64,
    /// Time constant `τ` (> 0, s) of the trim low-pass; absent: the trim stays fixed.
    #[serde(default)]
    pub time_constant_s: Option<f64>,
}

impl OffTrimConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.finite("trim", self.trim);
        if let Some(tau) = self.time_constant_s {
            c.positive("time_constant_s", tau);
        }
        c.finish()
    }
}

/// The deviation of a signal from its trim estimate.
///
/// Call contract: [`OffTrim::new`] validates the config; [`OffTrim::step`]`(dt, x)` returns
/// `x − trim` and then, with a time constant, moves the trim towards `x` over `dt ≥ 0`. A
/// non-finite `x` or `dt` returns NaN and leaves the trim unchanged. [`OffTrim::reset`] returns to
/// the configured trim. No allocation, no clock.
#[derive(Debug, Clone, PartialEq)]
pub struct OffTrim {
    config: OffTrimConfig,
    trim: f64,
}

impl OffTrim {
    /// An off-trim filter at the configured trim, or every problem of `config`.
    pub fn new(config: &OffTrimConfig) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        Ok(OffTrim {
            config: *config,
            trim: config.trim,
        })
    }

    /// The current trim estimate.
    #[must_use]
    pub fn trim(&self) -> f64 {
        self.trim
    }

    /// Replaces the trim estimate (e.g. from a trim map after a flight-condition change);
    /// non-finite values are ignored.
    pub fn set_trim(&mut self, trim: f64) {
        if trim.is_finite() {
            self.trim = trim;
        }
    }

    /// Back to the configured trim.
    pub fn reset(&mut self) {
        self.trim = self.config.trim;
    }

    /// `x − trim` with the trim before this sample; then the trim update over `dt`.
    #[must_use]
    pub fn step(&mut self, dt: f64, x: f64) -> f64 {
        if !x.is_finite() || !dt.is_finite() || dt < 0.0 {
            return f64::NAN;
        }
        let deviation = x - self.trim;
        if let Some(tau) = self.config.time_constant_s {
            self.trim += -(-dt / tau).exp_m1() * deviation;
        }
        deviation
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_trim_subtracts_and_slow_trim_follows() {
        let mut fixed = OffTrim::new(&OffTrimConfig {
            trim: 2.0,
            time_constant_s: None,
        })
        .unwrap();
        assert_eq!(fixed.step(0.01, 2.5), 0.5);
        assert_eq!(fixed.trim(), 2.0);
        assert!(fixed.step(0.01, f64::NAN).is_nan());

        // A step of the operating point from 0 to 1, τ = 1 s: after 1 s the trim is 1 − e⁻¹,
        // while a ±0.1 dither at 50 Hz (period 0.02 s ≪ τ) stays in the deviation.
        let mut slow = OffTrim::new(&OffTrimConfig {
            trim: 0.0,
            time_constant_s: Some(1.0),
        })
        .unwrap();
        let dt = 0.001;
        let mut max_dev_late: f64 = 0.0;
        for k in 0..10_000 {
            let dither = if (k / 10) % 2 == 0 { 0.1 } else { -0.1 };
            let d = slow.step(dt, 1.0 + dither);
            if k == 999 {
                assert!((slow.trim() - (1.0 - (-1.0f64).exp())).abs() < 0.01);
            }
            if k > 9000 {
                max_dev_late = max_dev_late.max(d.abs());
            }
        }
        assert!((slow.trim() - 1.0).abs() < 1e-3, "trim {}", slow.trim());
        assert!(
            (max_dev_late - 0.1).abs() < 2e-3,
            "dither kept: {max_dev_late}"
        );
        slow.reset();
        assert_eq!(slow.trim(), 0.0);
        let bad = OffTrimConfig {
            trim: f64::NAN,
            time_constant_s: Some(0.0),
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["trim", "time_constant_s"]);
    }
}
