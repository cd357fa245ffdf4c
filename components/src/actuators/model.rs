//! The linear part of an actuator: a delay line and up to four states, exact under ZOH.
//!
//! Why exact and not RK4: every model here is linear time-invariant with a command held over the
//! frame, so `x_{k+1} = A_d x_k + B_d w_k` (matrices from [`crate::math::zoh`] at construction) is
//! the exact solution at any step size, and a step costs one 4×4 product. A fractional delay
//! `d = (m + f)·dt` is exact too: the delayed command switches once inside the frame, at `f·dt`,
//! so the frame is integrated as two sub-intervals with their own precomputed matrices.
use super::config::{delay_split, ActuatorModelConfig, SecondOrderSection};
use super::MAX_DELAY_SAMPLES;
use crate::config::ConfigError;
use crate::math::zoh;
use nalgebra::DMatrix;

/// Largest model order.
const N: usize = 4;

/// `x ← A_d x + B_d w` for one interval.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Zoh4 {
    ad: [[f64; N]; N],
    bd: [f64; N],
}

impl Zoh4 {
    fn apply(&self, x: &mut [f64; N], w: f64, n: usize) {
        let mut y = [0.0; N];
        for ((yi, row), b) in y.iter_mut().zip(&self.ad).zip(&self.bd).take(n) {
            *yi = b * w
                + row
                    .iter()
                    .zip(x.iter())
                    .take(n)
                    .map(|(a, xj)| a * xj)
                    .sum::<f64>();
        }
        *x = y;
    }
}

/// The matrices of one bandwidth scale: the whole frame, and the two parts of a frame split by a
/// fractional delay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Discrete {
    full: Zoh4,
    first: Zoh4,
    second: Zoh4,
}

/// Continuous `(A, B)` of the model with every bandwidth multiplied by `scale`.
fn continuous(model: &ActuatorModelConfig, scale: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let section = |s: &SecondOrderSection| {
        let w = s.omega_n_rad_s * scale;
        (w * w, 2.0 * s.zeta * w)
    };
    match model {
        ActuatorModelConfig::FirstOrder { lambda_per_s, .. } => {
            let l = lambda_per_s * scale;
            (
                DMatrix::from_element(1, 1, -l),
                DMatrix::from_element(1, 1, l),
            )
        }
        ActuatorModelConfig::SecondOrder {
            omega_n_rad_s,
            zeta,
            ..
        } => {
            let (w2, c) = section(&SecondOrderSection {
                omega_n_rad_s: *omega_n_rad_s,
                zeta: *zeta,
            });
            (
                DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -w2, -c]),
                DMatrix::from_row_slice(2, 1, &[0.0, w2]),
            )
        }
        ActuatorModelConfig::FourthOrder {
            section1, section2, ..
        } => {
            let (a2, a1) = section(section1);
            let (b2, b1) = section(section2);
            #[rustfmt::skip]
            let a = DMatrix::from_row_slice(4, 4, &[
                0.0, 1.0, 0.0, 0.0,
                -a2, -a1, 0.0, 0.0,
                0.0, 0.0, 0.0, 1.0,
                b2, 0.0, -b2, -b1,
            ]);
            (a, DMatrix::from_row_slice(4, 1, &[0.0, a2, 0.0, 0.0]))
        }
    }
}

fn to_fixed(a: &DMatrix<f64>, b: &DMatrix<f64>, period: f64) -> Result<Zoh4, ConfigError> {
    let d = zoh(a, b, period)
        .map_err(|e| ConfigError::new("model", format!("cannot be discretised: {e}")))?;
    let mut out = Zoh4 {
        ad: [[0.0; N]; N],
        bd: [0.0; N],
    };
    for i in 0..a.nrows() {
        for j in 0..a.ncols() {
            out.ad[i][j] = d.ad[(i, j)];
        }
        out.bd[i] = d.bd[(i, 0)];
    }
    Ok(out)
}

/// The linear actuator: delay line, state, precomputed matrices.
///
/// Call contract: built once for a frame period `dt` from a *validated* model; `step` pushes the
/// command held over the next frame, advances the state by exactly one frame with the matrices of
/// the chosen bandwidth scale and returns the new output. No allocation, no clock.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct LinearModel {
    n: usize,
    /// Index of the output (position) state; `output + 1` is its rate for second-order outputs.
    output: usize,
    second_order_output: bool,
    x: [f64; N],
    ring: [f64; MAX_DELAY_SAMPLES],
    /// Slots of the ring in use: `m + 2`.
    ring_len: usize,
    /// Slot of the newest command.
    head: usize,
    whole: usize,
    fraction: f64,
}

