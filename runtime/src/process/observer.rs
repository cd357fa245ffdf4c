//! Watching a running group from outside, read-only: `aeroloop ps`, `aeroloop topic list / echo /
//! hz / iox2-config`, and the live view's feed — what `ros2 topic` and `ros2 node list` are to a
//! ROS 2 graph.
//!
//! A run is found by its id, through its own iceoryx2 prefix and root (`transport::run_config`);
//! the launcher leaves a [`RunInfo`] in the run's root directory saying what the run is (its
//! scenario, log, mode and signal names), which the tools read to name what they show. An
//! observer opens the run's services and never creates one; its subscribers are
//! [`crate::transport::Transport::observer`]s, which the run's publishers overwrite when the
//! tool falls behind: a tool can never slow or block the loop, and counts what it missed from
//! the gaps in the samples' sequence numbers.
use super::common::{is_parked_standby, processes_for, processes_of};
use crate::log::{
    sample_json, topic_index, value_cells, value_columns, widen, Cell, Column, TopicWidths, Widths,
};
use crate::scenario::Target;
use crate::transport::{
    has_live_node, run_config, runs_present, services_of, RunId, ServiceListing, Subscriber,
    Transport, TransportBuilder, TransportError,
};
use aeroloop_schemas::record::{Record, SignalNames};
use aeroloop_schemas::{
    ActuatorCommand, ControllerTelemetry, Estimate, Event, Heartbeat, NodeRole, Sensors,
    SurfacePositions, Tick, Topic, NODE_ROLES,
};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What a running group is, written by the launcher into the run's root directory when the
/// group starts (and removed with it).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// The run id.
    pub run_id: String,
    /// The scenario's `[run] name`.
    pub name: String,
    /// The scenario file as given.
    pub scenario: String,
    /// The log being written.
    pub log: PathBuf,
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// The launcher's process id.
    pub launcher_pid: u32,
    /// Wall clock at the start, ns since the Unix epoch.
    pub started_wall_ns: u64,
    /// The base frame's rate.
    pub base_rate_hz: f64,
    /// The signals' names, as the log's header has them.
    pub signals: SignalNames,
}

/// The file of a run's [`RunInfo`].
#[must_use]
pub fn run_info_path(run: &RunId) -> PathBuf {
    run.root_dir().join("aeroloop-run.json")
}

impl RunInfo {
    /// Writes it for `run` (creating the run's root directory).
    pub fn write(&self, run: &RunId) -> std::io::Result<()> {
        std::fs::create_dir_all(run.root_dir())?;
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(run_info_path(run), text)
    }

    /// Reads `run`'s, if the run has one (a run started by an older aeroloop has none).
    #[must_use]
    pub fn read(run: &RunId) -> Option<RunInfo> {
        let text = std::fs::read_to_string(run_info_path(run)).ok()?;
        serde_json::from_str(&text).ok()
    }
}

/// Why a running group cannot be observed.
#[derive(Debug, thiserror::Error)]
pub enum ObserveError {
    /// The run id is not one.
    #[error(transparent)]
    RunId(#[from] crate::transport::RunIdError),
    /// No process of the run is alive on this machine.
    #[error("run {run} is not alive on this machine (alive: {alive})")]
    NotAlive {
        /// The run asked for.
        run: String,
        /// The runs that are.
        alive: String,
    },
    /// The topic named is not one of aeroloop's, or not one this run publishes.
    #[error("run {run} has no topic {topic:?} (its topics: {known})")]
    NoTopic {
        /// The run.
        run: String,
        /// The topic asked for.
        topic: String,
        /// The topics it has.
        known: String,
    },
    /// The run's services could not be opened.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// The runs alive on this machine: those with a live iceoryx2 node, sorted by id.
#[must_use]
pub fn alive_runs() -> Vec<RunId> {
    runs_present().into_iter().filter(has_live_node).collect()
}

/// `run` parsed and checked to be alive.
pub fn alive_run(run: &str) -> Result<RunId, ObserveError> {
    let id = RunId::new(run)?;
    if has_live_node(&id) {
        return Ok(id);
    }
    let alive: Vec<String> = alive_runs().iter().map(ToString::to_string).collect();
    Err(ObserveError::NotAlive {
        run: run.to_string(),
        alive: if alive.is_empty() {
            "none".to_string()
        } else {
            alive.join(", ")
        },
    })
}

/// One process of a running group.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ProcessEntry {
    /// `launcher` or the node's role.
    pub role: String,
    /// Its process id.
    pub pid: u32,
}

/// A running group, as `aeroloop ps` lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunEntry {
    /// The run id.
    pub run_id: String,
    /// What the launcher said of it (absent for a run of an older aeroloop).
    pub info: Option<RunInfo>,
    /// Its processes: the launcher and each node (a restarted node's successor included).
    pub processes: Vec<ProcessEntry>,
}

