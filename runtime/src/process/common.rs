//! What every process of a group shares — the scheduler, the step-core shells and the logger: the
//! run's [`NodeContext`], [`NodeError`], start-up (signals, pinning, the transport), the alarm,
//! waits bounded by a watchdog, tick reception, heartbeats sent outside a step, fault injection,
//! the wall clock, and the run's processes looked up in /proc (for `aeroloop inject`, the
//! sweep of dead runs and the scheduler's look at who died).
//!
//! Why one file: these are the process side's conventions (how long a node waits, what it does on
//! SIGTERM, how a fault is injected), and each process must follow them the same way. Kept in one
//! place, no process module imports another.
use super::signals;
use crate::log::LogError;
use crate::scenario::{
    CatchUp, Corruption, FaultKind, FaultSection, LogDurability, OverrunPolicy, RunMode, Target,
    WaitStrategy, MAX_LOG_WINDOW,
};
use crate::time::Topology;
use crate::transport::{
    quiet_iceoryx2, Alarm, Doorbell, IoError, Publisher, QueueDepth, Rings, RunId, Subscriber,
    Transport, TransportBuilder, TransportError,
};
use aeroloop_schemas::{
    DataSample, Heartbeat, Latest, NodeRole, Outputs, SampleError, Tick, Validate, VisitMut,
    NODE_ROLES,
};
use std::time::{Duration, Instant};

/// How often a process's [`Alarm`] rings its doorbell so it looks at signals and the watchdog.
pub const POLL: Duration = Duration::from_millis(20);

/// How long the scheduler waits for every node to join (and a node for its first tick, at least).
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(30);

/// What every process of a run needs to know about it.
#[derive(Debug, Clone)]
pub struct NodeContext {
    /// The run.
    pub run: RunId,
    /// Rate groups and links.
    pub topology: Topology,
    /// A node that sees no progress for this long gives up.
    pub watchdog: Duration,
    /// Faults to inject (tests).
    pub faults: Vec<FaultSection>,
    /// Pin this process to this CPU.
    pub cpu: Option<usize>,
    /// How many issued ticks the logger may lag behind the loop (`[scheduler] log_window`).
    pub log_window: u32,
    /// Lockstep: how many ticks the scheduler issues at once (`[scheduler] tick_batch`).
    pub tick_batch: u32,
    /// When a logged frame counts as done (`[scheduler] log_durability`).
    pub log_durability: LogDurability,
    /// Lockstep or real time.
    pub mode: RunMode,
    /// The frame timing of real time: every node's release and deadline within the frame.
    pub frames: FrameTiming,
    /// This process's flight-computer profile.
    pub profile: Profile,
    /// Per role (by role id): the launcher restarts it when it fails (`on_failure =
    /// "restart"`), so its failure does not stop the group — the scheduler declares it failed,
    /// stops it and waits for it to rejoin; the launcher decides when the budget is spent.
    pub restarts: [bool; NODE_ROLES.len()],
    /// How many times this process's node has been restarted before it (0: the first start);
    /// set by the launcher ([`INCARNATION_ENV`]).
    pub incarnation: u32,
    /// This node, once restarted, flies its core's backup law (`[nodes.controller] backup_law`).
    pub backup_law: bool,
    /// Per role (by role id): the scheduler degrades it to its backup law when it is late
    /// (`on_late = "backup_law"`).
    pub degrade: [bool; NODE_ROLES.len()],
    /// The sensors and surfaces a fault may be injected into, by name (`aeroloop inject RUN
    /// sensor:NAME stuck`): the scheduler finds their indices here.
    pub parts: Parts,
}

/// The names of the plant's sensors (`[sensors] sensors`, in order; none without `[sensors]`)
/// and of the actuator's surfaces (`[actuator] surfaces`; none for an actuator without them).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Parts {
    /// The plant's sensors.
    pub sensors: Vec<String>,
    /// The actuator's surfaces.
    pub surfaces: Vec<String>,
}

