//! Tests of the log module: write, read, summarise, export.
use super::*;
use aeroloop_schemas::record::{
    schema_descriptions, LogHeader, Provenance, Record, RecordEncoder, FORMAT_VERSION,
};
use aeroloop_schemas::{
    event_code, severity, ActuatorCommand, ControllerTelemetry, Event, Heartbeat, NodeRole, Sample,
    Sensors, Tick,
};
use std::path::{Path, PathBuf};

fn header(run_id: &str, started: u64) -> LogHeader {
    LogHeader {
        format_version: FORMAT_VERSION,
        schemas: schema_descriptions(),
        scenario_path: "deploy/test.toml".into(),
        scenario_text: "[run]\nname = \"t\"\n".into(),
        seed: 7,
        provenance: Provenance {
            run_id: run_id.into(),
            started_wall_ns: started,
            host: format!("host-{run_id}"),
            aeroloop_version: "0.1.0".into(),
            mode: "lockstep".into(),
        },
        signals: Default::default(),
    }
}

/// Stamps a header the way a node shell does.
fn stamp<S: Sample>(mut s: S, frame: u64, seq: u64, dt_ns: i64, wall: u64) -> S {
    let h = s.header_mut();
    h.frame = frame;
    h.seq = seq;
    h.sample_time_ns = frame as i64 * dt_ns;
    h.flags = aeroloop_schemas::flags::VALID;
    h.publish_ns = wall;
    s
}

const DT: i64 = 10_000_000; // 10 ms

/// u_c per frame; e per frame (two entries each).
const U_C: [f64; 4] = [0.0, 1.0, -2.0, 2.0];
const E: [[f64; 2]; 4] = [[1.0, -1.0], [2.0, 0.0], [0.0, -3.0], [1.0, 1.0]];

/// Writes four frames; `wall` offsets every wall-clock time. Heartbeat seq of the plant skips
/// frame 2 (a gap 1 -> 3). One event at frame 2.
fn write_log(path: &Path, run_id: &str, wall: u64) -> Vec<u8> {
    let mut w = LogWriter::create(path, &header(run_id, wall)).unwrap();
    let mut enc = RecordEncoder::default();
    for f in 0..4u64 {
        let wl = wall + f * 1000;
        enc.clear();
        let mut tick = Tick::blank(NodeRole::Scheduler);
        tick.dt_ns = DT as u64;
        tick.run_mask = 0b11_1111;
        enc.push_sample(&stamp(tick, f, f, DT, wl), wl + 1);
        let mut s = Sensors::blank(NodeRole::Plant);
        s.set(&[0.5 * f as f64, -0.25]).unwrap();
        enc.push_sample(&stamp(s, f, f, DT, wl + 2), wl + 3);
        let mut c = ActuatorCommand::blank(NodeRole::Controller);
        c.set(&[U_C[f as usize]]).unwrap();
        enc.push_sample(&stamp(c, f, f, DT, wl + 4), wl + 5);
        let mut t = ControllerTelemetry::blank(NodeRole::Controller);
        t.len = 2;
        t.e[..2].copy_from_slice(&E[f as usize]);
        t.x_m[..2].copy_from_slice(&[0.1, 0.2]);
        t.r_len = 1;
        t.r[0] = 1.0;
        t.theta_norm = 0.1 * f as f64;
        enc.push_sample(&stamp(t, f, f, DT, wl + 6), wl + 7);
        let hb_seq = [0, 1, 3, 4][f as usize];
        let mut hb = Heartbeat::blank(NodeRole::Plant);
        hb.frame_done = f;
        // The plant received its tick 100·(f+1) ns and its surfaces 2 µs after they were published.
        hb.hop_ns[Heartbeat::hop_slot(aeroloop_schemas::Topic::Tick).unwrap()] = 100 * (f + 1);
        hb.hop_ns[Heartbeat::hop_slot(aeroloop_schemas::Topic::SurfacePositions).unwrap()] = 2_000;
        enc.push_sample(&stamp(hb, f, hb_seq, DT, wl + 8), wl + 9);
        if f == 2 {
            let mut ev = Event::new(
                severity::WARNING,
                event_code::INPUT_HELD,
                2.0,
                "held, \"x\"",
            );
            ev.header = Event::blank(NodeRole::Estimator).header;
            enc.push_sample(&stamp(ev, f, 0, DT, wl + 10), wl + 11);
        }
        w.append(enc.bytes()).unwrap();
        w.flush().unwrap();
    }
    w.finish().unwrap();
    std::fs::read(path).unwrap()
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn read_all(path: &Path) -> (Vec<LogEntry>, TailState, Vec<Damage>) {
    let mut r = LogReader::open(path).unwrap();
    let entries = r.records().collect::<Result<Vec<_>, _>>().unwrap();
    let tail = r.tail().cloned().unwrap();
    (entries, tail, r.damaged().to_vec())
}

#[test]
fn written_records_read_back_in_order() {
    let dir = tmp();
    let path = dir.path().join("sub/dir/run.alog");
    write_log(&path, "a", 1_000_000);
    let r = LogReader::open(&path).unwrap();
    assert_eq!(r.header(), &header("a", 1_000_000));
    let (entries, tail, damaged) = read_all(&path);
    assert_eq!(tail, TailState::Clean);
    assert!(damaged.is_empty());
    // 4 frames x 5 samples + 1 event, each followed by its wall-clock record.
    assert_eq!(entries.len(), 2 * 21);
    let Record::Sensors(s) = entries[2].record else {
        panic!("expected sensors, got {:?}", entries[2].record)
    };
    assert_eq!(s.values(), &[0.0, -0.25]);
    assert_eq!(s.header.publish_ns, 0, "wall clock kept out of content");
    let Record::WallClock(w) = entries[3].record else {
        panic!("expected the wall-clock record")
    };
    assert_eq!((w.publish_ns, w.receive_ns), (1_000_002, 1_000_003));
    assert!(entries.windows(2).all(|p| p[0].offset < p[1].offset));
    // No temporary file is left next to the log.
    let names: Vec<_> = std::fs::read_dir(path.parent().unwrap())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, vec![std::ffi::OsString::from("run.alog")]);
}

