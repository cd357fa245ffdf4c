//! What a log says about its run, in a few numbers: duration, sample counts, sequence gaps,
//! tracking error, control effort, events, and how the file ends.
//!
//! The summary is computed in one streaming pass ([`SummaryBuilder`]) so that it works on logs of
//! any length and can also be fed in process (tests, the in-process mode) without a file.
use super::network::{self, LinkNetwork, NetworkBuilder};
use super::reader::{Damage, LogReadError, LogReader, TailState};
use super::signals::source_name;
use aeroloop_schemas::record::{LogHeader, Record};
use aeroloop_schemas::{event_code, severity, Heartbeat, NodeRole, Topic};
use hdrhistogram::Histogram;
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

/// How many gaps per stream the summary lists (all are counted).
pub const FIRST_GAPS: usize = 5;
/// The early window of [`Tracking::rms_e_first_10s`], in nanoseconds of sample time.
const EARLY_WINDOW_NS: i64 = 10_000_000_000;

/// Samples of one topic.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct TopicCount {
    /// Topic name.
    pub topic: String,
    /// Samples in the log.
    pub samples: u64,
}

/// Samples from one source (for topics every node publishes).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SourceCount {
    /// Source node name (`#n` for an unknown id).
    pub source: String,
    /// Samples in the log.
    pub samples: u64,
}

/// One break in a stream's sequence numbers: `next` followed `after` instead of `after + 1`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Gap {
    /// The sequence number before the break (`None`: the stream's first sample written is not
    /// its first, 0).
    pub after: Option<u64>,
    /// The sequence number after it.
    pub next: u64,
    /// Why, as far as the log says (see [`gap_cause`]).
    pub cause: String,
}

/// The cause of a stream's break between two segments of the log.
pub const SEGMENT_BREAK: &str =
    "not logged: between log segments (the logger was lost and restarted)";

/// Why a stream's sequence broke, from what the log itself says: a repeat or a step back is the
/// producer's (a corrupted or stale sample); ticks the scheduler skipped to catch up; samples the
/// logger could not file (its `log_samples_lost` events name the topic); the start of the stream
/// not written; a sequence that starts again at 0 from a producer that says it was restarted
/// (`restarted`: a `node_restarted` event of it); frames the logger could not write (`unwritten`:
/// a `log_frames_not_written` event, the disk full); otherwise samples never received — a full
/// queue dropped them.
#[must_use]
pub fn gap_cause(
    gap_after: Option<u64>,
    next: u64,
    topic: &str,
    skipped: bool,
    lost: bool,
    restarted: bool,
    unwritten: bool,
) -> String {
    match gap_after {
        None => "the stream's first samples are not in the log".into(),
        Some(_) if next == 0 && restarted => {
            "the producer was restarted (node_restarted): its sequence starts again".into()
        }
        Some(a) if next <= a => "sequence repeated or went back: sent so by the producer".into(),
        Some(_) if unwritten => {
            "not written: the log could not be written then (log_frames_not_written)".into()
        }
        Some(_) if topic == "tick" && skipped => {
            "ticks the scheduler skipped to catch up (real time)".into()
        }
        Some(_) if lost => "the logger could not file them (log_samples_lost)".into(),
        Some(_) => "never received: a full queue dropped them, or the producer did not send".into(),
    }
}

/// One fault or response in the log, in log order ([`Summary::faults`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaultLine {
    /// Simulated time, s.
    pub t_s: f64,
    /// Frame.
    pub frame: u64,
    /// Who raised it.
    pub source: String,
    /// The event's name.
    pub name: String,
    /// `info`, `warning` or `error`.
    pub severity: String,
    /// Its value (what it means depends on the event).
    pub value: f64,
    /// Its text.
    pub text: String,
}

/// How many faults and responses the summary lists: the first half and the last half of them
/// (how it began and how it ended — a group stopped by a declared failure after a storm of
/// warnings still shows the failure); those between are counted.
pub const MAX_FAULT_LINES: usize = 200;

/// The samples of one (topic, source) stream and the breaks in its sequence numbers.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct StreamStats {
    /// Topic name.
    pub topic: String,
    /// Source node name.
    pub source: String,
    /// Samples in the log.
    pub samples: u64,
    /// First sequence number.
    pub first_seq: u64,
    /// Last sequence number.
    pub last_seq: u64,
    /// Breaks: consecutive samples whose sequence numbers do not differ by exactly one
    /// (a repeat or a step back counts too).
    pub gaps: u64,
    /// Sequence numbers skipped over by forward breaks.
    pub missing: u64,
    /// The first [`FIRST_GAPS`] breaks.
    pub first_gaps: Vec<Gap>,
}

