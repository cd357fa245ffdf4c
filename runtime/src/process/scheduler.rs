//! The scheduler process: owns time. It waits until every node has joined, then issues tick after
//! tick, each only when every node scheduled in the previous one has reported done for it (the
//! lockstep barrier) and the logger is at most `log_window` frames behind.
//!
//! Wake-ups are kept to what the data flow needs: the nodes of a frame step in a chain, in
//! data-flow order ([`Topology::chain`]) — the scheduler rings the first, each rings the next, the
//! last rings the scheduler — so one process is runnable at a time and each is woken once. The
//! logger is outside the chain: it collects frames in a window and is rung by the scheduler only
//! when the window is full, and at the end, then writes every complete frame in one go and rings
//! back once. Its done report for frame k means frame k has been handed to the OS (flushed).
use super::clock::monotonic_ns;
use super::clock::sleep_until;
use super::common::{
    alarm, busy_for_us, exit_due, incarnation_of, inject_faults, log_window_frames, members,
    raise_profile, start, wait, NodeContext, NodeError, JOIN_TIMEOUT,
};
use super::signals;
use crate::node::HeartbeatSource;
use crate::scenario::{CatchUp, Injection, RunMode, Target, MAX_OVERRUN_WARN_FRAMES};
use crate::time::{Releases, Topology, STEP_ROLES};
use crate::transport::{CommandServer, Doorbell, Publisher, Ring, Ringer, Subscriber};
use aeroloop_schemas::{
    event_code, health, severity, Event, Heartbeat, NodeRole, PartFault, Tick, Validate,
    MAX_PART_FAULTS, NODE_ROLES,
};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The logger's window as the scheduler keeps it: at most `ticks` ticks issued and not yet
/// written, spanning fewer than `frames` frames (the logger files by frame,
/// [`log_window_frames`]).
#[derive(Debug, Clone, Copy)]
pub struct LogWindow {
    /// `[scheduler] log_window`.
    pub ticks: u32,
    /// The frames the logger's window spans.
    pub frames: u64,
}

impl LogWindow {
    /// Whether tick `k` may be issued, `unwritten` being the frames issued that the logger has
    /// not written, oldest first. With none, any tick may (the logger, holding nothing, moves its
    /// window on to it: the frames between were idle).
    #[must_use]
    pub fn open(&self, k: u64, unwritten: impl Iterator<Item = u64>) -> bool {
        let mut unwritten = unwritten.peekable();
        let Some(&first) = unwritten.peek() else {
            return true;
        };
        unwritten.count() < self.ticks as usize && k < first.saturating_add(self.frames)
    }
}

/// The frames issued (`issued`, oldest first) that the reports do not say the logger wrote.
fn unwritten<'a>(issued: &'a VecDeque<u64>, reports: &Reports) -> impl Iterator<Item = u64> + 'a {
    let written = reports.next_unlogged();
    issued.iter().copied().filter(move |f| *f >= written)
}

/// Progress of the barrier: the last frame each member reported.
#[derive(Debug, Clone, Copy)]
struct Reports {
    done: [Option<u64>; NODE_ROLES.len()],
    state: [u16; NODE_ROLES.len()],
    joined: [bool; NODE_ROLES.len()],
    /// The newest incarnation heard from per role ([`Heartbeat::incarnation`]).
    incarnation: [u16; NODE_ROLES.len()],
    /// Per role, an incarnation heard from that a newer one has since replaced: it is gone,
    /// whether or not iceoryx2's notifier-dead event said so first.
    replaced: [Option<u16>; NODE_ROLES.len()],
    /// Per role, the overruns counted by each of its last [`OVERRUN_WINDOW`] frame reports
    /// ([`Heartbeat::overruns`], cumulative; a ring indexed by report number), and how many
    /// frame reports it has sent.
    overruns: [[u64; OVERRUN_WINDOW]; NODE_ROLES.len()],
    frame_reports: [u64; NODE_ROLES.len()],
}

/// How many of a node's frame reports the scheduler keeps the overrun count of: room for the
/// `2 · overrun_warn_frames` it looks back over.
const OVERRUN_WINDOW: usize = 2 * MAX_OVERRUN_WARN_FRAMES as usize + 1;

impl Reports {
    /// Nothing heard from anyone yet: every node starting, no frame done.
    fn new() -> Self {
        Reports {
            done: [None; NODE_ROLES.len()],
            state: [health::STARTING; NODE_ROLES.len()],
            joined: [false; NODE_ROLES.len()],
            incarnation: [0; NODE_ROLES.len()],
            replaced: [None; NODE_ROLES.len()],
            overruns: [[0; OVERRUN_WINDOW]; NODE_ROLES.len()],
            frame_reports: [0; NODE_ROLES.len()],
        }
    }

