//! Loading: a TOML file to a typed value, then its validation, with every problem located at the
//! file's line and the full dotted key.
use serde::de::DeserializeOwned;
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
pub(super) fn line_col(text: &str, at: usize) -> (usize, usize) {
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
pub(super) enum Seg {
    Key(String),
    Index(usize),
}

pub(super) fn render_path(path: &[Seg]) -> String {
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

pub(super) fn parse_path(key: &str) -> Vec<Seg> {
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
pub(super) fn locate_key(doc: &Spanned<DeTable<'_>>, key: &str) -> usize {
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
