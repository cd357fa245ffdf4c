//! The runtime's own scenario sections: `[run]`, `[scheduler]`, `[nodes.<role>]` and `[[fault]]`.
//!
//! Each section is a plain serde type (`deny_unknown_fields`) with a `validate(prefix)` that returns
//! every problem as a [`ValueError`] under its full dotted key; [`super::load`] locates them in the
//! file. The binary composes these with the components' configs into its scenario type.
use super::ValueError;
use crate::time::RateChange;
use aeroloop_schemas::NodeRole;
use serde::{Deserialize, Serialize};

pub(crate) fn join(prefix: &str, field: &str) -> String {
    if prefix.is_empty() {
        field.to_string()
    } else {
        format!("{prefix}.{field}")
    }
}

/// How a run keeps time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RunMode {
    /// Simulation time: a tick goes out when the previous one is done; deterministic.
    #[default]
    Lockstep,
    /// Wall-clock frames: tick k goes out at `t0 + k·dt` on CLOCK_MONOTONIC, whoever is late.
    Realtime,
}

impl RunMode {
    /// The mode's name, as in configs, the log header and the summary.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            RunMode::Lockstep => "lockstep",
            RunMode::Realtime => "realtime",
        }
    }
}

/// `[run]`: what the run is called, how long it lasts, its seed, how it keeps time.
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
    /// Lockstep (default) or real time (`aeroloop run --realtime` overrides).
    #[serde(default)]
    pub mode: RunMode,
    /// Refuse to start (exit 2) when a node's real-time profile (`priority`, `mlockall`) cannot
    /// be granted, instead of warning and running without it; default false.
    #[serde(default)]
    pub require_realtime: bool,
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

/// What the real-time scheduler does when it wakes a whole frame or more after a tick was due.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CatchUp {
    /// Release only the latest due tick; the ticks in between are never released and are counted
    /// as skipped (a rate group's cycle slip).
    #[default]
    SkipToLatest,
    /// Release every missed tick at once, in order, then go on at the period.
    ReleaseAll,
}

/// When the logger reports a frame done (what the scheduler's window and the end of a run rely on).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogDurability {
    /// Once handed to the OS (`write`): survives a crash of the logger.
    #[default]
    Flushed,
    /// Once on the disk (`fdatasync`): survives a power loss; costs a disk round trip per batch.
    Synced,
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
    /// When a logged frame counts as done: `flushed` (default) or `synced`.
    #[serde(default)]
    pub log_durability: LogDurability,
    /// Real time: sleep until this long before a tick is due, then spin to the deadline (µs);
    /// default 0 (sleep to the deadline), less than the base period.
    #[serde(default)]
    pub spin_us: u64,
    /// Real time: what to do after waking a whole frame late; default `skip_to_latest`.
    #[serde(default)]
    pub catch_up: CatchUp,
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
        if r.is_finite() && r > 0.0 && self.spin_us as f64 >= 1e6 / r {
            out.push(ValueError::new(
                join(prefix, "spin_us"),
                format!(
                    "must be less than the base period ({} µs), got {}",
                    1e6 / r,
                    self.spin_us
                ),
            ));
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

/// What a node does in real time when it starts a frame whose deadline has already passed (it
/// was still busy with an earlier one).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OverrunPolicy {
    /// Do not step the late frame; consumers hold their last valid input.
    #[default]
    Skip,
    /// Do not step the late frame; publish the last outputs again, stamped for it.
    Republish,
    /// Hand the node to the fault response: it reports failure and the group stops.
    Fault,
}

/// How a node waits for its turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WaitStrategy {
    /// Block on the doorbell (the kernel wakes the node): no CPU while idle.
    #[default]
    Block,
    /// Spin on the doorbell with a pause hint: the lowest wake-up latency, one core burnt; for a
    /// node pinned to a core of its own.
    Spin,
}

/// The largest SCHED_FIFO priority.
pub const MAX_PRIORITY: u8 = 99;

/// One change of a node's rate group (`[nodes.<role>] rate_schedule = [{ at_s, rate_divider }]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RateStep {
    /// Simulated time of the change, s: the change takes effect at the first base tick at or
    /// after it (a time between ticks is rounded up to the next one).
    pub at_s: f64,
    /// The node's rate divider from then on, ≥ 1, counted from the change's tick.
    pub rate_divider: u32,
}

impl RateStep {
    /// The frame of the first base tick at or after `at_s` at `base_rate_hz`; a time within
    /// 1e-9 of a tick is that tick (so `5.0` s at 1 kHz is frame 5000, not 5001 by rounding).
    #[must_use]
    pub fn frame(&self, base_rate_hz: f64) -> u64 {
        let x = self.at_s * base_rate_hz;
        let nearest = x.round();
        let f = if (x - nearest).abs() <= 1e-9 * nearest.max(1.0) {
            nearest
        } else {
            x.ceil()
        };
        f.max(0.0) as u64
    }
}

