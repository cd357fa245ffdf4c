//! The report: every cell's figures, the ratios computed from them, a table for the
//! terminal and JSON for machines.
//!
//! The ratios are computed here, from the same numbers the table prints, and every one is
//! reported — met, not met, or not computable with the reason — never only the flattering ones.
use crate::machine::Machine;
use crate::mechanisms::{Mechanism, Pattern, Payload, Placement};
use crate::stats::Summary;
use serde::Serialize;
use std::fmt::Write as _;

/// The settings a report was measured with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct RunConfig {
    /// Rounds.
    pub rounds: u32,
    /// Round trips recorded per cell and round.
    pub iterations: u64,
    /// Round trips dropped before recording, per cell and round.
    pub warmup: u64,
    /// Whether this was the quick (smoke-test) size.
    pub quick: bool,
}

/// Whether a cell was measured.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "status", content = "reason", rename_all = "kebab-case")]
pub enum Status {
    /// Measured in every round.
    Ok,
    /// Cannot run on this machine or with this payload; why.
    #[serde(rename = "n/a")]
    NotApplicable(String),
    /// A measurement failed; the error.
    Failed(String),
}

/// One cell: a mechanism, pattern, placement and payload, and what was measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CellResult {
    /// The mechanism.
    pub mechanism: Mechanism,
    /// Ping-pong or the four-hop pipeline.
    pub pattern: Pattern,
    /// Where the participants ran.
    pub placement: Placement,
    /// What each hop carried.
    pub payload: Payload,
    /// The payload's label.
    pub payload_label: String,
    /// Bytes per hop.
    pub payload_bytes: usize,
    /// Hops per round trip (2 or 4).
    pub hops: usize,
    /// Measured, n/a or failed.
    #[serde(flatten)]
    pub status: Status,
    /// The round trip, every round's samples merged.
    pub round_trip: Option<Summary>,
    /// The same divided by the hops (one-way for the ping-pong, per hop for the pipeline).
    pub per_hop: Option<Summary>,
    /// Each round's round-trip median, in round order.
    pub round_medians_ns: Vec<u64>,
}

impl CellResult {
    /// A cell's result.
    #[must_use]
    pub fn new(
        mechanism: Mechanism,
        pattern: Pattern,
        placement: Placement,
        payload: Payload,
        status: Status,
        round_trip: Option<Summary>,
        round_medians_ns: Vec<u64>,
    ) -> Self {
        let hops = pattern.participants();
        CellResult {
            mechanism,
            pattern,
            placement,
            payload,
            payload_label: payload.label(),
            payload_bytes: payload.size(),
            hops,
            status,
            per_hop: round_trip.map(|s| s.per(hops as u64)),
            round_trip,
            round_medians_ns,
        }
    }
}

/// Which way a ratio's target points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Bound {
    /// The ratio must be at most the target.
    AtMost,
    /// The ratio must be at least the target.
    AtLeast,
}

/// One of the targets, computed from the measured p50s.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ratio {
    /// What is compared.
    pub name: String,
    /// The payload.
    pub payload: String,
    /// The placement(s).
    pub placement: String,
    /// The numerator: its row and p50.
    pub numerator: String,
    /// The numerator's p50 round trip.
    pub numerator_ns: Option<u64>,
    /// The denominator: its row.
    pub denominator: String,
    /// The denominator's p50 round trip.
    pub denominator_ns: Option<u64>,
    /// numerator / denominator.
    pub value: Option<f64>,
    /// Direction of the target.
    pub bound: Bound,
    /// The target.
    pub target: f64,
    /// Whether the target is met (`None`: not computable, see `note`).
    pub met: Option<bool>,
    /// Why it could not be computed.
    pub note: Option<String>,
}

/// Everything a bench measured.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The machine.
    pub machine: Machine,
    /// The settings.
    pub config: RunConfig,
    /// Every cell, in table order.
    pub results: Vec<CellResult>,
    /// The ratios.
    pub ratios: Vec<Ratio>,
}

impl Report {
    /// A report, with its ratios computed from `results`.
    #[must_use]
    pub fn new(machine: Machine, config: RunConfig, results: Vec<CellResult>) -> Self {
        let ratios = ratios(&results);
        Report {
            machine,
            config,
            results,
            ratios,
        }
    }

