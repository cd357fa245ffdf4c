//! The live view: `aeroloop run SCENARIO --live ADDR` serves the running group over Foxglove's
//! WebSocket protocol. A WebSocket client (tungstenite, asking for `foxglove.websocket.v1`)
//! connects, is told the server and its channels, subscribes to the sensors and receives them —
//! the samples the log recorded, named as the scenario names them — while a second viewer that
//! never reads has its messages dropped and counted, and the group flies on.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use common::{aeroloop, root, scratch, text, write, RunGuard};
use std::collections::BTreeMap;
use std::net::TcpListener;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::Message;

type Socket = tungstenite::WebSocket<tungstenite::stream::MaybeTlsStream<std::net::TcpStream>>;

/// Connects as Foxglove does, retrying while the view starts.
fn connect(addr: &str) -> Socket {
    let deadline = Instant::now() + Duration::from_secs(30);
    loop {
        let mut req = format!("ws://{addr}/")
            .into_client_request()
            .expect("request");
        req.headers_mut().insert(
            "Sec-WebSocket-Protocol",
            "foxglove.websocket.v1".parse().expect("header"),
        );
        match tungstenite::connect(req) {
            Ok((socket, response)) => {
                assert_eq!(
                    response
                        .headers()
                        .get("Sec-WebSocket-Protocol")
                        .and_then(|v| v.to_str().ok()),
                    Some("foxglove.websocket.v1"),
                    "the server chose Foxglove's subprotocol"
                );
                return socket;
            }
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                std::thread::sleep(Duration::from_millis(50));
            }
            Err(e) => panic!("the live view never answered on {addr}: {e}"),
        }
    }
}

fn next_json(socket: &mut Socket) -> serde_json::Value {
    loop {
        match socket.read().expect("a message") {
            Message::Text(t) => return serde_json::from_str(t.as_str()).expect("json"),
            Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("expected a JSON message first, got {other:?}"),
        }
    }
}

#[test]
fn a_foxglove_client_subscribes_to_a_live_topic_and_receives_the_samples_the_log_records() {
    let dir = scratch("live");
    let full =
        std::fs::read_to_string(root().join("deploy/f16-ocm-stab-jam.toml")).expect("deploy");
    let scenario_text = full
        .replace("duration_s = 40.0", "duration_s = 8.0")
        .replace("seed = 1\n", "seed = 1\nmode = \"realtime\"\n");
    assert!(scenario_text.contains("mode = \"realtime\""));
    let scenario = write(&dir, "f16.toml", &scenario_text);
    let guard = RunGuard::realtime("live");
    let log = dir.join("f16.alog");
    let port = TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let addr = format!("127.0.0.1:{port}");
    let child = aeroloop()
        .arg("run")
        .arg(&scenario)
        .args(["--run-id", guard.run.as_str(), "--live", &addr, "--log"])
        .arg(&log)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("aeroloop run");

    let mut viewer = connect(&addr);
    let info = next_json(&mut viewer);
    assert_eq!(info["op"], "serverInfo");
    assert_eq!(info["metadata"]["run_id"], guard.run.as_str());
    let advertised = next_json(&mut viewer);
    assert_eq!(advertised["op"], "advertise");
    let channels = advertised["channels"].as_array().expect("channels");
    let sensors = channels
        .iter()
        .find(|c| c["topic"] == "/sensors/plant")
        .unwrap_or_else(|| panic!("/sensors/plant in {advertised}"));
    assert_eq!(sensors["encoding"], "json");
    assert_eq!(sensors["schemaEncoding"], "jsonschema");
    let schema: serde_json::Value =
        serde_json::from_str(sensors["schema"].as_str().expect("schema text"))
            .expect("json schema");
    assert_eq!(schema["properties"]["phi_rad"]["description"], "rad");
    for topic in [
        "/tick/scheduler",
        "/heartbeat/controller",
        "/controller_telemetry/controller",
    ] {
        assert!(channels.iter().any(|c| c["topic"] == topic), "{topic}");
    }

    // A second viewer subscribes to everything and never reads: it must cost the loop nothing.
    let mut slow = connect(&addr);
    let _ = (next_json(&mut slow), next_json(&mut slow));
    let all: Vec<serde_json::Value> = channels
        .iter()
        .enumerate()
        .map(|(i, c)| serde_json::json!({"id": 100 + i, "channelId": c["id"]}))
        .collect();
    slow.send(Message::text(
        serde_json::json!({"op": "subscribe", "subscriptions": all}).to_string(),
    ))
    .expect("subscribe");

    let subscribe = serde_json::json!({
        "op": "subscribe",
        "subscriptions": [{"id": 7, "channelId": sensors["id"]}],
    });
    viewer
        .send(Message::text(subscribe.to_string()))
        .expect("subscribe");
    let mut got: Vec<(u64, serde_json::Value)> = Vec::new();
    while got.len() < 200 {
        match viewer.read().expect("a message") {
            Message::Binary(b) => {
                assert_eq!(b[0], 0x01, "message data");
                assert_eq!(
                    u32::from_le_bytes([b[1], b[2], b[3], b[4]]),
                    7,
                    "our subscription"
                );
                let stamp = u64::from_le_bytes(b[5..13].try_into().expect("8 bytes"));
                let json: serde_json::Value =
                    serde_json::from_slice(&b[13..]).expect("json payload");
                got.push((stamp, json));
            }
            Message::Text(_) | Message::Ping(_) | Message::Pong(_) => {}
            other => panic!("{other:?}"),
        }
    }
    drop(viewer);

    let out = child.wait_with_output().expect("the run ends");
    assert!(out.status.success(), "the group flies on: {}", text(&out));
    common::assert_clean(&guard.run);
    let said = String::from_utf8_lossy(&out.stderr).to_string();
    let ended = said
        .lines()
        .find(|l| l.contains("live view ended"))
        .unwrap_or_else(|| panic!("the view says how it ended: {said}"));
    let dropped: u64 = ended
        .split(" dropped")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{ended}"));
    assert!(
        dropped > 0,
        "the viewer that never read had messages dropped: {ended}"
    );
    eprintln!("{ended}");
    drop(slow);

    // What the viewer received is what the log recorded, at its simulated time.
    let mut recorded = BTreeMap::new();
    let mut reader = LogReader::open(&log).expect("log");
    for e in reader.records() {
        if let Record::Sensors(s) = e.expect("record").record {
            recorded.insert(
                s.header.frame,
                (s.header.sample_time_ns, s.values().to_vec()),
            );
        }
    }
    assert!(got
        .windows(2)
        .all(|w| w[1].1["frame"].as_u64() > w[0].1["frame"].as_u64()));
    for (stamp, sample) in &got {
        let frame = sample["frame"].as_u64().expect("frame");
        let (t, values) = recorded
            .get(&frame)
            .unwrap_or_else(|| panic!("frame {frame} logged"));
        assert_eq!(*stamp, *t as u64, "frame {frame}: the simulated time");
        assert_eq!(sample["phi_rad"].as_f64(), Some(values[3]), "frame {frame}");
        assert_eq!(
            sample["alpha_rad"].as_f64(),
            Some(values[1]),
            "frame {frame}"
        );
    }
}
