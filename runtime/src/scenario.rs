//! Scenario loading: a TOML file to a typed, validated value, or errors that name the file, the
//! line and the full dotted key, like a compiler's diagnostics.
//!
//! A scenario's top-level type belongs to the binary (it composes the runtime's sections below with
//! the components' configs), so [`load`] is generic over it and takes the semantic validation as a
//! closure. Loading runs three checks, each reported with its own [`ScenarioLoadError`] variant:
//! 1. TOML syntax ([`ScenarioLoadError::Syntax`]);
//! 2. structure against the type: unknown keys (every section is `deny_unknown_fields`), missing
//!    fields, wrong types ([`ScenarioLoadError::Structure`]);
//! 3. values: every [`ValueError`] the validation returns, all at once, each located in the file
//!    ([`ScenarioLoadError::Values`]).
//!
//! Design decision: validation returns key paths (`"nodes.plant.rate_divider"`) and this module
//! finds them in the parsed document's spans, instead of deserializing every field as
//! `toml::Spanned<T>`. The config types stay plain (cores take them as they are) and the location
//! logic lives in one place.
//!
//! ```
//! use aeroloop_runtime::scenario::{load_str, RunSection, ScenarioLoadError};
//! use std::path::Path;
//! #[derive(serde::Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Scenario { run: RunSection }
//! let text = "[run]\nname = \"hover\"\nduration_s = -1.0\n";
//! let err = load_str::<Scenario>(Path::new("x.toml"), text, |s| s.run.validate("run"))
//!     .err()
//!     .unwrap();
//! assert_eq!(err.to_string(), "x.toml:3:1: run.duration_s: must be finite and > 0, got -1");
//! ```
use aeroloop_schemas::NodeRole;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::io;
use std::ops::Range;
use std::path::{Path, PathBuf};
use toml::de::{DeTable, DeValue};
use toml::Spanned;

/// A loaded scenario: the value, and the text and path it came from (the log keeps both).
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded<T> {
    /// The validated value.
    pub value: T,
    /// The file's text as read.
    pub text: String,
    /// The file's path as given.
    pub path: PathBuf,
}

/// A semantic problem with one value, found by validation.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ValueError {
    /// Full dotted key path, e.g. `controller.epsilon`, `nodes.plant.rate_divider`,
    /// `fault[1].at_s` (array elements by index).
    pub key: String,
    /// What is wrong, e.g. `must be > 0, got -0.1`.
    pub reason: String,
}

impl ValueError {
    /// A value error for `key`.
    #[must_use]
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        ValueError {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// A [`ValueError`] with its place in the file (1-based line and column: the key's, or, when the
/// key is absent and a default was used, its table's).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LocatedValueError {
    /// Line, from 1.
    pub line: usize,
    /// Column, from 1, in characters.
    pub column: usize,
    /// Full dotted key path.
    pub key: String,
    /// What is wrong.
    pub reason: String,
}

/// Why a scenario could not be loaded. `Display` reads like a compiler diagnostic:
/// `deploy/x.toml:12:1: controller.epsilon: must be > 0, got -0.1`.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioLoadError {
    /// The file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// The file is not valid TOML.
    #[error("{}:{line}:{column}: TOML syntax error: {message}", path.display())]
    Syntax {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// The parser's message.
        message: String,
    },
    /// The TOML does not fit the scenario's type: an unknown key (its line and full path), a
    /// missing field (the line of the table that lacks it, and the field's full path), or a value
    /// of the wrong type (its line and key).
    #[error("{}:{line}:{column}: {}{message}", path.display(), key.as_deref().map(|k| format!("{k}: ")).unwrap_or_default())]
    Structure {
        /// The file.
        path: PathBuf,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// Full dotted key path, when one can be named.
        key: Option<String>,
        /// What does not fit.
        message: String,
    },
    /// Values that parse but are out of range or inconsistent: every one found, in the order the
    /// validation reported them, one diagnostic line each.
    #[error("{}", render_values(path, errors))]
    Values {
        /// The file.
        path: PathBuf,
        /// The problems.
        errors: Vec<LocatedValueError>,
    },
}

