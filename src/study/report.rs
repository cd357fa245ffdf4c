//! A flown study's report: the metrics of every variant, the claims judged, the figures drawn
//! (with the data each plots beside it as CSV), `report.md`, `report.json` and `metrics.csv`.
use super::manifest::{Manifest, MARGIN_METRICS};
use super::margins::{MarginResult, Measured};
use super::metrics::{compute, judge, sig, Judged, MetricValue, Verdict};
use super::{describe_changes, Flown, StudyError, StudyOptions};
use crate::plot::{self, Panel};
use aeroloop_runtime::log::{read_series, Series};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::Path;

/// The report, as `report.json` holds it.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// The study.
    pub id: String,
    /// Its title.
    pub title: String,
    /// The command that made it.
    pub command: String,
    /// Variants flown at once.
    pub jobs: usize,
    /// The whole study's wall time, s (flying, reading, drawing).
    pub wall_s: f64,
    /// The variants' own wall times added up, s.
    pub variants_wall_s: f64,
    /// Every variant shortened to this, if it was.
    pub shortened_to_s: Option<f64>,
    /// The variants.
    pub variants: Vec<VariantReport>,
    /// The claims judged.
    pub claims: Vec<ClaimReport>,
    /// The figures drawn (file names under `figures/`).
    pub figures: Vec<FigureReport>,
    /// The time-delay margins searched.
    pub margins: Vec<MarginReport>,
}

/// One margin's row.
#[derive(Debug, Clone, Serialize)]
pub struct MarginReport {
    /// Its name.
    pub name: String,
    /// What it reproduces.
    pub reproduces: String,
    /// Its changes to its scenario.
    pub changes: String,
    /// Its base scenario.
    pub scenario: String,
    /// The search's options.
    pub args: String,
    /// The paper's numbers, in words.
    pub paper: Option<String>,
    /// Its wall time, s.
    pub wall_s: f64,
    /// `None` when the search ended well, else why not.
    pub failed: Option<String>,
    /// What it found.
    pub result: Option<MarginResult>,
}

/// One variant's line.
#[derive(Debug, Clone, Serialize)]
pub struct VariantReport {
    /// Its name.
    pub name: String,
    /// What it reproduces.
    pub reproduces: String,
    /// Its changes to its scenario.
    pub changes: String,
    /// Its base scenario.
    pub scenario: String,
    /// Its log (relative to the report folder).
    pub log: String,
    /// Its wall time, s.
    pub wall_s: f64,
    /// `None` when its group ended well, else why not.
    pub failed: Option<String>,
    /// Its metrics by name (`None`: no value, see `metric_errors`).
    pub metrics: BTreeMap<String, Option<f64>>,
    /// Why a metric has no value.
    pub metric_errors: BTreeMap<String, String>,
}

/// One claim judged.
#[derive(Debug, Clone, Serialize)]
pub struct ClaimReport {
    /// The claim.
    pub says: String,
    /// Where the paper makes it.
    pub paper: String,
    /// The metric.
    pub metric: String,
    /// The verdict.
    pub verdict: Verdict,
    /// Whether the manifest expects it confirmed.
    pub expected: bool,
    /// The numbers.
    pub evidence: String,
    /// The manifest's note.
    pub note: Option<String>,
}

impl ClaimReport {
    /// Whether the verdict is the one the manifest expects.
    #[must_use]
    pub fn as_expected(&self) -> bool {
        matches!(
            (self.verdict, self.expected),
            (Verdict::Confirmed, true) | (Verdict::NotConfirmed, false)
        )
    }
}

/// One figure.
#[derive(Debug, Clone, Serialize)]
pub struct FigureReport {
    /// Its name.
    pub name: String,
    /// Its PNG, relative to the report folder.
    pub png: String,
    /// The data it plots, relative to the report folder: `panel,variant,t_s,value`.
    pub data: String,
    /// `None` when drawn, else why not.
    pub failed: Option<String>,
}

/// The signals every variant needs: its metrics' and the figures it appears in.
fn signals_of(m: &Manifest, variant: &str) -> Vec<String> {
    let mut s = BTreeSet::new();
    for metric in m.metrics.iter().filter(|x| x.applies_to(variant)) {
        s.extend(metric.signals.iter().cloned());
    }
    for f in m
        .figures
        .iter()
        .filter(|f| f.variants.iter().any(|v| v == variant))
    {
        s.extend(f.panels.iter().map(|p| p.signal.clone()));
    }
    s.into_iter().collect()
}