/// The environment variable the launcher sets on a restarted node: how many times the node has
/// been restarted (1 for the first restart). The scheduler reads it of a process too
/// ([`incarnation_of`]), so that it stops the incarnation it declared failed and never its
/// successor.
pub const INCARNATION_ENV: &str = "AEROLOOP_INCARNATION";

/// The environment variable the launcher sets on a restarted step node when it kept a state its
/// predecessor published ([`aeroloop_schemas::CoreState`]): the file it wrote it to (postcard),
/// which the successor's core warm-starts from ([`read_warm_state`]).
pub const WARM_STATE_ENV: &str = "AEROLOOP_WARM_STATE";

/// The environment variable the launcher sets on a standby (`[nodes.<role>] standby`): the
/// process loads the scenario and builds its core, then parks ([`park_as_standby`]) until the
/// launcher wakes it to take over.
pub const STANDBY_ENV: &str = "AEROLOOP_STANDBY";

/// What a parked standby's `/proc/<pid>/comm` says: the lookups by role
/// ([`processes_for`], [`oldest_alive`]) skip it — it is not the node yet.
pub const STANDBY_NAME: &str = "al-standby";

/// What a standby that took over names itself: until then — while it loads and builds its core,
/// before it parks, and parked — the lookups by role skip it ([`is_standby_not_taken_over`]).
pub const TAKEN_OVER_NAME: &str = "al-node";

/// The signal that wakes a parked standby.
pub const TAKE_OVER: libc::c_int = libc::SIGUSR1;

/// A standby ([`STANDBY_ENV`]) parks here: with [`TAKE_OVER`] blocked it names itself
/// [`STANDBY_NAME`] — so the launcher, which wakes only a process that has, never sends the
/// signal while its default action would still kill it — and waits for it; then it takes its
/// name and signal mask back and returns, to join the run as a restarted node. Any other signal
/// acts as it would (a SIGTERM ends it: it has opened nothing). Without [`STANDBY_ENV`] it
/// returns at once. Returns whether it parked.
///
/// # Errors
/// The signal mask cannot be set or the signal cannot be waited for (the OS error).
pub fn park_as_standby() -> std::io::Result<bool> {
    if std::env::var_os(STANDBY_ENV).is_none() {
        return Ok(false);
    }
    // By hand with libc: sigwait on one signal is four calls, no crate wraps it more simply.
    // SAFETY: a sigset_t initialised by sigemptyset before use; the calls only read and write
    // the sets passed and this thread's mask.
    unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        let mut old: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        libc::sigaddset(&mut set, TAKE_OVER);
        if libc::pthread_sigmask(libc::SIG_BLOCK, &set, &mut old) != 0 {
            return Err(std::io::Error::last_os_error());
        }
        set_name(STANDBY_NAME);
        let mut got: libc::c_int = 0;
        let waited = libc::sigwait(&set, &mut got);
        set_name(TAKEN_OVER_NAME);
        libc::pthread_sigmask(libc::SIG_SETMASK, &old, std::ptr::null_mut());
        if waited != 0 {
            return Err(std::io::Error::from_raw_os_error(waited));
        }
    }
    Ok(true)
}

/// Sets this thread's name (`/proc/<pid>/comm` for the main thread).
fn set_name(name: &str) {
    let mut bytes = [0u8; 16];
    let n = name.len().min(15);
    bytes[..n].copy_from_slice(&name.as_bytes()[..n]);
    // SAFETY: PR_SET_NAME reads a NUL-terminated string of at most 16 bytes, which `bytes` is.
    unsafe {
        libc::prctl(libc::PR_SET_NAME, bytes.as_ptr() as libc::c_ulong, 0, 0, 0);
    }
}

/// Whether process `pid` is a parked standby ([`STANDBY_NAME`]): the launcher wakes only one.
#[must_use]
pub fn is_parked_standby(pid: u32) -> bool {
    comm_is(pid, STANDBY_NAME)
}