fn render_values(path: &Path, errors: &[LocatedValueError]) -> String {
    let mut out = String::new();
    for (i, e) in errors.iter().enumerate() {
        if i > 0 {
            out.push('\n');
        }
        let _ = write!(
            out,
            "{}:{}:{}: {}: {}",
            path.display(),
            e.line,
            e.column,
            e.key,
            e.reason
        );
    }
    out
}

/// Reads, parses and validates the scenario at `path`.
pub fn load<T: DeserializeOwned>(
    path: &Path,
    validate: impl FnOnce(&T) -> Vec<ValueError>,
) -> Result<Loaded<T>, ScenarioLoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioLoadError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    load_str(path, &text, validate)
}

/// Parses and validates `text` as if read from `path` (which only names the file in errors).
pub fn load_str<T: DeserializeOwned>(
    path: &Path,
    text: &str,
    validate: impl FnOnce(&T) -> Vec<ValueError>,
) -> Result<Loaded<T>, ScenarioLoadError> {
    let doc = DeTable::parse(text).map_err(|e| {
        let (line, column) = line_col(text, e.span().map_or(0, |s| s.start));
        ScenarioLoadError::Syntax {
            path: path.to_path_buf(),
            line,
            column,
            message: e.message().trim_end().to_string(),
        }
    })?;
    let value: T = toml::from_str(text).map_err(|e| structure_error(path, text, &doc, &e))?;
    let errors = validate(&value);
    if !errors.is_empty() {
        return Err(ScenarioLoadError::Values {
            path: path.to_path_buf(),
            errors: errors
                .into_iter()
                .map(|e| {
                    let (line, column) = line_col(text, locate_key(&doc, &e.key));
                    LocatedValueError {
                        line,
                        column,
                        key: e.key,
                        reason: e.reason,
                    }
                })
                .collect(),
        });
    }
    Ok(Loaded {
        value,
        text: text.to_string(),
        path: path.to_path_buf(),
    })
}

/// 1-based line and column (in characters) of byte offset `at`.
fn line_col(text: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, text[line_start..at].chars().count() + 1)
}

/// One step of a key path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Seg {
    Key(String),
    Index(usize),
}

fn render_path(path: &[Seg]) -> String {
    let mut out = String::new();
    for s in path {
        match s {
            Seg::Key(k) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(k);
            }
            Seg::Index(i) => {
                let _ = write!(out, "[{i}]");
            }
        }
    }
    out
}

fn parse_path(key: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    for part in key.split('.') {
        let (name, mut rest) = part.split_once('[').map_or((part, ""), |(n, r)| (n, r));
        if !name.is_empty() {
            out.push(Seg::Key(name.to_string()));
        }
        while let Some((idx, after)) = rest.split_once(']') {
            if let Ok(i) = idx.parse() {
                out.push(Seg::Index(i));
            }
            rest = after.strip_prefix('[').unwrap_or(after);
        }
    }
    out
}

/// Whether `outer` holds all of `inner`.
fn within(inner: &Range<usize>, outer: &Range<usize>) -> bool {
    outer.start <= inner.start && inner.end <= outer.end
}

/// Finds the innermost key or value whose span holds all of `err` and pushes its key path.
///
/// A table's span in the parsed document is its header (`[nodes.controller]`), not its body, so
/// the search visits every table rather than descending only into spans that contain `err`.
fn path_at(table: &DeTable<'_>, err: &Range<usize>, path: &mut Vec<Seg>) -> bool {
    for (k, v) in table.iter() {
        path.push(Seg::Key(k.get_ref().to_string()));
        if within(err, &k.span()) || value_path_at(v, err, path) || within(err, &v.span()) {
            return true;
        }
        path.pop();
    }
    false
}

/// The same inside a value: true if something strictly inside `v` holds `err`.
fn value_path_at(v: &Spanned<DeValue<'_>>, err: &Range<usize>, path: &mut Vec<Seg>) -> bool {
    match v.get_ref() {
        DeValue::Table(t) => path_at(t, err, path),
        DeValue::Array(a) => {
            for (i, e) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                if value_path_at(e, err, path) || within(err, &e.span()) {
                    return true;
                }
                path.pop();
            }
            false
        }
        _ => false,
    }
}

