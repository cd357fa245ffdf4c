//! CSV export: one file per topic.
//!
//! Layout: `<out_dir>/<topic>.csv` (e.g. `sensors.csv`, `controller_telemetry.csv`), one row per
//! sample, written only for topics that have samples. Every file starts with the columns
//! `topic,source,frame,seq,sample_time_s,flags`, then — only with [`ExportOptions::wall_clock`] —
//! `publish_ns,receive_ns,exec_ns` (CLOCK_MONOTONIC, from the wall-clock record that follows the
//! sample; empty if
//! it is missing), then the topic's value columns (`y0..`, `x0..`, `u_c0..`, `saturated,u0..,rate0..`,
//! `theta_norm,u_ad_norm,adaptation_on,x_m0..,e0..,r0..`, ...). Array columns run up to the
//! largest length seen in the log for that topic; entries beyond a sample's own length are empty.
//!
//! Design decision: one file per topic rather than one file for the whole log. Each topic then
//! has fixed, named columns that load straight into a data frame; a single file would need the
//! union of every topic's columns, mostly empty, and a reader would have to filter by topic first.
//! The price is a first pass over the log to find the array widths.
//!
//! Numbers are formatted deterministically: integers as integers, floats with Rust's shortest
//! round-trip formatting (`{:?}`: `0.1`, `2.0`, `1e-7`), which reads back to the same `f64`. Plain
//! `{}` would also round-trip but prints `1e-300` as three hundred digits. Two lockstep runs give
//! byte-identical files unless wall-clock columns are asked for.
use super::reader::{LogReadError, LogReader, TailState};
use crate::scenario::Corruption;
use aeroloop_schemas::record::{Record, WallClockStamp};
use aeroloop_schemas::{
    link_status, part_fault, Heartbeat, NodeRole, Topic, HOP_TOPICS, NO_RELEASE,
};
use std::fmt::Write as _;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// What to export.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ExportOptions {
    /// Add the `publish_ns,receive_ns,exec_ns` columns (measured, non-deterministic).
    pub wall_clock: bool,
}

/// One file written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportedFile {
    /// The topic.
    pub topic: Topic,
    /// The file.
    pub path: PathBuf,
    /// Rows written (the header line not counted).
    pub rows: u64,
}

/// What an export wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExportStats {
    /// The files, in canonical topic order.
    pub files: Vec<ExportedFile>,
    /// How the log ends (rows stop at a torn tail).
    pub tail: TailState,
    /// Records skipped in the middle of the log.
    pub damaged: usize,
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// The log could not be opened or read.
    #[error(transparent)]
    Read(#[from] LogReadError),
    /// The output directory could not be created.
    #[error("cannot create the export directory {path}: {source}")]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
    /// A CSV file could not be created or written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: io::Error,
    },
}

/// Array widths per topic: the largest length seen.
#[derive(Debug, Default, Clone, Copy)]
struct Widths {
    /// `len` of the topic's main arrays.
    len: usize,
    /// `r_len` for controller telemetry, `param_len` for estimates.
    r_len: usize,
}

fn widen(w: &mut [Widths; 8], record: &Record) {
    let Some(t) = record.topic() else { return };
    let w = &mut w[topic_index(t)];
    let (len, r_len) = match record {
        Record::Sensors(s) => (s.values().len(), 0),
        Record::Estimate(s) => (s.values().len(), s.parameters().len()),
        Record::ActuatorCommand(s) => (s.values().len(), 0),
        Record::SurfacePositions(s) => (s.values().len(), 0),
        Record::ControllerTelemetry(s) => (
            (s.len as usize).min(s.e.len()),
            (s.r_len as usize).min(s.r.len()),
        ),
        _ => (0, 0),
    };
    w.len = w.len.max(len);
    w.r_len = w.r_len.max(r_len);
}

fn topic_index(t: Topic) -> usize {
    Topic::ALL.iter().position(|x| *x == t).unwrap_or(0)
}