/// Whether process `pid` is a standby ([`STANDBY_ENV`]) that has not taken over
/// ([`TAKEN_OVER_NAME`]): parked, or still starting before it parks. Its name alone would not
/// say the second (it is the executable's until it parks), which once let a lookup by role take
/// a standby just spawned for the node it was to stand behind.
#[must_use]
pub fn is_standby_not_taken_over(pid: u32) -> bool {
    let standby = std::fs::read(format!("/proc/{pid}/environ")).is_ok_and(|env| {
        let marker = format!("{STANDBY_ENV}=");
        env.split(|b| *b == 0)
            .any(|v| v.starts_with(marker.as_bytes()))
    });
    standby && !comm_is(pid, TAKEN_OVER_NAME)
}

fn comm_is(pid: u32, name: &str) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/comm")).is_ok_and(|c| c.trim_end() == name)
}

/// The environment variable the launcher sets on every member: the file it writes the cause to
/// when it stops the group (the blamed role's name, or `-`, on the first line; the cause on the
/// second), which the logger, stopping, says as the log's last record
/// ([`aeroloop_schemas::event_code::GROUP_STOPPED`]).
pub const VERDICT_ENV: &str = "AEROLOOP_VERDICT";

/// The launcher's verdict ([`VERDICT_ENV`]): the blamed role (if any) and the cause; `None`
/// when it wrote none (the group was not stopped by it, or the file cannot be read).
#[must_use]
pub fn read_verdict() -> Option<(Option<NodeRole>, String)> {
    let text = std::fs::read_to_string(std::env::var_os(VERDICT_ENV)?).ok()?;
    let (role, cause) = text.split_once('\n')?;
    Some((NodeRole::from_name(role), cause.trim_end().to_string()))
}

/// Why a warm state cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum WarmStateError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The file holds no core state.
    #[error("{path} holds no core state: {reason}")]
    Decode {
        /// The file.
        path: String,
        /// What the decoder said.
        reason: String,
    },
}

/// The state the launcher kept for this restarted node ([`WARM_STATE_ENV`]); `Ok(None)` when it
/// kept none.
///
/// # Errors
/// [`WarmStateError`] when the file named cannot be read or decoded.
pub fn read_warm_state() -> Result<Option<aeroloop_schemas::CoreState>, WarmStateError> {
    let Some(path) = std::env::var_os(WARM_STATE_ENV) else {
        return Ok(None);
    };
    let shown = path.to_string_lossy().into_owned();
    let bytes = match std::fs::read(&path) {
        Ok(bytes) => bytes,
        // A standby is told where its state will be before there is one: none was kept.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(WarmStateError::Read {
                path: shown,
                source,
            })
        }
    };
    postcard::from_bytes(&bytes)
        .map(Some)
        .map_err(|e| WarmStateError::Decode {
            path: shown,
            reason: e.to_string(),
        })
}

/// The incarnation of process `pid` ([`INCARNATION_ENV`] in its environment; 0 without it), or
/// `None` when its environment cannot be read (it is gone).
#[must_use]
pub fn incarnation_of(pid: u32) -> Option<u32> {
    let env = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
    let key = format!("{INCARNATION_ENV}=");
    Some(
        env.split(|b| *b == 0)
            .find_map(|kv| kv.strip_prefix(key.as_bytes()))
            .and_then(|v| std::str::from_utf8(v).ok()?.parse().ok())
            .unwrap_or(0),
    )
}