/// Byte offset of `key` in the document: of the key itself if present, else of the innermost
/// table on its path that is (start of file for the root).
fn locate_key(doc: &Spanned<DeTable<'_>>, key: &str) -> usize {
    let mut best = 0;
    let mut cur: Option<&DeValue<'_>> = None; // None: the root table
    for seg in parse_path(key) {
        let next = match (&seg, cur) {
            (Seg::Key(k), None) => find_entry(doc.get_ref(), k),
            (Seg::Key(k), Some(DeValue::Table(t))) => find_entry(t, k),
            (Seg::Index(i), Some(DeValue::Array(a))) => a.get(*i).map(|v| (v.span().start, v)),
            _ => None,
        };
        let Some((at, v)) = next else { break };
        best = at;
        cur = Some(v.get_ref());
    }
    best
}

/// The entry `k` of `t`: the offset of its key, and its value.
fn find_entry<'t, 'i>(t: &'t DeTable<'i>, k: &str) -> Option<(usize, &'t Spanned<DeValue<'i>>)> {
    t.iter()
        .find(|(kk, _)| kk.get_ref() == k)
        // A table's span is its header: point at the `[`, not at the name inside it.
        .map(|(kk, v)| (kk.span().start.min(v.span().start), v))
}

/// The field name in serde's "missing field `x`" / "unknown field `x`" messages.
fn quoted_field<'m>(message: &'m str, prefix: &str) -> Option<&'m str> {
    let rest = message.strip_prefix(prefix)?.strip_prefix('`')?;
    rest.split_once('`').map(|(f, _)| f)
}

fn structure_error(
    path: &Path,
    text: &str,
    doc: &Spanned<DeTable<'_>>,
    e: &toml::de::Error,
) -> ScenarioLoadError {
    let message = e.message().trim_end().to_string();
    let span = e.span();
    let mut at = span.as_ref().map_or(0, |s| s.start);
    let mut key_path = Vec::new();
    if let Some(span) = &span {
        path_at(doc.get_ref(), span, &mut key_path);
    }
    if let Some(field) = quoted_field(&message, "missing field ") {
        key_path.push(Seg::Key(field.to_string()));
    }
    if let Some(field) = quoted_field(&message, "unknown field ") {
        // Inside an internally tagged table (`kind = ...`) serde reports the table, not the key:
        // name the key and point at it.
        if !matches!(key_path.last(), Some(Seg::Key(k)) if k == field) {
            key_path.push(Seg::Key(field.to_string()));
            at = locate_key(doc, &render_path(&key_path));
        }
    }
    let (line, column) = line_col(text, at);
    let key = (!key_path.is_empty()).then(|| render_path(&key_path));
    ScenarioLoadError::Structure {
        path: path.to_path_buf(),
        line,
        column,
        key,
        message,
    }
}

fn join(prefix: &str, field: &str) -> String {
    if prefix.is_empty() {
        field.to_string()
    } else {
        format!("{prefix}.{field}")
    }
}

/// `[run]`: what the run is called, how long it lasts, its seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSection {
    /// The run's name (used in the run id and file names).
    pub name: String,
    /// Simulated duration, seconds; finite and > 0.
    pub duration_s: f64,
    /// Seed of every random choice of the run (link delays, noise); default 0.
    #[serde(default)]
    pub seed: u64,
}

impl RunSection {
    /// Semantic checks; keys are reported under `prefix` (e.g. `"run"`).
    #[must_use]
    pub fn validate(&self, prefix: &str) -> Vec<ValueError> {
        let mut out = Vec::new();
        if self.name.trim().is_empty() {
            out.push(ValueError::new(join(prefix, "name"), "must not be empty"));
        }
        if !(self.duration_s.is_finite() && self.duration_s > 0.0) {
            out.push(ValueError::new(
                join(prefix, "duration_s"),
                format!("must be finite and > 0, got {}", self.duration_s),
            ));
        }
        out
    }
}

/// Largest base rate the scheduler accepts, Hz.
pub const MAX_BASE_RATE_HZ: f64 = 100_000.0;

fn default_watchdog_ms() -> u64 {
    5000
}

/// `[scheduler]`: the base tick and the lockstep watchdog.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SchedulerSection {
    /// Base tick rate, Hz; > 0 and ≤ [`MAX_BASE_RATE_HZ`].
    pub base_rate_hz: f64,
    /// How long the scheduler waits for a node's done report before declaring it stuck, ms;
    /// default 5000, > 0.
    #[serde(default = "default_watchdog_ms")]
    pub watchdog_ms: u64,
}

