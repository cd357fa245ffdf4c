//! The latency profile of a real scenario run: the group flies a scenario (by default
//! `deploy/scalar-ocm.toml`, in real time) through `aeroloop run`, exactly as a user would, and the
//! profile is read back from what the run itself recorded — per link the hop from the producer's
//! publish stamp to the consumer's own receive stamp, sensor sample → command and → surfaces,
//! tick release jitter, per-node execution time — with the warm-up frames left out; and per node
//! process what the launcher reports: peak RSS, wake-ups, steady-state allocations.
//!
//! Design decision: the run is a child `aeroloop run`, not the runtime called in this process, so
//! the profile is of the very binary and process group a user deploys (its launcher, its
//! cleanup), and a failed run is reported like any failed measurement.
use aeroloop_runtime::log::{LinkHop, NodeTiming, Percentiles, Summary};
use aeroloop_runtime::transport::{cleanup_run, RunId};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// What can go wrong profiling a scenario.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioBenchError {
    /// The scenario could not be read or is not TOML with a `[run]` table.
    #[error("scenario {path}: {message}")]
    Scenario {
        /// The scenario file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// The scratch directory or the shortened scenario could not be written.
    #[error("writing {path}")]
    Scratch {
        /// The file or directory.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// `aeroloop run` could not be started.
    #[error("starting {program}")]
    Spawn {
        /// The binary.
        program: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The run failed.
    #[error("the run of {scenario} failed ({status}): {stderr}")]
    Run {
        /// The scenario.
        scenario: String,
        /// Its exit status.
        status: String,
        /// What it said.
        stderr: String,
    },
    /// The run's output or log could not be read.
    #[error("reading the run's {what}: {message}")]
    Output {
        /// Which output.
        what: &'static str,
        /// What is wrong.
        message: String,
    },
}

/// A scenario to profile (builder setters, then [`ScenarioBench::run`]).
#[derive(Debug, Clone)]
pub struct ScenarioBench {
    program: PathBuf,
    scenario: PathBuf,
    seconds: f64,
    warmup_s: f64,
    realtime: bool,
    run_id: String,
}

/// The profile of one scenario run.
#[derive(Debug, Clone, Serialize)]
pub struct ScenarioProfile {
    /// The scenario file as given.
    pub scenario: String,
    /// "realtime" or "lockstep".
    pub mode: String,
    /// Simulated seconds flown.
    pub seconds: f64,
    /// Seconds at the start left out of the timing figures.
    pub warmup_s: f64,
    /// Ticks in the log.
    pub ticks: u64,
    /// Tick release jitter (publish − due; real time only).
    pub release_jitter: Option<Percentiles>,
    /// Sensor sample → actuator command of the same frame (publish to publish).
    pub sensors_to_command: Option<Percentiles>,
    /// Sensor sample → surface positions of the same frame.
    pub sensors_to_surfaces: Option<Percentiles>,
    /// Per link, publish → the consumer's receive.
    pub links: Vec<LinkHop>,
    /// Per node, execution time and (real time) overruns.
    pub nodes: Vec<NodeTiming>,
    /// Per node process: peak RSS, context switches, CPU time and steady-state allocations, as
    /// `aeroloop run --json` reports them under `processes`.
    pub processes: serde_json::Value,
}

impl ScenarioBench {
    /// `program run SCENARIO`, 10 simulated seconds in real time, the first second left out.
    #[must_use]
    pub fn new(program: impl Into<PathBuf>, scenario: impl Into<PathBuf>, run_id: &str) -> Self {
        ScenarioBench {
            program: program.into(),
            scenario: scenario.into(),
            seconds: 10.0,
            warmup_s: 1.0,
            realtime: true,
            run_id: run_id.to_string(),
        }
    }

    /// Simulated seconds to fly (the scenario's `[run] duration_s` is replaced).
    #[must_use]
    pub fn seconds(mut self, s: f64) -> Self {
        self.seconds = s;
        self
    }

    /// Seconds at the start left out of the timing figures.
    #[must_use]
    pub fn warmup_s(mut self, s: f64) -> Self {
        self.warmup_s = s;
        self
    }

    /// Real time (default) or lockstep.
    #[must_use]
    pub fn realtime(mut self, on: bool) -> Self {
        self.realtime = on;
        self
    }

    /// Checks the settings and the scenario file before anything is measured.
    pub fn check(&self) -> Result<(), ScenarioBenchError> {
        self.shortened().map(|_| ())
    }

    /// The scenario's text with `[run] duration_s` set to the bench's length.
    fn shortened(&self) -> Result<String, ScenarioBenchError> {
        let path = self.scenario.display().to_string();
        let bad = |message: String| ScenarioBenchError::Scenario {
            path: path.clone(),
            message,
        };
        if !(self.seconds.is_finite() && self.seconds > 0.0) {
            return Err(bad(format!(
                "the bench length {} s must be positive",
                self.seconds
            )));
        }
        if !(self.warmup_s.is_finite() && (0.0..self.seconds).contains(&self.warmup_s)) {
            return Err(bad(format!(
                "the warm-up {} s must be at least 0 and shorter than the run ({} s)",
                self.warmup_s, self.seconds
            )));
        }
        let text = std::fs::read_to_string(&self.scenario).map_err(|e| bad(e.to_string()))?;
        let mut doc: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| bad(e.to_string()))?;
        let run = doc
            .get_mut("run")
            .and_then(toml::Value::as_table_mut)
            .ok_or_else(|| bad("no [run] table".into()))?;
        run.insert("duration_s".into(), toml::Value::Float(self.seconds));
        toml::to_string(&doc).map_err(|e| bad(e.to_string()))
    }

    /// Flies the scenario and reads its profile. The run's shared memory is removed whatever
    /// happened; its scratch files too.
    pub fn run(&self) -> Result<ScenarioProfile, ScenarioBenchError> {
        let text = self.shortened()?;
        let dir = std::env::temp_dir().join(format!("aeroloop-bench-{}", self.run_id));
        let scratch = |path: &Path| {
            let path = path.display().to_string();
            move |source| ScenarioBenchError::Scratch { path, source }
        };
        std::fs::create_dir_all(&dir).map_err(scratch(&dir))?;
        let result = self.fly(&dir, &text);
        if let Ok(run) = RunId::new(&self.run_id) {
            cleanup_run(&run);
        }
        let _ = std::fs::remove_dir_all(&dir);
        result
    }

    fn fly(&self, dir: &Path, text: &str) -> Result<ScenarioProfile, ScenarioBenchError> {
        // The shortened copy sits in the scenario's own folder, so that files it names relative
        // to itself are found; it is removed right after the run.
        let name = self.scenario.file_name().map_or_else(
            || "scenario.toml".into(),
            |n| n.to_string_lossy().into_owned(),
        );
        let folder = self.scenario.parent().unwrap_or(Path::new("."));
        let copy = folder.join(format!(".bench-{}-{name}", self.run_id));
        std::fs::write(&copy, text).map_err(|source| ScenarioBenchError::Scratch {
            path: copy.display().to_string(),
            source,
        })?;
        let log = dir.join("run.alog");
        let mut cmd = Command::new(&self.program);
        cmd.arg("run")
            .arg(&copy)
            .arg("--run-id")
            .arg(&self.run_id)
            .arg("--log")
            .arg(&log)
            .arg("--json")
            .stdin(Stdio::null());
        if self.realtime {
            cmd.arg("--realtime");
        }
        let out = cmd.output();
        let _ = std::fs::remove_file(&copy);
        let out = out.map_err(|source| ScenarioBenchError::Spawn {
            program: self.program.display().to_string(),
            source,
        })?;
        if !out.status.success() {
            return Err(ScenarioBenchError::Run {
                scenario: self.scenario.display().to_string(),
                status: out.status.to_string(),
                stderr: String::from_utf8_lossy(&out.stderr).trim().to_string(),
            });
        }
        let json: serde_json::Value =
            serde_json::from_slice(&out.stdout).map_err(|e| ScenarioBenchError::Output {
                what: "JSON report",
                message: e.to_string(),
            })?;
        let read = |e: aeroloop_runtime::log::LogReadError| ScenarioBenchError::Output {
            what: "log",
            message: e.to_string(),
        };
        let whole = Summary::from_path(&log).map_err(read)?;
        let warmup = warmup_frames(whole.ticks, whole.duration_s, self.warmup_s);
        let s = Summary::from_path_timing_from(&log, warmup).map_err(read)?;
        Ok(ScenarioProfile {
            scenario: self.scenario.display().to_string(),
            mode: s.mode.clone(),
            seconds: self.seconds,
            warmup_s: self.warmup_s,
            ticks: s.ticks,
            release_jitter: s.frames.release_jitter,
            sensors_to_command: s.frames.sensors_to_command,
            sensors_to_surfaces: s.frames.sensors_to_surfaces,
            links: s.frames.links,
            nodes: s.frames.nodes,
            processes: json
                .get("processes")
                .cloned()
                .unwrap_or(serde_json::Value::Null),
        })
    }
}

/// The first frame after `warmup_s` of a run of `ticks` ticks over `duration_s` simulated
/// seconds (frames 0..=duration·rate).
#[must_use]
pub fn warmup_frames(ticks: u64, duration_s: f64, warmup_s: f64) -> u64 {
    if ticks < 2 || duration_s <= 0.0 {
        return 0;
    }
    let rate = (ticks - 1) as f64 / duration_s;
    (warmup_s * rate).round() as u64
}

impl ScenarioProfile {
    /// The profile as a table for people.
    #[must_use]
    pub fn render(&self) -> String {
        use std::fmt::Write as _;
        let mut o = String::new();
        let pct = |p: &Option<Percentiles>| match p {
            Some(p) => format!(
                "{:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>9.1} {:>7}",
                p.p50_us, p.p90_us, p.p99_us, p.p999_us, p.max_us, p.count
            ),
            None => format!(
                "{:>8} {:>8} {:>8} {:>8} {:>9} {:>7}",
                "-", "-", "-", "-", "-", 0
            ),
        };
        let _ = writeln!(
            o,
            "\nscenario {} ({}, {} s, first {} s left out, {} ticks)",
            self.scenario, self.mode, self.seconds, self.warmup_s, self.ticks
        );
        let _ = writeln!(
            o,
            "  {:<42} {:>8} {:>8} {:>8} {:>8} {:>9} {:>7}",
            "µs", "p50", "p90", "p99", "p99.9", "max", "count"
        );
        let _ = writeln!(
            o,
            "  {:<42} {}",
            "tick release jitter",
            pct(&self.release_jitter)
        );
        let _ = writeln!(
            o,
            "  {:<42} {}",
            "sensors → command",
            pct(&self.sensors_to_command)
        );
        let _ = writeln!(
            o,
            "  {:<42} {}",
            "sensors → surfaces",
            pct(&self.sensors_to_surfaces)
        );
        for l in &self.links {
            let _ = writeln!(
                o,
                "  {:<42} {}",
                format!("hop {} → {}", l.topic, l.consumer),
                pct(&Some(l.hop.clone()))
            );
        }
        for n in &self.nodes {
            let _ = writeln!(
                o,
                "  {:<42} {}",
                format!("exec {} (overruns {})", n.source, n.overruns),
                pct(&n.exec)
            );
        }
        if let Some(ps) = self.processes.as_array() {
            let _ = writeln!(
                o,
                "  {:<11} {:>10} {:>14} {:>16} {:>24}",
                "process", "peak RSS", "voluntary cs", "involuntary cs", "steady-state allocs"
            );
            for p in ps {
                let num = |v: &serde_json::Value| v.as_u64().map_or("-".into(), |n| n.to_string());
                let u = &p["usage"];
                let _ = writeln!(
                    o,
                    "  {:<11} {:>10} {:>14} {:>16} {:>24}",
                    p["role"].as_str().unwrap_or("?"),
                    u["peak_rss_kib"]
                        .as_u64()
                        .map_or("-".into(), |k| format!("{:.1} MiB", k as f64 / 1024.0)),
                    num(&u["voluntary_switches"]),
                    num(&u["involuntary_switches"]),
                    num(&p["memory"]["allocations"]),
                );
            }
        }
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_warm_up_is_counted_in_frames_of_the_runs_rate() {
        // 10 s at 1 kHz: 10,001 ticks; one second is 1,000 frames.
        assert_eq!(warmup_frames(10_001, 10.0, 1.0), 1_000);
        assert_eq!(warmup_frames(10_001, 10.0, 0.0), 0);
        // 2 s at 100 Hz.
        assert_eq!(warmup_frames(201, 2.0, 0.5), 50);
        assert_eq!(warmup_frames(1, 0.0, 1.0), 0);
    }

    #[test]
    fn the_scenario_is_shortened_and_bad_settings_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("s.toml");
        std::fs::write(&path, "[run]\nname = \"s\"\nduration_s = 100.0\n").unwrap();
        let b = ScenarioBench::new("aeroloop", &path, "t").seconds(2.5);
        let text = b.shortened().unwrap();
        let doc: toml::Table = text.parse().unwrap();
        assert_eq!(doc["run"]["duration_s"].as_float(), Some(2.5));
        assert_eq!(doc["run"]["name"].as_str(), Some("s"));
        let e = b.clone().warmup_s(3.0).shortened().unwrap_err().to_string();
        assert!(e.contains("warm-up") && e.contains("s.toml"), "{e}");
        std::fs::write(&path, "name = 1\n").unwrap();
        let e = b.shortened().unwrap_err().to_string();
        assert!(e.contains("no [run] table"), "{e}");
    }
}