/// One node's process settings: its rate group, and its flight-computer profile.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeSection {
    /// The node runs every `rate_divider`-th base tick; default 1, ≥ 1.
    pub rate_divider: u32,
    /// Scheduled changes of the rate group, in time order; default none.
    pub rate_schedule: Vec<RateStep>,
    /// Pin the process to this CPU core (checked against the machine by the launcher, not here).
    pub cpu: Option<usize>,
    /// Real time: the node is released this long after its tick is due (µs); default 0.
    pub phase_us: u64,
    /// Real time: how long a step may take (µs); its deadline is `phase_us + budget_us` after
    /// the tick was due. Default: the rest of the base period.
    pub budget_us: Option<u64>,
    /// Real time: what to do with a frame that starts after its deadline; default `skip`.
    pub overrun: OverrunPolicy,
    /// SCHED_FIFO priority, 1..=99; default none (the normal scheduler).
    pub priority: Option<u8>,
    /// Lock the process's memory (`mlockall`); default false.
    pub mlockall: bool,
    /// How the node waits for its turn; default `block`.
    pub wait: WaitStrategy,
}

impl Default for NodeSection {
    fn default() -> Self {
        NodeSection {
            rate_divider: 1,
            rate_schedule: Vec::new(),
            cpu: None,
            phase_us: 0,
            budget_us: None,
            overrun: OverrunPolicy::default(),
            priority: None,
            mlockall: false,
            wait: WaitStrategy::default(),
        }
    }
}

impl NodeSection {
    /// Semantic checks; keys are reported under `prefix` (e.g. `"nodes.plant"`).
    #[must_use]
    pub fn validate(&self, prefix: &str) -> Vec<ValueError> {
        let mut out = Vec::new();
        if self.rate_divider == 0 {
            out.push(ValueError::new(
                join(prefix, "rate_divider"),
                "must be >= 1, got 0",
            ));
        }
        if let Some(p) = self.priority {
            if !(1..=MAX_PRIORITY).contains(&p) {
                out.push(ValueError::new(
                    join(prefix, "priority"),
                    format!("must be a SCHED_FIFO priority 1..={MAX_PRIORITY}, got {p}"),
                ));
            }
        }
        if self.budget_us == Some(0) {
            out.push(ValueError::new(join(prefix, "budget_us"), "must be > 0"));
        }
        out
    }

    /// Checks the node's rate schedule against the run (`base_rate_hz`, `duration_s`): times
    /// finite, positive, strictly increasing (also once rounded to ticks) and before the end
    /// tick; dividers ≥ 1.
    #[must_use]
    pub fn validate_schedule(
        &self,
        prefix: &str,
        base_rate_hz: f64,
        duration_s: f64,
    ) -> Vec<ValueError> {
        let mut out = Vec::new();
        if !(base_rate_hz.is_finite() && base_rate_hz > 0.0 && duration_s.is_finite()) {
            return out; // reported by [scheduler] and [run]
        }
        let last_frame = (duration_s * base_rate_hz).round();
        let mut previous: Option<(f64, u64)> = None;
        for (i, step) in self.rate_schedule.iter().enumerate() {
            let key = format!("{}[{i}]", join(prefix, "rate_schedule"));
            if step.rate_divider == 0 {
                out.push(ValueError::new(
                    join(&key, "rate_divider"),
                    "must be >= 1, got 0",
                ));
            }
            if !(step.at_s.is_finite() && step.at_s > 0.0) {
                out.push(ValueError::new(
                    join(&key, "at_s"),
                    format!("must be finite and > 0, got {}", step.at_s),
                ));
                continue;
            }
            let frame = step.frame(base_rate_hz);
            if frame as f64 >= last_frame {
                out.push(ValueError::new(
                    join(&key, "at_s"),
                    format!(
                        "must be inside the run (before its end, {duration_s} s), got {}",
                        step.at_s
                    ),
                ));
            } else if let Some((t, f)) = previous.filter(|(t, f)| step.at_s <= *t || frame <= *f) {
                out.push(ValueError::new(
                    join(&key, "at_s"),
                    format!(
                        "must be after the previous change ({t} s, tick {f}), also once rounded up to a tick, got {} (tick {frame})",
                        step.at_s
                    ),
                ));
            }
            previous = Some((step.at_s, frame));
        }
        out
    }

    /// The rate changes of the schedule as frames of the base rate `base_rate_hz` (valid only
    /// for a schedule [`NodeSection::validate_schedule`] accepts; the topology refuses others).
    #[must_use]
    pub fn rate_changes(&self, base_rate_hz: f64) -> Vec<RateChange> {
        self.rate_schedule
            .iter()
            .map(|s| RateChange {
                frame: s.frame(base_rate_hz),
                divider: s.rate_divider,
            })
            .collect()
    }

