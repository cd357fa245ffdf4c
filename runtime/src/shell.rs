//! The node shell: the only code that moves a step core's samples through iceoryx2.
//!
//! A shell waits on its node's doorbell (never spinning), drains its subscribers into the
//! [`Inbox`], and when the tick it holds releases inputs that have all arrived, it steps the core
//! through the [`NodeRunner`], publishes the outputs and a heartbeat (which doubles as its "done
//! with frame k" report), and rings the doorbells of the nodes that consume what it published.
//! The clock is read once per cycle, for the wall-clock publish stamp only.
use crate::frame_log::wall_now_ns;
use crate::node::{Inbox, InputSample, NodeRunner, Produced};
use crate::scenario::{FaultKind, FaultSection};
use crate::signals;
use crate::topology::Topology;
use crate::transport::{
    Alarm, Doorbell, IoError, Publisher, Ringer, RunId, Subscriber, Transport, TransportBuilder,
    TransportError,
};
use aeroloop_schemas::{
    health, ActuatorCommand, ControllerTelemetry, Estimate, Event, Heartbeat, NodeRole, Sample,
    SampleError, Sensors, StepCore, SurfacePositions, Tick, Topic, Validate,
};
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::time::{Duration, Instant};

/// How often a shell's [`Alarm`] rings its doorbell so it looks at signals and the watchdog.
pub const POLL: Duration = Duration::from_millis(20);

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
    #[error("installing signal handlers: {source}")]
    Signals {
        /// The node.
        node: NodeRole,
        /// The OS error.
        source: std::io::Error,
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
    #[error("log: {0}")]
    Log(String),
}

