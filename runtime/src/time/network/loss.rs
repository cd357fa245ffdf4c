//! Loss models: independent (Bernoulli) loss and bursty loss on a Gilbert–Elliott channel.
//!
//! The Gilbert–Elliott channel is a two-state Markov chain stepped once per frame sent: in the
//! good state a frame is lost with probability `loss_good`, in the bad state with `loss_bad`;
//! after each frame the channel goes from good to bad with probability `p_good_to_bad` and from
//! bad to good with `p_bad_to_good` (the standard four-parameter form; netem's `gemodel p r 1-h
//! 1-k` names the same numbers by their complements). The chain stays in the bad state for
//! 1/`p_bad_to_good` frames on average, and in the long run loses
//! `π_G·loss_good + π_B·loss_bad` of the frames, with `π_B = p_good_to_bad / (p_good_to_bad +
//! p_bad_to_good)` and `π_G = 1 − π_B`. The chain starts in the good state.
use super::config::{check_probability, LinkConfigError};
use super::generator::{Generator, Purpose};
use serde::{Deserialize, Serialize};

fn one() -> f64 {
    1.0
}

/// A loss model as configured (`{ kind = "bernoulli", p = 0.01 }`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum LossSpec {
    /// No loss (what a scheduled change gives to end a lossy period).
    #[default]
    None,
    /// Each frame lost independently with probability `p`.
    Bernoulli {
        /// Loss probability, in [0, 1].
        p: f64,
    },
    /// The two-state Gilbert–Elliott channel.
    GilbertElliott {
        /// Probability of going from the good to the bad state after a frame, in [0, 1].
        p_good_to_bad: f64,
        /// Probability of going from the bad to the good state after a frame, in [0, 1].
        p_bad_to_good: f64,
        /// Loss probability in the good state, in [0, 1]; default 0.
        #[serde(default)]
        loss_good: f64,
        /// Loss probability in the bad state, in [0, 1]; default 1.
        #[serde(default = "one")]
        loss_bad: f64,
    },
}

impl LossSpec {
    /// Value checks, keys relative to the model's table.
    pub(super) fn validate(&self) -> Vec<LinkConfigError> {
        let mut out = Vec::new();
        match self {
            LossSpec::None => {}
            LossSpec::Bernoulli { p } => check_probability(&mut out, "p", *p),
            LossSpec::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                check_probability(&mut out, "p_good_to_bad", *p_good_to_bad);
                check_probability(&mut out, "p_bad_to_good", *p_bad_to_good);
                check_probability(&mut out, "loss_good", *loss_good);
                check_probability(&mut out, "loss_bad", *loss_bad);
            }
        }
        out
    }
}

/// The state a loss model keeps between frames: the Gilbert–Elliott channel's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) struct LossChannel {
    bad: bool,
}

impl LossChannel {
    /// Whether `model` loses the producer's frame `frame`, moving the channel on by one frame.
    /// A change of model keeps the channel's state.
    pub(super) fn lost(&mut self, model: &LossSpec, g: &Generator, frame: u64) -> bool {
        match *model {
            LossSpec::None => false,
            LossSpec::Bernoulli { p } => g.uniform(frame, Purpose::Loss) < p,
            LossSpec::GilbertElliott {
                p_good_to_bad,
                p_bad_to_good,
                loss_good,
                loss_bad,
            } => {
                let h = if self.bad { loss_bad } else { loss_good };
                let lost = g.uniform(frame, Purpose::Loss) < h;
                let u = g.uniform(frame, Purpose::Transition);
                self.bad = if self.bad {
                    u >= p_bad_to_good
                } else {
                    u < p_good_to_bad
                };
                lost
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn losses(model: LossSpec, n: u64) -> Vec<bool> {
        let g = Generator::new(21, 4);
        let mut ch = LossChannel::default();
        (0..n).map(|f| ch.lost(&model, &g, f)).collect()
    }

    fn rate(x: &[bool]) -> f64 {
        x.iter().filter(|l| **l).count() as f64 / x.len() as f64
    }

    #[test]
    fn bernoulli_loses_its_share() {
        let n = 50_000;
        let p = 0.1;
        let r = rate(&losses(LossSpec::Bernoulli { p }, n));
        assert!(
            (r - p).abs() < 5.0 * (p * (1.0 - p) / n as f64).sqrt(),
            "{r}"
        );
        assert_eq!(rate(&losses(LossSpec::Bernoulli { p: 0.0 }, 100)), 0.0);
        assert_eq!(rate(&losses(LossSpec::Bernoulli { p: 1.0 }, 100)), 1.0);
        assert_eq!(rate(&losses(LossSpec::None, 100)), 0.0);
    }

    /// The standard error of the mean of n values of a two-state Markov chain whose values have
    /// variance `var` and whose states decorrelate at λ = 1 − p − r per step:
    /// √(var/n · (1 + λ)/(1 − λ)).
    fn markov_se(var: f64, p: f64, r: f64, n: usize) -> f64 {
        let lambda = 1.0 - p - r;
        (var / n as f64 * (1.0 + lambda) / (1.0 - lambda)).sqrt()
    }

    #[test]
    fn gilbert_elliott_stationary_loss_rate() {
        let (p, r, k, h) = (0.02, 0.2, 0.01, 0.7);
        let n = 50_000;
        let x = losses(
            LossSpec::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                loss_good: k,
                loss_bad: h,
            },
            n as u64,
        );
        let pi_b = p / (p + r);
        let expected = (1.0 - pi_b) * k + pi_b * h;
        // The losses inherit the chain's correlation: the Markov bound on the standard error,
        // with the variance of a loss indicator of that rate.
        let se = markov_se(expected * (1.0 - expected), p, r, n);
        let seen = rate(&x);
        assert!(
            (seen - expected).abs() < 5.0 * se,
            "{seen}, expected {expected} ± {se}"
        );
    }

    #[test]
    fn gilbert_elliott_bursts_last_one_over_r() {
        // Lossless good state, lossy bad state: a burst of losses is a stay in the bad state,
        // geometric with mean 1/r (standard deviation √(1 − r)/r per burst).
        let (p, r) = (0.05, 0.25);
        let x = losses(
            LossSpec::GilbertElliott {
                p_good_to_bad: p,
                p_bad_to_good: r,
                loss_good: 0.0,
                loss_bad: 1.0,
            },
            50_000,
        );
        let mut bursts = Vec::new();
        let mut run = 0u32;
        for &lost in &x {
            if lost {
                run += 1;
            } else if run > 0 {
                bursts.push(f64::from(run));
                run = 0;
            }
        }
        let b = bursts.len() as f64;
        let mean = bursts.iter().sum::<f64>() / b;
        let se = (1.0 - r).sqrt() / r / b.sqrt();
        assert!((mean - 1.0 / r).abs() < 5.0 * se, "{mean} over {b} bursts");
        // And the share of frames lost is π_B.
        let pi_b = p / (p + r);
        let se = markov_se(pi_b * (1.0 - pi_b), p, r, x.len());
        assert!((rate(&x) - pi_b).abs() < 5.0 * se);
    }
}