#[test]
fn torn_tail_keeps_the_records_before_it() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    let bytes = write_log(&path, "a", 0);
    let (full, _, _) = read_all(&path);
    let last = full.last().unwrap().offset;
    for cut in [1usize, 3, 11] {
        std::fs::write(&path, &bytes[..bytes.len() - cut]).unwrap();
        let (entries, tail, damaged) = read_all(&path);
        assert_eq!(entries.len(), full.len() - 1, "cut {cut}");
        assert_eq!(entries[..], full[..full.len() - 1]);
        assert!(damaged.is_empty());
        let TailState::Torn {
            offset,
            trailing_bytes,
            ..
        } = tail
        else {
            panic!("cut {cut}: expected a torn tail, got {tail:?}")
        };
        assert_eq!(offset, last);
        assert_eq!(trailing_bytes, bytes.len() as u64 - cut as u64 - last);
    }
    // A checksum failure in the very last record is a torn tail too.
    let mut b = bytes.clone();
    let n = b.len();
    b[n - 1] ^= 0xff;
    std::fs::write(&path, &b).unwrap();
    let (entries, tail, _) = read_all(&path);
    assert_eq!(entries.len(), full.len() - 1);
    assert!(matches!(tail, TailState::Torn { offset, .. } if offset == last));
    // Summary and export carry the tail state.
    assert!(!Summary::from_path(&path).unwrap().tail.is_clean());
}

#[test]
fn damage_in_the_middle_is_skipped_and_reported() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    let mut bytes = write_log(&path, "a", 0);
    let (full, _, _) = read_all(&path);
    // Flip a payload byte of the third record (the first sensors sample).
    let at = full[2].offset as usize + aeroloop_schemas::record::RECORD_PREFIX + 3;
    bytes[at] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let (entries, tail, damaged) = read_all(&path);
    assert_eq!(tail, TailState::Clean);
    assert_eq!(damaged.len(), 1);
    assert_eq!(damaged[0].offset, full[2].offset);
    assert!(
        damaged[0].reason.contains("checksum"),
        "{}",
        damaged[0].reason
    );
    let mut expected = full.clone();
    expected.remove(2);
    assert_eq!(entries, expected);
    let summary = Summary::from_path(&path).unwrap();
    assert_eq!(summary.damaged.len(), 1);
    assert_eq!(
        damaged[0].skipped_bytes,
        full[3].offset - full[2].offset,
        "exactly the damaged record is skipped"
    );
    // Two bad records in a row: the reader resynchronises at the next intact one.
    let at2 = full[3].offset as usize + aeroloop_schemas::record::RECORD_PREFIX + 1;
    bytes[at2] ^= 0x40;
    std::fs::write(&path, &bytes).unwrap();
    let (entries, tail, damaged) = read_all(&path);
    assert_eq!(tail, TailState::Clean);
    let mut expected = full.clone();
    expected.drain(2..4);
    assert_eq!(entries, expected);
    assert_eq!(damaged.len(), 1, "{damaged:?}");
    assert_eq!(damaged[0].offset, full[2].offset);
    assert_eq!(damaged[0].skipped_bytes, full[4].offset - full[2].offset);
}

