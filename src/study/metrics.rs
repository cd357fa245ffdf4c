//! A metric's number from a variant's series, and a claim's verdict from the metrics.
//!
//! The reductions are written here (a handful of sums over samples): no crate computes a windowed
//! L2 norm or total variation of a log's series for us.
use super::manifest::{Claim, Metric, Reduction};
use aeroloop_runtime::log::Series;
use serde::Serialize;
use std::collections::BTreeMap;

/// A metric's value for one variant: a number, or why there is none.
pub type MetricValue = Result<f64, String>;

/// `metric` of the series of its signals (in the metric's order), read from one log.
pub fn compute<'a>(metric: &Metric, series: impl IntoIterator<Item = &'a Series>) -> MetricValue {
    let from = metric.from_s.unwrap_or(f64::NEG_INFINITY);
    let to = metric.to_s.unwrap_or(f64::INFINITY);
    let mut total = 0.0;
    let mut any = false;
    for s in series {
        let pts: Vec<(f64, f64)> = s
            .points
            .iter()
            .filter(|(t, _)| *t >= from && *t <= to)
            .map(|(t, v)| (*t, v * metric.scale - metric.offset))
            .collect();
        if pts.is_empty() {
            return Err(format!(
                "{} has no sample between {} s and {} s",
                s.label,
                fmt_time(from),
                fmt_time(to)
            ));
        }
        let non_finite = pts.iter().find(|(_, v)| !v.is_finite());
        if let Some((t, _)) = non_finite.filter(|_| metric.kind != Reduction::FiniteUntil) {
            return Err(format!("{} is not finite at {t:.3} s", s.label));
        }
        let part = match metric.kind {
            Reduction::L2 => pts
                .windows(2)
                .map(|w| w[0].1 * w[0].1 * (w[1].0 - w[0].0))
                .sum::<f64>(),
            Reduction::Rms => pts.iter().map(|(_, v)| v * v).sum::<f64>() / pts.len() as f64,
            Reduction::Peak => pts.iter().map(|(_, v)| v.abs()).fold(0.0, f64::max),
            Reduction::Final => pts.last().map_or(0.0, |(_, v)| v * v),
            Reduction::MeanAbs => pts.iter().map(|(_, v)| v.abs()).sum::<f64>() / pts.len() as f64,
            Reduction::Activity => pts.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum(),
            Reduction::FiniteUntil => non_finite.or(pts.last()).map_or(f64::INFINITY, |(t, _)| *t),
        };
        total = match metric.kind {
            Reduction::Peak => f64::max(total, part),
            // The earliest over the signals.
            Reduction::FiniteUntil if any => f64::min(total, part),
            _ => total + part,
        };
        any = true;
    }
    if !any {
        return Err("no signal".to_string());
    }
    Ok(match metric.kind {
        Reduction::L2 | Reduction::Rms | Reduction::Final => total.sqrt(),
        Reduction::Peak | Reduction::MeanAbs | Reduction::Activity | Reduction::FiniteUntil => {
            total
        }
    })
}

fn fmt_time(t: f64) -> String {
    if t.is_finite() {
        format!("{t}")
    } else if t < 0.0 {
        "the start".to_string()
    } else {
        "the end".to_string()
    }
}

/// Whether a run confirms a claim.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The metrics satisfy it.
    Confirmed,
    /// They do not.
    NotConfirmed,
    /// A metric it needs has no value (a variant failed, a signal missing).
    Undecided,
}

/// A claim judged: the verdict and the numbers it was judged on, in words.
#[derive(Debug, Clone, Serialize)]
pub struct Judged {
    /// The verdict.
    pub verdict: Verdict,
    /// The comparison with its numbers, e.g. `gamma-50 0.012 < gamma-5 0.034 < gamma-0.5 0.09`.
    pub evidence: String,
}

