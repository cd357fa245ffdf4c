//! Framing of the log file: header, records, and the split of deterministic content from wall-clock
//! times.
//!
//! File layout (all integers little-endian):
//! ```text
//! MAGIC (8 bytes) | header_len: u32 | header_crc: u32 | header (postcard LogHeader)
//! record*:  payload_len: u32 | crc32: u32 | kind: u16 | payload (postcard)
//! ```
//! The record CRC covers the kind and the payload. A record of kind `1..=8` is a sample of that
//! [`Topic`] whose header has `publish_ns` (and a heartbeat's `exec_ns` and `hop_ns`) zeroed: it depends only on
//! the scenario and seed. The measured times of that sample — publish, receive, execution, on
//! CLOCK_MONOTONIC — follow it in a "wall-clock" record of kind [`WALL_CLOCK_KIND`]. A reader that skips wall-clock records (and the header's provenance) sees
//! the same bytes for two lockstep runs of one scenario and seed.
//!
//! Framing is written by hand: it is twelve bytes of fixed layout, and a torn tail must be detected
//! record by record, which general container formats do not give us.
use crate::samples::*;
use crate::{Topic, Validate};
use serde::{Deserialize, Serialize};

/// The first bytes of every aeroloop log.
pub const MAGIC: [u8; 8] = *b"AEROLOG\0";
/// Version of this file format. 5: heartbeats carry their sender's incarnation; 6: ticks carry
/// the corruption injected into each node; 7: ticks carry the sensor and surface faults injected
/// from outside, an event's text holds 64 bytes; 8: ticks carry the frame each node was moved
/// to its slower rate group from; 9: the header names every signal ([`SignalNames`]) (an older
/// log is refused by version rather than misread).
pub const FORMAT_VERSION: u32 = 9;
/// Record kind of a [`WallClockStamp`].
pub const WALL_CLOCK_KIND: u16 = 0x100;
/// Bytes of a record's frame before the payload.
pub const RECORD_PREFIX: usize = 10;
/// Largest payload a record may carry (samples are far smaller; this bounds a corrupt length).
pub const MAX_RECORD_PAYLOAD: usize = 4096;

/// Description of one sample schema, kept in the header so a log explains itself.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct SchemaDescription {
    /// Record kind / topic id.
    pub topic: u16,
    /// Topic name.
    pub name: String,
    /// Schema version.
    pub version: u16,
    /// In-memory size of the `#[repr(C)]` type, bytes.
    pub size: u32,
    /// Rust type name and field list.
    pub fields: String,
}

/// Where and when a run was made: wall-clock and host facts, never compared between runs.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Provenance {
    /// The run id.
    pub run_id: String,
    /// Wall clock at the start of the run, ns since the Unix epoch.
    pub started_wall_ns: u64,
    /// Host name.
    pub host: String,
    /// aeroloop version.
    pub aeroloop_version: String,
    /// Mode: "lockstep" or "in-process".
    pub mode: String,
}

/// The log's header.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LogHeader {
    /// [`FORMAT_VERSION`] of the writer.
    pub format_version: u32,
    /// The schemas of the records that may follow.
    pub schemas: Vec<SchemaDescription>,
    /// The scenario file's path as given.
    pub scenario_path: String,
    /// The scenario file's text as given.
    pub scenario_text: String,
    /// The run's seed.
    pub seed: u64,
    /// The run's provenance.
    pub provenance: Provenance,
    /// What each entry of the topics' arrays is, as the scenario names it.
    pub signals: SignalNames,
}

/// One named signal: an entry of a sample's array.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Signal {
    /// Its name as the scenario gives it, unit suffix included where the scenario has one
    /// (`phi_rad`, `q_rad_s`, `elevator_left`).
    pub name: String,
    /// Its unit (`rad`, `rad/s`, `deg`, `ft`, `%`); empty where the scenario gives none
    /// (study 001's normalised scalar plant).
    pub unit: String,
}

impl Signal {
    /// A signal whose unit is read off its name's suffix (`q_rad_s` → `rad/s`, see
    /// [`unit_of`]).
    #[must_use]
    pub fn named(name: &str) -> Signal {
        Signal {
            name: name.to_string(),
            unit: unit_of(name).to_string(),
        }
    }

