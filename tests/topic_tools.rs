//! `aeroloop ps` and `aeroloop topic list / echo / hz / iox2-config` against a real running
//! group (real time, so it is running while the tools look): what they show is what the run
//! publishes — the echoed samples are the ones the log recorded — named as the scenario names
//! its signals; bad requests are refused by name, exit 2.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use common::{aeroloop, flew_on, root, scratch, spawn_ticking, text, write, RunGuard};
use std::collections::BTreeMap;

/// Study 000's F-16 flight in real time for `seconds`.
fn f16_realtime(seconds: f64) -> String {
    let full =
        std::fs::read_to_string(root().join("deploy/f16-ocm-stab-jam.toml")).expect("deploy");
    let s = full
        .replace("duration_s = 40.0", &format!("duration_s = {seconds:?}"))
        .replace("seed = 1\n", "seed = 1\nmode = \"realtime\"\n");
    assert!(s.contains("mode = \"realtime\"") && !s.contains("duration_s = 40.0"));
    s
}

fn tool(args: &[&str]) -> std::process::Output {
    aeroloop().args(args).output().expect("runs")
}

fn ok(args: &[&str]) -> String {
    let out = tool(args);
    assert!(out.status.success(), "{args:?}: {}", text(&out));
    String::from_utf8_lossy(&out.stdout).to_string()
}

#[test]
fn the_topic_tools_show_a_running_group_as_it_publishes_named_as_its_scenario_names_them() {
    let dir = scratch("topic-tools");
    let scenario = write(&dir, "f16.toml", &f16_realtime(8.0));
    let guard = RunGuard::realtime("topics");
    let run = guard.run.as_str().to_string();
    let log = dir.join("f16.alog");
    let child = spawn_ticking(&scenario, &guard.run, &log, 200_000);

    // ps: the run, what it flies, and its seven processes.
    let ps: serde_json::Value = serde_json::from_str(&ok(&["ps", "--json"])).expect("json");
    let this = ps
        .as_array()
        .expect("a list")
        .iter()
        .find(|r| r["run_id"] == run.as_str())
        .unwrap_or_else(|| panic!("{run} in {ps}"));
    assert_eq!(this["info"]["name"], "f16-ocm-stab-jam");
    assert_eq!(this["info"]["mode"], "realtime");
    assert_eq!(this["info"]["log"], log.to_str().expect("utf-8"));
    let roles: Vec<&str> = this["processes"]
        .as_array()
        .expect("processes")
        .iter()
        .filter_map(|p| p["role"].as_str())
        .collect();
    for role in [
        "launcher",
        "scheduler",
        "plant",
        "estimator",
        "controller",
        "actuator",
        "logger",
    ] {
        assert!(roles.contains(&role), "{role} in {roles:?}");
    }
    let table = ok(&["ps"]);
    assert!(
        table.contains(&run) && table.contains("f16-ocm-stab-jam"),
        "{table}"
    );

    // topic list: every topic of the run, with its publisher.
    let list: serde_json::Value =
        serde_json::from_str(&ok(&["topic", "list", &run, "--json"])).expect("json");
    let topics: BTreeMap<String, String> = list
        .as_array()
        .expect("a list")
        .iter()
        .map(|t| {
            (
                t["topic"].as_str().unwrap_or_default().to_string(),
                t["publisher"].as_str().unwrap_or_default().to_string(),
            )
        })
        .collect();
    for (topic, publisher) in [
        ("tick", "scheduler"),
        ("sensors", "plant"),
        ("estimate", "estimator"),
        ("actuator_command", "controller"),
        ("surface_positions", "actuator"),
        ("controller_telemetry", "controller"),
        ("heartbeat/controller", "controller"),
        ("event/plant", "plant"),
    ] {
        assert_eq!(
            topics.get(topic).map(String::as_str),
            Some(publisher),
            "{topics:?}"
        );
    }

    // topic echo: samples named by the scenario, which are the samples the log recorded.
    let echoed: Vec<serde_json::Value> =
        ok(&["topic", "echo", &run, "sensors", "--json", "--count", "20"])
            .lines()
            .map(|l| serde_json::from_str(l).expect("a JSON sample per line"))
            .collect();
    assert_eq!(echoed.len(), 20);
    assert!(echoed
        .windows(2)
        .all(|w| w[1]["frame"].as_u64() > w[0]["frame"].as_u64()));
    let line = ok(&[
        "topic",
        "echo",
        &run,
        "controller_telemetry",
        "--count",
        "1",
    ]);
    assert!(
        line.contains("e_q_rad_s ") && line.contains(" rad/s"),
        "{line}"
    );

    // topic hz: the sensors' rate from the plant's publish stamps (1 kHz frames), and the
    // controller's heartbeats (its 100 Hz group).
    let rate = |topic: &str| -> serde_json::Value {
        let out = ok(&[
            "topic",
            "hz",
            &run,
            topic,
            "--window",
            "0.5",
            "--reports",
            "1",
            "--json",
        ]);
        serde_json::from_str(out.trim()).unwrap_or_else(|e| panic!("{out:?}: {e}"))
    };
    // Loose bounds (a shared machine): they catch a wrong unit or a wrong stamp, not jitter.
    let sensors = rate("sensors");
    let mean = sensors["mean_ms"].as_f64().expect("mean");
    assert!(
        mean > 0.5 && mean < 4.0,
        "a period of about the 1 ms frame: {sensors}"
    );
    assert!(
        sensors["samples"].as_u64().expect("samples") > 100,
        "{sensors}"
    );
    assert!(
        sensors["min_ms"].as_f64() <= sensors["max_ms"].as_f64(),
        "{sensors}"
    );
    let beats = rate("heartbeat/controller");
    assert!(
        beats["mean_ms"].as_f64().expect("mean") > 5.0 * mean,
        "{beats} vs {sensors}"
    );

    // topic iox2-config: the run's own prefix and root, for iceoryx2's tools.
    let config = dir.join("config").join("iceoryx2.toml");
    ok(&[
        "topic",
        "iox2-config",
        &run,
        "--out",
        config.to_str().expect("utf-8"),
    ]);
    let parsed: toml::Value =
        toml::from_str(&std::fs::read_to_string(&config).expect("written")).expect("toml");
    assert_eq!(
        parsed["global"]["prefix"].as_str(),
        Some(guard.run.file_prefix().as_str())
    );
    assert_eq!(
        parsed["global"]["root-path"].as_str(),
        guard.run.root_dir().to_str()
    );
    // As iceoryx2's own tools read it (`iox2 service list` lists with the standard IPC
    // service): loaded by iceoryx2, it lists the run's services.
    use iceoryx2::prelude::{CallbackProgression, FilePath, SemanticString};
    use iceoryx2::service::Service as _;
    let path = FilePath::new(config.to_str().expect("utf-8").as_bytes()).expect("a file path");
    let iox2 = iceoryx2::config::Config::from_file(&path).expect("iceoryx2 loads it");
    let mut listed = Vec::new();
    iceoryx2::service::ipc::Service::list(&iox2, |s| {
        listed.push(s.static_details.name().to_string());
        CallbackProgression::Continue
    })
    .expect("iceoryx2 lists the run's services");
    assert!(
        listed.contains(&format!("aeroloop/{run}/sensors")),
        "{listed:?}"
    );

    flew_on(child, &guard.run);
    let mut recorded = BTreeMap::new();
    let mut reader = LogReader::open(&log).expect("log");
    for e in reader.records() {
        if let Record::Sensors(s) = e.expect("record").record {
            recorded.insert(s.header.frame, s.values().to_vec());
        }
    }
    for sample in &echoed {
        let frame = sample["frame"].as_u64().expect("frame");
        let values = recorded
            .get(&frame)
            .unwrap_or_else(|| panic!("frame {frame} in the log"));
        assert_eq!(sample["phi_rad"].as_f64(), Some(values[3]), "frame {frame}");
        assert_eq!(sample["q_rad_s"].as_f64(), Some(values[7]), "frame {frame}");
    }
}

