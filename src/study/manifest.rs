//! A study's manifest, `deploy/studies/<id>/study.toml`: the paper, its variants (a scenario plus
//! the keys it changes), the metrics read from their logs, the paper's claims as comparisons of
//! those metrics, and the figures. Everything a manifest names is checked when it loads, so a
//! typo is refused by key before any variant flies.
use crate::overrides::Override;
use serde::Deserialize;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// Why a manifest cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// The file cannot be read.
    #[error("{path}: cannot read the study manifest: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// Not TOML, or not a manifest's shape.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message (it names the key and line).
        message: String,
    },
    /// A value that parses but cannot be used.
    #[error("{path}: {key}: {why}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// The key, e.g. `claim[2].metric`.
        key: String,
        /// Why.
        why: String,
    },
}

/// The study, as its manifest declares it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The study's number, `000`…`004` (the folder's name).
    pub id: String,
    /// One line: what the study is.
    pub title: String,
    /// The paper (authors, title).
    pub paper: String,
    /// What differs from the paper (the F-16 standing in for the F-18, …), one item each.
    #[serde(default)]
    pub differs: Vec<String>,
    /// Said in the report after the claims (what the paper's text leaves out, findings).
    #[serde(default)]
    pub notes: Vec<String>,
    /// The variants flown.
    #[serde(rename = "variant")]
    pub variants: Vec<Variant>,
    /// The metrics computed from every variant's log.
    #[serde(default, rename = "metric")]
    pub metrics: Vec<Metric>,
    /// The paper's claims, each judged from the metrics.
    #[serde(default, rename = "claim")]
    pub claims: Vec<Claim>,
    /// The figures drawn.
    #[serde(default, rename = "figure")]
    pub figures: Vec<Figure>,
    /// The time-delay margins measured (`aeroloop margin`), each a row of the report's table.
    #[serde(default, rename = "margin")]
    pub margins: Vec<Margin>,
    /// The folder the manifest was read from (relative scenario paths are read from it).
    #[serde(skip)]
    pub dir: PathBuf,
}

/// One variant: a scenario, with keys set or removed.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    /// Its name (a-z, 0-9, '-', '.'): names its log, its scenario copy and its figure lines.
    pub name: String,
    /// The scenario, relative to the manifest's folder.
    pub scenario: PathBuf,
    /// Which figure or table of the paper it reproduces, and how it differs.
    pub reproduces: String,
    /// Dotted keys set to TOML values, e.g. `"controller.inner_loop.augmentation.law.gamma" = 5.0`.
    #[serde(default)]
    pub set: toml::Table,
    /// Dotted keys removed, e.g. `controller.inner_loop.augmentation` (the baseline alone).
    #[serde(default)]
    pub unset: Vec<String>,
}

impl Variant {
    /// Its changes as overrides, the sets first (in the manifest's key order), then the unsets.
    #[must_use]
    pub fn overrides(&self) -> Vec<Override> {
        self.set
            .iter()
            .map(|(k, v)| Override {
                key: k.clone(),
                value: Some(v.clone()),
            })
            .chain(self.unset.iter().map(|k| Override::unset(k)))
            .collect()
    }
}

/// One time-delay margin search: `aeroloop margin` on a scenario with keys changed, as a variant
/// is. Its results are the metrics [`MARGIN_METRICS`], which claims compare across margins as
/// they compare a metric across variants.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Margin {
    /// Its name (as a variant's): names its files and its row; claims name it.
    pub name: String,
    /// The scenario, relative to the manifest's folder.
    pub scenario: PathBuf,
    /// Which row of the paper's table it reproduces.
    pub reproduces: String,
    /// Dotted keys set to TOML values.
    #[serde(default)]
    pub set: toml::Table,
    /// Dotted keys removed.
    #[serde(default)]
    pub unset: Vec<String>,
    /// The search's options, as `aeroloop margin` takes them (`--channels 0,1,2`, `--break
    /// single,pairs`, …); the study gives the files, the run id and the jobs itself.
    #[serde(default)]
    pub args: Vec<String>,
    /// The paper's numbers for this row, in words (e.g. `0.043 s one loop, 0.043 s two`).
    #[serde(default)]
    pub paper: Option<String>,
}