/// The series of `signals` from `log`: read in one pass, or one by one when some cannot be
/// read (each then with its own error).
fn read_all(log: &Path, signals: &[String]) -> BTreeMap<String, Result<Series, String>> {
    match read_series(log, signals) {
        Ok(all) => signals
            .iter()
            .cloned()
            .zip(all.into_iter().map(Ok))
            .collect(),
        Err(_) => signals
            .iter()
            .map(|s| {
                let one = read_series(log, std::slice::from_ref(s))
                    .map_err(|e| e.to_string())
                    .and_then(|mut v| v.pop().ok_or_else(|| format!("{s}: nothing read")));
                (s.clone(), one)
            })
            .collect(),
    }
}

/// Reads the logs, judges, draws and writes the report folder.
pub fn write(
    m: &Manifest,
    flown: &[Flown],
    measured: &[Measured],
    opts: &StudyOptions,
    started: std::time::Instant,
) -> Result<Report, StudyError> {
    let out = &opts.out;
    // Every variant's series, once.
    let mut series: BTreeMap<String, BTreeMap<String, Result<Series, String>>> = BTreeMap::new();
    for f in flown {
        let name = f.prepared.variant.name.clone();
        let signals = signals_of(m, &name);
        let read = match &f.outcome {
            Ok(()) => read_all(&f.prepared.log, &signals),
            Err(e) => signals
                .into_iter()
                .map(|s| (s, Err(format!("the run failed: {e}"))))
                .collect(),
        };
        series.insert(name, read);
    }
    // Metrics by metric, then by variant.
    let mut values: BTreeMap<String, BTreeMap<String, MetricValue>> = BTreeMap::new();
    for metric in &m.metrics {
        let by_variant = values.entry(metric.name.clone()).or_default();
        for f in flown
            .iter()
            .filter(|f| metric.applies_to(&f.prepared.variant.name))
        {
            let name = &f.prepared.variant.name;
            // The series read once per variant, lent to every metric (not copied).
            let got: Result<Vec<&Series>, String> = metric
                .signals
                .iter()
                .map(|s| match series.get(name).and_then(|v| v.get(s)) {
                    Some(Ok(x)) => Ok(x),
                    Some(Err(e)) => Err(e.clone()),
                    None => Err(format!("{s}: not read")),
                })
                .collect();
            by_variant.insert(name.clone(), got.and_then(|s| compute(metric, s)));
        }
    }
    // The margins' metrics, by margin.
    for name in MARGIN_METRICS {
        let by_margin = values.entry(name.to_string()).or_default();
        for x in measured {
            let value = match &x.outcome {
                Ok(r) => r
                    .metric(name)
                    .ok_or_else(|| format!("the search broke no loops that way ({name})")),
                Err(e) => Err(format!("the search failed: {e}")),
            };
            by_margin.insert(x.prepared.margin.name.clone(), value);
        }
    }
    let claims: Vec<ClaimReport> = m
        .claims
        .iter()
        .map(|c| {
            let unit = m.metric(&c.metric).map_or(
                if MARGIN_METRICS.contains(&c.metric.as_str()) {
                    "s"
                } else {
                    ""
                },
                |x| x.unit.as_str(),
            );
            let empty = BTreeMap::new();
            let Judged { verdict, evidence } =
                judge(c, values.get(&c.metric).unwrap_or(&empty), unit);
            ClaimReport {
                says: c.says.clone(),
                paper: c.paper.clone(),
                metric: c.metric.clone(),
                verdict,
                expected: c.expected,
                evidence,
                note: c.note.clone(),
            }
        })
        .collect();
    let figures = m
        .figures
        .iter()
        .map(|f| draw_figure(out, f, &series))
        .collect::<Result<Vec<_>, _>>()?;
    let variants: Vec<VariantReport> = flown
        .iter()
        .map(|f| {
            let v = &f.prepared.variant;
            let mut metrics = BTreeMap::new();
            let mut metric_errors = BTreeMap::new();
            for metric in &m.metrics {
                let value = values.get(&metric.name).and_then(|x| x.get(&v.name));
                match value {
                    Some(Ok(x)) => {
                        metrics.insert(metric.name.clone(), Some(*x));
                    }
                    Some(Err(e)) => {
                        metrics.insert(metric.name.clone(), None);
                        metric_errors.insert(metric.name.clone(), e.clone());
                    }
                    // Not computed for this variant.
                    None => {}
                }
            }
            VariantReport {
                name: v.name.clone(),
                reproduces: v.reproduces.clone(),
                changes: describe_changes(v),
                scenario: v.scenario.display().to_string(),
                log: format!("logs/{}.alog", v.name),
                wall_s: f.wall_s,
                failed: f.outcome.clone().err(),
                metrics,
                metric_errors,
            }
        })
        .collect();
    let report = Report {
        id: m.id.clone(),
        title: m.title.clone(),
        command: opts.command.clone(),
        jobs: opts.jobs,
        wall_s: started.elapsed().as_secs_f64(),
        variants_wall_s: flown.iter().map(|f| f.wall_s).sum(),
        shortened_to_s: opts.duration_s,
        variants,
        claims,
        figures,
        margins: measured
            .iter()
            .map(|x| {
                let margin = &x.prepared.margin;
                MarginReport {
                    name: margin.name.clone(),
                    reproduces: margin.reproduces.clone(),
                    changes: describe_changes(&margin.as_variant()),
                    scenario: margin.scenario.display().to_string(),
                    args: margin.args.join(" "),
                    paper: margin.paper.clone(),
                    wall_s: x.wall_s,
                    failed: x.outcome.clone().err(),
                    result: x.outcome.clone().ok(),
                }
            })
            .collect(),
    };
    let write = |name: &str, text: String| {
        let path = out.join(name);
        std::fs::write(&path, text).map_err(|e| StudyError::Output {
            path,
            why: format!("cannot write: {e}"),
        })
    };
    write("metrics.csv", metrics_csv(m, &report))?;
    write("report.md", markdown(m, &report))?;
    let json = serde_json::to_string_pretty(&report).map_err(|e| StudyError::Output {
        path: out.join("report.json"),
        why: e.to_string(),
    })?;
    write("report.json", json + "\n")?;
    Ok(report)
}