    /// Whether any cell failed.
    #[must_use]
    pub fn any_failed(&self) -> bool {
        self.results
            .iter()
            .any(|r| matches!(r.status, Status::Failed(_)))
    }

    /// The report as pretty JSON.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }

    /// The tables for a terminal: one per pattern and placement, then the ratios.
    #[must_use]
    pub fn render(&self) -> String {
        let mut out = String::new();
        let c = &self.config;
        let _ = writeln!(out, "machine: {}", self.machine.line());
        let _ = writeln!(
            out,
            "{} round(s) interleaved, {} round trips per cell and round after {} of warm-up; \
             percentiles of the round trip from every sample, µs",
            c.rounds, c.iterations, c.warmup
        );
        for pattern in Pattern::ALL {
            for placement in Placement::ALL {
                let rows: Vec<&CellResult> = self
                    .results
                    .iter()
                    .filter(|r| r.pattern == pattern && r.placement == placement)
                    .collect();
                if rows.is_empty() {
                    continue;
                }
                let per = match pattern {
                    Pattern::PingPong => "one-way p50",
                    Pattern::Pipeline => "per-hop p50",
                };
                let _ = writeln!(
                    out,
                    "\n{} · {}",
                    pattern.name(),
                    placement_label(pattern, placement)
                );
                let _ = writeln!(
                    out,
                    "{:<26} {:<15} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>11}  round p50s",
                    "payload", "mechanism", "p50", "p90", "p99", "p99.9", "max", "count", per
                );
                for r in rows {
                    let head = format!("{:<26} {:<15}", r.payload_label, r.mechanism.name());
                    match (&r.status, &r.round_trip, &r.per_hop) {
                        (Status::Ok, Some(s), Some(h)) => {
                            let medians: Vec<String> =
                                r.round_medians_ns.iter().map(|&m| us(m)).collect();
                            let _ = writeln!(
                                out,
                                "{head} {:>9} {:>9} {:>9} {:>9} {:>9} {:>7} {:>11}  {}",
                                us(s.p50_ns),
                                us(s.p90_ns),
                                us(s.p99_ns),
                                us(s.p999_ns),
                                us(s.max_ns),
                                s.count,
                                us(h.p50_ns),
                                medians.join(" ")
                            );
                        }
                        (Status::NotApplicable(why), _, _) => {
                            let _ = writeln!(out, "{head} n/a: {why}");
                        }
                        (Status::Failed(why), _, _) => {
                            let _ = writeln!(out, "{head} FAILED: {why}");
                        }
                        _ => {
                            let _ = writeln!(out, "{head} (no samples)");
                        }
                    }
                }
            }
        }
        let _ = writeln!(out, "\nratios (p50 of the round trip):");
        for r in &self.ratios {
            let _ = writeln!(out, "  {}", ratio_line(r));
        }
        out
    }
}

/// A placement's name in a pattern's words.
#[must_use]
pub fn placement_label(pattern: Pattern, placement: Placement) -> &'static str {
    match (pattern, placement) {
        (_, Placement::OneCore) => "every participant on one core",
        (Pattern::PingPong, Placement::Spread) => "the two ends on two cores",
        (Pattern::Pipeline, Placement::Spread) => "spread over the cores (every hop crosses)",
        (_, Placement::Unpinned) => "where the kernel puts them (nobody pinned)",
    }
}

/// A ratio as one line: what, the value against its target, and the verdict.
#[must_use]
pub fn ratio_line(r: &Ratio) -> String {
    let op = match r.bound {
        Bound::AtMost => "≤",
        Bound::AtLeast => "≥",
    };
    let verdict = match r.met {
        Some(true) => "met".to_string(),
        Some(false) => "NOT met".to_string(),
        None => format!("not computable: {}", r.note.as_deref().unwrap_or("")),
    };
    let value = r.value.map_or("-".to_string(), |v| format!("{v:.2}"));
    let ns = |v: Option<u64>| v.map_or("-".to_string(), us);
    format!(
        "{} · {} · {}: {} ({}) / {} ({}) = {} (target {op} {}) — {verdict}",
        r.name,
        r.payload,
        r.placement,
        r.numerator,
        ns(r.numerator_ns),
        r.denominator,
        ns(r.denominator_ns),
        value,
        r.target
    )
}