#[test]
fn a_damaged_length_field_loses_only_its_record() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    let mut bytes = write_log(&path, "a", 0);
    let (full, _, _) = read_all(&path);
    // The length field of a record in the middle: too long, then plausible but wrong.
    let mid = full.len() / 2;
    for (flip, what) in [(0x80u8, 3usize), (0x01, 0)] {
        let mut b = bytes.clone();
        b[full[mid].offset as usize + what] ^= flip;
        std::fs::write(&path, &b).unwrap();
        let (entries, tail, damaged) = read_all(&path);
        assert_eq!(tail, TailState::Clean, "flip {flip:#x} at +{what}");
        let mut expected = full.clone();
        expected.remove(mid);
        assert_eq!(
            entries, expected,
            "flip {flip:#x} at +{what}: only record {mid} is lost"
        );
        assert_eq!(damaged.len(), 1);
        assert_eq!(damaged[0].offset, full[mid].offset);
    }
    // Damage in the last record, with nothing intact after it, is the torn tail: the real end.
    let last = full.last().unwrap().offset as usize;
    bytes[last] ^= 0x80;
    std::fs::write(&path, &bytes).unwrap();
    let (entries, tail, damaged) = read_all(&path);
    assert_eq!(entries, full[..full.len() - 1]);
    assert!(damaged.is_empty());
    assert!(matches!(tail, TailState::Torn { offset, .. } if offset == last as u64));
}

#[test]
fn foreign_files_are_refused() {
    let dir = tmp();
    let path = dir.path().join("garbage.bin");
    std::fs::write(&path, b"this is not a log at all, just some text\n").unwrap();
    assert!(matches!(
        LogReader::open(&path),
        Err(LogReadError::BadMagic { .. })
    ));
    std::fs::write(&path, b"").unwrap();
    assert!(matches!(
        LogReader::open(&path),
        Err(LogReadError::BadMagic { .. })
    ));
    std::fs::write(&path, b"AEROLOG").unwrap();
    assert!(matches!(
        LogReader::open(&path),
        Err(LogReadError::Header { .. })
    ));
    assert!(matches!(
        LogReader::open(&dir.path().join("missing.alog")),
        Err(LogReadError::Open { .. })
    ));
    // A log whose header is cut short.
    let log = dir.path().join("short.alog");
    let bytes = write_log(&log, "a", 0);
    std::fs::write(&log, &bytes[..40]).unwrap();
    let err = LogReader::open(&log).unwrap_err();
    assert!(matches!(err, LogReadError::Header { .. }), "{err}");
    assert!(err.to_string().contains("short.alog"), "{err}");
}