/// The running groups of this machine, with their processes.
#[must_use]
pub fn running_groups() -> Vec<RunEntry> {
    alive_runs()
        .into_iter()
        .map(|run| {
            let mut processes: Vec<ProcessEntry> = processes_for(&run, Target::Launcher)
                .into_iter()
                .map(|pid| ProcessEntry {
                    role: "launcher".to_string(),
                    pid,
                })
                .collect();
            for role in NODE_ROLES {
                processes.extend(
                    processes_for(&run, Target::Node(role))
                        .into_iter()
                        .map(|pid| ProcessEntry {
                            role: role.name().to_string(),
                            pid,
                        }),
                );
            }
            // A parked standby (which the lookups by role skip: it is not the node yet).
            let known: Vec<u32> = processes.iter().map(|p| p.pid).collect();
            processes.extend(
                processes_of(&run)
                    .into_iter()
                    .filter(|p| !known.contains(p) && is_parked_standby(*p))
                    .map(|pid| ProcessEntry {
                        role: "standby".to_string(),
                        pid,
                    }),
            );
            RunEntry {
                run_id: run.to_string(),
                info: RunInfo::read(&run),
                processes,
            }
        })
        .collect()
}

/// A topic of a run as the tools name it: `sensors`, or `heartbeat/controller` for a topic every
/// node publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSource {
    /// The topic.
    pub topic: Topic,
    /// Its publisher.
    pub source: NodeRole,
}

impl TopicSource {
    /// Its name, `topic` or `topic/source`.
    #[must_use]
    pub fn name(&self) -> String {
        match self.topic.producer() {
            Some(_) => self.topic.name().to_string(),
            None => format!("{}/{}", self.topic.name(), self.source.name()),
        }
    }
}

/// Every topic `run` has services of, by the service names (`aeroloop/<run>/<topic>[/<source>]`).
pub fn topics_of(run: &RunId) -> Result<Vec<(TopicSource, ServiceListing)>, ObserveError> {
    let prefix = format!("aeroloop/{run}/");
    let mut out = Vec::new();
    for s in services_of(run)? {
        if s.pattern != "publish_subscribe" {
            continue;
        }
        let Some(rest) = s.name.strip_prefix(&prefix) else {
            continue;
        };
        if let Some(ts) = parse_topic(rest) {
            out.push((ts, s));
        }
    }
    Ok(out)
}

/// `topic` or `topic/source` (`None` when it names no aeroloop topic).
fn parse_topic(name: &str) -> Option<TopicSource> {
    let (topic, source) = match name.split_once('/') {
        Some((t, s)) => (t, Some(s)),
        None => (name, None),
    };
    let topic = Topic::ALL.into_iter().find(|t| t.name() == topic)?;
    let source = match (topic.producer(), source) {
        (Some(p), None) => p,
        (None, Some(s)) => NODE_ROLES.into_iter().find(|r| r.name() == s)?,
        _ => return None,
    };
    Some(TopicSource { topic, source })
}

