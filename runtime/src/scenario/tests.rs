//! Loading and section validation, on the composition the binary uses.
use super::load::{line_col, locate_key, parse_path, render_path, Seg};
use super::*;
use crate::time::network::{ChangeSpec, CutSpec, LossSpec, Policy};
use crate::time::{standard_links, Topology};
use aeroloop_schemas::{NodeRole, Topic};
use serde::Deserialize;
use std::path::Path;
use toml::de::DeTable;

/// A component-like table, as the controller crate would define it.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerConfig {
    gamma: f64,
    epsilon: f64,
}

/// A scenario composed the way the binary composes one.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct Scenario {
    run: RunSection,
    scheduler: SchedulerSection,
    #[serde(default)]
    nodes: NodesSection,
    controller: ControllerConfig,
    #[serde(default)]
    fault: Vec<FaultSection>,
    #[serde(default, rename = "link")]
    links: Vec<LinkSpec>,
}

fn validate(s: &Scenario) -> Vec<ValueError> {
    let mut out = s.run.validate("run");
    out.extend(s.scheduler.validate("scheduler"));
    out.extend(s.nodes.validate("nodes"));
    if s.controller.epsilon.is_nan() || s.controller.epsilon <= 0.0 {
        out.push(ValueError::new(
            "controller.epsilon",
            format!("must be > 0, got {}", s.controller.epsilon),
        ));
    }
    if s.controller.gamma.is_nan() || s.controller.gamma < 0.0 {
        out.push(ValueError::new(
            "controller.gamma",
            format!("must be >= 0, got {}", s.controller.gamma),
        ));
    }
    out.extend(FaultSection::validate_all(
        &s.fault,
        "fault",
        s.scheduler.base_rate_hz,
        s.run.duration_s,
    ));
    let topology = Topology::new(
        s.scheduler.base_rate_hz,
        [1; 6],
        standard_links(),
        s.run.duration_s,
    )
    .ok();
    out.extend(validate_links(
        &s.links,
        "link",
        topology.as_ref(),
        s.run.duration_s,
        Path::new(""),
    ));
    out
}

const VALID: &str = r#"# a hover scenario
[run]
name = "hover"
duration_s = 20.0
seed = 42

[scheduler]
base_rate_hz = 1000.0

[nodes.controller]
rate_divider = 10
cpu = 2

[controller]
gamma = 5.0
epsilon = 0.1

[[fault]]
node = "estimator"
kind = "exit"
at_s = 3.5

[[fault]]
node = "plant"
kind = "fail_at_start"
"#;

fn load_text(text: &str) -> Result<Loaded<Scenario>, ScenarioLoadError> {
    load_str(Path::new("deploy/x.toml"), text, validate)
}

/// (line, key, message) of a structure error.
fn structure(text: &str) -> (usize, Option<String>, String) {
    match load_text(text) {
        Err(ScenarioLoadError::Structure {
            line, key, message, ..
        }) => (line, key, message),
        other => panic!("expected a structure error, got {other:?}"),
    }
}

/// (line, key, reason) of every value error.
fn values(text: &str) -> Vec<(usize, String, String)> {
    match load_text(text) {
        Err(ScenarioLoadError::Values { errors, .. }) => errors
            .into_iter()
            .map(|e| (e.line, e.key, e.reason))
            .collect(),
        other => panic!("expected value errors, got {other:?}"),
    }
}

#[test]
fn a_valid_file_loads_with_defaults() {
    let loaded = load_text(VALID).unwrap();
    let s = &loaded.value;
    assert_eq!(s.run.name, "hover");
    assert_eq!(s.run.seed, 42);
    assert_eq!(s.scheduler.watchdog_ms, 5000);
    assert_eq!(s.nodes.controller.rate_divider, 10);
    assert_eq!(s.nodes.controller.cpu, Some(2));
    assert_eq!(s.nodes.get(NodeRole::Plant), &NodeSection::default());
    assert_eq!(
        s.controller,
        ControllerConfig {
            gamma: 5.0,
            epsilon: 0.1
        }
    );
    assert_eq!(
        s.fault,
        vec![
            FaultSection {
                node: NodeRole::Estimator,
                kind: FaultKind::Exit,
                at_s: 3.5,
                compute_us: None,
                corrupt: None,
                until_s: None,
                at_frame: None,
            },
            FaultSection {
                node: NodeRole::Plant,
                kind: FaultKind::FailAtStart,
                at_s: 0.0,
                compute_us: None,
                corrupt: None,
                until_s: None,
                at_frame: None,
            },
        ]
    );
    assert_eq!(loaded.text, VALID);
    assert_eq!(loaded.path, Path::new("deploy/x.toml"));
}