impl Margin {
    /// Its scenario and changes, in a variant's shape (they are built the same way).
    #[must_use]
    pub fn as_variant(&self) -> Variant {
        Variant {
            name: self.name.clone(),
            scenario: self.scenario.clone(),
            reproduces: self.reproduces.clone(),
            set: self.set.clone(),
            unset: self.unset.clone(),
        }
    }
}

/// The metrics a margin search gives, s: the worst (smallest) delay margin with the loops broken
/// one at a time, two at a time, and all at once.
pub const MARGIN_METRICS: [&str; 3] = [
    "delay_margin_single",
    "delay_margin_pairs",
    "delay_margin_all",
];

/// The options of `aeroloop margin` a study sets itself, refused in a margin's `args`.
const MARGIN_ARGS_OF_THE_STUDY: [&str; 8] = [
    "--json",
    "--csv",
    "--out",
    "--run-id",
    "--set",
    "--unset",
    "--jobs",
    "--keep-trials",
];

/// How a metric reduces a signal's samples in its window to one number.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reduction {
    /// `√(∫ Σ v² dt)`: the L2 norm over the window.
    L2,
    /// `√(mean Σ v²)`.
    Rms,
    /// The largest `|v|` of any of the signals.
    Peak,
    /// `√(Σ v_last²)`: the magnitude at the window's last sample.
    Final,
    /// The mean of `|v|`, summed over the signals.
    MeanAbs,
    /// `Σ |v[k+1] − v[k]|`, summed over the signals: control activity (total variation).
    Activity,
    /// The time of the first non-finite sample of any of the signals (a departure: the plant's
    /// state overflowed), or the window's last sample time when every sample is finite. The one
    /// reduction a non-finite sample does not leave without a value.
    FiniteUntil,
}

impl Reduction {
    /// What it computes, in words.
    #[must_use]
    pub fn describe(self) -> &'static str {
        match self {
            Reduction::L2 => "L2 norm",
            Reduction::Rms => "RMS",
            Reduction::Peak => "peak |v|",
            Reduction::Final => "magnitude at the end",
            Reduction::MeanAbs => "mean |v|",
            Reduction::Activity => "total variation",
            Reduction::FiniteUntil => "finite until",
        }
    }
}

/// A number read from each variant's log.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Metric {
    /// Its name (what claims and the table call it).
    pub name: String,
    /// What it is, for the report.
    pub label: String,
    /// The signals, `TOPIC[/SOURCE].FIELD` (as `aeroloop log plot` takes them).
    pub signals: Vec<String>,
    /// The reduction.
    pub kind: Reduction,
    /// The window's start, simulated s (default: the log's start).
    #[serde(default)]
    pub from_s: Option<f64>,
    /// The window's end, simulated s (default: the log's end).
    #[serde(default)]
    pub to_s: Option<f64>,
    /// Each value multiplied by this before reducing (e.g. 57.29578 for degrees).
    #[serde(default = "one")]
    pub scale: f64,
    /// Subtracted from each scaled value before reducing (e.g. a true value, for an error).
    #[serde(default)]
    pub offset: f64,
    /// The unit after scaling, for the report.
    #[serde(default)]
    pub unit: String,
    /// The variants it is computed for (default: every one) — a window past a shorter flight's
    /// end is left out rather than reported missing.
    #[serde(default)]
    pub variants: Vec<String>,
}

impl Metric {
    /// Whether it is computed for `variant`.
    #[must_use]
    pub fn applies_to(&self, variant: &str) -> bool {
        self.variants.is_empty() || self.variants.iter().any(|v| v == variant)
    }
}

fn one() -> f64 {
    1.0
}