/// Finds `name` among `run`'s topics.
pub fn find_topic(run: &RunId, name: &str) -> Result<TopicSource, ObserveError> {
    let topics = topics_of(run)?;
    match parse_topic(name) {
        Some(ts) if topics.iter().any(|(t, _)| *t == ts) => Ok(ts),
        _ => Err(ObserveError::NoTopic {
            run: run.to_string(),
            topic: name.to_string(),
            known: topics
                .iter()
                .map(|(t, _)| t.name())
                .collect::<Vec<_>>()
                .join(", "),
        }),
    }
}

/// A read-only subscriber of any one topic, its samples as log records.
pub enum AnySubscriber {
    /// Ticks.
    Tick(Subscriber<Tick>),
    /// Sensors.
    Sensors(Subscriber<Sensors>),
    /// Estimates.
    Estimate(Subscriber<Estimate>),
    /// Commands.
    ActuatorCommand(Subscriber<ActuatorCommand>),
    /// Surface positions.
    SurfacePositions(Subscriber<SurfacePositions>),
    /// Controller telemetry.
    ControllerTelemetry(Subscriber<ControllerTelemetry>),
    /// Heartbeats.
    Heartbeat(Subscriber<Heartbeat>),
    /// Events.
    Event(Subscriber<Event>),
}

impl AnySubscriber {
    /// An observer of `ts` on `transport`.
    pub fn observe(transport: &Transport, ts: TopicSource) -> Result<Self, ObserveError> {
        let s = ts.source;
        Ok(match ts.topic {
            Topic::Tick => AnySubscriber::Tick(transport.observer(s)?),
            Topic::Sensors => AnySubscriber::Sensors(transport.observer(s)?),
            Topic::Estimate => AnySubscriber::Estimate(transport.observer(s)?),
            Topic::ActuatorCommand => AnySubscriber::ActuatorCommand(transport.observer(s)?),
            Topic::SurfacePositions => AnySubscriber::SurfacePositions(transport.observer(s)?),
            Topic::ControllerTelemetry => {
                AnySubscriber::ControllerTelemetry(transport.observer(s)?)
            }
            Topic::Heartbeat => AnySubscriber::Heartbeat(transport.observer(s)?),
            Topic::Event => AnySubscriber::Event(transport.observer(s)?),
            // The launcher's own topic, not a logged one: no tool shows it.
            Topic::CoreState => {
                return Err(ObserveError::NoTopic {
                    run: transport.run().to_string(),
                    topic: ts.name(),
                    known: Topic::ALL.map(Topic::name).join(", "),
                })
            }
        })
    }

    /// The oldest sample not taken yet, as a record.
    pub fn receive(&self) -> Result<Option<Record>, crate::transport::IoError> {
        Ok(match self {
            AnySubscriber::Tick(p) => p.receive()?.map(Record::Tick),
            AnySubscriber::Sensors(p) => p.receive()?.map(Record::Sensors),
            AnySubscriber::Estimate(p) => p.receive()?.map(Record::Estimate),
            AnySubscriber::ActuatorCommand(p) => p.receive()?.map(Record::ActuatorCommand),
            AnySubscriber::SurfacePositions(p) => p.receive()?.map(Record::SurfacePositions),
            AnySubscriber::ControllerTelemetry(p) => p.receive()?.map(Record::ControllerTelemetry),
            AnySubscriber::Heartbeat(p) => p.receive()?.map(Record::Heartbeat),
            AnySubscriber::Event(p) => p.receive()?.map(Record::Event),
        })
    }
}

/// A tool's attachment to a running group: its iceoryx2 node in the run (named `observer-<pid>`,
/// which no lookup by role mistakes for a node of the group) and the run's signal names.
pub struct Observer {
    /// The run.
    pub run: RunId,
    /// The run's transport, for observers.
    pub transport: Transport,
    /// The signal names the launcher left (empty: entries are called by array and index).
    pub names: SignalNames,
}

impl Observer {
    /// Attaches to the running group `run`.
    pub fn attach(run: &str) -> Result<Observer, ObserveError> {
        let run = alive_run(run)?;
        crate::transport::quiet_iceoryx2();
        let transport =
            TransportBuilder::new(run.clone(), &format!("observer-{}", std::process::id()))
                .create()?;
        let names = RunInfo::read(&run).map(|i| i.signals).unwrap_or_default();
        Ok(Observer {
            run,
            transport,
            names,
        })
    }

