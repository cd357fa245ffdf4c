//! Pseudo-random binary sequence (PRBS) dither from a maximal-length linear feedback shift
//! register.
//!
//! Why a PRBS: study 004 excites each SISO channel with one. A maximal-length sequence of order
//! `n` has period `2ⁿ − 1` bits, is as close to white as a binary signal of that period can be
//! (its periodic autocorrelation is `1` at lag 0 and `−1/(2ⁿ − 1)` elsewhere) and has a fixed
//! amplitude, which a surface deflection budget needs. Holding each bit for `p` samples (the
//! clock period) moves its power to frequencies below `f_s / p`, where the flight dynamics are.
//!
//! Generator: a Fibonacci LFSR over the primitive polynomial of [`PRBS_POLYNOMIALS`] for the
//! order (default 9: `x⁹ + x⁵ + 1`, period 511 bits). The state is `n` bits; each clock the output
//! bit is the low bit, the feedback bit is the parity of the tapped bits (the term `xᵏ` taps bit
//! `n − k`), and the state shifts right with the feedback entering at bit `n − 1`. The output is
//! `+amplitude` for a 1 and `−amplitude` for a 0; the sequence repeats every `(2ⁿ − 1) p`
//! samples. The seed is the initial state (its low `n` bits; it must not be all zero), so a seed
//! fixes the sequence exactly.
use super::BuildError;
use crate::config::{into_result, Checks, ConfigError};
use serde::{Deserialize, Serialize};

/// Primitive (maximal-length) feedback polynomials by order, as the exponents of their terms
/// other than `1`: `(9, &[9, 5])` is `x⁹ + x⁵ + 1`. Orders 2 to 24; every one is tested to have
/// period `2ⁿ − 1`.
pub const PRBS_POLYNOMIALS: [(u32, &[u32]); 23] = [
    (2, &[2, 1]),
    (3, &[3, 2]),
    (4, &[4, 3]),
    (5, &[5, 3]),
    (6, &[6, 5]),
    (7, &[7, 6]),
    (8, &[8, 6, 5, 4]),
    (9, &[9, 5]),
    (10, &[10, 7]),
    (11, &[11, 9]),
    (12, &[12, 11, 10, 4]),
    (13, &[13, 12, 11, 8]),
    (14, &[14, 13, 12, 2]),
    (15, &[15, 14]),
    (16, &[16, 15, 13, 4]),
    (17, &[17, 14]),
    (18, &[18, 11]),
    (19, &[19, 18, 17, 14]),
    (20, &[20, 17]),
    (21, &[21, 19]),
    (22, &[22, 21]),
    (23, &[23, 18]),
    (24, &[24, 23, 22, 17]),
];

fn default_order() -> u32 {
    9
}
fn default_seed() -> u32 {
    1
}
fn default_clock() -> u32 {
    1
}

/// Parameters of a [`Prbs`] generator.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PrbsConfig {
    /// Register length `n` (2 to 24; default 9).
    #[serde(default = "default_order")]
    pub order: u32,
    /// Initial register state (its low `n` bits must not all be zero; default 1).
    #[serde(default = "default_seed")]
    pub seed: u32,
    /// Output amplitude `a` (≥ 0): the output is `±a`.
    pub amplitude: f64,
    /// Samples each bit is held, `p ≥ 1` (default 1).
    #[serde(default = "default_clock")]
    pub clock_period: u32,
}

fn taps_mask(order: u32) -> Option<u32> {
    let (_, exps) = PRBS_POLYNOMIALS.iter().find(|(n, _)| *n == order)?;
    Some(exps.iter().fold(0u32, |m, &k| m | (1 << (order - k))))
}

impl PrbsConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if taps_mask(self.order).is_none() {
            c.fail("order", &format!("must be in 2..=24, got {}", self.order));
        } else if self.seed & low_bits(self.order) == 0 {
            c.fail(
                "seed",
                &format!(
                    "its low {} bits must not all be zero (the register would stay at zero)",
                    self.order
                ),
            );
        }
        c.non_negative("amplitude", self.amplitude);
        if self.clock_period == 0 {
            c.fail("clock_period", "must be >= 1");
        }
        c.finish()
    }

    /// Period of the output in samples, `(2ⁿ − 1) p`.
    #[must_use]
    pub fn period_samples(&self) -> u64 {
        ((1u64 << self.order.min(63)) - 1) * u64::from(self.clock_period)
    }
}

fn low_bits(order: u32) -> u32 {
    if order >= 32 {
        u32::MAX
    } else {
        (1u32 << order) - 1
    }
}

/// A seeded maximal-length PRBS of amplitude `a`, each bit held for `p` samples.
///
/// Call contract: [`Prbs::new`] validates the config; every [`Prbs::next_sample`] returns the
/// next sample (`±a`); [`Prbs::reset`] restarts the sequence from the seed. Deterministic: the
/// same config gives the same sequence. No allocation, no clock.
#[derive(Debug, Clone, PartialEq)]
pub struct Prbs {
    config: PrbsConfig,
    mask: u32,
    state: u32,
    held: u32,
    value: f64,
}