/// Judges `claim` from the metric values by variant (`values[variant]`).
#[must_use]
pub fn judge(claim: &Claim, values: &BTreeMap<String, MetricValue>, unit: &str) -> Judged {
    // The numbers of the variants the claim names, in its order; any missing leaves it undecided.
    let names = if claim.ascending.is_empty() {
        &claim.variants
    } else {
        &claim.ascending
    };
    let numbers: Result<Vec<(&str, f64)>, String> = names
        .iter()
        .map(|v| match values.get(v) {
            Some(Ok(x)) => Ok((v.as_str(), *x)),
            Some(Err(e)) => Err(format!("{v}: {e}")),
            None => Err(format!("{v}: not flown")),
        })
        .collect();
    let numbers = match numbers {
        Ok(n) => n,
        Err(evidence) => {
            return Judged {
                verdict: Verdict::Undecided,
                evidence,
            }
        }
    };
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    if !claim.ascending.is_empty() {
        let mut parts = Vec::new();
        let mut holds = true;
        let mut prev: Option<f64> = None;
        for &(v, x) in &numbers {
            if let Some(p) = prev {
                let step_holds = x > p && x >= p * claim.ratio;
                holds &= step_holds;
                parts.push(if step_holds { "<" } else { "≮" }.to_string());
            }
            parts.push(format!("{v} {}{unit}", sig(x)));
            prev = Some(x);
        }
        let mut evidence = parts.join(" ");
        if claim.ratio > 1.0 {
            evidence.push_str(&format!(" (each at least {}× the one before)", claim.ratio));
        }
        return Judged {
            verdict: if holds {
                Verdict::Confirmed
            } else {
                Verdict::NotConfirmed
            },
            evidence,
        };
    }
    if let Some(close) = claim.close {
        let xs = &numbers;
        let lo = xs.iter().map(|(_, x)| *x).fold(f64::INFINITY, f64::min);
        let hi = xs.iter().map(|(_, x)| *x).fold(f64::NEG_INFINITY, f64::max);
        // Same-signed values compare by ratio; anything else is not "alike".
        let holds = lo > 0.0 && hi / lo <= 1.0 + close || hi < 0.0 && lo / hi <= 1.0 + close;
        let listed: Vec<String> = xs
            .iter()
            .map(|(v, x)| format!("{v} {}{unit}", sig(*x)))
            .collect();
        return Judged {
            verdict: if holds {
                Verdict::Confirmed
            } else {
                Verdict::NotConfirmed
            },
            evidence: format!(
                "{}: apart by {:.1} % ({} {:.0} %)",
                listed.join(", "),
                (hi / lo - 1.0).abs() * 100.0,
                if holds { "≤" } else { ">" },
                close * 100.0
            ),
        };
    }
    let (bound, below) = match (claim.below, claim.above) {
        (Some(b), _) => (b, true),
        (None, Some(a)) => (a, false),
        // A manifest's check refuses a claim with neither; judge it undecided if one slips by.
        (None, None) => {
            return Judged {
                verdict: Verdict::Undecided,
                evidence: "no comparison given".to_string(),
            }
        }
    };
    let mut parts = Vec::new();
    let mut holds = true;
    for &(v, x) in &numbers {
        let ok = if below { x < bound } else { x > bound };
        holds &= ok;
        let op = match (below, ok) {
            (true, true) => "<",
            (true, false) => "≮",
            (false, true) => ">",
            (false, false) => "≯",
        };
        parts.push(format!("{v} {}{unit} {op} {}{unit}", sig(x), sig(bound)));
    }
    Judged {
        verdict: if holds {
            Verdict::Confirmed
        } else {
            Verdict::NotConfirmed
        },
        evidence: parts.join(", "),
    }
}