/// Tracking error (from controller telemetry) and control effort (from actuator commands).
/// `None` where the log has no sample to compute a value from.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tracking {
    /// Controller telemetry samples.
    pub telemetry_samples: u64,
    /// Error entries `e[i]`, `i < len`, over all telemetry samples.
    pub e_entries: u64,
    /// Root mean square over every error entry of every telemetry sample.
    pub rms_e: Option<f64>,
    /// The same over telemetry samples whose sample time is below 10 s (the transient).
    pub rms_e_first_10s: Option<f64>,
    /// Largest `|e[i]|`.
    pub max_abs_e: Option<f64>,
    /// Actuator command samples.
    pub command_samples: u64,
    /// Largest `|u_c[i]|` over every command.
    pub max_abs_u_c: Option<f64>,
    /// Total variation Σ_k Σ_i |u_c,i(k) − u_c,i(k−1)| over consecutive commands (entries present in
    /// both); 0 with fewer than two commands.
    pub control_tv: f64,
}

/// Percentiles of a measured time, from every sample (nothing filtered out), µs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Percentiles {
    /// Samples.
    pub count: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Percentiles {
    fn of(h: &Histogram<u64>) -> Option<Self> {
        let us = |ns: u64| ns as f64 / 1000.0;
        (!h.is_empty()).then(|| Percentiles {
            count: h.len(),
            p50_us: us(h.value_at_quantile(0.5)),
            p90_us: us(h.value_at_quantile(0.9)),
            p99_us: us(h.value_at_quantile(0.99)),
            p999_us: us(h.value_at_quantile(0.999)),
            max_us: us(h.max()),
        })
    }
}

/// How one node kept its frames: its execution times, and in real time its overruns, skipped
/// frames and late inputs (the counts of its last heartbeat).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NodeTiming {
    /// The node.
    pub source: String,
    /// Execution time per step (from the heartbeats' wall-clock records).
    pub exec: Option<Percentiles>,
    /// Frames that ended after their deadline, or started after it.
    pub overruns: u64,
    /// Scheduled frames never stepped.
    pub frames_skipped: u64,
    /// Frames stepped at the deadline with an input missing.
    pub late_inputs: u64,
}

/// One link's hop latency: the producer's publish stamp to the consumer's own receive stamp.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkHop {
    /// The link's topic.
    pub topic: String,
    /// The link's consumer (the logger for every topic it records).
    pub consumer: String,
    /// Publish to the consumer's receive, every sample it stepped with (the logger: every sample
    /// it recorded).
    pub hop: Percentiles,
}

/// How the run kept its frames.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameKeeping {
    /// Real time: how late each tick went out after it was due (publish − due), from every tick.
    pub release_jitter: Option<Percentiles>,
    /// Real time: ticks the scheduler never released (it skipped them to catch up).
    pub ticks_skipped: u64,
    /// Ticks released but missing from the log (the logger fell behind): the tick stream's
    /// missing sequence numbers less the skipped ticks.
    pub ticks_not_logged: u64,
    /// End to end, the plant's sensor sample of a frame to the controller's command of the same
    /// frame (publish to publish; frames where both ran).
    pub sensors_to_command: Option<Percentiles>,
    /// The plant's sensor sample of a frame to the actuator's surface positions of the same frame.
    pub sensors_to_surfaces: Option<Percentiles>,
    /// Per link (topic as seen by one consumer), in topic then consumer order: the hop latency
    /// from the producer's publish stamp to the consumer's receive stamp (multi-process runs).
    pub links: Vec<LinkHop>,
    /// Per node, in role order.
    pub nodes: Vec<NodeTiming>,
}

/// Events of one code.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct EventCount {
    /// The event code.
    pub code: u32,
    /// Its name (`code n` when unknown).
    pub name: String,
    /// Events in the log.
    pub count: u64,
}

/// The summary of one log. Serialize it with `serde_json` for `--json`; print
/// [`Summary::render_table`] for people.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// The scenario file's path as given to the run.
    pub scenario_path: String,
    /// The run's seed.
    pub seed: u64,
    /// The run id.
    pub run_id: String,
    /// "lockstep", "realtime" or "in-process".
    pub mode: String,
    /// Host the run was made on.
    pub host: String,
    /// aeroloop version of the writer.
    pub aeroloop_version: String,
    /// Sample time of the last tick, seconds (0 without ticks).
    pub duration_s: f64,
    /// Ticks in the log.
    pub ticks: u64,
    /// Ticks never issued because nothing would have happened at them: no node ran and no
    /// modelled link delivered or lost a frame (a base rate finer than every node's).
    pub ticks_idle: u64,
    /// Sample records (wall-clock records not counted).
    pub sample_records: u64,
    /// Wall-clock records.
    pub wall_clock_records: u64,
    /// Samples per topic, every topic listed, in canonical order.
    pub samples: Vec<TopicCount>,
    /// Heartbeats per source.
    pub heartbeats: Vec<SourceCount>,
    /// Events per source.
    pub events_by_source: Vec<SourceCount>,
    /// Every (topic, source) stream with its sequence breaks.
    pub streams: Vec<StreamStats>,
    /// Tracking error and control effort.
    pub tracking: Tracking,
    /// Events per code.
    pub events: Vec<EventCount>,
    /// Every fault and response — each event of warning or error severity, and the liveness and
    /// safe-state returns — in log order, at most [`MAX_FAULT_LINES`]: the first half and the
    /// last half of them.
    pub faults: Vec<FaultLine>,
    /// Faults and responses between the two halves, counted, not listed: they were after
    /// `faults[MAX_FAULT_LINES / 2 - 1]`.
    pub faults_not_listed: u64,
    /// How the frames were kept (execution times; in real time jitter and overruns).
    pub frames: FrameKeeping,
    /// What the network did, per link with a model (`[[link]]`), from the ticks' link tables;
    /// empty without models.
    pub network: Vec<LinkNetwork>,
    /// How the log ends.
    pub tail: TailState,
    /// Records skipped in the middle of the log.
    pub damaged: Vec<Damage>,
    /// The log's segments, in order (one unless its logger was restarted mid-run:
    /// [`crate::log::segment_path`]); empty when the summary was not built from a file.
    pub segments: Vec<SegmentSummary>,
}