    /// Whether the group is still alive: a node process of it is (the launcher outlives its
    /// nodes a little while it reports).
    #[must_use]
    pub fn alive(&self) -> bool {
        NODE_ROLES
            .iter()
            .any(|r| !processes_for(&self.run, Target::Node(*r)).is_empty())
    }
}

/// A sample of a live topic in the words of the log tools: its JSON object (the MCAP export's
/// message, named by the run's signal names) and a one-line text.
#[derive(Debug, Default)]
pub struct SampleText {
    cells: Vec<Cell>,
    /// The columns last named per topic, and the widths they were named for: a topic's arrays
    /// keep their lengths from sample to sample, so they are named once, not per sample.
    columns: Vec<(Topic, Widths, Vec<Column>)>,
}

impl SampleText {
    /// The sample as JSON.
    pub fn json(&mut self, record: &Record, names: &SignalNames) -> serde_json::Value {
        let Some((w, i)) = self.columns_of(record, names) else {
            return serde_json::Value::Null;
        };
        sample_json(record, None, w, &self.columns[i].2, &mut self.cells)
    }

    /// The sample as one line: `frame K t S s: name value unit, …` (and an event's text).
    pub fn line(&mut self, record: &Record, names: &SignalNames) -> String {
        let Some(h) = record.header() else {
            return String::new();
        };
        let Some((w, i)) = self.columns_of(record, names) else {
            return String::new();
        };
        self.cells.clear();
        value_cells(record, w, &mut self.cells);
        let mut parts = Vec::new();
        for (c, cell) in self.columns[i].2.iter().zip(&self.cells) {
            let v = match cell {
                Cell::Empty => continue,
                Cell::Int(i) => i.to_string(),
                Cell::Num(x) => format!("{x:.6}"),
            };
            parts.push(if c.unit.is_empty() {
                format!("{} {v}", c.name)
            } else {
                format!("{} {v} {}", c.name, c.unit)
            });
        }
        let mut line = format!(
            "frame {} t {:.3} s seq {}: {}",
            h.frame,
            h.sample_time_ns as f64 / 1e9,
            h.seq,
            parts.join(", ")
        );
        if let Record::Event(e) = record {
            line.push_str(&format!(" ({})", e.text()));
        }
        line
    }

    /// The widths of `record`'s arrays and the index of its topic's columns for them in
    /// `self.columns` (named anew only when the topic or its widths are new).
    fn columns_of(&mut self, record: &Record, names: &SignalNames) -> Option<(Widths, usize)> {
        let topic = record.topic()?;
        let mut widths = TopicWidths::default();
        widen(&mut widths, record);
        let w = widths[topic_index(topic)];
        let i = match self.columns.iter().position(|(t, _, _)| *t == topic) {
            Some(i) => {
                if self.columns[i].1 != w {
                    self.columns[i] = (topic, w, value_columns(topic, w, names));
                }
                i
            }
            None => {
                self.columns
                    .push((topic, w, value_columns(topic, w, names)));
                self.columns.len() - 1
            }
        };
        Some((w, i))
    }
}

/// The rate of a topic over a window, as `aeroloop topic hz` reports it, from the producer's
/// publish stamps (CLOCK_MONOTONIC).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rate {
    /// Samples received in the window.
    pub samples: usize,
    /// Samples the publisher published per second (sequence numbers over their time).
    pub hz: f64,
    /// Mean period between publishes, ms (an interval across missed samples counts as that
    /// many periods).
    pub mean_ms: f64,
    /// Shortest period, ms.
    pub min_ms: f64,
    /// Longest period, ms.
    pub max_ms: f64,
    /// Standard deviation of the periods (the jitter), ms.
    pub std_ms: f64,
    /// Samples the observer missed (gaps in the sequence numbers).
    pub missed: u64,
}