#[test]
fn load_reads_the_file_and_reports_a_missing_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(&path, VALID).unwrap();
    let loaded = load::<Scenario>(&path, validate).unwrap();
    assert_eq!(loaded.value.run.duration_s, 20.0);
    let missing = dir.path().join("nope.toml");
    let err = load::<Scenario>(&missing, validate).unwrap_err();
    assert!(matches!(err, ScenarioLoadError::Read { .. }));
    assert!(err
        .to_string()
        .starts_with(&format!("{}: cannot read", missing.display())));
}

#[test]
fn syntax_error_names_its_line() {
    let text = VALID.replace("seed = 42", "seed = = 42");
    let err = load_text(&text).unwrap_err();
    let ScenarioLoadError::Syntax { line, column, .. } = &err else {
        panic!("expected a syntax error, got {err:?}")
    };
    assert_eq!((*line, *column), (5, 8));
    assert!(
        err.to_string()
            .starts_with("deploy/x.toml:5:8: TOML syntax error: "),
        "{err}"
    );
}

#[test]
fn unknown_key_names_its_line_and_full_path() {
    let text = VALID.replace("cpu = 2", "cpu = 2\nprio = 3");
    let (line, key, message) = structure(&text);
    assert_eq!((line, key.as_deref()), (13, Some("nodes.controller.prio")));
    assert!(message.contains("unknown field `prio`"), "{message}");
    // In a component table and in an array of tables too.
    let text = VALID.replace("epsilon = 0.1", "epsilon = 0.1\nsigma = 1");
    assert_eq!(structure(&text).0, 17);
    assert_eq!(structure(&text).1.as_deref(), Some("controller.sigma"));
    let text = VALID.replace(
        "kind = \"fail_at_start\"",
        "kind = \"fail_at_start\"\nwhen = 1",
    );
    let (line, key, _) = structure(&text);
    assert_eq!((line, key.as_deref()), (26, Some("fault[1].when")));
    let err = load_text(&text).unwrap_err().to_string();
    assert!(
        err.starts_with("deploy/x.toml:26:1: fault[1].when: unknown field `when`"),
        "{err}"
    );
}

#[test]
fn missing_field_names_its_table_and_full_key() {
    let text = VALID.replace("gamma = 5.0\n", "");
    let (line, key, message) = structure(&text);
    assert_eq!((line, key.as_deref()), (14, Some("controller.gamma")));
    assert!(message.contains("missing field `gamma`"), "{message}");
    let text = VALID.replace("kind = \"exit\"\n", "");
    let (line, key, _) = structure(&text);
    assert_eq!((line, key.as_deref()), (18, Some("fault[0].kind")));
    // A missing section is a missing field of the root.
    let text = VALID.replace("[scheduler]\nbase_rate_hz = 1000.0\n", "");
    let (line, key, _) = structure(&text);
    assert_eq!((line, key.as_deref()), (1, Some("scheduler")));
}

#[test]
fn wrong_type_names_the_value() {
    let text = VALID.replace("duration_s = 20.0", "duration_s = \"long\"");
    let (line, key, message) = structure(&text);
    assert_eq!((line, key.as_deref()), (4, Some("run.duration_s")));
    assert!(message.contains("invalid type"), "{message}");
    let text = VALID.replace("kind = \"exit\"", "kind = \"explode\"");
    let (line, key, message) = structure(&text);
    assert_eq!((line, key.as_deref()), (20, Some("fault[0].kind")));
    assert!(message.contains("unknown variant `explode`"), "{message}");
    let text = VALID.replace("rate_divider = 10", "rate_divider = -1");
    assert_eq!(
        structure(&text).1.as_deref(),
        Some("nodes.controller.rate_divider")
    );
}

