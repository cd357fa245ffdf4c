//! The link models' randomness: a counter-based generator keyed by (seed, link, frame, stream).
//!
//! Why counter-based: every random number a link uses is a pure function of where it is used —
//! the run's seed, the link, the producer's frame and what the number is for (a delay, a loss
//! decision, ...). The scheduler and the in-process runner, or a run that models one link more,
//! therefore draw the same numbers for the same frame whatever else they drew before; a stateful
//! generator shared by the links would make every link's delays depend on the order the others
//! were stepped in. The alternative, one sequential generator per link, was rejected for that
//! reason too: a lost frame (which draws no delay in some models) would shift every later draw.
//!
//! The numbers come from ChaCha8 (a stream cipher, so distinct keys, streams and positions give
//! independent-looking sequences): the key is made of the seed and the link index, the cipher's
//! stream selects the purpose, and the word position selects the frame. Each (frame, purpose)
//! owns [`WORDS_PER_FRAME`] words, far more than any draw consumes (a rejection sampler loops a
//! few times at most), so one frame's draws never run into the next one's.
use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// 32-bit words of the cipher's output reserved for one (frame, purpose).
pub(super) const WORDS_PER_FRAME: u128 = 1 << 16;

/// What a random number is for: each purpose has a stream of its own.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// The unknown (random) part of a frame's delay.
    Delay = 1,
    /// Whether the loss model drops the frame.
    Loss = 2,
    /// The Gilbert–Elliott channel's transition after the frame.
    Transition = 3,
    /// Whether the frame is duplicated.
    Duplicate = 4,
    /// The unknown part of the duplicate's delay (its own draw).
    DuplicateDelay = 5,
}

/// The generator of one link of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Generator {
    key: [u8; 32],
}

/// Separates the link models' keys from any other use of the run's seed.
const DOMAIN: [u8; 16] = *b"aeroloop-link-v1";

impl Generator {
    /// The generator of link `link` (its index in the run's link table) for the run's `seed`.
    #[must_use]
    pub fn new(seed: u64, link: u64) -> Self {
        let mut key = [0u8; 32];
        key[..8].copy_from_slice(&seed.to_le_bytes());
        key[8..16].copy_from_slice(&link.to_le_bytes());
        key[16..].copy_from_slice(&DOMAIN);
        Generator { key }
    }

    /// The random source for `purpose` at the producer's frame `frame`: the same numbers every
    /// time it is asked for. Building it costs one cipher block; nothing is allocated.
    #[must_use]
    pub fn at(&self, frame: u64, purpose: Purpose) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::from_seed(self.key);
        rng.set_stream(purpose as u64);
        rng.set_word_pos(u128::from(frame) * WORDS_PER_FRAME);
        rng
    }

    /// A uniform number in [0, 1) for `purpose` at `frame`.
    #[must_use]
    pub fn uniform(&self, frame: u64, purpose: Purpose) -> f64 {
        use rand::Rng as _;
        self.at(frame, purpose).random::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_depend_on_seed_link_frame_and_purpose_only() {
        let g = Generator::new(7, 2);
        let a = g.uniform(1000, Purpose::Delay);
        // Asking again, after other draws, gives the same number.
        let _ = g.uniform(3, Purpose::Loss);
        assert_eq!(g.uniform(1000, Purpose::Delay), a);
        assert_eq!(Generator::new(7, 2).uniform(1000, Purpose::Delay), a);
        // Any other coordinate gives another number.
        for other in [
            Generator::new(8, 2).uniform(1000, Purpose::Delay),
            Generator::new(7, 3).uniform(1000, Purpose::Delay),
            g.uniform(1001, Purpose::Delay),
            g.uniform(1000, Purpose::Loss),
        ] {
            assert_ne!(other, a);
        }
    }

    #[test]
    fn uniforms_are_uniform_and_independent_across_frames() {
        // Mean 1/2 and variance 1/12 of U[0,1), and no correlation between consecutive frames,
        // each within five standard errors of n draws.
        let g = Generator::new(1, 0);
        let n = 20_000;
        let u: Vec<f64> = (0..n).map(|f| g.uniform(f, Purpose::Loss)).collect();
        let nf = n as f64;
        let mean = u.iter().sum::<f64>() / nf;
        let var = u.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / nf;
        assert!(
            (mean - 0.5).abs() < 5.0 * (1.0 / 12.0 / nf).sqrt(),
            "{mean}"
        );
        // Var of the sample variance of U: (μ4 − σ⁴)/n with μ4 = 1/80, σ⁴ = 1/144.
        let sd_var = ((1.0 / 80.0 - 1.0 / 144.0) / nf).sqrt();
        assert!((var - 1.0 / 12.0).abs() < 5.0 * sd_var, "{var}");
        let cov = u
            .windows(2)
            .map(|w| (w[0] - mean) * (w[1] - mean))
            .sum::<f64>()
            / (nf - 1.0);
        assert!(
            (cov / var).abs() < 5.0 / nf.sqrt(),
            "lag-1 correlation {}",
            cov / var
        );
    }
}