/// One segment of a log: its file, the frames of its first and last tick, how it ends.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SegmentSummary {
    /// The segment's file.
    pub path: String,
    /// The frame of its first tick record.
    pub first_frame: Option<u64>,
    /// The frame of its last tick record.
    pub last_frame: Option<u64>,
    /// How it ends (torn where its logger was lost while writing, or clean).
    pub tail: TailState,
}

fn topic_name(id: u16) -> String {
    Topic::from_id(id).map_or_else(|| format!("#{id}"), |t| t.name().to_string())
}

fn event_name(code: u32) -> String {
    match code {
        event_code::INPUT_REJECTED => "input_rejected".into(),
        event_code::INPUT_HELD => "input_held".into(),
        event_code::ADAPTATION_OFF => "adaptation_off".into(),
        event_code::ADAPTATION_ON => "adaptation_on".into(),
        event_code::OUTPUT_NON_FINITE => "output_non_finite".into(),
        event_code::MODEL_ILL_CONDITIONED => "model_ill_conditioned".into(),
        event_code::MODEL_UNSTABLE => "model_unstable".into(),
        event_code::REDESIGN_REFUSED => "redesign_refused".into(),
        event_code::INPUT_LOST => "input_lost".into(),
        event_code::OVERRUN => "overrun".into(),
        event_code::LOG_SAMPLES_LOST => "log_samples_lost".into(),
        event_code::RATE_CHANGED => "rate_changed".into(),
        event_code::EVENTS_DROPPED => "events_dropped".into(),
        event_code::SAFE_STATE => "safe_state".into(),
        event_code::COMMAND_RESTORED => "command_restored".into(),
        event_code::NODE_LATE => "node_late".into(),
        event_code::NODE_BACK => "node_back".into(),
        event_code::NODE_DECLARED_FAILED => "node_declared_failed".into(),
        event_code::INPUT_STALE => "input_stale".into(),
        event_code::INPUT_FRESH => "input_fresh".into(),
        event_code::NODE_RESTARTED => "node_restarted".into(),
        event_code::BACKUP_LAW => "backup_law".into(),
        event_code::FAULT_INJECTED => "fault_injected".into(),
        event_code::LOG_FRAMES_NOT_WRITTEN => "log_frames_not_written".into(),
        event_code::NODE_DEGRADED => "node_degraded".into(),
        event_code::RAW_MEASUREMENTS => "raw_measurements".into(),
        event_code::PART_FAULT => "part_fault".into(),
        event_code::NODE_GONE => "node_gone".into(),
        event_code::GROUP_STOPPED => "group_stopped".into(),
        other => format!("code {other}"),
    }
}

#[derive(Debug, Default)]
struct Stream {
    samples: u64,
    first: u64,
    last: u64,
    gaps: u64,
    missing: u64,
    first_gaps: Vec<Gap>,
    /// The log segment of its last sample.
    segment: u32,
}

/// Builds a [`Summary`] one record at a time.
#[derive(Debug)]
pub struct SummaryBuilder {
    header: LogHeader,
    last_tick_ns: i64,
    ticks: u64,
    ticks_idle: u64,
    sample_records: u64,
    wall_clock_records: u64,
    per_topic: BTreeMap<u16, u64>,
    heartbeats: BTreeMap<u16, u64>,
    events_by_source: BTreeMap<u16, u64>,
    streams: BTreeMap<(u16, u16), Stream>,
    events: BTreeMap<u32, u64>,
    /// The first half of the faults and responses, then the newest of the rest.
    faults: Vec<FaultLine>,
    faults_tail: std::collections::VecDeque<FaultLine>,
    faults_not_listed: u64,
    /// Topics the logger said it could not file samples of.
    lost_topics: std::collections::BTreeSet<String>,
    /// The log segment the records pushed now come from ([`SummaryBuilder::segment`]).
    segment: u32,
    /// Sources that said they were restarted (`node_restarted`).
    restarted: std::collections::BTreeSet<u16>,
    telemetry: u64,
    e_entries: u64,
    e_sq: f64,
    early_entries: u64,
    early_sq: f64,
    max_e: Option<f64>,
    commands: u64,
    max_u_c: Option<f64>,
    tv: f64,
    last_u_c: Vec<f64>,
    /// The due time of the tick whose wall-clock record comes next.
    tick_due: Option<u64>,
    /// Ticks the scheduler never released, as the newest tick says.
    ticks_skipped: u64,
    jitter: Histogram<u64>,
    /// The frame and publish time of the newest sensor sample.
    sensors_published: Option<(u64, u64)>,
    to_command: Histogram<u64>,
    to_surfaces: Histogram<u64>,
    exec: BTreeMap<u16, Histogram<u64>>,
    node_counts: BTreeMap<u16, (u64, u64, u64)>,
    /// Hop latencies by (topic, consumer).
    hops: BTreeMap<(u16, u16), Histogram<u64>>,
    /// The first frame whose measured times go into the timing figures ([`Self::timing_from`]).
    timing_from: u64,
    /// The modelled links' releases.
    network: NetworkBuilder,
}

