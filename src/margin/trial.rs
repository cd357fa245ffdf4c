//! One trial of a margin search: the scenario with a delay added on some links, written as a
//! scenario file of its own and flown like any other — in process for the search, as a process
//! group for the confirmation — then classified from its log.
//!
//! The delay is added through the scenario's own `[[link]]` tables, so a trial is exactly what a
//! user could write and check by hand: a link that already has a model gets the delay added to
//! its `known_delay_s`; a link without one gets a `[[link]]` with that delay alone.
use super::criterion::{Criterion, CriterionError, Verdict};
use crate::run::{self, RunOptions};
use crate::scenario::{self, Scenario};
use aeroloop_runtime::log::LogReader;
use aeroloop_runtime::scenario::Loaded;
use aeroloop_runtime::transport::RunId;
use aeroloop_schemas::{NodeRole, Topic};
use serde::Serialize;
use std::path::{Path, PathBuf};

pub use crate::overrides::{apply_overrides, Override};

/// One link a delay is inserted on: a topic as seen by one consumer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LinkRef {
    /// The upstream topic.
    pub topic: Topic,
    /// The consuming node.
    pub consumer: NodeRole,
}

impl std::fmt::Display for LinkRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}", self.topic.name(), self.consumer.name())
    }
}

impl std::str::FromStr for LinkRef {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (topic, consumer) = s.split_once(':').ok_or_else(|| {
            format!("--link {s:?}: write TOPIC:CONSUMER, e.g. actuator_command:actuator")
        })?;
        let topic = Topic::ALL
            .iter()
            .copied()
            .find(|t| t.name() == topic)
            .ok_or_else(|| format!("--link {s:?}: unknown topic {topic:?}"))?;
        let consumer = NodeRole::from_name(consumer)
            .ok_or_else(|| format!("--link {s:?}: unknown node {consumer:?}"))?;
        Ok(LinkRef { topic, consumer })
    }
}

/// One loop a delay is inserted into: a link, or one channel of it (a surface's command, a
/// measurement — one loop of a multi-axis plant).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Loop {
    /// The link.
    pub link: LinkRef,
    /// The channel (`None`: the whole sample).
    pub channel: Option<usize>,
}

impl std::fmt::Display for Loop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.channel {
            None => write!(f, "{}", self.link),
            Some(c) => write!(f, "{}[{c}]", self.link),
        }
    }
}

/// What a trial adds on its links, in whole base ticks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Added {
    /// A constant delay.
    Delay {
        /// The delay, ticks.
        ticks: u64,
    },
    /// A nominal constant delay plus a random one, uniform on `[0, spread]` and drawn afresh
    /// for every frame from the run's seed (Cervin's jitter margin: the variation tolerated on
    /// top of the nominal delay).
    Jitter {
        /// The nominal delay, ticks.
        nominal_ticks: u64,
        /// The largest extra delay, ticks.
        spread_ticks: u64,
    },
}

/// Why a trial could not be made or flown.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    /// The scenario's text is not a TOML table (it loaded before, so this is unexpected).
    #[error("the scenario's TOML: {0}")]
    Toml(String),
    /// A per-channel delay on a link that already has a model (which applies to the whole
    /// sample): one `[[link]]` cannot say both.
    #[error("link {0} already has a [[link]] model for the whole sample; a delay on some of its channels needs a link without one")]
    ChannelsOnModelledLink(LinkRef),
    /// The link already has a random delay, which the jitter margin would replace.
    #[error("link {0} already has an unknown_delay; the jitter margin adds its own: remove it from the scenario or search the constant-delay margin only")]
    HasUnknownDelay(LinkRef),
    /// The trial's scenario file could not be written or removed.
    #[error("writing {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The trial's scenario was refused at load: the added delay is not a valid link.
    #[error("the trial's scenario {path} is refused")]
    Load {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: anyhow::Error,
    },
    /// The run could not be flown (not: the loop went unstable — that is a verdict).
    #[error("flying {path}")]
    Run {
        /// The trial's scenario.
        path: PathBuf,
        /// Why.
        #[source]
        source: anyhow::Error,
    },
    /// The log could not be classified.
    #[error(transparent)]
    Criterion(#[from] CriterionError),
}

