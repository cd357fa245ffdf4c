//! The logger process: writes every sample of every topic, frame by frame, in canonical order.
//!
//! The logger is outside the lockstep chain, with a window of `log_window` frames: it files every
//! sample it receives under the frame stamped in its header ([`FrameWindow`]), and writes frame k
//! once it holds tick k and the heartbeat for frame k of every node scheduled in it (each node
//! publishes its heartbeat after its data, so by then all of the frame's samples are in the
//! logger's queues). It is rung by the scheduler when the window is full and at the end; it then
//! writes every complete frame, flushes them to the OS, and only then reports the newest one done
//! and rings the scheduler — so a frame acknowledged to the scheduler survives a SIGKILL of the
//! logger. Whenever it stops — at the end, on SIGTERM from the launcher, on an error — it writes
//! every complete frame it holds and flushes, so a failed run leaves a readable log of them;
//! stopped by the launcher, it ends the log with the launcher's verdict — the node blamed and how
//! it ended — as its last record ([`event_code::GROUP_STOPPED`], filed under the last frame
//! written), so the log itself says why the run stopped.
//!
//! A logger restarted in real time (`[nodes.logger] on_failure = "restart"`) writes a new segment
//! of the same log ([`segment_path`]) from the first tick it receives, and says
//! `node_restarted` in its first frame; the frames while no logger ran are not in the log, and
//! the reader reads the segments as one run.
//!
//! A log that cannot be written (the disk full) stops a lockstep run, the cause named. In real
//! time the loop flies on: the frames that cannot be written are counted and dropped whole (a
//! frame is appended entirely or not at all), what is buffered is retried, and the first frame
//! written again says how many were not (`log_frames_not_written`).
use super::clock::monotonic_ns;
use super::common::{
    alarm, busy_for_us, inject_faults, log_window_frames, members, patience, raise_profile,
    read_verdict, send_heartbeat, start, wait, NodeContext, NodeError,
};
use crate::log::{segment_path, FrameLog, FrameWindow, LogError, LogWriter, Logged};
use crate::node::HeartbeatSource;
use crate::scenario::{LogDurability, RunMode};
use crate::transport::{drain, subscribers, IoError, Publisher, Ringer, Subscriber, Subscribing};
use aeroloop_schemas::record::{LogHeader, RecordEncoder};
use aeroloop_schemas::{
    event_code, health, severity, Event, Heartbeat, NodeRole, PerTopic, Tick, Topic, Validate,
    NODE_ROLES,
};
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use std::collections::VecDeque;
use std::path::Path;
use std::time::Instant;

/// The nodes whose samples the logger collects (everyone but itself and the scheduler, whose ticks
/// it subscribes to directly).
fn producers() -> impl Iterator<Item = NodeRole> {
    members().filter(|r| *r != NodeRole::Logger)
}

/// Files every pending heartbeat or event of one subscriber under its frame.
fn drain_own<T: Logged + ZeroCopySend>(
    sub: &Subscriber<T>,
    window: &mut FrameWindow,
    now: u64,
) -> Result<(), IoError> {
    while let Some(s) = sub.receive()? {
        window.push_own(s, now);
    }
    Ok(())
}

/// Whether the frame `log` holds is complete: every producer scheduled in `tick` has reported it
/// done, or (real time) has reported a later frame done — it skipped this one and will never
/// report it.
fn complete(log: &FrameLog, tick: &Tick, latest_done: &[Option<u64>; NODE_ROLES.len()]) -> bool {
    let k = tick.header.frame;
    producers().filter(|r| tick.runs(*r)).all(|r| {
        latest_done[r as usize].is_some_and(|d| d > k)
            || log
                .heartbeats()
                .iter()
                .any(|(hb, _)| hb.header.source == r as u16 && hb.frame_done == k)
    })
}

/// The logger's ports.
struct Ports {
    ticks: Subscriber<Tick>,
    data: PerTopic<Subscribing>,
    heartbeats: Vec<Subscriber<Heartbeat>>,
    events: Vec<Subscriber<Event>>,
    heartbeat: Publisher<Heartbeat>,
    scheduler: Ringer,
}

/// The logger's state between wake-ups.
struct Logger<'a> {
    ctx: &'a NodeContext,
    writer: LogWriter,
    window: FrameWindow,
    /// Ticks received and not yet written, in frame order.
    ticks: VecDeque<Tick>,
    beats: HeartbeatSource,
    enc: RecordEncoder,
    /// The newest heartbeat written but not yet reported to the scheduler.
    unreported: Option<Heartbeat>,
    /// The newest frame each producer has reported done.
    latest_done: [Option<u64>; NODE_ROLES.len()],
    /// Samples the window could not file, per topic, already written to the log as events.
    lost_logged: [u64; Topic::ALL.len() + 1],
    /// Records the encoder could not encode, already written to the log as an event.
    unencoded_logged: u64,
    /// A restarted logger: its restart count, said in the first frame it writes.
    restart_event: Option<u32>,
    /// Real time: frames that could not be written (the disk full), and how many of them a
    /// written frame has said so far.
    not_written: u64,
    not_written_said: u64,
}

