//! The logger process: writes every sample of every topic, frame by frame, in canonical order.
//!
//! The logger is inside the lockstep barrier: it completes frame k only when it holds tick k and the
//! heartbeat for frame k of every node scheduled in it (each node publishes its heartbeat after its
//! data, so by then all of the frame's samples are in the logger's queues). It then writes the frame
//! through a [`FrameLog`], reports done, and rings the scheduler. It flushes every
//! [`FLUSH_EVERY`] frames and whenever it stops — at the end, on SIGTERM from the launcher, on an
//! error — so a failed run leaves a readable log of every completed frame.
use super::common::{
    alarm, inject_faults, members, patience, receive_tick, send_heartbeat, start, wait,
    wall_now_ns, NodeContext, NodeError,
};
use crate::log::{FrameLog, LogError, LogWriter, Logged};
use crate::node::HeartbeatSource;
use crate::transport::{drain, subscribers, IoError, Subscriber};
use aeroloop_schemas::record::{LogHeader, RecordEncoder};
use aeroloop_schemas::{health, Event, Heartbeat, NodeRole, Tick};
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::path::Path;
use std::time::Instant;

/// Frames between flushes of the log to the kernel.
pub const FLUSH_EVERY: u64 = 64;

/// The nodes whose samples the logger collects (everyone but itself and the scheduler, whose ticks
/// it subscribes to directly).
fn producers() -> impl Iterator<Item = NodeRole> {
    members().filter(|r| *r != NodeRole::Logger)
}

/// Collects every pending heartbeat or event of one subscriber.
fn drain_own<T: Logged + ZeroCopySend>(
    sub: &Subscriber<T>,
    log: &mut FrameLog,
    now: u64,
) -> Result<(), IoError> {
    while let Some(s) = sub.receive()? {
        log.push_own(s, now);
    }
    Ok(())
}

/// Whether frame `k` is complete: every producer scheduled in it has reported it done.
fn complete(log: &FrameLog, tick: &Tick) -> bool {
    let k = tick.header.frame;
    producers().filter(|r| tick.runs(*r)).all(|r| {
        log.heartbeats()
            .iter()
            .any(|(hb, _)| hb.header.source == r as u16 && hb.frame_done == k)
    })
}

/// Runs the logger until the end tick has been written; the log goes to `path`.
pub fn run_logger(ctx: &NodeContext, path: &Path, header: &LogHeader) -> Result<(), NodeError> {
    let role = NodeRole::Logger;
    let transport = start(ctx, role)?;
    inject_faults(ctx, role, 0.0, true)?;
    let mut writer = LogWriter::create(path, header).map_err(LogError::from)?;
    let result = (|| {
        let doorbell = transport.doorbell(role)?;
        let _alarm = alarm(ctx, role)?;
        let ticks = transport.subscriber::<Tick>(NodeRole::Scheduler)?;
        let data = subscribers(&transport, |_| true)?;
        let heartbeats: Vec<Subscriber<Heartbeat>> = producers()
            .map(|r| transport.subscriber(r))
            .collect::<Result<_, _>>()?;
        let events: Vec<Subscriber<Event>> = producers()
            .map(|r| transport.subscriber(r))
            .collect::<Result<_, _>>()?;
        let my_heartbeat = transport.publisher::<Heartbeat>(role)?;
        let scheduler = transport.ringer(NodeRole::Scheduler)?;

        let mut beats = HeartbeatSource::default();
        let mut frame_log = FrameLog::new();
        let mut enc = RecordEncoder::with_capacity(64 * 1024);
        let starting = beats.beat(role, health::STARTING, u64::MAX, 0);
        frame_log.push_own(starting, wall_now_ns());
        send_heartbeat(&my_heartbeat, starting)?;
        scheduler.ring()?;
        let mut pending: Option<Tick> = None;
        let mut since = Instant::now();
        let mut started = false;
        loop {
            let had_tick = pending.is_some();
            receive_tick(&ticks, role, &mut pending)?;
            if let (false, Some(t)) = (had_tick, pending) {
                since = Instant::now();
                frame_log.push_own(t, wall_now_ns());
                if !started {
                    my_heartbeat.update_connections()?;
                    started = true;
                }
            }
            let now = wall_now_ns();
            for sub in &heartbeats {
                drain_own(sub, &mut frame_log, now)?;
            }
            if let Some(tick) = pending.filter(|t| complete(&frame_log, t)) {
                // Every node publishes its data and events before its heartbeat, so once the
                // heartbeats are in, so is everything of the frame. Drained in the other order, a
                // sample published between the two drains would slip into the next frame.
                drain(&data, &mut frame_log.received_at(now))?;
                for sub in &events {
                    drain_own(sub, &mut frame_log, now)?;
                }
                let k = tick.header.frame;
                inject_faults(ctx, role, tick.header.sample_time_ns as f64 * 1e-9, false)?;
                let state = if tick.is_end() {
                    health::FINISHED
                } else {
                    health::RUNNING
                };
                let hb = beats.beat(role, state, k, tick.header.sample_time_ns);
                frame_log.push_own(hb, now);
                frame_log.encode(&mut enc);
                writer.append(enc.bytes()).map_err(LogError::from)?;
                enc.clear();
                if k % FLUSH_EVERY == 0 {
                    writer.flush().map_err(LogError::from)?;
                }
                send_heartbeat(&my_heartbeat, hb)?;
                scheduler.ring()?;
                pending = None;
                since = Instant::now();
                if tick.is_end() {
                    return Ok(());
                }
                continue;
            }
            if !started {
                my_heartbeat.update_connections()?;
            }
            let what = || match pending {
                Some(t) => format!("heartbeats of frame {}", t.header.frame),
                None => "the next tick".to_string(),
            };
            wait(&doorbell, role, since, patience(ctx, started), &what)?;
        }
    })();
    // Whatever happened, keep every completed frame.
    let closed = writer
        .finish()
        .map_err(|e| NodeError::Log(LogError::from(e)));
    result.and(closed)
}
