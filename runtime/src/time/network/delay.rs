//! Delay distributions: the unknown (random) part of a frame's delay, and the correlation that
//! makes each delay depend on the previous one.
//!
//! The distributions are netem's and the networked-control literature's: constant, uniform,
//! exponential, normal truncated at zero, Pareto (heavy tailed), and an empirical distribution —
//! delays measured on a real network, read from a file, each drawn with equal probability (the
//! bootstrap). Sampling formulas come from `rand_distr` (ziggurat for the exponential and the
//! normal, inverse transform for Pareto), fed by the link's counter-based generator.
//!
//! Correlation follows netem: each random part is `ρ·previous + (1 − ρ)·fresh`, a first-order
//! autoregression of the fresh draws. It keeps the mean, shrinks the variance to
//! `σ²·(1 − ρ)/(1 + ρ)` and gives consecutive delays the correlation `ρ`.
use super::config::{check_finite_at_least, check_positive, LinkConfigError};
use rand::Rng;
use rand_distr::{Distribution, Exp, Normal, Pareto, Uniform};
use serde::{Deserialize, Serialize};
use std::io;
use std::path::{Path, PathBuf};

/// A delay distribution as configured (`{ kind = "exponential", mean_s = 0.005 }`), seconds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DelaySpec {
    /// Always `s`.
    Constant {
        /// The delay, s; ≥ 0.
        s: f64,
    },
    /// Uniform on [`min_s`, `max_s`].
    Uniform {
        /// Smallest delay, s; ≥ 0.
        min_s: f64,
        /// Largest delay, s; ≥ `min_s`.
        max_s: f64,
    },
    /// Exponential with mean `mean_s` (unbounded: the link needs `max_delay_s`).
    Exponential {
        /// Mean, s; > 0.
        mean_s: f64,
    },
    /// Normal with mean `mean_s` and standard deviation `std_s`, truncated at zero: a negative
    /// draw is drawn again, so the delay is the normal conditioned on being ≥ 0 (unbounded: the
    /// link needs `max_delay_s`).
    Normal {
        /// Mean of the untruncated normal, s; ≥ 0.
        mean_s: f64,
        /// Its standard deviation, s; ≥ 0.
        std_s: f64,
    },
    /// Pareto with scale `scale_s` (the smallest delay) and shape `shape` (the tail exponent:
    /// `P(d > x) = (scale/x)^shape`; the mean is infinite for shape ≤ 1). Unbounded: the link
    /// needs `max_delay_s`.
    Pareto {
        /// Scale, s; > 0.
        scale_s: f64,
        /// Shape (tail index); > 0.
        shape: f64,
    },
    /// Delays measured elsewhere: a text file of delays in seconds, one per line or in one
    /// column of a CSV file (a first line that is not a number is a header; blank lines and
    /// lines starting with `#` are skipped). Each sample is drawn with equal probability.
    Empirical {
        /// The file; a relative path is taken from the scenario file's folder.
        file: PathBuf,
        /// The CSV column holding the delays, from 1; default 1.
        #[serde(default)]
        column: Option<usize>,
    },
}

impl DelaySpec {
    /// Value checks, keys relative to the distribution's table. The empirical file is checked
    /// when it is read ([`DelaySpec::resolve`]).
    pub(super) fn validate(&self) -> Vec<LinkConfigError> {
        let mut out = Vec::new();
        match self {
            DelaySpec::Constant { s } => check_finite_at_least(&mut out, "s", *s, 0.0),
            DelaySpec::Uniform { min_s, max_s } => {
                check_finite_at_least(&mut out, "min_s", *min_s, 0.0);
                check_finite_at_least(&mut out, "max_s", *max_s, min_s.max(0.0));
            }
            DelaySpec::Exponential { mean_s } => check_positive(&mut out, "mean_s", *mean_s),
            DelaySpec::Normal { mean_s, std_s } => {
                check_finite_at_least(&mut out, "mean_s", *mean_s, 0.0);
                check_finite_at_least(&mut out, "std_s", *std_s, 0.0);
            }
            DelaySpec::Pareto { scale_s, shape } => {
                check_positive(&mut out, "scale_s", *scale_s);
                check_positive(&mut out, "shape", *shape);
            }
            DelaySpec::Empirical { column, .. } => {
                if *column == Some(0) {
                    out.push(LinkConfigError::new(
                        "column",
                        "columns count from 1, got 0",
                    ));
                }
            }
        }
        out
    }

