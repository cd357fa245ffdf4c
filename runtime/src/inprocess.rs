//! In-process mode: the same cores, ticks, links and log records as a multi-process run, in one
//! thread and without IPC. It is the reference for the blocks' numerics and the lower bound the
//! multi-process overhead is measured against.
use crate::frame_log::{wall_now_ns, FrameLog};
use crate::log::LogWriter;
use crate::node::{HeartbeatSource, Inbox, NodeRunner};
use crate::topology::Topology;
use aeroloop_schemas::record::RecordEncoder;
use aeroloop_schemas::{health, NodeRole, StepCore, Topic};

/// Why an in-process run stopped.
#[derive(Debug, thiserror::Error)]
pub enum InProcessError {
    /// Two cores claim one role, or a role has no core.
    #[error("in-process run needs exactly one core per role: {0}")]
    Cores(String),
    /// A node's released inputs were not available when its turn came: the links form a same-tick
    /// cycle, which the data-flow order cannot serve.
    #[error("frame {frame}: inputs of {node} not available in data-flow order (same-tick cycle in the links)")]
    Order {
        /// The frame.
        frame: u64,
        /// The node.
        node: NodeRole,
    },
    /// The log could not be written.
    #[error("log: {0}")]
    Log(String),
}

/// Runs every frame of `topology` with `cores` (one per role from plant to actuator), writing the
/// log through `writer`; `progress` is called with each completed frame.
pub fn run_in_process(
    topology: &Topology,
    cores: Vec<Box<dyn StepCore>>,
    writer: &mut LogWriter,
    mut progress: impl FnMut(u64),
) -> Result<(), InProcessError> {
    let mut runners: Vec<NodeRunner> = cores.into_iter().map(NodeRunner::new).collect();
    runners.sort_by_key(NodeRunner::role);
    let roles: Vec<NodeRole> = runners.iter().map(NodeRunner::role).collect();
    let expected = [
        NodeRole::Plant,
        NodeRole::Estimator,
        NodeRole::Controller,
        NodeRole::Actuator,
    ];
    if roles != expected {
        return Err(InProcessError::Cores(format!("got {roles:?}")));
    }
    let mut inboxes: Vec<Inbox> = vec![Inbox::default(); runners.len()];
    let index = |role: NodeRole| expected.iter().position(|r| *r == role);
    let mut frame_log = FrameLog::new();
    let mut enc = RecordEncoder::with_capacity(64 * 1024);
    let mut logger_beats = HeartbeatSource::default();
    let log_err = |e: &dyn std::fmt::Display| InProcessError::Log(e.to_string());

    for r in &mut runners {
        frame_log.push(r.starting_heartbeat(), wall_now_ns());
    }
    frame_log.push(
        logger_beats.beat(NodeRole::Logger, health::STARTING, u64::MAX, 0),
        wall_now_ns(),
    );

    for k in 0..=topology.last_frame() {
        let tick = topology.tick(k);
        frame_log.push(tick, wall_now_ns());
        for i in 0..runners.len() {
            let role = runners[i].role();
            if !tick.runs(role) {
                continue;
            }
            if !runners[i].ready(topology, &tick, &inboxes[i]) {
                return Err(InProcessError::Order {
                    frame: k,
                    node: role,
                });
            }
            let Some(p) = runners[i].step(topology, &tick, &inboxes[i]) else {
                continue;
            };
            let p = *p;
            let now = wall_now_ns();
            let o = &p.outputs;
            let mut deliver = |topic: Topic, put: &mut dyn FnMut(&mut Inbox)| {
                for c in topology.consumers_of(topic) {
                    if let Some(j) = index(c) {
                        put(&mut inboxes[j]);
                    }
                }
            };
            if let Some(s) = o.sensors {
                deliver(Topic::Sensors, &mut |ib| ib.put(s));
                frame_log.push(s, now);
            }
            if let Some(s) = o.estimate {
                deliver(Topic::Estimate, &mut |ib| ib.put(s));
                frame_log.push(s, now);
            }
            if let Some(s) = o.command {
                deliver(Topic::ActuatorCommand, &mut |ib| ib.put(s));
                frame_log.push(s, now);
            }
            if let Some(s) = o.surfaces {
                deliver(Topic::SurfacePositions, &mut |ib| ib.put(s));
                frame_log.push(s, now);
            }
            if let Some(s) = o.telemetry {
                frame_log.push(s, now);
            }
            for e in o.events.as_slice() {
                frame_log.push(*e, now);
            }
            frame_log.push(p.heartbeat, now);
        }
        let state = if tick.is_end() {
            health::FINISHED
        } else {
            health::RUNNING
        };
        frame_log.push(
            logger_beats.beat(NodeRole::Logger, state, k, tick.header.sample_time_ns),
            wall_now_ns(),
        );
        frame_log.encode(&mut enc);
        writer.append(enc.bytes()).map_err(|e| log_err(&e))?;
        enc.clear();
        progress(k);
    }
    Ok(())
}