/// What one pass over the queues came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Pass {
    /// Nothing new was received.
    Idle,
    /// Samples arrived (or frames were written); the end frame is not written yet.
    Progress,
    /// The end frame is written.
    Finished,
}

impl Logger<'_> {
    /// Reads every queue, files what arrived, and writes every frame that is complete.
    ///
    /// In real time nothing waits for the logger: a tick beyond the window makes it write its
    /// oldest frames as they are (samples that come later for them are counted lost), and ticks
    /// the scheduler skipped move the window on.
    fn pass(&mut self, p: &Ports) -> Result<Pass, NodeError> {
        let role = NodeRole::Logger;
        let realtime = self.ctx.mode == RunMode::Realtime;
        let now = monotonic_ns();
        let mut progress = false;
        while let Some(t) = p.ticks.receive()? {
            t.validate()
                .map_err(|error| NodeError::BadTick { node: role, error })?;
            progress = true;
            if self.ticks.is_empty() && t.header.frame > self.window.next() {
                // Every tick before it is written and the frames between were never issued
                // (idle, or skipped in real time): nothing of theirs can come.
                self.window.skip_to(t.header.frame);
            }
            if realtime {
                while t.header.frame >= self.window.next() + self.window.width() {
                    if self.ticks.is_empty() {
                        // Not even their ticks reached the logger (its queue overflowed while it
                        // was stalled): move the window on; what was filed there is lost.
                        self.window
                            .skip_to(t.header.frame + 1 - self.window.width());
                        break;
                    }
                    if self.write_front(now)? {
                        return Ok(Pass::Finished);
                    }
                }
            }
            self.window.push_own(t, now);
            self.ticks.push_back(t);
        }
        for (sub, from) in p.heartbeats.iter().zip(producers()) {
            while let Some(hb) = sub.receive()? {
                // The sender is the port's; a heartbeat naming another, or invalid, is not filed.
                if hb.validate().is_err() || hb.header.source != from as u16 {
                    eprintln!(
                        "aeroloop logger: a heartbeat on {from}'s port was refused (invalid, or naming source {})",
                        hb.header.source
                    );
                    continue;
                }
                if hb.frame_done != u64::MAX {
                    self.latest_done[from as usize] = Some(hb.frame_done);
                }
                self.window.push_own(hb, now);
            }
        }
        // Every node publishes its data and events before its heartbeat: the frames the
        // heartbeats drained above complete have all their samples in the queues now. Drained in
        // the other order, a frame could be written before its last samples were read.
        drain(&p.data, &mut self.window.received_at(now))?;
        for sub in &p.events {
            drain_own(sub, &mut self.window, now)?;
        }
        while let Some(tick) = self.ticks.front().copied() {
            let k = tick.header.frame;
            if k > self.window.next() {
                // The frames before it were never issued.
                self.window.skip_to(k);
            }
            if k != self.window.next()
                || !complete(self.window.next_frame(), &tick, &self.latest_done)
            {
                break;
            }
            progress = true;
            if self.write_front(now)? {
                return Ok(Pass::Finished);
            }
        }
        Ok(if progress { Pass::Progress } else { Pass::Idle })
    }

    /// Writes the frame of the oldest tick held, as it is; true when that was the end frame.
    fn write_front(&mut self, now: u64) -> Result<bool, NodeError> {
        let role = NodeRole::Logger;
        let Some(tick) = self.ticks.pop_front() else {
            return Ok(false);
        };
        let k = tick.header.frame;
        if k > self.window.next() {
            self.window.skip_to(k);
        }
        let slow_us = inject_faults(
            self.ctx,
            role,
            k,
            tick.header.sample_time_ns as f64 * 1e-9,
            false,
        )?;
        busy_for_us(slow_us);
        // What could not be filed so far goes into the log as events, with this frame — in
        // lockstep with the end frame only: when a lost sample is drained depends on how far the
        // loop had run (a damaged frame number, far ahead), and the frame its event lands in
        // must not, or two runs of one scenario would differ.
        let say_losses = self.ctx.mode == RunMode::Realtime || tick.is_end();
        for topic in Topic::ALL.into_iter().filter(|_| say_losses) {
            let (i, n) = (topic as usize, self.window.lost_of(topic));
            if n > self.lost_logged[i] {
                let e = Event::new(
                    severity::WARNING,
                    event_code::LOG_SAMPLES_LOST,
                    (n - self.lost_logged[i]) as f64,
                    topic.name(),
                );
                let e = self.beats.event(role, e, k, tick.header.sample_time_ns);
                self.lost_logged[i] = n;
                self.window.push_own(e, now);
            }
        }
        if let Some(n) = self.restart_event.take() {
            let e = Event::new(
                severity::WARNING,
                event_code::NODE_RESTARTED,
                f64::from(n),
                "restarted: new log segment",
            );
            let e = self.beats.event(role, e, k, tick.header.sample_time_ns);
            self.window.push_own(e, now);
        }
        if self.not_written > self.not_written_said {
            let e = Event::new(
                severity::ERROR,
                event_code::LOG_FRAMES_NOT_WRITTEN,
                (self.not_written - self.not_written_said) as f64,
                "log not writable: frames lost",
            );
            let e = self.beats.event(role, e, k, tick.header.sample_time_ns);
            self.window.push_own(e, now);
        }
        // Records of earlier frames the encoder could not encode are said in this one.
        let unencoded = self.enc.unencoded();
        if unencoded > self.unencoded_logged {
            let e = Event::new(
                severity::WARNING,
                event_code::LOG_SAMPLES_LOST,
                (unencoded - self.unencoded_logged) as f64,
                "records not encodable",
            );
            let e = self.beats.event(role, e, k, tick.header.sample_time_ns);
            self.unencoded_logged = unencoded;
            self.window.push_own(e, now);
        }
        let state = if tick.is_end() {
            health::FINISHED
        } else {
            health::RUNNING
        };
        let hb = self.beats.beat(role, state, k, tick.header.sample_time_ns);
        self.window.push_own(hb, now);
        self.window.encode_next(&mut self.enc);
        if tick.is_end() && self.enc.unencoded() > self.unencoded_logged {
            eprintln!(
                "aeroloop logger: {} record(s) of the last frame could not be encoded",
                self.enc.unencoded() - self.unencoded_logged
            );
        }
        let said = self.not_written;
        match self.writer.append(self.enc.bytes()) {
            Ok(()) => self.not_written_said = said,
            Err(e) if self.ctx.mode == RunMode::Realtime => {
                // The loop does not wait for the log: this frame is not in it, and is said by
                // the next one written.
                if self.not_written == self.not_written_said {
                    let mut why = e.to_string();
                    let mut source = std::error::Error::source(&e);
                    while let Some(s) = source {
                        why = format!("{why}: {s}");
                        source = s.source();
                    }
                    eprintln!("aeroloop logger: {why}: frames are dropped until it can be written");
                }
                self.not_written += 1;
            }
            Err(e) => return Err(LogError::from(e).into()),
        }
        self.enc.clear();
        self.unreported = Some(hb);
        Ok(tick.is_end())
    }

    /// Makes every written frame durable (handed to the OS, or synced to the disk with
    /// `log_durability = "synced"`), then reports the newest done and rings the scheduler.
    fn report(&mut self, p: &Ports) -> Result<(), NodeError> {
        if let Some(hb) = self.unreported.take() {
            let flushed = match self.ctx.log_durability {
                LogDurability::Flushed => self.writer.flush(),
                LogDurability::Synced => self.writer.sync(),
            };
            match flushed {
                Ok(()) => {}
                // Real time: what is buffered stays buffered and is retried with the next frame.
                Err(_) if self.ctx.mode == RunMode::Realtime => {}
                Err(e) => return Err(LogError::from(e).into()),
            }
            send_heartbeat(&p.heartbeat, hb)?;
            p.scheduler.ring()?;
        }
        Ok(())
    }

    /// The launcher's verdict, when it stopped the group: one event record of the logger's,
    /// filed under the last frame written (frame 0 if none; after that frame's own records, so the log stays in
    /// canonical order), written and flushed. Best effort: a log that cannot take it keeps what
    /// it has, and the launcher says the same on its own output.
    fn say_verdict(&mut self) {
        let Some((blamed, cause)) = read_verdict() else {
            return;
        };
        // Frame 0 when none was written (a node that failed at start-up).
        let last = self.window.next().saturating_sub(1);
        let t = self.ctx.topology.time_ns(last);
        let e = Event::new(
            severity::ERROR,
            event_code::GROUP_STOPPED,
            blamed.map_or(-1.0, |r| f64::from(r as u16)),
            &cause,
        );
        let e = self.beats.event(NodeRole::Logger, e, last, t);
        self.enc.clear();
        self.enc.push_sample(&e, monotonic_ns());
        if self.writer.append(self.enc.bytes()).is_err() || self.writer.flush().is_err() {
            eprintln!("aeroloop logger: the launcher's verdict could not be logged: {cause}");
        }
        self.enc.clear();
    }

    /// Warns of samples the window could not file (none in a healthy lockstep run).
    fn warn_lost(&self) {
        let lost: Vec<String> = self
            .window
            .lost()
            .map(|(topic, n)| format!("{topic} {n}"))
            .collect();
        if !lost.is_empty() {
            eprintln!(
                "aeroloop logger: samples outside the log window, not written: {}",
                lost.join(", ")
            );
        }
    }
}

