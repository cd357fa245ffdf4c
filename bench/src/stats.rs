//! Latency statistics: an HDR histogram per measurement, percentiles from every sample.
//!
//! Why a histogram and not a sorted vector of samples: rounds are merged (a cell's result is the
//! sum of all its rounds), and an HDR histogram merges by addition, keeps its size bounded however
//! many samples arrive, and gives every percentile with a known relative error (3 significant
//! digits: a value is stored within 0.1 %, at 1 ns resolution at the bottom). It auto-resizes, so
//! no sample is ever clipped.
//!
//! **Nothing is filtered out.** The only samples not recorded are the warm-up iterations, which
//! the [`Recorder`] drops before recording and counts, so every result says how many there were.
//! Outliers stay in: p99.9 and max are what they are.
use hdrhistogram::Histogram;
use serde::Serialize;

/// Significant digits of every histogram (values kept within 0.1 %).
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// A histogram's problem: a value it could not hold or a merge of incompatible histograms.
#[derive(Debug, thiserror::Error)]
pub enum StatsError {
    /// hdrhistogram refused a value.
    #[error("the histogram refused {value} ns")]
    Record {
        /// The value.
        value: u64,
        /// hdrhistogram's error.
        #[source]
        source: hdrhistogram::RecordError,
    },
    /// hdrhistogram refused to add one histogram to another.
    #[error("histograms cannot be merged")]
    Merge(#[source] hdrhistogram::AdditionError),
}

/// Records one measurement's samples (nanoseconds): the first `warmup` samples are counted and
/// dropped, every later one is recorded.
#[derive(Debug, Clone)]
pub struct Recorder {
    warmup: u64,
    seen: u64,
    hist: Histogram<u64>,
}

impl Recorder {
    /// A recorder that drops the first `warmup` samples.
    #[must_use]
    pub fn new(warmup: u64) -> Self {
        Recorder {
            warmup,
            seen: 0,
            hist: empty_histogram(),
        }
    }

    /// Offers one sample: dropped while warming up, recorded afterwards.
    pub fn record(&mut self, ns: u64) -> Result<(), StatsError> {
        self.seen += 1;
        if self.seen <= self.warmup {
            return Ok(());
        }
        self.hist
            .record(ns)
            .map_err(|source| StatsError::Record { value: ns, source })
    }

    /// Offers every sample of `samples`, in order.
    pub fn record_all(&mut self, samples: &[u64]) -> Result<(), StatsError> {
        samples.iter().try_for_each(|&ns| self.record(ns))
    }

    /// Warm-up samples dropped so far.
    #[must_use]
    pub fn warmup_dropped(&self) -> u64 {
        self.seen.min(self.warmup)
    }

    /// The recorded histogram.
    #[must_use]
    pub fn histogram(&self) -> &Histogram<u64> {
        &self.hist
    }

    /// The summary of what was recorded.
    #[must_use]
    pub fn summary(&self) -> Summary {
        Summary::of(&self.hist, self.warmup_dropped())
    }
}

/// The sum of several recorders' histograms (a cell's rounds).
#[derive(Debug, Clone)]
pub struct Merged {
    hist: Histogram<u64>,
    warmup: u64,
}

impl Default for Merged {
    fn default() -> Self {
        Merged {
            hist: empty_histogram(),
            warmup: 0,
        }
    }
}

impl Merged {
    /// Adds a recorder's samples and warm-up count.
    pub fn add(&mut self, r: &Recorder) -> Result<(), StatsError> {
        self.hist.add(&r.hist).map_err(StatsError::Merge)?;
        self.warmup += r.warmup_dropped();
        Ok(())
    }

    /// The summary of every sample added.
    #[must_use]
    pub fn summary(&self) -> Summary {
        Summary::of(&self.hist, self.warmup)
    }
}

fn empty_histogram() -> Histogram<u64> {
    // Auto-resizing from 1 ns: a new value never fails for being large. `new` only fails for
    // significant digits outside 0..=5.
    Histogram::new(SIGNIFICANT_DIGITS).expect("3 significant digits are valid")
}

/// Percentiles, max and count of a histogram, in nanoseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Summary {
    /// Samples recorded.
    pub count: u64,
    /// Warm-up samples dropped before recording.
    pub warmup: u64,
    /// Smallest sample.
    pub min_ns: u64,
    /// Median.
    pub p50_ns: u64,
    /// 90th percentile.
    pub p90_ns: u64,
    /// 99th percentile.
    pub p99_ns: u64,
    /// 99.9th percentile.
    pub p999_ns: u64,
    /// Largest sample.
    pub max_ns: u64,
    /// Mean.
    pub mean_ns: f64,
}

impl Summary {
    fn of(h: &Histogram<u64>, warmup: u64) -> Self {
        let empty = h.is_empty();
        let q = |q: f64| if empty { 0 } else { h.value_at_quantile(q) };
        Summary {
            count: h.len(),
            warmup,
            min_ns: if empty { 0 } else { h.min() },
            p50_ns: q(0.5),
            p90_ns: q(0.9),
            p99_ns: q(0.99),
            p999_ns: q(0.999),
            max_ns: if empty { 0 } else { h.max() },
            mean_ns: if empty { 0.0 } else { h.mean() },
        }
    }

