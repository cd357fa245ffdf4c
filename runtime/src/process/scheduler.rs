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
use super::common::{
    alarm, members, start, wait, wall_now_ns, NodeContext, NodeError, JOIN_TIMEOUT,
};
use crate::time::Topology;
use crate::transport::{Publisher, Ringer, Subscriber};
use aeroloop_schemas::{health, Heartbeat, NodeRole, Tick, NODE_ROLES};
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
    fn take(&mut self, hb: &Heartbeat) {
        let i = usize::from(hb.header.source).min(NODE_ROLES.len() - 1);
        self.joined[i] = true;
        self.state[i] = hb.state;
        if hb.frame_done != u64::MAX {
            self.done[i] = Some(hb.frame_done);
        }
    }

    /// The step-core nodes scheduled in frame `k` that have not reported it done.
    fn missing(&self, topo: &Topology, k: u64) -> Vec<NodeRole> {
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
    let ring = |role: NodeRole| -> Result<(), NodeError> {
        match ringers.iter().find(|r| r.target() == role) {
            Some(r) => Ok(r.ring()?),
            None => Ok(()),
        }
    };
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

    let window = ctx.log_window;
    let logged = |k: u64| {
        move |r: &Reports| -> Vec<NodeRole> {
            if window_open(k, r.next_unlogged(), window) {
                Vec::new()
            } else {
                vec![NodeRole::Logger]
            }
        }
    };
    for k in 0..=topo.last_frame() {
        if !window_open(k, reports.next_unlogged(), window) {
            // The window is full: the logger writes what it holds, then rings back.
            ring(NodeRole::Logger)?;
            settle(
                &mut reports,
                Some(k.saturating_sub(u64::from(window))),
                ctx.watchdog,
                &logged(k),
            )?;
        }
        let mut tick = topo.tick(k);
        tick.header.publish_wall_ns = wall_now_ns();
        ticks.send(&tick)?;
        if let Some(first) = topo.chain(k).next() {
            ring(first)?;
        }
        settle(&mut reports, Some(k), ctx.watchdog, &|r| r.missing(topo, k))?;
    }
    // Every frame is stepped: the run ends when the logger has written the last one.
    let last = topo.last_frame();
    ring(NodeRole::Logger)?;
    settle(&mut reports, Some(last), ctx.watchdog, &|r| {
        if r.next_unlogged() > last {
            Vec::new()
        } else {
            vec![NodeRole::Logger]
        }
    })?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
