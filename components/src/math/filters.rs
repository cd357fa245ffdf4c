//! Low-pass filters in state-space form, discretised exactly (zero-order hold) at construction.
//!
//! - [`FirstOrderLowPass`]: `C(s) = ω_k / (s + ω_k)` (the L1 filter of study 002):
//!   `ẋ = −ω_k x + ω_k u`, `y = x`.
//! - [`SecondOrderLowPass`]: `ω_n² / (s² + 2ζω_n s + ω_n²)` (the handling-qualities model of
//!   study 000): `x = [y, ẏ]`, `ẋ = [[0, 1], [−ω_n², −2ζω_n]] x + [0, ω_n²] u`.
//!
//! Why exact discretisation: the input is held over a control frame, so the ZOH model
//! ([`zoh`]) is the filter itself at the sample instants, whatever the ratio of bandwidth to
//! frame rate; Euler or Tustin would add their own phase and bandwidth error, and the L1 design's
//! delay margin depends on the filter's phase (study 002). The matrices are computed once, in
//! `new`; the state is fixed-size (`f64`, `Vector2`), so `step` is a few multiply-adds and never
//! allocates. [`FilterBank`] holds one filter per channel in a `Vec` sized at construction.
//!
//! Call contract of every filter: `new(…, period)` validates and discretises for that period and
//! starts at rest (`y = 0`); `step(u)` holds `u` over one period and returns `y` at the end of
//! it (`y_{k+1} = C (A_d x_k + B_d u_k)`; the filters are strictly proper, so `u_k` reaches `y`
//! only through the state); `reset(y0)` puts the filter at rest at output `y0`.
use super::{check_len, zoh, FilterError, LengthMismatch};
use nalgebra::{DMatrix, Matrix2, Vector2};

/// A single-input single-output discrete filter with a non-allocating step.
pub trait DiscreteFilter {
    /// Holds `u` over one period; returns the output at the end of it.
    #[must_use]
    fn step(&mut self, u: f64) -> f64;
    /// The current output.
    #[must_use]
    fn output(&self) -> f64;
    /// Puts the filter at rest (steady state) at output `y0`.
    fn reset(&mut self, y0: f64);
}

fn check_frequency(value: f64) -> Result<(), FilterError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(FilterError::InvalidFrequency { value })
    }
}

/// First-order low-pass `ω_k / (s + ω_k)`, unit DC gain, exact under a zero-order hold:
/// `x_{k+1} = a_d x_k + b_d u_k` with `a_d = e^{−ω_k T}`, `b_d = 1 − e^{−ω_k T}`.
///
/// Call contract: see the module docs. `step` does not allocate.
#[derive(Debug, Clone, PartialEq)]
pub struct FirstOrderLowPass {
    ad: f64,
    bd: f64,
    x: f64,
}

impl FirstOrderLowPass {
    /// The filter of bandwidth `bandwidth_rad_s` (ω_k > 0) for the period `period_s` (> 0), at
    /// rest at 0.
    ///
    /// # Errors
    /// [`FilterError::InvalidFrequency`], or [`FilterError::Discretise`] for a bad period.
    pub fn new(bandwidth_rad_s: f64, period_s: f64) -> Result<Self, FilterError> {
        check_frequency(bandwidth_rad_s)?;
        let a = DMatrix::from_element(1, 1, -bandwidth_rad_s);
        let b = DMatrix::from_element(1, 1, bandwidth_rad_s);
        let d = zoh(&a, &b, period_s).map_err(FilterError::Discretise)?;
        Ok(FirstOrderLowPass {
            ad: d.ad[(0, 0)],
            bd: d.bd[(0, 0)],
            x: 0.0,
        })
    }

    /// The discrete coefficients `(a_d, b_d)`.
    #[must_use]
    pub fn coefficients(&self) -> (f64, f64) {
        (self.ad, self.bd)
    }

    /// Holds `u` over one period; returns `y` at the end of it. No allocation.
    #[must_use]
    pub fn step(&mut self, u: f64) -> f64 {
        self.x = self.ad * self.x + self.bd * u;
        self.x
    }

    /// The current output `y = x`.
    #[must_use]
    pub fn output(&self) -> f64 {
        self.x
    }

    /// Puts the filter at rest at output `y0`.
    pub fn reset(&mut self, y0: f64) {
        self.x = y0;
    }
}

impl DiscreteFilter for FirstOrderLowPass {
    fn step(&mut self, u: f64) -> f64 {
        FirstOrderLowPass::step(self, u)
    }
    fn output(&self) -> f64 {
        FirstOrderLowPass::output(self)
    }
    fn reset(&mut self, y0: f64) {
        FirstOrderLowPass::reset(self, y0);
    }
}