/// Draws one figure and writes the data it plots; a figure that cannot be drawn (a variant
/// failed) is reported as such, not fatal.
fn draw_figure(
    out: &Path,
    f: &super::manifest::Figure,
    series: &BTreeMap<String, BTreeMap<String, Result<Series, String>>>,
) -> Result<FigureReport, StudyError> {
    let png = format!("figures/{}.png", f.name);
    let data = format!("figures/{}.csv", f.name);
    let mut panels = Vec::new();
    let mut csv = String::from("panel,variant,t_s,value\n");
    let mut missing = Vec::new();
    for p in &f.panels {
        let mut lines = Vec::new();
        for v in &f.variants {
            match series.get(v).and_then(|s| s.get(&p.signal)) {
                Some(Ok(s)) => {
                    let points: Vec<(f64, f64)> =
                        s.points.iter().map(|(t, x)| (*t, x * p.scale)).collect();
                    for (t, x) in &points {
                        let _ = writeln!(csv, "{},{},{t},{x}", csv_field(&p.title), v);
                    }
                    lines.push(Series {
                        label: v.clone(),
                        unit: p.unit.clone(),
                        points,
                    });
                }
                Some(Err(e)) => missing.push(format!("{v}: {e}")),
                None => missing.push(format!("{v}: {} not read", p.signal)),
            }
        }
        let title = if p.unit.is_empty() {
            format!("{} ({})", p.title, p.signal)
        } else {
            format!("{} [{}] ({})", p.title, p.unit, p.signal)
        };
        let mut panel = Panel::overlaid(&title, lines);
        if !p.unit.is_empty() {
            panel.y_label = p.unit.clone();
        }
        panel.y_range = p.y_range.map(|[lo, hi]| (lo, hi));
        panels.push(panel);
    }
    let data_path = out.join(&data);
    std::fs::write(&data_path, csv).map_err(|e| StudyError::Output {
        path: data_path,
        why: format!("cannot write: {e}"),
    })?;
    let failed = if missing.is_empty() {
        plot::draw(
            &out.join(&png),
            &format!("{} — {}", f.title, f.paper),
            &panels,
        )
        .err()
        .map(|e| e.to_string())
    } else {
        Some(missing.join("; "))
    };
    Ok(FigureReport {
        name: f.name.clone(),
        png,
        data,
        failed,
    })
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn metrics_csv(m: &Manifest, r: &Report) -> String {
    let mut s = String::from("variant");
    for metric in &m.metrics {
        s.push(',');
        s.push_str(&metric.name);
    }
    s.push('\n');
    for v in &r.variants {
        s.push_str(&v.name);
        for metric in &m.metrics {
            s.push(',');
            if let Some(Some(x)) = v.metrics.get(&metric.name) {
                let _ = write!(s, "{x}");
            }
        }
        s.push('\n');
    }
    s
}

/// A table cell: no pipes or line breaks.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn markdown(m: &Manifest, r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Study {} — {}\n", m.id, m.title);
    let _ = writeln!(s, "{}\n", m.paper);
    let _ = writeln!(
        s,
        "Reproduced with `{}` (aeroloop {}).",
        r.command,
        env!("CARGO_PKG_VERSION")
    );
    if let Some(d) = r.shortened_to_s {
        let _ = writeln!(
            s,
            "**Shortened**: every variant and margin search flown for at most {d} s of simulated time; claims about later times are judged on what was flown."
        );
    }
    let _ = writeln!(
        s,
        "\nWall time {:.1} s for {} variants, {} at once (their own wall times add up to {:.1} s).\n",
        r.wall_s,
        r.variants.len(),
        r.jobs,
        r.variants_wall_s
    );
    let expected = r.claims.iter().filter(|c| c.as_expected()).count();
    let _ = writeln!(
        s,
        "## Claims\n\n{} of {} claims judged as expected ({} confirmed).\n",
        expected,
        r.claims.len(),
        r.claims
            .iter()
            .filter(|c| c.verdict == Verdict::Confirmed)
            .count()
    );
    let _ = writeln!(s, "| # | the paper says | where | verdict | the numbers |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for (i, c) in r.claims.iter().enumerate() {
        let verdict = match (c.verdict, c.as_expected()) {
            (Verdict::Confirmed, true) => "confirmed".to_string(),
            (Verdict::NotConfirmed, true) => "not reproduced (expected, see note)".to_string(),
            (Verdict::Confirmed, false) => {
                "confirmed (UNEXPECTED: the note says it does not reproduce)".to_string()
            }
            (Verdict::NotConfirmed, false) => "NOT CONFIRMED".to_string(),
            (Verdict::Undecided, _) => "UNDECIDED".to_string(),
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {}: {} |",
            i + 1,
            cell(&c.says),
            cell(&c.paper),
            verdict,
            cell(&c.metric),
            cell(&c.evidence)
        );
    }
    let notes: Vec<(usize, &String)> = r
        .claims
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.note.as_ref().map(|n| (i + 1, n)))
        .collect();
    if !notes.is_empty() {
        let _ = writeln!(s);
        for (i, n) in notes {
            let _ = writeln!(s, "- Claim {i}: {n}");
        }
    }
    let _ = writeln!(s, "\n## Metrics\n");
    let _ = write!(s, "| variant |");
    for metric in &m.metrics {
        let unit = if metric.unit.is_empty() {
            String::new()
        } else {
            format!(" [{}]", metric.unit)
        };
        let _ = write!(s, " {}{} |", cell(&metric.name), cell(&unit));
    }
    let _ = writeln!(s);
    let _ = writeln!(s, "|---|{}", "---|".repeat(m.metrics.len()));
    for v in &r.variants {
        let _ = write!(s, "| {} |", v.name);
        for metric in &m.metrics {
            match v.metrics.get(&metric.name) {
                Some(Some(x)) => {
                    let _ = write!(s, " {} |", sig(*x));
                }
                _ => {
                    let _ = write!(s, " — |");
                }
            }
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s);
    for metric in &m.metrics {
        let window = match (metric.from_s, metric.to_s) {
            (None, None) => String::new(),
            (a, b) => format!(
                ", from {} to {}",
                a.map_or("the start".to_string(), |t| format!("{t} s")),
                b.map_or("the end".to_string(), |t| format!("{t} s"))
            ),
        };
        let _ = writeln!(
            s,
            "- `{}`: {} ({} of {}{window}).",
            metric.name,
            metric.label,
            metric.kind.describe(),
            metric.signals.join(", ")
        );
    }
    let failed: Vec<&super::report::VariantReport> = r
        .variants
        .iter()
        .filter(|v| !v.metric_errors.is_empty())
        .collect();
    for v in failed {
        for (k, e) in &v.metric_errors {
            let _ = writeln!(s, "- {} has no `{k}`: {e}", v.name);
        }
    }
    if !r.margins.is_empty() {
        margins_markdown(&mut s, r);
    }
    let _ = writeln!(s, "\n## Figures\n");
    for (f, fr) in m.figures.iter().zip(&r.figures) {
        let _ = writeln!(s, "### {} ({})\n", f.title, f.paper);
        match &fr.failed {
            None => {
                let _ = writeln!(
                    s,
                    "![{}]({})\n\nData: [{}]({})\n",
                    f.title, fr.png, fr.data, fr.data
                );
            }
            Some(e) => {
                let _ = writeln!(s, "Not drawn: {e}\n");
            }
        }
    }
    let _ = writeln!(s, "## Variants\n");
    let _ = writeln!(
        s,
        "| variant | reproduces | scenario | changes | wall s | ended |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for v in &r.variants {
        let _ = writeln!(
            s,
            "| {} | {} | `{}` | {} | {:.1} | {} |",
            v.name,
            cell(&v.reproduces),
            cell(&v.scenario),
            cell(&v.changes),
            v.wall_s,
            v.failed.as_deref().map_or("well".to_string(), cell)
        );
    }
    let _ = writeln!(
        s,
        "\nEach variant's scenario as flown is in `scenarios/` (`aeroloop run scenarios/<variant>.toml` flies it again); its log, summary and stderr in `logs/`."
    );
    if !m.differs.is_empty() {
        let _ = writeln!(s, "\n## What differs from the paper\n");
        for d in &m.differs {
            let _ = writeln!(s, "- {d}");
        }
    }
    if !m.notes.is_empty() {
        let _ = writeln!(s, "\n## Notes\n");
        for n in &m.notes {
            let _ = writeln!(s, "- {n}");
        }
    }
    s
}