/// The scenario `original` (read from `base_dir`) with `added` on `loops`, as TOML text.
/// Relative empirical-delay files are made absolute, so the text loads from any folder.
pub fn scenario_text(
    original: &str,
    base_dir: &Path,
    loops: &[Loop],
    added: Added,
    dt_ns: u64,
) -> Result<String, TrialError> {
    let mut doc: toml::Table = original
        .parse()
        .map_err(|e: toml::de::Error| TrialError::Toml(e.to_string()))?;
    let seconds = |ticks: u64| (ticks * dt_ns) as f64 * 1e-9;
    let entries = doc
        .entry("link")
        .or_insert_with(|| toml::Value::Array(Vec::new()));
    let toml::Value::Array(entries) = entries else {
        return Err(TrialError::Toml("`link` is not an array of tables".into()));
    };
    for entry in entries.iter_mut() {
        absolute_files(entry, base_dir);
    }
    // One [[link]] per link, with the channels of its loops (none: the whole sample).
    let mut links: Vec<(LinkRef, Vec<usize>)> = Vec::new();
    for l in loops {
        match links.iter_mut().find(|(r, _)| *r == l.link) {
            Some((_, channels)) => channels.extend(l.channel),
            None => links.push((l.link, l.channel.into_iter().collect())),
        }
    }
    for (link, channels) in &links {
        let found = entries.iter().position(|e| {
            e.get("topic").and_then(toml::Value::as_str) == Some(link.topic.name())
                && e.get("consumer").and_then(toml::Value::as_str) == Some(link.consumer.name())
        });
        if found.is_some() && !channels.is_empty() {
            return Err(TrialError::ChannelsOnModelledLink(*link));
        }
        let index = found.unwrap_or_else(|| {
            let mut t = toml::Table::new();
            t.insert("topic".into(), link.topic.name().into());
            t.insert("consumer".into(), link.consumer.name().into());
            if !channels.is_empty() {
                let list = channels
                    .iter()
                    .map(|c| toml::Value::Integer(i64::try_from(*c).unwrap_or(i64::MAX)))
                    .collect();
                t.insert("channels".into(), toml::Value::Array(list));
            }
            entries.push(toml::Value::Table(t));
            entries.len() - 1
        });
        let toml::Value::Table(t) = &mut entries[index] else {
            return Err(TrialError::Toml("a `[[link]]` entry is not a table".into()));
        };
        let known = t
            .get("known_delay_s")
            .and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
            .unwrap_or(0.0);
        let (extra, spread) = match added {
            Added::Delay { ticks } => (ticks, None),
            Added::Jitter {
                nominal_ticks,
                spread_ticks,
            } => (nominal_ticks, Some(spread_ticks)),
        };
        t.insert("known_delay_s".into(), (known + seconds(extra)).into());
        if let Some(spread) = spread {
            if t.contains_key("unknown_delay") {
                return Err(TrialError::HasUnknownDelay(*link));
            }
            let mut u = toml::Table::new();
            u.insert("kind".into(), "uniform".into());
            u.insert("min_s".into(), 0.0.into());
            u.insert("max_s".into(), seconds(spread).into());
            t.insert("unknown_delay".into(), toml::Value::Table(u));
        }
    }
    toml::to_string(&doc).map_err(|e| TrialError::Toml(e.to_string()))
}

/// Makes the `file` of every empirical delay under `link` absolute against `base_dir`.
fn absolute_files(link: &mut toml::Value, base_dir: &Path) {
    let fix = |delay: Option<&mut toml::Value>| {
        if let Some(toml::Value::String(f)) = delay.and_then(|d| d.get_mut("file")) {
            if Path::new(f.as_str()).is_relative() {
                let joined = base_dir.join(f.as_str());
                let absolute = std::fs::canonicalize(&joined).unwrap_or(joined);
                *f = absolute.display().to_string();
            }
        }
    };
    fix(link.get_mut("unknown_delay"));
    if let Some(toml::Value::Array(changes)) = link.get_mut("change") {
        for c in changes {
            fix(c.get_mut("unknown_delay"));
        }
    }
}

/// How a trial is flown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// In one thread, without IPC (the search).
    InProcess,
    /// As a real process group (the confirmation).
    Group,
}

/// A flown trial: its files and its verdict.
#[derive(Debug, Clone)]
pub struct Flown {
    /// The trial's scenario file.
    pub scenario: PathBuf,
    /// Its log.
    pub log: PathBuf,
    /// The verdict.
    pub verdict: Verdict,
    /// The run id it flew under.
    pub run_id: String,
}

/// Writes `text` to `dir/name.toml`, flies it in `mode` with run id `run_id`, and classifies
/// its log under `criterion`.
pub fn fly(
    text: &str,
    dir: &Path,
    name: &str,
    run_id: RunId,
    mode: Mode,
    criterion: &Criterion,
) -> Result<Flown, TrialError> {
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).map_err(|source| TrialError::Write {
        path: path.clone(),
        source,
    })?;
    let loaded: Loaded<Scenario> = scenario::load(&path).map_err(|e| TrialError::Load {
        path: path.clone(),
        source: e.into(),
    })?;
    let log = dir.join(format!("{name}.alog"));
    let id = run_id.to_string();
    let opts = RunOptions {
        in_process: mode == Mode::InProcess,
        log: Some(log.clone()),
        run_id: Some(run_id),
        pin_all: None,
        progress: false,
        realtime: false,
    };
    // A loop driven unstable may make a core refuse to go on (a non-finite state, a tripped
    // bound) and the run end early: that is a verdict from what was logged, not an error. A run
    // that wrote no log at all is an error.
    let outcome = run::run(&loaded, &opts);
    if let Err(source) = outcome {
        if !log.exists() {
            return Err(TrialError::Run { path, source });
        }
    }
    let verdict = criterion.classify(&log, loaded.value.run.duration_s)?;
    Ok(Flown {
        scenario: path,
        log,
        verdict,
        run_id: id,
    })
}