    /// A signal with its unit given.
    #[must_use]
    pub fn with_unit(name: &str, unit: &str) -> Signal {
        Signal {
            name: name.to_string(),
            unit: unit.to_string(),
        }
    }
}

/// The unit a signal's name ends in, by the naming the F-16 model and the scenarios use
/// (`vt_ft_s`, `alpha_rad`, `p_rad_s`, `altitude_ft`, `power_pct`, `elevator_deg`); empty when
/// the name carries none.
#[must_use]
pub fn unit_of(name: &str) -> &'static str {
    const SUFFIXES: [(&str, &str); 10] = [
        ("_rad_s", "rad/s"),
        ("_deg_s", "deg/s"),
        ("_ft_s", "ft/s"),
        ("_m_s", "m/s"),
        ("_rad", "rad"),
        ("_deg", "deg"),
        ("_ft", "ft"),
        ("_m", "m"),
        ("_pct", "%"),
        ("_s", "s"),
    ];
    SUFFIXES
        .iter()
        .find(|(suffix, _)| name.len() > suffix.len() && name.ends_with(suffix))
        .map_or("", |(_, unit)| unit)
}

/// The names of a run's signals, per array of the samples that carry them, in array order.
/// Written by the launcher from the scenario; a list shorter than a sample's array (or empty)
/// leaves the rest unnamed, and the tools then call an entry by its array and index (`y3`).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct SignalNames {
    /// The sensors' values (the plant's outputs, or the `[sensors]` set's readings).
    pub sensors: Vec<Signal>,
    /// The estimate's state values.
    pub estimate: Vec<Signal>,
    /// The estimate's parameters (ε̂, or the identified θ̂ channel by channel).
    pub parameters: Vec<Signal>,
    /// The actuator commands (the controller's virtual controls).
    pub commands: Vec<Signal>,
    /// The surfaces whose positions, rates and effective deflections (effectiveness ·
    /// position) the actuator publishes.
    pub surfaces: Vec<Signal>,
    /// The controller's tracked channels (its telemetry's `x_m` and `e`).
    pub tracked: Vec<Signal>,
    /// The controller's references (its telemetry's `r`).
    pub references: Vec<Signal>,
}

/// The measured times of one sample, kept apart from its content: every stamp is
/// CLOCK_MONOTONIC, ns ("wall-clock" as opposed to simulated time).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct WallClockStamp {
    /// Topic of the sample.
    pub topic: u16,
    /// Source node of the sample.
    pub source: u16,
    /// Frame of the sample.
    pub frame: u64,
    /// Sequence number of the sample.
    pub seq: u64,
    /// When it was published.
    pub publish_ns: u64,
    /// When the logger received it.
    pub receive_ns: u64,
    /// How long the step that made it took (heartbeats; 0 for other samples).
    pub exec_ns: u64,
    /// A heartbeat's hop latencies into its node ([`Heartbeat::hop_ns`]); zeros otherwise.
    #[serde(with = "crate::trimmed")]
    pub hop_ns: [u64; HOP_TOPICS],
}

/// A decoded record.
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(
    clippy::large_enum_variant,
    reason = "the tick's link table (24 links of 24 bytes) makes it the largest; records are decoded one at a time, and boxing it would allocate per tick read"
)]
pub enum Record {
    /// A tick.
    Tick(Tick),
    /// Plant sensors.
    Sensors(Sensors),
    /// State estimate.
    Estimate(Estimate),
    /// Actuator command.
    ActuatorCommand(ActuatorCommand),
    /// Surface positions.
    SurfacePositions(SurfacePositions),
    /// Controller telemetry.
    ControllerTelemetry(ControllerTelemetry),
    /// Heartbeat.
    Heartbeat(Heartbeat),
    /// Event.
    Event(Event),
    /// Wall-clock times of the previous sample.
    WallClock(WallClockStamp),
}

