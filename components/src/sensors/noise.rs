//! Seeded pseudo-random numbers: SplitMix64 (seeding), xoshiro256** (the stream) and Box–Muller
//! (unit normal deviates).
//!
//! Why written here rather than taken from `rand`: sensor noise must be bit-for-bit reproducible
//! from a seed across versions and platforms, for years of archived runs. `rand`'s `StdRng` is
//! explicitly not value-stable across releases, and `rand_distr`'s normal sampler (ziggurat) may
//! change too; the algorithms below are each a dozen lines, public-domain reference designs
//! (Vigna; Blackman & Vigna, 2018) with published test vectors, so pinning them ourselves is
//! cheaper than pinning a crate. (Had we taken a crate, `rand_xoshiro` is the well-kept one.)

/// SplitMix64 (Steele, Lea & Flood 2014): a 64-bit state stepped by the golden-ratio increment
/// and finalised by a mix. Used only to expand a seed into xoshiro state, as its authors advise.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    /// A generator from `seed` (any value, zero included).
    #[must_use]
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The next 64 random bits.
    #[must_use]
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
}

/// xoshiro256** (Blackman & Vigna 2018): 256 bits of state, period 2²⁵⁶ − 1, passes BigCrush.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Xoshiro256StarStar {
    s: [u64; 4],
}

impl Xoshiro256StarStar {
    /// A generator with its state drawn from SplitMix64 seeded with `seed` (never all zero).
    #[must_use]
    pub fn seed_from_u64(seed: u64) -> Self {
        let mut sm = SplitMix64::new(seed);
        Xoshiro256StarStar {
            s: [sm.next_u64(), sm.next_u64(), sm.next_u64(), sm.next_u64()],
        }
    }

    /// A generator with the given raw state (for test vectors); an all-zero state is replaced by
    /// the state of `seed_from_u64(0)`, since it would only ever produce zeros.
    #[must_use]
    pub fn from_state(s: [u64; 4]) -> Self {
        if s == [0; 4] {
            Self::seed_from_u64(0)
        } else {
            Xoshiro256StarStar { s }
        }
    }

    /// The next 64 random bits.
    #[must_use]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let result = s[1].wrapping_mul(5).rotate_left(7).wrapping_mul(9);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        result
    }

    /// A uniform deviate in `[0, 1)` with 53 random bits.
    #[must_use]
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
}

/// Unit normal deviates by the Box–Muller transform over [`Xoshiro256StarStar`]; each pair of
/// uniforms gives two deviates, the second kept for the next call.
///
/// Call contract: [`GaussianNoise::new`] seeds the stream; each [`GaussianNoise::next`] returns
/// the next deviate of the stream (a pure function of the seed and the number of calls);
/// [`GaussianNoise::reset`] rewinds to the start. No allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianNoise {
    seed: u64,
    rng: Xoshiro256StarStar,
    spare: Option<f64>,
}

impl GaussianNoise {
    /// The stream for `seed`.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        GaussianNoise {
            seed,
            rng: Xoshiro256StarStar::seed_from_u64(seed),
            spare: None,
        }
    }

    /// Back to the start of the stream.
    pub fn reset(&mut self) {
        *self = Self::new(self.seed);
    }

    /// The next N(0, 1) deviate.
    #[must_use]
    #[allow(clippy::should_implement_trait)] // Not an iterator: the stream never ends.
    pub fn next(&mut self) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        // u1 in (0, 1], so ln(u1) is finite.
        let u1 = 1.0 - self.rng.next_f64();
        let u2 = self.rng.next_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        let (s, c) = (std::f64::consts::TAU * u2).sin_cos();
        self.spare = Some(r * s);
        r * c
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splitmix64_matches_the_reference_vector() {
        // The published first outputs for seed 1234567 (Rosetta Code, "Pseudo-random
        // numbers/Splitmix64").
        let mut sm = SplitMix64::new(1_234_567);
        let got: Vec<u64> = (0..5).map(|_| sm.next_u64()).collect();
        assert_eq!(
            got,
            [
                6_457_827_717_110_365_317,
                3_203_168_211_198_807_973,
                9_817_491_932_198_370_423,
                4_593_380_528_125_082_431,
                16_408_922_859_458_223_821,
            ]
        );
    }

    #[test]
    fn xoshiro_matches_the_reference_algorithm() {
        // From state [1, 2, 3, 4]: rotl(2·5, 7)·9 = 11520, then 0 (worked by hand from the
        // reference C code), then the values the reference implementation prints.
        let mut x = Xoshiro256StarStar::from_state([1, 2, 3, 4]);
        let got: Vec<u64> = (0..4).map(|_| x.next_u64()).collect();
        assert_eq!(got, [11_520, 0, 1_509_978_240, 1_215_971_899_390_074_240]);
    }

    #[test]
    fn uniforms_lie_in_the_unit_interval() {
        let mut x = Xoshiro256StarStar::seed_from_u64(7);
        assert!((0..10_000)
            .map(|_| x.next_f64())
            .all(|u| (0.0..1.0).contains(&u)));
    }
}