/// Four significant figures, for the report's text.
#[must_use]
pub fn sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let mag = x.abs().log10().floor();
    if (-3.0..5.0).contains(&mag) {
        let decimals = (3.0 - mag).max(0.0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(points: &[(f64, f64)]) -> Series {
        Series {
            label: "s".into(),
            unit: String::new(),
            points: points.to_vec(),
        }
    }

    fn metric(kind: Reduction) -> Metric {
        Metric {
            name: "m".into(),
            label: "m".into(),
            signals: vec!["sensors.y0".into()],
            variants: Vec::new(),
            kind,
            offset: 0.0,
            from_s: None,
            to_s: None,
            scale: 1.0,
            unit: String::new(),
        }
    }

    #[test]
    fn reductions_match_their_closed_forms() {
        // v = t on [0, 1] sampled at 0.001: ∫ t² dt = 1/3 (left sums, within dt).
        let pts: Vec<(f64, f64)> = (0..=1000)
            .map(|k| (k as f64 / 1000.0, k as f64 / 1000.0))
            .collect();
        let s = [series(&pts)];
        let l2 = compute(&metric(Reduction::L2), &s).expect("l2");
        assert!((l2 - (1.0f64 / 3.0).sqrt()).abs() < 1e-3, "{l2}");
        assert_eq!(compute(&metric(Reduction::Peak), &s).expect("peak"), 1.0);
        assert_eq!(compute(&metric(Reduction::Final), &s).expect("final"), 1.0);
        let act = compute(&metric(Reduction::Activity), &s).expect("activity");
        assert!((act - 1.0).abs() < 1e-12, "{act}");
        let mean = compute(&metric(Reduction::MeanAbs), &s).expect("mean");
        assert!((mean - 0.5).abs() < 1e-12, "{mean}");
        // Two signals: the final values 3 and 4 make a magnitude of 5.
        let two = [
            series(&[(0.0, 0.0), (1.0, 3.0)]),
            series(&[(0.0, 0.0), (1.0, -4.0)]),
        ];
        assert_eq!(
            compute(&metric(Reduction::Final), &two).expect("final"),
            5.0
        );
        let mut windowed = metric(Reduction::Peak);
        windowed.from_s = Some(0.5);
        windowed.to_s = Some(0.75);
        windowed.scale = 2.0;
        assert_eq!(compute(&windowed, &s).expect("peak"), 1.5);
        windowed.from_s = Some(5.0);
        windowed.to_s = Some(6.0);
        assert!(compute(&windowed, &s).is_err());
        assert!(compute(&metric(Reduction::Rms), &[series(&[(0.0, f64::NAN)])]).is_err());
    }

    #[test]
    fn finite_until_is_the_first_non_finite_sample_of_any_signal_or_the_last_sample() {
        let finite = series(&[(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]);
        let departs = series(&[(0.0, 1.0), (1.5, f64::INFINITY), (2.0, f64::NAN)]);
        let until = |s: &[Series]| compute(&metric(Reduction::FiniteUntil), s).expect("a time");
        assert_eq!(until(std::slice::from_ref(&finite)), 2.0);
        assert_eq!(until(&[finite.clone(), departs.clone()]), 1.5);
        assert_eq!(until(&[departs, finite]), 1.5);
        let early = series(&[(0.0, f64::NAN), (1.0, 1.0)]);
        assert_eq!(until(&[early]), 0.0);
    }

    #[test]
    fn claims_are_judged_by_their_comparison() {
        let mut values = BTreeMap::new();
        values.insert("a".to_string(), Ok(1.0));
        values.insert("b".to_string(), Ok(1.2));
        values.insert("c".to_string(), Err("failed".to_string()));
        let mut claim = Claim {
            says: String::new(),
            paper: String::new(),
            metric: "m".into(),
            ascending: vec!["a".into(), "b".into()],
            below: None,
            above: None,
            variants: Vec::new(),
            close: None,
            ratio: 1.0,
            expected: true,
            note: None,
        };
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::Confirmed);
        // 1.2×: holds at a ratio of 1.1, not at 1.5.
        claim.ratio = 1.1;
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::Confirmed);
        claim.ratio = 1.5;
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::NotConfirmed);
        claim.ascending = vec!["b".into(), "a".into()];
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::NotConfirmed);
        claim.ascending = vec!["a".into(), "c".into()];
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::Undecided);
        claim.ascending.clear();
        claim.ratio = 1.0;
        claim.below = Some(1.1);
        claim.variants = vec!["a".into()];
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::Confirmed);
        claim.variants = vec!["a".into(), "b".into()];
        let j = judge(&claim, &values, "deg");
        assert_eq!(j.verdict, Verdict::NotConfirmed);
        assert!(
            j.evidence.contains("b 1.200 deg ≮ 1.100 deg"),
            "{}",
            j.evidence
        );
        claim.below = None;
        claim.above = Some(0.5);
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::Confirmed);
        // 1.0 and 1.2 are 20 % apart.
        claim.above = None;
        claim.close = Some(0.25);
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::Confirmed);
        claim.close = Some(0.1);
        assert_eq!(judge(&claim, &values, "").verdict, Verdict::NotConfirmed);
    }
}