/// Runs the logger until the end tick has been written; the log goes to `path`.
pub fn run_logger(ctx: &NodeContext, path: &Path, header: &LogHeader) -> Result<(), NodeError> {
    let role = NodeRole::Logger;
    let transport = start(ctx, role)?;
    inject_faults(ctx, role, 0, 0.0, true)?;
    let path = segment_path(path, ctx.incarnation);
    let writer = LogWriter::create(&path, header).map_err(LogError::from)?;
    let mut logger = Logger {
        ctx,
        writer,
        window: FrameWindow::new(log_window_frames(&ctx.topology, ctx.log_window) as usize),
        ticks: VecDeque::with_capacity(ctx.log_window as usize + 2),
        beats: HeartbeatSource::restarted(ctx.incarnation),
        enc: RecordEncoder::with_capacity(64 * 1024),
        unreported: None,
        latest_done: [None; NODE_ROLES.len()],
        lost_logged: [0; Topic::ALL.len() + 1],
        unencoded_logged: 0,
        restart_event: (ctx.incarnation > 0).then_some(ctx.incarnation),
        not_written: 0,
        not_written_said: 0,
    };
    let result = (|| {
        let doorbell = transport.doorbell(role)?;
        let _alarm = alarm(ctx, role)?;
        // Memory lock only: validation refuses a priority for the logger.
        raise_profile(ctx, role)?;
        let ports = Ports {
            ticks: transport.subscriber::<Tick>(NodeRole::Scheduler)?,
            data: subscribers(&transport, |_| true)?,
            heartbeats: producers()
                .map(|r| transport.subscriber(r))
                .collect::<Result<_, _>>()?,
            // The scheduler's events too (liveness); its ticks come on their own port.
            events: producers()
                .chain([NodeRole::Scheduler])
                .map(|r| transport.subscriber(r))
                .collect::<Result<_, _>>()?,
            heartbeat: transport.publisher::<Heartbeat>(role)?,
            scheduler: transport.ringer(NodeRole::Scheduler)?,
        };
        let starting = logger.beats.beat(role, health::STARTING, u64::MAX, 0);
        if ctx.incarnation == 0 {
            // Frame 0's: a restarted logger's segment starts at the first tick it receives.
            logger.window.push_own(starting, monotonic_ns());
        }
        send_heartbeat(&ports.heartbeat, starting)?;
        ports.scheduler.ring()?;
        let mut since = Instant::now();
        let mut started = false;
        // Lockstep: the logger files samples only when the scheduler rings it — the loop then
        // waits for it, so every tick whose samples are in the queues is in the queues too (a
        // sample is filed under a tick it has seen: a damaged frame number cannot move the
        // window). An alarm ring only looks whether ticks are coming, for the watchdog.
        let lockstep = ctx.mode == RunMode::Lockstep;
        let mut rung = true;
        loop {
            let pass = if rung || !lockstep {
                logger.pass(&ports)?
            } else if ports.ticks.has_pending() {
                Pass::Progress
            } else {
                Pass::Idle
            };
            if !started && !logger.ticks.is_empty() {
                ports.heartbeat.update_connections()?;
                started = true;
            }
            logger.report(&ports)?;
            super::memory::observe_frame(logger.window.next());
            match pass {
                Pass::Finished => return Ok(()),
                Pass::Progress => since = Instant::now(),
                Pass::Idle => {}
            }
            if !started {
                ports.heartbeat.update_connections()?;
            }
            let next = logger.window.next();
            let what = || format!("heartbeats of frame {next}");
            let rings = wait(&doorbell, role, since, patience(ctx, started), &what);
            if let Ok(r) = &rings {
                rung = r.turns > 0;
            }
            if let Err(e) = rings {
                // Stopping: keep every frame that is complete.
                if matches!(e, NodeError::Terminated(_)) {
                    logger.pass(&ports)?;
                    if ctx.mode == RunMode::Realtime {
                        // Real time: nothing more will come for the frames held (the group is
                        // stopping); they are written as they are, as the window would have.
                        while !logger.ticks.is_empty() {
                            if logger.write_front(monotonic_ns())? {
                                break;
                            }
                        }
                    }
                    logger.report(&ports)?;
                    logger.say_verdict();
                }
                return Err(e);
            }
        }
    })();
    logger.warn_lost();
    // Whatever happened, keep every completed frame.
    let closed = logger
        .writer
        .finish()
        .map_err(|e| NodeError::Log(LogError::from(e)));
    result.and(closed)
}
