//! The runtime's own scenario sections: `[run]`, `[scheduler]`, `[nodes.<role>]` and `[[fault]]`.
//!
//! Each section is a plain serde type (`deny_unknown_fields`) with a `validate(prefix)` that returns
//! every problem as a [`ValueError`] under its full dotted key; [`super::load`] locates them in the
//! file. The binary composes these with the components' configs into its scenario type.
use super::ValueError;
use crate::time::RateChange;
use aeroloop_schemas::{corruption, NodeRole};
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

/// The lockstep batch of ticks when a scenario sets none (measured: 1.5× the throughput of one
/// tick at a time on the bench's scalar-ocm).
pub const DEFAULT_TICK_BATCH: u32 = 8;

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
    /// How many ticks the logger may lag behind the loop: in lockstep the scheduler issues a tick
    /// only while fewer than `log_window` issued ticks are unwritten (idle ticks are not issued);
    /// default 64, 1..=4096.
    #[serde(default = "default_log_window")]
    pub log_window: u32,
    /// Lockstep: how many ticks the scheduler issues at once, 1..=`log_window` (default
    /// [`DEFAULT_TICK_BATCH`] or the window, if narrower: [`SchedulerSection::tick_batch`]). The
    /// nodes step them in order, the last node of a frame ringing the first of the next, so the
    /// scheduler wakes once per batch instead of once per tick; the records are the same.
    #[serde(
        default,
        rename = "tick_batch",
        skip_serializing_if = "Option::is_none"
    )]
    pub tick_batch_set: Option<u32>,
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
    /// The lockstep batch of ticks: as set, or [`DEFAULT_TICK_BATCH`] within the window.
    #[must_use]
    pub fn tick_batch(&self) -> u32 {
        self.tick_batch_set
            .unwrap_or(DEFAULT_TICK_BATCH.min(self.log_window.max(1)))
    }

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
        if let Some(b) = self
            .tick_batch_set
            .filter(|b| *b == 0 || *b > self.log_window.max(1))
        {
            out.push(ValueError::new(
                join(prefix, "tick_batch"),
                format!(
                    "must be >= 1 and <= log_window ({}), got {b}",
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

/// What the group does when a node fails (exits with an error, is killed, or is declared failed
/// by its liveness): `[nodes.<role>] on_failure`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureResponse {
    /// The group stops, the node named.
    #[default]
    Stop,
    /// The launcher starts the node again (`restart_max` times within `restart_window_s`, after
    /// `restart_backoff_ms`, doubled per restart in the window); it rejoins at the current frame,
    /// cold, with an event. Real time only; past the budget the group stops.
    Restart,
}

/// What the scheduler does when a node is late — it missed `liveness_warn_frames` of its frames
/// — before it is declared failed: `[nodes.<role>] on_late`. Degrade before isolating.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LateResponse {
    /// Say so (`node_late`), nothing more.
    #[default]
    Warn,
    /// Say so, and degrade the node to its backup law (`node_degraded`, then the node's
    /// `backup_law`): the controller flies its fixed baseline, adaptation off, from the next
    /// tick. Real time only, for the controller; latched.
    BackupLaw,
    /// Say so, and move the node to a slower rate group — every `slower_rate_divider`-th base
    /// tick, its core built for that period — from its next frame on (`node_degraded`, then the
    /// node's `rate_changed`), so that a node whose steps take longer than its period keeps up.
    /// Real time only, for the estimator and the controller (the plant is the aircraft, the
    /// actuator the hardware); latched.
    SlowerRate,
}

/// A response asked for (whether, its key, its value) and what it needs: each (missing, why).
type Needs<'a> = (bool, &'a str, &'a str, &'a [(bool, &'a str)]);

/// What the controller flies on when its estimate is stale — older than its `input_timeout_s`:
/// the estimator lost, stopped or cut off: `[nodes.controller] on_estimate_lost`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimateLoss {
    /// The last estimate it had (said by `input_stale`).
    #[default]
    LastEstimate,
    /// The raw measurements (the plant's sensors, which the controller then also takes), as
    /// the pass-through estimator would have made them its estimate; said by
    /// `raw_measurements`, and again when a fresh estimate is back.
    RawMeasurements,
}

/// A node's restart budget (`[nodes.<role>] restart_max, restart_window_s, restart_backoff_ms`),
/// like cFS HS's restart count and dora's restart policy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RestartPolicy {
    /// At most this many restarts within `window`.
    pub max: u32,
    /// The window the restarts are counted over.
    pub window: std::time::Duration,
    /// The wait before the first restart in the window; doubled for each further one.
    pub backoff: std::time::Duration,
    /// A successor is started in advance and parked, built up to its core: on a failure it
    /// takes over at once (no backoff) and another is parked behind it (`standby`).
    pub standby: bool,
}

impl RestartPolicy {
    /// The wait before restart number `n` of the window (0-based): `backoff · 2ⁿ`, capped at the
    /// window.
    #[must_use]
    pub fn backoff_before(&self, n: u32) -> std::time::Duration {
        self.backoff
            .saturating_mul(1u32 << n.min(16))
            .min(self.window)
    }
}

/// The longest restart window, s (a day).
pub const MAX_RESTART_WINDOW_S: f64 = 86_400.0;

/// The longest wait before a restart, ms (a minute).
pub const MAX_RESTART_BACKOFF_MS: u64 = 60_000;

/// The roles a restart may be asked for: the plant is the aircraft (lost, the group stops, as for
/// the scheduler). A restarted logger writes a new segment of the same log.
pub const RESTARTABLE_ROLES: [NodeRole; 4] = [
    NodeRole::Estimator,
    NodeRole::Controller,
    NodeRole::Actuator,
    NodeRole::Logger,
];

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

/// The most frames `overrun_warn_frames` may count (the scheduler keeps twice as many reports).
pub const MAX_OVERRUN_WARN_FRAMES: u32 = 32;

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
    /// Real time: warn (an event of the scheduler) when the node has missed this many of its
    /// frames in a row (scheduled, not reported done); default none.
    pub liveness_warn_frames: Option<u32>,
    /// Real time: warn likewise (`node_late`, the text saying it overran) when the node has
    /// overrun this many of its last twice as many frames — its steps take longer than its
    /// period: it skips or republishes frames to keep up; `on_late` then applies as for a node
    /// that misses frames; 1..=32, default none.
    pub overrun_warn_frames: Option<u32>,
    /// Real time: declare the node failed when it has missed this many of its frames in a row —
    /// the scheduler stops it (SIGKILL: a hung process answers nothing else) and the group stops
    /// with it named; default none (the watchdog's time limit only).
    pub liveness_fatal_frames: Option<u32>,
    /// Say so (`input_stale`, then `input_fresh`) when an input the node steps with is older
    /// than this, s — its producer lost or stopped: the node flies on with the last one it had
    /// (the controller on the last estimate); default none.
    pub input_timeout_s: Option<f64>,
    /// What the group does when the node fails; default `stop`.
    pub on_failure: FailureResponse,
    /// `on_failure = "restart"`: at most this many restarts within `restart_window_s`; default 3.
    pub restart_max: u32,
    /// `on_failure = "restart"`: the window restarts are counted over, s; default 60.
    pub restart_window_s: f64,
    /// `on_failure = "restart"`: the wait before the first restart in the window, ms, doubled
    /// for each further one; default 100.
    pub restart_backoff_ms: u64,
    /// The controller only: once restarted, fly the backup law — the fixed baseline, adaptation
    /// off (said by a `backup_law` event); default false (the same law, cold).
    pub backup_law: bool,
    /// `on_failure = "restart"`, a step node (estimator, controller, actuator): keep a standby —
    /// its successor started in advance, its scenario loaded and its core built, parked before
    /// it opens any port; on a failure it takes over at once (the backoff does not apply, the
    /// budget does) and the launcher parks another behind it; default false.
    pub standby: bool,
    /// Real time: what the scheduler does when the node is late (`liveness_warn_frames`),
    /// before it is declared failed; default `warn`.
    pub on_late: LateResponse,
    /// `on_late = "slower_rate"`: the rate divider of the slower group (larger than
    /// `rate_divider`); default none.
    pub slower_rate_divider: Option<u32>,
    /// The controller only, with `input_timeout_s`: what it flies on when its estimate is
    /// stale; default `last_estimate`.
    pub on_estimate_lost: EstimateLoss,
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
            liveness_warn_frames: None,
            overrun_warn_frames: None,
            liveness_fatal_frames: None,
            input_timeout_s: None,
            on_failure: FailureResponse::default(),
            restart_max: 3,
            restart_window_s: 60.0,
            restart_backoff_ms: 100,
            backup_law: false,
            standby: false,
            on_late: LateResponse::default(),
            slower_rate_divider: None,
            on_estimate_lost: EstimateLoss::default(),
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
        for (key, v) in [
            ("liveness_warn_frames", self.liveness_warn_frames),
            ("liveness_fatal_frames", self.liveness_fatal_frames),
            ("overrun_warn_frames", self.overrun_warn_frames),
        ] {
            if v == Some(0) {
                out.push(ValueError::new(
                    join(prefix, key),
                    "must be >= 1 frame, got 0",
                ));
            }
        }
        if let Some(w) = self
            .overrun_warn_frames
            .filter(|w| *w > MAX_OVERRUN_WARN_FRAMES)
        {
            out.push(ValueError::new(
                join(prefix, "overrun_warn_frames"),
                format!("must be at most {MAX_OVERRUN_WARN_FRAMES} frames, got {w}"),
            ));
        }
        if let Some(t) = self
            .input_timeout_s
            .filter(|t| !(t.is_finite() && *t > 0.0))
        {
            out.push(ValueError::new(
                join(prefix, "input_timeout_s"),
                format!("must be finite and > 0, got {t}"),
            ));
        }
        if let (Some(w), Some(f)) = (self.liveness_warn_frames, self.liveness_fatal_frames) {
            if w >= f {
                out.push(ValueError::new(
                    join(prefix, "liveness_warn_frames"),
                    format!("must be less than liveness_fatal_frames ({f}), got {w}"),
                ));
            }
        }
        if self.restart_max == 0 {
            out.push(ValueError::new(
                join(prefix, "restart_max"),
                "must be >= 1 restart, got 0 (on_failure = \"stop\" restarts none)",
            ));
        }
        if !(self.restart_window_s.is_finite() && self.restart_window_s > 0.0)
            || self.restart_window_s > MAX_RESTART_WINDOW_S
        {
            out.push(ValueError::new(
                join(prefix, "restart_window_s"),
                format!(
                    "must be finite, > 0 and at most {MAX_RESTART_WINDOW_S} s, got {}",
                    self.restart_window_s
                ),
            ));
        }
        if self.restart_backoff_ms > MAX_RESTART_BACKOFF_MS {
            out.push(ValueError::new(
                join(prefix, "restart_backoff_ms"),
                format!(
                    "must be at most {MAX_RESTART_BACKOFF_MS} ms, got {}",
                    self.restart_backoff_ms
                ),
            ));
        }
        out
    }

    /// The node's restart budget, when `on_failure = "restart"` (valid only for a section
    /// [`NodeSection::validate`] accepts).
    #[must_use]
    pub fn restart_policy(&self) -> Option<RestartPolicy> {
        (self.on_failure == FailureResponse::Restart).then(|| RestartPolicy {
            max: self.restart_max,
            window: std::time::Duration::from_secs_f64(
                self.restart_window_s.clamp(1e-3, MAX_RESTART_WINDOW_S),
            ),
            backoff: std::time::Duration::from_millis(self.restart_backoff_ms),
            standby: self.standby,
        })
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

    /// Every node's failure response against the run's `mode`: a restart only for the
    /// [`RESTARTABLE_ROLES`] and only in real time (in lockstep a lost node stops the run
    /// cleanly: a restart there would break its determinism); `backup_law` only for a controller
    /// that restarts.
    #[must_use]
    pub fn validate_responses(&self, prefix: &str, mode: RunMode) -> Vec<ValueError> {
        let mut out = Vec::new();
        for role in aeroloop_schemas::NODE_ROLES {
            let n = self.get(role);
            let key = |k: &str| join(&join(prefix, role.name()), k);
            if n.on_failure == FailureResponse::Restart {
                if !RESTARTABLE_ROLES.contains(&role) {
                    let why = if role == NodeRole::Plant {
                        "the plant is the aircraft: lost, the group stops"
                    } else {
                        "the scheduler owns time: lost, the group stops"
                    };
                    out.push(ValueError::new(
                        key("on_failure"),
                        format!(
                            "\"restart\" is for the estimator, controller, actuator and logger only: {why}"
                        ),
                    ));
                } else if mode != RunMode::Realtime {
                    out.push(ValueError::new(
                        key("on_failure"),
                        "\"restart\" needs [run] mode = \"realtime\": in lockstep a lost node stops the run cleanly",
                    ));
                }
            }
            if n.standby && (role == NodeRole::Logger || n.on_failure != FailureResponse::Restart) {
                out.push(ValueError::new(
                    key("standby"),
                    "is for an estimator, controller or actuator with on_failure = \"restart\" (the successor it starts in advance)",
                ));
            }
            if n.backup_law
                && (role != NodeRole::Controller || n.on_failure != FailureResponse::Restart)
            {
                out.push(ValueError::new(
                    key("backup_law"),
                    "is for a controller with on_failure = \"restart\" (the law a restarted controller flies)",
                ));
            }
            // The controller's responses that need what decides them (when it counts as lost
            // or late), each refused by key with the first thing missing.
            let controller = role == NodeRole::Controller;
            let slowable = matches!(role, NodeRole::Estimator | NodeRole::Controller);
            let slower_than_its_rate = n.slower_rate_divider.is_some_and(|d| d > n.rate_divider);
            if n.slower_rate_divider.is_some() && n.on_late != LateResponse::SlowerRate {
                out.push(ValueError::new(
                    key("slower_rate_divider"),
                    "is for on_late = \"slower_rate\" (the group a late node is moved to)",
                ));
            }
            let checks: [Needs; 3] = [
                (
                    n.on_estimate_lost == EstimateLoss::RawMeasurements,
                    "on_estimate_lost",
                    "\"raw_measurements\"",
                    &[
                        (
                            !controller,
                            "is for the controller only (the node that takes the estimate)",
                        ),
                        (
                            n.input_timeout_s.is_none(),
                            "needs input_timeout_s (when the estimate counts as lost)",
                        ),
                    ],
                ),
                (
                    n.on_late == LateResponse::BackupLaw,
                    "on_late",
                    "\"backup_law\"",
                    &[
                        (
                            !controller,
                            "is for the controller only (the node with a backup law)",
                        ),
                        (
                            n.liveness_warn_frames.is_none() && n.overrun_warn_frames.is_none(),
                            "needs liveness_warn_frames or overrun_warn_frames (when the controller counts as late)",
                        ),
                        (
                            mode != RunMode::Realtime,
                            "needs [run] mode = \"realtime\": in lockstep no node is ever late",
                        ),
                    ],
                ),
                (
                    n.on_late == LateResponse::SlowerRate,
                    "on_late",
                    "\"slower_rate\"",
                    &[
                        (
                            !slowable,
                            "is for the estimator and the controller only (the plant is the aircraft, the actuator the hardware)",
                        ),
                        (
                            n.liveness_warn_frames.is_none() && n.overrun_warn_frames.is_none(),
                            "needs liveness_warn_frames or overrun_warn_frames (when the node counts as late)",
                        ),
                        (
                            !slower_than_its_rate,
                            "needs slower_rate_divider, larger than rate_divider (the group it is moved to)",
                        ),
                        (
                            !n.rate_schedule.is_empty(),
                            "cannot be combined with a rate_schedule (one move of the rate group per node)",
                        ),
                        (
                            mode != RunMode::Realtime,
                            "needs [run] mode = \"realtime\": in lockstep no node is ever late",
                        ),
                    ],
                ),
            ];
            for (asked, field, value, reasons) in checks {
                if let Some((_, why)) = reasons.iter().find(|(fails, _)| asked && *fails) {
                    out.push(ValueError::new(key(field), format!("{value} {why}")));
                }
            }
        }
        out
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
    /// From `at_s` until `until_s` (default: the end), every data sample the node publishes is
    /// corrupted as `corrupt` says, after its step (multi-process runs: the shell does it).
    Corrupt,
}

/// How a `corrupt` fault damages a node's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Corruption {
    /// The first channel's value (a measurement, an estimate, a command, a position) is NaN.
    Nan,
    /// The first channel's value is +∞.
    Infinity,
    /// The count of used entries is past the sample's capacity.
    OutOfRange,
    /// The sequence number is the previous sample's again.
    StaleSeq,
    /// The header names a schema that does not exist.
    WrongSchema,
    /// The header's frame is 1000 frames ahead of the one stepped.
    WrongFrame,
}

impl Corruption {
    /// Every kind, in the order of their tick codes.
    pub const ALL: [Corruption; 6] = [
        Corruption::Nan,
        Corruption::Infinity,
        Corruption::OutOfRange,
        Corruption::StaleSeq,
        Corruption::WrongSchema,
        Corruption::WrongFrame,
    ];

    /// Its name, as a scenario's `corrupt` key and `aeroloop inject` write it.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Corruption::Nan => "nan",
            Corruption::Infinity => "infinity",
            Corruption::OutOfRange => "out_of_range",
            Corruption::StaleSeq => "stale_seq",
            Corruption::WrongSchema => "wrong_schema",
            Corruption::WrongFrame => "wrong_frame",
        }
    }

    /// The kind of `name` ([`Corruption::name`]).
    #[must_use]
    pub fn from_name(name: &str) -> Option<Corruption> {
        Corruption::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Its code in a tick ([`aeroloop_schemas::corruption`]).
    #[must_use]
    pub fn code(self) -> u8 {
        match self {
            Corruption::Nan => corruption::NAN,
            Corruption::Infinity => corruption::INFINITY,
            Corruption::OutOfRange => corruption::OUT_OF_RANGE,
            Corruption::StaleSeq => corruption::STALE_SEQ,
            Corruption::WrongSchema => corruption::WRONG_SCHEMA,
            Corruption::WrongFrame => corruption::WRONG_FRAME,
        }
    }

    /// The kind of a tick's code; `None` for none (0) or a code no kind has.
    #[must_use]
    pub fn from_code(code: u8) -> Option<Corruption> {
        Corruption::ALL.into_iter().find(|c| c.code() == code)
    }
}