    /// The sampler of a valid spec; an empirical file is read now (relative to `base_dir`), and
    /// its problems are reported under the key `file`, naming the file and the line.
    pub(super) fn resolve(&self, base_dir: &Path) -> Result<Delay, LinkConfigError> {
        let invalid = |e: rand_distr::uniform::Error| LinkConfigError::new("kind", e.to_string());
        Ok(match self {
            DelaySpec::Constant { s } => Delay::Constant(*s),
            DelaySpec::Uniform { min_s, max_s } => Delay::Uniform {
                dist: Uniform::new_inclusive(*min_s, *max_s).map_err(invalid)?,
                max: *max_s,
            },
            DelaySpec::Exponential { mean_s } => Delay::Exponential(
                Exp::new(1.0 / mean_s)
                    .map_err(|e| LinkConfigError::new("mean_s", e.to_string()))?,
            ),
            DelaySpec::Normal { mean_s, std_s } => Delay::Normal {
                dist: Normal::new(*mean_s, *std_s)
                    .map_err(|e| LinkConfigError::new("std_s", e.to_string()))?,
                mean: *mean_s,
            },
            DelaySpec::Pareto { scale_s, shape } => Delay::Pareto(
                Pareto::new(*scale_s, *shape)
                    .map_err(|e| LinkConfigError::new("shape", e.to_string()))?,
            ),
            DelaySpec::Empirical { file, column } => {
                let path = if file.is_absolute() {
                    file.clone()
                } else {
                    base_dir.join(file)
                };
                let samples = read_empirical(&path, column.unwrap_or(1))
                    .map_err(|e| LinkConfigError::new("file", e.to_string()))?;
                let max = samples.iter().copied().fold(0.0, f64::max);
                Delay::Empirical { samples, max }
            }
        })
    }
}

/// A ready sampler of one delay distribution, seconds.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Delay {
    Constant(f64),
    Uniform { dist: Uniform<f64>, max: f64 },
    Exponential(Exp<f64>),
    Normal { dist: Normal<f64>, mean: f64 },
    Pareto(Pareto<f64>),
    Empirical { samples: Vec<f64>, max: f64 },
}

/// How many times a negative normal draw is drawn again before giving up on the tail. With a
/// mean ≥ 0 each draw is kept with probability ≥ 1/2, so giving up happens with probability
/// below 2⁻⁶⁴; then the mean is used.
const NORMAL_TRIES: usize = 64;

impl Delay {
    /// One delay, s (≥ 0); never allocates.
    pub(super) fn sample<R: Rng>(&self, rng: &mut R) -> f64 {
        match self {
            Delay::Constant(s) => *s,
            Delay::Uniform { dist, .. } => dist.sample(rng),
            Delay::Exponential(dist) => dist.sample(rng),
            Delay::Normal { dist, mean } => (0..NORMAL_TRIES)
                .map(|_| dist.sample(rng))
                .find(|x| *x >= 0.0)
                .unwrap_or(*mean),
            Delay::Pareto(dist) => dist.sample(rng),
            Delay::Empirical { samples, .. } => samples[rng.random_range(0..samples.len())],
        }
    }

    /// The largest delay the distribution can give, s, or `None` when it is unbounded.
    pub(super) fn bound(&self) -> Option<f64> {
        match self {
            Delay::Constant(s) => Some(*s),
            Delay::Uniform { max, .. } | Delay::Empirical { max, .. } => Some(*max),
            Delay::Exponential(_) | Delay::Normal { .. } | Delay::Pareto(_) => None,
        }
    }
}

/// netem's delay correlation: each random part is `ρ·previous + (1 − ρ)·fresh`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Correlation {
    previous: Option<f64>,
}

impl Correlation {
    /// No delay drawn yet.
    pub(super) fn new() -> Self {
        Correlation { previous: None }
    }