impl SchedulerSection {
    /// Semantic checks; keys are reported under `prefix` (e.g. `"scheduler"`).
    #[must_use]
    pub fn validate(&self, prefix: &str) -> Vec<ValueError> {
        let mut out = Vec::new();
        let r = self.base_rate_hz;
        if !(r.is_finite() && r > 0.0 && r <= MAX_BASE_RATE_HZ) {
            out.push(ValueError::new(
                join(prefix, "base_rate_hz"),
                format!("must be > 0 and <= {MAX_BASE_RATE_HZ}, got {r}"),
            ));
        }
        if self.watchdog_ms == 0 {
            out.push(ValueError::new(join(prefix, "watchdog_ms"), "must be > 0"));
        }
        out
    }
}

/// One node's process settings.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeSection {
    /// The node runs every `rate_divider`-th base tick; default 1, ≥ 1.
    pub rate_divider: u32,
    /// Pin the process to this CPU core (checked against the machine by the launcher, not here).
    pub cpu: Option<usize>,
}

impl Default for NodeSection {
    fn default() -> Self {
        NodeSection {
            rate_divider: 1,
            cpu: None,
        }
    }
}

impl NodeSection {
    /// Semantic checks; keys are reported under `prefix` (e.g. `"nodes.plant"`).
    #[must_use]
    pub fn validate(&self, prefix: &str) -> Vec<ValueError> {
        if self.rate_divider == 0 {
            vec![ValueError::new(
                join(prefix, "rate_divider"),
                "must be >= 1, got 0",
            )]
        } else {
            Vec::new()
        }
    }
}

/// `[nodes.<role>]`: per-node settings, every node optional.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodesSection {
    /// The scheduler.
    pub scheduler: NodeSection,
    /// The plant.
    pub plant: NodeSection,
    /// The estimator.
    pub estimator: NodeSection,
    /// The controller.
    pub controller: NodeSection,
    /// The actuator.
    pub actuator: NodeSection,
    /// The logger.
    pub logger: NodeSection,
}

impl NodesSection {
    /// The settings of `role`.
    #[must_use]
    pub fn get(&self, role: NodeRole) -> &NodeSection {
        match role {
            NodeRole::Scheduler => &self.scheduler,
            NodeRole::Plant => &self.plant,
            NodeRole::Estimator => &self.estimator,
            NodeRole::Controller => &self.controller,
            NodeRole::Actuator => &self.actuator,
            NodeRole::Logger => &self.logger,
        }
    }

    /// Semantic checks; keys are reported under `prefix` (e.g. `"nodes"`).
    ///
    /// The scheduler and the logger must run every tick (`rate_divider = 1`): the scheduler *is*
    /// the base tick, and the logger sits in the lockstep barrier and must see every tick to record
    /// every sample — a divided logger would lose samples or stall the barrier.
    #[must_use]
    pub fn validate(&self, prefix: &str) -> Vec<ValueError> {
        let mut out = Vec::new();
        for role in aeroloop_schemas::NODE_ROLES {
            let key = join(prefix, role.name());
            let node = self.get(role);
            out.extend(node.validate(&key));
            let every_tick = matches!(role, NodeRole::Scheduler | NodeRole::Logger);
            if every_tick && node.rate_divider > 1 {
                out.push(ValueError::new(
                    join(&key, "rate_divider"),
                    format!(
                        "must be 1: the {role} runs on every tick, got {}",
                        node.rate_divider
                    ),
                ));
            }
        }
        out
    }
}

/// What an injected fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The node exits with an error before joining the run (`at_s` is ignored).
    FailAtStart,
    /// The node exits with code 1 at `at_s`.
    Exit,
    /// The node aborts (SIGABRT) at `at_s`.
    Abort,
}

/// `[[fault]]`: a fault injected into one node (for integration tests of supervision).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSection {
    /// The node that fails.
    pub node: NodeRole,
    /// How it fails.
    pub kind: FaultKind,
    /// Simulated time of the fault, seconds; default 0, finite and ≥ 0.
    #[serde(default)]
    pub at_s: f64,
}

