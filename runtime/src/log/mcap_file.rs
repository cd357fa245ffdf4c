//! MCAP export: a log as Foxglove Studio, PlotJuggler and the `mcap` CLI open it.
//!
//! Layout of the file (written with the `mcap` crate, chunked and indexed so viewers seek):
//! - one **channel per topic and source**, `/<topic>/<source>` (`/sensors/plant`,
//!   `/heartbeat/controller`, `/event/actuator`), JSON-encoded messages (`message_encoding =
//!   "json"`), which every common viewer decodes without plugins;
//! - one **schema per topic** (`aeroloop.<topic>`, a JSON Schema): the common fields `frame`,
//!   `seq`, `source`, `sample_time_s`, `flags`, the measured `publish_ns`, `receive_ns`,
//!   `exec_ns` (CLOCK_MONOTONIC, from the sample's wall-clock record, absent when it is
//!   missing), then the topic's value columns named as the scenario names its signals (the same
//!   names as the CSV's, [`super::signals`]), each with its unit as its `description`;
//! - **log time = simulated time** (the sample's `sample_time_ns`), publish time = the measured
//!   publish stamp where the log has one;
//! - the run's **provenance** in a metadata record named `aeroloop`: scenario path and text,
//!   seed, run id, version, mode, host, start time, the log's format version.
//!
//! A non-finite value (a corrupted sample the log kept) is JSON `null`: JSON has no NaN.
//! Compression is off: the crate's codecs are C libraries, and a log's samples are small.
use super::export::{tick_text, widths_of, with_stamps, ExportError};
use super::reader::{LogReader, TailState};
use super::signals::{
    source_name, topic_index, value_cells, value_columns, Cell, Column, TopicWidths, Widths,
};
use aeroloop_schemas::record::{LogHeader, Record, SignalNames, WallClockStamp, FORMAT_VERSION};
use aeroloop_schemas::{Heartbeat, Topic, HOP_TOPICS};
use serde_json::{json, Map, Value};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// One channel written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapChannel {
    /// Its MCAP topic, `/<topic>/<source>`.
    pub name: String,
    /// The log's topic.
    pub topic: Topic,
    /// The sample source's node id.
    pub source: u16,
    /// Messages written.
    pub messages: u64,
}

/// What an MCAP export wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct McapStats {
    /// The file.
    pub path: PathBuf,
    /// The channels, in the order they first appear in the log.
    pub channels: Vec<McapChannel>,
    /// How the log ends (messages stop at a torn tail).
    pub tail: TailState,
    /// Records skipped in the middle of the log.
    pub damaged: usize,
}

/// The name of the metadata record holding the run's provenance.
pub const MCAP_PROVENANCE: &str = "aeroloop";

/// The JSON Schema of `topic`'s messages ([`sample_json`]), its value columns `columns`.
pub fn topic_json_schema(topic: Topic, columns: &[Column]) -> Value {
    let mut props = Map::new();
    let mut put = |name: &str, kind: &str, description: &str| {
        let mut p = Map::new();
        p.insert("type".into(), json!(kind));
        if !description.is_empty() {
            p.insert("description".into(), json!(description));
        }
        props.insert(name.to_string(), Value::Object(p));
    };
    put(
        "frame",
        "integer",
        "the scheduler's tick the sample belongs to",
    );
    put("seq", "integer", "the producer's sequence number");
    put("source", "string", "the node that published it");
    put("sample_time_s", "number", "s (simulated)");
    put("flags", "integer", "");
    for stamp in ["publish_ns", "receive_ns", "exec_ns"] {
        put(stamp, "integer", "ns, CLOCK_MONOTONIC (measured)");
    }
    if topic == Topic::Heartbeat {
        for t in (0..HOP_TOPICS).filter_map(Heartbeat::hop_topic) {
            put(
                &format!("hop_{}_ns", t.name()),
                "integer",
                "ns, the hop of this link into the node (measured)",
            );
        }
    }
    for c in columns {
        put(
            &c.name,
            if c.integer { "integer" } else { "number" },
            &c.unit,
        );
    }
    match topic {
        Topic::Tick => {
            for t in ["links", "link_status", "link_delay_ticks", "orders"] {
                put(t, "string", "");
            }
        }
        Topic::Event => put("text", "string", ""),
        _ => {}
    }
    json!({
        "title": format!("aeroloop {}", topic.name()),
        "type": "object",
        "properties": Value::Object(props),
    })
}

