//! The log: writer, reader, summary and export.
//!
//! A run's log is one append-only file: the framed header of
//! [`aeroloop_schemas::record`] (magic, length, checksum, postcard [`LogHeader`]) followed by framed
//! records (length, CRC-32, kind, postcard payload). The logger appends the bytes a
//! [`RecordEncoder`] produced and flushes once per frame; nothing is ever rewritten in place.
//!
//! Why this shape:
//! - **Append-only and framed**: a crash (SIGKILL, power loss) can only damage the end of the
//!   file. Every record carries its own length and checksum, so the reader finds the last intact
//!   record, reports the **torn tail** ([`TailState::Torn`]) and keeps everything before it.
//! - **Wall clock kept apart**: a sample is stored with `publish_ns` zeroed and its wall-clock
//!   times follow in a separate record. Two lockstep runs of one scenario and seed therefore give
//!   the same bytes once wall-clock records are skipped ([`LogReader::deterministic_bytes`]), and
//!   the same CSV unless wall-clock columns are asked for ([`ExportOptions::wall_clock`]).
//! - **Streaming**: logs grow by about 2 MB per simulated second at 1 kHz, so the reader, the
//!   summary and the export read record by record and never hold the whole file.
//!
//! Design decision: the reader streams from a `BufReader` rather than memory-mapping the file. A
//! map would give zero-copy slices but needs `unsafe` and misbehaves when the writer truncates or
//! extends the file underneath; a record is at most a few kilobytes, so the copy costs nothing.
//!
//! ```
//! use aeroloop_runtime::log::{LogReader, LogWriter, TailState};
//! use aeroloop_schemas::record::{schema_descriptions, LogHeader, Provenance, RecordEncoder, FORMAT_VERSION};
//! use aeroloop_schemas::{NodeRole, Sample, Sensors};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let dir = std::env::temp_dir().join(format!("aeroloop-doc-{}", std::process::id()));
//! let path = dir.join("run.alog");
//! let header = LogHeader {
//!     format_version: FORMAT_VERSION,
//!     schemas: schema_descriptions(),
//!     scenario_path: "deploy/x.toml".into(),
//!     scenario_text: String::new(),
//!     seed: 1,
//!     provenance: Provenance::default(),
//!     signals: Default::default(),
//! };
//! let mut writer = LogWriter::create(&path, &header)?;
//! let mut enc = RecordEncoder::default();
//! let mut s = Sensors::blank(NodeRole::Plant);
//! s.set(&[1.0, 2.0])?;
//! enc.push_sample(&s, 0);
//! writer.append(enc.bytes())?;
//! writer.finish()?;
//!
//! let mut reader = LogReader::open(&path)?;
//! let entries = reader.records().collect::<Result<Vec<_>, _>>()?;
//! assert_eq!(entries.len(), 2); // the sample and its wall-clock record
//! assert_eq!(reader.tail(), Some(&TailState::Clean));
//! # std::fs::remove_dir_all(&dir)?;
//! # Ok(())
//! # }
//! ```
//!
//! [`LogHeader`]: aeroloop_schemas::record::LogHeader
//! [`RecordEncoder`]: aeroloop_schemas::record::RecordEncoder

mod export;
mod frame;
mod mcap_file;
mod network;
mod reader;
mod series;
mod signals;
mod summary;
mod window;
mod writer;

#[cfg(test)]
mod tests;

pub use export::{export_csv, ExportError, ExportOptions, ExportStats, ExportedFile};
pub use frame::{Collected, Collecting, FrameLog, Logged, ReceivedAt};
pub use mcap_file::{
    export_mcap, sample_json, topic_json_schema, McapChannel, McapStats, MCAP_PROVENANCE,
};
pub use network::{DelayPercentiles, LinkNetwork};
pub use reader::{
    segment_path, Damage, LogEntry, LogReadError, LogReader, RawEntry, Records, SegmentEnd,
    TailState,
};
pub use series::{read_series, Series, SeriesError, SignalRef};
pub use signals::{
    topic_index, value_cells, value_columns, widen, Cell, Column, TopicWidths, Widths, RESERVED,
};
pub use summary::{
    gap_cause, EventCount, FaultLine, FrameKeeping, Gap, LinkHop, NodeTiming, Percentiles,
    SegmentSummary, SourceCount, StreamStats, Summary, SummaryBuilder, TopicCount, Tracking,
    FIRST_GAPS, MAX_FAULT_LINES, SEGMENT_BREAK,
};
pub use window::{FrameWindow, WindowAt};
pub use writer::{LogAppendError, LogCreateError, LogError, LogFlushError, LogWriter};
