//! The node shell: the only code that moves a step core's samples through iceoryx2.
//!
//! A shell waits on its node's doorbell (never spinning), drains its subscribers into the
//! [`Inbox`], and when the tick it holds releases inputs that have all arrived, it steps the core
//! through the [`NodeRunner`], publishes the outputs and a heartbeat (which doubles as its "done
//! with frame k" report), and rings the next node of the frame's chain — the next scheduled node
//! in data-flow order, or the scheduler after the last ([`Topology::next_in_chain`]).
//! The clock is read once per cycle, for the wall-clock publish stamp only.
use super::common::{
    alarm, inject_faults, patience, receive_tick, send_heartbeat, start, wait, wall_now_ns,
    NodeContext, NodeError,
};
use crate::node::{Inbox, NodeRunner, Produced};
use crate::time::{Topology, STEP_ROLES};
use crate::transport::{
    drain, publish, publishers, subscribers, update_connections, IoError, Publisher, Publishing,
    Ringer, Subscribing, Transport, TransportError,
};
use aeroloop_schemas::{health, Event, Heartbeat, NodeRole, PerTopic, StepCore, Tick};
use std::time::Instant;

/// The ports of a step-core node: subscribers of the topics it consumes, publishers of what it
/// produces, and the doorbells to ring after publishing.
struct Ports {
    role: NodeRole,
    inputs: PerTopic<Subscribing>,
    outputs: PerTopic<Publishing>,
    heartbeat: Publisher<Heartbeat>,
    event: Publisher<Event>,
    /// The nodes after this one in the data-flow order (one of them is rung after a step), and
    /// the scheduler (rung after the last node of a frame).
    next: Vec<Ringer>,
    scheduler: Ringer,
}

impl Ports {
    fn new(t: &Transport, topo: &Topology, role: NodeRole) -> Result<Self, TransportError> {
        let next = STEP_ROLES
            .into_iter()
            .filter(|r| *r > role)
            .map(|r| t.ringer(r))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Ports {
            role,
            inputs: subscribers(t, |topic| topo.inputs_of(role).any(|l| l.topic == topic))?,
            outputs: publishers(t, role, |_| true)?,
            heartbeat: t.publisher(role)?,
            event: t.publisher(role)?,
            next,
            scheduler: t.ringer(NodeRole::Scheduler)?,
        })
    }

    fn update_connections(&self) -> Result<(), IoError> {
        update_connections(&self.outputs)?;
        self.heartbeat.update_connections()?;
        self.event.update_connections()
    }

    fn publish(&self, topo: &Topology, p: &Produced, tick: &Tick) -> Result<(), IoError> {
        let now = wall_now_ns();
        publish(&self.outputs, &p.outputs, now)?;
        for e in p.outputs.events.as_slice() {
            let mut e = *e;
            e.header.publish_wall_ns = now;
            self.event.send(&e)?;
        }
        // The heartbeat goes last: whoever sees it may rely on everything above having been sent.
        let mut hb = p.heartbeat;
        hb.header.publish_wall_ns = now;
        self.heartbeat.send(&hb)?;
        // The next node of the frame's chain, or the scheduler after the last.
        let k = tick.header.frame;
        match topo.next_in_chain(self.role, k) {
            NodeRole::Scheduler => self.scheduler.ring()?,
            next => {
                if let Some(r) = self.next.iter().find(|r| r.target() == next) {
                    r.ring()?;
                }
            }
        }
        Ok(())
    }
}

/// Runs a step-core node (plant, estimator, controller, actuator) until the end tick.
pub fn run_core_node(ctx: &NodeContext, core: Box<dyn StepCore>) -> Result<(), NodeError> {
    let role = core.role();
    let transport = start(ctx, role)?;
    inject_faults(ctx, role, 0.0, true)?;
    let topo = &ctx.topology;
    let doorbell = transport.doorbell(role)?;
    let _alarm = alarm(ctx, role)?;
    let ticks = transport.subscriber::<Tick>(NodeRole::Scheduler)?;
    let ports = Ports::new(&transport, topo, role)?;
    let mut runner = NodeRunner::new(core);
    let mut inbox = Inbox::default();

    // Join: announce readiness until the first tick arrives (the scheduler may subscribe late, and
    // iceoryx2 connects a late subscriber only when the publisher updates its connections).
    send_heartbeat(&ports.heartbeat, runner.starting_heartbeat())?;
    ports.scheduler.ring()?;
    let mut pending: Option<Tick> = None;
    let mut since = Instant::now();
    let mut started = false;
    // Turns given and not yet taken (one per frame this node is scheduled in).
    let mut turns: u64 = 0;
    let result = (|| loop {
        let had_tick = pending.map(|t| t.header.frame);
        receive_tick(&ticks, role, &mut pending)?;
        if pending.map(|t| t.header.frame) != had_tick && pending.is_some() {
            // Ticks are flowing: the watchdog measures from the newest one, scheduled here or not.
            since = Instant::now();
        }
        if !started && pending.is_some() {
            ports.update_connections()?;
            started = true;
        }
        drain(&ports.inputs, &mut inbox)?;
        if let Some(tick) = pending {
            if !tick.runs(role) {
                pending = None;
                continue;
            }
            // A node steps a frame only on its turn — rung by the node before it in the frame's
            // chain, or by the scheduler — never on seeing the tick early (an alarm ring): a node
            // that stepped before its predecessor would ring on before it, and the chain behind
            // would never be rung.
            if turns > 0 && runner.ready(topo, &tick, &inbox) {
                turns -= 1;
                inject_faults(ctx, role, tick.header.sample_time_ns as f64 * 1e-9, false)?;
                if let Some(p) = runner.step(topo, &tick, &inbox) {
                    ports.publish(topo, p, &tick)?;
                }
                pending = None;
                since = Instant::now();
                if tick.is_end() {
                    return Ok(());
                }
                continue;
            }
        }
        if !started {
            ports.heartbeat.update_connections()?;
        }
        let what = || match pending {
            Some(t) => format!("the inputs released in frame {}", t.header.frame),
            None => "the next tick".to_string(),
        };
        turns += wait(&doorbell, role, since, patience(ctx, started), &what)?.turns;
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
