//! Time series of named signals, read from a log: what `log plot` and the study reports draw.
//!
//! A signal is asked for as `TOPIC.FIELD` or `TOPIC/SOURCE.FIELD` (`sensors.phi_rad`,
//! `controller_telemetry.e_q_rad_s`, `heartbeat/controller.overruns`), `FIELD` being a value
//! column of the topic as [`super::signals`] names it — the CSV's column names. The source may
//! be left out where one node publishes the topic; heartbeats and events need it.
use super::reader::{LogReadError, LogReader};
use super::signals::{topic_index, value_cells, value_columns, widen, Cell, TopicWidths};
use aeroloop_schemas::{NodeRole, Topic};
use std::path::Path;

/// A signal asked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SignalRef {
    /// The topic.
    pub topic: Topic,
    /// The source, if given.
    pub source: Option<NodeRole>,
    /// The field (value column) name.
    pub field: String,
}

/// Why a signal cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum SeriesError {
    /// The request does not have the form `TOPIC[/SOURCE].FIELD`.
    #[error("signal {0:?}: expected TOPIC.FIELD or TOPIC/SOURCE.FIELD (e.g. sensors.phi_rad)")]
    Form(String),
    /// No such topic.
    #[error("signal {asked:?}: there is no topic {topic:?} (topics: {known})")]
    Topic {
        /// The request.
        asked: String,
        /// The topic named.
        topic: String,
        /// The topics there are.
        known: String,
    },
    /// No such node.
    #[error("signal {asked:?}: there is no node {node:?} (nodes: {known})")]
    Source {
        /// The request.
        asked: String,
        /// The node named.
        node: String,
        /// The nodes there are.
        known: String,
    },
    /// The topic has no such field in this log.
    #[error("signal {asked:?}: {topic} in this log has no field {field:?} (its fields: {known})")]
    Field {
        /// The request.
        asked: String,
        /// The topic.
        topic: &'static str,
        /// The field named.
        field: String,
        /// The fields it has.
        known: String,
    },
    /// The log has no sample of that topic (and source).
    #[error("signal {asked:?}: the log has no {what} sample")]
    NoSamples {
        /// The request.
        asked: String,
        /// The topic (and source) named.
        what: String,
    },
    /// The samples carry no finite value of the field (an entry past every sample's length, or
    /// only non-finite values).
    #[error("signal {asked:?}: no sample of the log has a finite value of it")]
    NoValues {
        /// The request.
        asked: String,
    },
    /// More than one node publishes the topic.
    #[error(
        "signal {asked:?}: {topic} comes from {sources}; name one, e.g. {topic}/{first}.{field}"
    )]
    Ambiguous {
        /// The request.
        asked: String,
        /// The topic.
        topic: &'static str,
        /// The sources seen.
        sources: String,
        /// One of them.
        first: &'static str,
        /// The field.
        field: String,
    },
    /// The log could not be read.
    #[error(transparent)]
    Read(#[from] LogReadError),
}

impl std::str::FromStr for SignalRef {
    type Err = SeriesError;

    fn from_str(s: &str) -> Result<SignalRef, SeriesError> {
        let form = || SeriesError::Form(s.to_string());
        let (path, field) = s.split_once('.').ok_or_else(form)?;
        if field.is_empty() || path.is_empty() {
            return Err(form());
        }
        let (topic, source) = match path.split_once('/') {
            Some((t, src)) => (t, Some(src)),
            None => (path, None),
        };
        let topic = Topic::ALL
            .iter()
            .copied()
            .find(|t| t.name() == topic)
            .ok_or_else(|| SeriesError::Topic {
                asked: s.to_string(),
                topic: topic.to_string(),
                known: Topic::ALL.map(Topic::name).join(", "),
            })?;
        let source = match source {
            None => None,
            Some(src) => Some(
                aeroloop_schemas::NODE_ROLES
                    .iter()
                    .copied()
                    .find(|r| r.name() == src)
                    .ok_or_else(|| SeriesError::Source {
                        asked: s.to_string(),
                        node: src.to_string(),
                        known: aeroloop_schemas::NODE_ROLES.map(NodeRole::name).join(", "),
                    })?,
            ),
        };
        Ok(SignalRef {
            topic,
            source,
            field: field.to_string(),
        })
    }
}

