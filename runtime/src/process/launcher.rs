//! The launcher: starts a run's process group, watches it, stops it when a node fails, reaps every
//! child and removes the run's iceoryx2 resources — whatever happened.
//!
//! Children are started with `PR_SET_PDEATHSIG`, so a launcher killed outright does not leave them
//! running. A child that exits with an error (or is killed by a signal) stops the group: the others
//! get SIGTERM (the logger flushes every completed frame), and SIGKILL after [`STOP_GRACE`].
//!
//! A node with a restart policy (`[nodes.<role>] on_failure = "restart"`, real time) is started
//! again instead: after its backoff, with its restart count in [`INCARNATION_ENV`], the dead
//! process's iceoryx2 ports removed first; past its budget (`restart_max` within
//! `restart_window_s`) its failure stops the group as any other. Dead nodes' stale resources are
//! also removed every [`CLEAN_DEAD_EVERY`] while the group runs. A restarted step node is
//! warm-started: the launcher keeps the newest state each such node publishes
//! ([`CoreState`], after every step), takes what is left of it when the node dies — before its
//! ports are removed — and hands it to the successor in a file ([`WARM_STATE_ENV`]). With
//! `standby`, the successor is started in advance and parked ([`STANDBY_ENV`]): on a failure
//! the launcher wakes it ([`TAKE_OVER`]) instead of spawning one after the backoff, and parks
//! the next behind it.
//!
//! The scheduler's own liveness is watched here, in real time ([`SchedulerWatch`]): the launcher
//! sees every tick, and a scheduler that issues none for its `liveness_fatal_frames` is declared
//! failed, stopped with SIGKILL and blamed — before the nodes' watchdogs fire, which would
//! otherwise blame the first node whose patience ran out.
//!
//! Each child is reaped with `wait4`, which gives what the kernel counted for it — peak resident
//! set size, context switches (wake-ups), CPU time — and each writes its steady-state allocation
//! count to a file the launcher names ([`super::memory`]); both go into its [`NodeReport`].
use super::common::{
    is_parked_standby, INCARNATION_ENV, STANDBY_ENV, TAKE_OVER, VERDICT_ENV, WARM_STATE_ENV,
};
use super::memory::{ProcessMemory, REPORT_ENV};
use super::signals;
use crate::scenario::RestartPolicy;
use crate::time::STEP_ROLES;
use crate::transport::{
    cleanup_run, quiet_iceoryx2, remove_dead_nodes, CleanupReport, QueueDepth, RunId, Subscriber,
    Transport, TransportBuilder,
};
use aeroloop_schemas::{CoreState, NodeRole, Tick};
use std::collections::VecDeque;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::Path;
use std::process::{Child, Command, ExitStatus};
use std::time::{Duration, Instant};

/// How long stopped nodes get to exit after SIGTERM before SIGKILL.
pub const STOP_GRACE: Duration = Duration::from_secs(3);
/// How often the launcher looks at its children.
pub const SUPERVISE_EVERY: Duration = Duration::from_millis(20);
/// How often the launcher removes dead iceoryx2 nodes' stale resources while the group runs.
pub const CLEAN_DEAD_EVERY: Duration = Duration::from_secs(1);

/// The exit code of a node that stops because another node of the group failed (the scheduler
/// seeing a FAILED heartbeat): a secondary failure, which the launcher never blames while the
/// primary one is in sight.
pub const SECONDARY_FAILURE_EXIT: i32 = 3;

/// Who the launcher blames for a failed run: the first node that failed on its own.
///
/// Why not simply the first child reaped: the launcher looks at its children every
/// [`SUPERVISE_EVERY`], and the node that failed and the scheduler that stopped because of it
/// (exit [`SECONDARY_FAILURE_EXIT`]) can both have exited by the same look. So a secondary failure
/// is blamed only until a primary one is seen; nodes the launcher itself stopped, and nodes that
/// exit after the launcher was interrupted or began stopping the group on a primary failure, are
/// never blamed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Blame {
    blamed: Option<(NodeRole, bool)>,
}

impl Blame {
    /// Takes note of `role` having exited with `exit`; `stopped_by_launcher` when the launcher
    /// had signalled it, `interrupted` when the launcher was asked to stop.
    pub fn observe(
        &mut self,
        role: NodeRole,
        exit: &NodeExit,
        stopped_by_launcher: bool,
        interrupted: bool,
    ) {
        if exit.success() || stopped_by_launcher || interrupted {
            return;
        }
        let secondary = *exit == NodeExit::Code(SECONDARY_FAILURE_EXIT);
        match self.blamed {
            None => self.blamed = Some((role, secondary)),
            Some((_, true)) if !secondary => self.blamed = Some((role, false)),
            Some(_) => {}
        }
    }