#[test]
fn out_of_range_values_are_all_reported_with_their_lines() {
    let text = VALID
        .replace("duration_s = 20.0", "duration_s = -1")
        .replace("rate_divider = 10", "rate_divider = 0")
        .replace("epsilon = 0.1", "epsilon = -0.1")
        .replace("at_s = 3.5", "at_s = nan");
    let errors = values(&text);
    assert_eq!(
        errors,
        vec![
            (
                4,
                "run.duration_s".into(),
                "must be finite and > 0, got -1".into()
            ),
            (
                11,
                "nodes.controller.rate_divider".into(),
                "must be >= 1, got 0".into()
            ),
            (
                16,
                "controller.epsilon".into(),
                "must be > 0, got -0.1".into()
            ),
            (
                21,
                "fault[0].at_s".into(),
                "must be finite and >= 0, got NaN".into()
            ),
        ]
    );
    let err = load_text(&text).unwrap_err().to_string();
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 4);
    assert_eq!(
        lines[2],
        "deploy/x.toml:16:1: controller.epsilon: must be > 0, got -0.1"
    );
}

#[test]
fn a_defaulted_key_is_located_at_its_table() {
    // The logger has no table: its rate_divider defaults... to 1, which is fine; give it one
    // explicitly in a table, and a scheduler whose default watchdog is fine but rate is not.
    let text = VALID
        .replace("base_rate_hz = 1000.0", "base_rate_hz = 200000.0")
        .replace(
            "[nodes.controller]",
            "[nodes.logger]\nrate_divider = 2\n\n[nodes.controller]",
        );
    let errors = values(&text);
    assert_eq!(
        errors,
        vec![
            (
                8,
                "scheduler.base_rate_hz".into(),
                "must be > 0 and <= 100000, got 200000".into()
            ),
            (
                11,
                "nodes.logger.rate_divider".into(),
                "must be 1: the logger runs on every tick, got 2".into()
            ),
        ]
    );
    // A key absent from the file: its table's line; a table absent too: the root (line 1).
    let doc = DeTable::parse(VALID).unwrap();
    assert_eq!(
        line_col(VALID, locate_key(&doc, "scheduler.watchdog_ms")).0,
        7
    );
    // `nodes` exists (through `[nodes.controller]`), `nodes.plant` does not.
    assert_eq!(
        line_col(VALID, locate_key(&doc, "nodes.plant.rate_divider")).0,
        10
    );
    assert_eq!(line_col(VALID, locate_key(&doc, "logging.level")).0, 1);
    assert_eq!(line_col(VALID, locate_key(&doc, "fault[1].at_s")).0, 23);
}