/// Common start of every process: signals, pinning, the transport.
pub fn start(ctx: &NodeContext, role: NodeRole) -> Result<Transport, NodeError> {
    signals::install().map_err(|source| NodeError::Signals { node: role, source })?;
    if let Some(cpu) = ctx.cpu {
        pin(role, cpu)?;
    }
    crate::transport::quiet_iceoryx2();
    Ok(TransportBuilder::new(ctx.run.clone(), role.name()).create()?)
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

/// Applies a scheduled fault of `role` due at simulated time `t` (seconds).
pub fn inject_faults(
    ctx: &NodeContext,
    role: NodeRole,
    t: f64,
    at_start: bool,
) -> Result<(), NodeError> {
    for f in ctx.faults.iter().filter(|f| f.node == role) {
        match f.kind {
            FaultKind::FailAtStart if at_start => {
                return Err(NodeError::InjectedFault {
                    node: role,
                    kind: f.kind,
                });
            }
            FaultKind::Exit if !at_start && t >= f.at_s => {
                eprintln!("aeroloop {role}: injected fault: exiting at t = {t} s");
                std::process::exit(1);
            }
            FaultKind::Abort if !at_start && t >= f.at_s => {
                eprintln!("aeroloop {role}: injected fault: aborting at t = {t} s");
                std::process::abort();
            }
            _ => {}
        }
    }
    Ok(())
}

/// Subscribers of the input topics a node consumes.
#[derive(Default)]
struct InputPorts {
    sensors: Option<Subscriber<Sensors>>,
    estimate: Option<Subscriber<Estimate>>,
    command: Option<Subscriber<ActuatorCommand>>,
    surfaces: Option<Subscriber<SurfacePositions>>,
}

fn drain_into<T: InputSample + ZeroCopySend>(
    sub: &Option<Subscriber<T>>,
    inbox: &mut Inbox,
) -> Result<(), IoError> {
    if let Some(sub) = sub {
        while let Some(s) = sub.receive()? {
            inbox.put(s);
        }
    }
    Ok(())
}

impl InputPorts {
    fn new(t: &Transport, topo: &Topology, role: NodeRole) -> Result<Self, TransportError> {
        let mut p = InputPorts::default();
        for link in topo.inputs_of(role) {
            let src = link.topic.producer().unwrap_or(role);
            match link.topic {
                Topic::Sensors => p.sensors = Some(t.subscriber(src)?),
                Topic::Estimate => p.estimate = Some(t.subscriber(src)?),
                Topic::ActuatorCommand => p.command = Some(t.subscriber(src)?),
                Topic::SurfacePositions => p.surfaces = Some(t.subscriber(src)?),
                _ => {}
            }
        }
        Ok(p)
    }

    fn drain(&self, inbox: &mut Inbox) -> Result<(), IoError> {
        drain_into(&self.sensors, inbox)?;
        drain_into(&self.estimate, inbox)?;
        drain_into(&self.command, inbox)?;
        drain_into(&self.surfaces, inbox)
    }
}

/// Publishers of what a node produces, and the doorbells to ring after publishing.
struct OutputPorts {
    sensors: Option<Publisher<Sensors>>,
    estimate: Option<Publisher<Estimate>>,
    command: Option<Publisher<ActuatorCommand>>,
    telemetry: Option<Publisher<ControllerTelemetry>>,
    surfaces: Option<Publisher<SurfacePositions>>,
    heartbeat: Publisher<Heartbeat>,
    event: Publisher<Event>,
    /// Rung after a step: the same-tick consumers of this node's topics that run in the tick, and
    /// the logger.
    consumers: Vec<Ringer>,
    scheduler: Ringer,
}

fn produced_by(role: NodeRole, topic: Topic) -> bool {
    topic.producer() == Some(role)
}

fn send_stamped<T: Sample + ZeroCopySend>(
    p: Option<&Publisher<T>>,
    s: Option<&T>,
    now: u64,
) -> Result<(), IoError> {
    if let (Some(p), Some(s)) = (p, s) {
        let mut s = *s;
        s.header_mut().publish_wall_ns = now;
        p.send(&s)?;
    }
    Ok(())
}

impl OutputPorts {
    fn new(t: &Transport, topo: &Topology, role: NodeRole) -> Result<Self, TransportError> {
        // Same-tick consumers wait for this node's output; a lagged consumer (the plant's view of
        // the actuator) is rung by the scheduler in the next tick instead.
        let mut rung: Vec<NodeRole> = topo
            .links()
            .iter()
            .filter(|l| l.lag == 0 && produced_by(role, l.topic))
            .map(|l| l.consumer)
            .collect();
        rung.push(NodeRole::Logger);
        rung.sort();
        rung.dedup();
        let consumers = rung
            .into_iter()
            .map(|r| t.ringer(r))
            .collect::<Result<Vec<_>, _>>()?;
        let pick = |topic: Topic| produced_by(role, topic);
        Ok(OutputPorts {
            sensors: pick(Topic::Sensors)
                .then(|| t.publisher(role))
                .transpose()?,
            estimate: pick(Topic::Estimate)
                .then(|| t.publisher(role))
                .transpose()?,
            command: pick(Topic::ActuatorCommand)
                .then(|| t.publisher(role))
                .transpose()?,
            telemetry: pick(Topic::ControllerTelemetry)
                .then(|| t.publisher(role))
                .transpose()?,
            surfaces: pick(Topic::SurfacePositions)
                .then(|| t.publisher(role))
                .transpose()?,
            heartbeat: t.publisher(role)?,
            event: t.publisher(role)?,
            consumers,
            scheduler: t.ringer(NodeRole::Scheduler)?,
        })
    }

    fn update_connections(&self) -> Result<(), IoError> {
        fn up<T: Sample + ZeroCopySend>(p: &Option<Publisher<T>>) -> Result<(), IoError> {
            p.as_ref().map_or(Ok(()), Publisher::update_connections)
        }
        up(&self.sensors)?;
        up(&self.estimate)?;
        up(&self.command)?;
        up(&self.telemetry)?;
        up(&self.surfaces)?;
        self.heartbeat.update_connections()?;
        self.event.update_connections()
    }

    fn publish(&self, p: &Produced, tick: &Tick) -> Result<(), IoError> {
        let now = wall_now_ns();
        let o = &p.outputs;
        send_stamped(self.sensors.as_ref(), o.sensors.as_ref(), now)?;
        send_stamped(self.estimate.as_ref(), o.estimate.as_ref(), now)?;
        send_stamped(self.command.as_ref(), o.command.as_ref(), now)?;
        send_stamped(self.telemetry.as_ref(), o.telemetry.as_ref(), now)?;
        send_stamped(self.surfaces.as_ref(), o.surfaces.as_ref(), now)?;
        for e in o.events.as_slice() {
            send_stamped(Some(&self.event), Some(e), now)?;
        }
        // The heartbeat goes last: whoever sees it may rely on everything above having been sent.
        send_stamped(Some(&self.heartbeat), Some(&p.heartbeat), now)?;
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

/// Sends a heartbeat now (outside a step: starting, finished, failed).
pub fn send_heartbeat(p: &Publisher<Heartbeat>, mut hb: Heartbeat) -> Result<(), IoError> {
    hb.header.publish_wall_ns = wall_now_ns();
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

/// Waits on the doorbell once; errors on a termination request or an expired watchdog.
pub fn wait(
    doorbell: &Doorbell,
    role: NodeRole,
    since: Instant,
    watchdog: Duration,
    what: &dyn Fn() -> String,
) -> Result<(), NodeError> {
    doorbell.wait()?;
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
    Ok(())
}

/// How long a node waits without progress: the watchdog once ticking, and while joining at least
/// as long as the scheduler waits for the group to join.
pub fn patience(ctx: &NodeContext, ticking: bool) -> Duration {
    if ticking {
        ctx.watchdog
    } else {
        crate::scheduler::JOIN_TIMEOUT.max(ctx.watchdog)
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
    let inputs = InputPorts::new(&transport, topo, role)?;
    let outputs = OutputPorts::new(&transport, topo, role)?;
    let mut runner = NodeRunner::new(core);
    let mut inbox = Inbox::default();

    // Join: announce readiness until the first tick arrives (the scheduler may subscribe late, and
    // iceoryx2 connects a late subscriber only when the publisher updates its connections).
    send_heartbeat(&outputs.heartbeat, runner.starting_heartbeat())?;
    outputs.scheduler.ring()?;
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
            outputs.update_connections()?;
            started = true;
        }
        inputs.drain(&mut inbox)?;
        if let Some(tick) = pending {
            if !tick.runs(role) {
                pending = None;
                continue;
            }
            if runner.ready(topo, &tick, &inbox) {
                inject_faults(ctx, role, tick.header.sample_time_ns as f64 * 1e-9, false)?;
                if let Some(p) = runner.step(topo, &tick, &inbox) {
                    outputs.publish(p, &tick)?;
                }
                pending = None;
                since = Instant::now();
                if tick.is_end() {
                    outputs.scheduler.ring()?;
                    return Ok(());
                }
                continue;
            }
        }
        if !started {
            outputs.heartbeat.update_connections()?;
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
            let _ = send_heartbeat(
                &outputs.heartbeat,
                runner.heartbeat(health::FAILED, u64::MAX),
            );
            let _ = outputs.scheduler.ring();
        }
    }
    result
}