/// A histogram of ns from 1 ns to an hour, 3 significant digits.
fn histogram() -> Histogram<u64> {
    // The bounds are constants that hdrhistogram accepts; a failure is a programming error.
    Histogram::new_with_bounds(1, 3_600_000_000_000, 3)
        .unwrap_or_else(|_| unreachable!("constant histogram bounds"))
}

fn max_opt(cur: Option<f64>, v: f64) -> Option<f64> {
    Some(cur.map_or(v, |c| c.max(v)))
}

impl SummaryBuilder {
    /// A builder for the log with this header.
    #[must_use]
    pub fn new(header: &LogHeader) -> Self {
        SummaryBuilder {
            header: header.clone(),
            last_tick_ns: 0,
            ticks: 0,
            ticks_idle: 0,
            sample_records: 0,
            wall_clock_records: 0,
            per_topic: BTreeMap::new(),
            heartbeats: BTreeMap::new(),
            events_by_source: BTreeMap::new(),
            streams: BTreeMap::new(),
            events: BTreeMap::new(),
            faults: Vec::new(),
            faults_tail: std::collections::VecDeque::new(),
            faults_not_listed: 0,
            lost_topics: std::collections::BTreeSet::new(),
            restarted: std::collections::BTreeSet::new(),
            segment: 0,
            telemetry: 0,
            e_entries: 0,
            e_sq: 0.0,
            early_entries: 0,
            early_sq: 0.0,
            max_e: None,
            commands: 0,
            max_u_c: None,
            tv: 0.0,
            last_u_c: Vec::new(),
            tick_due: None,
            ticks_skipped: 0,
            jitter: histogram(),
            sensors_published: None,
            to_command: histogram(),
            to_surfaces: histogram(),
            exec: BTreeMap::new(),
            node_counts: BTreeMap::new(),
            hops: BTreeMap::new(),
            timing_from: 0,
            network: NetworkBuilder::default(),
        }
    }

    /// Leaves the measured times of frames before `frame` out of the timing figures (jitter,
    /// latency, hops, execution times): a bench's warm-up. Counts and streams are unaffected.
    #[must_use]
    pub fn timing_from(mut self, frame: u64) -> Self {
        self.timing_from = frame;
        self
    }

    fn record_hop(&mut self, topic: u16, consumer: u16, hop_ns: u64) {
        let _ = self
            .hops
            .entry((topic, consumer))
            .or_insert_with(histogram)
            .record(hop_ns.max(1));
    }