/// When each node is released and due within a base frame, and what the real-time scheduler does
/// when it is late (`[scheduler]`, `[nodes.<role>] phase_us, budget_us, overrun`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameTiming {
    /// Sleep until this long before a deadline, then spin, ns.
    pub spin_ns: u64,
    /// What to do after waking a whole frame late.
    pub catch_up: CatchUp,
    /// Per role (by role id): released `phase_ns` after the tick is due.
    pub phase_ns: [u64; NODE_ROLES.len()],
    /// Per role: due `deadline_ns` after the tick is due (phase + budget).
    pub deadline_ns: [u64; NODE_ROLES.len()],
    /// Per role: what to do with a frame that starts after its deadline.
    pub overrun: [OverrunPolicy; NODE_ROLES.len()],
    /// Per role: warn after this many of its frames missed in a row.
    pub liveness_warn: [Option<u32>; NODE_ROLES.len()],
    /// Per role: warn after this many of its frames overrun in a row.
    pub overrun_warn: [Option<u32>; NODE_ROLES.len()],
    /// Per role: declare it failed after this many of its frames missed in a row.
    pub liveness_fatal: [Option<u32>; NODE_ROLES.len()],
}

impl FrameTiming {
    /// Every node released when its tick is due and due at the next tick (`base_period_ns`).
    #[must_use]
    pub fn whole_frame(base_period_ns: u64) -> Self {
        FrameTiming {
            spin_ns: 0,
            catch_up: CatchUp::default(),
            phase_ns: [0; NODE_ROLES.len()],
            deadline_ns: [base_period_ns; NODE_ROLES.len()],
            overrun: [OverrunPolicy::default(); NODE_ROLES.len()],
            liveness_warn: [None; NODE_ROLES.len()],
            overrun_warn: [None; NODE_ROLES.len()],
            liveness_fatal: [None; NODE_ROLES.len()],
        }
    }
}

/// A process's flight-computer profile (`[nodes.<role>] priority, mlockall, wait`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Profile {
    /// SCHED_FIFO priority of the process's main thread.
    pub priority: Option<u8>,
    /// Lock the process's memory.
    pub mlockall: bool,
    /// How the process waits for its turn.
    pub wait: WaitStrategy,
    /// Refuse to start when the profile cannot be granted (`[run] require_realtime`).
    pub required: bool,
}

impl NodeContext {
    /// The queue depths every process of this run opens its services with.
    #[must_use]
    pub fn queue_depth(&self) -> QueueDepth {
        queue_depth(&self.topology, self.log_window)
    }
}

/// The queue depths of a run of `topology` with the logger's window of `log_window` frames: room
/// for the logger's lag and for what a consumer is sent between two of its steps
/// ([`Topology::samples_between_steps`]). A network delay needs no room here: the samples still
/// travel at once, and the consumer's inbox keeps the frames a link releases late. Every process
/// and the launcher derive them from the same scenario, so they agree.
#[must_use]
pub fn queue_depth(topology: &Topology, log_window: u32) -> QueueDepth {
    QueueDepth::for_frames(log_window, topology.samples_between_steps())
}

/// The frames the logger's window of `log_window` ticks spans: idle ticks are not issued
/// ([`crate::time::Releases::issue`]), so `log_window` issued ticks may lie up to
/// [`Topology::longest_tick_gap`] frames apart; capped at [`MAX_LOG_WINDOW`] frames (or the
/// window, if wider) so the logger's memory stays bounded — the scheduler then holds a tick
/// back until it is within the frames. Every process derives it from the same scenario.
#[must_use]
pub fn log_window_frames(topology: &Topology, log_window: u32) -> u64 {
    let window = u64::from(log_window.max(1));
    (window * topology.longest_tick_gap()).clamp(window, window.max(u64::from(MAX_LOG_WINDOW)))
}