    /// Takes a heartbeat that arrived on `from`'s port: the sender is the port's, never the
    /// sample's own `source` field. A heartbeat that fails validation or names another sender is
    /// not taken (and said so): a node that sends only such is seen to make no progress.
    fn take(&mut self, from: NodeRole, hb: &Heartbeat) -> bool {
        if hb.validate().is_err() || hb.header.source != from as u16 {
            return false;
        }
        let i = from as usize;
        if hb.incarnation < self.incarnation[i] {
            // From the process a restart replaced, still in the queue: it says nothing of the
            // node now.
            return true;
        }
        if hb.incarnation > self.incarnation[i] {
            // A restarted node rejoins: its frames count from its first report, as at the start.
            if self.joined[i] {
                self.replaced[i] = Some(self.incarnation[i]);
            }
            self.incarnation[i] = hb.incarnation;
            self.done[i] = None;
            self.frame_reports[i] = 0;
        }
        self.joined[i] = true;
        self.state[i] = hb.state;
        if hb.frame_done != u64::MAX {
            self.done[i] = Some(hb.frame_done);
            let n = self.frame_reports[i];
            self.overruns[i][(n % OVERRUN_WINDOW as u64) as usize] = hb.overruns;
            self.frame_reports[i] = n + 1;
        }
        true
    }

    /// How many frames `role` overran over its last `n` frame reports (`n` < [`OVERRUN_WINDOW`];
    /// a step's own overrun is counted by the report after it, so a node whose every step takes
    /// longer than its period shows as an overrun in every other report, or every one).
    fn overran_within(&self, role: NodeRole, n: u64) -> u64 {
        let (i, seen) = (role as usize, self.frame_reports[role as usize]);
        let count = |j: u64| self.overruns[i][(j % OVERRUN_WINDOW as u64) as usize];
        match seen {
            0 => 0,
            _ if seen > n => count(seen - 1).saturating_sub(count(seen - 1 - n)),
            // Fewer reports than the window since it (re)joined: its count from its first.
            _ => count(seen - 1).saturating_sub(count(0)),
        }
    }

    /// The step-core nodes scheduled in frame `k` that have not reported it done.
    fn missing(&self, topo: &Topology, k: u64) -> Roles {
        topo.chain(k)
            .filter(|r| self.done[*r as usize].is_none_or(|d| d < k))
            .collect()
    }

    /// The first frame the logger has not reported written.
    fn next_unlogged(&self) -> u64 {
        self.done[NodeRole::Logger as usize].map_or(0, |d| d + 1)
    }

    /// A node that reported failure and is not restarted by the launcher (`restarts`, per role).
    fn failed(&self, restarts: &[bool; NODE_ROLES.len()]) -> Option<NodeRole> {
        members().find(|r| self.state[*r as usize] == health::FAILED && !restarts[*r as usize])
    }
}

/// A set of nodes (a bit per [`NodeRole`]): what the barrier still waits for, asked after every
/// wake-up — a set that never allocates, so the scheduler's steady state allocates nothing of its
/// own.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
struct Roles(u32);

impl Roles {
    const NONE: Roles = Roles(0);

    fn only(role: NodeRole) -> Roles {
        Roles(role.bit())
    }

    fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// Why the barrier failed: the names, in role order.
    fn names(self) -> String {
        NODE_ROLES
            .iter()
            .filter(|r| self.0 & r.bit() != 0)
            .map(|r| r.name())
            .collect::<Vec<_>>()
            .join(", ")
    }
}

impl FromIterator<NodeRole> for Roles {
    fn from_iter<I: IntoIterator<Item = NodeRole>>(roles: I) -> Self {
        Roles(roles.into_iter().fold(0, |m, r| m | r.bit()))
    }
}

/// How long after the group has joined the first real-time tick is due: time for every node to
/// be back in its wait.
const REALTIME_START_LEAD: Duration = Duration::from_millis(20);

/// The scheduler's ports and what it knows of the group.
struct Scheduler<'a> {
    ctx: &'a NodeContext,
    doorbell: Doorbell,
    ticks: Publisher<Tick>,
    heartbeats: Vec<Subscriber<Heartbeat>>,
    ringers: Vec<Ringer>,
    reports: Reports,
    /// The link models, stepped tick by tick: what each tick releases.
    releases: Releases,
    /// The frames issued that the logger had not reported written at the last release, oldest
    /// first: with idle ticks left out, the frames issued are not every frame.
    unlogged: VecDeque<u64>,
    /// The logger's window.
    window: LogWindow,
    /// The scheduler's own events (liveness), to the logger.
    events: Publisher<Event>,
    /// Stamps the scheduler's events.
    stamps: HeartbeatSource,
    /// Real time: per role, whether it was warned of as late (and not back since).
    late: [bool; NODE_ROLES.len()],
    /// The run's command channel (`aeroloop inject`); `None` when it could not be opened (the
    /// run goes on without it, said at start).
    commands: Option<CommandServer>,
    /// Orders injected from outside for the nodes' shells (a corruption, a slowing), at most
    /// [`MAX_INJECTED_ORDERS`]; every tick released in their frames carries them.
    orders: Vec<Order>,
    /// Bit per role: degraded to its backup law (`on_late = "backup_law"`), said in every tick
    /// from then on.
    degraded: u32,
    /// Per role: the incarnation whose death was said (`node_gone`), so that it is said once.
    gone: [Option<u16>; NODE_ROLES.len()],
}

/// An order injected from outside (`aeroloop inject`) for a node's shell, carried by the ticks
/// of frames `from..until`.
#[derive(Debug, Clone, Copy)]
struct Order {
    role: NodeRole,
    what: Ordered,
    from: u64,
    until: u64,
}