/// A claim of the paper, judged from one metric.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Claim {
    /// The claim as the paper makes it.
    pub says: String,
    /// Where the paper makes it (figure, table, section).
    pub paper: String,
    /// The metric it is judged by.
    pub metric: String,
    /// Holds when the metric increases strictly along these variants, each at least `ratio`
    /// times the one before: `["gamma-50", "gamma-0.5"]` says Γ = 50's metric is smaller than
    /// Γ = 0.5's.
    #[serde(default)]
    pub ascending: Vec<String>,
    /// Holds when the metric of every one of `variants` is below this.
    #[serde(default)]
    pub below: Option<f64>,
    /// Holds when the metric of every one of `variants` is above this.
    #[serde(default)]
    pub above: Option<f64>,
    /// Holds when the metric of every one of `variants` is within this fraction of the others'
    /// (largest ÷ smallest ≤ 1 + `close`): "behave almost alike".
    #[serde(default)]
    pub close: Option<f64>,
    /// The variants `below`, `above` or `close` judge.
    #[serde(default)]
    pub variants: Vec<String>,
    /// The factor each step of `ascending` must rise by (default 1: strictly).
    #[serde(default = "one")]
    pub ratio: f64,
    /// Whether this reproduction is expected to confirm it (default true). A claim known not to
    /// reproduce is kept, with `false` and a note saying why, so the report states it.
    #[serde(default = "yes")]
    pub expected: bool,
    /// Why, where it needs saying (a claim expected not to reproduce must say).
    #[serde(default)]
    pub note: Option<String>,
}

fn yes() -> bool {
    true
}

/// A figure: panels one above the other, each a signal of every listed variant overlaid.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Figure {
    /// Its file name (without `.png`).
    pub name: String,
    /// Its title.
    pub title: String,
    /// The paper's figure it corresponds to.
    pub paper: String,
    /// The variants overlaid on every panel.
    pub variants: Vec<String>,
    /// The panels.
    #[serde(rename = "panel")]
    pub panels: Vec<FigurePanel>,
}

/// One panel of a figure.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigurePanel {
    /// Its title.
    pub title: String,
    /// The signal, `TOPIC[/SOURCE].FIELD`.
    pub signal: String,
    /// Each value multiplied by this (e.g. 57.29578 for degrees).
    #[serde(default = "one")]
    pub scale: f64,
    /// The unit after scaling.
    #[serde(default)]
    pub unit: String,
    /// The y axis's range `[low, high]` after scaling; absent: the data's own. A departed variant's
    /// values would otherwise squash the others' into a flat line.
    #[serde(default)]
    pub y_range: Option<[f64; 2]>,
}