/// Why a node stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Its ports could not be made.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// Sending, receiving or ringing failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// No progress within the watchdog time.
    #[error("no progress for {waited:?} (waiting for {waiting_for})")]
    Watchdog {
        /// The node.
        node: NodeRole,
        /// How long it waited.
        waited: Duration,
        /// What it was waiting for.
        waiting_for: String,
    },
    /// SIGTERM or SIGINT arrived.
    #[error("stopped by SIGTERM/SIGINT")]
    Terminated(NodeRole),
    /// A fault injected by the scenario.
    #[error("injected fault {kind:?}")]
    InjectedFault {
        /// The node.
        node: NodeRole,
        /// The fault.
        kind: FaultKind,
    },
    /// A tick failed validation: the scheduler and this node disagree on the contract.
    #[error("invalid tick: {error}")]
    BadTick {
        /// The node.
        node: NodeRole,
        /// What was wrong.
        error: SampleError,
    },
    /// Pinning to the requested CPU failed.
    #[error("cannot pin to CPU {cpu} (this machine has {available})")]
    Pin {
        /// The node.
        node: NodeRole,
        /// The CPU asked for.
        cpu: usize,
        /// CPUs available.
        available: usize,
    },
    /// Signal handlers could not be installed.
    #[error("installing signal handlers")]
    Signals {
        /// The node.
        node: NodeRole,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Real time: a node missed `missed` of its frames in a row, its fatal liveness threshold;
    /// the scheduler stopped it (SIGKILL) and stops.
    #[error("{peer} missed {missed} of its frames in a row by frame {frame}: declared failed and stopped")]
    DeclaredFailed {
        /// The node declared failed.
        peer: NodeRole,
        /// Its frames missed.
        missed: u64,
        /// The frame at which it was declared failed.
        frame: u64,
    },
    /// Another node of the group reported failure on its heartbeat.
    #[error("{peer} reported failure{}", frame.map(|k| format!(" in frame {k}")).unwrap_or_default())]
    PeerFailed {
        /// The failed node.
        peer: NodeRole,
        /// The frame it failed in (None while joining).
        frame: Option<u64>,
    },
    /// The log could not be written (logger only).
    #[error("log")]
    Log(#[from] LogError),
    /// The real-time profile could not be granted and the scenario requires it.
    #[error("real-time profile not granted: {what}")]
    NotGranted {
        /// The node.
        node: NodeRole,
        /// What was not granted.
        what: String,
    },
    /// The run's link models could not be built (the scheduler; refused at load already).
    #[error("link models")]
    LinkModels(#[from] crate::time::network::LinkBuildError),
    /// Real time: a frame started after its deadline and the node's overrun policy is `fault`.
    #[error("overrun in frame {frame}: started {late_s:.6} s after its deadline")]
    Overrun {
        /// The node.
        node: NodeRole,
        /// The frame.
        frame: u64,
        /// How late, seconds.
        late_s: f64,
    },
}

/// The nodes other than the scheduler, in data-flow order.
pub fn members() -> impl Iterator<Item = NodeRole> {
    NODE_ROLES.into_iter().filter(|r| *r != NodeRole::Scheduler)
}

/// Common start of every process: signals, pinning, the transport.
pub fn start(ctx: &NodeContext, role: NodeRole) -> Result<Transport, NodeError> {
    signals::install().map_err(|source| NodeError::Signals { node: role, source })?;
    if let Some(cpu) = ctx.cpu {
        pin(role, cpu)?;
    }
    if ctx.mode == RunMode::Realtime {
        // The kernel lets a normal thread's timed sleep end up to 50 µs late (its timer slack)
        // to batch wake-ups; a frame deadline cannot use that slack.
        // SAFETY: prctl(PR_SET_TIMERSLACK) only sets this thread's slack; 1 ns is the minimum.
        unsafe {
            libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong);
        }
    }
    quiet_iceoryx2();
    let (from, to) = super::memory::steady_window(ctx.topology.last_frame());
    super::memory::set_window(from, to);
    Ok(TransportBuilder::new(ctx.run.clone(), role.name())
        .queue_depth(ctx.queue_depth())
        .create()?)
}

/// Applies the process's flight-computer profile (priority, memory lock). Called after the alarm
/// has started, so that the alarm thread never inherits the priority.
pub fn raise_profile(ctx: &NodeContext, role: NodeRole) -> Result<(), NodeError> {
    if let Err(denied) = super::profile::apply(role, &ctx.profile) {
        // The launcher has warned already; a scenario that requires the profile fails here.
        if ctx.profile.required {
            return Err(NodeError::NotGranted {
                node: role,
                what: denied.join("; "),
            });
        }
    }
    Ok(())
}

/// Starts the alarm that bounds every doorbell wait of `role` to [`POLL`].
pub fn alarm(ctx: &NodeContext, role: NodeRole) -> Result<Alarm, NodeError> {
    Ok(Alarm::start(&ctx.run, role, POLL)?)
}

/// Pins the calling thread to `cpu`.
pub fn pin(role: NodeRole, cpu: usize) -> Result<(), NodeError> {
    let cores = core_affinity::get_core_ids().unwrap_or_default();
    let available = cores.len();
    match cores.into_iter().find(|c| c.id == cpu) {
        Some(core) if core_affinity::set_for_current(core) => Ok(()),
        _ => Err(NodeError::Pin {
            node: role,
            cpu,
            available,
        }),
    }
}

/// A `corrupt` fault's damage to every data sample of a step's outputs, after the step (so the
/// core and its state are untouched: what is damaged is what crosses to the consumers and the
/// log).
struct Corrupter(Corruption);

/// Damages every data sample of `outputs` as `how` says (a `corrupt` fault, after the step).
pub fn corrupt(outputs: &mut Outputs, how: Corruption) {
    let Ok(()) = outputs.visit_mut(&mut Corrupter(how));
}

/// Damages `role`'s `outputs` of frame `k` (simulated time `t`, s) as each of its `corrupt`
/// faults in force says ([`FaultSection::corruption_at`]): the shell and the in-process runner
/// alike.
pub fn corrupt_as_due(
    faults: &[FaultSection],
    role: NodeRole,
    k: u64,
    t: f64,
    outputs: &mut Outputs,
) {
    for f in faults.iter().filter(|f| f.node == role) {
        if let Some(how) = f.corruption_at(k, t) {
            corrupt(outputs, how);
        }
    }
}

impl VisitMut<Latest> for Corrupter {
    type Error = std::convert::Infallible;
    fn visit<T: DataSample>(&mut self, slot: &mut Option<T>) -> Result<(), Self::Error> {
        let Some(s) = slot.as_mut() else {
            return Ok(());
        };
        match self.0 {
            Corruption::Nan => {
                if let Some(v) = s.channel_mut(0) {
                    *v = f64::NAN;
                }
            }
            Corruption::Infinity => {
                if let Some(v) = s.channel_mut(0) {
                    *v = f64::INFINITY;
                }
            }
            Corruption::OutOfRange => s.set_count_unchecked(u32::MAX),
            Corruption::StaleSeq => {
                let h = s.header_mut();
                h.seq = h.seq.saturating_sub(1);
            }
            Corruption::WrongSchema => s.header_mut().schema_id = u16::MAX,
            Corruption::WrongFrame => {
                let h = s.header_mut();
                h.frame = h.frame.saturating_add(1000);
            }
        }
        Ok(())
    }
}

/// Spins on the CPU for `us` µs: a slow fault's extra compute (busy, not asleep, as a core
/// that takes too long is).
pub fn busy_for_us(us: u64) {
    let until = super::clock::monotonic_ns() + us.saturating_mul(1000);
    while super::clock::monotonic_ns() < until {
        std::hint::spin_loop();
    }
}

/// Applies a scheduled fault of `role` due by frame `k`, at simulated time `t` (seconds): an
/// exit or abort here; a `slow` fault's extra compute is returned (µs, 0 for none) for the
/// caller to spend where the node computes ([`busy_for_us`]) — a step node only in the frames
/// it steps.
pub fn inject_faults(
    ctx: &NodeContext,
    role: NodeRole,
    k: u64,
    t: f64,
    at_start: bool,
) -> Result<u64, NodeError> {
    let mut slow_us = 0u64;
    for f in ctx.faults.iter().filter(|f| f.node == role) {
        match f.kind {
            FaultKind::FailAtStart if at_start => {
                return Err(NodeError::InjectedFault {
                    node: role,
                    kind: f.kind,
                });
            }
            FaultKind::Exit if !at_start && f.due(k, t) => {
                eprintln!("aeroloop {role}: injected fault: exiting at t = {t} s");
                std::process::exit(1);
            }
            FaultKind::Abort if !at_start && f.due(k, t) => {
                eprintln!("aeroloop {role}: injected fault: aborting at t = {t} s");
                std::process::abort();
            }
            FaultKind::Slow if !at_start && f.due(k, t) => {
                slow_us = slow_us.saturating_add(f.compute_us.unwrap_or(0));
            }
            _ => {}
        }
    }
    Ok(slow_us)
}

/// Whether a `[[fault]]` of `role` that ends the process (exit, abort) is due by frame `k`, at
/// simulated time `t`: the lockstep scheduler ends a batch of ticks before it, so the fault
/// finds every frame before it complete, as without batches.
#[must_use]
pub fn exit_due(ctx: &NodeContext, role: NodeRole, k: u64, t: f64) -> bool {
    ctx.faults.iter().any(|f| {
        f.node == role && matches!(f.kind, FaultKind::Exit | FaultKind::Abort) && f.due(k, t)
    })
}

/// Sends a heartbeat now (outside a step: starting, finished, failed).
pub fn send_heartbeat(p: &Publisher<Heartbeat>, mut hb: Heartbeat) -> Result<(), IoError> {
    hb.header.publish_ns = super::clock::monotonic_ns();
    p.send(&hb).map(|_| ())
}

/// Takes the newest pending tick, validated.
pub fn receive_tick(
    sub: &Subscriber<Tick>,
    role: NodeRole,
    pending: &mut Option<Tick>,
) -> Result<(), NodeError> {
    while let Some(t) = sub.receive()? {
        t.validate()
            .map_err(|error| NodeError::BadTick { node: role, error })?;
        *pending = Some(t);
    }
    Ok(())
}

/// Waits on the doorbell once and returns what rang; errors on a termination request or an
/// expired watchdog.
pub fn wait(
    doorbell: &Doorbell,
    role: NodeRole,
    since: Instant,
    watchdog: Duration,
    what: &dyn Fn() -> String,
) -> Result<Rings, NodeError> {
    let rings = doorbell.wait()?;
    after_wait(rings, role, since, watchdog, what)
}

/// What every wake-up checks before the node acts on `rings`: a termination request, then the
/// watchdog (`since` is when the node last made progress).
fn after_wait(
    rings: Rings,
    role: NodeRole,
    since: Instant,
    watchdog: Duration,
    what: &dyn Fn() -> String,
) -> Result<Rings, NodeError> {
    if signals::termination_requested() {
        return Err(NodeError::Terminated(role));
    }
    let waited = since.elapsed();
    if waited > watchdog {
        return Err(NodeError::Watchdog {
            node: role,
            waited,
            waiting_for: what(),
        });
    }
    Ok(rings)
}

/// Waits as `strategy` says: blocking on the doorbell, or spinning on it with a pause hint
/// (looking at signals and the watchdog every [`POLL`] of spinning).
pub fn wait_as(
    strategy: WaitStrategy,
    doorbell: &Doorbell,
    role: NodeRole,
    since: Instant,
    watchdog: Duration,
    what: &dyn Fn() -> String,
) -> Result<Rings, NodeError> {
    match strategy {
        WaitStrategy::Block => wait(doorbell, role, since, watchdog, what),
        WaitStrategy::Spin => {
            let spun = Instant::now();
            loop {
                let rings = doorbell.try_wait()?;
                if rings.any() || spun.elapsed() >= POLL {
                    return after_wait(rings, role, since, watchdog, what);
                }
                std::hint::spin_loop();
            }
        }
    }
}

/// How long a node waits without progress: the watchdog once ticking, and while joining at least
/// as long as the scheduler waits for the group to join.
pub fn patience(ctx: &NodeContext, ticking: bool) -> Duration {
    if ticking {
        ctx.watchdog
    } else {
        JOIN_TIMEOUT.max(ctx.watchdog)
    }
}

/// Wall clock now, ns since the Unix epoch: for the log's provenance only (every stamp of a
/// sample is on [`super::clock::monotonic_ns`]).
#[must_use]
pub fn wall_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

// ---- The run's processes, looked up in /proc -----------------------------------------------
// Here, not in the modules that use them (inject, sweep, the scheduler): no process module
// imports another.

/// Processes (not zombies) whose command line carries `--run-id <run>`. Read from `/proc` by
/// hand: a dozen lines, where a process-listing crate would bring a dependency for one loop.
#[must_use]
pub fn processes_of(run: &RunId) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| {
            let pid = e.file_name().to_string_lossy().parse::<u32>().ok()?;
            let cmd = std::fs::read(e.path().join("cmdline")).ok()?;
            let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
            let ours = args
                .windows(2)
                .any(|w| w[0] == b"--run-id" && w[1] == run.as_str().as_bytes());
            let stat = std::fs::read_to_string(e.path().join("stat")).ok()?;
            let zombie = stat
                .rsplit(')')
                .next()
                .is_some_and(|r| r.trim_start().starts_with('Z'));
            (ours && !zombie).then_some(pid)
        })
        .collect()
}