impl Prbs {
    /// A generator at its seed, or every problem of `config`.
    pub fn new(config: &PrbsConfig) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        let mask = taps_mask(config.order).unwrap_or(0);
        let mut p = Prbs {
            config: *config,
            mask,
            state: 0,
            held: 0,
            value: 0.0,
        };
        p.reset();
        Ok(p)
    }

    /// Restarts from the seed.
    pub fn reset(&mut self) {
        self.state = self.config.seed & low_bits(self.config.order);
        self.held = 0;
    }

    /// The register state (the seed right after `new`/`reset`, before the first sample).
    #[must_use]
    pub fn state(&self) -> u32 {
        self.state
    }

    /// Advances the register one bit and returns the bit that left it.
    fn clock(&mut self) -> bool {
        let out = self.state & 1 == 1;
        let feedback = (self.state & self.mask).count_ones() & 1;
        self.state = (self.state >> 1) | (feedback << (self.config.order - 1));
        out
    }

    /// The next sample, `±amplitude`.
    #[must_use]
    pub fn next_sample(&mut self) -> f64 {
        if self.held == 0 {
            let bit = self.clock();
            self.value = if bit {
                self.config.amplitude
            } else {
                -self.config.amplitude
            };
        }
        self.held += 1;
        if self.held == self.config.clock_period {
            self.held = 0;
        }
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(order: u32, seed: u32, clock_period: u32) -> PrbsConfig {
        PrbsConfig {
            order,
            seed,
            amplitude: 1.0,
            clock_period,
        }
    }

    #[test]
    fn every_polynomial_is_maximal_length() {
        for (order, _) in PRBS_POLYNOMIALS {
            let mut p = Prbs::new(&config(order, 1, 1)).unwrap();
            let start = p.state();
            let mut period = 0u64;
            let mut ones = 0u64;
            loop {
                ones += u64::from(p.clock());
                period += 1;
                if p.state() == start {
                    break;
                }
            }
            assert_eq!(period, (1u64 << order) - 1, "order {order}");
            // One more 1 than 0s per period: 2ⁿ⁻¹ ones.
            assert_eq!(ones, 1u64 << (order - 1), "order {order}");
        }
    }

    #[test]
    fn deterministic_for_a_seed_held_for_the_clock_period_and_periodic() {
        let cfg = config(7, 0x5a, 3);
        let mut a = Prbs::new(&cfg).unwrap();
        let mut b = Prbs::new(&cfg).unwrap();
        let n = cfg.period_samples() as usize;
        assert_eq!(n, 127 * 3);
        let seq: Vec<f64> = (0..2 * n).map(|_| a.next_sample()).collect();
        assert!(seq.iter().all(|v| v.abs() == 1.0));
        assert_eq!(seq, (0..2 * n).map(|_| b.next_sample()).collect::<Vec<_>>());
        assert_eq!(seq[..n], seq[n..], "period (2ⁿ − 1) p");
        for k in 0..n / 3 {
            assert!(seq[3 * k] == seq[3 * k + 1] && seq[3 * k] == seq[3 * k + 2]);
        }
        a.reset();
        assert_eq!(a.next_sample(), seq[0]);
        let mut other = Prbs::new(&config(7, 0x33, 3)).unwrap();
        let seq2: Vec<f64> = (0..n).map(|_| other.next_sample()).collect();
        assert_ne!(seq[..n], seq2[..]);

        // Periodic autocorrelation of the bits: 1 at lag 0, −1/(2ⁿ − 1) at every other lag.
        let mut p = Prbs::new(&config(7, 1, 1)).unwrap();
        let bits: Vec<f64> = (0..127).map(|_| p.next_sample()).collect();
        for lag in 1..127 {
            let r: f64 = (0..127).map(|i| bits[i] * bits[(i + lag) % 127]).sum();
            assert_eq!(r, -1.0, "lag {lag}");
        }
    }

    #[test]
    fn validation_names_every_bad_key() {
        let bad = PrbsConfig {
            order: 30,
            seed: 0,
            amplitude: -1.0,
            clock_period: 0,
        };
        let keys: Vec<_> = bad.validate().into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["order", "amplitude", "clock_period"]);
        let zero_seed = config(4, 0x10, 1); // low 4 bits zero
        assert_eq!(zero_seed.validate()[0].key, "seed");
        assert!(Prbs::new(&zero_seed).is_err());
        let c: PrbsConfig = toml::from_str("amplitude = 0.5").unwrap();
        assert_eq!((c.order, c.seed, c.clock_period), (9, 1, 1));
        assert!(toml::from_str::<PrbsConfig>("amplitude = 0.5\npoly = 3").is_err());
    }
}
