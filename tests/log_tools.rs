//! The log in the tools engineers already use: MCAP export (read back with the `mcap` crate),
//! `log plot`, and every signal named as the scenario names it — each against the log of a real
//! process group.
mod common;

use aeroloop_runtime::log::{
    read_series, value_cells, value_columns, widen, LogReader, TopicWidths,
};
use aeroloop_schemas::record::Record;
use aeroloop_schemas::Topic;
use common::{aeroloop, root, run_ok, scratch, text};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A 4-second F-16 flight (study 000's stabilator-jam scenario, shortened) in lockstep.
fn f16_log(tag: &str) -> (common::Scratch, PathBuf) {
    let dir = scratch(tag);
    let full =
        std::fs::read_to_string(root().join("deploy/f16-ocm-stab-jam.toml")).expect("deploy");
    assert!(full.contains("duration_s = 40.0"));
    let log = run_ok(
        &dir,
        "f16",
        &full.replace("duration_s = 40.0", "duration_s = 4.0"),
        &[],
    );
    (dir, log)
}

type Key = (u16, u16, u64, u64);

/// What the log holds of one sample: its simulated time, its values by column name, and its
/// array as the sample carries it (sensors' values, surface positions, telemetry's `e`).
type Held = (i64, BTreeMap<String, Option<f64>>, Vec<f64>);

/// Every sample of the log: (topic, source, frame, seq) → what it holds.
fn samples(log: &Path) -> BTreeMap<Key, Held> {
    let mut widths = TopicWidths::default();
    let mut reader = LogReader::open(log).expect("log");
    let names = reader.header().signals.clone();
    for e in reader.records() {
        widen(&mut widths, &e.expect("record").record);
    }
    let mut out = BTreeMap::new();
    let mut reader = LogReader::open(log).expect("log");
    let mut cells = Vec::new();
    for e in reader.records() {
        let record = e.expect("record").record;
        let (Some(t), Some(h)) = (record.topic(), record.header()) else {
            continue;
        };
        let w = widths[aeroloop_runtime::log::topic_index(t)];
        cells.clear();
        value_cells(&record, w, &mut cells);
        let values = value_columns(t, w, &names)
            .into_iter()
            .zip(&cells)
            .map(|(c, v)| (c.name, v.value()))
            .collect();
        let raw = match &record {
            Record::Sensors(s) => s.values().to_vec(),
            Record::SurfacePositions(s) => s.values().to_vec(),
            Record::ControllerTelemetry(s) => s.e[..s.len as usize].to_vec(),
            _ => Vec::new(),
        };
        out.insert(
            (t as u16, h.source, h.frame, h.seq),
            (h.sample_time_ns, values, raw),
        );
    }
    out
}

#[test]
fn the_mcap_export_holds_every_sample_of_a_real_flight_with_its_values_names_and_provenance() {
    let (dir, log) = f16_log("mcap");
    let file = dir.join("f16.mcap");
    let out = aeroloop()
        .args(["log", "export"])
        .arg(&log)
        .arg("--mcap")
        .arg(&file)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", text(&out));
    let bytes = std::fs::read(&file).expect("mcap written");
    let mut want = samples(&log);
    let total = want.len();
    assert!(total > 20_000, "{total} samples");

    // Every message is a sample of the log, on the channel of its topic and source, at its
    // simulated time, with the values the log holds under the scenario's names.
    let mut per_channel: BTreeMap<String, usize> = BTreeMap::new();
    let mut checked_named = [0usize; 3];
    for m in mcap::MessageStream::new(&bytes).expect("mcap reads") {
        let m = m.expect("message");
        let json: serde_json::Value = serde_json::from_slice(&m.data).expect("json message");
        let topic = Topic::ALL
            .into_iter()
            .find(|t| m.channel.topic.starts_with(&format!("/{}/", t.name())))
            .unwrap_or_else(|| panic!("channel {}", m.channel.topic));
        let source = json["source"].as_str().expect("source").to_string();
        assert_eq!(m.channel.topic, format!("/{}/{source}", topic.name()));
        let role = aeroloop_schemas::NODE_ROLES
            .into_iter()
            .find(|r| r.name() == source)
            .expect("a node");
        let key = (
            topic as u16,
            role as u16,
            json["frame"].as_u64().expect("frame"),
            json["seq"].as_u64().expect("seq"),
        );
        let (t_ns, values, raw) = want
            .remove(&key)
            .unwrap_or_else(|| panic!("{key:?} not in the log or twice"));
        assert_eq!(m.log_time, t_ns as u64, "log time = simulated time");
        assert!(
            json["publish_ns"].as_u64().is_some(),
            "the measured stamps are fields"
        );
        for (name, v) in &values {
            match v {
                Some(v) if v.is_finite() => {
                    assert_eq!(json[name].as_f64(), Some(*v), "{key:?} {name}")
                }
                _ => {}
            }
        }
        // The scenario's names, checked against the arrays themselves: the F-16's fourth
        // output is the bank angle, the surface set's first surface the left stabilator, the
        // inner loop's second rate channel q.
        match topic {
            Topic::Sensors => {
                assert_eq!(json["phi_rad"].as_f64(), Some(raw[3]));
                assert!(json.get("y3").is_none(), "named, not numbered");
                checked_named[0] += 1;
            }
            Topic::SurfacePositions => {
                assert_eq!(json["elevator_left"].as_f64(), Some(raw[0]));
                assert!(json["rate_rudder"].is_number());
                checked_named[1] += 1;
            }
            Topic::ControllerTelemetry => {
                assert_eq!(json["e_q_rad_s"].as_f64(), Some(raw[1]));
                assert!(json["x_m_p_rad_s"].is_number());
                checked_named[2] += 1;
            }
            _ => {}
        }
        *per_channel.entry(m.channel.topic.clone()).or_default() += 1;
    }
    assert!(
        want.is_empty(),
        "{} samples of the log missing, e.g. {:?}",
        want.len(),
        want.keys().next()
    );
    assert!(checked_named.iter().all(|n| *n > 0), "{checked_named:?}");
    for channel in [
        "/tick/scheduler",
        "/sensors/plant",
        "/heartbeat/controller",
        "/controller_telemetry/controller",
    ] {
        assert!(per_channel.contains_key(channel), "{per_channel:?}");
    }

    // Chunked and indexed (viewers seek), a schema per topic with the units, the provenance.
    let summary = mcap::Summary::read(&bytes)
        .expect("summary")
        .expect("a summary section");
    assert!(!summary.chunk_indexes.is_empty());
    assert_eq!(
        summary.stats.as_ref().map(|s| s.message_count),
        Some(total as u64)
    );
    let sensors = summary
        .schemas
        .values()
        .find(|s| s.name == "aeroloop.sensors")
        .expect("sensors schema");
    assert_eq!(sensors.encoding, "jsonschema");
    let schema: serde_json::Value = serde_json::from_slice(&sensors.data).expect("json schema");
    assert_eq!(schema["properties"]["q_rad_s"]["description"], "rad/s");
    assert_eq!(schema["properties"]["altitude_ft"]["type"], "number");
    let header = LogReader::open(&log).expect("log").header().clone();
    let meta = summary
        .metadata_indexes
        .iter()
        .map(|i| mcap::read::metadata(&bytes, i).expect("metadata"))
        .find(|m| m.name == "aeroloop")
        .expect("provenance");
    assert_eq!(meta.metadata["scenario"], header.scenario_text);
    assert_eq!(meta.metadata["seed"], header.seed.to_string());
    assert_eq!(meta.metadata["run_id"], header.provenance.run_id);
    assert_eq!(meta.metadata["aeroloop_version"], env!("CARGO_PKG_VERSION"));
}

/// The column `name` of a CSV file, as (time, value).
fn csv_column(file: &Path, name: &str) -> Vec<(f64, f64)> {
    let text = std::fs::read_to_string(file).expect("csv");
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().expect("header").split(',').collect();
    let at = |n: &str| {
        head.iter()
            .position(|h| *h == n)
            .unwrap_or_else(|| panic!("{n} in {head:?}"))
    };
    let (t, v) = (at("sample_time_s"), at(name));
    lines
        .map(|l| {
            let cells: Vec<&str> = l.split(',').collect();
            (
                cells[t].parse().expect("time"),
                cells[v].parse().expect("value"),
            )
        })
        .collect()
}

#[test]
fn log_plot_draws_the_logs_own_series_and_the_csv_names_them_as_the_scenario_does() {
    let (dir, log) = f16_log("plot");
    let csv = dir.join("csv");
    let out = aeroloop()
        .args(["log", "export"])
        .arg(&log)
        .arg("--csv")
        .arg(&csv)
        .output()
        .expect("runs");
    assert!(out.status.success(), "{}", text(&out));
    let head = |f: &str| {
        std::fs::read_to_string(csv.join(f))
            .expect("csv")
            .lines()
            .next()
            .unwrap_or_default()
            .to_string()
    };
    assert!(head("sensors.csv").ends_with(
        "vt_ft_s,alpha_rad,beta_rad,phi_rad,theta_rad,psi_rad,p_rad_s,q_rad_s,r_rad_s,north_ft,east_ft,altitude_ft,power_pct"
    ), "{}", head("sensors.csv"));
    assert!(head("surface_positions.csv")
        .contains(",elevator_left,elevator_right,aileron,rudder,rate_elevator_left,"));
    assert!(head("surface_positions.csv").ends_with(
        ",effective_elevator_left,effective_elevator_right,effective_aileron,effective_rudder"
    ));
    assert!(head("actuator_command.csv").ends_with(",elevator,aileron,rudder"));
    assert!(head("controller_telemetry.csv")
        .contains(",x_m_p_rad_s,x_m_q_rad_s,x_m_r_rad_s,e_p_rad_s,e_q_rad_s,e_r_rad_s,"));

    // What a plot draws is the log's series: the same points as the CSV's column.
    let signals = [
        "sensors.phi_rad".to_string(),
        "controller_telemetry.e_q_rad_s".to_string(),
    ];
    let series = read_series(&log, &signals).expect("series");
    assert_eq!(
        series[0].points,
        csv_column(&csv.join("sensors.csv"), "phi_rad")
    );
    assert_eq!(
        series[1].points,
        csv_column(&csv.join("controller_telemetry.csv"), "e_q_rad_s")
    );
    assert_eq!(
        (series[0].unit.as_str(), series[1].unit.as_str()),
        ("rad", "rad/s")
    );
    assert!(
        series[0].points.iter().any(|(_, v)| *v != 0.0),
        "the flight banks"
    );

    for (png, extra) in [
        (dir.join("panels.png"), None),
        (dir.join("overlay.png"), Some("--overlay")),
    ] {
        let mut cmd = aeroloop();
        cmd.args(["log", "plot"]).arg(&log);
        for s in &signals {
            cmd.args(["--signal", s]);
        }
        cmd.arg("--out").arg(&png).args(extra);
        let out = cmd.output().expect("runs");
        assert!(out.status.success(), "{}", text(&out));
        let bytes = std::fs::read(&png).expect("png written");
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        let width = u32::from_be_bytes([bytes[16], bytes[17], bytes[18], bytes[19]]);
        assert_eq!(width, 1100);
        assert!(
            bytes.len() > 10_000,
            "{} bytes: a drawn figure",
            bytes.len()
        );
    }
}

#[test]
fn bad_requests_to_the_log_tools_are_refused_by_name_with_exit_code_2() {
    let (dir, log) = f16_log("tools-bad");
    let refused = |args: &[&str], says: &[&str]| {
        let out = aeroloop().args(args).output().expect("runs");
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        for s in says {
            assert!(err.contains(s), "{args:?}: {err:?} should say {s:?}");
        }
    };
    let log_s = log.to_str().expect("utf-8 path");
    let nowhere = dir.join("no-such-dir").join("x.png");
    let nowhere = nowhere.to_str().expect("utf-8 path");
    refused(
        &["log", "plot", log_s, "--signal", "sensors.bank_deg"],
        &["\"sensors.bank_deg\"", "no field \"bank_deg\"", "phi_rad"],
    );
    refused(
        &["log", "plot", log_s, "--signal", "sensor.phi_rad"],
        &["there is no topic \"sensor\"", "sensors"],
    );
    refused(
        &["log", "plot", log_s, "--signal", "heartbeat.overruns"],
        &["heartbeat comes from", "heartbeat/"],
    );
    refused(
        &["log", "plot", log_s, "--signal", "phi_rad"],
        &["expected TOPIC.FIELD"],
    );
    refused(
        &[
            "log",
            "plot",
            log_s,
            "--signal",
            "sensors.phi_rad",
            "--out",
            nowhere,
        ],
        &["cannot write the figure", "no-such-dir"],
    );
    let mcap_nowhere = dir.join("no-such-dir").join("x.mcap");
    refused(
        &[
            "log",
            "export",
            log_s,
            "--mcap",
            mcap_nowhere.to_str().expect("utf-8"),
        ],
        &["cannot write", "x.mcap"],
    );
    let missing = dir.join("missing.alog");
    refused(
        &[
            "log",
            "plot",
            missing.to_str().expect("utf-8"),
            "--signal",
            "sensors.phi_rad",
        ],
        &["missing.alog"],
    );
    // Nothing was written where it was refused.
    assert!(!dir.join("no-such-dir").exists());
}
