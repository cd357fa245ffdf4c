//! The runtime's own scenario sections: `[run]`, `[scheduler]`, `[nodes.<role>]` and `[[fault]]`.
//!
//! Each section is a plain serde type (`deny_unknown_fields`) with a `validate(prefix)` that returns
//! every problem as a [`ValueError`] under its full dotted key; [`super::load`] locates them in the
//! file. The binary composes these with the components' configs into its scenario type.
use super::ValueError;
use aeroloop_schemas::NodeRole;
use serde::{Deserialize, Serialize};

pub(crate) fn join(prefix: &str, field: &str) -> String {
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

/// The logger's window when a scenario sets none.
pub const DEFAULT_LOG_WINDOW: u32 = 64;
/// The largest logger window: every subscriber's queue holds a window of samples.
pub const MAX_LOG_WINDOW: u32 = 4096;

fn default_log_window() -> u32 {
    DEFAULT_LOG_WINDOW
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
    /// How many frames the logger may lag behind the loop: in lockstep the scheduler issues tick
    /// k only once the logger has written frame k − `log_window`; default 64, 1..=4096.
    #[serde(default = "default_log_window")]
    pub log_window: u32,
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
        if !(1..=MAX_LOG_WINDOW).contains(&self.log_window) {
            out.push(ValueError::new(
                join(prefix, "log_window"),
                format!(
                    "must be >= 1 and <= {MAX_LOG_WINDOW} frames, got {}",
                    self.log_window
                ),
            ));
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