/// `[[fault]]`: a fault injected into one node (for integration tests of supervision).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSection {
    /// The node that fails.
    pub node: NodeRole,
    /// How it fails.
    pub kind: FaultKind,
    /// Simulated time of the fault, seconds; default 0, finite and ≥ 0, within the run.
    #[serde(default)]
    pub at_s: f64,
    /// The base tick of the fault instead of `at_s` (not both): exact whatever the rates, for
    /// faults at a fixed frame of a deterministic lockstep run; within the run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub at_frame: Option<u64>,
    /// `slow`: the extra compute time per step, µs (required, > 0; only for `slow`).
    #[serde(default)]
    pub compute_us: Option<u64>,
    /// `corrupt`: how the outputs are damaged (required; only for `corrupt`).
    #[serde(default)]
    pub corrupt: Option<Corruption>,
    /// `corrupt`: when the damage stops, s (excluded; > `at_s`); default the end of the run.
    #[serde(default)]
    pub until_s: Option<f64>,
}

impl FaultSection {
    /// Whether the fault has begun by frame `k`, at simulated time `t` (s): from `at_frame` if
    /// it is given, else from `at_s`.
    #[must_use]
    pub fn due(&self, k: u64, t: f64) -> bool {
        self.at_frame.map_or(t >= self.at_s, |f| k >= f)
    }