    /// The same figures divided by `parts` (a round trip's one-way share, a pipeline's per hop);
    /// count and warm-up unchanged.
    #[must_use]
    pub fn per(&self, parts: u64) -> Summary {
        let d = |v: u64| v / parts.max(1);
        Summary {
            count: self.count,
            warmup: self.warmup,
            min_ns: d(self.min_ns),
            p50_ns: d(self.p50_ns),
            p90_ns: d(self.p90_ns),
            p99_ns: d(self.p99_ns),
            p999_ns: d(self.p999_ns),
            max_ns: d(self.max_ns),
            mean_ns: self.mean_ns / parts.max(1) as f64,
        }
    }
}

/// The median of `v` (the mean of the middle two for an even count; NaN when empty): the one
/// the benches quote over their rounds.
#[must_use]
pub fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_of_odd_even_and_empty_rounds() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
    }

    /// Whether `got` is `want` within the histogram's 0.1 % precision.
    fn close(got: u64, want: u64) -> bool {
        got.abs_diff(want) as f64 <= want as f64 * 1e-3 + 1.0
    }

    /// Records `samples` after `warmup` warm-up samples and returns the summary.
    fn check(warmup: u64, warm: &[u64], samples: &[u64]) -> Summary {
        let mut r = Recorder::new(warmup);
        r.record_all(warm).unwrap();
        r.record_all(samples).unwrap();
        r.summary()
    }

    #[test]
    fn a_constant_delay_gives_a_single_bucket() {
        let s = check(0, &[], &[5_000; 1_000]);
        assert_eq!(s.count, 1_000);
        for v in [s.min_ns, s.p50_ns, s.p90_ns, s.p99_ns, s.p999_ns, s.max_ns] {
            assert!(close(v, 5_000), "{v} is not 5000 ns: {s:?}");
        }
        let mut r = Recorder::new(0);
        r.record_all(&[5_000; 1_000]).unwrap();
        let h = r.histogram();
        assert_eq!(h.count_at(5_000), 1_000);
        assert_eq!(
            h.iter_recorded().count(),
            1,
            "one bucket holds every sample"
        );
    }

    #[test]
    fn a_uniform_distribution_gives_its_percentiles() {
        let samples: Vec<u64> = (1..=100_000).collect();
        let s = check(0, &[], &samples);
        assert_eq!(s.count, 100_000);
        assert!(close(s.min_ns, 1));
        assert!(close(s.p50_ns, 50_000), "{s:?}");
        assert!(close(s.p90_ns, 90_000), "{s:?}");
        assert!(close(s.p99_ns, 99_000), "{s:?}");
        assert!(close(s.p999_ns, 99_900), "{s:?}");
        assert!(close(s.max_ns, 100_000), "{s:?}");
        assert!((s.mean_ns - 50_000.5).abs() < 50.0, "{s:?}");
    }

    #[test]
    fn a_rare_outlier_stays_in_the_tail() {
        let mut samples = vec![1_000; 9_990];
        samples.extend([1_000_000; 10]);
        let s = check(0, &[], &samples);
        assert!(close(s.p99_ns, 1_000));
        assert!(close(s.max_ns, 1_000_000), "nothing is filtered out: {s:?}");
        assert!(
            close(s.p999_ns, 1_000),
            "10 in 10,000 is exactly the 0.1 % tail"
        );
        samples.push(1_000_000);
        assert!(close(check(0, &[], &samples).p999_ns, 1_000_000));
    }

    #[test]
    fn warm_up_is_dropped_and_counted() {
        let s = check(3, &[9_000_000, 8_000_000, 7_000_000], &[2_000; 10]);
        assert_eq!(s.count, 10);
        assert_eq!(s.warmup, 3);
        assert!(close(s.max_ns, 2_000), "warm-up must not reach max: {s:?}");

        let mut short = Recorder::new(5);
        short.record_all(&[1, 2]).unwrap();
        assert_eq!(short.warmup_dropped(), 2);
        assert_eq!(short.summary().count, 0);
        assert_eq!(short.summary().p50_ns, 0);
    }

    #[test]
    fn rounds_merge_by_addition() {
        let mut a = Recorder::new(1);
        a.record_all(&[100_000, 1_000, 1_000]).unwrap();
        let mut b = Recorder::new(1);
        b.record_all(&[100_000, 3_000, 3_000]).unwrap();
        let mut m = Merged::default();
        m.add(&a).unwrap();
        m.add(&b).unwrap();
        let s = m.summary();
        assert_eq!(s.count, 4);
        assert_eq!(s.warmup, 2);
        assert!(close(s.min_ns, 1_000) && close(s.max_ns, 3_000), "{s:?}");
        assert!(close(s.p50_ns, 1_000), "{s:?}");
    }

    #[test]
    fn per_hop_divides_the_figures_not_the_count() {
        let s = check(0, &[], &[8_000; 10]).per(4);
        assert_eq!(s.count, 10);
        assert!(close(s.p50_ns, 2_000));
    }
}