/// Second-order low-pass `ω_n² / (s² + 2ζω_n s + ω_n²)`, unit DC gain, state `[y, ẏ]`, exact
/// under a zero-order hold (`A_d`, `B_d` from [`zoh`] at construction).
///
/// Call contract: see the module docs. `step` does not allocate.
#[derive(Debug, Clone, PartialEq)]
pub struct SecondOrderLowPass {
    ad: Matrix2<f64>,
    bd: Vector2<f64>,
    x: Vector2<f64>,
}

impl SecondOrderLowPass {
    /// The filter of natural frequency `natural_frequency_rad_s` (ω_n > 0) and damping ratio
    /// `damping` (ζ > 0) for the period `period_s` (> 0), at rest at 0.
    ///
    /// # Errors
    /// [`FilterError::InvalidFrequency`], [`FilterError::InvalidDamping`], or
    /// [`FilterError::Discretise`] for a bad period.
    pub fn new(
        natural_frequency_rad_s: f64,
        damping: f64,
        period_s: f64,
    ) -> Result<Self, FilterError> {
        check_frequency(natural_frequency_rad_s)?;
        if !(damping.is_finite() && damping > 0.0) {
            return Err(FilterError::InvalidDamping { value: damping });
        }
        let w = natural_frequency_rad_s;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w * w, -2.0 * damping * w]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, w * w]);
        let d = zoh(&a, &b, period_s).map_err(FilterError::Discretise)?;
        Ok(SecondOrderLowPass {
            ad: Matrix2::new(d.ad[(0, 0)], d.ad[(0, 1)], d.ad[(1, 0)], d.ad[(1, 1)]),
            bd: Vector2::new(d.bd[(0, 0)], d.bd[(1, 0)]),
            x: Vector2::zeros(),
        })
    }

    /// The discrete matrices `(A_d, B_d)`.
    #[must_use]
    pub fn matrices(&self) -> (Matrix2<f64>, Vector2<f64>) {
        (self.ad, self.bd)
    }

    /// Holds `u` over one period; returns `y` at the end of it. No allocation.
    #[must_use]
    pub fn step(&mut self, u: f64) -> f64 {
        self.x = self.ad * self.x + self.bd * u;
        self.x[0]
    }

    /// The current output `y`.
    #[must_use]
    pub fn output(&self) -> f64 {
        self.x[0]
    }

    /// The current output rate `ẏ`.
    #[must_use]
    pub fn rate(&self) -> f64 {
        self.x[1]
    }

    /// Puts the filter at rest at output `y0` (`ẏ = 0`).
    pub fn reset(&mut self, y0: f64) {
        self.x = Vector2::new(y0, 0.0);
    }
}

impl DiscreteFilter for SecondOrderLowPass {
    fn step(&mut self, u: f64) -> f64 {
        SecondOrderLowPass::step(self, u)
    }
    fn output(&self) -> f64 {
        SecondOrderLowPass::output(self)
    }
    fn reset(&mut self, y0: f64) {
        SecondOrderLowPass::reset(self, y0);
    }
}

/// One filter per channel (e.g. one per axis), stepped together from slices.
///
/// Call contract: built from its channels (sized once); [`FilterBank::step`] reads
/// `u.len() == y.len() == len()` values and writes the outputs, without allocating.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterBank<F> {
    channels: Vec<F>,
}

impl<F: DiscreteFilter> FilterBank<F> {
    /// A bank of these channels.
    #[must_use]
    pub fn new(channels: Vec<F>) -> Self {
        FilterBank { channels }
    }

    /// The number of channels.
    #[must_use]
    pub fn len(&self) -> usize {
        self.channels.len()
    }

    /// Whether the bank has no channel.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }

    /// The channels.
    #[must_use]
    pub fn channels(&self) -> &[F] {
        &self.channels
    }

    /// Steps every channel `i` with `u[i]`, writing its output to `y[i]`. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `u` or `y` is not `len()` long (nothing is stepped).
    pub fn step(&mut self, u: &[f64], y: &mut [f64]) -> Result<(), LengthMismatch> {
        check_len("input", self.channels.len(), u.len())?;
        check_len("output", self.channels.len(), y.len())?;
        for ((f, &ui), yi) in self.channels.iter_mut().zip(u).zip(y.iter_mut()) {
            *yi = f.step(ui);
        }
        Ok(())
    }

    /// Puts every channel at rest at 0.
    pub fn reset(&mut self) {
        for f in &mut self.channels {
            f.reset(0.0);
        }
    }
}
