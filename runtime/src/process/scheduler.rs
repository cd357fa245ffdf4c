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
    alarm, inject_faults, members, raise_profile, start, wait, NodeContext, NodeError, JOIN_TIMEOUT,
};
use super::signals;
use crate::scenario::{CatchUp, RunMode};
use crate::time::{Releases, Topology, STEP_ROLES};
use crate::transport::{Doorbell, Publisher, Ring, Ringer, Subscriber};
use aeroloop_schemas::{health, Heartbeat, NodeRole, Tick, Validate, NODE_ROLES};
use std::time::{Duration, Instant};

/// Whether tick `k` may be issued with the logger's window of `window` frames, the logger having
/// written every frame before `next_unlogged`: at most `window` frames are issued and unwritten.
#[must_use]
pub fn window_open(k: u64, next_unlogged: u64, window: u32) -> bool {
    k < next_unlogged.saturating_add(u64::from(window))
}

/// Progress of the barrier: the last frame each member reported.
#[derive(Debug, Clone, Copy)]
struct Reports {
    done: [Option<u64>; NODE_ROLES.len()],
    state: [u16; NODE_ROLES.len()],
    joined: [bool; NODE_ROLES.len()],
}

impl Reports {
    /// Takes a heartbeat that arrived on `from`'s port: the sender is the port's, never the
    /// sample's own `source` field. A heartbeat that fails validation or names another sender is
    /// not taken (and said so): a node that sends only such is seen to make no progress.
    fn take(&mut self, from: NodeRole, hb: &Heartbeat) -> bool {
        if hb.validate().is_err() || hb.header.source != from as u16 {
            return false;
        }
        let i = from as usize;
        self.joined[i] = true;
        self.state[i] = hb.state;
        if hb.frame_done != u64::MAX {
            self.done[i] = Some(hb.frame_done);
        }
        true
    }

    /// The step-core nodes scheduled in frame `k` that have not reported it done.
    fn missing(&self, topo: &Topology, k: u64) -> Roles {
        topo.chain(k)
            .filter(|r| self.done[*r as usize] != Some(k))
            .collect()
    }

    /// The first frame the logger has not reported written.
    fn next_unlogged(&self) -> u64 {
        self.done[NodeRole::Logger as usize].map_or(0, |d| d + 1)
    }

    fn failed(&self) -> Option<NodeRole> {
        members().find(|r| self.state[*r as usize] == health::FAILED)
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
}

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
        match self.reports.failed() {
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
            wait(&self.doorbell, NodeRole::Scheduler, since, timeout, &what)?;
        }
    }

    /// Publishes the tick of frame `k`, due at `due_ns`, with `skipped` ticks never released
    /// before it (both 0 in lockstep).
    fn release(&mut self, k: u64, due_ns: u64, skipped: u64) -> Result<(), NodeError> {
        // The scheduler's own `[[fault]]`s, due by the simulated time of the tick it is about to
        // issue: an exit or abort before tick k leaves frames 0..k complete.
        let t = self.ctx.topology.time_ns(k) as f64 * 1e-9;
        inject_faults(self.ctx, NodeRole::Scheduler, t, false)?;
        let mut tick = self.releases.tick(&self.ctx.topology, k);
        tick.due_ns = due_ns;
        tick.skipped = skipped;
        tick.header.publish_ns = monotonic_ns();
        self.ticks.send(&tick)?;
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

    /// Lockstep: tick k goes out when frame k − 1 is done and the logger's window has room.
    fn lockstep(&mut self) -> Result<(), NodeError> {
        let topo = &self.ctx.topology;
        let window = self.ctx.log_window;
        let logged = |k: u64| {
            move |r: &Reports| -> Roles {
                if window_open(k, r.next_unlogged(), window) {
                    Roles::NONE
                } else {
                    Roles::only(NodeRole::Logger)
                }
            }
        };
        for k in 0..=topo.last_frame() {
            if !window_open(k, self.reports.next_unlogged(), window) {
                // The window is full: the logger writes what it holds, then rings back.
                self.ring(NodeRole::Logger, Ring::Turn)?;
                self.settle(
                    Some(k.saturating_sub(u64::from(window))),
                    self.ctx.watchdog,
                    &logged(k),
                )?;
            }
            self.release(k, 0, 0)?;
            if let Some(first) = topo.chain(k).next() {
                self.ring(first, Ring::Turn)?;
            }
            self.settle(Some(k), self.ctx.watchdog, &|r| r.missing(topo, k))?;
        }
        self.finish()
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
            let mut due = t0 + k * dt;
            sleep_until(due, timing.spin_ns);
            if signals::termination_requested() {
                return Err(NodeError::Terminated(NodeRole::Scheduler));
            }
            let now = monotonic_ns();
            if timing.catch_up == CatchUp::SkipToLatest && now >= due + dt {
                // A whole frame late: release only the latest due tick (never past the end).
                let latest = ((now - t0) / dt).min(last);
                skipped += latest - k;
                k = latest;
                due = t0 + k * dt;
            }
            self.drain()?;
            self.check_failed(Some(k))?;
            self.release(k, due, skipped)?;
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
    inject_faults(ctx, role, 0.0, true)?;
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
        reports: Reports {
            done: [None; 6],
            state: [health::STARTING; 6],
            joined: [false; 6],
        },
        releases: Releases::new(&ctx.topology)?,
    };
    let _alarm = alarm(ctx, role)?;
    raise_profile(ctx, role)?;
    s.settle(None, JOIN_TIMEOUT.max(ctx.watchdog), &|r| {
        members().filter(|m| !r.joined[*m as usize]).collect()
    })?;
    s.ticks.update_connections()?;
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
        let mut r = Reports {
            done: [None; 6],
            state: [health::STARTING; 6],
            joined: [false; 6],
        };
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
    fn the_window_holds_at_most_its_width_of_unwritten_frames() {
        // Nothing written yet: ticks 0..W may go out, tick W waits.
        assert!(window_open(0, 0, 4) && window_open(3, 0, 4));
        assert!(!window_open(4, 0, 4));
        // Frames 0..=5 written: ticks up to 9 may go out.
        assert!(window_open(9, 6, 4) && !window_open(10, 6, 4));
        // A window of one: the logger writes each frame before the next tick.
        assert!(window_open(7, 7, 1) && !window_open(8, 7, 1));
    }
}