impl Record {
    /// The sample topic, or None for a wall-clock record.
    #[must_use]
    pub fn topic(&self) -> Option<Topic> {
        Some(match self {
            Record::Tick(_) => Topic::Tick,
            Record::Sensors(_) => Topic::Sensors,
            Record::Estimate(_) => Topic::Estimate,
            Record::ActuatorCommand(_) => Topic::ActuatorCommand,
            Record::SurfacePositions(_) => Topic::SurfacePositions,
            Record::ControllerTelemetry(_) => Topic::ControllerTelemetry,
            Record::Heartbeat(_) => Topic::Heartbeat,
            Record::Event(_) => Topic::Event,
            Record::WallClock(_) => return None,
        })
    }

    /// The sample's header, or None for a wall-clock record.
    #[must_use]
    pub fn header(&self) -> Option<&crate::Header> {
        Some(match self {
            Record::Tick(s) => s.header(),
            Record::Sensors(s) => s.header(),
            Record::Estimate(s) => s.header(),
            Record::ActuatorCommand(s) => s.header(),
            Record::SurfacePositions(s) => s.header(),
            Record::ControllerTelemetry(s) => s.header(),
            Record::Heartbeat(s) => s.header(),
            Record::Event(s) => s.header(),
            Record::WallClock(_) => return None,
        })
    }
}

/// Why bytes could not be decoded as a record or header.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    /// Fewer bytes than the frame announces: a torn tail.
    #[error("truncated record: {needed} bytes needed, {available} available")]
    Truncated {
        /// Bytes the frame needs.
        needed: usize,
        /// Bytes present.
        available: usize,
    },
    /// The length field is larger than any record can be.
    #[error("record length {0} exceeds the maximum of {MAX_RECORD_PAYLOAD}")]
    TooLong(usize),
    /// The checksum does not match the bytes.
    #[error("checksum mismatch (stored {stored:#010x}, computed {computed:#010x})")]
    Checksum {
        /// Checksum in the frame.
        stored: u32,
        /// Checksum of the bytes.
        computed: u32,
    },
    /// The kind is not a known topic or wall-clock record.
    #[error("unknown record kind {0:#06x}")]
    UnknownKind(u16),
    /// The payload does not decode as its kind.
    #[error("payload of kind {kind:#06x} does not decode: {reason}")]
    Payload {
        /// The record kind.
        kind: u16,
        /// postcard's reason.
        reason: String,
    },
    /// The file does not start with [`MAGIC`].
    #[error("not an aeroloop log (bad magic)")]
    BadMagic,
    /// The header's format version is not one this reader understands.
    #[error("log format version {0} is not supported (this reader knows {FORMAT_VERSION})")]
    UnsupportedVersion(u32),
}

/// Encodes records into a reusable buffer without allocating once the buffer has grown to its
/// working size (a sample's postcard form is encoded into a stack scratch buffer first).
#[derive(Debug, Default)]
pub struct RecordEncoder {
    buf: Vec<u8>,
    /// Records that could not be encoded at all (counted, never silently dropped).
    unencoded: u64,
}

/// Scratch size for one encoded payload.
const SCRATCH: usize = 1024;

impl RecordEncoder {
    /// An encoder whose buffer starts with `capacity` bytes reserved.
    #[must_use]
    pub fn with_capacity(capacity: usize) -> Self {
        RecordEncoder {
            buf: Vec::with_capacity(capacity),
            unencoded: 0,
        }
    }

    /// Appends a sample record (with `publish_ns` zeroed) followed by its wall-clock record.
    pub fn push_sample<S: Sample>(&mut self, sample: &S, receive_ns: u64) {
        let mut det = *sample;
        let publish_ns = det.header().publish_ns;
        det.header_mut().publish_ns = 0;
        let measured = det.take_measured();
        self.push_payload(S::TOPIC as u16, &det);
        let h = det.header();
        let stamp = WallClockStamp {
            topic: S::TOPIC as u16,
            source: h.source,
            frame: h.frame,
            seq: h.seq,
            publish_ns,
            receive_ns,
            exec_ns: measured.exec_ns,
            hop_ns: measured.hop_ns,
        };
        self.push_payload(WALL_CLOCK_KIND, &stamp);
    }