/// The process of `target` in `run`, if alive: the first live process carrying the run id whose
/// command line is `aeroloop node <role> ...` (or, for the launcher, `aeroloop run ...`).
#[must_use]
pub fn process_of(run: &RunId, target: Target) -> Option<u32> {
    processes_for(run, target).into_iter().next()
}

/// Every live process of `target` in `run` (a restarted node's successor may be starting while
/// the process it replaces is not reaped yet).
#[must_use]
pub fn processes_for(run: &RunId, target: Target) -> Vec<u32> {
    processes_of(run)
        .into_iter()
        .filter(|pid| is_process_of(*pid, target))
        .collect()
}

/// Whether process `pid`'s command line is that of `target`: `aeroloop node <role> ...`, or for
/// the launcher `aeroloop run ...`.
fn is_process_of(pid: u32, target: Target) -> bool {
    let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
        return false;
    };
    let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
    match target {
        // A standby is not the node until it has taken over.
        Target::Node(role) => {
            args.windows(2)
                .any(|w| w[0] == b"node" && w[1] == role.name().as_bytes())
                && !is_standby_not_taken_over(pid)
        }
        Target::Launcher => args.get(1).is_some_and(|a| *a == b"run"),
        // A link, a sensor or a surface is no process: its fault is the scheduler's.
        Target::Link(..) | Target::Sensor(_) | Target::Surface(_) => false,
    }
}

/// Per role (by role id): the oldest incarnation ([`incarnation_of`]) among `run`'s live
/// `aeroloop node <role>` processes, `None` when none is — one look at /proc for every role.
/// Whether the process of a given incarnation is gone is this, not whether the role has any
/// process: its successor (a standby woken at once) may already be running.
#[must_use]
pub fn oldest_alive(run: &RunId) -> [Option<u32>; aeroloop_schemas::NODE_ROLES.len()] {
    let mut oldest = [None; aeroloop_schemas::NODE_ROLES.len()];
    for pid in processes_of(run) {
        for role in aeroloop_schemas::NODE_ROLES {
            if is_process_of(pid, Target::Node(role)) {
                if let Some(n) = incarnation_of(pid) {
                    let slot: &mut Option<u32> = &mut oldest[role as usize];
                    *slot = Some(slot.map_or(n, |m| m.min(n)));
                }
            }
        }
    }
    oldest
}