#[test]
fn summary_numbers() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    write_log(&path, "run-1", 5);
    let s = Summary::from_path(&path).unwrap();
    assert_eq!(s.ticks, 4);
    assert_eq!(s.duration_s, 0.03); // last tick at frame 3 x 10 ms
    assert_eq!(
        (s.seed, s.run_id.as_str(), s.mode.as_str()),
        (7, "run-1", "lockstep")
    );
    assert_eq!(s.scenario_path, "deploy/test.toml");
    assert_eq!(s.sample_records, 21);
    assert_eq!(s.wall_clock_records, 21);
    let count = |t: &str| s.samples.iter().find(|c| c.topic == t).unwrap().samples;
    assert_eq!(count("tick"), 4);
    assert_eq!(count("sensors"), 4);
    assert_eq!(count("estimate"), 0);
    assert_eq!(count("event"), 1);
    assert_eq!(
        s.heartbeats,
        vec![SourceCount {
            source: "plant".into(),
            samples: 4
        }]
    );
    assert_eq!(
        s.events_by_source,
        vec![SourceCount {
            source: "estimator".into(),
            samples: 1
        }]
    );
    let hb = s
        .streams
        .iter()
        .find(|st| st.topic == "heartbeat" && st.source == "plant")
        .unwrap();
    assert_eq!(
        (hb.gaps, hb.missing, hb.first_seq, hb.last_seq),
        (1, 1, 0, 4)
    );
    assert_eq!(
        hb.first_gaps,
        vec![Gap {
            after: Some(1),
            next: 3,
            cause: "never received: a full queue dropped them, or the producer did not send".into(),
        }]
    );
    assert!(s
        .streams
        .iter()
        .filter(|st| st.topic != "heartbeat")
        .all(|st| st.gaps == 0));
    // Link hops: the plant's from its heartbeats, the logger's (receive − publish = 1 ns for
    // every sample written above) for every topic it recorded.
    let hop = |t: &str, c: &str| {
        s.frames
            .links
            .iter()
            .find(|l| l.topic == t && l.consumer == c)
            .map(|l| l.hop.clone())
    };
    let plant_tick = hop("tick", "plant").expect("tick → plant");
    assert_eq!(plant_tick.count, 4);
    assert_eq!((plant_tick.p50_us, plant_tick.max_us), (0.2, 0.4));
    let surfaces = hop("surface_positions", "plant").expect("surface_positions → plant");
    assert_eq!((surfaces.count, surfaces.p50_us), (4, 2.0));
    let logged = hop("sensors", "logger").expect("sensors → logger");
    assert_eq!((logged.count, logged.max_us), (4, 0.001));
    assert_eq!(hop("heartbeat", "logger").map(|h| h.count), Some(4));
    assert!(
        hop("sensors", "plant").is_none(),
        "the plant does not consume sensors"
    );
    assert_eq!(
        s.frames.links.len(),
        2 + 6,
        "two plant links, six logged topics"
    );
    // u_c = [0, 1, -2, 2]: TV = 1 + 3 + 4 = 8, max |u_c| = 2.
    assert_eq!(s.tracking.control_tv, 8.0);
    assert_eq!(s.tracking.max_abs_u_c, Some(2.0));
    assert_eq!(s.tracking.command_samples, 4);
    // e entries: 1,-1,2,0,0,-3,1,1 -> sum of squares 1+1+4+0+0+9+1+1 = 17 over 8.
    assert_eq!(s.tracking.e_entries, 8);
    assert_eq!(s.tracking.rms_e, Some((17.0f64 / 8.0).sqrt()));
    assert_eq!(s.tracking.rms_e_first_10s, s.tracking.rms_e);
    assert_eq!(s.tracking.max_abs_e, Some(3.0));
    assert_eq!(
        s.events,
        vec![EventCount {
            code: event_code::INPUT_HELD,
            name: "input_held".into(),
            count: 1
        }]
    );
    assert_eq!(s.tail, TailState::Clean);

    let table = s.render_table();
    for needle in [
        "deploy/test.toml",
        "run-1",
        "0.03 s, 4 ticks",
        "heartbeat/plant",
        "first gaps: 1->3",
        "    cause: never received",
        "total variation 8",
        "max |u_c| 2",
        "max |e| 3",
        "input_held 1",
        "tail        clean",
    ] {
        assert!(table.contains(needle), "{needle:?} missing from\n{table}");
    }
    let json: serde_json::Value = serde_json::from_str(&s.to_json().unwrap()).unwrap();
    assert_eq!(json["tracking"]["control_tv"], 8.0);
    assert_eq!(json["tail"]["state"], "clean");
    assert_eq!(json["ticks"], 4);
}

#[test]
fn empty_log_summarises_to_nothing() {
    let dir = tmp();
    let path = dir.path().join("empty.alog");
    LogWriter::create(&path, &header("e", 0))
        .unwrap()
        .finish()
        .unwrap();
    let s = Summary::from_path(&path).unwrap();
    assert_eq!((s.ticks, s.duration_s, s.sample_records), (0, 0.0, 0));
    assert_eq!(s.tracking.rms_e, None);
    assert_eq!(s.tracking.max_abs_u_c, None);
    assert_eq!(s.tracking.control_tv, 0.0);
    assert!(s.render_table().contains("events      none"));
}

