//! The node shell: the only code that moves a step core's samples through iceoryx2.
//!
//! A shell waits on its node's doorbell, drains its subscribers into the [`Inbox`], steps the core
//! through the [`NodeRunner`], publishes the outputs and a heartbeat (which doubles as its "done
//! with frame k" report), and rings who comes next:
//! - **lockstep** — the next node of the frame's chain (the next scheduled node in data-flow
//!   order, or the scheduler after the last: [`Topology::next_in_chain`]); a node steps a frame
//!   only on its turn;
//! - **real time** — its same-tick consumers that run in the frame. A node steps a frame as soon
//!   as its released inputs are in, and at its deadline whatever has arrived (the missing ones
//!   held, flagged, counted); a frame that it reaches only after the deadline (it was still busy)
//!   is an overrun, handled by its overrun policy; it always goes on with the newest tick, so the
//!   ticks it never reached are counted as skipped.
//!
//! The clock (CLOCK_MONOTONIC) is read around each step, for the publish stamp and the execution
//! time, and in real time for the deadline.
use super::clock::monotonic_ns;
use super::common::{
    alarm, busy_for_us, corrupt, corrupt_as_due, inject_faults, patience, raise_profile,
    read_warm_state, send_heartbeat, start, wait, wait_as, NodeContext, NodeError,
};
use crate::node::{Inbox, NodeRunner, Produced};
use crate::scenario::{Corruption, OverrunPolicy, RunMode};
use crate::time::{Topology, STEP_ROLES};
use crate::transport::{
    drain, publish, publishers, subscribers, update_connections, IoError, Publisher, Publishing,
    Ringer, Subscribing, Transport, TransportError,
};
use aeroloop_schemas::{
    health, CoreState, DataSample, Event, Heartbeat, NodeRole, PerTopic, SampleSink, StepCore,
    Tick, Validate, MAX_CORE_STATE,
};
use std::collections::VecDeque;
use std::time::Instant;

/// The ports of a step-core node: subscribers of the topics it consumes, publishers of what it
/// produces, and the doorbells to ring after publishing.
struct Ports {
    role: NodeRole,
    mode: RunMode,
    inputs: PerTopic<Subscribing>,
    outputs: PerTopic<Publishing>,
    heartbeat: Publisher<Heartbeat>,
    event: Publisher<Event>,
    /// A node the launcher restarts on failure, in real time: what its core has learned, after
    /// each step, for the launcher to warm-start its successor with (none when the core keeps
    /// nothing).
    state: Option<Publisher<CoreState>>,
    /// Every step-core node: the next of the chain (lockstep; the first of the next frame's at a
    /// frame's end when ticks come in batches) or the same-tick consumers (real time) among them
    /// are rung after a step.
    next: Vec<Ringer>,
    scheduler: Ringer,
}