    /// Accounts for one record, in log order.
    pub fn push(&mut self, record: &Record) {
        let (Some(topic), Some(h)) = (record.topic(), record.header()) else {
            self.wall_clock_records += 1;
            let timed = match record {
                Record::WallClock(w) if w.frame >= self.timing_from => Some(*w),
                _ => None,
            };
            if let Some(w) = timed {
                // The logger is a consumer of every topic it records: its link's hop is its own
                // receive stamp less the publish stamp (published samples only).
                if w.publish_ns > 0 && w.receive_ns >= w.publish_ns {
                    self.record_hop(
                        w.topic,
                        NodeRole::Logger as u16,
                        w.receive_ns - w.publish_ns,
                    );
                }
                if w.topic == Topic::Heartbeat as u16 {
                    for (i, hop) in w.hop_ns.iter().enumerate() {
                        if let (Some(t), true) = (Heartbeat::hop_topic(i), *hop > 0) {
                            self.record_hop(t as u16, w.source, *hop);
                        }
                    }
                }
                if w.topic == Topic::Tick as u16 {
                    if let Some(due) = self.tick_due.take() {
                        let _ = self.jitter.record(w.publish_ns.saturating_sub(due).max(1));
                    }
                } else if w.topic == Topic::Sensors as u16 {
                    self.sensors_published = Some((w.frame, w.publish_ns));
                } else if let (Some((frame, sent)), true) = (
                    self.sensors_published,
                    w.topic == Topic::ActuatorCommand as u16
                        || w.topic == Topic::SurfacePositions as u16,
                ) {
                    if frame == w.frame && w.publish_ns >= sent && sent > 0 {
                        let h = if w.topic == Topic::ActuatorCommand as u16 {
                            &mut self.to_command
                        } else {
                            &mut self.to_surfaces
                        };
                        let _ = h.record((w.publish_ns - sent).max(1));
                    }
                } else if w.topic == Topic::Heartbeat as u16 && w.exec_ns > 0 {
                    let _ = self
                        .exec
                        .entry(w.source)
                        .or_insert_with(histogram)
                        .record(w.exec_ns);
                }
            }
            return;
        };
        self.sample_records += 1;
        *self.per_topic.entry(topic as u16).or_default() += 1;
        let s = self.streams.entry((topic as u16, h.source)).or_default();
        if s.samples == 0 {
            s.first = h.seq;
            // Every stream starts at sequence number 0: what came before the first sample
            // written is missing too (a logger that fell behind from the start).
            if h.seq > 0 {
                s.gaps += 1;
                s.missing += h.seq;
                s.first_gaps.push(Gap {
                    after: None,
                    next: h.seq,
                    cause: String::new(),
                });
            }
        } else if h.seq != s.last.wrapping_add(1) {
            s.gaps += 1;
            if h.seq > s.last {
                s.missing += h.seq - s.last - 1;
            }
            if s.first_gaps.len() < FIRST_GAPS {
                // A break across segments is the logger's restart, whatever else happened.
                let cause = if s.segment == self.segment {
                    String::new()
                } else {
                    SEGMENT_BREAK.to_string()
                };
                s.first_gaps.push(Gap {
                    after: Some(s.last),
                    next: h.seq,
                    cause,
                });
            }
        }
        s.segment = self.segment;
        s.samples += 1;
        s.last = h.seq;
        match record {
            Record::Tick(t) => {
                self.ticks += 1;
                self.ticks_idle = h.frame.saturating_sub(h.seq);
                self.last_tick_ns = h.sample_time_ns;
                self.tick_due = (t.due_ns > 0).then_some(t.due_ns);
                self.ticks_skipped = t.skipped;
                self.network.push(t);
            }
            Record::Heartbeat(b) => {
                *self.heartbeats.entry(h.source).or_default() += 1;
                self.node_counts
                    .insert(h.source, (b.overruns, b.frames_skipped, b.late_inputs));
            }
            Record::Event(ev) => {
                *self.events_by_source.entry(h.source).or_default() += 1;
                *self.events.entry(ev.code).or_default() += 1;
                if ev.code == event_code::LOG_SAMPLES_LOST {
                    self.lost_topics.insert(ev.text().to_string());
                }
                if ev.code == event_code::NODE_RESTARTED {
                    self.restarted.insert(h.source);
                }
                let response = matches!(ev.code, event_code::NODE_BACK);
                if ev.severity >= severity::WARNING || response {
                    let line = FaultLine {
                        t_s: h.sample_time_ns as f64 * 1e-9,
                        frame: h.frame,
                        source: source_name(h.source),
                        name: event_name(ev.code),
                        severity: match ev.severity {
                            severity::INFO => "info".into(),
                            severity::WARNING => "warning".into(),
                            _ => "error".into(),
                        },
                        value: ev.value,
                        text: ev.text().to_string(),
                    };
                    if self.faults.len() < MAX_FAULT_LINES / 2 {
                        self.faults.push(line);
                    } else {
                        if self.faults_tail.len() == MAX_FAULT_LINES / 2 {
                            self.faults_tail.pop_front();
                            self.faults_not_listed += 1;
                        }
                        self.faults_tail.push_back(line);
                    }
                }
            }
            Record::ControllerTelemetry(t) => {
                self.telemetry += 1;
                let n = (t.len as usize).min(t.e.len());
                let early = h.sample_time_ns < EARLY_WINDOW_NS;
                for &e in &t.e[..n] {
                    self.e_entries += 1;
                    self.e_sq += e * e;
                    if early {
                        self.early_entries += 1;
                        self.early_sq += e * e;
                    }
                    self.max_e = max_opt(self.max_e, e.abs());
                }
            }
            Record::ActuatorCommand(c) => {
                self.commands += 1;
                let u = c.values();
                for &v in u {
                    self.max_u_c = max_opt(self.max_u_c, v.abs());
                }
                if self.commands > 1 {
                    self.tv += u
                        .iter()
                        .zip(&self.last_u_c)
                        .map(|(a, b)| (a - b).abs())
                        .sum::<f64>();
                }
                self.last_u_c.clear();
                self.last_u_c.extend_from_slice(u);
            }
            _ => {}
        }
    }

    /// The records pushed from now on come from segment `n` of the log (a restarted logger's:
    /// [`crate::log::segment_path`]); a stream's break across segments is put down to it.
    pub fn segment(&mut self, n: u32) {
        self.segment = n;
    }