#[test]
fn section_validation() {
    let run = RunSection {
        name: " ".into(),
        duration_s: f64::INFINITY,
        seed: 0,
        mode: RunMode::Lockstep,
        require_realtime: false,
    };
    let keys: Vec<String> = run.validate("run").into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["run.name", "run.duration_s"]);
    let sched = SchedulerSection {
        base_rate_hz: 0.0,
        watchdog_ms: 0,
        log_window: 0,
        tick_batch_set: None,
        log_durability: LogDurability::Flushed,
        spin_us: 0,
        catch_up: CatchUp::SkipToLatest,
    };
    let keys: Vec<String> = sched.validate("").into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["base_rate_hz", "watchdog_ms", "log_window"]);
    let too_wide = SchedulerSection {
        base_rate_hz: 1000.0,
        watchdog_ms: 1,
        log_window: MAX_LOG_WINDOW + 1,
        tick_batch_set: Some(0),
        log_durability: LogDurability::Synced,
        spin_us: 1000,
        catch_up: CatchUp::SkipToLatest,
    };
    let errors = too_wide.validate("scheduler");
    let keys: Vec<&str> = errors.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "scheduler.spin_us",
            "scheduler.log_window",
            "scheduler.tick_batch"
        ]
    );
    assert!(
        errors[0].reason.contains("base period (1000 µs)"),
        "{}",
        errors[0].reason
    );
    assert!(errors[1].reason.contains("<= 4096"), "{}", errors[1].reason);
    let mut nodes = NodesSection::default();
    assert!(nodes.validate("nodes").is_empty());
    nodes.scheduler.rate_divider = 4;
    nodes.plant.rate_divider = 0;
    let keys: Vec<String> = nodes.validate("nodes").into_iter().map(|e| e.key).collect();
    assert_eq!(
        keys,
        ["nodes.scheduler.rate_divider", "nodes.plant.rate_divider"]
    );
    let fault = FaultSection {
        node: NodeRole::Plant,
        kind: FaultKind::Abort,
        at_s: -1.0,
        compute_us: None,
        corrupt: None,
        until_s: None,
        at_frame: None,
    };
    let slow = |compute_us| FaultSection {
        node: NodeRole::Controller,
        kind: FaultKind::Slow,
        at_s: 1.0,
        compute_us,
        corrupt: None,
        until_s: None,
        at_frame: None,
    };
    let keys: Vec<String> = FaultSection::validate_all(
        &[
            fault.clone(),
            slow(None),
            slow(Some(0)),
            slow(Some(1500)),
            FaultSection {
                compute_us: Some(5),
                ..fault
            },
            // At a frame: not beside at_s, within the run (10 s at 1 kHz: frames 0..=10000),
            // and a corruption's end after it; at_s within the run too.
            FaultSection {
                at_frame: Some(20),
                ..slow(Some(5))
            },
            FaultSection {
                at_s: 0.0,
                at_frame: Some(10_001),
                ..slow(Some(5))
            },
            FaultSection {
                kind: FaultKind::Corrupt,
                at_s: 0.0,
                at_frame: Some(2000),
                corrupt: Some(Corruption::Nan),
                until_s: Some(1.5),
                ..fault
            },
            FaultSection {
                at_s: 10.5,
                ..fault
            },
            FaultSection {
                at_s: 0.0,
                at_frame: Some(10_000),
                ..slow(Some(5))
            },
        ],
        "fault",
        1000.0,
        10.0,
    )
    .into_iter()
    .map(|e| e.key)
    .collect();
    assert_eq!(
        keys,
        [
            "fault[0].at_s",
            "fault[1].compute_us",
            "fault[2].compute_us",
            "fault[4].at_s",
            "fault[4].compute_us",
            "fault[5].at_frame",
            "fault[6].at_frame",
            "fault[7].until_s",
            "fault[8].at_s",
        ]
    );
    let mut nodes = NodesSection::default();
    nodes.logger.priority = Some(10);
    nodes.plant.priority = Some(100);
    let keys: Vec<String> = nodes.validate("nodes").into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["nodes.plant.priority", "nodes.logger.priority"]);
}

#[test]
fn key_paths_parse_and_render() {
    let p = parse_path("fault[1].at_s");
    assert_eq!(
        p,
        vec![
            Seg::Key("fault".into()),
            Seg::Index(1),
            Seg::Key("at_s".into())
        ]
    );
    assert_eq!(render_path(&p), "fault[1].at_s");
    assert_eq!(line_col("a\nbé c", 5), (2, 3));
}

/// The valid scenario with two links: the command through a bus with random delay, bursty loss,
/// a change and a cut; the sensors through an ideal link that drops older frames.
fn linked() -> String {
    format!(
        "{VALID}{}",
        r#"
[[link]]
topic = "actuator_command"
consumer = "actuator"
known_delay_s = 0.02
unknown_delay = { kind = "exponential", mean_s = 0.005 }
max_delay_s = 0.1
loss = { kind = "gilbert_elliott", p_good_to_bad = 0.01, p_bad_to_good = 0.3 }
bus = { period_s = 0.01, slots = [{ from_s = 0.0, until_s = 0.002 }] }

[[link.change]]
at_s = 5.0
known_delay_s = 0.06

[[link.cut]]
from_s = 8.0
until_s = 9.0

[[link]]
topic = "sensors"
consumer = "estimator"
policy = "drop_older"
"#
    )
}

/// The line (from 1) of the first line of `text` that starts with `start`.
fn line_of(text: &str, start: &str) -> usize {
    text.lines()
        .position(|l| l.starts_with(start))
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("no line starts with {start:?}"))
}

