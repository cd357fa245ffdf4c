//! The node shell: the only code that moves a step core's samples through iceoryx2.
//!
//! A shell waits on its node's doorbell (never spinning), drains its subscribers into the
//! [`Inbox`], and when the tick it holds releases inputs that have all arrived, it steps the core
//! through the [`NodeRunner`], publishes the outputs and a heartbeat (which doubles as its "done
//! with frame k" report), and rings the doorbells of the nodes that consume what it published.
//! The clock is read once per cycle, for the wall-clock publish stamp only.
use super::common::{
    alarm, inject_faults, patience, receive_tick, send_heartbeat, start, wait, wall_now_ns,
    NodeContext, NodeError,
};
use crate::node::{Inbox, NodeRunner, Produced};
use crate::time::Topology;
use crate::transport::{
    drain, publish, publishers, subscribers, update_connections, IoError, Publisher, Publishing,
    Ringer, Subscribing, Transport, TransportError,
};
use aeroloop_schemas::{health, Event, Heartbeat, NodeRole, PerTopic, StepCore, Tick};
use std::time::Instant;

/// The ports of a step-core node: subscribers of the topics it consumes, publishers of what it
/// produces, and the doorbells to ring after publishing.
struct Ports {
    inputs: PerTopic<Subscribing>,
    outputs: PerTopic<Publishing>,
    heartbeat: Publisher<Heartbeat>,
    event: Publisher<Event>,
    /// Rung after a step: the same-tick consumers of this node's topics that run in the tick, and
    /// the logger.
    consumers: Vec<Ringer>,
    scheduler: Ringer,
}

impl Ports {
    fn new(t: &Transport, topo: &Topology, role: NodeRole) -> Result<Self, TransportError> {
        // Same-tick consumers wait for this node's output; a lagged consumer (the plant's view of
        // the actuator) is rung by the scheduler in the next tick instead.
        let mut rung: Vec<NodeRole> = topo
            .links()
            .iter()
            .filter(|l| l.lag == 0 && l.topic.producer() == Some(role))
            .map(|l| l.consumer)
            .collect();
        rung.push(NodeRole::Logger);
        rung.sort();
        rung.dedup();
        let consumers = rung
            .into_iter()
            .map(|r| t.ringer(r))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Ports {
            inputs: subscribers(t, |topic| topo.inputs_of(role).any(|l| l.topic == topic))?,
            outputs: publishers(t, role, |_| true)?,
            heartbeat: t.publisher(role)?,
            event: t.publisher(role)?,
            consumers,
            scheduler: t.ringer(NodeRole::Scheduler)?,
        })
    }

    fn update_connections(&self) -> Result<(), IoError> {
        update_connections(&self.outputs)?;
        self.heartbeat.update_connections()?;
        self.event.update_connections()
    }

    fn publish(&self, p: &Produced, tick: &Tick) -> Result<(), IoError> {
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
        for r in self
            .consumers
            .iter()
            .filter(|r| r.target() == NodeRole::Logger || tick.runs(r.target()))
        {
            r.ring()?;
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
            if runner.ready(topo, &tick, &inbox) {
                inject_faults(ctx, role, tick.header.sample_time_ns as f64 * 1e-9, false)?;
                if let Some(p) = runner.step(topo, &tick, &inbox) {
                    ports.publish(p, &tick)?;
                }
                pending = None;
                since = Instant::now();
                if tick.is_end() {
                    ports.scheduler.ring()?;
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
        wait(&doorbell, role, since, patience(ctx, started), &what)?;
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
