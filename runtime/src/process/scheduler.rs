//! The scheduler process: owns time. It waits until every node has joined, then issues tick after
//! tick, each only when every node scheduled in the previous one — the logger included — has
//! reported done for it (the lockstep barrier).
//!
//! Wake-ups are kept to what the barrier needs: the scheduler rings only the nodes that no producer
//! will ring this tick (nodes with no same-tick input), producers ring their consumers, every
//! producer rings the logger, and only the logger — the last to finish a frame, since it waits for
//! everyone's heartbeat — rings the scheduler.
use super::common::{
    alarm, members, start, wait, wall_now_ns, NodeContext, NodeError, JOIN_TIMEOUT,
};
use crate::time::Topology;
use crate::transport::{Publisher, Ringer, Subscriber};
use aeroloop_schemas::{health, Heartbeat, NodeRole, Tick, NODE_ROLES};
use std::time::{Duration, Instant};

/// Whether the scheduler must ring `role` in frame `k` (no producer that runs in `k` will).
#[must_use]
pub fn scheduler_rings(topo: &Topology, role: NodeRole, k: u64) -> bool {
    if !topo.runs(role, k) {
        return false;
    }
    if role == NodeRole::Logger {
        return !members().any(|r| r != NodeRole::Logger && topo.runs(r, k));
    }
    !topo
        .inputs_of(role)
        .any(|l| l.lag == 0 && l.topic.producer().is_some_and(|p| topo.runs(p, k)))
}

/// Progress of the barrier: the last frame each member reported.
#[derive(Debug, Clone, Copy)]
struct Reports {
    done: [Option<u64>; NODE_ROLES.len()],
    state: [u16; NODE_ROLES.len()],
    joined: [bool; NODE_ROLES.len()],
}

impl Reports {
    fn take(&mut self, hb: &Heartbeat) {
        let i = usize::from(hb.header.source).min(NODE_ROLES.len() - 1);
        self.joined[i] = true;
        self.state[i] = hb.state;
        if hb.frame_done != u64::MAX {
            self.done[i] = Some(hb.frame_done);
        }
    }

    fn missing(&self, topo: &Topology, k: u64) -> Vec<NodeRole> {
        members()
            .filter(|r| topo.runs(*r, k) && self.done[*r as usize] != Some(k))
            .collect()
    }

    fn failed(&self) -> Option<NodeRole> {
        members().find(|r| self.state[*r as usize] == health::FAILED)
    }
}

/// Why the barrier failed.
fn names(roles: &[NodeRole]) -> String {
    roles
        .iter()
        .map(|r| r.name())
        .collect::<Vec<_>>()
        .join(", ")
}

/// Runs the scheduler until the end tick has completed.
pub fn run_scheduler(ctx: &NodeContext) -> Result<(), NodeError> {
    let role = NodeRole::Scheduler;
    let transport = start(ctx, role)?;
    let topo = &ctx.topology;
    let doorbell = transport.doorbell(role)?;
    let _alarm = alarm(ctx, role)?;
    let ticks: Publisher<Tick> = transport.publisher(role)?;
    let heartbeats: Vec<Subscriber<Heartbeat>> = members()
        .map(|r| transport.subscriber(r))
        .collect::<Result<_, _>>()?;
    let ringers: Vec<Ringer> = members()
        .map(|r| transport.ringer(r))
        .collect::<Result<_, _>>()?;
    let mut reports = Reports {
        done: [None; 6],
        state: [health::STARTING; 6],
        joined: [false; 6],
    };
    let drain = |reports: &mut Reports| -> Result<(), NodeError> {
        for sub in &heartbeats {
            while let Some(hb) = sub.receive()? {
                reports.take(&hb);
            }
        }
        Ok(())
    };

    // Waits until `missing` names no node, failing fast when a node reports failure.
    let settle = |reports: &mut Reports,
                  frame: Option<u64>,
                  timeout: Duration,
                  missing: &dyn Fn(&Reports) -> Vec<NodeRole>|
     -> Result<(), NodeError> {
        let since = Instant::now();
        loop {
            drain(reports)?;
            if let Some(peer) = reports.failed() {
                return Err(NodeError::PeerFailed { peer, frame });
            }
            let waiting = missing(reports);
            if waiting.is_empty() {
                return Ok(());
            }
            let what = || match frame {
                Some(k) => format!("frame {k} done from {}", names(&waiting)),
                None => format!("nodes to join: {}", names(&waiting)),
            };
            wait(&doorbell, role, since, timeout, &what)?;
        }
    };

    settle(&mut reports, None, JOIN_TIMEOUT.max(ctx.watchdog), &|r| {
        members().filter(|m| !r.joined[*m as usize]).collect()
    })?;
    ticks.update_connections()?;

    for k in 0..=topo.last_frame() {
        let mut tick = topo.tick(k);
        tick.header.publish_wall_ns = wall_now_ns();
        ticks.send(&tick)?;
        for r in &ringers {
            if scheduler_rings(topo, r.target(), k) {
                r.ring()?;
            }
        }
        settle(&mut reports, Some(k), ctx.watchdog, &|r| r.missing(topo, k))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::standard_links;

    #[test]
    fn only_nodes_without_a_running_producer_are_rung() {
        let topo = Topology::new(1000.0, [1, 1, 10, 10, 1, 1], standard_links(), 1.0).unwrap();
        // Frame 10: plant (its input is lagged) is rung; estimator, controller, actuator and logger
        // are rung by their producers.
        let rung = |k| {
            members()
                .filter(|r| scheduler_rings(&topo, *r, k))
                .collect::<Vec<_>>()
        };
        assert_eq!(rung(10), vec![NodeRole::Plant]);
        // Frame 11: controller does not run, so the actuator's command is old: the scheduler rings it.
        assert_eq!(rung(11), vec![NodeRole::Plant, NodeRole::Actuator]);
    }
}