impl Manifest {
    /// Reads and checks the manifest at `path`.
    pub fn load(path: &Path) -> Result<Manifest, ManifestError> {
        let text = std::fs::read_to_string(path).map_err(|source| ManifestError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        let mut m: Manifest = toml::from_str(&text).map_err(|e| ManifestError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        m.dir = path.parent().unwrap_or(Path::new("")).to_path_buf();
        m.check().map_err(|(key, why)| ManifestError::Invalid {
            path: path.to_path_buf(),
            key,
            why,
        })?;
        Ok(m)
    }

    /// The variant named `name`.
    #[must_use]
    pub fn variant(&self, name: &str) -> Option<&Variant> {
        self.variants.iter().find(|v| v.name == name)
    }

    /// The metric named `name`.
    #[must_use]
    pub fn metric(&self, name: &str) -> Option<&Metric> {
        self.metrics.iter().find(|m| m.name == name)
    }

    /// Every name resolves, every number is usable: `Err((key, why))` otherwise.
    fn check(&self) -> Result<(), (String, String)> {
        let bad = |key: String, why: String| Err((key, why));
        if self.id.is_empty() || !self.id.bytes().all(|b| b.is_ascii_digit()) {
            return bad("id".into(), format!("{:?} is not a study number", self.id));
        }
        if self.variants.is_empty() {
            return bad(
                "variant".into(),
                "a study needs at least one [[variant]]".into(),
            );
        }
        let mut names = BTreeSet::new();
        let named = self
            .variants
            .iter()
            .enumerate()
            .map(|(i, v)| (format!("variant[{i}]"), &v.name, &v.scenario))
            .chain(
                self.margins
                    .iter()
                    .enumerate()
                    .map(|(i, m)| (format!("margin[{i}]"), &m.name, &m.scenario)),
            );
        for (key, name, scenario) in named {
            let ok = !name.is_empty()
                && name.len() <= 40
                && name.bytes().all(|b| {
                    b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'.'
                })
                && !name.starts_with('.');
            if !ok {
                return bad(
                    format!("{key}.name"),
                    format!("{name:?}: use 1 to 40 of a-z, 0-9, '-' and '.'"),
                );
            }
            if !names.insert(name.as_str()) {
                return bad(
                    format!("{key}.name"),
                    format!("{name:?} is named twice (variants and margins share names)"),
                );
            }
            let scenario = self.dir.join(scenario);
            if !scenario.is_file() {
                return bad(
                    format!("{key}.scenario"),
                    format!("{} is not a file", scenario.display()),
                );
            }
        }
        for (i, m) in self.margins.iter().enumerate() {
            for (j, a) in m.args.iter().enumerate() {
                let flag = a.split('=').next().unwrap_or(a);
                if MARGIN_ARGS_OF_THE_STUDY.contains(&flag) {
                    return bad(
                        format!("margin[{i}].args[{j}]"),
                        format!("{a}: the study sets {flag} itself (changes go in set/unset)"),
                    );
                }
                if j == 0 && !a.starts_with("--") {
                    return bad(
                        format!("margin[{i}].args[{j}]"),
                        format!("{a:?}: the scenario is the margin's own; args are options"),
                    );
                }
            }
        }
        let known_variant = |key: String, name: &str| -> Result<(), (String, String)> {
            if self.variant(name).is_some() {
                Ok(())
            } else {
                Err((
                    key,
                    format!(
                        "no variant {name:?} (variants: {})",
                        self.variants
                            .iter()
                            .map(|v| v.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ))
            }
        };
        let mut metric_names = BTreeSet::new();
        for (i, m) in self.metrics.iter().enumerate() {
            if MARGIN_METRICS.contains(&m.name.as_str()) {
                return bad(
                    format!("metric[{i}].name"),
                    format!(
                        "{:?} is a margin's metric, given by the [[margin]] searches",
                        m.name
                    ),
                );
            }
            if !metric_names.insert(m.name.as_str()) {
                return bad(
                    format!("metric[{i}].name"),
                    format!("{:?} is named twice", m.name),
                );
            }
            if m.signals.is_empty() {
                return bad(format!("metric[{i}].signals"), "no signal".into());
            }
            for (j, s) in m.signals.iter().enumerate() {
                if let Err(e) = s.parse::<aeroloop_runtime::log::SignalRef>() {
                    return bad(format!("metric[{i}].signals[{j}]"), e.to_string());
                }
            }
            if !m.offset.is_finite() {
                return bad(
                    format!("metric[{i}].offset"),
                    format!("{} is not finite", m.offset),
                );
            }
            if !m.scale.is_finite() || m.scale == 0.0 {
                return bad(
                    format!("metric[{i}].scale"),
                    format!("{} is not a finite, non-zero factor", m.scale),
                );
            }
            for (key, t) in [("from_s", m.from_s), ("to_s", m.to_s)] {
                if let Some(t) = t.filter(|t| !t.is_finite() || *t < 0.0) {
                    return bad(format!("metric[{i}].{key}"), format!("{t} is not a time"));
                }
            }
            for (j, v) in m.variants.iter().enumerate() {
                known_variant(format!("metric[{i}].variants[{j}]"), v)?;
            }
            if let (Some(a), Some(b)) = (m.from_s, m.to_s) {
                if b <= a {
                    return bad(
                        format!("metric[{i}].to_s"),
                        format!("{b} is not after from_s {a}"),
                    );
                }
            }
        }
        let known_margin = |key: String, name: &str| -> Result<(), (String, String)> {
            if self.margins.iter().any(|m| m.name == name) {
                Ok(())
            } else {
                Err((
                    key,
                    format!(
                        "no margin {name:?} (margins: {})",
                        self.margins
                            .iter()
                            .map(|m| m.name.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                ))
            }
        };
        for (i, c) in self.claims.iter().enumerate() {
            let on_margins = MARGIN_METRICS.contains(&c.metric.as_str());
            if on_margins {
                // Judged on margins, named where variants would be.
                for (j, v) in c.ascending.iter().enumerate() {
                    known_margin(format!("claim[{i}].ascending[{j}]"), v)?;
                }
                for (j, v) in c.variants.iter().enumerate() {
                    known_margin(format!("claim[{i}].variants[{j}]"), v)?;
                }
            }
            let metric = self.metric(&c.metric);
            if metric.is_none() && !on_margins {
                return bad(
                    format!("claim[{i}].metric"),
                    format!(
                        "no metric {:?} (nor a margin's: {})",
                        c.metric,
                        MARGIN_METRICS.join(", ")
                    ),
                );
            }
            if let Some(v) = metric.and_then(|metric| {
                c.ascending
                    .iter()
                    .chain(&c.variants)
                    .find(|v| !metric.applies_to(v))
            }) {
                return bad(
                    format!("claim[{i}]"),
                    format!(
                        "metric {:?} is not computed for variant {v:?} (its variants)",
                        c.metric
                    ),
                );
            }
            let forms = usize::from(!c.ascending.is_empty())
                + usize::from(c.below.is_some())
                + usize::from(c.above.is_some())
                + usize::from(c.close.is_some());
            if forms != 1 {
                return bad(
                    format!("claim[{i}]"),
                    "give exactly one of ascending, below, above, close".into(),
                );
            }
            if let Some(x) = c.close.filter(|x| !x.is_finite() || *x < 0.0) {
                return bad(
                    format!("claim[{i}].close"),
                    format!("{x} is not a fraction ≥ 0"),
                );
            }
            if c.close.is_some() && c.variants.len() < 2 {
                return bad(
                    format!("claim[{i}].variants"),
                    "close compares at least two variants".into(),
                );
            }
            if !c.ascending.is_empty() {
                if c.ascending.len() < 2 {
                    return bad(
                        format!("claim[{i}].ascending"),
                        "name at least two variants".into(),
                    );
                }
                if !c.variants.is_empty() {
                    return bad(
                        format!("claim[{i}].variants"),
                        "ascending names its own variants".into(),
                    );
                }
                for (j, v) in c.ascending.iter().enumerate().filter(|_| !on_margins) {
                    known_variant(format!("claim[{i}].ascending[{j}]"), v)?;
                }
            } else {
                if c.variants.is_empty() {
                    return bad(
                        format!("claim[{i}].variants"),
                        "below, above and close judge the variants named here".into(),
                    );
                }
                for (j, v) in c.variants.iter().enumerate().filter(|_| !on_margins) {
                    known_variant(format!("claim[{i}].variants[{j}]"), v)?;
                }
                if let Some(x) = c.below.or(c.above).filter(|x| !x.is_finite()) {
                    return bad(format!("claim[{i}]"), format!("{x} is not a bound"));
                }
            }
            if !c.ratio.is_finite() || c.ratio < 1.0 {
                return bad(
                    format!("claim[{i}].ratio"),
                    format!("{} is not a factor ≥ 1", c.ratio),
                );
            }
            if !c.expected && c.note.is_none() {
                return bad(
                    format!("claim[{i}].note"),
                    "a claim expected not to reproduce must say why".into(),
                );
            }
        }
        let mut figure_names = BTreeSet::new();
        for (i, f) in self.figures.iter().enumerate() {
            let ok = !f.name.is_empty()
                && f.name
                    .bytes()
                    .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-');
            if !ok || !figure_names.insert(f.name.as_str()) {
                return bad(
                    format!("figure[{i}].name"),
                    format!("{:?}: a unique name of a-z, 0-9 and '-'", f.name),
                );
            }
            if f.variants.is_empty() || f.panels.is_empty() {
                return bad(
                    format!("figure[{i}]"),
                    "a figure needs variants and at least one [[figure.panel]]".into(),
                );
            }
            for (j, v) in f.variants.iter().enumerate() {
                known_variant(format!("figure[{i}].variants[{j}]"), v)?;
            }
            for (j, p) in f.panels.iter().enumerate() {
                if let Err(e) = p.signal.parse::<aeroloop_runtime::log::SignalRef>() {
                    return bad(format!("figure[{i}].panel[{j}].signal"), e.to_string());
                }
                if !p.scale.is_finite() || p.scale == 0.0 {
                    return bad(
                        format!("figure[{i}].panel[{j}].scale"),
                        format!("{} is not a finite, non-zero factor", p.scale),
                    );
                }
                if let Some([lo, hi]) = p.y_range {
                    if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                        return bad(
                            format!("figure[{i}].panel[{j}].y_range"),
                            format!("[{lo}, {hi}] is not a finite range with low < high"),
                        );
                    }
                }
            }
        }
        Ok(())
    }
}
