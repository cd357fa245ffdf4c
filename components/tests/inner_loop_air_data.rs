//! The inner-loop node reads the sigma-pi terms' air data from the estimate: `α`, `β` by index
//! and `q̄ = ½ ρ(h) V²` from airspeed and altitude. Checked through `u_ad = Θ₀ᵀ Φ` of the first
//! step (the weights before any update), with `q̄` computed independently from the book's
//! atmosphere formula.
use aeroloop_components::InnerLoopNode;
use aeroloop_components::InnerLoopNodeConfig;
use aeroloop_schemas::{Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore};

/// One axis (pitch), basis `sigma_pi_aero` = q̄/q̄_ref [1, α, β, α², β², αβ]; Θ₀ picks `α`
/// (row 1) and `β` (row 2) with weights 1 and 10.
fn config(air_data: &str) -> InnerLoopNodeConfig {
    let text = format!(
        r#"
rate_indices = [7]
{air_data}

[inner_loop]
period_s = 0.01
reference = {{ axes = [{{ omega_rad_s = 1.5, zeta = 0.7, gain = 1.0 }}] }}
baseline = {{ k_p = [2.1], k_i = [2.25], a11 = [[-1.0]], b1 = [[-0.2]] }}

[inner_loop.augmentation.law]
law = {{ kind = "mrac" }}
gamma = 1.0
q = [[2.0, 0.0], [0.0, 2.0]]
bound = {{ kind = "projection", theta_max = 100.0, epsilon = 0.1 }}
divergence = {{ max_weight_norm = 99.0, max_u_ad = 1000.0 }}
theta0 = [[0.0], [1.0], [10.0], [0.0], [0.0], [0.0]]

[inner_loop.augmentation.basis]
terms = ["sigma_pi_aero"]
dynamic_pressure_ref = 300.0
"#
    );
    toml::from_str(&text).expect("config parses")
}

fn estimate(values: &[f64]) -> Inputs {
    let mut e = Estimate::blank(NodeRole::Estimator);
    e.set(values).expect("capacity");
    Inputs {
        estimate: Some(e),
        ..Inputs::default()
    }
}

fn u_ad_norm(node: &mut InnerLoopNode, inputs: &Inputs) -> (f64, Outputs) {
    let mut out = Outputs::default();
    let time = FrameTime {
        frame: 0,
        t: 0.0,
        dt: 0.01,
    };
    node.step(&time, inputs, &mut out);
    let tel = out.telemetry.expect("telemetry");
    (tel.u_ad_norm, out)
}

/// The F-16 plant's 13 outputs: Vt, α, β, φ, θ, ψ, p, q, r, north, east, h, power.
fn f16_outputs(vt: f64, alpha: f64, beta: f64, h: f64) -> Vec<f64> {
    vec![
        vt, alpha, beta, 0.0, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, h, 10.0,
    ]
}

#[test]
fn alpha_beta_and_dynamic_pressure_come_from_the_estimate() {
    let cfg = config(
        "[air_data]\nalpha_index = 1\nbeta_index = 2\nairspeed_index = 0\naltitude_index = 11",
    );
    assert!(cfg.validate().is_empty(), "{:#?}", cfg.validate());
    let mut node = InnerLoopNode::new(&cfg).expect("valid");
    let (vt, alpha, beta, h) = (600.0, 0.1, 0.02, 10_000.0);
    let (got, _) = u_ad_norm(&mut node, &estimate(&f16_outputs(vt, alpha, beta, h)));
    // Independently: ρ = 2.377e-3 (1 − 0.703e-5 h)^4.14, q̄ = ½ ρ V².
    let rho = 2.377e-3 * (1.0 - 0.703e-5 * h).powf(4.14);
    let qbar = 0.5 * rho * vt * vt;
    let expected = qbar / 300.0 * (1.0 * alpha + 10.0 * beta);
    assert!(
        (got - expected.abs()).abs() < 1e-9 * expected.abs(),
        "{got} vs {expected}"
    );
}

#[test]
fn without_air_data_alpha_and_beta_are_zero() {
    let mut node = InnerLoopNode::new(&config("dynamic_pressure = 300.0")).expect("valid");
    let (got, _) = u_ad_norm(&mut node, &estimate(&f16_outputs(600.0, 0.1, 0.02, 0.0)));
    assert_eq!(got, 0.0);
}

#[test]
fn air_data_indices_are_checked() {
    let cfg = config("[air_data]\nalpha_index = 40\nairspeed_index = 0");
    let keys: Vec<String> = cfg.validate().into_iter().map(|e| e.key).collect();
    assert!(
        keys.contains(&"air_data.alpha_index".to_string()),
        "{keys:?}"
    );
    assert!(keys.contains(&"air_data".to_string()), "{keys:?}");
    // Sigma-pi terms with neither a measured nor a configured q̄ would be identically zero.
    let keys: Vec<String> = config("").validate().into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["dynamic_pressure"]);
    // An estimate too short for the air data: no command, an event.
    let cfg = config("dynamic_pressure = 300.0\n[air_data]\nalpha_index = 12");
    let mut node = InnerLoopNode::new(&cfg).expect("valid");
    let mut out = Outputs::default();
    let time = FrameTime {
        frame: 0,
        t: 0.0,
        dt: 0.01,
    };
    node.step(&time, &estimate(&[0.0; 9]), &mut out);
    assert!(out.command.is_none());
    assert_eq!(out.events.as_slice().len(), 1);
}