/// The deterministic bytes of a log (wall-clock records aside), for comparing two runs.
pub fn deterministic_bytes(log: &Path) -> Result<Vec<u8>, TrialError> {
    LogReader::open(log)
        .and_then(|mut r| r.deterministic_bytes())
        .map_err(|source| {
            TrialError::Criterion(CriterionError::Read {
                path: log.to_path_buf(),
                source,
            })
        })
}

/// Removes a trial's files (a file already gone is fine).
pub fn remove(flown: &Flown) {
    for p in [&flown.scenario, &flown.log] {
        let _ = std::fs::remove_file(p);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const LINK: LinkRef = LinkRef {
        topic: Topic::ActuatorCommand,
        consumer: NodeRole::Actuator,
    };
    const WHOLE: Loop = Loop {
        link: LINK,
        channel: None,
    };

    #[test]
    fn a_delay_is_added_as_a_link_or_onto_the_one_there() {
        let text = "[run]\nname = \"x\"\n";
        let out = scenario_text(
            text,
            Path::new(""),
            &[WHOLE],
            Added::Delay { ticks: 37 },
            1_000_000,
        )
        .expect("edited");
        let doc: toml::Table = out.parse().expect("toml");
        let link = &doc["link"][0];
        assert_eq!(link["topic"].as_str(), Some("actuator_command"));
        assert_eq!(link["consumer"].as_str(), Some("actuator"));
        assert!((link["known_delay_s"].as_float().expect("a delay") - 0.037).abs() < 1e-12);

        let with = "[[link]]\ntopic = \"actuator_command\"\nconsumer = \"actuator\"\nknown_delay_s = 0.01\n";
        let out = scenario_text(
            with,
            Path::new(""),
            &[WHOLE],
            Added::Jitter {
                nominal_ticks: 5,
                spread_ticks: 3,
            },
            1_000_000,
        )
        .expect("edited");
        let doc: toml::Table = out.parse().expect("toml");
        let links = doc["link"].as_array().expect("links");
        assert_eq!(links.len(), 1, "added onto the link there: {out}");
        assert!((links[0]["known_delay_s"].as_float().expect("a delay") - 0.015).abs() < 1e-12);
        assert_eq!(links[0]["unknown_delay"]["kind"].as_str(), Some("uniform"));
        assert!(
            (links[0]["unknown_delay"]["max_s"].as_float().expect("max") - 0.003).abs() < 1e-12
        );
    }

    #[test]
    fn loops_on_channels_of_one_link_make_one_link_with_those_channels() {
        let on = |c| Loop {
            link: LINK,
            channel: Some(c),
        };
        let out = scenario_text(
            "",
            Path::new(""),
            &[on(0), on(2)],
            Added::Delay { ticks: 5 },
            1_000_000,
        )
        .expect("edited");
        let doc: toml::Table = out.parse().expect("toml");
        let links = doc["link"].as_array().expect("links");
        assert_eq!(links.len(), 1, "{out}");
        let channels: Vec<i64> = links[0]["channels"]
            .as_array()
            .expect("channels")
            .iter()
            .filter_map(toml::Value::as_integer)
            .collect();
        assert_eq!(channels, [0, 2]);
        let modelled = "[[link]]\ntopic = \"actuator_command\"\nconsumer = \"actuator\"\nknown_delay_s = 0.01\n";
        let e = scenario_text(
            modelled,
            Path::new(""),
            &[on(1)],
            Added::Delay { ticks: 5 },
            1_000_000,
        )
        .expect_err("refused");
        assert!(e.to_string().contains("actuator_command:actuator"), "{e}");
    }

    #[test]
    fn jitter_on_a_link_with_a_random_delay_is_refused_by_name() {
        let with = "[[link]]\ntopic = \"actuator_command\"\nconsumer = \"actuator\"\nunknown_delay = { kind = \"constant\", delay_s = 0.001 }\n";
        let e = scenario_text(
            with,
            Path::new(""),
            &[WHOLE],
            Added::Jitter {
                nominal_ticks: 0,
                spread_ticks: 3,
            },
            1_000_000,
        )
        .expect_err("refused");
        assert!(e.to_string().contains("actuator_command:actuator"), "{e}");
    }

    #[test]
    fn relative_empirical_files_become_absolute() {
        let with = "[[link]]\ntopic = \"sensors\"\nconsumer = \"estimator\"\nunknown_delay = { kind = \"empirical\", file = \"d.csv\" }\n";
        let out = scenario_text(
            with,
            Path::new("/base"),
            &[],
            Added::Delay { ticks: 0 },
            1_000_000,
        )
        .expect("edited");
        assert!(out.contains("/base/d.csv"), "{out}");
    }

    #[test]
    fn links_parse_by_name() {
        let l: LinkRef = "actuator_command:actuator".parse().expect("a link");
        assert_eq!(l, LINK);
        assert_eq!(l.to_string(), "actuator_command:actuator");
        for bad in ["actuator_command", "nope:actuator", "sensors:nobody"] {
            assert!(bad.parse::<LinkRef>().is_err(), "{bad}");
        }
    }
}
