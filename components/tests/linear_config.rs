//! Bad linear-plant configs are refused, every problem named by key and reason.
use aeroloop_components::linear::{LinearPlant, LinearPlantConfig};
use aeroloop_components::ConfigError;

const GOOD: &str = r#"
    a = [[0.0, 1.0], [-2.0, -3.0]]
    b = [[0.0], [1.0]]
    c = [[1.0, 0.0]]
    states = ["theta", "q"]
    inputs = ["de"]
    outputs = ["theta"]
"#;

fn parse(extra: &str) -> LinearPlantConfig {
    toml::from_str(&format!("{GOOD}\n{extra}")).expect("parses")
}

/// `config` is refused, and among its errors (keys placed under `plant`, as the scenario
/// loader does) is one for `key` whose reason contains `reason`.
fn check(config: &LinearPlantConfig, key: &str, reason: &str) {
    let errors: Vec<ConfigError> = config
        .validate()
        .into_iter()
        .map(|e| e.within("plant"))
        .collect();
    assert!(
        errors
            .iter()
            .any(|e| e.key == key && e.reason.contains(reason)),
        "wanted `{key}`: …{reason}…, got {errors:#?}"
    );
    let refused = LinearPlant::new(config).expect_err("refused");
    assert_eq!(refused.errors.len(), errors.len());
    println!("{}", refused);
}

#[test]
fn the_good_config_is_accepted() {
    let c = parse("");
    assert_eq!(c.validate(), []);
    let plant = LinearPlant::new(&c).expect("valid");
    assert_eq!(plant.state_names(), ["theta", "q"]);
    assert_eq!(plant.input_names(), ["de"]);
    assert_eq!(plant.basis_names(), ["theta", "q", "bias"]);
}

#[test]
fn matrices_that_do_not_fit_are_refused() {
    let mut c = parse("");
    c.a[1].push(0.0);
    check(
        &c,
        "plant.a[1]",
        "has 3 entries, expected 2 (A must be square)",
    );

    let mut c = parse("");
    c.b.push(vec![1.0]);
    check(&c, "plant.b", "has 3 rows, expected 2");

    let mut c = parse("");
    c.b = vec![vec![0.0, 1.0], vec![1.0]];
    check(&c, "plant.b[1]", "has 1 entries, expected 2");

    let mut c = parse("");
    c.c = vec![vec![1.0, 0.0, 0.0]];
    check(&c, "plant.c[0]", "expected 2 (one per state");

    let mut c = parse("d = [[0.0, 0.0]]");
    c.outputs = vec!["theta".into()];
    check(&c, "plant.d[0]", "has 2 entries, expected 1");

    let c = parse("d = [[0.0], [1.0]]");
    check(&c, "plant.d", "has 2 rows, expected 1");

    let mut c = parse("");
    c.a[0][1] = f64::NAN;
    check(&c, "plant.a[0][1]", "finite");

    let mut c = parse("");
    c.a = vec![vec![0.0; 17]; 17];
    c.b = vec![vec![0.0]; 17];
    c.c = vec![vec![0.0; 17]];
    c.states = vec![];
    check(&c, "plant.a", "more than the capacity of 16");
}

#[test]
fn names_of_the_wrong_length_are_refused() {
    let mut c = parse("");
    c.states.push("r".into());
    check(
        &c,
        "plant.states",
        "has 3 names, expected 2 (one per state)",
    );
    let mut c = parse("");
    c.inputs = vec!["de".into(), "da".into()];
    check(&c, "plant.inputs", "has 2 names, expected 1");
    let mut c = parse("");
    c.states = vec!["q".into(), "q".into()];
    check(&c, "plant.states[1]", "`q` appears twice");
    let mut c = parse("");
    c.states = vec!["bias".into(), "q".into()];
    check(&c, "plant.states", "reserved");
}

#[test]
fn uncertainty_that_does_not_fit_is_refused() {
    let c = parse("theta_star = [[0.1], [0.2]]");
    check(&c, "plant.theta_star", "has 2 rows, expected 3");
    let c = parse("basis = [\"q\", \"r\"]\ntheta_star = [[0.1], [0.2]]");
    check(
        &c,
        "plant.basis[1]",
        "`r` is neither a state (theta, q) nor `bias`",
    );
    let c = parse("unmatched = { b_u = [[1.0]], theta_u = [[0.1], [0.0], [0.0]] }");
    check(&c, "plant.unmatched.b_u", "has 1 rows, expected 2");
    let c = parse("unmatched = { b_u = [[1.0], [0.0]], theta_u = [[0.1, 0.0], [0.0], [0.0]] }");
    check(
        &c,
        "plant.unmatched.theta_u[0]",
        "has 2 entries, expected 1",
    );
}

#[test]
fn changes_that_do_not_fit_are_refused() {
    let c = parse("changes = [{ t = 13.0, delta_a = [[0.0, 0.0]] }]");
    check(&c, "plant.changes[0].delta_a", "has 1 rows, expected 2");
    let c = parse("changes = [{ t = 13.0, b_scale = [0.5, 0.5] }]");
    check(&c, "plant.changes[0].b_scale", "has 2 entries, expected 1");
    let c = parse(
        "changes = [{ t = 1.0, b_scale = [0.5] }, { t = 13.0, delta_b = [[0.0], [1.0, 2.0]] }]",
    );
    check(
        &c,
        "plant.changes[1].delta_b[1]",
        "has 2 entries, expected 1",
    );
    let c = parse("changes = [{ t = 13.0 }]");
    check(&c, "plant.changes[0]", "changes nothing");
    let c = parse("changes = [{ t = nan, b_scale = [0.0] }]");
    check(&c, "plant.changes[0].t", "finite");
}

#[test]
fn every_problem_is_listed_at_once() {
    let mut c = parse("changes = [{ t = 13.0, delta_a = [[0.0]] }]");
    c.b.push(vec![0.0]);
    c.states.pop();
    let keys: Vec<String> = c.validate().into_iter().map(|e| e.key).collect();
    assert_eq!(
        keys,
        ["b", "states", "changes[0].delta_a", "changes[0].delta_a[0]"]
    );
}

#[test]
fn unknown_fields_are_refused() {
    let err = toml::from_str::<LinearPlantConfig>(&format!("{GOOD}\nthetastar = [[0.0]]"))
        .expect_err("unknown field");
    assert!(
        err.to_string().contains("unknown field `thetastar`"),
        "{err}"
    );
    let err = toml::from_str::<LinearPlantConfig>(&format!(
        "{GOOD}\nchanges = [{{ t = 1.0, delta_c = [[0.0]] }}]"
    ))
    .expect_err("unknown field");
    assert!(err.to_string().contains("unknown field `delta_c`"), "{err}");
}