#[test]
fn past_the_cap_the_faults_listed_are_the_first_half_and_the_last_half() {
    // 500 warnings, then the error that ended the run: the first 100 and the last 100 are
    // listed, the 300 between counted, and the error is the last line.
    let dir = tmp();
    let path = dir.path().join("storm.alog");
    let mut w = LogWriter::create(&path, &header("s", 0)).unwrap();
    let mut enc = RecordEncoder::default();
    for f in 0..=500u64 {
        enc.clear();
        let (sev, code) = if f < 500 {
            (severity::WARNING, event_code::INPUT_LOST)
        } else {
            (severity::ERROR, event_code::NODE_DECLARED_FAILED)
        };
        let mut ev = Event::new(sev, code, f as f64, "");
        ev.header = Event::blank(if f < 500 {
            NodeRole::Actuator
        } else {
            NodeRole::Scheduler
        })
        .header;
        enc.push_sample(&stamp(ev, f, f, DT, f), f);
        w.append(enc.bytes()).unwrap();
    }
    w.finish().unwrap();
    let s = Summary::from_path(&path).unwrap();
    assert_eq!(s.faults.len(), MAX_FAULT_LINES);
    assert_eq!(s.faults_not_listed, 501 - MAX_FAULT_LINES as u64);
    let frames: Vec<u64> = s.faults.iter().map(|l| l.frame).collect();
    let half = MAX_FAULT_LINES as u64 / 2;
    let want: Vec<u64> = (0..half).chain(501 - half..=500).collect();
    assert_eq!(frames, want);
    assert_eq!(
        s.faults.last().map(|l| l.name.as_str()),
        Some("node_declared_failed")
    );
    // The table says where the lines left out were, and does not run a count across them.
    let table = s.render_table();
    assert!(table.contains("and 301 more not listed"), "{table}");
    assert!(table.contains("… 301 not listed …"), "{table}");
    assert!(
        table.contains("input_lost = 0 … 0.99 s (frame 99), 100 times"),
        "{table}"
    );
}

#[test]
fn early_window_rms_only_counts_the_first_ten_seconds() {
    let mut b = SummaryBuilder::new(&header("x", 0));
    for (t_s, e) in [(0i64, 3.0), (9, 4.0), (10, 100.0)] {
        let mut t = ControllerTelemetry::blank(NodeRole::Controller);
        t.len = 1;
        t.e[0] = e;
        t.header.sample_time_ns = t_s * 1_000_000_000;
        b.push(&Record::ControllerTelemetry(t));
    }
    let s = b.finish(TailState::Clean, Vec::new());
    assert_eq!(s.tracking.rms_e_first_10s, Some((25.0f64 / 2.0).sqrt()));
    assert_eq!(s.tracking.max_abs_e, Some(100.0));
}