/// The [`Rate`] of samples published at `stamps_ns` with sequence numbers `seqs` (`None` for
/// fewer than two).
#[must_use]
pub fn rate_of(stamps_ns: &[u64], seqs: &[u64]) -> Option<Rate> {
    if stamps_ns.len() < 2 {
        return None;
    }
    // Each interval over the publishes it spans: samples this tool missed (overwritten while it
    // was behind) are periods the publisher kept, not one long one.
    let intervals: Vec<f64> = stamps_ns
        .windows(2)
        .zip(seqs.windows(2))
        .map(|(t, s)| {
            t[1].saturating_sub(t[0]) as f64 / 1e6 / s[1].saturating_sub(s[0]).max(1) as f64
        })
        .collect();
    let n = intervals.len() as f64;
    let mean = intervals.iter().sum::<f64>() / n;
    let var = intervals.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n;
    let missed = seqs
        .windows(2)
        .map(|w| w[1].saturating_sub(w[0]).saturating_sub(1))
        .sum();
    Some(Rate {
        samples: stamps_ns.len(),
        hz: if mean > 0.0 { 1e3 / mean } else { 0.0 },
        mean_ms: mean,
        min_ms: intervals.iter().copied().fold(f64::INFINITY, f64::min),
        max_ms: intervals.iter().copied().fold(0.0, f64::max),
        std_ms: var.sqrt(),
        missed,
    })
}

/// The iceoryx2 configuration of `run` as TOML: with it iceoryx2's own tools (`iox2 service
/// list`, `iox2 service hz`) see the run's services. Written to `out` when given.
pub fn iox2_config(run: &RunId, out: Option<&Path>) -> Result<String, ObserveError> {
    let cfg = run_config(run)?;
    let text = toml::to_string(&cfg).map_err(|e| ObserveError::Write {
        path: out.map(Path::to_path_buf).unwrap_or_default(),
        source: std::io::Error::other(e),
    })?;
    if let Some(path) = out {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| ObserveError::Write {
                path: path.to_path_buf(),
                source,
            })?;
        }
        std::fs::write(path, &text).map_err(|source| ObserveError::Write {
            path: path.to_path_buf(),
            source,
        })?;
    }
    Ok(text)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rate_is_read_off_the_publish_stamps_and_a_gap_in_the_sequence_is_a_missed_sample() {
        // Published every 1 ms; seq 3 was missed by the tool: the 2 ms gap is two periods.
        let stamps = [0, 1_000_000, 2_000_000, 4_000_000, 5_000_000];
        let seqs = [0, 1, 2, 4, 5];
        let r = rate_of(&stamps, &seqs).expect("a rate");
        assert_eq!(r.samples, 5);
        assert!((r.mean_ms - 1.0).abs() < 1e-12);
        assert!((r.hz - 1000.0).abs() < 1e-9);
        assert_eq!((r.min_ms, r.max_ms, r.std_ms, r.missed), (1.0, 1.0, 0.0, 1));
        // Jitter: periods 1, 3, 2 ms (mean 2, std sqrt(2/3)).
        let r = rate_of(&[0, 1_000_000, 4_000_000, 6_000_000], &[7, 8, 9, 10]).expect("a rate");
        assert!((r.mean_ms - 2.0).abs() < 1e-12 && (r.hz - 500.0).abs() < 1e-9);
        assert!((r.std_ms - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!((r.min_ms, r.max_ms, r.missed), (1.0, 3.0, 0));
        assert!(rate_of(&[5], &[0]).is_none());
    }

    #[test]
    fn topic_names_are_the_topic_or_topic_slash_source() {
        let s = parse_topic("sensors").expect("sensors");
        assert_eq!((s.topic, s.source), (Topic::Sensors, NodeRole::Plant));
        assert_eq!(s.name(), "sensors");
        let h = parse_topic("heartbeat/controller").expect("heartbeat");
        assert_eq!(h.source, NodeRole::Controller);
        assert_eq!(h.name(), "heartbeat/controller");
        assert!(
            parse_topic("heartbeat").is_none(),
            "every node publishes one"
        );
        assert!(parse_topic("sensors/controller").is_none());
        assert!(parse_topic("bank_angle").is_none());
    }
}