    /// The node blamed so far.
    #[must_use]
    pub fn blamed(&self) -> Option<NodeRole> {
        self.blamed.map(|(role, _)| role)
    }
}

/// How one node ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum NodeExit {
    /// Exited with this code.
    Code(i32),
    /// Killed by this signal.
    Signal(i32),
}

impl NodeExit {
    fn of(status: ExitStatus) -> Self {
        match (status.code(), status.signal()) {
            (Some(c), _) => NodeExit::Code(c),
            (None, Some(s)) => NodeExit::Signal(s),
            (None, None) => NodeExit::Code(-1),
        }
    }

    /// Whether the node ended cleanly.
    #[must_use]
    pub fn success(&self) -> bool {
        *self == NodeExit::Code(0)
    }
}

impl core::fmt::Display for NodeExit {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            NodeExit::Code(c) => write!(f, "exit code {c}"),
            NodeExit::Signal(s) => write!(f, "killed by signal {s}"),
        }
    }
}

/// What the kernel counted for one node process over its life (from `wait4`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct ProcessUsage {
    /// Peak resident set size, KiB.
    pub peak_rss_kib: u64,
    /// Voluntary context switches: the process blocked (waited for a doorbell, a sleep).
    pub voluntary_switches: u64,
    /// Involuntary context switches: the process was preempted.
    pub involuntary_switches: u64,
    /// User CPU time, µs.
    pub user_us: u64,
    /// System CPU time, µs.
    pub system_us: u64,
}

impl ProcessUsage {
    fn of(r: &libc::rusage) -> Self {
        let us = |t: libc::timeval| t.tv_sec as u64 * 1_000_000 + t.tv_usec as u64;
        ProcessUsage {
            peak_rss_kib: r.ru_maxrss.max(0) as u64,
            voluntary_switches: r.ru_nvcsw.max(0) as u64,
            involuntary_switches: r.ru_nivcsw.max(0) as u64,
            user_us: us(r.ru_utime),
            system_us: us(r.ru_stime),
        }
    }
}

/// Reaps `child` if it has exited, with what the kernel counted for it.
fn try_reap(child: &Child) -> Option<(ExitStatus, ProcessUsage)> {
    let mut status: libc::c_int = 0;
    // SAFETY: rusage is plain data, zeroed is a valid value; wait4 writes it and the status.
    let mut usage: libc::rusage = unsafe { core::mem::zeroed() };
    // SAFETY: wait4 on our own child's pid with WNOHANG; the pid is not reused before it is
    // reaped, and it is reaped only here.
    let pid = unsafe {
        libc::wait4(
            child.id() as libc::pid_t,
            &mut status,
            libc::WNOHANG,
            &mut usage,
        )
    };
    (pid == child.id() as libc::pid_t)
        .then(|| (ExitStatus::from_raw(status), ProcessUsage::of(&usage)))
}

/// One node of the group after the run.
#[derive(Debug, Clone)]
pub struct NodeReport {
    /// Role.
    pub role: NodeRole,
    /// Its process id.
    pub pid: u32,
    /// How it ended.
    pub exit: NodeExit,
    /// Whether the launcher stopped it (after another node failed).
    pub stopped_by_launcher: bool,
    /// What the kernel counted for it.
    pub usage: Option<ProcessUsage>,
    /// What it allocated in its steady state (a node that did not finish writes nothing).
    pub memory: Option<ProcessMemory>,
    /// How each process it replaced ended, oldest first, with how long after that end its
    /// successor was spawned (`on_failure = "restart"`; empty when it was never restarted).
    pub restarts: Vec<Restart>,
}

/// One restart of a node.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Restart {
    /// How the process it replaced ended.
    pub exit: NodeExit,
    /// From the launcher seeing that end to spawning the successor (the backoff and the
    /// dead-node cleanup), or to waking its standby.
    pub after: Duration,
    /// The successor was the node's standby (`standby`), woken, not spawned.
    pub standby: bool,
}

/// One node to launch: its role, its prepared command (the launcher adds its environment) and,
/// when it is restarted on failure, its restart budget.
#[derive(Debug)]
pub struct Member {
    /// Role.
    pub role: NodeRole,
    /// The `aeroloop node <role> ...` command.
    pub command: Command,
    /// Restart on failure, within this budget (`None`: its failure stops the group).
    pub restart: Option<RestartPolicy>,
}