fn columns(topic: Topic, w: Widths, wall_clock: bool) -> String {
    let mut c = String::from("topic,source,frame,seq,sample_time_s,flags");
    if wall_clock {
        c.push_str(",publish_ns,receive_ns,exec_ns");
        if topic == Topic::Heartbeat {
            // The hop latency of each link into the node ([`Heartbeat::hop_ns`]).
            for t in (0..HOP_TOPICS).filter_map(Heartbeat::hop_topic) {
                let _ = write!(c, ",hop_{}_ns", t.name());
            }
        }
    }
    let arr = |c: &mut String, name: &str, n: usize| {
        for i in 0..n {
            let _ = write!(c, ",{name}{i}");
        }
    };
    match topic {
        Topic::Tick => c.push_str(
            ",dt_ns,run_mask,tick_flags,link_count,due_ns,skipped,links,link_status,link_delay_ticks,orders",
        ),
        Topic::Sensors => arr(&mut c, "y", w.len),
        Topic::Estimate => {
            c.push_str(",excitation,estimate_flags");
            arr(&mut c, "x", w.len);
            arr(&mut c, "param", w.r_len);
            arr(&mut c, "param_variance", w.r_len);
        }
        Topic::ActuatorCommand => arr(&mut c, "u_c", w.len),
        Topic::SurfacePositions => {
            c.push_str(",saturated");
            arr(&mut c, "u", w.len);
            arr(&mut c, "rate", w.len);
            arr(&mut c, "effective", w.len);
        }
        Topic::ControllerTelemetry => {
            c.push_str(",theta_norm,u_ad_norm,adaptation_on");
            arr(&mut c, "x_m", w.len);
            arr(&mut c, "e", w.len);
            arr(&mut c, "r", w.r_len);
        }
        Topic::Heartbeat => c.push_str(
            ",state,frame_done,steps,rejected_inputs,held_inputs,overruns,frames_skipped,late_inputs",
        ),
        Topic::Event => c.push_str(",severity,code,value,text"),
        // Not logged: never a file of the export.
        Topic::CoreState => {}
    }
    c.push('\n');
    c
}

/// Shortest round-trip float formatting (see the module docs).
fn num(out: &mut String, x: f64) {
    let _ = write!(out, ",{x:?}");
}

/// `n` cells from `values`, empty past `values.len()`.
fn cells(out: &mut String, values: &[f64], n: usize) {
    for i in 0..n {
        match values.get(i) {
            Some(v) => num(out, *v),
            None => out.push(','),
        }
    }
}

fn source_name(id: u16) -> String {
    NodeRole::from_id(id).map_or_else(|| format!("#{id}"), |r| r.name().to_string())
}

/// A CSV field: quoted when it holds a comma, quote or line break.
fn text_field(out: &mut String, s: &str) {
    out.push(',');
    if s.contains([',', '"', '\n', '\r']) {
        out.push('"');
        out.push_str(&s.replace('"', "\"\""));
        out.push('"');
    } else {
        out.push_str(s);
    }
}