struct Channels {
    ids: BTreeMap<(u16, u16), (u16, usize)>,
    written: Vec<McapChannel>,
    schemas: [Option<u16>; Topic::ALL.len()],
    columns: Vec<Vec<Column>>,
}

struct McapSink<'a> {
    writer: mcap::Writer<BufWriter<File>>,
    path: &'a Path,
    widths: TopicWidths,
    channels: Channels,
    cells: Vec<Cell>,
}

impl McapSink<'_> {
    fn error(&self, e: mcap::McapError) -> ExportError {
        ExportError::Write {
            path: self.path.to_path_buf(),
            source: std::io::Error::other(e),
        }
    }

    fn channel(&mut self, topic: Topic, source: u16) -> Result<(u16, usize), ExportError> {
        if let Some(id) = self.channels.ids.get(&(topic as u16, source)) {
            return Ok(*id);
        }
        let ti = topic_index(topic);
        let schema = match self.channels.schemas[ti] {
            Some(s) => s,
            None => {
                let data = topic_json_schema(topic, &self.channels.columns[ti]).to_string();
                let s = self
                    .writer
                    .add_schema(
                        &format!("aeroloop.{}", topic.name()),
                        "jsonschema",
                        data.as_bytes(),
                    )
                    .map_err(|e| self.error(e))?;
                self.channels.schemas[ti] = Some(s);
                s
            }
        };
        let name = format!("/{}/{}", topic.name(), source_name(source));
        let meta = BTreeMap::from([
            ("topic".to_string(), topic.name().to_string()),
            ("source".to_string(), source_name(source)),
        ]);
        let id = self
            .writer
            .add_channel(schema, &name, "json", &meta)
            .map_err(|e| self.error(e))?;
        let at = self.channels.written.len();
        self.channels.written.push(McapChannel {
            name,
            topic,
            source,
            messages: 0,
        });
        self.channels.ids.insert((topic as u16, source), (id, at));
        Ok((id, at))
    }

    fn write(
        &mut self,
        record: &Record,
        stamp: Option<&WallClockStamp>,
    ) -> Result<(), ExportError> {
        let (Some(topic), Some(h)) = (record.topic(), record.header()) else {
            return Ok(());
        };
        let (id, at) = self.channel(topic, h.source)?;
        let ti = topic_index(topic);
        let m = sample_json(
            record,
            stamp,
            self.widths[ti],
            &self.channels.columns[ti],
            &mut self.cells,
        );
        let data = m.to_string();
        let log_time = u64::try_from(h.sample_time_ns).unwrap_or(0);
        let header = mcap::records::MessageHeader {
            channel_id: id,
            // MCAP's sequence is 32 bits; the log's own `seq` is in the message.
            sequence: h.seq as u32,
            log_time,
            publish_time: stamp.map_or(log_time, |s| s.publish_ns),
        };
        self.writer
            .write_to_known_channel(&header, data.as_bytes())
            .map_err(|e| self.error(e))?;
        self.channels.written[at].messages += 1;
        Ok(())
    }
}