    fn push_payload<T: Serialize>(&mut self, kind: u16, value: &T) {
        let mut scratch = [0u8; SCRATCH];
        // Every sample type is far below SCRATCH bytes in postcard form, so the stack buffer
        // serves; one that is not is encoded on the heap instead (the encoder runs in the logger,
        // never in a step), and one postcard cannot encode at all is counted ([`Self::unencoded`]),
        // never dropped silently.
        let heap;
        let payload: &[u8] = match postcard::to_slice(value, &mut scratch) {
            Ok(p) => p,
            Err(_) => match postcard::to_allocvec(value) {
                Ok(v) => {
                    heap = v;
                    &heap
                }
                Err(_) => {
                    self.unencoded += 1;
                    return;
                }
            },
        };
        if payload.len() > MAX_RECORD_PAYLOAD {
            // The reader would refuse it as damage: counted here instead.
            self.unencoded += 1;
            return;
        }
        let kind_bytes = kind.to_le_bytes();
        let mut h = crc32fast::Hasher::new();
        h.update(&kind_bytes);
        h.update(payload);
        let crc = h.finalize();
        self.buf
            .extend_from_slice(&(payload.len() as u32).to_le_bytes());
        self.buf.extend_from_slice(&crc.to_le_bytes());
        self.buf.extend_from_slice(&kind_bytes);
        self.buf.extend_from_slice(payload);
    }

    /// The encoded bytes not yet taken.
    #[must_use]
    pub fn bytes(&self) -> &[u8] {
        &self.buf
    }

    /// How many records could not be encoded since the encoder was made (their samples are not
    /// in the bytes; the logger reports the count).
    #[must_use]
    pub fn unencoded(&self) -> u64 {
        self.unencoded
    }

    /// Forgets the encoded bytes, keeping the buffer's capacity.
    pub fn clear(&mut self) {
        self.buf.clear();
    }
}

/// Encodes the file's leading bytes: magic, header length, header checksum, header.
pub fn encode_file_header(header: &LogHeader) -> Result<Vec<u8>, postcard::Error> {
    let body = postcard::to_allocvec(header)?;
    let mut out = Vec::with_capacity(16 + body.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

fn u32_at(bytes: &[u8], at: usize) -> u32 {
    let mut b = [0u8; 4];
    b.copy_from_slice(&bytes[at..at + 4]);
    u32::from_le_bytes(b)
}

/// Decodes the file header from the start of `bytes`; returns it and the bytes it used.
pub fn decode_file_header(bytes: &[u8]) -> Result<(LogHeader, usize), RecordError> {
    if bytes.len() < 16 {
        return Err(RecordError::Truncated {
            needed: 16,
            available: bytes.len(),
        });
    }
    if bytes[..8] != MAGIC {
        return Err(RecordError::BadMagic);
    }
    let len = u32_at(bytes, 8) as usize;
    let stored = u32_at(bytes, 12);
    let end = 16usize.saturating_add(len);
    if bytes.len() < end {
        return Err(RecordError::Truncated {
            needed: end,
            available: bytes.len(),
        });
    }
    let body = &bytes[16..end];
    let computed = crc32fast::hash(body);
    if computed != stored {
        return Err(RecordError::Checksum { stored, computed });
    }
    let payload_error = |e: postcard::Error| RecordError::Payload {
        kind: 0,
        reason: e.to_string(),
    };
    // The version first: another version's header need not decode as this one's.
    let (version, _) = postcard::take_from_bytes::<u32>(body).map_err(payload_error)?;
    if version != FORMAT_VERSION {
        return Err(RecordError::UnsupportedVersion(version));
    }
    let header: LogHeader = postcard::from_bytes(body).map_err(payload_error)?;
    Ok((header, end))
}

/// One framed record as found in the file: its kind, raw payload and total framed length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawRecord<'a> {
    /// Record kind.
    pub kind: u16,
    /// The payload bytes.
    pub payload: &'a [u8],
    /// Bytes the framed record occupies.
    pub framed_len: usize,
}

impl RawRecord<'_> {
    /// Whether the record is a wall-clock record (non-deterministic content).
    #[must_use]
    pub fn is_wall_clock(&self) -> bool {
        self.kind == WALL_CLOCK_KIND
    }
}

