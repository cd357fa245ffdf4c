//! CSV export: one file per topic.
//!
//! Layout: `<out_dir>/<topic>.csv` (e.g. `sensors.csv`, `controller_telemetry.csv`), one row per
//! sample, written only for topics that have samples. Every file starts with the columns
//! `topic,source,frame,seq,sample_time_s,flags`, then — only with [`ExportOptions::wall_clock`] —
//! `publish_ns,receive_ns,exec_ns` (CLOCK_MONOTONIC, from the wall-clock record that follows the
//! sample; empty if it is missing), then the topic's value columns, named as the scenario names
//! its signals (`phi_rad`, `q_rad_s`, `elevator_left`, `rate_elevator_left`, `x_m_q_rad_s`,
//! `e_q_rad_s`; an entry the log's header does not name by its array and index: `y3`, `u_c0`,
//! see [`super::signals`]), and a tick's link tables and orders or an event's text. Array columns
//! run up to the largest length seen in the log for that topic; entries beyond a sample's own
//! length are empty.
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
use super::signals::{
    source_name, topic_index, value_cells, value_columns, widen, Cell, TopicWidths, Widths,
};
use crate::scenario::Corruption;
use aeroloop_schemas::record::{Record, SignalNames, WallClockStamp};
use aeroloop_schemas::{
    link_status, part_fault, Heartbeat, NodeRole, Tick, Topic, HOP_TOPICS, NO_RELEASE,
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

fn columns(topic: Topic, w: Widths, names: &SignalNames, wall_clock: bool) -> String {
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
    for column in value_columns(topic, w, names) {
        c.push(',');
        c.push_str(&column.name);
    }
    match topic {
        Topic::Tick => c.push_str(",links,link_status,link_delay_ticks,orders"),
        Topic::Event => c.push_str(",text"),
        _ => {}
    }
    c.push('\n');
    c
}

/// Shortest round-trip float formatting (see the module docs).
fn num(out: &mut String, x: f64) {
    let _ = write!(out, ",{x:?}");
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
fn row(
    out: &mut String,
    cells: &mut Vec<Cell>,
    record: &Record,
    w: Widths,
    wall: Option<Option<&WallClockStamp>>,
) {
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
    cells.clear();
    value_cells(record, w, cells);
    for cell in cells.iter() {
        match *cell {
            Cell::Empty => out.push(','),
            Cell::Int(i) => {
                let _ = write!(out, ",{i}");
            }
            Cell::Num(x) => num(out, x),
        }
    }
    match record {
        Record::Tick(t) => {
            for text in tick_text(t) {
                out.push(',');
                out.push_str(&text);
            }
        }
        Record::Event(e) => text_field(out, e.text()),
        _ => {}
    }
    out.push('\n');
}

/// The tick's text columns: `links`, `link_status`, `link_delay_ticks` and `orders`.
pub(super) fn tick_text(t: &Tick) -> [String; 4] {
    // Links as `topic>consumer=frame` separated by spaces (`-`: nothing released).
    let mut links = String::new();
    for (i, l) in t.links().iter().enumerate() {
        if i > 0 {
            links.push(' ');
        }
        let topic = Topic::from_id(l.topic)
            .map_or_else(|| format!("#{}", l.topic), |t| t.name().to_string());
        let _ = write!(links, "{topic}>{}=", source_name(l.consumer));
        if l.frame == NO_RELEASE {
            links.push('-');
        } else {
            let _ = write!(links, "{}", l.frame);
        }
    }
    // Per link, in the same order: how the network released the frame (`*` marks a link with
    // a network model), and the delay it came with, ticks.
    let mut status = String::new();
    let mut delays = String::new();
    for (i, l) in t.links().iter().enumerate() {
        if i > 0 {
            status.push(' ');
            delays.push(' ');
        }
        status.push_str(link_status::name(l.status));
        if l.modelled() {
            status.push('*');
        }
        let _ = write!(delays, "{}", l.delay_ticks);
    }
    // The scheduler's orders to the nodes' shells, `role:what` separated by spaces: an injected
    // corruption or slowing, a degrade to the backup law or to a slower rate group (the frame it
    // runs there from), a sensor's or surface's fault by its index (`plant:sensor2:bias=0.02`).
    let mut orders: Vec<String> = Vec::new();
    for role in aeroloop_schemas::NODE_ROLES {
        let code = t.corruption(role);
        if code != 0 {
            let how = Corruption::from_code(code)
                .map_or_else(|| format!("code {code}"), |c| c.name().to_string());
            orders.push(format!("{role}:corrupt={how}"));
        }
        let us = t.slow_us[role as usize];
        if us > 0 {
            orders.push(format!("{role}:slow_us={us}"));
        }
        if t.backup_law & role.bit() != 0 {
            orders.push(format!("{role}:backup_law"));
        }
        let from = t.slowed_from[role as usize];
        if from > 0 {
            orders.push(format!("{role}:slower_from={from}"));
        }
    }
    for f in t.part_faults() {
        let (role, part) = if part_fault::is_sensor(f.kind) {
            (NodeRole::Plant, "sensor")
        } else {
            (NodeRole::Actuator, "surface")
        };
        let name = part_fault::name(f.kind);
        orders.push(match f.kind {
            part_fault::STUCK | part_fault::JAM => format!("{role}:{part}{}:{name}", f.index),
            _ => format!("{role}:{part}{}:{name}={}", f.index, f.value),
        });
    }
    [links, status, delays, orders.join(" ")]
}

struct Sink {
    path: PathBuf,
    out: BufWriter<File>,
    rows: u64,
}

struct Writer<'a> {
    dir: &'a Path,
    widths: TopicWidths,
    names: SignalNames,
    cells: Vec<Cell>,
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
            out.write_all(columns(topic, self.widths[i], &self.names, self.wall_clock).as_bytes())
                .map_err(|source| ExportError::Write {
                    path: path.clone(),
                    source,
                })?;
            self.sinks[i] = Some(Sink { path, out, rows: 0 });
        }
        self.line.clear();
        row(
            &mut self.line,
            &mut self.cells,
            record,
            self.widths[i],
            wall,
        );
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

/// Calls `each` with every sample of `reader`, in log order, and the wall-clock record that
/// follows it (`None` when it is missing: a torn tail, a damaged record).
pub(super) fn with_stamps(
    reader: &mut LogReader,
    mut each: impl FnMut(&Record, Option<&WallClockStamp>) -> Result<(), ExportError>,
) -> Result<(), ExportError> {
    let same = |record: &Record, stamp: &WallClockStamp| match (record.topic(), record.header()) {
        (Some(t), Some(h)) => {
            stamp.topic == t as u16
                && stamp.source == h.source
                && stamp.frame == h.frame
                && stamp.seq == h.seq
        }
        _ => false,
    };
    // A sample waits for the record after it.
    let mut pending: Option<Record> = None;
    for e in reader.records() {
        let record = e?.record;
        match (&record, pending.take()) {
            (Record::WallClock(stamp), Some(p)) if same(&p, stamp) => each(&p, Some(stamp))?,
            (_, prev) => {
                if let Some(p) = prev {
                    each(&p, None)?;
                }
                if record.topic().is_some() {
                    pending = Some(record);
                }
            }
        }
    }
    if let Some(p) = pending {
        each(&p, None)?;
    }
    Ok(())
}

/// The array widths of every topic in the log at `log` (a first pass over it), and the names of
/// its signals.
pub(super) fn widths_of(log: &Path) -> Result<(TopicWidths, SignalNames), LogReadError> {
    let mut widths = TopicWidths::default();
    let mut reader = LogReader::open(log)?;
    let names = reader.header().signals.clone();
    for e in reader.records() {
        widen(&mut widths, &e?.record);
    }
    Ok((widths, names))
}

/// Exports the log at `log` as one CSV per topic into `out_dir` (created if missing; files of the
/// same names are replaced). Reads the log twice: once for the array widths, once for the rows.
pub fn export_csv(
    log: &Path,
    out_dir: &Path,
    options: ExportOptions,
) -> Result<ExportStats, ExportError> {
    let (widths, names) = widths_of(log)?;
    fs::create_dir_all(out_dir).map_err(|source| ExportError::CreateDir {
        path: out_dir.to_path_buf(),
        source,
    })?;
    let mut w = Writer {
        dir: out_dir,
        widths,
        names,
        cells: Vec::new(),
        wall_clock: options.wall_clock,
        sinks: (0..8).map(|_| None).collect(),
        line: String::new(),
    };
    let mut reader = LogReader::open(log)?;
    let wall_clock = options.wall_clock;
    with_stamps(&mut reader, |record, stamp| {
        w.write(record, wall_clock.then_some(stamp))
    })?;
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