/// A sample as the JSON object of its topic's schema ([`topic_json_schema`]): the common
/// fields, the measured stamps when `stamp` is given, the value columns (`columns`, for arrays
/// of widths `w`; an entry past the sample's length is left out, a non-finite value is `null`)
/// and the tick's or event's text. `cells` is scratch space. The message of the MCAP export, of
/// `aeroloop topic echo --json` and of the live view.
pub fn sample_json(
    record: &Record,
    stamp: Option<&WallClockStamp>,
    w: Widths,
    columns: &[Column],
    cells: &mut Vec<Cell>,
) -> Value {
    let (Some(topic), Some(h)) = (record.topic(), record.header()) else {
        return Value::Null;
    };
    let mut m = Map::new();
    m.insert("frame".into(), json!(h.frame));
    m.insert("seq".into(), json!(h.seq));
    m.insert("source".into(), json!(source_name(h.source)));
    m.insert("sample_time_s".into(), json!(h.sample_time_ns as f64 / 1e9));
    m.insert("flags".into(), json!(h.flags));
    if let Some(s) = stamp {
        m.insert("publish_ns".into(), json!(s.publish_ns));
        m.insert("receive_ns".into(), json!(s.receive_ns));
        m.insert("exec_ns".into(), json!(s.exec_ns));
        if topic == Topic::Heartbeat {
            for (i, t) in (0..HOP_TOPICS)
                .filter_map(|i| Heartbeat::hop_topic(i).map(|t| (i, t)))
                .map(|(i, t)| (s.hop_ns[i], t))
            {
                m.insert(format!("hop_{}_ns", t.name()), json!(i));
            }
        }
    }
    cells.clear();
    value_cells(record, w, cells);
    for (c, cell) in columns.iter().zip(cells.iter()) {
        match *cell {
            Cell::Empty => {}
            Cell::Int(i) => {
                m.insert(c.name.clone(), json!(i));
            }
            // serde_json writes a non-finite float as null.
            Cell::Num(x) => {
                m.insert(c.name.clone(), json!(x));
            }
        }
    }
    match record {
        Record::Tick(t) => {
            let [links, status, delays, orders] = tick_text(t);
            m.insert("links".into(), json!(links));
            m.insert("link_status".into(), json!(status));
            m.insert("link_delay_ticks".into(), json!(delays));
            m.insert("orders".into(), json!(orders));
        }
        Record::Event(e) => {
            m.insert("text".into(), json!(e.text()));
        }
        _ => {}
    }
    Value::Object(m)
}

fn provenance(h: &LogHeader) -> BTreeMap<String, String> {
    BTreeMap::from([
        ("scenario_path".to_string(), h.scenario_path.clone()),
        ("scenario".to_string(), h.scenario_text.clone()),
        ("seed".to_string(), h.seed.to_string()),
        ("run_id".to_string(), h.provenance.run_id.clone()),
        (
            "aeroloop_version".to_string(),
            h.provenance.aeroloop_version.clone(),
        ),
        ("mode".to_string(), h.provenance.mode.clone()),
        ("host".to_string(), h.provenance.host.clone()),
        (
            "started_wall_ns".to_string(),
            h.provenance.started_wall_ns.to_string(),
        ),
        ("log_format_version".to_string(), FORMAT_VERSION.to_string()),
    ])
}

/// Exports the log at `log` as the MCAP file `out` (replaced if it exists). Reads the log twice:
/// once for the array widths, once for the messages.
pub fn export_mcap(log: &Path, out: &Path) -> Result<McapStats, ExportError> {
    let (widths, names): (TopicWidths, SignalNames) = widths_of(log)?;
    let mut reader = LogReader::open(log)?;
    let file = File::create(out).map_err(|source| ExportError::Write {
        path: out.to_path_buf(),
        source,
    })?;
    let writer = mcap::WriteOptions::new()
        .compression(None)
        .profile("aeroloop")
        .create(BufWriter::new(file))
        .map_err(|e| ExportError::Write {
            path: out.to_path_buf(),
            source: std::io::Error::other(e),
        })?;
    let columns = Topic::ALL
        .iter()
        .map(|t| value_columns(*t, widths[topic_index(*t)], &names))
        .collect();
    let mut sink = McapSink {
        writer,
        path: out,
        widths,
        channels: Channels {
            ids: BTreeMap::new(),
            written: Vec::new(),
            schemas: [None; Topic::ALL.len()],
            columns,
        },
        cells: Vec::new(),
    };
    let meta = mcap::records::Metadata {
        name: MCAP_PROVENANCE.to_string(),
        metadata: provenance(reader.header()),
    };
    sink.writer
        .write_metadata(&meta)
        .map_err(|e| sink.error(e))?;
    with_stamps(&mut reader, |record, stamp| sink.write(record, stamp))?;
    sink.writer.finish().map_err(|e| sink.error(e))?;
    Ok(McapStats {
        path: out.to_path_buf(),
        channels: sink.channels.written,
        tail: reader.tail().cloned().unwrap_or(TailState::Clean),
        damaged: reader.damaged().len(),
    })
}