/// Splits the next framed record off `bytes`, checking length and checksum.
pub fn split_record(bytes: &[u8]) -> Result<RawRecord<'_>, RecordError> {
    if bytes.len() < RECORD_PREFIX {
        return Err(RecordError::Truncated {
            needed: RECORD_PREFIX,
            available: bytes.len(),
        });
    }
    let len = u32_at(bytes, 0) as usize;
    if len > MAX_RECORD_PAYLOAD {
        return Err(RecordError::TooLong(len));
    }
    let stored = u32_at(bytes, 4);
    let kind = u16::from_le_bytes([bytes[8], bytes[9]]);
    let end = RECORD_PREFIX + len;
    if bytes.len() < end {
        return Err(RecordError::Truncated {
            needed: end,
            available: bytes.len(),
        });
    }
    let payload = &bytes[RECORD_PREFIX..end];
    let mut h = crc32fast::Hasher::new();
    h.update(&bytes[8..10]);
    h.update(payload);
    let computed = h.finalize();
    if computed != stored {
        return Err(RecordError::Checksum { stored, computed });
    }
    Ok(RawRecord {
        kind,
        payload,
        framed_len: end,
    })
}

fn decode_as<S: Sample + Validate>(kind: u16, payload: &[u8]) -> Result<S, RecordError> {
    postcard::from_bytes::<S>(payload).map_err(|e| RecordError::Payload {
        kind,
        reason: e.to_string(),
    })
}

/// Decodes a raw record's payload.
pub fn decode_record(raw: &RawRecord<'_>) -> Result<Record, RecordError> {
    let (k, p) = (raw.kind, raw.payload);
    if k == WALL_CLOCK_KIND {
        return postcard::from_bytes(p)
            .map(Record::WallClock)
            .map_err(|e| RecordError::Payload {
                kind: k,
                reason: e.to_string(),
            });
    }
    Ok(
        match Topic::from_id(k).ok_or(RecordError::UnknownKind(k))? {
            Topic::Tick => Record::Tick(decode_as(k, p)?),
            Topic::Sensors => Record::Sensors(decode_as(k, p)?),
            Topic::Estimate => Record::Estimate(decode_as(k, p)?),
            Topic::ActuatorCommand => Record::ActuatorCommand(decode_as(k, p)?),
            Topic::SurfacePositions => Record::SurfacePositions(decode_as(k, p)?),
            Topic::ControllerTelemetry => Record::ControllerTelemetry(decode_as(k, p)?),
            Topic::Heartbeat => Record::Heartbeat(decode_as(k, p)?),
            Topic::Event => Record::Event(decode_as(k, p)?),
            // Not a logged topic: `from_id` never gives it.
            Topic::CoreState => return Err(RecordError::UnknownKind(k)),
        },
    )
}