    /// Every rate divider the node has during the run: the first, then the schedule's, each
    /// once, in order of first use.
    #[must_use]
    pub fn dividers(&self) -> Vec<u32> {
        let mut out = vec![self.rate_divider];
        for s in &self.rate_schedule {
            if !out.contains(&s.rate_divider) {
                out.push(s.rate_divider);
            }
        }
        out
    }

    /// Checks the node's phase and budget against the base period `period_us`: both inside the
    /// base frame.
    #[must_use]
    pub fn validate_timing(&self, prefix: &str, period_us: f64) -> Vec<ValueError> {
        let mut out = Vec::new();
        if self.phase_us as f64 >= period_us {
            out.push(ValueError::new(
                join(prefix, "phase_us"),
                format!(
                    "must be less than the base period ({period_us} µs), got {}",
                    self.phase_us
                ),
            ));
        } else if let Some(b) = self.budget_us {
            if (self.phase_us + b) as f64 > period_us {
                out.push(ValueError::new(
                    join(prefix, "budget_us"),
                    format!(
                        "phase_us + budget_us must fit in the base period ({period_us} µs), got {} + {b}",
                        self.phase_us
                    ),
                ));
            }
        }
        out
    }
}

/// `[nodes.<role>]`: per-node settings, every node optional.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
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

    /// The rate schedules of every node against the run ([`NodeSection::validate_schedule`]).
    #[must_use]
    pub fn validate_schedules(
        &self,
        prefix: &str,
        base_rate_hz: f64,
        duration_s: f64,
    ) -> Vec<ValueError> {
        aeroloop_schemas::NODE_ROLES
            .iter()
            .flat_map(|r| {
                self.get(*r)
                    .validate_schedule(&join(prefix, r.name()), base_rate_hz, duration_s)
            })
            .collect()
    }

    /// The settings of `role`, to change.
    pub fn get_mut(&mut self, role: NodeRole) -> &mut NodeSection {
        match role {
            NodeRole::Scheduler => &mut self.scheduler,
            NodeRole::Plant => &mut self.plant,
            NodeRole::Estimator => &mut self.estimator,
            NodeRole::Controller => &mut self.controller,
            NodeRole::Actuator => &mut self.actuator,
            NodeRole::Logger => &mut self.logger,
        }
    }

    /// The phases and budgets of every node against the base period of `base_rate_hz`.
    #[must_use]
    pub fn validate_timing(&self, prefix: &str, base_rate_hz: f64) -> Vec<ValueError> {
        if !(base_rate_hz.is_finite() && base_rate_hz > 0.0) {
            return Vec::new(); // reported by [scheduler]
        }
        let period_us = 1e6 / base_rate_hz;
        aeroloop_schemas::NODE_ROLES
            .iter()
            .flat_map(|r| {
                self.get(*r)
                    .validate_timing(&join(prefix, r.name()), period_us)
            })
            .collect()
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
            if role == NodeRole::Logger && node.priority.is_some() {
                out.push(ValueError::new(
                    join(&key, "priority"),
                    "the logger writes to disk and never runs at real-time priority",
                ));
            }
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
            if every_tick && !node.rate_schedule.is_empty() {
                out.push(ValueError::new(
                    join(&key, "rate_schedule"),
                    format!("the {role} runs on every tick and takes no rate schedule"),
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
    /// From `at_s` on, every step of the node takes `compute_us` longer (busy, on the CPU): a
    /// node slower than its frame.
    Slow,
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
    /// `slow`: the extra compute time per step, µs (required, > 0; only for `slow`).
    #[serde(default)]
    pub compute_us: Option<u64>,
}

impl FaultSection {
    /// Semantic checks; keys are reported under `prefix` (e.g. `"fault[0]"`).
    #[must_use]
    pub fn validate(&self, prefix: &str) -> Vec<ValueError> {
        let mut out = Vec::new();
        if !(self.at_s.is_finite() && self.at_s >= 0.0) {
            out.push(ValueError::new(
                join(prefix, "at_s"),
                format!("must be finite and >= 0, got {}", self.at_s),
            ));
        }
        match (self.kind, self.compute_us) {
            (FaultKind::Slow, None | Some(0)) => out.push(ValueError::new(
                join(prefix, "compute_us"),
                "a slow fault needs compute_us > 0 (the extra time per step)",
            )),
            (FaultKind::Slow, Some(_)) | (_, None) => {}
            (_, Some(_)) => out.push(ValueError::new(
                join(prefix, "compute_us"),
                "only a slow fault takes compute_us",
            )),
        }
        out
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