    /// The correlated delay from a `fresh` draw with correlation `rho` ∈ [0, 1); the first
    /// delay is the fresh draw itself. Becomes the next one's `previous`.
    pub(super) fn next(&mut self, rho: f64, fresh: f64) -> f64 {
        let d = self.peek(rho, fresh);
        self.previous = Some(d);
        d
    }

    /// The correlated delay from `fresh` without moving the chain on (a duplicate's).
    pub(super) fn peek(&self, rho: f64, fresh: f64) -> f64 {
        match self.previous {
            Some(p) => rho * p + (1.0 - rho) * fresh,
            None => fresh,
        }
    }
}

/// Why an empirical delay file could not be used. Each message starts with the file (and the
/// line, where one is to blame), like a compiler's.
#[derive(Debug, thiserror::Error)]
pub enum EmpiricalError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: io::Error,
    },
    /// A line's field is not a number.
    #[error("{}:{line}: not a delay in seconds: `{text}`", path.display())]
    NotANumber {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// The field as written.
        text: String,
    },
    /// A delay is negative or not finite.
    #[error("{}:{line}: a delay must be finite and >= 0, got {value}", path.display())]
    OutOfRange {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// The value.
        value: f64,
    },
    /// A line has fewer fields than the column asked for.
    #[error("{}:{line}: has no column {column}", path.display())]
    NoColumn {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// The column, from 1.
        column: usize,
    },
    /// The file holds no delay.
    #[error("{}: holds no delay samples", path.display())]
    Empty {
        /// The file.
        path: PathBuf,
    },
}

