//! Bad sensor configs are refused, every problem named by key and reason.
use aeroloop_components::sensors::{SensorSet, SensorSetConfig};

const OUTPUTS: [&str; 3] = ["p", "q", "r"];

fn parse(text: &str) -> SensorSetConfig {
    toml::from_str(text).expect("parses")
}

/// `config` is refused against the plant outputs `p, q, r`, with an error for `key` (placed
/// under `sensors`, as the loader would) whose reason contains `reason`.
fn check(config: &SensorSetConfig, key: &str, reason: &str) {
    let errors: Vec<_> = config
        .validate_for(&OUTPUTS)
        .into_iter()
        .map(|e| e.within("sensing"))
        .collect();
    assert!(
        errors
            .iter()
            .any(|e| e.key == key && e.reason.contains(reason)),
        "wanted `{key}`: …{reason}…, got {errors:#?}"
    );
    let refused = SensorSet::new(config, &OUTPUTS).expect_err("refused");
    println!("{refused}");
}

#[test]
fn a_good_config_is_accepted() {
    let c = parse(
        r#"
        seed = 1
        sensors = [
            { name = "q_gyro", source = "q", noise_std = 0.01, bias = 0.001, quantum = 0.0001, delay_samples = 2 },
            { name = "p_gyro", source = "p" },
        ]
        faults = [
            { sensor = "q_gyro", kind = "stuck", t = 13.0 },
            { sensor = "p_gyro", kind = "bias_jump", t = 5.0, bias = 0.02 },
            { sensor = "p_gyro", kind = "noise_burst", t = 5.0, t_end = 6.0, factor = 10.0 },
        ]
        "#,
    );
    assert_eq!(c.validate_for(&OUTPUTS), []);
    let set = SensorSet::new(&c, &OUTPUTS).expect("valid");
    assert_eq!(set.len(), 2);
}

#[test]
fn a_fault_on_a_sensor_that_does_not_exist_is_refused() {
    let c = parse(
        r#"
        sensors = [{ name = "q_gyro", source = "q" }]
        faults = [{ sensor = "r_gyro", kind = "stuck", t = 13.0 }]
        "#,
    );
    check(
        &c,
        "sensing.faults[0].sensor",
        "no sensor named `r_gyro` (sensors: q_gyro)",
    );
}

#[test]
fn a_source_that_is_not_a_plant_output_is_refused() {
    let c = parse(r#"sensors = [{ name = "a", source = "alpha" }]"#);
    assert_eq!(c.validate(), []); // only the plant knows its outputs
    check(
        &c,
        "sensing.sensors[0].source",
        "no plant output named `alpha` (outputs: p, q, r)",
    );
}

#[test]
fn bad_values_are_refused() {
    let c = parse(r#"sensors = [{ name = "a", source = "p", noise_std = -1.0 }]"#);
    check(&c, "sensing.sensors[0].noise_std", "must be >= 0");
    let c = parse(r#"sensors = [{ name = "a", source = "p", quantum = nan }]"#);
    check(&c, "sensing.sensors[0].quantum", "finite");
    let c = parse(r#"sensors = [{ name = "a", source = "p", delay_samples = 20000 }]"#);
    check(&c, "sensing.sensors[0].delay_samples", "must be <= 10000");
    let c = parse(r#"sensors = [{ name = "a", source = "p" }, { name = "a", source = "q" }]"#);
    check(&c, "sensing.sensors[1].name", "`a` appears twice");
    let c = parse("sensors = []");
    check(&c, "sensing.sensors", "at least one");
}

#[test]
fn fault_fields_must_fit_the_kind() {
    let c = parse(
        r#"
        sensors = [{ name = "a", source = "p" }]
        faults = [
            { sensor = "a", kind = "bias_jump", t = 1.0 },
            { sensor = "a", kind = "stuck", t = 1.0, factor = 2.0 },
            { sensor = "a", kind = "noise_burst", t = 2.0, t_end = 1.0, factor = -1.0 },
        ]
        "#,
    );
    check(
        &c,
        "sensing.faults[0].bias",
        "is required by a `bias_jump` fault",
    );
    check(
        &c,
        "sensing.faults[1].factor",
        "does not apply to a `stuck` fault",
    );
    check(&c, "sensing.faults[2].t_end", "must be >= t");
    check(&c, "sensing.faults[2].factor", "must be >= 0");
    assert_eq!(c.validate().len(), 4);
}

#[test]
fn unknown_fields_and_kinds_are_refused() {
    let err = toml::from_str::<SensorSetConfig>(
        r#"sensors = [{ name = "a", source = "p", sigma = 1.0 }]"#,
    )
    .expect_err("unknown field");
    assert!(err.to_string().contains("unknown field `sigma`"), "{err}");
    let err = toml::from_str::<SensorSetConfig>(
        r#"
        sensors = [{ name = "a", source = "p" }]
        faults = [{ sensor = "a", kind = "frozen", t = 1.0 }]
        "#,
    )
    .expect_err("unknown kind");
    assert!(
        err.to_string().contains("unknown variant `frozen`"),
        "{err}"
    );
}