fn read_dir_sorted(dir: &Path) -> Vec<(String, String)> {
    let mut files: Vec<(String, String)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| {
            let p: PathBuf = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    files.sort();
    files
}

#[test]
fn csv_export_per_topic() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    write_log(&path, "a", 1_000);
    let out = dir.path().join("csv");
    let stats = export_csv(&path, &out, ExportOptions::default()).unwrap();
    assert_eq!(stats.tail, TailState::Clean);
    let names: Vec<_> = stats.files.iter().map(|f| f.topic.name()).collect();
    assert_eq!(
        names,
        [
            "tick",
            "sensors",
            "actuator_command",
            "controller_telemetry",
            "heartbeat",
            "event"
        ]
    );
    assert!(stats
        .files
        .iter()
        .all(|f| f.rows == if f.topic.name() == "event" { 1 } else { 4 }));
    let sensors = std::fs::read_to_string(out.join("sensors.csv")).unwrap();
    assert_eq!(
        sensors,
        "topic,source,frame,seq,sample_time_s,flags,y0,y1\n\
         sensors,plant,0,0,0.0,1,0.0,-0.25\n\
         sensors,plant,1,1,0.01,1,0.5,-0.25\n\
         sensors,plant,2,2,0.02,1,1.0,-0.25\n\
         sensors,plant,3,3,0.03,1,1.5,-0.25\n"
    );
    let tel = std::fs::read_to_string(out.join("controller_telemetry.csv")).unwrap();
    let mut lines = tel.lines();
    assert_eq!(
        lines.next(),
        Some(
            "topic,source,frame,seq,sample_time_s,flags,theta_norm,u_ad_norm,adaptation_on,\
             x_m0,x_m1,e0,e1,r0"
        )
    );
    assert_eq!(
        lines.nth(2),
        Some("controller_telemetry,controller,2,2,0.02,1,0.2,0.0,0,0.1,0.2,0.0,-3.0,1.0")
    );
    let ev = std::fs::read_to_string(out.join("event.csv")).unwrap();
    assert_eq!(
        ev.lines().nth(1),
        Some("event,estimator,2,0,0.02,1,1,2,2.0,\"held, \"\"x\"\"\"")
    );
    let tick = std::fs::read_to_string(out.join("tick.csv")).unwrap();
    assert!(tick.starts_with("topic,source,frame,seq,sample_time_s,flags,dt_ns,run_mask"));
    assert_eq!(
        tick.lines().nth(1),
        Some("tick,scheduler,0,0,0.0,1,10000000,63,0,0,0,0,,,,")
    );
    assert!(tick.lines().next().is_some_and(|h| h.ends_with(",orders")));

    let wall = dir.path().join("csv-wall");
    export_csv(&path, &wall, ExportOptions { wall_clock: true }).unwrap();
    let sensors = std::fs::read_to_string(wall.join("sensors.csv")).unwrap();
    let mut lines = sensors.lines();
    assert_eq!(
        lines.next(),
        Some("topic,source,frame,seq,sample_time_s,flags,publish_ns,receive_ns,exec_ns,y0,y1")
    );
    assert_eq!(
        lines.next(),
        Some("sensors,plant,0,0,0.0,1,1002,1003,0,0.0,-0.25")
    );
    assert_eq!(
        lines.next(),
        Some("sensors,plant,1,1,0.01,1,2002,2003,0,0.5,-0.25")
    );
    // A heartbeat's hops into its node, a column per linked topic (written by write_log: the
    // tick 100·(f+1) ns, the surfaces 2 µs).
    let hb = std::fs::read_to_string(wall.join("heartbeat.csv")).unwrap();
    let mut lines = hb.lines();
    let header = lines.next().unwrap();
    assert!(
        header.contains(
            ",exec_ns,hop_tick_ns,hop_sensors_ns,hop_estimate_ns,hop_actuator_command_ns,\
             hop_surface_positions_ns,hop_controller_telemetry_ns,"
        ),
        "{header}"
    );
    let cols: Vec<&str> = header.split(',').collect();
    let row: Vec<&str> = lines.nth(1).unwrap().split(',').collect();
    let at = |name: &str| row[cols.iter().position(|c| *c == name).unwrap()];
    assert_eq!((at("frame"), at("hop_tick_ns")), ("1", "200"));
    assert_eq!(at("hop_surface_positions_ns"), "2000");
    assert_eq!(at("hop_sensors_ns"), "0");
}

#[test]
fn two_runs_differing_only_in_wall_clock_and_provenance_compare_equal() {
    let dir = tmp();
    let (a, b) = (dir.path().join("a.alog"), dir.path().join("b.alog"));
    let bytes_a = write_log(&a, "run-a", 1_000);
    let bytes_b = write_log(&b, "run-b", 987_654_321);
    assert_ne!(bytes_a, bytes_b, "the files themselves differ");
    let det_a = LogReader::open(&a).unwrap().deterministic_bytes().unwrap();
    let det_b = LogReader::open(&b).unwrap().deterministic_bytes().unwrap();
    assert!(!det_a.is_empty());
    assert_eq!(det_a, det_b);

    let export = |log: &Path, name: &str, wall_clock: bool| {
        let out = dir.path().join(name);
        export_csv(log, &out, ExportOptions { wall_clock }).unwrap();
        read_dir_sorted(&out)
    };
    assert_eq!(export(&a, "ca", false), export(&b, "cb", false));
    assert_ne!(export(&a, "wa", true), export(&b, "wb", true));

    // A change of content shows.
    let c = dir.path().join("c.alog");
    let mut w = LogWriter::create(&c, &header("run-c", 0)).unwrap();
    let mut enc = RecordEncoder::default();
    let mut s = Sensors::blank(NodeRole::Plant);
    s.set(&[1.0]).unwrap();
    enc.push_sample(&s, 0);
    w.append(enc.bytes()).unwrap();
    w.finish().unwrap();
    let det_c = LogReader::open(&c).unwrap().deterministic_bytes().unwrap();
    assert_ne!(det_a, det_c);
}

#[test]
fn create_replaces_an_existing_log_whole() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    write_log(&path, "old", 0);
    let w = LogWriter::create(&path, &header("new", 0)).unwrap();
    let header_len = w.bytes_written();
    w.finish().unwrap();
    assert_eq!(std::fs::metadata(&path).unwrap().len(), header_len);
    let (entries, tail, _) = read_all(&path);
    assert!(entries.is_empty());
    assert_eq!(tail, TailState::Clean);
    assert_eq!(
        LogReader::open(&path).unwrap().header().provenance.run_id,
        "new"
    );
}