/// Real time: the scheduler's liveness as the launcher watches it, from the ticks it sees
/// (`[nodes.scheduler] liveness_warn_frames, liveness_fatal_frames`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SchedulerWatch {
    /// The base period.
    pub period: Duration,
    /// The most frames between two issued ticks (idle ticks are not issued,
    /// `Topology::longest_tick_gap`): frames within it are not missed.
    pub tick_gap_frames: u64,
    /// Warn after this many frames missed.
    pub warn_frames: Option<u32>,
    /// Declare the scheduler failed after this many frames missed.
    pub fatal_frames: Option<u32>,
}

impl SchedulerWatch {
    /// The frames missed when the newest tick, of frame `last`, was due `since` ago: the frames
    /// due since, beyond the longest gap to the next issued tick.
    #[must_use]
    pub fn missed(&self, since: Duration) -> u64 {
        let due = (since.as_nanos() / self.period.as_nanos().max(1)) as u64;
        due.saturating_sub(self.tick_gap_frames)
    }
}

/// What the launcher knows of the scheduler's ticks (real time).
#[derive(Debug, Default)]
struct TickWatch {
    /// When the newest tick was due (CLOCK_MONOTONIC ns).
    due_ns: Option<u64>,
    /// The run's end tick has been seen: no tick follows.
    ended: bool,
    warned: bool,
}

impl TickWatch {
    fn saw(&mut self, t: &Tick) {
        self.due_ns = Some(t.due_ns);
        self.ended |= t.is_end();
        if self.warned {
            eprintln!(
                "aeroloop: the scheduler ticks again (frame {})",
                t.header.frame
            );
            self.warned = false;
        }
    }

    /// Looks at the scheduler's liveness now: `Some(missed)` when it is to be declared failed.
    fn check(&mut self, watch: &SchedulerWatch) -> Option<u64> {
        let due = self.due_ns.filter(|_| !self.ended)?;
        let since = Duration::from_nanos(super::clock::monotonic_ns().saturating_sub(due));
        let missed = watch.missed(since);
        if watch.fatal_frames.is_some_and(|f| missed >= u64::from(f)) {
            return Some(missed);
        }
        if watch.warn_frames.is_some_and(|w| missed >= u64::from(w)) && !self.warned {
            eprintln!("aeroloop: warning: the scheduler has issued no tick for {missed} frames");
            self.warned = true;
        }
        None
    }
}

/// What the launcher keeps of one member while the group runs.
struct Slot {
    role: NodeRole,
    command: Command,
    /// Its restart budget, when it restarts on failure.
    budget: Option<RestartBudget>,
    child: Child,
    exit: Option<NodeExit>,
    usage: Option<ProcessUsage>,
    stopped: bool,
    /// A restart due at this time (the process is reaped, its successor not spawned yet), and
    /// when the end was seen.
    pending: Option<(Instant, Instant, NodeExit)>,
    restarts: Vec<Restart>,
    /// A step node restarted on failure: the states it publishes.
    state: Option<KeptState>,
    /// Its standby (`standby`): its successor, started and parked.
    standby: Option<Child>,
}

/// What a step node restarted on failure has learned: its [`CoreState`] topic, and the newest
/// state received on it — what its successor warm-starts from.
struct KeptState {
    subscriber: Subscriber<CoreState>,
    newest: Option<Box<CoreState>>,
}

impl KeptState {
    /// Takes every state received since the last look, keeping the newest.
    fn drain(&mut self) {
        while let Ok(Some(s)) = self.subscriber.receive() {
            match &mut self.newest {
                Some(kept) => **kept = s,
                None => self.newest = Some(Box::new(s)),
            }
        }
    }

    /// Writes the newest state to `path` for a successor; whether there was one to write.
    fn write(&self, path: &Path) -> std::io::Result<bool> {
        let Some(state) = &self.newest else {
            return Ok(false);
        };
        let bytes = postcard::to_allocvec(&**state).map_err(std::io::Error::other)?;
        std::fs::write(path, bytes)?;
        Ok(true)
    }
}

/// Hands `slot`'s newest state to its successor in `path`: whether it is there. Without one (or
/// when it cannot be written, said) any older file is removed, so a successor told of `path`
/// starts cold rather than from a state of before.
fn hand_over_state(slot: &Slot, path: &Path) -> bool {
    match slot.state.as_ref().map(|k| k.write(path)) {
        Some(Ok(true)) => return true,
        Some(Err(e)) => eprintln!(
            "aeroloop: warning: cannot write {}'s state to {}: {e}; it restarts cold",
            slot.role,
            path.display()
        ),
        _ => {}
    }
    let _ = std::fs::remove_file(path);
    false
}