impl LinearModel {
    /// The model at rest at `u0`, and its matrices for each bandwidth scale in `scales`
    /// (`scales[0]` is normally 1).
    pub(crate) fn new(
        model: &ActuatorModelConfig,
        dt: f64,
        u0: f64,
        scales: &[f64],
        out: &mut [Discrete],
    ) -> Result<Self, ConfigError> {
        let (whole, fraction) = delay_split(model.delay_s(), dt);
        if whole + 2 > MAX_DELAY_SAMPLES {
            return Err(ConfigError::new(
                "model.delay_s",
                "does not fit the delay buffer",
            ));
        }
        for (scale, slot) in scales.iter().zip(out.iter_mut()) {
            let (a, b) = continuous(model, *scale);
            let full = to_fixed(&a, &b, dt)?;
            let (first, second) = if fraction > 0.0 {
                (
                    to_fixed(&a, &b, fraction * dt)?,
                    to_fixed(&a, &b, (1.0 - fraction) * dt)?,
                )
            } else {
                (full, full)
            };
            *slot = Discrete {
                full,
                first,
                second,
            };
        }
        let (n, output, second_order_output) = match model {
            ActuatorModelConfig::FirstOrder { .. } => (1, 0, false),
            ActuatorModelConfig::SecondOrder { .. } => (2, 0, true),
            ActuatorModelConfig::FourthOrder { .. } => (4, 2, true),
        };
        let mut m = LinearModel {
            n,
            output,
            second_order_output,
            x: [0.0; N],
            ring: [0.0; MAX_DELAY_SAMPLES],
            ring_len: whole + 2,
            head: 0,
            whole,
            fraction,
        };
        m.reset(u0);
        Ok(m)
    }

    /// A zero placeholder for matrix slots no failure uses (never applied).
    pub(crate) fn placeholder() -> Discrete {
        let z = Zoh4 {
            ad: [[0.0; N]; N],
            bd: [0.0; N],
        };
        Discrete {
            full: z,
            first: z,
            second: z,
        }
    }

    /// At rest at `u0`, with a delay line full of `u0`.
    pub(crate) fn reset(&mut self, u0: f64) {
        self.x = [0.0; N];
        match self.n {
            1 => self.x[0] = u0,
            2 => self.x[0] = u0,
            _ => {
                self.x[0] = u0;
                self.x[2] = u0;
            }
        }
        self.ring = [u0; MAX_DELAY_SAMPLES];
        self.head = 0;
    }

    /// The command `k` frames ago (0: the newest).
    fn past(&self, k: usize) -> f64 {
        self.ring[(self.head + self.ring_len - k) % self.ring_len]
    }

    /// Records the command held over the next frame (without advancing the dynamics).
    pub(crate) fn push(&mut self, u_c: f64) {
        self.head = (self.head + 1) % self.ring_len;
        self.ring[self.head] = u_c;
    }

    /// Records `u_c` and advances one frame with `d`; returns the output.
    pub(crate) fn step(&mut self, u_c: f64, d: &Discrete) -> f64 {
        self.push(u_c);
        let new = self.past(self.whole);
        if self.fraction > 0.0 {
            let old = self.past(self.whole + 1);
            d.first.apply(&mut self.x, old, self.n);
            d.second.apply(&mut self.x, new, self.n);
        } else {
            d.full.apply(&mut self.x, new, self.n);
        }
        self.x[self.output]
    }

    /// The output state's rate (`ẏ` for second-order outputs; `None` for first order).
    pub(crate) fn output_rate(&self) -> Option<f64> {
        self.second_order_output.then(|| self.x[self.output + 1])
    }

    /// Overwrites the output state (and its rate, for second-order outputs) after a limiter or a
    /// failure moved the surface: the model continues from where the surface really is.
    pub(crate) fn set_output(&mut self, y: f64, rate: f64) {
        self.x[self.output] = y;
        if self.second_order_output {
            self.x[self.output + 1] = rate;
        }
    }
}
