//! In-process mode: the same cores, ticks, links and log records as a multi-process run, in one
//! thread and without IPC. It is the reference for the blocks' numerics and the lower bound the
//! multi-process overhead is measured against.
use super::clock::monotonic_ns;
use super::common::corrupt_as_due;
use crate::log::{FrameLog, LogError, LogWriter};
use crate::node::{HeartbeatSource, Inbox, NodeRunner};
use crate::scenario::FaultSection;
use crate::time::network::LinkBuildError;
use crate::time::{Releases, Topology};
use aeroloop_schemas::record::RecordEncoder;
use aeroloop_schemas::{health, DataSample, NodeRole, SampleSink, StepCore};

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
    /// The run's link models could not be built (refused at load already).
    #[error("link models")]
    LinkModels(#[from] LinkBuildError),
    /// The log could not be written.
    #[error("log")]
    Log(#[from] LogError),
}

/// Runs every frame of `topology` with `cores` (one per role from plant to actuator), writing the
/// log through `writer`; `progress` is called with each completed frame. The `corrupt` faults of
/// `faults` damage a node's outputs after its step, as its shell would in a process group (the
/// same records); the others are process faults, which a caller refuses before (one thread has
/// no process to exit, abort or slow).
pub fn run_in_process(
    topology: &Topology,
    cores: Vec<Box<dyn StepCore>>,
    faults: &[FaultSection],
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
    let mut inboxes: Vec<Inbox> = roles
        .iter()
        .map(|r| Inbox::for_node(topology, *r))
        .collect();
    let mut releases = Releases::new(topology)?;
    let mut frame_log = FrameLog::new();
    let mut enc = RecordEncoder::with_capacity(64 * 1024);
    let mut logger_beats = HeartbeatSource::default();

    for r in &mut runners {
        frame_log.push_own(r.starting_heartbeat(), monotonic_ns());
    }
    frame_log.push_own(
        logger_beats.beat(NodeRole::Logger, health::STARTING, u64::MAX, 0),
        monotonic_ns(),
    );

    for k in 0..=topology.last_frame() {
        // An idle tick is not issued, nor logged, as in a process group.
        let Some(tick) = releases.issue(topology, k) else {
            continue;
        };
        frame_log.push_own(tick, monotonic_ns());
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
            let mut p = *p;
            let t = tick.header.sample_time_ns as f64 * 1e-9;
            corrupt_as_due(faults, role, k, t, &mut p.outputs);
            let now = monotonic_ns();
            p.outputs.emit(&mut Deliver {
                topology,
                roles: &expected,
                inboxes: &mut inboxes,
                frame_log: &mut frame_log,
                now,
            });
            for e in p.outputs.events.as_slice() {
                frame_log.push_own(*e, now);
            }
            frame_log.push_own(p.heartbeat, now);
        }
        let state = if tick.is_end() {
            health::FINISHED
        } else {
            health::RUNNING
        };
        frame_log.push_own(
            logger_beats.beat(NodeRole::Logger, state, k, tick.header.sample_time_ns),
            monotonic_ns(),
        );
        frame_log.encode(&mut enc);
        writer.append(enc.bytes()).map_err(LogError::from)?;
        enc.clear();
        progress(k);
    }
    if enc.unencoded() > 0 {
        // Not a silent drop: the records are missing from the log, and this says how many.
        eprintln!(
            "aeroloop in-process: {} record(s) could not be encoded and are not in the log",
            enc.unencoded()
        );
    }
    Ok(())
}

/// Hands a step's outputs to the inboxes of their consumers and to the frame's log.
struct Deliver<'a> {
    topology: &'a Topology,
    /// The step-core roles, in the order of `inboxes`.
    roles: &'a [NodeRole],
    /// One inbox per role of `roles`.
    inboxes: &'a mut [Inbox],
    frame_log: &'a mut FrameLog,
    now: u64,
}

impl SampleSink for Deliver<'_> {
    fn put<T: DataSample>(&mut self, sample: T) {
        for c in self.topology.consumers_of(T::TOPIC) {
            if let Some(inbox) = self
                .roles
                .iter()
                .position(|r| *r == c)
                .and_then(|i| self.inboxes.get_mut(i))
            {
                inbox.put(sample);
            }
        }
        self.frame_log.push(sample, self.now);
    }
}