/// Writes the row of `record` (a sample) into `out`, wall-clock cells included when `wall` is
/// `Some`.
fn row(out: &mut String, record: &Record, w: Widths, wall: Option<Option<&WallClockStamp>>) {
    let (Some(topic), Some(h)) = (record.topic(), record.header()) else {
        return;
    };
    let _ = write!(
        out,
        "{},{},{},{},{:?},{}",
        topic.name(),
        source_name(h.source),
        h.frame,
        h.seq,
        h.sample_time_ns as f64 / 1e9,
        h.flags
    );
    if let Some(stamp) = wall {
        match stamp {
            Some(s) => {
                let _ = write!(out, ",{},{},{}", s.publish_ns, s.receive_ns, s.exec_ns);
                if topic == Topic::Heartbeat {
                    for hop in s.hop_ns {
                        let _ = write!(out, ",{hop}");
                    }
                }
            }
            None => {
                out.push_str(",,,");
                if topic == Topic::Heartbeat {
                    out.push_str(&",".repeat(HOP_TOPICS));
                }
            }
        }
    }
    match record {
        Record::Tick(t) => {
            let _ = write!(
                out,
                ",{},{},{},{},{},{},",
                t.dt_ns, t.run_mask, t.tick_flags, t.link_count, t.due_ns, t.skipped
            );
            // Links as `topic>consumer=frame` separated by spaces (`-`: nothing released).
            for (i, l) in t.links().iter().enumerate() {
                if i > 0 {
                    out.push(' ');
                }
                let topic = Topic::from_id(l.topic)
                    .map_or_else(|| format!("#{}", l.topic), |t| t.name().to_string());
                let _ = write!(out, "{topic}>{}=", source_name(l.consumer));
                if l.frame == NO_RELEASE {
                    out.push('-');
                } else {
                    let _ = write!(out, "{}", l.frame);
                }
            }
            // Per link, in the same order: how the network released the frame (`*` marks a
            // link with a network model), and the delay it came with, ticks.
            out.push(',');
            for (i, l) in t.links().iter().enumerate() {
                if i > 0 {
                    out.push(' ');
                }
                out.push_str(link_status::name(l.status));
                if l.modelled() {
                    out.push('*');
                }
            }
            out.push(',');
            for (i, l) in t.links().iter().enumerate() {
                if i > 0 {
                    out.push(' ');
                }
                let _ = write!(out, "{}", l.delay_ticks);
            }
            // The scheduler's orders to the nodes' shells, `role:what` separated by spaces:
            // an injected corruption or slowing, a degrade to the backup law or to a slower
            // rate group (the frame it runs there from).
            out.push(',');
            let mut first = true;
            let mut order = |out: &mut String, role: NodeRole, what: &str| {
                if !first {
                    out.push(' ');
                }
                first = false;
                let _ = write!(out, "{role}:{what}");
            };
            for role in aeroloop_schemas::NODE_ROLES {
                let code = t.corruption(role);
                if code != 0 {
                    let how = Corruption::from_code(code)
                        .map_or_else(|| format!("code {code}"), |c| c.name().to_string());
                    order(out, role, &format!("corrupt={how}"));
                }
                let us = t.slow_us[role as usize];
                if us > 0 {
                    order(out, role, &format!("slow_us={us}"));
                }
                if t.backup_law & role.bit() != 0 {
                    order(out, role, "backup_law");
                }
                let from = t.slowed_from[role as usize];
                if from > 0 {
                    order(out, role, &format!("slower_from={from}"));
                }
            }
            // A sensor's or surface's fault, by its index (`plant:sensor2:bias=0.02`).
            for f in t.part_faults() {
                let (role, part) = if part_fault::is_sensor(f.kind) {
                    (NodeRole::Plant, "sensor")
                } else {
                    (NodeRole::Actuator, "surface")
                };
                let name = part_fault::name(f.kind);
                let what = match f.kind {
                    part_fault::STUCK | part_fault::JAM => format!("{part}{}:{name}", f.index),
                    _ => format!("{part}{}:{name}={}", f.index, f.value),
                };
                order(out, role, &what);
            }
        }
        Record::Sensors(s) => cells(out, s.values(), w.len),
        Record::Estimate(s) => {
            let np = s.parameters().len();
            num(out, s.excitation);
            let _ = write!(out, ",{}", s.estimate_flags);
            cells(out, s.values(), w.len);
            cells(out, s.parameters(), w.r_len);
            cells(out, &s.param_variance[..np], w.r_len);
        }
        Record::ActuatorCommand(s) => cells(out, s.values(), w.len),
        Record::SurfacePositions(s) => {
            let n = s.values().len();
            let _ = write!(out, ",{}", s.saturated);
            cells(out, s.values(), w.len);
            cells(out, &s.rate[..n], w.len);
            cells(out, s.effective_values(), w.len);
        }
        Record::ControllerTelemetry(s) => {
            let n = (s.len as usize).min(s.e.len());
            let nr = (s.r_len as usize).min(s.r.len());
            num(out, s.theta_norm);
            num(out, s.u_ad_norm);
            let _ = write!(out, ",{}", s.adaptation_on);
            cells(out, &s.x_m[..n], w.len);
            cells(out, &s.e[..n], w.len);
            cells(out, &s.r[..nr], w.r_len);
        }
        Record::Heartbeat(b) => {
            let _ = write!(
                out,
                ",{},{},{},{},{},{},{},{}",
                b.state,
                b.frame_done,
                b.steps,
                b.rejected_inputs,
                b.held_inputs,
                b.overruns,
                b.frames_skipped,
                b.late_inputs
            );
        }
        Record::Event(e) => {
            let _ = write!(out, ",{},{}", e.severity, e.code);
            num(out, e.value);
            text_field(out, e.text());
        }
        Record::WallClock(_) => {}
    }
    out.push('\n');
}