    /// The summary, given how the log ended and what was skipped in it.
    #[must_use]
    pub fn finish(self, tail: TailState, damaged: Vec<Damage>) -> Summary {
        let rms = |sq: f64, n: u64| (n > 0).then(|| (sq / n as f64).sqrt());
        let p = &self.header.provenance;
        let counts = |m: &BTreeMap<u16, u64>| {
            m.iter()
                .map(|(s, n)| SourceCount {
                    source: source_name(*s),
                    samples: *n,
                })
                .collect()
        };
        Summary {
            scenario_path: self.header.scenario_path.clone(),
            seed: self.header.seed,
            run_id: p.run_id.clone(),
            mode: p.mode.clone(),
            host: p.host.clone(),
            aeroloop_version: p.aeroloop_version.clone(),
            duration_s: self.last_tick_ns as f64 / 1e9,
            ticks: self.ticks,
            ticks_idle: self.ticks_idle,
            sample_records: self.sample_records,
            wall_clock_records: self.wall_clock_records,
            samples: Topic::ALL
                .iter()
                .map(|t| TopicCount {
                    topic: t.name().to_string(),
                    samples: self.per_topic.get(&(*t as u16)).copied().unwrap_or(0),
                })
                .collect(),
            heartbeats: counts(&self.heartbeats),
            events_by_source: counts(&self.events_by_source),
            streams: self
                .streams
                .iter()
                .map(|((t, s), st)| StreamStats {
                    topic: topic_name(*t),
                    source: source_name(*s),
                    samples: st.samples,
                    first_seq: st.first,
                    last_seq: st.last,
                    gaps: st.gaps,
                    missing: st.missing,
                    first_gaps: st
                        .first_gaps
                        .iter()
                        .map(|g| {
                            let topic = topic_name(*t);
                            let lost = self.lost_topics.contains(&topic);
                            if !g.cause.is_empty() {
                                return g.clone();
                            }
                            Gap {
                                cause: gap_cause(
                                    g.after,
                                    g.next,
                                    &topic,
                                    self.ticks_skipped > 0,
                                    lost,
                                    self.restarted.contains(s),
                                    self.events
                                        .contains_key(&event_code::LOG_FRAMES_NOT_WRITTEN),
                                ),
                                ..g.clone()
                            }
                        })
                        .collect(),
                })
                .collect(),
            tracking: Tracking {
                telemetry_samples: self.telemetry,
                e_entries: self.e_entries,
                rms_e: rms(self.e_sq, self.e_entries),
                rms_e_first_10s: rms(self.early_sq, self.early_entries),
                max_abs_e: self.max_e,
                command_samples: self.commands,
                max_abs_u_c: self.max_u_c,
                control_tv: self.tv,
            },
            frames: FrameKeeping {
                release_jitter: Percentiles::of(&self.jitter),
                sensors_to_command: Percentiles::of(&self.to_command),
                sensors_to_surfaces: Percentiles::of(&self.to_surfaces),
                links: self
                    .hops
                    .iter()
                    .filter_map(|((t, c), h)| {
                        Some(LinkHop {
                            topic: topic_name(*t),
                            consumer: source_name(*c),
                            hop: Percentiles::of(h)?,
                        })
                    })
                    .collect(),
                ticks_skipped: self.ticks_skipped,
                ticks_not_logged: self
                    .streams
                    .get(&(Topic::Tick as u16, NodeRole::Scheduler as u16))
                    .map_or(0, |s| s.missing.saturating_sub(self.ticks_skipped)),
                nodes: self
                    .node_counts
                    .iter()
                    .map(|(src, (overruns, skipped, late))| NodeTiming {
                        source: source_name(*src),
                        exec: self.exec.get(src).and_then(Percentiles::of),
                        overruns: *overruns,
                        frames_skipped: *skipped,
                        late_inputs: *late,
                    })
                    .collect(),
            },
            events: self
                .events
                .iter()
                .map(|(c, n)| EventCount {
                    code: *c,
                    name: event_name(*c),
                    count: *n,
                })
                .collect(),
            faults: self
                .faults
                .iter()
                .chain(&self.faults_tail)
                .cloned()
                .collect(),
            faults_not_listed: self.faults_not_listed,
            network: self.network.finish(),
            tail,
            damaged,
            segments: Vec::new(),
        }
    }
}

/// A number for people: up to six decimals, trailing zeros cut, scientific when tiny or huge.
fn human(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    if (1e-3..1e6).contains(&a) {
        let s = format!("{x:.6}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{x:.4e}")
    }
}

fn human_opt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".to_string(), human)
}

impl Summary {
    /// Reads the rest of the log from `reader` and summarises it.
    pub fn from_reader(reader: &mut LogReader) -> Result<Summary, LogReadError> {
        Summary::from_reader_timing_from(reader, 0)
    }