/// What an [`Order`] tells the shell.
#[derive(Debug, Clone, Copy)]
enum Ordered {
    /// Damage what it publishes ([`Tick::corruption`]'s code).
    Corrupt(u8),
    /// Spin this many µs before each step ([`Tick::slow_us`]).
    Slow(u32),
    /// One of its sensors or surfaces failed ([`Tick::part_faults`]).
    Part(PartFault),
}

/// The most orders injected from outside in force at once: the sensor and surface faults a
/// tick can carry, and as many corruptions and slowings (of those, the oldest gives way).
const MAX_INJECTED_ORDERS: usize = 2 * MAX_PART_FAULTS;

impl Scheduler<'_> {
    fn ring(&self, role: NodeRole, kind: Ring) -> Result<(), NodeError> {
        match self.ringers.iter().find(|r| r.target() == role) {
            Some(r) => Ok(r.ring_as(kind)?),
            None => Ok(()),
        }
    }

    fn drain(&mut self) -> Result<(), NodeError> {
        for (sub, from) in self.heartbeats.iter().zip(members()) {
            while let Some(hb) = sub.receive()? {
                if !self.reports.take(from, &hb) {
                    eprintln!(
                        "aeroloop scheduler: a heartbeat on {from}'s port was refused (invalid, or naming source {}): not taken",
                        hb.header.source
                    );
                }
            }
        }
        Ok(())
    }

    /// Fails fast when a node has reported failure.
    fn check_failed(&self, frame: Option<u64>) -> Result<(), NodeError> {
        match self.reports.failed(&self.ctx.restarts) {
            Some(peer) => Err(NodeError::PeerFailed { peer, frame }),
            None => Ok(()),
        }
    }

    /// Waits until `missing` names no node, failing fast when a node reports failure.
    fn settle(
        &mut self,
        frame: Option<u64>,
        timeout: Duration,
        missing: &dyn Fn(&Reports) -> Roles,
    ) -> Result<(), NodeError> {
        let since = Instant::now();
        loop {
            self.drain()?;
            self.check_failed(frame)?;
            let waiting = missing(&self.reports);
            if waiting.is_empty() {
                return Ok(());
            }
            let what = || match frame {
                Some(k) => format!("frame {k} done from {}", waiting.names()),
                None => format!("nodes to join: {}", waiting.names()),
            };
            let rings = wait(&self.doorbell, NodeRole::Scheduler, since, timeout, &what)?;
            if rings.peers_gone > 0 {
                self.say_who_is_gone(frame.unwrap_or(0))?;
            }
        }
    }

    /// Real time: whether iceoryx2 said a ringer of the scheduler's doorbell died (its
    /// notifier-dead event); then who, said before frame `k`. (The rings taken with it need no
    /// answer here: the heartbeats they stand for are drained every frame.)
    fn look_for_deaths(&mut self, k: u64) -> Result<(), NodeError> {
        if self.doorbell.try_wait()?.peers_gone > 0 {
            self.say_who_is_gone(k)?;
        }
        self.say_who_was_replaced(k)
    }

    /// Says `node_gone` of an incarnation a successor has replaced if it was not said already —
    /// iceoryx2's event came too late (after the successor's first heartbeat had been taken) or
    /// never: a death is never left unsaid. The text says how it was learnt.
    fn say_who_was_replaced(&mut self, k: u64) -> Result<(), NodeError> {
        for role in members() {
            let i = role as usize;
            let Some(old) = self.reports.replaced[i].take() else {
                continue;
            };
            if self.gone[i].is_some_and(|g| g >= old) {
                continue;
            }
            self.gone[i] = Some(old);
            eprintln!(
                "aeroloop scheduler: the {role} is gone (incarnation {old}: its successor joined before iceoryx2 said so), at frame {k}"
            );
            let text = format!("{} (replaced)", role.name());
            let e = Event::new(
                severity::ERROR,
                event_code::NODE_GONE,
                f64::from(old),
                &text,
            );
            let t = self.ctx.topology.time_ns(k);
            self.send_event(e, k, t)?;
        }
        Ok(())
    }

    /// Says `node_gone` of every member whose newest incarnation heard from has no live process
    /// (only a successor, or nothing), once per incarnation.
    fn say_who_is_gone(&mut self, k: u64) -> Result<(), NodeError> {
        let oldest = super::common::oldest_alive(&self.ctx.run);
        for role in members() {
            let i = role as usize;
            let incarnation = self.reports.incarnation[i];
            let alive = oldest[i].is_some_and(|n| n <= u32::from(incarnation));
            if self.gone[i] == Some(incarnation) || !self.reports.joined[i] || alive {
                continue;
            }
            self.gone[i] = Some(incarnation);
            eprintln!(
                "aeroloop scheduler: the {role} is gone (incarnation {incarnation}), at frame {k}"
            );
            let e = Event::new(
                severity::ERROR,
                event_code::NODE_GONE,
                f64::from(incarnation),
                role.name(),
            );
            let t = self.ctx.topology.time_ns(k);
            self.send_event(e, k, t)?;
        }
        Ok(())
    }

    /// Publishes `tick`, due at `due_ns`, with `skipped` ticks never released before it (both 0
    /// in lockstep), and keeps it among the frames the logger has yet to write.
    fn release(&mut self, mut tick: Tick, due_ns: u64, skipped: u64) -> Result<(), NodeError> {
        let k = tick.header.frame;
        // The scheduler's own `[[fault]]`s, due by the simulated time of the tick it is about to
        // issue: an exit or abort before tick k leaves frames 0..k complete.
        let t = self.ctx.topology.time_ns(k) as f64 * 1e-9;
        busy_for_us(inject_faults(self.ctx, NodeRole::Scheduler, k, t, false)?);
        tick.due_ns = due_ns;
        tick.skipped = skipped;
        let mut parts = 0;
        for o in self.orders.iter().filter(|o| o.from <= k && k < o.until) {
            match o.what {
                Ordered::Corrupt(code) => tick.set_corruption(o.role, code),
                Ordered::Slow(us) => tick.slow_us[o.role as usize] = us,
                // At most MAX_PART_FAULTS are ordered at once (`carry_out`).
                Ordered::Part(f) => {
                    if let Some(slot) = tick.part_faults.get_mut(parts) {
                        *slot = f;
                        parts += 1;
                    }
                }
            }
        }
        tick.backup_law = self.degraded;
        for role in STEP_ROLES {
            tick.slowed_from[role as usize] = self.ctx.topology.slowed_from(role).unwrap_or(0);
        }
        tick.header.publish_ns = monotonic_ns();
        self.ticks.send(&tick)?;
        let written = self.reports.next_unlogged();
        while self.unlogged.front().is_some_and(|f| *f < written) {
            self.unlogged.pop_front();
        }
        // The lockstep window keeps at most `log_window` frames here; in real time, which never
        // waits for the logger, the frames past the capacity are not kept (nothing reads them).
        if self.unlogged.len() < self.unlogged.capacity() {
            self.unlogged.push_back(k);
        }
        super::memory::observe_frame(k);
        Ok(())
    }

    /// Waits, after the last frame, for the logger to have written it, then lets the step-core
    /// nodes go: they stay until then, so that no process tears down while others still read its
    /// samples or need the CPU for the last frame.
    fn finish(&mut self) -> Result<(), NodeError> {
        let last = self.ctx.topology.last_frame();
        self.ring(NodeRole::Logger, Ring::Turn)?;
        self.settle(Some(last), self.ctx.watchdog, &|r| {
            if r.next_unlogged() > last {
                Roles::NONE
            } else {
                Roles::only(NodeRole::Logger)
            }
        })?;
        for role in STEP_ROLES {
            self.ring(role, Ring::Turn)?;
        }
        Ok(())
    }

    /// Lockstep: tick k goes out when frame k − 1 is done and the logger's window has room; an
    /// idle tick ([`Releases::issue`]) does not go out. With `tick_batch` B > 1 up to B ticks go
    /// out at once (as many as the window has room for): the nodes step them in order, the last
    /// of each frame ringing the first of the next, and the last of the batch rings the
    /// scheduler — one wake-up of the scheduler per batch instead of per tick.
    fn lockstep(&mut self) -> Result<(), NodeError> {
        let topo = &self.ctx.topology;
        let batch = self.ctx.tick_batch.max(1) as usize;
        let last = topo.last_frame();
        let mut k = 0u64;
        // The tick issued next: made, not yet released (it may wait for the next batch).
        let mut next: Option<Tick> = None;
        let mut frames: Vec<u64> = Vec::with_capacity(batch);
        loop {
            frames.clear();
            while frames.len() < batch {
                while next.is_none() && k <= last {
                    next = self.releases.issue(topo, k);
                    k += 1;
                }
                let Some(tick) = next else { break };
                let f = tick.header.frame;
                let t = topo.time_ns(f) as f64 * 1e-9;
                if !frames.is_empty() && exit_due(self.ctx, NodeRole::Scheduler, f, t) {
                    // The scheduler's own exit fault is due: the frames before it go first.
                    break;
                }
                if !self
                    .window
                    .open(f, unwritten(&self.unlogged, &self.reports))
                {
                    if !frames.is_empty() {
                        // The batch so far goes first; this tick opens the next one.
                        break;
                    }
                    self.make_room(f)?;
                }
                let mut tick = tick;
                if frames.is_empty() {
                    // Once a batch: an operator's request is rare, a batch's ticks many (the
                    // batch's later ticks are made after it, with any cut it started).
                    self.serve_commands(&mut tick)?;
                }
                self.release(tick, 0, 0)?;
                frames.push(f);
                next = None;
            }
            if frames.is_empty() {
                break;
            }
            // Every tick of the batch is out before the first node is rung: whoever ends a
            // frame knows the next from its queue. (A tick only the network needed has no node.)
            if let Some(node) = frames.iter().find_map(|f| topo.chain(*f).next()) {
                self.ring(node, Ring::Turn)?;
            }
            // Frame by frame: a stall is blamed on the first frame left undone.
            for &f in &frames {
                self.settle(Some(f), self.ctx.watchdog, &|r| r.missing(topo, f))?;
            }
        }
        self.finish()
    }

    /// The logger's window is full: it writes what it holds and rings back, until tick `k` fits.
    fn make_room(&mut self, k: u64) -> Result<(), NodeError> {
        self.ring(NodeRole::Logger, Ring::Turn)?;
        let (unlogged, window) = (std::mem::take(&mut self.unlogged), self.window);
        let settled = self.settle(
            Some(k.saturating_sub(u64::from(window.ticks))),
            self.ctx.watchdog,
            &|r| {
                if window.open(k, unwritten(&unlogged, r)) {
                    Roles::NONE
                } else {
                    Roles::only(NodeRole::Logger)
                }
            },
        );
        self.unlogged = unlogged;
        settled
    }

    /// Real time, after releasing tick `k`: each step-core node's frames missed in a row — its
    /// frames before `k` since the last it reported done — against its liveness thresholds: an
    /// event when it passes the warning and when it is back, and past the fatal one the node is
    /// declared failed: stopped with SIGKILL (isolated: a hung process answers nothing else, and
    /// the launcher then names it) and the scheduler stops. The blame is the node's own
    /// progress, never a peer's watchdog.
    fn watch_liveness(&mut self, k: u64) -> Result<(), NodeError> {
        let topo = &self.ctx.topology;
        let timing = &self.ctx.frames;
        for role in STEP_ROLES {
            let i = role as usize;
            let (warn, fatal) = (timing.liveness_warn[i], timing.liveness_fatal[i]);
            let overrun_warn = timing.overrun_warn[i];
            if warn.is_none() && fatal.is_none() && overrun_warn.is_none() {
                continue;
            }
            // Before its first report the node is joining: frames count from its first one.
            let Some(done) = self.reports.done[i] else {
                continue;
            };
            let missed = topo.scheduled_between(role, done, k);
            let t = topo.time_ns(k);
            if fatal.is_some_and(|f| missed >= u64::from(f)) {
                let e = Event::new(
                    severity::ERROR,
                    event_code::NODE_DECLARED_FAILED,
                    missed as f64,
                    role.name(),
                );
                self.send_event(e, k, t)?;
                let target = Target::Node(role);
                // The incarnation that went silent, never a successor already starting.
                let silent = u32::from(self.reports.incarnation[i]);
                for pid in super::common::processes_for(&self.ctx.run, target) {
                    if incarnation_of(pid).is_some_and(|n| n <= silent) {
                        // SAFETY: kill(2) of this run's own node process, found by run id and
                        // role.
                        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
                    }
                }
                if self.ctx.restarts[i] {
                    // The launcher restarts it (or stops the group when its budget is spent);
                    // its successor's frames count from its first report.
                    self.reports.done[i] = None;
                    continue;
                }
                return Err(NodeError::DeclaredFailed {
                    peer: role,
                    missed,
                    frame: k,
                });
            }
            // Late: it misses its frames (stalled), or overruns them one after another (its
            // steps take longer than its period).
            let look_back = overrun_warn.map_or(0, |w| 2 * u64::from(w));
            let overran = self.reports.overran_within(role, look_back);
            let missing = warn.is_some_and(|w| missed >= u64::from(w));
            let is_late = missing || overrun_warn.is_some_and(|w| overran >= u64::from(w));
            let behind = if missing { missed } else { overran };
            if is_late && !self.late[i] {
                let why = if missing {
                    role.name().to_string()
                } else {
                    format!("{role}: overran {overran} of its last {look_back} frames")
                };
                let e = Event::new(
                    severity::WARNING,
                    event_code::NODE_LATE,
                    behind as f64,
                    &why,
                );
                self.send_event(e, k, t)?;
                if self.ctx.degrade[i] && self.degraded & role.bit() == 0 {
                    // Degrade before isolating: its backup law from the next tick on (latched);
                    // declared failed still if it stays late to the fatal threshold.
                    self.degraded |= role.bit();
                    let e = Event::new(
                        severity::WARNING,
                        event_code::NODE_DEGRADED,
                        behind as f64,
                        &format!("{role}: backup law"),
                    );
                    self.send_event(e, k, t)?;
                }
                if let Some(d) = topo
                    .slower_divider(role)
                    .filter(|_| topo.slowed_from(role).is_none())
                {
                    // Degrade before isolating: its slower rate group from its next frame on
                    // (latched), carried by every tick from then; declared failed still if it
                    // stays late to the fatal threshold.
                    let from = topo.last_run(role, k) + u64::from(topo.divider_at(role, k));
                    if topo.slow_down(role, from) {
                        let e = Event::new(
                            severity::WARNING,
                            event_code::NODE_DEGRADED,
                            behind as f64,
                            &format!("{role}: slower group, every {d} frames from {from}"),
                        );
                        self.send_event(e, k, t)?;
                    }
                }
            } else if self.late[i] && missed == 0 && overran == 0 {
                let e = Event::new(severity::INFO, event_code::NODE_BACK, 0.0, role.name());
                self.send_event(e, k, t)?;
            }
            if is_late {
                self.late[i] = true;
            } else if missed == 0 && overran == 0 {
                self.late[i] = false;
            }
        }
        Ok(())
    }

    /// Answers the operator's requests that came in (`aeroloop inject`), about to release `tick`:
    /// each is recorded as a `fault_injected` event of this frame — a signal the operator is
    /// about to send, or a link cut or a corruption, which starts with this tick — and answered
    /// with the frame, or refused with why.
    fn serve_commands(&mut self, tick: &mut Tick) -> Result<(), NodeError> {
        let Some(server) = self.commands.take() else {
            return Ok(());
        };
        let k = tick.header.frame;
        let mut recorded: Vec<Event> = Vec::new();
        let served = server.serve(|request| {
            let mut answer = *request;
            answer.header.frame = k;
            let done = Injection::from_request(request.text(), request.value)
                .and_then(|(fault, target)| self.carry_out(fault, target, k));
            answer.value = if done.is_ok() { 1.0 } else { 0.0 };
            match done {
                Ok(()) => recorded.push(Event::new(
                    severity::WARNING,
                    event_code::FAULT_INJECTED,
                    request.value,
                    request.text(),
                )),
                Err(why) => answer.text = Event::new(0, 0, 0.0, &why).text,
            }
            answer
        });
        self.commands = Some(server);
        served?;
        self.releases.apply_cuts(tick);
        let t = self.ctx.topology.time_ns(k);
        for e in recorded {
            self.send_event(e, k, t)?;
        }
        Ok(())
    }

    /// What the scheduler itself does for an injected fault from frame `k` on: a link cut (its
    /// ticks release nothing on the link) or a corruption (its ticks tell the node's shell);
    /// a signal is the operator's to send. `Err`: why it cannot be done.
    fn carry_out(&mut self, fault: Injection, target: Target, k: u64) -> Result<(), String> {
        let topo = &self.ctx.topology;
        // The frames a duration lasts, at least one; none given: to the end of the run.
        let frames = |d: Option<Duration>| {
            d.map_or(u64::MAX, |d| {
                let dt = topo.base_dt_ns() as f64 * 1e-9;
                (d.as_secs_f64() / dt).ceil().max(1.0) as u64
            })
        };
        match (fault, target) {
            (Injection::Cut(d), Target::Link(topic, consumer)) => {
                let i = topo
                    .links()
                    .iter()
                    .position(|l| l.topic == topic && l.consumer == consumer)
                    .ok_or_else(|| format!("no link {target}"))?;
                self.releases.cut(i, k, k.saturating_add(frames(Some(d))));
            }
            (Injection::Part(p, d), Target::Sensor(name) | Target::Surface(name)) => {
                // (The command line refuses the mismatch too; a request is checked again here.)
                if p.is_sensor() != matches!(target, Target::Sensor(_)) {
                    return Err(format!("`{fault}` is not a fault of {target}"));
                }
                let (role, names, what) = if p.is_sensor() {
                    (NodeRole::Plant, &self.ctx.parts.sensors, "sensor")
                } else {
                    (NodeRole::Actuator, &self.ctx.parts.surfaces, "surface")
                };
                let index =
                    names
                        .iter()
                        .position(|n| n == name.as_str())
                        .ok_or_else(|| match names.is_empty() {
                            true if p.is_sensor() => {
                                "the plant has no [sensors] to fail".to_string()
                            }
                            true => "the actuator has no surfaces to fail".to_string(),
                            false => {
                                format!("no {what} `{}` ({})", name.as_str(), names.join(", "))
                            }
                        })?;
                let order = PartFault {
                    kind: p.kind,
                    index: index as u16,
                    _pad: 0,
                    value: p.value,
                };
                // A part's new fault replaces the one it is under.
                let same_part = |o: &Order| {
                    matches!(o.what, Ordered::Part(f) if f.index == order.index
                        && aeroloop_schemas::part_fault::is_sensor(f.kind) == p.is_sensor())
                };
                self.orders.retain(|o| o.until > k && !same_part(o));
                let in_force = self
                    .orders
                    .iter()
                    .filter(|o| matches!(o.what, Ordered::Part(_)))
                    .count();
                if in_force == MAX_PART_FAULTS {
                    return Err(format!(
                        "{MAX_PART_FAULTS} sensor and surface faults are in force already"
                    ));
                }
                if self.orders.len() == MAX_INJECTED_ORDERS {
                    self.drop_oldest_order();
                }
                self.orders.push(Order {
                    role,
                    what: Ordered::Part(order),
                    from: k,
                    until: k.saturating_add(frames(d)),
                });
            }
            (Injection::Corrupt(_, d) | Injection::Slow(_, d), Target::Node(role)) => {
                if !STEP_ROLES.contains(&role) {
                    return Err(format!("the {role} has no step core to order"));
                }
                let what = match fault {
                    Injection::Slow(us, _) => Ordered::Slow(us),
                    Injection::Corrupt(how, _) => Ordered::Corrupt(how.code()),
                    _ => return Ok(()),
                };
                self.orders.retain(|o| o.until > k);
                if self.orders.len() == MAX_INJECTED_ORDERS {
                    self.drop_oldest_order();
                }
                self.orders.push(Order {
                    role,
                    what,
                    from: k,
                    until: k.saturating_add(frames(d)),
                });
            }
            _ => {}
        }
        Ok(())
    }

    /// Makes room for an order: the oldest corruption or slowing gives way (a sensor's or
    /// surface's fault is refused rather than dropped, so there is always one of those when the
    /// orders are full).
    fn drop_oldest_order(&mut self) {
        if let Some(i) = self
            .orders
            .iter()
            .position(|o| !matches!(o.what, Ordered::Part(_)))
        {
            self.orders.remove(i);
        }
    }

    fn send_event(&mut self, e: Event, k: u64, time_ns: i64) -> Result<(), NodeError> {
        let mut e = self.stamps.event(NodeRole::Scheduler, e, k, time_ns);
        e.header.publish_ns = monotonic_ns();
        self.events.send(&e)?;
        Ok(())
    }

    /// Real time: tick k goes out at `t0 + k·dt` on CLOCK_MONOTONIC whoever is late. Each node
    /// scheduled in the frame that no producer of the frame feeds is rung at its phase (the others
    /// are woken by their inputs' data), and every one is rung again at its deadline if it has
    /// not reported the frame done by then (it then steps with what has arrived). The logger is rung
    /// a few times per window and never waited for until the end.
    fn realtime(&mut self) -> Result<(), NodeError> {
        let topo = &self.ctx.topology;
        let timing = &self.ctx.frames;
        let dt = topo.base_dt_ns();
        let last = topo.last_frame();
        let log_every = u64::from((self.ctx.log_window / 4).max(1));
        let t0 = monotonic_ns() + REALTIME_START_LEAD.as_nanos() as u64;
        let mut k = 0u64;
        let mut skipped = 0u64;
        // (offset in the frame, what to do, whom), sorted by offset; reused frame after frame.
        let mut plan: Vec<(u64, Ring, NodeRole)> = Vec::with_capacity(2 * NODE_ROLES.len());
        while k <= last {
            let Some(mut tick) = self.releases.issue(topo, k) else {
                k += 1;
                continue;
            };
            let mut due = t0 + k * dt;
            sleep_until(due, timing.spin_ns);
            if signals::termination_requested() {
                return Err(NodeError::Terminated(NodeRole::Scheduler));
            }
            let now = monotonic_ns();
            if timing.catch_up == CatchUp::SkipToLatest && now >= due + dt {
                // A whole frame late: release only the latest due tick (never past the end); an
                // idle one is not released, and the next goes out when due.
                let latest = ((now - t0) / dt).min(last);
                if latest > k {
                    skipped += latest - k;
                    k = latest;
                    due = t0 + k * dt;
                    match self.releases.issue(topo, k) {
                        Some(t) => tick = t,
                        None => {
                            k += 1;
                            continue;
                        }
                    }
                }
            }
            self.drain()?;
            self.check_failed(Some(k))?;
            self.serve_commands(&mut tick)?;
            self.release(tick, due, skipped)?;
            self.watch_liveness(k)?;
            plan.clear();
            for role in topo.chain(k) {
                let i = role as usize;
                // A node fed by a producer of this frame is woken by its data; the scheduler
                // releases the others, and any node with a phase of its own, at their phase.
                if timing.phase_ns[i] > 0 || !topo.fed_in_frame(role, k) {
                    plan.push((timing.phase_ns[i], Ring::Turn, role));
                }
                plan.push((timing.deadline_ns[i], Ring::Deadline, role));
            }
            plan.sort_by_key(|(off, kind, _)| (*off, *kind == Ring::Deadline));
            for &(off, kind, role) in &plan {
                if off > 0 {
                    sleep_until(due + off, timing.spin_ns);
                }
                if kind == Ring::Deadline {
                    self.drain()?;
                    if self.reports.done[role as usize].is_some_and(|d| d >= k) {
                        continue;
                    }
                }
                self.ring(role, kind)?;
            }
            if k.is_multiple_of(log_every) {
                self.ring(NodeRole::Logger, Ring::Turn)?;
            }
            // After the frame's rings: a death's look at /proc delays no deadline of this frame.
            self.look_for_deaths(k)?;
            k += 1;
        }
        // The end frame: every node steps it (at its deadline at the latest) before the run ends.
        self.settle(Some(last), self.ctx.watchdog, &|r| r.missing(topo, last))?;
        self.finish()
    }
}