/// One signal's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// What was asked for, as asked.
    pub label: String,
    /// Its unit (empty if unknown).
    pub unit: String,
    /// `(simulated time s, value)` per sample, in log order.
    pub points: Vec<(f64, f64)>,
}

/// Reads the series of `signals` (each `TOPIC[/SOURCE].FIELD`) from the log at `log`.
pub fn read_series(log: &Path, signals: &[String]) -> Result<Vec<Series>, SeriesError> {
    let refs: Vec<SignalRef> = signals
        .iter()
        .map(|s| s.parse())
        .collect::<Result<_, _>>()?;
    // One first pass: the array widths, and which nodes publish each topic (a request without
    // a source must be unambiguous).
    let mut reader = LogReader::open(log)?;
    let names = reader.header().signals.clone();
    let mut widths = TopicWidths::default();
    let mut sources: Vec<Vec<u16>> = vec![Vec::new(); Topic::ALL.len()];
    for e in reader.records() {
        let record = e?.record;
        widen(&mut widths, &record);
        if let (Some(t), Some(h)) = (record.topic(), record.header()) {
            let seen = &mut sources[topic_index(t)];
            if !seen.contains(&h.source) {
                seen.push(h.source);
            }
        }
    }
    let mut wanted = Vec::new();
    let mut out: Vec<Series> = Vec::new();
    for (asked, r) in signals.iter().zip(&refs) {
        let ti = topic_index(r.topic);
        let columns = value_columns(r.topic, widths[ti], &names);
        let seen = &sources[ti];
        let source = match r.source {
            Some(s) if seen.contains(&(s as u16)) => s as u16,
            Some(s) => {
                return Err(SeriesError::NoSamples {
                    asked: asked.clone(),
                    what: format!("{}/{}", r.topic.name(), s.name()),
                })
            }
            None => match seen.as_slice() {
                [] => {
                    return Err(SeriesError::NoSamples {
                        asked: asked.clone(),
                        what: r.topic.name().to_string(),
                    })
                }
                [one] => *one,
                many => {
                    let names: Vec<&'static str> = many
                        .iter()
                        .filter_map(|s| NodeRole::from_id(*s).map(NodeRole::name))
                        .collect();
                    return Err(SeriesError::Ambiguous {
                        asked: asked.clone(),
                        topic: r.topic.name(),
                        sources: names.join(", "),
                        first: names.first().copied().unwrap_or("plant"),
                        field: r.field.clone(),
                    });
                }
            },
        };
        let column = columns
            .iter()
            .position(|c| c.name == r.field)
            .ok_or_else(|| SeriesError::Field {
                asked: asked.clone(),
                topic: r.topic.name(),
                field: r.field.clone(),
                known: columns
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        out.push(Series {
            label: asked.clone(),
            unit: columns[column].unit.clone(),
            points: Vec::new(),
        });
        wanted.push((r.topic, source, column));
    }
    let mut reader = LogReader::open(log)?;
    let mut cells = Vec::new();
    for e in reader.records() {
        let record = e?.record;
        let (Some(t), Some(h)) = (record.topic(), record.header()) else {
            continue;
        };
        cells.clear();
        for (i, (topic, source, column)) in wanted.iter().enumerate() {
            if *topic != t || *source != h.source {
                continue;
            }
            if cells.is_empty() {
                value_cells(&record, widths[topic_index(t)], &mut cells);
            }
            if let Some(v) = cells.get(*column).copied().and_then(Cell::value) {
                out[i].points.push((h.sample_time_ns as f64 / 1e9, v));
            }
        }
    }
    if let Some(empty) = out
        .iter()
        .find(|s| !s.points.iter().any(|(_, v)| v.is_finite()))
    {
        return Err(SeriesError::NoValues {
            asked: empty.label.clone(),
        });
    }
    Ok(out)
}