    /// Whether this is a `corrupt` fault in force at frame `k`, simulated time `t`: its
    /// corruption.
    #[must_use]
    pub fn corruption_at(&self, k: u64, t: f64) -> Option<Corruption> {
        (self.kind == FaultKind::Corrupt && self.due(k, t) && self.until_s.is_none_or(|u| t < u))
            .then_some(self.corrupt)
            .flatten()
    }
}

impl FaultSection {
    /// Semantic checks against a run of `duration_s` at `base_rate_hz` (a fault after its end
    /// would never happen, silently; not checked against a duration or rate that is itself
    /// refused); keys are reported under `prefix` (e.g. `"fault[0]"`).
    #[must_use]
    pub fn validate(&self, prefix: &str, base_rate_hz: f64, duration_s: f64) -> Vec<ValueError> {
        let mut out = Vec::new();
        if !(self.at_s.is_finite() && self.at_s >= 0.0) {
            out.push(ValueError::new(
                join(prefix, "at_s"),
                format!("must be finite and >= 0, got {}", self.at_s),
            ));
        } else if duration_s > 0.0 && self.at_s > duration_s {
            out.push(ValueError::new(
                join(prefix, "at_s"),
                format!(
                    "must be within the run (duration_s = {duration_s}), got {}",
                    self.at_s
                ),
            ));
        }
        // The fault's start in seconds, for the checks below.
        let mut start_s = self.at_s;
        if let Some(f) = self.at_frame {
            let last = (duration_s * base_rate_hz).round();
            if self.at_s != 0.0 {
                out.push(ValueError::new(
                    join(prefix, "at_frame"),
                    format!("give at_s or at_frame, not both (at_s = {})", self.at_s),
                ));
            } else if last.is_finite() && last > 0.0 && f as f64 > last {
                out.push(ValueError::new(
                    join(prefix, "at_frame"),
                    format!("must be within the run (its last frame is {last}), got {f}"),
                ));
            }
            if base_rate_hz > 0.0 {
                start_s = f as f64 / base_rate_hz;
            }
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
        match (self.kind, self.corrupt) {
            (FaultKind::Corrupt, None) => out.push(ValueError::new(
                join(prefix, "corrupt"),
                "a corrupt fault needs corrupt = nan, infinity, out_of_range, stale_seq, wrong_schema or wrong_frame",
            )),
            (FaultKind::Corrupt, Some(_)) | (_, None) => {}
            (_, Some(_)) => out.push(ValueError::new(
                join(prefix, "corrupt"),
                "only a corrupt fault takes corrupt",
            )),
        }
        if let Some(u) = self.until_s {
            if self.kind != FaultKind::Corrupt {
                out.push(ValueError::new(
                    join(prefix, "until_s"),
                    "only a corrupt fault takes until_s",
                ));
            } else if !(u.is_finite() && u > start_s) {
                out.push(ValueError::new(
                    join(prefix, "until_s"),
                    format!("must be finite and after the fault's start ({start_s} s), got {u}"),
                ));
            }
        }
        out
    }

    /// Checks every fault of a `[[fault]]` array whose key is `prefix` (e.g. `"fault"`), naming
    /// each as `fault[i]`.
    #[must_use]
    pub fn validate_all(
        faults: &[FaultSection],
        prefix: &str,
        base_rate_hz: f64,
        duration_s: f64,
    ) -> Vec<ValueError> {
        faults
            .iter()
            .enumerate()
            .flat_map(|(i, f)| f.validate(&format!("{prefix}[{i}]"), base_rate_hz, duration_s))
            .collect()
    }
}