/// Runs the scheduler until the end tick has completed (and been written).
pub fn run_scheduler(ctx: &NodeContext) -> Result<(), NodeError> {
    let role = NodeRole::Scheduler;
    let transport = start(ctx, role)?;
    inject_faults(ctx, role, 0, 0.0, true)?;
    let mut s = Scheduler {
        ctx,
        doorbell: transport.doorbell(role)?,
        ticks: transport.publisher(role)?,
        heartbeats: members()
            .map(|r| transport.subscriber(r))
            .collect::<Result<_, _>>()?,
        ringers: members()
            .map(|r| transport.ringer(r))
            .collect::<Result<_, _>>()?,
        reports: Reports::new(),
        releases: Releases::new(&ctx.topology)?,
        unlogged: VecDeque::with_capacity(ctx.log_window as usize + 1),
        window: LogWindow {
            ticks: ctx.log_window,
            frames: log_window_frames(&ctx.topology, ctx.log_window),
        },
        events: transport.publisher(role)?,
        stamps: HeartbeatSource::default(),
        late: [false; NODE_ROLES.len()],
        orders: Vec::with_capacity(MAX_INJECTED_ORDERS),
        gone: [None; NODE_ROLES.len()],
        degraded: 0,
        commands: match transport.command_server() {
            Ok(s) => Some(s),
            Err(e) => {
                eprintln!("aeroloop scheduler: warning: {e}: aeroloop inject cannot record or cut links in this run");
                None
            }
        },
    };
    let _alarm = alarm(ctx, role)?;
    raise_profile(ctx, role)?;
    s.settle(None, JOIN_TIMEOUT.max(ctx.watchdog), &|r| {
        members().filter(|m| !r.joined[*m as usize]).collect()
    })?;
    s.ticks.update_connections()?;
    s.events.update_connections()?;
    match ctx.mode {
        RunMode::Lockstep => s.lockstep(),
        RunMode::Realtime => s.realtime(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_heartbeats_sender_is_its_port_and_a_bad_one_is_not_taken() {
        use aeroloop_schemas::{Sample, Topic};
        let mut r = Reports::new();
        let mut hb = Heartbeat::blank(NodeRole::Plant);
        hb.header.schema_id = Topic::Heartbeat as u16;
        hb.header.schema_version = Heartbeat::VERSION;
        hb.header.flags = aeroloop_schemas::flags::VALID;
        hb.state = health::RUNNING;
        hb.frame_done = 7;
        // Arriving on the controller's port, a heartbeat that says it is the plant's is refused:
        // neither node is advanced.
        assert!(!r.take(NodeRole::Controller, &hb));
        assert_eq!(r.done[NodeRole::Plant as usize], None);
        assert_eq!(r.done[NodeRole::Controller as usize], None);
        // On its own port it is taken.
        assert!(r.take(NodeRole::Plant, &hb));
        assert_eq!(r.done[NodeRole::Plant as usize], Some(7));
        // A source past the roles is refused, not clamped onto the logger.
        hb.header.source = 200;
        assert!(!r.take(NodeRole::Logger, &hb));
        assert!(!r.joined[NodeRole::Logger as usize]);
    }

    #[test]
    fn a_restarted_nodes_frames_count_from_its_first_report_and_its_predecessors_are_ignored() {
        use aeroloop_schemas::{Sample, Topic};
        let mut r = Reports::new();
        let beat = |incarnation: u16, state: u16, frame_done: u64| {
            let mut hb = Heartbeat::blank(NodeRole::Controller);
            hb.header.schema_id = Topic::Heartbeat as u16;
            hb.header.schema_version = Heartbeat::VERSION;
            hb.header.flags = aeroloop_schemas::flags::VALID;
            hb.state = state;
            hb.frame_done = frame_done;
            hb.incarnation = incarnation;
            hb
        };
        let c = NodeRole::Controller as usize;
        assert!(r.take(NodeRole::Controller, &beat(0, health::RUNNING, 130)));
        assert_eq!((r.done[c], r.replaced[c]), (Some(130), None));
        // Its successor announces itself: no frame done yet, so liveness waits for its first;
        // the incarnation it replaced is gone, whether iceoryx2 said so yet or not.
        assert!(r.take(NodeRole::Controller, &beat(1, health::STARTING, u64::MAX)));
        assert_eq!((r.done[c], r.incarnation[c]), (None, 1));
        assert_eq!(r.replaced[c], Some(0));
        // A heartbeat of the killed process still queued says nothing of the node now.
        assert!(r.take(NodeRole::Controller, &beat(0, health::FAILED, 140)));
        assert_eq!((r.done[c], r.state[c]), (None, health::STARTING));
        assert!(r.take(NodeRole::Controller, &beat(1, health::RUNNING, 150)));
        assert_eq!(r.done[c], Some(150));
        // A node first heard from as a successor (its predecessor never joined) replaced no one
        // the scheduler knew.
        let p = NodeRole::Plant as usize;
        let mut plant = beat(2, health::RUNNING, 150);
        plant.header.source = NodeRole::Plant as u16;
        assert!(r.take(NodeRole::Plant, &plant));
        assert_eq!((r.incarnation[p], r.replaced[p]), (2, None));
        // A failed node stops the group unless the launcher restarts it.
        assert!(r.take(NodeRole::Controller, &beat(1, health::FAILED, 150)));
        let mut restarts = [false; 6];
        assert_eq!(r.failed(&restarts), Some(NodeRole::Controller));
        restarts[c] = true;
        assert_eq!(r.failed(&restarts), None);
    }

    #[test]
    fn the_window_holds_at_most_its_width_of_unwritten_ticks_within_its_frames() {
        let w = LogWindow {
            ticks: 4,
            frames: 40,
        };
        // Nothing unwritten: any tick may go out (the frames before it were idle).
        assert!(w.open(0, [].into_iter()) && w.open(1000, [].into_iter()));
        // Three unwritten: a fourth may go out, within the frames.
        assert!(w.open(30, [0, 10, 20].into_iter()));
        assert!(!w.open(40, [0, 10, 20].into_iter()), "past the frames");
        // Four unwritten: full.
        assert!(!w.open(31, [0, 10, 20, 30].into_iter()));
        // A window of one: the logger writes each tick before the next.
        let one = LogWindow {
            ticks: 1,
            frames: 10,
        };
        assert!(one.open(7, [].into_iter()) && !one.open(8, [7].into_iter()));
    }
}