    /// [`Summary::from_reader`] with the measured times of frames before `frame` left out of
    /// the timing figures ([`SummaryBuilder::timing_from`]).
    fn from_reader_timing_from(
        reader: &mut LogReader,
        frame: u64,
    ) -> Result<Summary, LogReadError> {
        let mut b = SummaryBuilder::new(reader.header()).timing_from(frame);
        // Per segment, the frames of its first and last tick.
        let mut ticks: Vec<(Option<u64>, Option<u64>)> = vec![(None, None)];
        for entry in reader.records() {
            let entry = entry?;
            b.segment(entry.segment);
            if let Record::Tick(t) = &entry.record {
                let i = entry.segment as usize;
                if ticks.len() <= i {
                    ticks.resize(i + 1, (None, None));
                }
                let seg = &mut ticks[i];
                seg.0.get_or_insert(t.header.frame);
                seg.1 = Some(t.header.frame);
            }
            b.push(&entry.record);
        }
        let tail = reader.tail().cloned().unwrap_or(TailState::Clean);
        let mut s = b.finish(tail.clone(), reader.damaged().to_vec());
        let ends = reader
            .segments()
            .iter()
            .map(|e| (e.path.display().to_string(), e.tail.clone()))
            .chain([(
                crate::log::segment_path(reader.path(), reader.segment())
                    .display()
                    .to_string(),
                tail,
            )]);
        s.segments = ends
            .enumerate()
            .map(|(i, (path, tail))| {
                let (first_frame, last_frame) = ticks.get(i).copied().unwrap_or((None, None));
                SegmentSummary {
                    path,
                    first_frame,
                    last_frame,
                    tail,
                }
            })
            .collect();
        Ok(s)
    }

    /// Opens the log at `path` and summarises it.
    pub fn from_path(path: &Path) -> Result<Summary, LogReadError> {
        Summary::from_reader(&mut LogReader::open(path)?)
    }

    /// [`Summary::from_path`] with the measured times of frames before `frame` left out of the
    /// timing figures ([`SummaryBuilder::timing_from`]).
    pub fn from_path_timing_from(path: &Path, frame: u64) -> Result<Summary, LogReadError> {
        Summary::from_reader_timing_from(&mut LogReader::open(path)?, frame)
    }

    /// The summary as pretty JSON.
    pub fn to_json(&self) -> Result<String, serde_json::Error> {
        serde_json::to_string_pretty(self)
    }