#[test]
fn links_load_with_their_changes_and_cuts() {
    let loaded = load_text(&linked()).expect("valid");
    let links = &loaded.value.links;
    assert_eq!(links.len(), 2);
    let cmd = &links[0];
    assert_eq!(
        (cmd.topic, cmd.consumer),
        (Topic::ActuatorCommand, NodeRole::Actuator)
    );
    assert_eq!(cmd.known_delay_s, 0.02);
    assert_eq!(cmd.max_delay_s, Some(0.1));
    assert_eq!(
        cmd.loss,
        LossSpec::GilbertElliott {
            p_good_to_bad: 0.01,
            p_bad_to_good: 0.3,
            loss_good: 0.0,
            loss_bad: 1.0
        }
    );
    assert_eq!(
        cmd.change,
        vec![ChangeSpec {
            at_s: 5.0,
            known_delay_s: Some(0.06),
            ..ChangeSpec::default()
        }]
    );
    assert_eq!(
        cmd.cut,
        vec![CutSpec {
            from_s: 8.0,
            until_s: 9.0
        }]
    );
    let sensors = &links[1];
    assert_eq!(sensors.policy, Policy::DropOlder);
    assert_eq!(
        *sensors,
        LinkSpec {
            policy: Policy::DropOlder,
            ..LinkSpec::ideal(Topic::Sensors, NodeRole::Estimator)
        }
    );
}

#[test]
fn link_values_are_located_at_their_keys() {
    let text = linked()
        .replace("known_delay_s = 0.02", "known_delay_s = -0.02")
        .replace("p_good_to_bad = 0.01", "p_good_to_bad = 1.5")
        .replace(
            "at_s = 5.0\nknown_delay_s = 0.06\n",
            "at_s = 5.0\nknown_delay_s = 0.06\n\n[[link.change]]\nat_s = 4.0\ncorrelation = 1.0\n",
        )
        .replace("consumer = \"estimator\"", "consumer = \"plant\"");
    let errors = values(&text);
    let expected = [
        (
            line_of(&text, "consumer = \"plant\""),
            "link[1].consumer",
            "plant does not consume sensors (its consumers: estimator)",
        ),
        (
            line_of(&text, "known_delay_s = -0.02"),
            "link[0].known_delay_s",
            "must be finite and >= 0, got -0.02",
        ),
        (
            line_of(&text, "loss = "),
            "link[0].loss.p_good_to_bad",
            "must be a probability in [0, 1], got 1.5",
        ),
        (
            line_of(&text, "at_s = 4.0"),
            "link[0].change[1].at_s",
            "changes must be in time order: 4 s is not after the previous change (5 s)",
        ),
        (
            line_of(&text, "correlation = 1.0"),
            "link[0].change[1].correlation",
            "must be in [0, 1), got 1",
        ),
    ];
    let found: Vec<(usize, &str, &str)> = errors
        .iter()
        .map(|(l, k, r)| (*l, k.as_str(), r.as_str()))
        .collect();
    assert_eq!(found, expected);
    let rendered = load_text(&text).unwrap_err().to_string();
    assert!(
        rendered.contains(&format!(
            "deploy/x.toml:{}:1: link[0].known_delay_s: must be finite and >= 0, got -0.02",
            line_of(&text, "known_delay_s = -0.02")
        )),
        "{rendered}"
    );
}

#[test]
fn a_missing_bound_or_a_delay_longer_than_the_run_is_located() {
    // No max_delay_s for the exponential delay: located at its link's table.
    let text = linked().replace("max_delay_s = 0.1\n", "");
    let errors = values(&text);
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].1, "link[0].max_delay_s");
    assert_eq!(errors[0].0, line_of(&text, "[[link]]"));
    // The run lasts 20 s.
    let text = linked().replace("known_delay_s = 0.06", "known_delay_s = 25.0");
    let errors = values(&text);
    assert_eq!(errors.len(), 2, "{errors:?}");
    assert_eq!(
        (errors[0].0, errors[0].1.as_str()),
        (
            line_of(&text, "known_delay_s = 25.0"),
            "link[0].change[0].known_delay_s"
        )
    );
    assert_eq!(errors[1].1, "link[0].max_delay_s");
}