impl Ports {
    fn new(
        t: &Transport,
        topo: &Topology,
        role: NodeRole,
        mode: RunMode,
        keeps_state: bool,
    ) -> Result<Self, TransportError> {
        // Every step-core node, itself included: with ticks issued in batches, the last of a
        // frame rings the first of the next, whichever that is.
        let next = STEP_ROLES
            .into_iter()
            .map(|r| t.ringer(r))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Ports {
            role,
            mode,
            inputs: subscribers(t, |topic| topo.inputs_of(role).any(|l| l.topic == topic))?,
            outputs: publishers(t, role, |_| true)?,
            heartbeat: t.publisher(role)?,
            event: t.publisher(role)?,
            state: if keeps_state {
                Some(t.publisher(role)?)
            } else {
                None
            },
            next,
            scheduler: t.ringer(NodeRole::Scheduler)?,
        })
    }

    fn update_connections(&self) -> Result<(), IoError> {
        update_connections(&self.outputs)?;
        self.heartbeat.update_connections()?;
        if let Some(state) = &self.state {
            state.update_connections()?;
        }
        self.event.update_connections()
    }

    fn ring_next(&self, role: NodeRole) -> Result<(), IoError> {
        match self.next.iter().find(|r| r.target() == role) {
            Some(r) => r.ring(),
            None => Ok(()),
        }
    }

    /// Publishes a step's outputs, events and heartbeat (the step took `exec_ns`), then rings
    /// who comes next; `then` is, in lockstep, the first node of the next frame of the batch
    /// (`None`: the batch ends with this frame).
    fn publish(
        &self,
        topo: &Topology,
        p: &Produced,
        tick: &Tick,
        exec_ns: u64,
        then: Option<NodeRole>,
    ) -> Result<(), IoError> {
        let now = monotonic_ns();
        publish(&self.outputs, &p.outputs, now)?;
        for e in p.outputs.events.as_slice() {
            let mut e = *e;
            e.header.publish_ns = now;
            self.event.send(&e)?;
        }
        // The heartbeat goes last: whoever sees it may rely on everything above having been sent.
        let mut hb = p.heartbeat;
        hb.header.publish_ns = now;
        hb.exec_ns = exec_ns;
        self.heartbeat.send(&hb)?;
        let k = tick.header.frame;
        match self.mode {
            RunMode::Lockstep => match (topo.next_in_chain(self.role, k), then) {
                (NodeRole::Scheduler, None) => self.scheduler.ring(),
                (NodeRole::Scheduler, Some(first)) => self.ring_next(first),
                (next, _) => self.ring_next(next),
            },
            RunMode::Realtime => {
                // Consumers that wait for this frame's output: lag-0 links, running now.
                for link in topo.links().iter().filter(|l| {
                    l.lag == 0 && l.topic.producer() == Some(self.role) && tick.runs(l.consumer)
                }) {
                    self.ring_next(link.consumer)?;
                }
                Ok(())
            }
        }
    }
}

/// The inbox as the shell fills it: every sample stamped with the moment it left the subscriber.
struct Received<'a>(&'a mut Inbox);

impl SampleSink for Received<'_> {
    fn put<T: DataSample>(&mut self, sample: T) {
        self.0.put_received(sample, monotonic_ns());
    }
}

/// A scheduled frame the node has not stepped yet.
#[derive(Debug, Clone, Copy)]
struct Pending {
    tick: Tick,
    /// When the node took the tick from its subscriber (CLOCK_MONOTONIC, ns).
    received_ns: u64,
}

/// What the real-time shell does with its pending frame now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Action {
    /// Step it: its inputs are in.
    Step,
    /// Step it with what has arrived: its deadline has passed while it waited for inputs.
    StepAtDeadline,
    /// The node was still busy with an earlier frame when this one's deadline passed: the
    /// overrun policy applies.
    Overrun,
    /// Wait for inputs or the deadline.
    Wait,
}

/// The real-time decision for a frame due at `due_ns` with its deadline `deadline_off_ns` later,
/// at `now_ns`, with its inputs `ready` or not, the node's last step having ended at
/// `busy_until_ns`. A node that was asleep past the deadline (nobody woke it: its producer was
/// late) steps with what has arrived; only one that was busy stepping overruns.
fn decide(
    ready: bool,
    due_ns: u64,
    deadline_off_ns: u64,
    busy_until_ns: u64,
    now_ns: u64,
) -> Action {
    let deadline = due_ns.saturating_add(deadline_off_ns);
    if busy_until_ns >= deadline {
        Action::Overrun
    } else if ready {
        Action::Step
    } else if now_ns >= deadline {
        Action::StepAtDeadline
    } else {
        Action::Wait
    }
}

