//! A study's time-delay margins: each `[[margin]]` of the manifest is its scenario with its keys
//! changed (built and checked as a variant's is), searched by `aeroloop margin` as a child process
//! (trials on every core, each margin confirmed by a process group), and read back from the JSON
//! report it writes. The worst margin with the loops broken one, two and all at a time become the
//! metrics [`MARGIN_METRICS`](super::manifest::MARGIN_METRICS) the claims compare.
use super::manifest::{Manifest, Margin};
use super::{run_child, write_scenario, StudyError, StudyOptions};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// A margin ready to search: its scenario copy written.
#[derive(Debug, Clone)]
pub struct PreparedMargin {
    /// The margin.
    pub margin: Margin,
    /// The scenario copy it searches.
    pub scenario: PathBuf,
    /// Where `aeroloop margin` writes its trials and confirmations, its JSON and CSV reports.
    pub folder: PathBuf,
}

/// One row of `aeroloop margin`'s report, the part a study reads.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MarginRow {
    /// `delay` or `jitter`.
    pub kind: String,
    /// `single`, `pairs` or `all`.
    pub breaking: String,
    /// The loops broken, `TOPIC:CONSUMER[channel]`.
    pub loops: Vec<String>,
    /// The largest added delay found stable, s.
    pub margin_s: f64,
    /// The smallest found unstable, s; `None`: stable up to the search's largest delay.
    pub first_unstable_s: Option<f64>,
}

/// What one search found.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MarginResult {
    /// The largest delay tried, s.
    pub max_delay_s: f64,
    /// Trials flown.
    pub trials: u64,
    /// Its rows.
    pub rows: Vec<MarginRow>,
}

impl MarginResult {
    /// The worst (smallest) delay margin over the rows broken `breaking` (`single`, `pairs`,
    /// `all`), and whether every one of them was stable up to the largest delay tried (so the
    /// number is a lower bound).
    #[must_use]
    pub fn worst(&self, breaking: &str) -> Option<(f64, bool)> {
        let rows: Vec<&MarginRow> = self
            .rows
            .iter()
            .filter(|r| r.kind == "delay" && r.breaking == breaking)
            .collect();
        let worst = rows
            .iter()
            .map(|r| r.margin_s)
            .fold(None, |m: Option<f64>, x| Some(m.map_or(x, |m| m.min(x))))?;
        Some((worst, rows.iter().all(|r| r.first_unstable_s.is_none())))
    }

    /// The metric `delay_margin_<breaking>`'s value.
    #[must_use]
    pub fn metric(&self, name: &str) -> Option<f64> {
        name.strip_prefix("delay_margin_")
            .and_then(|b| self.worst(b))
            .map(|(x, _)| x)
    }
}

/// What searching a margin gave.
#[derive(Debug, Clone)]
pub struct Measured {
    /// The margin, prepared.
    pub prepared: PreparedMargin,
    /// Its result, or why there is none.
    pub outcome: Result<MarginResult, String>,
    /// Its wall time, s.
    pub wall_s: f64,
}

/// Each margin's scenario built and written to `<out>/scenarios/margin-<name>.toml`.
pub fn prepare(m: &Manifest, opts: &StudyOptions) -> Result<Vec<PreparedMargin>, StudyError> {
    m.margins
        .iter()
        .map(|margin| {
            let scenario = write_scenario(
                m,
                "margin",
                &margin.as_variant(),
                &format!("margin-{}.toml", margin.name),
                opts,
            )
            .map_err(|why| StudyError::Margin {
                study: m.id.clone(),
                margin: margin.name.clone(),
                why,
            })?
            .path;
            Ok(PreparedMargin {
                margin: margin.clone(),
                scenario,
                folder: opts.out.join("margins").join(&margin.name),
            })
        })
        .collect()
}

/// Searches every margin, one after another (each search runs its trials on `opts.jobs` cores).
#[must_use]
pub fn measure(study: &str, prepared: &[PreparedMargin], opts: &StudyOptions) -> Vec<Measured> {
    prepared
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let measured = measure_one(study, i, p, opts);
            match &measured.outcome {
                Ok(r) => eprintln!(
                    "  margin {:<21} {:>6.1} s ({} trials)",
                    p.margin.name, measured.wall_s, r.trials
                ),
                Err(e) => eprintln!("  margin {:<21} FAILED: {e}", p.margin.name),
            }
            measured
        })
        .collect()
}

/// `aeroloop margin COPY ARGS --out DIR --json DIR.json --csv DIR.csv --run-id ID --jobs N`, its
/// table and its stderr kept beside the JSON.
fn measure_one(study: &str, index: usize, p: &PreparedMargin, opts: &StudyOptions) -> Measured {
    let start = Instant::now();
    let run_id = format!("m{study}-{}-{index}", std::process::id() % 1_000_000);
    let json = p.folder.with_extension("json");
    let table = p.folder.with_extension("txt");
    let stderr = p.folder.with_extension("stderr.txt");
    let mut command = Command::new(&opts.exe);
    command
        .arg("margin")
        .arg(&p.scenario)
        .args(&p.margin.args)
        .arg("--out")
        .arg(&p.folder)
        .arg("--json")
        .arg(&json)
        .arg("--csv")
        .arg(p.folder.with_extension("csv"))
        .args(["--run-id", &run_id, "--jobs", &opts.jobs.to_string()]);
    let outcome = run_child(&mut command, &table, &stderr).and_then(|()| {
        let text = std::fs::read_to_string(&json)
            .map_err(|e| format!("{}: cannot read: {e}", json.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", json.display()))
    });
    Measured {
        prepared: p.clone(),
        outcome,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(breaking: &str, margin_s: f64, unstable: Option<f64>) -> MarginRow {
        MarginRow {
            kind: "delay".into(),
            breaking: breaking.into(),
            loops: vec!["actuator_command:actuator[0]".into()],
            margin_s,
            first_unstable_s: unstable,
        }
    }

    #[test]
    fn the_worst_margin_is_the_smallest_of_its_breaking_and_says_when_it_is_a_bound() {
        let r = MarginResult {
            max_delay_s: 0.2,
            trials: 10,
            rows: vec![
                row("single", 0.17, Some(0.171)),
                row("single", 0.2, None),
                row("pairs", 0.2, None),
                MarginRow {
                    kind: "jitter".into(),
                    ..row("single", 0.01, Some(0.011))
                },
            ],
        };
        assert_eq!(r.worst("single"), Some((0.17, false)));
        assert_eq!(r.worst("pairs"), Some((0.2, true)));
        assert_eq!(r.worst("all"), None);
        assert_eq!(r.metric("delay_margin_single"), Some(0.17));
        assert_eq!(r.metric("delay_margin_all"), None);
        assert_eq!(r.metric("theta_peak"), None);
    }
}