    /// The summary as a table for a terminal.
    #[must_use]
    pub fn render_table(&self) -> String {
        let mut o = String::new();
        // Writing to a String cannot fail; the results are ignored on purpose.
        let _ = writeln!(o, "scenario    {}", self.scenario_path);
        let _ = writeln!(
            o,
            "run         {} (mode {}, seed {}, host {}, aeroloop {})",
            dash(&self.run_id),
            dash(&self.mode),
            self.seed,
            dash(&self.host),
            dash(&self.aeroloop_version)
        );
        let idle = if self.ticks_idle > 0 {
            format!(" (and {} idle, not issued)", self.ticks_idle)
        } else {
            String::new()
        };
        let _ = writeln!(
            o,
            "duration    {} s, {} ticks{idle}, {} sample records, {} wall-clock records",
            human(self.duration_s),
            self.ticks,
            self.sample_records,
            self.wall_clock_records
        );
        let _ = writeln!(o, "tail        {}", self.tail);
        if self.segments.len() > 1 {
            let _ = writeln!(
                o,
                "segments    {} (the logger was restarted; frames between them not logged)",
                self.segments.len()
            );
            let frame = |f: Option<u64>| f.map_or("-".to_string(), |f| f.to_string());
            for (i, seg) in self.segments.iter().enumerate() {
                let _ = writeln!(
                    o,
                    "            {i}: {} frames {}..{}, tail {}",
                    seg.path,
                    frame(seg.first_frame),
                    frame(seg.last_frame),
                    seg.tail
                );
            }
        }
        let _ = writeln!(o, "damaged     {} places skipped", self.damaged.len());
        for d in &self.damaged {
            let _ = writeln!(
                o,
                "            {} bytes at byte {}: {}",
                d.skipped_bytes,
                if d.segment > 0 {
                    format!("{} of segment {}", d.offset, d.segment)
                } else {
                    d.offset.to_string()
                },
                d.reason
            );
        }
        let _ = writeln!(o);
        let _ = writeln!(
            o,
            "{:<34} {:>9} {:>21} {:>6} {:>8}",
            "stream (topic/source)", "samples", "seq first..last", "gaps", "missing"
        );
        for s in &self.streams {
            let _ = writeln!(
                o,
                "{:<34} {:>9} {:>21} {:>6} {:>8}",
                format!("{}/{}", s.topic, s.source),
                s.samples,
                format!("{}..{}", s.first_seq, s.last_seq),
                s.gaps,
                s.missing
            );
            if !s.first_gaps.is_empty() {
                let list: Vec<String> = s
                    .first_gaps
                    .iter()
                    .map(|g| match g.after {
                        Some(a) => format!("{a}->{}", g.next),
                        None => format!("start->{}", g.next),
                    })
                    .collect();
                let _ = writeln!(o, "    first gaps: {}", list.join(", "));
                let mut causes: Vec<&str> = s.first_gaps.iter().map(|g| g.cause.as_str()).collect();
                causes.dedup();
                let _ = writeln!(o, "    cause: {}", causes.join("; "));
            }
        }
        let empty: Vec<&str> = self
            .samples
            .iter()
            .filter(|t| t.samples == 0)
            .map(|t| t.topic.as_str())
            .collect();
        if !empty.is_empty() {
            let _ = writeln!(o, "no samples: {}", empty.join(", "));
        }
        let t = &self.tracking;
        let _ = writeln!(o);
        let _ = writeln!(
            o,
            "tracking    rms |e| {} (first 10 s: {}), max |e| {}, over {} telemetry samples",
            human_opt(t.rms_e),
            human_opt(t.rms_e_first_10s),
            human_opt(t.max_abs_e),
            t.telemetry_samples
        );
        let _ = writeln!(
            o,
            "control     max |u_c| {}, total variation {}, over {} commands",
            human_opt(t.max_abs_u_c),
            human(t.control_tv),
            t.command_samples
        );
        let f = &self.frames;
        let pct = |p: &Option<Percentiles>| match p {
            Some(p) => format!(
                "p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.1} µs ({} samples)",
                p.p50_us, p.p99_us, p.p999_us, p.max_us, p.count
            ),
            None => "-".to_string(),
        };
        if f.release_jitter.is_some() || f.ticks_skipped > 0 || f.ticks_not_logged > 0 {
            let _ = writeln!(
                o,
                "frames      release jitter {}; {} ticks skipped, {} released but not logged",
                pct(&f.release_jitter),
                f.ticks_skipped,
                f.ticks_not_logged
            );
        }
        if f.sensors_to_command.is_some() || f.sensors_to_surfaces.is_some() {
            let _ = writeln!(
                o,
                "latency     sensors → command {}",
                pct(&f.sensors_to_command)
            );
            let _ = writeln!(
                o,
                "            sensors → surfaces {}",
                pct(&f.sensors_to_surfaces)
            );
        }
        for (i, l) in f.links.iter().enumerate() {
            let _ = writeln!(
                o,
                "{:<12} {} → {}: {}",
                if i == 0 { "link hops" } else { "" },
                l.topic,
                l.consumer,
                pct(&Some(l.hop.clone()))
            );
        }
        network::render(&self.network, &mut o);
        if !f.nodes.is_empty() {
            let _ = writeln!(
                o,
                "{:<12} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8}",
                "node", "exec p50", "p99", "max µs", "overruns", "skipped", "late in"
            );
            for n in &f.nodes {
                let (p50, p99, max) = n.exec.as_ref().map_or(
                    ("-".to_string(), "-".to_string(), "-".to_string()),
                    |e| {
                        (
                            format!("{:.1}", e.p50_us),
                            format!("{:.1}", e.p99_us),
                            format!("{:.1}", e.max_us),
                        )
                    },
                );
                let _ = writeln!(
                    o,
                    "{:<12} {:>9} {:>9} {:>9} {:>9} {:>8} {:>8}",
                    n.source, p50, p99, max, n.overruns, n.frames_skipped, n.late_inputs
                );
            }
        }
        if self.events.is_empty() {
            let _ = writeln!(o, "events      none");
        } else {
            let list: Vec<String> = self
                .events
                .iter()
                .map(|e| format!("{} {}", e.name, e.count))
                .collect();
            let _ = writeln!(o, "events      {}", list.join(", "));
            let by: Vec<String> = self
                .events_by_source
                .iter()
                .map(|s| format!("{} {}", s.source, s.samples))
                .collect();
            let _ = writeln!(o, "            by source: {}", by.join(", "));
        }
        if !self.faults.is_empty() {
            let _ = writeln!(
                o,
                "faults and responses ({}{}):",
                self.faults.len(),
                if self.faults_not_listed > 0 {
                    format!(", and {} more not listed", self.faults_not_listed)
                } else {
                    String::new()
                }
            );
            // A run of the same event from the same source is one line with its count; the
            // lines not listed stand between the first half and the last.
            let gap = (self.faults_not_listed > 0).then_some(MAX_FAULT_LINES / 2);
            let mut i = 0;
            while i < self.faults.len() {
                if gap == Some(i) {
                    let _ = writeln!(o, "  … {} not listed …", self.faults_not_listed);
                }
                let end = gap.filter(|g| i < *g).unwrap_or(self.faults.len());
                let f = &self.faults[i];
                let same = self.faults[i..end]
                    .iter()
                    .take_while(|g| g.name == f.name && g.source == f.source)
                    .count();
                let last = &self.faults[i + same - 1];
                let span = if same > 1 {
                    format!(
                        " … {} s (frame {}), {same} times",
                        human(last.t_s),
                        last.frame
                    )
                } else {
                    String::new()
                };
                let _ = writeln!(
                    o,
                    "  {:>10} s  frame {:<8} {:<10} {:<8} {} = {}{}{span}",
                    human(f.t_s),
                    f.frame,
                    f.source,
                    f.severity,
                    f.name,
                    human(f.value),
                    if f.text.is_empty() {
                        String::new()
                    } else {
                        format!(" ({})", f.text)
                    }
                );
                i += same;
            }
        }
        o
    }
}

fn dash(s: &str) -> &str {
    if s.is_empty() {
        "-"
    } else {
        s
    }
}
