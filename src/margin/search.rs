//! The search for the largest stable delay, in whole base ticks: a bracket between the largest
//! delay found stable and the smallest found unstable, narrowed by multisection — each round
//! tries as many delays inside the bracket as there are workers for it, so a round on `n` cores
//! cuts the bracket `n + 1`-fold where bisection would halve it.
//!
//! Stability is assumed to be monotone in the delay (stable below the margin, unstable above it);
//! where a round contradicts that, the smallest unstable delay wins and the stable side is the
//! largest stable delay below it, so the search still ends on an adjacent stable/unstable pair.

/// The bracket of one search, in base ticks of added delay.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bracket {
    /// The largest delay found stable (0 is checked before the search starts).
    pub stable: u64,
    /// The smallest delay found unstable, if any yet.
    pub unstable: Option<u64>,
    /// The largest delay the search may try.
    pub max: u64,
}

impl Bracket {
    /// A search up to `max` ticks, with no added delay known stable.
    #[must_use]
    pub fn new(max: u64) -> Self {
        Bracket {
            stable: 0,
            unstable: None,
            max,
        }
    }

    /// Whether the margin is found: an adjacent stable/unstable pair, or stable up to `max`.
    #[must_use]
    pub fn done(&self) -> bool {
        match self.unstable {
            Some(u) => u <= self.stable + 1,
            None => self.stable >= self.max,
        }
    }

    /// The delays to try next, at most `n` (≥ 1), spread evenly inside the bracket. While
    /// nothing is unstable yet, the first is `max` itself: a loop stable at the largest delay
    /// asked for is done in one round.
    #[must_use]
    pub fn points(&self, n: usize) -> Vec<u64> {
        if self.done() {
            return Vec::new();
        }
        let n = n.max(1) as u64;
        let lo = self.stable;
        let hi = self.unstable.unwrap_or(self.max + 1);
        let mut v = Vec::new();
        if self.unstable.is_none() {
            v.push(self.max);
        }
        let gap = hi - lo; // ≥ 2 when not done
        let count = (n - v.len() as u64).min(gap - 1);
        for i in 1..=count {
            let p = lo + (i * gap) / (count + 1);
            if p > lo && p < hi && !v.contains(&p) {
                v.push(p);
            }
        }
        v.sort_unstable();
        v
    }

    /// Takes a round's results: `(delay, stable)`.
    pub fn update(&mut self, results: &[(u64, bool)]) {
        if let Some(u) = results.iter().filter(|(_, s)| !s).map(|(d, _)| *d).min() {
            self.unstable = Some(self.unstable.map_or(u, |old| old.min(u)));
        }
        let below = self.unstable.unwrap_or(u64::MAX);
        if let Some(s) = results
            .iter()
            .filter(|(d, s)| *s && *d < below)
            .map(|(d, _)| *d)
            .max()
        {
            self.stable = self.stable.max(s);
        }
        // A result that contradicts monotonicity may leave an old stable delay above the new
        // unstable one: the stable side is then the largest known below it, at least 0.
        if self.stable >= below {
            self.stable = results
                .iter()
                .filter(|(d, s)| *s && *d < below)
                .map(|(d, _)| *d)
                .max()
                .unwrap_or(0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Searches with `workers` points per round against a loop whose margin is `margin` ticks.
    fn search(margin: u64, max: u64, workers: usize) -> (Bracket, usize) {
        let mut b = Bracket::new(max);
        let mut rounds = 0;
        while !b.done() {
            let points = b.points(workers);
            assert!(!points.is_empty() && points.len() <= workers, "{points:?}");
            let results: Vec<(u64, bool)> = points.iter().map(|d| (*d, *d <= margin)).collect();
            b.update(&results);
            rounds += 1;
            assert!(rounds < 100, "no progress: {b:?}");
        }
        (b, rounds)
    }

    #[test]
    fn finds_the_adjacent_pair_around_every_margin() {
        for workers in [1, 2, 3, 8] {
            for margin in [0, 1, 7, 499, 998, 999] {
                let (b, _) = search(margin, 1000, workers);
                assert_eq!(b.stable, margin, "workers {workers}");
                assert_eq!(b.unstable, Some(margin + 1), "workers {workers}");
            }
            let (b, rounds) = search(5000, 1000, workers);
            assert_eq!((b.stable, b.unstable, rounds), (1000, None, 1));
        }
    }

    #[test]
    fn more_workers_take_fewer_rounds() {
        let (_, one) = search(377, 1000, 1);
        let (_, four) = search(377, 1000, 4);
        assert!(
            one >= 10,
            "bisection over 1000 ticks takes about log2(1000) rounds: {one}"
        );
        assert!(four < one, "multisection {four} vs bisection {one}");
    }

    #[test]
    fn a_contradicting_result_still_ends_on_an_adjacent_pair() {
        let mut b = Bracket::new(100);
        b.update(&[(100, false), (60, true)]);
        // 30 unstable although 60 was stable: the smallest unstable wins.
        b.update(&[(30, false)]);
        assert_eq!((b.stable, b.unstable), (0, Some(30)));
        while !b.done() {
            let r: Vec<(u64, bool)> = b.points(2).iter().map(|d| (*d, *d <= 20)).collect();
            b.update(&r);
        }
        assert_eq!((b.stable, b.unstable), (20, Some(21)));
    }
}