/// Nanoseconds as microseconds with two decimals.
fn us(ns: u64) -> String {
    format!("{:.2}", ns as f64 / 1_000.0)
}

fn p50(
    results: &[CellResult],
    m: Mechanism,
    pat: Pattern,
    pl: Placement,
    pay: Payload,
) -> Option<u64> {
    results
        .iter()
        .find(|r| r.mechanism == m && r.pattern == pat && r.placement == pl && r.payload == pay)
        .filter(|r| r.status == Status::Ok)
        .and_then(|r| r.round_trip)
        .map(|s| s.p50_ns)
}

/// The best (lowest p50) socket row of a payload over `placements`: its label and p50.
fn best_socket(
    results: &[CellResult],
    pay: Payload,
    placements: &[Placement],
) -> Option<(String, u64)> {
    Mechanism::ALL
        .iter()
        .filter(|m| m.is_socket())
        .flat_map(|&m| placements.iter().map(move |&pl| (m, pl)))
        .filter_map(|(m, pl)| {
            p50(results, m, Pattern::PingPong, pl, pay)
                .map(|v| (format!("{} {}", m.name(), pl.name()), v))
        })
        .min_by_key(|(_, v)| *v)
}

#[allow(clippy::too_many_arguments)] // one row of the ratio table, named field by field
fn ratio(
    name: &str,
    payload: Payload,
    placement: &str,
    numerator: (String, Option<u64>),
    denominator: (String, Option<u64>),
    bound: Bound,
    target: f64,
) -> Ratio {
    let value = match (numerator.1, denominator.1) {
        (Some(n), Some(d)) if d > 0 => Some(n as f64 / d as f64),
        _ => None,
    };
    let missing: Vec<String> = [&numerator, &denominator]
        .iter()
        .filter(|x| x.1.is_none())
        .map(|x| x.0.clone())
        .collect();
    Ratio {
        name: name.to_string(),
        payload: payload.label(),
        placement: placement.to_string(),
        numerator: numerator.0,
        numerator_ns: numerator.1,
        denominator: denominator.0,
        denominator_ns: denominator.1,
        value,
        bound,
        target,
        met: value.map(|v| match bound {
            Bound::AtMost => v <= target,
            Bound::AtLeast => v >= target,
        }),
        note: (!missing.is_empty()).then(|| format!("no measurement of {}", missing.join(", "))),
    }
}