impl FaultSection {
    /// Semantic checks; keys are reported under `prefix` (e.g. `"fault[0]"`).
    #[must_use]
    pub fn validate(&self, prefix: &str) -> Vec<ValueError> {
        if self.at_s.is_finite() && self.at_s >= 0.0 {
            Vec::new()
        } else {
            vec![ValueError::new(
                join(prefix, "at_s"),
                format!("must be finite and >= 0, got {}", self.at_s),
            )]
        }
    }

    /// Checks every fault of a `[[fault]]` array whose key is `prefix` (e.g. `"fault"`), naming
    /// each as `fault[i]`.
    #[must_use]
    pub fn validate_all(faults: &[FaultSection], prefix: &str) -> Vec<ValueError> {
        faults
            .iter()
            .enumerate()
            .flat_map(|(i, f)| f.validate(&format!("{prefix}[{i}]")))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A component-like table, as the controller crate would define it.
    #[derive(Debug, Clone, PartialEq, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct ControllerConfig {
        gamma: f64,
        epsilon: f64,
    }

    /// A scenario composed the way the binary composes one.
    #[derive(Debug, Clone, PartialEq, Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Scenario {
        run: RunSection,
        scheduler: SchedulerSection,
        #[serde(default)]
        nodes: NodesSection,
        controller: ControllerConfig,
        #[serde(default)]
        fault: Vec<FaultSection>,
    }

    fn validate(s: &Scenario) -> Vec<ValueError> {
        let mut out = s.run.validate("run");
        out.extend(s.scheduler.validate("scheduler"));
        out.extend(s.nodes.validate("nodes"));
        if s.controller.epsilon.is_nan() || s.controller.epsilon <= 0.0 {
            out.push(ValueError::new(
                "controller.epsilon",
                format!("must be > 0, got {}", s.controller.epsilon),
            ));
        }
        if s.controller.gamma.is_nan() || s.controller.gamma < 0.0 {
            out.push(ValueError::new(
                "controller.gamma",
                format!("must be >= 0, got {}", s.controller.gamma),
            ));
        }
        out.extend(FaultSection::validate_all(&s.fault, "fault"));
        out
    }

    const VALID: &str = r#"# a hover scenario
[run]
name = "hover"
duration_s = 20.0
seed = 42

[scheduler]
base_rate_hz = 1000.0

[nodes.controller]
rate_divider = 10
cpu = 2

[controller]
gamma = 5.0
epsilon = 0.1

[[fault]]
node = "estimator"
kind = "exit"
at_s = 3.5