/// The margins' table: a column per set of loops broken (in the order searched), the worst with
/// one, two and all broken, the paper's numbers; then each margin's search and changes.
fn margins_markdown(s: &mut String, r: &Report) {
    let found: Vec<(&MarginReport, &MarginResult)> = r
        .margins
        .iter()
        .filter_map(|x| x.result.as_ref().map(|res| (x, res)))
        .collect();
    let mut columns: Vec<String> = Vec::new();
    let label = |loops: &[String]| loops.join(" + ");
    for (_, res) in &found {
        for row in res.rows.iter().filter(|x| x.kind == "delay") {
            let l = label(&row.loops);
            if !columns.contains(&l) {
                columns.push(l);
            }
        }
    }
    // Loops that are channels of one link are shown by their channel.
    let prefix = columns
        .iter()
        .flat_map(|c| c.split(" + "))
        .map(|l| l.split_once('[').map_or(l, |(p, _)| p))
        .fold(None, |acc: Option<Option<&str>>, p| match acc {
            None => Some(Some(p)),
            Some(Some(q)) if q == p => Some(Some(q)),
            _ => Some(None),
        })
        .flatten();
    let short = |c: &str| match prefix {
        Some(p) => c.replace(p, ""),
        None => c.to_string(),
    };
    let _ = writeln!(s, "\n## Delay margins\n");
    let _ = writeln!(
        s,
        "The largest delay added on the loops broken that keeps the loop stable, s (`aeroloop margin`: bisected on the base tick, each margin confirmed by a process group; `> x`: stable up to the largest delay tried).{}\n",
        prefix.map_or(String::new(), |p| format!(" The loops are the channels of `{p}`."))
    );
    let _ = write!(s, "| margin |");
    for c in &columns {
        let _ = write!(s, " {} |", cell(&short(c)));
    }
    let _ = writeln!(s, " worst: one / two / all | the paper |");
    let _ = writeln!(s, "|---|{}---|---|", "---|".repeat(columns.len()));
    // Margins are multiples of the base tick: three decimals (ms) say them exactly at 1 kHz.
    let number = |x: f64, bound: bool| {
        if bound {
            format!("> {x:.3}")
        } else {
            format!("{x:.3}")
        }
    };
    for (x, res) in &found {
        let _ = write!(s, "| {} |", x.name);
        for c in &columns {
            let row = res
                .rows
                .iter()
                .find(|row| row.kind == "delay" && label(&row.loops) == *c);
            let text = row.map_or("—".to_string(), |row| {
                number(row.margin_s, row.first_unstable_s.is_none())
            });
            let _ = write!(s, " {text} |");
        }
        let worst: Vec<String> = ["single", "pairs", "all"]
            .iter()
            .map(|b| {
                res.worst(b)
                    .map_or("—".to_string(), |(v, bound)| number(v, bound))
            })
            .collect();
        let _ = writeln!(
            s,
            " {} | {} |",
            worst.join(" / "),
            cell(x.paper.as_deref().unwrap_or("—"))
        );
    }
    let _ = writeln!(s);
    for x in &r.margins {
        match &x.failed {
            None => {
                let _ = writeln!(
                    s,
                    "- `{}`: {} — `{}` with {}; `aeroloop margin {}` ({:.1} s, {} trials; its table, JSON, CSV and confirmations in `margins/`).",
                    x.name,
                    x.reproduces,
                    x.scenario,
                    x.changes,
                    x.args,
                    x.wall_s,
                    x.result.as_ref().map_or(0, |r| r.trials)
                );
            }
            Some(e) => {
                let _ = writeln!(s, "- `{}`: the search FAILED: {}", x.name, cell(e));
            }
        }
    }
}