/// The schema descriptions of every sample type, for the log header.
#[must_use]
pub fn schema_descriptions() -> Vec<SchemaDescription> {
    fn d<S: Sample>(fields: &str) -> SchemaDescription {
        SchemaDescription {
            topic: S::TOPIC as u16,
            name: S::TOPIC.name().to_string(),
            version: S::VERSION,
            size: core::mem::size_of::<S>() as u32,
            fields: format!("{}: {fields}", core::any::type_name::<S>()),
        }
    }
    let h = "header{schema_id,schema_version,source,flags,frame,seq,sample_time_ns,publish_ns}";
    vec![
        d::<Tick>(&format!(
            "{h}, dt_ns, run_mask, tick_flags, link_count, corrupt, due_ns, skipped, slow_us[6], backup_law, part_faults[8]{{kind,index,value}}, slowed_from[6], links[{{topic,consumer,status,link_flags,frame,delay_ticks}}]"
        )),
        d::<Sensors>(&format!("{h}, len, y[16]")),
        d::<Estimate>(&format!(
            "{h}, len, param_len, x[16], params[8], param_variance[8], excitation, estimate_flags"
        )),
        d::<ActuatorCommand>(&format!("{h}, len, u_c[8]")),
        d::<SurfacePositions>(&format!("{h}, len, saturated, u[8], rate[8], effective[8]")),
        d::<ControllerTelemetry>(&format!(
            "{h}, len, r_len, x_m[16], e[16], r[8], theta_norm, u_ad_norm, adaptation_on"
        )),
        d::<Heartbeat>(&format!(
            "{h}, state, frame_done, steps, rejected_inputs, held_inputs, overruns, frames_skipped, late_inputs, exec_ns, hop_ns[tick,sensors,estimate,actuator_command,surface_positions,controller_telemetry] (both kept apart)"
        )),
        d::<Event>(&format!("{h}, severity, code, value, text[32]")),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_payload_past_the_scratch_buffer_is_encoded_on_the_heap_not_dropped() {
        let big = vec![7u8; 3 * SCRATCH];
        let mut enc = RecordEncoder::default();
        enc.push_payload(Topic::Sensors as u16, &big);
        assert_eq!(enc.unencoded(), 0);
        let raw = split_record(enc.bytes()).expect("an intact record");
        let back: Vec<u8> = postcard::from_bytes(raw.payload).expect("decodes");
        assert_eq!(back, big);
        // Past what the reader accepts: counted, not written.
        enc.clear();
        enc.push_payload(Topic::Sensors as u16, &vec![7u8; 2 * MAX_RECORD_PAYLOAD]);
        assert_eq!((enc.unencoded(), enc.bytes().len()), (1, 0));
    }

    fn sensors(frame: u64) -> Sensors {
        let mut s = Sensors::default();
        s.header.schema_id = Topic::Sensors as u16;
        s.header.schema_version = 1;
        s.header.source = 1;
        s.header.frame = frame;
        s.header.publish_ns = 123_456 + frame;
        s.set(&[0.25, -1.5]).unwrap();
        s
    }

    #[test]
    fn sample_round_trips_with_its_wall_clock_apart() {
        let mut enc = RecordEncoder::default();
        enc.push_sample(&sensors(3), 999);
        let bytes = enc.bytes();
        let raw = split_record(bytes).unwrap();
        let Record::Sensors(s) = decode_record(&raw).unwrap() else {
            panic!("not sensors")
        };
        assert_eq!(
            s.header.publish_ns, 0,
            "wall clock must not be in the content"
        );
        assert_eq!(s.values(), &[0.25, -1.5]);
        let raw2 = split_record(&bytes[raw.framed_len..]).unwrap();
        assert!(raw2.is_wall_clock());
        let Record::WallClock(w) = decode_record(&raw2).unwrap() else {
            panic!("not wall clock")
        };
        assert_eq!((w.publish_ns, w.receive_ns, w.frame), (123_459, 999, 3));
        assert_eq!(raw.framed_len + raw2.framed_len, bytes.len());
    }

    #[test]
    fn content_is_independent_of_wall_clock() {
        let mut a = RecordEncoder::default();
        let mut b = RecordEncoder::default();
        let mut s = sensors(1);
        a.push_sample(&s, 1);
        s.header.publish_ns = 777;
        b.push_sample(&s, 2);
        let (ra, rb) = (
            split_record(a.bytes()).unwrap(),
            split_record(b.bytes()).unwrap(),
        );
        assert_eq!(ra, rb);
    }

    #[test]
    fn damage_is_detected() {
        let mut enc = RecordEncoder::default();
        enc.push_sample(&sensors(1), 0);
        let mut bytes = enc.bytes().to_vec();
        let first = split_record(&bytes).unwrap().framed_len;
        assert!(matches!(
            split_record(&bytes[..first - 1]),
            Err(RecordError::Truncated { .. })
        ));
        bytes[RECORD_PREFIX + 2] ^= 0x55;
        assert!(matches!(
            split_record(&bytes),
            Err(RecordError::Checksum { .. })
        ));
        let mut long = bytes.clone();
        long[..4].copy_from_slice(&(1u32 << 20).to_le_bytes());
        assert_eq!(split_record(&long), Err(RecordError::TooLong(1 << 20)));
    }

    #[test]
    fn header_round_trips_and_rejects_foreign_files() {
        let h = LogHeader {
            format_version: FORMAT_VERSION,
            schemas: schema_descriptions(),
            scenario_path: "deploy/x.toml".into(),
            scenario_text: "[run]\n".into(),
            seed: 7,
            provenance: Provenance::default(),
            signals: SignalNames {
                sensors: vec![Signal::named("phi_rad"), Signal::with_unit("x", "")],
                ..SignalNames::default()
            },
        };
        let bytes = encode_file_header(&h).unwrap();
        let (back, used) = decode_file_header(&bytes).unwrap();
        assert_eq!((back, used), (h.clone(), bytes.len()));
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert_eq!(decode_file_header(&bad), Err(RecordError::BadMagic));
        assert!(matches!(
            decode_file_header(&bytes[..bytes.len() - 1]),
            Err(RecordError::Truncated { .. })
        ));
        // A log of format 3 (before the tick carried each link's status and delay) is refused by
        // name, and so is one from a newer writer.
        for other in [FORMAT_VERSION - 1, FORMAT_VERSION + 1] {
            let old = LogHeader {
                format_version: other,
                ..h.clone()
            };
            let err = decode_file_header(&encode_file_header(&old).unwrap()).unwrap_err();
            assert_eq!(err, RecordError::UnsupportedVersion(other));
            assert!(err.to_string().contains(&format!(
                "version {other} is not supported (this reader knows {FORMAT_VERSION})"
            )));
        }
    }

    #[test]
    fn the_largest_samples_fit_the_scratch_buffer() {
        // Every array full and every integer at its maximum: the worst case for postcard's varints.
        let mut tick = Tick {
            dt_ns: u64::MAX,
            run_mask: u32::MAX,
            tick_flags: u32::MAX,
            link_count: u32::MAX,
            ..Default::default()
        };
        tick.links = [LinkRelease {
            topic: u16::MAX,
            consumer: u16::MAX,
            status: u16::MAX,
            link_flags: u16::MAX,
            frame: u64::MAX,
            delay_ticks: u64::MAX,
        }; crate::MAX_LINKS];
        tick.header = crate::Header {
            schema_id: u16::MAX,
            schema_version: u16::MAX,
            source: u16::MAX,
            flags: u16::MAX,
            frame: u64::MAX,
            seq: u64::MAX,
            sample_time_ns: i64::MIN,
            publish_ns: u64::MAX,
        };
        let mut tel = ControllerTelemetry {
            header: tick.header,
            len: u32::MAX,
            r_len: u32::MAX,
            adaptation_on: u32::MAX,
            ..Default::default()
        };
        tel.x_m = [f64::MAX; crate::MAX_STATES];
        tel.e = [f64::MAX; crate::MAX_STATES];
        tel.r = [f64::MAX; crate::MAX_SURFACES];
        for (name, len) in [
            ("tick", postcard::to_allocvec(&tick).unwrap().len()),
            (
                "controller_telemetry",
                postcard::to_allocvec(&tel).unwrap().len(),
            ),
        ] {
            assert!(
                len <= SCRATCH,
                "{name}: {len} bytes exceed the scratch buffer of {SCRATCH}"
            );
        }
        let mut enc = RecordEncoder::default();
        enc.push_sample(&tick, u64::MAX);
        enc.push_sample(&tel, u64::MAX);
        let first = split_record(enc.bytes()).unwrap();
        assert_eq!(
            decode_record(&first).unwrap().header().unwrap().seq,
            u64::MAX
        );
    }

    #[test]
    fn every_sample_type_fits_the_scratch_buffer() {
        let mut enc = RecordEncoder::default();
        enc.push_sample(&Tick::default(), 0);
        enc.push_sample(&ControllerTelemetry::default(), 0);
        enc.push_sample(&Event::new(0, 1, 0.0, "x"), 0);
        let mut rest = enc.bytes();
        let mut n = 0;
        while !rest.is_empty() {
            let r = split_record(rest).unwrap();
            decode_record(&r).unwrap();
            rest = &rest[r.framed_len..];
            n += 1;
        }
        assert_eq!(n, 6);
    }
}