/// Reads the delays, s, of column `column` (from 1) of the file at `path`.
pub fn read_empirical(path: &Path, column: usize) -> Result<Vec<f64>, EmpiricalError> {
    let text = std::fs::read_to_string(path).map_err(|source| EmpiricalError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_empirical(&text, path, column)
}

/// The delays, s, of column `column` (from 1) of `text`, which came from `path` (named in
/// errors). Fields are separated by commas; a first line whose field is not a number is a
/// header; blank lines and lines starting with `#` are skipped.
pub fn parse_empirical(text: &str, path: &Path, column: usize) -> Result<Vec<f64>, EmpiricalError> {
    let mut samples = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.trim();
        if content.is_empty() || content.starts_with('#') {
            continue;
        }
        let Some(field) = content
            .split(',')
            .nth(column.saturating_sub(1))
            .map(str::trim)
        else {
            return Err(EmpiricalError::NoColumn {
                path: path.to_path_buf(),
                line,
                column,
            });
        };
        match field.parse::<f64>() {
            Ok(v) if v.is_finite() && v >= 0.0 => samples.push(v),
            Ok(value) => {
                return Err(EmpiricalError::OutOfRange {
                    path: path.to_path_buf(),
                    line,
                    value,
                })
            }
            Err(_) if line == 1 => {} // a header
            Err(_) => {
                return Err(EmpiricalError::NotANumber {
                    path: path.to_path_buf(),
                    line,
                    text: field.to_string(),
                })
            }
        }
    }
    if samples.is_empty() {
        return Err(EmpiricalError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(samples)
}

#[cfg(test)]
mod tests {
    use super::super::generator::{Generator, Purpose};
    use super::*;

    const N: u64 = 20_000;

    /// `N` delays of `spec`, one per frame as a link draws them.
    fn draws(spec: &DelaySpec) -> Vec<f64> {
        let delay = spec.resolve(Path::new("")).expect("valid spec");
        let g = Generator::new(11, 3);
        (0..N)
            .map(|f| delay.sample(&mut g.at(f, Purpose::Delay)))
            .collect()
    }

    fn mean_var(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        (m, x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n)
    }

    /// The sample mean and variance within five standard errors of `mean` and `var`. The
    /// standard error of the mean is √(var/n); that of the variance √((μ4 − σ⁴)/n), with the
    /// fourth central moment μ4 = `kurtosis`·σ⁴ of the distribution.
    fn check_moments(x: &[f64], mean: f64, var: f64, kurtosis: f64) {
        let n = x.len() as f64;
        let (m, v) = mean_var(x);
        let se_mean = (var / n).sqrt();
        let se_var = ((kurtosis - 1.0) * var * var / n).sqrt();
        assert!(
            (m - mean).abs() < 5.0 * se_mean,
            "mean {m}, expected {mean} ± {se_mean}"
        );
        assert!(
            (v - var).abs() < 5.0 * se_var,
            "variance {v}, expected {var} ± {se_var}"
        );
    }

    #[test]
    fn constant_and_uniform() {
        assert!(draws(&DelaySpec::Constant { s: 0.02 })
            .iter()
            .all(|d| *d == 0.02));
        let (a, b) = (0.01, 0.03);
        let x = draws(&DelaySpec::Uniform { min_s: a, max_s: b });
        assert!(x.iter().all(|d| (a..=b).contains(d)));
        // U[a,b]: mean (a+b)/2, variance (b−a)²/12, kurtosis 9/5.
        check_moments(&x, (a + b) / 2.0, (b - a).powi(2) / 12.0, 1.8);
    }

    #[test]
    fn exponential() {
        let mean = 0.005;
        let x = draws(&DelaySpec::Exponential { mean_s: mean });
        assert!(x.iter().all(|d| *d >= 0.0));
        // Exp: variance mean², kurtosis 9.
        check_moments(&x, mean, mean * mean, 9.0);
    }

    #[test]
    fn normal_truncated_at_zero() {
        // Far from zero the truncation does not show: the normal's own moments (kurtosis 3).
        let x = draws(&DelaySpec::Normal {
            mean_s: 0.05,
            std_s: 0.005,
        });
        check_moments(&x, 0.05, 0.005f64.powi(2), 3.0);
        // Mean 0: the half-normal σ|Z|, mean σa and variance σ²(1 − a²) with a = √(2/π); from
        // its raw moments (σa, σ², 2σ³a, 3σ⁴) the fourth central moment is σ⁴(3 − 2a² − 3a⁴).
        let s = 0.01;
        let x = draws(&DelaySpec::Normal {
            mean_s: 0.0,
            std_s: s,
        });
        assert!(x.iter().all(|d| *d >= 0.0));
        let a2 = 2.0 / std::f64::consts::PI;
        let kurtosis = (3.0 - 2.0 * a2 - 3.0 * a2 * a2) / (1.0 - a2).powi(2);
        check_moments(&x, s * a2.sqrt(), s * s * (1.0 - a2), kurtosis);
    }

    #[test]
    fn pareto_tail_and_median() {
        let (scale, shape) = (0.002, 1.5);
        let x = draws(&DelaySpec::Pareto {
            scale_s: scale,
            shape,
        });
        assert!(x.iter().all(|d| *d >= scale));
        let n = x.len() as f64;
        // Survival (scale/x)^shape at a few points, each a binomial proportion.
        for at in [2.0 * scale, 4.0 * scale, 10.0 * scale] {
            let p = (scale / at).powf(shape);
            let seen = x.iter().filter(|d| **d > at).count() as f64 / n;
            assert!(
                (seen - p).abs() < 5.0 * (p * (1.0 - p) / n).sqrt(),
                "P(d > {at}) = {seen}, expected {p}"
            );
        }
        // The median scale·2^(1/shape): half the draws below it.
        let median = scale * 2f64.powf(1.0 / shape);
        let below = x.iter().filter(|d| **d < median).count() as f64 / n;
        assert!((below - 0.5).abs() < 5.0 * 0.5 / n.sqrt(), "{below}");
        // The tail exponent's maximum-likelihood estimate n / Σ ln(x/scale), standard error
        // shape/√n.
        let hill = n / x.iter().map(|d| (d / scale).ln()).sum::<f64>();
        assert!((hill - shape).abs() < 5.0 * shape / n.sqrt(), "{hill}");
    }

    #[test]
    fn empirical_draws_each_sample_equally() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("delays.csv");
        std::fs::write(
            &path,
            "time,delay_s\n0.0,0.010\n0.1,0.020\n# a gap\n\n0.2,0.030\n0.3,0.060\n",
        )
        .expect("write");
        let spec = DelaySpec::Empirical {
            file: "delays.csv".into(),
            column: Some(2),
        };
        let delay = spec.resolve(dir.path()).expect("readable");
        assert_eq!(delay.bound(), Some(0.060));
        let g = Generator::new(5, 0);
        let x: Vec<f64> = (0..N)
            .map(|f| delay.sample(&mut g.at(f, Purpose::Delay)))
            .collect();
        let n = x.len() as f64;
        for v in [0.010, 0.020, 0.030, 0.060] {
            let share = x.iter().filter(|d| **d == v).count() as f64 / n;
            assert!(
                (share - 0.25).abs() < 5.0 * (0.25 * 0.75 / n).sqrt(),
                "{v}: {share}"
            );
        }
        // Mean and variance of the four samples (population moments).
        let m = 0.03;
        let var = [0.01f64, 0.02, 0.03, 0.06]
            .iter()
            .map(|v| (v - m).powi(2))
            .sum::<f64>()
            / 4.0;
        let fourth = [0.01f64, 0.02, 0.03, 0.06]
            .iter()
            .map(|v| (v - m).powi(4))
            .sum::<f64>()
            / 4.0;
        check_moments(&x, m, var, fourth / (var * var));
    }

    #[test]
    fn empirical_errors_name_the_file_and_line() {
        let p = Path::new("d.txt");
        let err = |text: &str, column| parse_empirical(text, p, column).unwrap_err().to_string();
        assert_eq!(
            parse_empirical("0.01\n0.02\n", p, 1).unwrap(),
            vec![0.01, 0.02]
        );
        assert_eq!(
            err("0.01\nfast\n", 1),
            "d.txt:2: not a delay in seconds: `fast`"
        );
        assert_eq!(
            err("0.01\n-0.5\n", 1),
            "d.txt:2: a delay must be finite and >= 0, got -0.5"
        );
        assert_eq!(err("a,b\n1,2\n3\n", 2), "d.txt:3: has no column 2");
        assert_eq!(err("delay\n# none\n", 1), "d.txt: holds no delay samples");
        let missing = Path::new("/nonexistent/delays.csv");
        let e = read_empirical(missing, 1).unwrap_err();
        assert!(matches!(e, EmpiricalError::Read { .. }));
        assert!(
            e.to_string()
                .starts_with("/nonexistent/delays.csv: cannot read"),
            "{e}"
        );
    }

    #[test]
    fn correlation_keeps_the_mean_and_correlates_consecutive_delays() {
        // Fresh draws U[0, 0.02]; ρ = 0.6: mean 0.01, variance σ²(1 − ρ)/(1 + ρ), lag-1
        // correlation ρ (an AR(1) of the fresh draws).
        let rho = 0.6;
        let fresh = draws(&DelaySpec::Uniform {
            min_s: 0.0,
            max_s: 0.02,
        });
        let mut c = Correlation::new();
        let x: Vec<f64> = fresh.iter().map(|f| c.next(rho, *f)).collect();
        let n = x.len() as f64;
        let (m, v) = mean_var(&x);
        let s2 = 0.02f64.powi(2) / 12.0;
        let var = s2 * (1.0 - rho) / (1.0 + rho);
        // Consecutive values are correlated: the mean's standard error grows by √((1+ρ)/(1−ρ)).
        let se_mean = (var / n * (1.0 + rho) / (1.0 - rho)).sqrt();
        assert!((m - 0.01).abs() < 5.0 * se_mean, "{m}");
        // The variance's standard error for an AR(1): √((κ − 1)·σ⁴/n · (1 + ρ²)/(1 − ρ²)), with
        // the kurtosis κ bounded by the normal's 3 (uniform innovations have less).
        let se_var = (2.0 * var * var / n * (1.0 + rho * rho) / (1.0 - rho * rho)).sqrt();
        assert!(
            (v - var).abs() < 5.0 * se_var,
            "variance {v}, expected {var} ± {se_var}"
        );
        let r1 = x.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / (n - 1.0) / v;
        assert!(
            (r1 - rho).abs() < 5.0 * ((1.0 - rho * rho) / n).sqrt(),
            "{r1}"
        );
        // ρ = 0 is the fresh draw itself.
        let mut c = Correlation::new();
        assert_eq!(c.next(0.0, 0.5), 0.5);
        assert_eq!(c.next(0.0, 0.25), 0.25);
        assert_eq!(c.peek(0.5, 0.75), 0.5);
    }
}