#[test]
fn the_topic_tools_refuse_a_run_that_is_not_alive_and_a_topic_it_has_not_by_name() {
    let dir = scratch("topic-bad");
    let refused = |args: &[&str], says: &[&str]| {
        let out = tool(args);
        let err = String::from_utf8_lossy(&out.stderr).to_string();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        for s in says {
            assert!(err.contains(s), "{args:?}: {err:?} should say {s:?}");
        }
    };
    refused(
        &["topic", "echo", "no-such-run", "sensors"],
        &["run no-such-run is not alive"],
    );
    refused(
        &["topic", "list", "Not_A_Run"],
        &["run id \"Not_A_Run\" is invalid"],
    );
    refused(&["topic", "iox2-config", "no-such-run"], &["is not alive"]);

    let scenario = write(&dir, "f16.toml", &f16_realtime(4.0));
    let guard = RunGuard::realtime("topicbad");
    let run = guard.run.as_str().to_string();
    let child = spawn_ticking(&scenario, &guard.run, &dir.join("f16.alog"), 100_000);
    refused(
        &["topic", "echo", &run, "bank_angle", "--count", "1"],
        &[
            "has no topic \"bank_angle\"",
            "sensors",
            "heartbeat/controller",
        ],
    );
    refused(
        &["topic", "hz", &run, "heartbeat", "--reports", "1"],
        &["has no topic \"heartbeat\""],
    );
    refused(
        &["topic", "hz", &run, "sensors", "--window", "0"],
        &["--window 0"],
    );
    let a_file = write(&dir, "a-file", "");
    let under_a_file = a_file.join("iceoryx2.toml");
    refused(
        &[
            "topic",
            "iox2-config",
            &run,
            "--out",
            under_a_file.to_str().expect("utf-8"),
        ],
        &["cannot write", "a-file"],
    );
    flew_on(child, &guard.run);
}