/// Runs a step-core node (plant, estimator, controller, actuator) until the end tick; `slower`
/// is its core for the slower rate group the scheduler may move it to (`on_late =
/// "slower_rate"`), which steps its frames after the move.
pub fn run_core_node(
    ctx: &NodeContext,
    core: Box<dyn StepCore>,
    slower: Option<Box<dyn StepCore>>,
) -> Result<(), NodeError> {
    let role = core.role();
    let transport = start(ctx, role)?;
    inject_faults(ctx, role, 0, 0.0, true)?;
    let topo = &ctx.topology;
    let doorbell = transport.doorbell(role)?;
    let _alarm = alarm(ctx, role)?;
    raise_profile(ctx, role)?;
    let ticks = transport.subscriber::<Tick>(NodeRole::Scheduler)?;
    // Only a node the launcher restarts can have a successor to warm-start (real time only).
    let restarted_on_failure =
        ctx.mode == RunMode::Realtime && ctx.restarts.get(role as usize).copied().unwrap_or(false);
    let keeps_state = restarted_on_failure && core.save_state(&mut [0.0; MAX_CORE_STATE]).is_some();
    let ports = Ports::new(&transport, topo, role, ctx.mode, keeps_state)?;
    let mut runner = NodeRunner::new(core);
    if let Some(slower) = slower {
        runner = runner.with_slower(slower);
    }
    if ctx.incarnation > 0 {
        // The state first: the backup law, if any, is then applied over it.
        let warm = match read_warm_state() {
            Ok(Some(state)) if runner.warm_start(&state) => {
                format!("warm from the state of frame {}", state.header.frame)
            }
            Ok(Some(state)) => format!(
                "cold: its core refused the state of frame {}",
                state.header.frame
            ),
            Ok(None) => "cold".to_string(),
            Err(e) => format!("cold: {e}"),
        };
        let backup = runner.restarted(ctx.incarnation, ctx.backup_law);
        eprintln!(
            "aeroloop {role}: restarted ({}), rejoining {warm}{}",
            ctx.incarnation,
            if backup { " on its backup law" } else { "" }
        );
    }
    // What the core has learned, published after each step (reused: no allocation per frame).
    let mut state = CoreState::default();
    let mut inbox = Inbox::for_node(topo, role);
    let deadline_off = ctx.frames.deadline_ns[role as usize];
    let overrun_policy = ctx.frames.overrun[role as usize];

    // Join: announce readiness until the first tick arrives (the scheduler may subscribe late, and
    // iceoryx2 connects a late subscriber only when the publisher updates its connections). A
    // restarted node joins a group that is ticking already: it announces itself at the first
    // tick it receives.
    if ctx.incarnation == 0 {
        send_heartbeat(&ports.heartbeat, runner.starting_heartbeat())?;
        ports.scheduler.ring()?;
    }
    // The first tick received: the node has joined (a restarted one announces itself there).
    let mut first_tick: Option<Tick> = None;
    let mut pending: Option<Pending> = None;
    // Real time: the frame that was pending when a newer one became due (resolved first).
    let mut overtaken: Option<Pending> = None;
    let mut last_scheduled: Option<u64> = None;
    // When the node's last step ended (real time: a frame whose deadline passed while it was
    // still stepping is an overrun).
    let mut busy_until: u64 = 0;
    let mut since = Instant::now();
    let mut started = false;
    // Lockstep: turns given and not yet taken (one per frame this node is scheduled in).
    let mut turns: u64 = 0;
    // Lockstep: this node's frames after the pending one, in order (ticks come in batches of up
    // to `tick_batch`), and the frames of every tick after the pending one (whoever ends a frame
    // rings the first node of the next).
    let batch = ctx.tick_batch.max(1) as usize;
    let mut queued: VecDeque<Pending> = VecDeque::with_capacity(batch);
    let mut upcoming: VecDeque<u64> = VecDeque::with_capacity(batch);
    let result = (|| loop {
        // Every tick in the queue, in order: a node asleep while its own frame and newer ones
        // went out must still see its frame (the newest tick alone may not be one of its own).
        while let Some(t) = ticks.receive()? {
            let received_ns = monotonic_ns();
            t.validate()
                .map_err(|error| NodeError::BadTick { node: role, error })?;
            // A node moved to its slower rate group from a frame on: this process agrees with
            // the scheduler about who runs when from that frame on.
            topo.take_up(&t);
            // Ticks are flowing: the watchdog measures from the newest one, scheduled here or not.
            since = Instant::now();
            first_tick.get_or_insert(t);
            let own = t.runs(role) && last_scheduled.is_none_or(|f| t.header.frame > f);
            if ctx.mode == RunMode::Lockstep
                && pending.is_some_and(|p| t.header.frame > p.tick.header.frame)
            {
                // A tick after a frame this node has yet to step: ticks come in batches, and
                // whoever ends a frame rings the first node of the next.
                upcoming.push_back(t.header.frame);
            }
            if own {
                // Frames of this node's rate group whose ticks it never saw (they were dropped
                // from a full queue): never stepped.
                if let Some(f) = last_scheduled {
                    runner.note_skipped(topo.scheduled_between(role, f, t.header.frame));
                }
                let p = Pending {
                    tick: t,
                    received_ns,
                };
                if ctx.mode == RunMode::Lockstep {
                    // Lockstep: every frame of a batch in order, each on its turn.
                    if pending.is_none() {
                        pending = Some(p);
                    } else {
                        queued.push_back(p);
                    }
                } else if let Some(p) = pending.replace(p) {
                    // A frame still pending is over now: it is resolved before the new one;
                    // one that was already overtaken is skipped (catch-up goes to the newest).
                    if overtaken.replace(p).is_some() {
                        runner.note_skipped(1);
                    }
                }
                last_scheduled = Some(t.header.frame);
            }
        }
        if !started {
            if let Some(first) = first_tick {
                ports.update_connections()?;
                started = true;
                if ctx.incarnation > 0 {
                    // Stamped for the first tick received: every step's heartbeat comes after.
                    send_heartbeat(&ports.heartbeat, runner.rejoining_heartbeat(&first))?;
                }
            }
        }
        drain(&ports.inputs, &mut Received(&mut inbox))?;
        let job = if let Some(old) = overtaken.take() {
            // Real time: a newer frame is due, so this one's deadline has passed — stepped with
            // what has arrived if the node was waiting for inputs, an overrun if it was busy.
            let ready = runner.ready(topo, &old.tick, &inbox);
            Some((
                old,
                decide(ready, old.tick.due_ns, deadline_off, busy_until, u64::MAX),
            ))
        } else if let Some(p) = pending {
            let ready = runner.ready(topo, &p.tick, &inbox);
            let action = match ctx.mode {
                // A node steps a frame only on its turn — rung by the node before it in the
                // frame's chain, or by the scheduler — never on seeing the tick early (an alarm
                // ring): a node that stepped before its predecessor would ring on before it, and
                // the chain behind would never be rung.
                RunMode::Lockstep if turns > 0 && ready => Action::Step,
                RunMode::Lockstep => Action::Wait,
                RunMode::Realtime => decide(
                    ready,
                    p.tick.due_ns,
                    deadline_off,
                    busy_until,
                    monotonic_ns(),
                ),
            };
            if action == Action::Wait {
                None
            } else {
                pending = queued.pop_front();
                Some((p, action))
            }
        } else {
            None
        };
        if let Some((p, action)) = job {
            let tick = p.tick;
            {
                // The step's time includes an injected slow fault: it is the node's compute.
                let begun = monotonic_ns();
                let slow_us = inject_faults(
                    ctx,
                    role,
                    tick.header.frame,
                    tick.header.sample_time_ns as f64 * 1e-9,
                    false,
                )?;
                // Degraded by the scheduler (it was late): the backup law from this step on.
                if tick.backup_law & role.bit() != 0 {
                    runner.degrade();
                }
                // Whether the core steps this frame (not skipped, not republished).
                let stepped = matches!(action, Action::Step | Action::StepAtDeadline);
                // A slow fault's extra compute, and one injected from outside (`aeroloop
                // inject`, which the tick carries): spent in the frames the node steps, as a
                // slower core would (a frame skipped or republished computes nothing).
                if stepped {
                    let injected = tick.slow_us.get(role as usize).copied().unwrap_or(0);
                    busy_for_us(slow_us.saturating_add(u64::from(injected)));
                }
                since = Instant::now();
                turns = turns.saturating_sub(1);
                if tick.header.publish_ns != 0 {
                    runner.note_tick_hop(p.received_ns.saturating_sub(tick.header.publish_ns));
                }
                let produced = match action {
                    Action::Step => runner.step(topo, &tick, &inbox),
                    Action::StepAtDeadline => runner.step_at_deadline(topo, &tick, &inbox),
                    _ => {
                        let late_s =
                            (begun.saturating_sub(tick.due_ns + deadline_off)) as f64 * 1e-9;
                        runner.note_overrun(late_s);
                        match overrun_policy {
                            OverrunPolicy::Skip => {
                                runner.note_skipped(1);
                                None
                            }
                            OverrunPolicy::Republish => runner.republish(topo, &tick),
                            OverrunPolicy::Fault => {
                                return Err(NodeError::Overrun {
                                    node: role,
                                    frame: tick.header.frame,
                                    late_s,
                                })
                            }
                        }
                    }
                };
                let ended = monotonic_ns();
                busy_until = ended;
                super::memory::observe_frame(tick.header.frame);
                if let Some(p) = produced {
                    let t = tick.header.sample_time_ns as f64 * 1e-9;
                    let mut p = *p;
                    corrupt_as_due(&ctx.faults, role, tick.header.frame, t, &mut p.outputs);
                    // One injected from outside (`aeroloop inject`), which the tick carries.
                    if let Some(how) = Corruption::from_code(tick.corruption(role)) {
                        corrupt(&mut p.outputs, how);
                    }
                    let p = &p;
                    let k = tick.header.frame;
                    while upcoming.front().is_some_and(|f| *f <= k) {
                        upcoming.pop_front();
                    }
                    let then = upcoming.iter().find_map(|f| topo.chain(*f).next());
                    ports.publish(topo, p, &tick, ended.saturating_sub(begun), then)?;
                    if let Some(publisher) = ports.state.as_ref().filter(|_| stepped) {
                        if runner.save_state(k, tick.header.sample_time_ns, &mut state) {
                            publisher.send(&state)?;
                        }
                    }
                } else if ctx.mode == RunMode::Realtime {
                    // Nothing published for the frame: say so to the scheduler all the same.
                    let hb = runner.heartbeat(health::RUNNING, tick.header.frame);
                    send_heartbeat(&ports.heartbeat, hb)?;
                }
                // A step that ended after its deadline is an overrun, counted in the next
                // heartbeat (this one is out already).
                let deadline = tick.due_ns + deadline_off;
                if ctx.mode == RunMode::Realtime && stepped && ended > deadline {
                    runner.note_overrun((ended - deadline) as f64 * 1e-9);
                }
                if tick.is_end() {
                    // Stay until the scheduler lets the group go (the logger has written the
                    // last frame): one more turn.
                    turns = 0;
                    let ended = Instant::now();
                    let what = || "the end of the run".to_string();
                    while turns == 0 {
                        turns += wait(&doorbell, role, ended, ctx.watchdog, &what)?.turns;
                    }
                    return Ok(());
                }
                continue;
            }
        }
        if !started {
            ports.heartbeat.update_connections()?;
        }
        let what = || match pending {
            Some(p) => format!("the inputs released in frame {}", p.tick.header.frame),
            None => "the next tick".to_string(),
        };
        let rings = wait_as(
            ctx.profile.wait,
            &doorbell,
            role,
            since,
            patience(ctx, started),
            &what,
        )?;
        turns += rings.turns;
    })();
    if let Err(e) = &result {
        // Tell the scheduler at once rather than by its watchdog (best effort: we are failing).
        if !matches!(e, NodeError::Terminated(_)) {
            let _ = send_heartbeat(&ports.heartbeat, runner.heartbeat(health::FAILED, u64::MAX));
            let _ = ports.scheduler.ring();
        }
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_steps_when_ready_at_its_deadline_otherwise_and_overruns_only_when_busy() {
        // Due at 1000, deadline 500 later (1500); the last step ended at 900.
        assert_eq!(decide(true, 1000, 500, 900, 1100), Action::Step);
        assert_eq!(decide(false, 1000, 500, 900, 1100), Action::Wait);
        assert_eq!(decide(false, 1000, 500, 900, 1500), Action::StepAtDeadline);
        // Woken only after the deadline (its producer was late, nobody rang): not an overrun of
        // this node — it steps, with what has arrived.
        assert_eq!(decide(true, 1000, 500, 900, 1700), Action::Step);
        assert_eq!(decide(false, 1000, 500, 900, 1700), Action::StepAtDeadline);
        // Still stepping an earlier frame when the deadline passed: an overrun.
        assert_eq!(decide(true, 1000, 500, 1500, 1500), Action::Overrun);
        assert_eq!(decide(false, 1000, 500, 1700, 1700), Action::Overrun);
    }
}