/// SIGKILLs a child of ours and reaps it.
fn kill_and_reap(child: &mut Child) {
    // SAFETY: kill(2) on our own, not yet reaped child: the pid cannot be reused before the
    // wait below.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGKILL);
    }
    let _ = child.wait();
}

/// The subscriber of `role`'s states when it is a step node restarted on failure (none when the
/// launcher has no transport: the successor then starts cold).
fn kept_state(watcher: Option<&Transport>, role: NodeRole, restarts: bool) -> Option<KeptState> {
    if !restarts || !STEP_ROLES.contains(&role) {
        return None;
    }
    let subscriber = watcher?.subscriber::<CoreState>(role).ok()?;
    Some(KeptState {
        subscriber,
        newest: None,
    })
}

/// A node's restart budget as it is spent: the restarts within the policy's window.
#[derive(Debug, Clone)]
pub struct RestartBudget {
    policy: RestartPolicy,
    /// When the restarts in the window happened, oldest first.
    recent: VecDeque<Instant>,
}

impl RestartBudget {
    /// A budget of `policy`, none spent.
    #[must_use]
    pub fn new(policy: RestartPolicy) -> Self {
        RestartBudget {
            policy,
            recent: VecDeque::new(),
        }
    }

    /// A failure at `now`: the backoff before its restart, or `None` when `max` restarts
    /// happened within the window before it (spent: not again).
    pub fn spend(&mut self, now: Instant) -> Option<Duration> {
        let window = self.policy.window;
        while self
            .recent
            .front()
            .is_some_and(|t| now.duration_since(*t) > window)
        {
            self.recent.pop_front();
        }
        if self.recent.len() >= self.policy.max as usize {
            return None;
        }
        let backoff = self.policy.backoff_before(self.recent.len() as u32);
        self.recent.push_back(now);
        Some(backoff)
    }

    /// The restarts within the window so far.
    #[must_use]
    pub fn in_window(&self) -> usize {
        self.recent.len()
    }

    /// The policy.
    #[must_use]
    pub fn policy(&self) -> RestartPolicy {
        self.policy
    }
}

/// What a run of the group came to.
#[derive(Debug, Clone)]
pub struct GroupOutcome {
    /// Every node, in launch order.
    pub nodes: Vec<NodeReport>,
    /// The first node that failed, if any.
    pub first_failure: Option<NodeRole>,
    /// The launcher itself was asked to stop (SIGINT/SIGTERM).
    pub interrupted: bool,
    /// The last frame the launcher saw ticked.
    pub last_frame_seen: Option<u64>,
    /// Wall time of the run.
    pub wall: Duration,
    /// What cleanup removed.
    pub cleanup: CleanupReport,
}

impl GroupOutcome {
    /// Whether every node ended cleanly.
    #[must_use]
    pub fn success(&self) -> bool {
        self.first_failure.is_none()
            && !self.interrupted
            && self.nodes.iter().all(|n| n.exit.success())
    }
}