#[test]
fn a_sound_record_of_unknown_kind_is_skipped_and_reported() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    let mut w = LogWriter::create(&path, &header("u", 0)).unwrap();
    let (kind, payload) = (0x55u16.to_le_bytes(), [1u8, 2, 3]);
    let mut h = crc32fast::Hasher::new();
    h.update(&kind);
    h.update(&payload);
    let mut frame = (payload.len() as u32).to_le_bytes().to_vec();
    frame.extend_from_slice(&h.finalize().to_le_bytes());
    frame.extend_from_slice(&kind);
    frame.extend_from_slice(&payload);
    let mut enc = RecordEncoder::default();
    enc.push_sample(&Sensors::blank(NodeRole::Plant), 0);
    w.append(&frame).unwrap();
    w.append(enc.bytes()).unwrap();
    w.finish().unwrap();
    let mut r = LogReader::open(&path).unwrap();
    let entries = r.records().collect::<Result<Vec<_>, _>>().unwrap();
    assert_eq!(entries.len(), 2);
    assert!(matches!(entries[0].record, Record::Sensors(_)));
    assert_eq!(r.tail(), Some(&TailState::Clean));
    assert_eq!(r.damaged().len(), 1);
    assert!(r.damaged()[0].reason.contains("unknown record kind"));
    // The raw view still yields it, and counts it as deterministic content.
    let det = LogReader::open(&path)
        .unwrap()
        .deterministic_bytes()
        .unwrap();
    assert!(det.starts_with(&frame));
}

#[test]
fn segments_after_the_log_are_read_as_one_run_and_another_runs_segment_is_refused() {
    let dir = tmp();
    let path = dir.path().join("run.alog");
    write_log(&path, "a", 1_000);
    // A restarted logger's segment, torn where it was lost, then the last segment.
    let seg1 = super::segment_path(&path, 1);
    assert_eq!(seg1, dir.path().join("run.alog.seg1"));
    let mut bytes = write_log(&seg1, "a", 2_000);
    bytes.truncate(bytes.len() - 3);
    std::fs::write(&seg1, &bytes).unwrap();
    write_log(&super::segment_path(&path, 2), "a", 3_000);
    let mut r = LogReader::open(&path).unwrap();
    let entries = r.records().collect::<Result<Vec<_>, _>>().unwrap();
    let per_segment = |n: u32| entries.iter().filter(|e| e.segment == n).count();
    // Whole, torn in its last record (a wall-clock one), whole: 42, 41, 42 records.
    assert_eq!(
        (per_segment(0), per_segment(1), per_segment(2)),
        (42, 41, 42)
    );
    assert_eq!(r.tail(), Some(&TailState::Clean));
    let ends: Vec<_> = r.segments().iter().map(|e| e.tail.is_clean()).collect();
    assert_eq!(ends, [true, false], "the first clean, the second torn");
    assert!(r.damaged().is_empty(), "a torn segment end is not damage");
    // The summary: three segments with their frames, a stream's break across them put down to
    // the restart (the plant's heartbeats restart their sequence in each file: 4 -> 0).
    let s = Summary::from_path(&path).unwrap();
    assert_eq!(s.segments.len(), 3);
    assert_eq!(
        (s.segments[1].first_frame, s.segments[1].last_frame),
        (Some(0), Some(3))
    );
    let hb = s
        .streams
        .iter()
        .find(|st| st.topic == "heartbeat" && st.source == "plant")
        .unwrap();
    assert!(
        hb.first_gaps
            .iter()
            .any(|g| g.cause == super::SEGMENT_BREAK),
        "{:?}",
        hb.first_gaps
    );
    assert!(s.render_table().contains("segments    3"));
    // A segment of another run is not read as this one's.
    write_log(&super::segment_path(&path, 3), "b", 4_000);
    let mut r = LogReader::open(&path).unwrap();
    let err = r
        .records()
        .find_map(Result::err)
        .expect("the foreign segment is refused");
    assert!(
        err.to_string()
            .contains("run.alog.seg3 is not a segment of the log")
            && err.to_string().contains("of run b, the log of run a"),
        "{err}"
    );
}