[[fault]]
node = "plant"
kind = "fail_at_start"
"#;

    fn load_text(text: &str) -> Result<Loaded<Scenario>, ScenarioLoadError> {
        load_str(Path::new("deploy/x.toml"), text, validate)
    }

    /// (line, key, message) of a structure error.
    fn structure(text: &str) -> (usize, Option<String>, String) {
        match load_text(text) {
            Err(ScenarioLoadError::Structure {
                line, key, message, ..
            }) => (line, key, message),
            other => panic!("expected a structure error, got {other:?}"),
        }
    }

    /// (line, key, reason) of every value error.
    fn values(text: &str) -> Vec<(usize, String, String)> {
        match load_text(text) {
            Err(ScenarioLoadError::Values { errors, .. }) => errors
                .into_iter()
                .map(|e| (e.line, e.key, e.reason))
                .collect(),
            other => panic!("expected value errors, got {other:?}"),
        }
    }

    #[test]
    fn a_valid_file_loads_with_defaults() {
        let loaded = load_text(VALID).unwrap();
        let s = &loaded.value;
        assert_eq!(s.run.name, "hover");
        assert_eq!(s.run.seed, 42);
        assert_eq!(s.scheduler.watchdog_ms, 5000);
        assert_eq!(s.nodes.controller.rate_divider, 10);
        assert_eq!(s.nodes.controller.cpu, Some(2));
        assert_eq!(s.nodes.get(NodeRole::Plant), &NodeSection::default());
        assert_eq!(
            s.controller,
            ControllerConfig {
                gamma: 5.0,
                epsilon: 0.1
            }
        );
        assert_eq!(
            s.fault,
            vec![
                FaultSection {
                    node: NodeRole::Estimator,
                    kind: FaultKind::Exit,
                    at_s: 3.5
                },
                FaultSection {
                    node: NodeRole::Plant,
                    kind: FaultKind::FailAtStart,
                    at_s: 0.0
                },
            ]
        );
        assert_eq!(loaded.text, VALID);
        assert_eq!(loaded.path, Path::new("deploy/x.toml"));
    }

    #[test]
    fn load_reads_the_file_and_reports_a_missing_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        std::fs::write(&path, VALID).unwrap();
        let loaded = load::<Scenario>(&path, validate).unwrap();
        assert_eq!(loaded.value.run.duration_s, 20.0);
        let missing = dir.path().join("nope.toml");
        let err = load::<Scenario>(&missing, validate).unwrap_err();
        assert!(matches!(err, ScenarioLoadError::Read { .. }));
        assert!(err
            .to_string()
            .starts_with(&format!("{}: cannot read", missing.display())));
    }

    #[test]
    fn syntax_error_names_its_line() {
        let text = VALID.replace("seed = 42", "seed = = 42");
        let err = load_text(&text).unwrap_err();
        let ScenarioLoadError::Syntax { line, column, .. } = &err else {
            panic!("expected a syntax error, got {err:?}")
        };
        assert_eq!((*line, *column), (5, 8));
        assert!(
            err.to_string()
                .starts_with("deploy/x.toml:5:8: TOML syntax error: "),
            "{err}"
        );
    }

    #[test]
    fn unknown_key_names_its_line_and_full_path() {
        let text = VALID.replace("cpu = 2", "cpu = 2\npriority = 3");
        let (line, key, message) = structure(&text);
        assert_eq!(
            (line, key.as_deref()),
            (13, Some("nodes.controller.priority"))
        );
        assert!(message.contains("unknown field `priority`"), "{message}");
        // In a component table and in an array of tables too.
        let text = VALID.replace("epsilon = 0.1", "epsilon = 0.1\nsigma = 1");
        assert_eq!(structure(&text).0, 17);
        assert_eq!(structure(&text).1.as_deref(), Some("controller.sigma"));
        let text = VALID.replace(
            "kind = \"fail_at_start\"",
            "kind = \"fail_at_start\"\nwhen = 1",
        );
        let (line, key, _) = structure(&text);
        assert_eq!((line, key.as_deref()), (26, Some("fault[1].when")));
        let err = load_text(&text).unwrap_err().to_string();
        assert!(
            err.starts_with("deploy/x.toml:26:1: fault[1].when: unknown field `when`"),
            "{err}"
        );
    }

    #[test]
    fn missing_field_names_its_table_and_full_key() {
        let text = VALID.replace("gamma = 5.0\n", "");
        let (line, key, message) = structure(&text);
        assert_eq!((line, key.as_deref()), (14, Some("controller.gamma")));
        assert!(message.contains("missing field `gamma`"), "{message}");
        let text = VALID.replace("kind = \"exit\"\n", "");
        let (line, key, _) = structure(&text);
        assert_eq!((line, key.as_deref()), (18, Some("fault[0].kind")));
        // A missing section is a missing field of the root.
        let text = VALID.replace("[scheduler]\nbase_rate_hz = 1000.0\n", "");
        let (line, key, _) = structure(&text);
        assert_eq!((line, key.as_deref()), (1, Some("scheduler")));
    }

    #[test]
    fn wrong_type_names_the_value() {
        let text = VALID.replace("duration_s = 20.0", "duration_s = \"long\"");
        let (line, key, message) = structure(&text);
        assert_eq!((line, key.as_deref()), (4, Some("run.duration_s")));
        assert!(message.contains("invalid type"), "{message}");
        let text = VALID.replace("kind = \"exit\"", "kind = \"explode\"");
        let (line, key, message) = structure(&text);
        assert_eq!((line, key.as_deref()), (20, Some("fault[0].kind")));
        assert!(message.contains("unknown variant `explode`"), "{message}");
        let text = VALID.replace("rate_divider = 10", "rate_divider = -1");
        assert_eq!(
            structure(&text).1.as_deref(),
            Some("nodes.controller.rate_divider")
        );
    }

    #[test]
    fn out_of_range_values_are_all_reported_with_their_lines() {
        let text = VALID
            .replace("duration_s = 20.0", "duration_s = -1")
            .replace("rate_divider = 10", "rate_divider = 0")
            .replace("epsilon = 0.1", "epsilon = -0.1")
            .replace("at_s = 3.5", "at_s = nan");
        let errors = values(&text);
        assert_eq!(
            errors,
            vec![
                (
                    4,
                    "run.duration_s".into(),
                    "must be finite and > 0, got -1".into()
                ),
                (
                    11,
                    "nodes.controller.rate_divider".into(),
                    "must be >= 1, got 0".into()
                ),
                (
                    16,
                    "controller.epsilon".into(),
                    "must be > 0, got -0.1".into()
                ),
                (
                    21,
                    "fault[0].at_s".into(),
                    "must be finite and >= 0, got NaN".into()
                ),
            ]
        );
        let err = load_text(&text).unwrap_err().to_string();
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 4);
        assert_eq!(
            lines[2],
            "deploy/x.toml:16:1: controller.epsilon: must be > 0, got -0.1"
        );
    }

    #[test]
    fn a_defaulted_key_is_located_at_its_table() {
        // The logger has no table: its rate_divider defaults... to 1, which is fine; give it one
        // explicitly in a table, and a scheduler whose default watchdog is fine but rate is not.
        let text = VALID
            .replace("base_rate_hz = 1000.0", "base_rate_hz = 200000.0")
            .replace(
                "[nodes.controller]",
                "[nodes.logger]\nrate_divider = 2\n\n[nodes.controller]",
            );
        let errors = values(&text);
        assert_eq!(
            errors,
            vec![
                (
                    8,
                    "scheduler.base_rate_hz".into(),
                    "must be > 0 and <= 100000, got 200000".into()
                ),
                (
                    11,
                    "nodes.logger.rate_divider".into(),
                    "must be 1: the logger runs on every tick, got 2".into()
                ),
            ]
        );
        // A key absent from the file: its table's line; a table absent too: the root (line 1).
        let doc = DeTable::parse(VALID).unwrap();
        assert_eq!(
            line_col(VALID, locate_key(&doc, "scheduler.watchdog_ms")).0,
            7
        );
        // `nodes` exists (through `[nodes.controller]`), `nodes.plant` does not.
        assert_eq!(
            line_col(VALID, locate_key(&doc, "nodes.plant.rate_divider")).0,
            10
        );
        assert_eq!(line_col(VALID, locate_key(&doc, "logging.level")).0, 1);
        assert_eq!(line_col(VALID, locate_key(&doc, "fault[1].at_s")).0, 23);
    }

    #[test]
    fn section_validation() {
        let run = RunSection {
            name: " ".into(),
            duration_s: f64::INFINITY,
            seed: 0,
        };
        let keys: Vec<String> = run.validate("run").into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["run.name", "run.duration_s"]);
        let sched = SchedulerSection {
            base_rate_hz: 0.0,
            watchdog_ms: 0,
        };
        let keys: Vec<String> = sched.validate("").into_iter().map(|e| e.key).collect();
        assert_eq!(keys, ["base_rate_hz", "watchdog_ms"]);
        let mut nodes = NodesSection::default();
        assert!(nodes.validate("nodes").is_empty());
        nodes.scheduler.rate_divider = 4;
        nodes.plant.rate_divider = 0;
        let keys: Vec<String> = nodes.validate("nodes").into_iter().map(|e| e.key).collect();
        assert_eq!(
            keys,
            ["nodes.scheduler.rate_divider", "nodes.plant.rate_divider"]
        );
        let fault = FaultSection {
            node: NodeRole::Plant,
            kind: FaultKind::Abort,
            at_s: -1.0,
        };
        assert_eq!(
            FaultSection::validate_all(&[fault], "fault")[0].key,
            "fault[0].at_s"
        );
    }

    #[test]
    fn key_paths_parse_and_render() {
        let p = parse_path("fault[1].at_s");
        assert_eq!(
            p,
            vec![
                Seg::Key("fault".into()),
                Seg::Index(1),
                Seg::Key("at_s".into())
            ]
        );
        assert_eq!(render_path(&p), "fault[1].at_s");
        assert_eq!(line_col("a\nbé c", 5), (2, 3));
    }
}