/// The targets, for every payload measured.
fn ratios(results: &[CellResult]) -> Vec<Ratio> {
    let mut payloads: Vec<Payload> = results.iter().map(|r| r.payload).collect();
    payloads.sort();
    payloads.dedup();
    let pp = Pattern::PingPong;
    let row = |m: Mechanism, pl: Placement, pay: Payload| {
        (
            format!("{} {}", m.name(), pl.name()),
            p50(results, m, pp, pl, pay),
        )
    };
    let mut out = Vec::new();
    let small = [
        (
            "our hop vs raw iceoryx2 semaphore ping-pong",
            Mechanism::Iox2Semaphore,
            1.2,
        ),
        ("our hop vs a Unix-datagram hop", Mechanism::UnixDgram, 1.1),
    ];
    for &pay in payloads.iter().filter(|p| matches!(p, Payload::Sample(_))) {
        for (name, against, target) in small {
            out.push(ratio(
                name,
                pay,
                "one-core",
                row(Mechanism::Aeroloop, Placement::OneCore, pay),
                row(against, Placement::OneCore, pay),
                Bound::AtMost,
                target,
            ));
        }
    }
    for &pay in payloads.iter().filter(|p| p.size() >= 16 << 10) {
        for pl in Placement::ALL {
            let sock = best_socket(results, pay, &[pl]);
            out.push(ratio(
                "best socket vs iceoryx2 (semaphore), large payload",
                pay,
                pl.name(),
                sock.map_or((format!("best socket {}", pl.name()), None), |(l, v)| {
                    (l, Some(v))
                }),
                row(Mechanism::Iox2Semaphore, pl, pay),
                Bound::AtLeast,
                2.0,
            ));
        }
    }
    for &pay in &payloads {
        let sock = best_socket(results, pay, &Placement::ALL);
        out.push(ratio(
            "best socket placement vs iceoryx2 spinning on two cores",
            pay,
            "spread vs any",
            sock.map_or(("best socket".to_string(), None), |(l, v)| (l, Some(v))),
            row(Mechanism::Iox2Spin, Placement::Spread, pay),
            Bound::AtLeast,
            2.5,
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mechanisms::SampleKind;

    fn cell(m: Mechanism, pl: Placement, pay: Payload, p50: Option<u64>) -> CellResult {
        let summary = p50.map(|v| Summary {
            count: 10,
            warmup: 1,
            min_ns: v,
            p50_ns: v,
            p90_ns: v,
            p99_ns: v,
            p999_ns: v,
            max_ns: v,
            mean_ns: v as f64,
        });
        let status = if p50.is_some() {
            Status::Ok
        } else {
            Status::NotApplicable("test".into())
        };
        CellResult::new(m, Pattern::PingPong, pl, pay, status, summary, vec![])
    }

    #[test]
    fn ratios_come_from_the_measured_medians() {
        let s = Payload::Sample(SampleKind::Sensors);
        let big = Payload::Bytes(1 << 20);
        let results = vec![
            cell(Mechanism::Aeroloop, Placement::OneCore, s, Some(11_000)),
            cell(
                Mechanism::Iox2Semaphore,
                Placement::OneCore,
                s,
                Some(10_000),
            ),
            cell(Mechanism::UnixDgram, Placement::OneCore, s, Some(9_000)),
            cell(Mechanism::UnixDgram, Placement::Spread, s, Some(80_000)),
            cell(Mechanism::Iox2Spin, Placement::Spread, s, Some(1_000)),
            cell(
                Mechanism::Iox2Semaphore,
                Placement::OneCore,
                big,
                Some(20_000),
            ),
            cell(
                Mechanism::UnixStream,
                Placement::OneCore,
                big,
                Some(100_000),
            ),
            cell(Mechanism::UnixDgram, Placement::OneCore, big, None),
        ];
        let r = ratios(&results);
        let find = |name: &str, pay: Payload, pl: &str| {
            r.iter()
                .find(|x| x.name.starts_with(name) && x.payload == pay.label() && x.placement == pl)
                .unwrap()
                .clone()
        };
        let a = find("our hop vs raw", s, "one-core");
        assert!((a.value.unwrap() - 1.1).abs() < 1e-9 && a.met == Some(true));
        let b = find("our hop vs a Unix", s, "one-core");
        assert!(b.met == Some(false), "{b:?}");
        let c = find("best socket vs", big, "one-core");
        assert_eq!(c.numerator, "unix-stream one-core");
        assert!((c.value.unwrap() - 5.0).abs() < 1e-9 && c.met == Some(true));
        let d = find("best socket vs", big, "spread");
        assert_eq!(d.met, None, "nothing measured on two cores: {d:?}");
        assert!(d.note.is_some());
        let e = find("best socket placement", s, "spread vs any");
        assert_eq!(e.numerator, "unix-dgram one-core");
        assert!((e.value.unwrap() - 9.0).abs() < 1e-9 && e.met == Some(true));
    }

    #[test]
    fn every_status_renders() {
        let s = Payload::Sample(SampleKind::Tick);
        let mut failed = cell(Mechanism::Udp, Placement::OneCore, s, None);
        failed.status = Status::Failed("boom".into());
        let report = Report::new(
            crate::machine::Machine::read(),
            RunConfig {
                rounds: 1,
                iterations: 10,
                warmup: 1,
                quick: true,
            },
            vec![
                cell(Mechanism::Aeroloop, Placement::OneCore, s, Some(5_000)),
                cell(Mechanism::Iox2Spin, Placement::OneCore, s, None),
                failed,
            ],
        );
        let text = report.render();
        assert!(
            text.contains("n/a: test") && text.contains("FAILED: boom"),
            "{text}"
        );
        assert!(report.any_failed());
        let json: serde_json::Value = serde_json::from_str(&report.to_json().unwrap()).unwrap();
        assert_eq!(json["results"][1]["status"], "n/a");
        assert_eq!(json["results"][1]["reason"], "test");
        assert_eq!(json["results"][0]["round_trip"]["p50_ns"], 5_000);
    }
}