struct Sink {
    path: PathBuf,
    out: BufWriter<File>,
    rows: u64,
}

struct Writer<'a> {
    dir: &'a Path,
    widths: [Widths; 8],
    wall_clock: bool,
    sinks: Vec<Option<Sink>>,
    line: String,
}

impl Writer<'_> {
    fn write(
        &mut self,
        record: &Record,
        wall: Option<Option<&WallClockStamp>>,
    ) -> Result<(), ExportError> {
        let Some(topic) = record.topic() else {
            return Ok(());
        };
        let i = topic_index(topic);
        if self.sinks[i].is_none() {
            let path = self.dir.join(format!("{}.csv", topic.name()));
            let file = File::create(&path).map_err(|source| ExportError::Write {
                path: path.clone(),
                source,
            })?;
            let mut out = BufWriter::new(file);
            out.write_all(columns(topic, self.widths[i], self.wall_clock).as_bytes())
                .map_err(|source| ExportError::Write {
                    path: path.clone(),
                    source,
                })?;
            self.sinks[i] = Some(Sink { path, out, rows: 0 });
        }
        self.line.clear();
        row(&mut self.line, record, self.widths[i], wall);
        if let Some(sink) = self.sinks[i].as_mut() {
            sink.out
                .write_all(self.line.as_bytes())
                .map_err(|source| ExportError::Write {
                    path: sink.path.clone(),
                    source,
                })?;
            sink.rows += 1;
        }
        Ok(())
    }
}

fn matches(record: &Record, stamp: &WallClockStamp) -> bool {
    match (record.topic(), record.header()) {
        (Some(t), Some(h)) => {
            stamp.topic == t as u16
                && stamp.source == h.source
                && stamp.frame == h.frame
                && stamp.seq == h.seq
        }
        _ => false,
    }
}

/// Exports the log at `log` as one CSV per topic into `out_dir` (created if missing; files of the
/// same names are replaced). Reads the log twice: once for the array widths, once for the rows.
pub fn export_csv(
    log: &Path,
    out_dir: &Path,
    options: ExportOptions,
) -> Result<ExportStats, ExportError> {
    let mut widths = [Widths::default(); 8];
    {
        let mut reader = LogReader::open(log)?;
        for e in reader.records() {
            widen(&mut widths, &e?.record);
        }
    }
    fs::create_dir_all(out_dir).map_err(|source| ExportError::CreateDir {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut w = Writer {
        dir: out_dir,
        widths,
        wall_clock: options.wall_clock,
        sinks: (0..8).map(|_| None).collect(),
        line: String::new(),
    };
    let mut reader = LogReader::open(log)?;
    // With wall-clock columns a sample's row waits for the record after it.
    let mut pending: Option<Record> = None;
    for e in reader.records() {
        let record = e?.record;
        if !options.wall_clock {
            w.write(&record, None)?;
            continue;
        }
        match (&record, pending.take()) {
            (Record::WallClock(stamp), Some(p)) if matches(&p, stamp) => {
                w.write(&p, Some(Some(stamp)))?;
            }
            (_, prev) => {
                if let Some(p) = prev {
                    w.write(&p, Some(None))?;
                }
                if record.topic().is_some() {
                    pending = Some(record);
                }
            }
        }
    }
    if let Some(p) = pending {
        w.write(&p, Some(None))?;
    }
    let mut files = Vec::new();
    for (i, sink) in w.sinks.into_iter().enumerate() {
        let Some(mut sink) = sink else { continue };
        sink.out.flush().map_err(|source| ExportError::Write {
            path: sink.path.clone(),
            source,
        })?;
        files.push(ExportedFile {
            topic: Topic::ALL[i],
            path: sink.path,
            rows: sink.rows,
        });
    }
    Ok(ExportStats {
        files,
        tail: reader.tail().cloned().unwrap_or(TailState::Clean),
        damaged: reader.damaged().len(),
    })
}