#[test]
fn a_missing_empirical_file_is_named_at_its_key() {
    let text = linked().replace(
        "unknown_delay = { kind = \"exponential\", mean_s = 0.005 }",
        "unknown_delay = { kind = \"empirical\", file = \"no/such/delays.csv\" }",
    );
    let errors = values(&text);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert_eq!(errors[0].0, line_of(&text, "unknown_delay = "));
    assert_eq!(errors[0].1, "link[0].unknown_delay.file");
    assert!(
        errors[0].2.starts_with("no/such/delays.csv: cannot read"),
        "{}",
        errors[0].2
    );
}

#[test]
fn link_structure_errors_name_the_key() {
    let text = linked().replace("policy = \"drop_older\"", "policy = \"fifo\"");
    let (line, key, message) = structure(&text);
    assert_eq!(
        (line, key.as_deref()),
        (line_of(&text, "policy = "), Some("link[1].policy"))
    );
    assert!(message.contains("unknown variant `fifo`"), "{message}");
    let text = linked().replace("max_delay_s = 0.1", "max_delay_ms = 100");
    let (line, key, _) = structure(&text);
    assert_eq!(
        (line, key.as_deref()),
        (line_of(&text, "max_delay_ms"), Some("link[0].max_delay_ms"))
    );
    let text = linked().replace("mean_s = 0.005", "mean = 0.005");
    let (line, key, message) = structure(&text);
    assert_eq!(line, line_of(&text, "unknown_delay = "));
    assert_eq!(key.as_deref(), Some("link[0].unknown_delay.mean"));
    assert!(message.contains("unknown field `mean`"), "{message}");
    let text = linked().replace("topic = \"sensors\"", "topic = \"gps\"");
    let (line, key, _) = structure(&text);
    assert_eq!(
        (line, key.as_deref()),
        (line_of(&text, "topic = \"gps\""), Some("link[1].topic"))
    );
}

#[test]
fn rate_schedules_round_up_to_ticks_and_are_checked_by_key() {
    let step = |at_s, rate_divider| RateStep { at_s, rate_divider };
    // On a tick (within 1e-9) it is that tick; between ticks, the next one.
    assert_eq!(step(5.0, 10).frame(1000.0), 5000);
    assert_eq!(step(0.0003 * 10.0, 1).frame(1000.0), 3);
    assert_eq!(step(1.0003, 10).frame(1000.0), 1001);
    assert_eq!(step(1.0009, 10).frame(1000.0), 1001);
    let mut node = NodeSection {
        rate_schedule: vec![step(0.5, 10), step(0.2, 2), step(0.2004, 0), step(2.0, 1)],
        ..NodeSection::default()
    };
    let errors = node.validate_schedule("nodes.controller", 1000.0, 1.0);
    let keys: Vec<&str> = errors.iter().map(|e| e.key.as_str()).collect();
    assert_eq!(
        keys,
        [
            "nodes.controller.rate_schedule[1].at_s",
            "nodes.controller.rate_schedule[2].rate_divider",
            "nodes.controller.rate_schedule[3].at_s",
        ]
    );
    // Two times that round to the same tick are one change too many.
    node.rate_schedule = vec![step(0.2001, 2), step(0.2004, 3)];
    let errors = node.validate_schedule("nodes.controller", 1000.0, 1.0);
    assert_eq!(errors.len(), 1, "{errors:?}");
    assert!(
        errors[0].reason.contains("tick 201"),
        "{}",
        errors[0].reason
    );
    node.rate_schedule = vec![step(0.2, 2), step(0.5, 10)];
    assert!(node
        .validate_schedule("nodes.controller", 1000.0, 1.0)
        .is_empty());
    assert_eq!(node.dividers(), [1, 2, 10]);
    assert_eq!(
        node.rate_changes(1000.0),
        [
            crate::time::RateChange {
                frame: 200,
                divider: 2
            },
            crate::time::RateChange {
                frame: 500,
                divider: 10
            }
        ]
    );
    let mut nodes = NodesSection::default();
    nodes.logger.rate_schedule = vec![step(0.5, 1)];
    let keys: Vec<String> = nodes.validate("nodes").into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["nodes.logger.rate_schedule"]);
}