/// Why the group could not be started.
#[derive(Debug, thiserror::Error)]
pub enum LaunchError {
    /// A node process could not be spawned.
    #[error("spawning {role}")]
    Spawn {
        /// Role.
        role: NodeRole,
        /// OS error.
        source: std::io::Error,
    },
    /// The launcher's signal handlers could not be installed.
    #[error("installing signal handlers")]
    Signals(#[source] std::io::Error),
}

/// Arms a child's death signal: the kernel signals it when the launcher dies, and a child whose
/// launcher died between fork and prctl exits at once.
fn arm_death_signal(cmd: &mut Command) {
    // The launcher's pid, read before fork: the child compares it with its parent after arming
    // the death signal.
    let launcher = std::process::id();
    // SAFETY: prctl and getppid are async-signal-safe and touch no memory of the parent; prctl
    // only asks the kernel to signal this child when the launcher dies.
    unsafe {
        cmd.pre_exec(move || {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            // The launcher may have died between fork and prctl, before the death signal was
            // armed: the child would then run orphaned. Its parent is no longer the launcher.
            if libc::getppid() as u32 != launcher {
                return Err(std::io::Error::other(
                    "the launcher exited while starting this node",
                ));
            }
            Ok(())
        });
    }
}

/// Starts `nodes`, supervises them to the end (restarting those with a restart policy when they
/// fail, within their budget), reaps them and cleans the run's resources. `progress` is called
/// with the newest frame ticked; `depth` is the run's queue depths (the launcher watches the tick
/// topic, whose service every process must open alike).
pub fn launch(
    run: &RunId,
    depth: QueueDepth,
    nodes: Vec<Member>,
    scheduler_watch: Option<SchedulerWatch>,
    mut progress: impl FnMut(u64),
) -> Result<GroupOutcome, LaunchError> {
    signals::install().map_err(LaunchError::Signals)?;
    let started = Instant::now();
    quiet_iceoryx2();
    // The launcher watches ticks for progress only; if that fails the run goes on without it.
    let watcher = TransportBuilder::new(run.clone(), "launcher")
        .queue_depth(depth)
        .create()
        .ok();
    let ticks = watcher
        .as_ref()
        .and_then(|t| t.subscriber::<Tick>(NodeRole::Scheduler).ok());

    let mut slots: Vec<Slot> = Vec::new();
    let mut spawn_error = None;
    // Where each child writes its memory report, and the launcher a restarted node's warm state
    // (removed after the run).
    let reports = std::env::temp_dir().join(format!("aeroloop-{}-memory", run.as_str()));
    let report_of = |role: NodeRole| reports.join(format!("{}.json", role.name()));
    let state_of = |role: NodeRole| reports.join(format!("{}.state", role.name()));
    // Why the launcher stopped the group, for the logger to end the log with.
    let verdict_file = reports.join("verdict");
    if std::fs::create_dir_all(&reports).is_err() {
        eprintln!(
            "aeroloop: warning: cannot create {}: the nodes' allocations will not be reported",
            reports.display()
        );
    }
    for Member {
        role,
        mut command,
        restart,
    } in nodes
    {
        command.env(REPORT_ENV, report_of(role));
        command.env(VERDICT_ENV, &verdict_file);
        arm_death_signal(&mut command);
        let state = kept_state(watcher.as_ref(), role, restart.is_some());
        match command.spawn() {
            Ok(child) => slots.push(Slot {
                standby: None,
                role,
                command,
                budget: restart.map(RestartBudget::new),
                child,
                exit: None,
                usage: None,
                stopped: false,
                pending: None,
                restarts: Vec::new(),
                state,
            }),
            Err(source) => {
                spawn_error = Some(LaunchError::Spawn { role, source });
                break;
            }
        }
    }

    for slot in slots
        .iter_mut()
        .filter(|s| s.budget.as_ref().is_some_and(|b| b.policy().standby))
    {
        park_standby(slot, &state_of(slot.role));
    }

    let mut blame = Blame::default();
    let mut interrupted = false;
    let mut stop_at: Option<Instant> = if spawn_error.is_some() {
        Some(Instant::now())
    } else {
        None
    };
    let mut last_frame_seen = None;
    let mut ticking = TickWatch::default();
    let mut cleaned_dead = Instant::now();
    // The scheduler declared failed by the launcher: for how many frames it issued no tick.
    let mut scheduler_silent: Option<u64> = None;
    // The verdict written last (rewritten while the group stops if the blame moves on).
    let mut verdict_written: Option<String> = None;
    loop {
        // Looked at before the children: a Ctrl-C reaches the whole process group, and a node that
        // exits on it must not be blamed as the group's first failure.
        if signals::termination_requested() {
            interrupted = true;
        }
        let now = Instant::now();
        for slot in &mut slots {
            if slot.exit.is_some() {
                continue;
            }
            if let Some((due, seen, exit)) = slot.pending.take() {
                if stop_at.is_some() || interrupted {
                    // The group is stopping: the restart is off, the last end stands.
                    slot.exit = Some(exit);
                } else if now >= due {
                    if let Err(e) = respawn(slot, seen, &exit, &state_of(slot.role)) {
                        eprintln!("aeroloop: node {} could not be restarted: {e}", slot.role);
                        blame.observe(slot.role, &exit, false, interrupted);
                        slot.exit = Some(exit);
                    }
                } else {
                    slot.pending = Some((due, seen, exit));
                }
                continue;
            }
            let Some((status, usage)) = try_reap(&slot.child) else {
                continue;
            };
            let exit = NodeExit::of(status);
            slot.usage = Some(usage);
            let restartable = !exit.success() && !slot.stopped && !interrupted && stop_at.is_none();
            if let Some(budget) = slot.budget.as_mut().filter(|_| restartable) {
                let policy = budget.policy();
                match budget.spend(now) {
                    Some(backoff) => {
                        eprintln!(
                            "aeroloop: node {} failed ({exit}): restarting it in {} ms ({} of {} within {} s)",
                            slot.role,
                            backoff.as_millis(),
                            budget.in_window(),
                            policy.max,
                            policy.window.as_secs_f64(),
                        );
                        // What it published last is taken while its ports are still there.
                        if let Some(kept) = &mut slot.state {
                            kept.drain();
                        }
                        // Its ports go now, before its successor makes its own (a publisher slot
                        // stays taken until then): survivors' next send or receive sees it gone.
                        remove_dead_nodes(run);
                        if take_over(slot, now, &exit, &state_of(slot.role)) {
                            eprintln!(
                                "aeroloop: node {}'s standby took over (pid {})",
                                slot.role,
                                slot.child.id()
                            );
                            park_standby(slot, &state_of(slot.role));
                            continue;
                        }
                        slot.pending = Some((now + backoff, now, exit));
                        continue;
                    }
                    None => eprintln!(
                        "aeroloop: node {} failed ({exit}) again: restarted {} times within {} s, its restart_max — not again",
                        slot.role,
                        policy.max,
                        policy.window.as_secs_f64()
                    ),
                }
            }
            blame.observe(slot.role, &exit, slot.stopped, interrupted);
            slot.exit = Some(exit);
        }
        for kept in slots.iter_mut().filter_map(|s| s.state.as_mut()) {
            kept.drain();
        }
        if let Some(sub) = &ticks {
            while let Ok(Some(t)) = sub.receive() {
                last_frame_seen = Some(t.header.frame);
                ticking.saw(&t);
                progress(t.header.frame);
            }
        }
        if let Some(watch) = scheduler_watch.filter(|_| stop_at.is_none() && !interrupted) {
            if let Some(missed) = ticking.check(&watch) {
                if let Some(s) = slots
                    .iter_mut()
                    .find(|s| s.role == NodeRole::Scheduler && s.exit.is_none())
                {
                    eprintln!(
                        "aeroloop: the scheduler issued no tick for {missed} frames (liveness_fatal_frames = {}): declared failed and stopped",
                        watch.fatal_frames.unwrap_or(0)
                    );
                    scheduler_silent = Some(missed);
                    // SAFETY: kill(2) on our own, not yet reaped child: the pid cannot be reused.
                    unsafe {
                        libc::kill(s.child.id() as libc::pid_t, libc::SIGKILL);
                    }
                    blame.observe(
                        NodeRole::Scheduler,
                        &NodeExit::Signal(libc::SIGKILL),
                        false,
                        false,
                    );
                }
            }
        }
        if slots.iter().all(|s| s.exit.is_some()) {
            break;
        }
        let first_failure = blame.blamed();
        if stop_at.is_none() && (first_failure.is_some() || interrupted) {
            stop_at = Some(Instant::now());
        }
        if stop_at.is_some() && spawn_error.is_none() {
            let verdict = verdict(first_failure, &slots, scheduler_silent, interrupted);
            if verdict_written.as_ref() != Some(&verdict) {
                // Before the SIGTERM below: the logger reads it as it stops.
                if let Err(e) = std::fs::write(&verdict_file, &verdict) {
                    eprintln!(
                        "aeroloop: warning: cannot write {}: {e}",
                        verdict_file.display()
                    );
                }
                verdict_written = Some(verdict);
            }
        }
        if let Some(at) = stop_at {
            let signal = if at.elapsed() < STOP_GRACE {
                libc::SIGTERM
            } else {
                libc::SIGKILL
            };
            for slot in &mut slots {
                if slot.exit.is_none() && (!slot.stopped || signal == libc::SIGKILL) {
                    // SAFETY: kill(2) on our own, not yet reaped child: the pid cannot be reused.
                    unsafe {
                        libc::kill(slot.child.id() as libc::pid_t, signal);
                    }
                    slot.stopped = true;
                }
            }
        } else if cleaned_dead.elapsed() >= CLEAN_DEAD_EVERY {
            remove_dead_nodes(run);
            cleaned_dead = Instant::now();
        }
        std::thread::sleep(SUPERVISE_EVERY);
    }
    drop(ticks);
    for slot in &mut slots {
        slot.state = None;
        // A parked standby has opened nothing: it ends with the group.
        if let Some(mut standby) = slot.standby.take() {
            kill_and_reap(&mut standby);
        }
    }
    drop(watcher);
    let cleanup = cleanup_run(run);
    if let Some(e) = spawn_error {
        let _ = std::fs::remove_dir_all(&reports);
        return Err(e);
    }
    let nodes = slots
        .into_iter()
        .map(|slot| {
            let path = report_of(slot.role);
            let memory = match ProcessMemory::read(&path) {
                Ok(m) => Some(m),
                // A node that failed or was stopped writes none.
                Err(_) if !path.exists() => None,
                Err(e) => {
                    eprintln!("aeroloop: warning: {e}");
                    None
                }
            };
            NodeReport {
                role: slot.role,
                pid: slot.child.id(),
                exit: slot.exit.unwrap_or(NodeExit::Code(-1)),
                stopped_by_launcher: slot.stopped,
                usage: slot.usage,
                memory,
                restarts: slot.restarts,
            }
        })
        .collect();
    let _ = std::fs::remove_dir_all(&reports);
    Ok(GroupOutcome {
        nodes,
        first_failure: blame.blamed(),
        interrupted,
        last_frame_seen,
        wall: started.elapsed(),
        cleanup,
    })
}

/// Starts `slot`'s standby: its next successor, parked ([`STANDBY_ENV`]) with its restart count
/// and where its warm state will be. A standby that cannot be started leaves the restarts to
/// the backoff (said).
fn park_standby(slot: &mut Slot, state_file: &Path) {
    let n = slot.restarts.len() + 1;
    slot.command
        .env(INCARNATION_ENV, n.to_string())
        .env(STANDBY_ENV, "1")
        .env(WARM_STATE_ENV, state_file);
    let spawned = slot.command.spawn();
    slot.command.env_remove(STANDBY_ENV);
    match spawned {
        Ok(child) => slot.standby = Some(child),
        Err(e) => eprintln!(
            "aeroloop: warning: {}'s standby could not be started ({e}): it is restarted after its backoff",
            slot.role
        ),
    }
}

/// How long the launcher waits for a standby to have parked before it gives up on it.
const PARK_PATIENCE: Duration = Duration::from_secs(5);

/// Wakes `slot`'s standby to take over from its failed process (seen at `seen`, ended with
/// `exit`), its warm state written to `state_file` first (or the old one removed); returns
/// whether it did. A standby not parked within [`PARK_PATIENCE`], or gone, is given up on (the
/// restart then waits for its backoff).
fn take_over(slot: &mut Slot, seen: Instant, exit: &NodeExit, state_file: &Path) -> bool {
    let Some(mut standby) = slot.standby.take() else {
        return false;
    };
    // The standby was told of the file when it was parked.
    hand_over_state(slot, state_file);
    let pid = standby.id();
    let since = Instant::now();
    while !is_parked_standby(pid) {
        if since.elapsed() > PARK_PATIENCE || !matches!(standby.try_wait(), Ok(None)) {
            eprintln!(
                "aeroloop: warning: {}'s standby (pid {pid}) never parked: restarting it after its backoff",
                slot.role
            );
            kill_and_reap(&mut standby);
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    // SAFETY: kill(2) on our own, not yet reaped child (parked: the signal is blocked and
    // waited for, so it wakes it).
    unsafe {
        libc::kill(pid as libc::pid_t, TAKE_OVER);
    }
    note_successor(slot, standby, seen, exit, true);
    true
}

/// `successor` replaces `slot`'s failed process (seen at `seen`, ended with `exit`), woken
/// from standby or spawned.
fn note_successor(
    slot: &mut Slot,
    successor: Child,
    seen: Instant,
    exit: &NodeExit,
    standby: bool,
) {
    slot.child = successor;
    slot.usage = None;
    slot.restarts.push(Restart {
        exit: exit.clone(),
        after: seen.elapsed(),
        standby,
    });
}

/// Why the launcher stops the group, as [`VERDICT_ENV`]'s file holds it: the blamed role's name
/// (or `-`) on the first line, the cause on the second.
fn verdict(
    blamed: Option<NodeRole>,
    slots: &[Slot],
    scheduler_silent: Option<u64>,
    interrupted: bool,
) -> String {
    let exit_of = |role| {
        slots
            .iter()
            .find(|s| s.role == role)
            .and_then(|s| s.exit.as_ref())
    };
    match (blamed, scheduler_silent) {
        (Some(NodeRole::Scheduler), Some(frames)) => format!(
            "scheduler\ngroup stopped: scheduler declared failed, no tick for {frames} frames"
        ),
        (Some(role), _) => match exit_of(role) {
            Some(exit) => format!("{role}\ngroup stopped: {role} failed ({exit})"),
            None => format!("{role}\ngroup stopped: {role} failed"),
        },
        (None, _) if interrupted => "-\ngroup stopped: interrupted".to_string(),
        (None, _) => "-\ngroup stopped".to_string(),
    }
}

/// Spawns the successor of `slot`'s failed process (which ended with `exit`, seen at `seen`;
/// its ports were removed when it was reaped), its restart count in [`INCARNATION_ENV`] and,
/// when the launcher kept a state of it, that state written to `state_file`
/// ([`WARM_STATE_ENV`]; without one, or when it cannot be written, the successor starts cold).
fn respawn(
    slot: &mut Slot,
    seen: Instant,
    exit: &NodeExit,
    state_file: &Path,
) -> std::io::Result<()> {
    let n = slot.restarts.len() + 1;
    slot.command.env(INCARNATION_ENV, n.to_string());
    if hand_over_state(slot, state_file) {
        slot.command.env(WARM_STATE_ENV, state_file);
    } else {
        slot.command.env_remove(WARM_STATE_ENV);
    }
    let successor = slot.command.spawn()?;
    note_successor(slot, successor, seen, exit, false);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scheduler_misses_the_frames_due_beyond_the_longest_gap_between_its_ticks() {
        let watch = SchedulerWatch {
            period: Duration::from_millis(1),
            tick_gap_frames: 10,
            warn_frames: Some(5),
            fatal_frames: Some(50),
        };
        // Idle ticks are not issued: ten frames without a tick are not yet late.
        assert_eq!(watch.missed(Duration::from_micros(9_900)), 0);
        assert_eq!(watch.missed(Duration::from_millis(10)), 0);
        assert_eq!(watch.missed(Duration::from_millis(60)), 50);
        let every_tick = SchedulerWatch {
            tick_gap_frames: 1,
            ..watch
        };
        assert_eq!(every_tick.missed(Duration::from_millis(51)), 50);
    }

    #[test]
    fn a_restart_budget_doubles_its_backoff_and_is_spent_within_its_window_only() {
        let policy = RestartPolicy {
            max: 3,
            window: Duration::from_secs(10),
            backoff: Duration::from_millis(50),
            standby: false,
        };
        let mut b = RestartBudget::new(policy);
        let t0 = Instant::now();
        let at = |s: u64| t0 + Duration::from_secs(s);
        // Three failures within the window: 50, 100, 200 ms; the fourth is refused.
        assert_eq!(b.spend(at(0)), Some(Duration::from_millis(50)));
        assert_eq!(b.spend(at(1)), Some(Duration::from_millis(100)));
        assert_eq!(b.spend(at(2)), Some(Duration::from_millis(200)));
        assert_eq!(b.spend(at(3)), None);
        assert_eq!(b.in_window(), 3);
        // Past the window of the first (more than 10 s after it), one restart is free again,
        // with the backoff of the second in the window.
        assert_eq!(b.spend(at(11)), Some(Duration::from_millis(200)));
        assert_eq!(b.spend(at(11)), None);
        // Long after: the window is empty, the backoff is back to its start.
        assert_eq!(b.spend(at(100)), Some(Duration::from_millis(50)));
        // The backoff never exceeds the window.
        let long = RestartPolicy {
            max: 40,
            window: Duration::from_secs(1),
            backoff: Duration::from_millis(300),
            standby: false,
        };
        assert_eq!(long.backoff_before(30), Duration::from_secs(1));
    }

    #[test]
    fn a_secondary_failure_is_blamed_only_until_the_primary_is_seen() {
        let secondary = NodeExit::Code(SECONDARY_FAILURE_EXIT);
        // The scheduler is reaped first in the same look as the failing plant.
        let mut b = Blame::default();
        b.observe(NodeRole::Scheduler, &secondary, false, false);
        assert_eq!(b.blamed(), Some(NodeRole::Scheduler));
        b.observe(NodeRole::Plant, &NodeExit::Code(1), false, false);
        assert_eq!(b.blamed(), Some(NodeRole::Plant));
        // A later failure does not replace a primary one.
        b.observe(NodeRole::Actuator, &NodeExit::Signal(9), false, false);
        assert_eq!(b.blamed(), Some(NodeRole::Plant));
    }

    #[test]
    fn stopped_interrupted_and_clean_exits_are_never_blamed() {
        let mut b = Blame::default();
        b.observe(NodeRole::Logger, &NodeExit::Code(0), false, false);
        b.observe(NodeRole::Estimator, &NodeExit::Signal(15), true, false);
        b.observe(NodeRole::Controller, &NodeExit::Code(1), false, true);
        assert_eq!(b.blamed(), None);
        // A primary failure first: a secondary one after it changes nothing.
        b.observe(NodeRole::Controller, &NodeExit::Signal(6), false, false);
        b.observe(
            NodeRole::Scheduler,
            &NodeExit::Code(SECONDARY_FAILURE_EXIT),
            false,
            false,
        );
        assert_eq!(b.blamed(), Some(NodeRole::Controller));
    }
}
