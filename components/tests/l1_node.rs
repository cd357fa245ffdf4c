//! The L1 controller node and the core's safeguards: no estimate → no output; a non-finite
//! command is withheld with an event; the divergence trip switches adaptation off for good with
//! one event and leaves the baseline alone flying; the on/off window; the node's own validation.
use aeroloop_components::adaptive::l1::{
    L1BaselineConfig, L1BoundsConfig, L1Config, L1Controller, L1FilterConfig, L1TelemetryKind,
};
use aeroloop_components::adaptive::DivergenceConfig;
use aeroloop_components::{L1Node, L1NodeConfig, PilotInput, PilotShape};
use aeroloop_schemas::{
    event_code, Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore,
};

const T: f64 = 0.001;

/// A scalar loop with an integrator: `x = [x_p, ∫(z_c − x_p)]`, `ẋ_p = −x_p + u`, baseline
/// `u_L = −2 x_p + 3 ∫e` (so `A_m = [[−3, 3], [−1, 0]]`, poles −1.5 ± 0.87j).
fn config() -> L1Config {
    L1Config {
        a: vec![vec![-1.0, 0.0], vec![-1.0, 0.0]],
        b1: vec![vec![1.0], vec![0.0]],
        b2: vec![vec![0.0], vec![1.0]],
        measured_states: Some(1),
        baseline: L1BaselineConfig::Gains {
            k_x: vec![vec![-2.0, 3.0]],
            k_z: vec![],
        },
        lyapunov_q: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
        gamma: 1e4,
        omega_lower: 0.2,
        omega_upper: 2.0,
        omega0: vec![],
        bounds: L1BoundsConfig {
            theta: 10.0,
            sigma: 10.0,
            k_x: 10.0,
            k_z: 10.0,
            epsilon: 0.1,
        },
        k: vec![20.0],
        filter: L1FilterConfig::FirstOrder,
        substeps: 1,
        regressor_bound: 1.0,
        divergence: DivergenceConfig {
            max_weight_norm: 15.0,
            max_u_ad: 1e3,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        lipschitz: None,
    }
}

fn node_config(l1: L1Config) -> L1NodeConfig {
    L1NodeConfig {
        l1,
        state_indices: vec![2],
        reference: vec![PilotInput {
            axis: 0,
            kind: PilotShape::Step,
            amplitude: 0.5,
            start_s: 0.0,
            duration_s: 0.0,
        }],
        telemetry: L1TelemetryKind::Reference,
    }
}

fn time(k: u64) -> FrameTime {
    FrameTime {
        frame: k,
        t: k as f64 * T,
        dt: T,
    }
}

fn estimate(values: &[f64]) -> Inputs {
    let mut est = Estimate::blank(NodeRole::Estimator);
    est.set(values).expect("capacity");
    Inputs {
        estimate: Some(est),
        ..Inputs::default()
    }
}

#[test]
fn without_an_estimate_the_node_outputs_nothing() {
    let mut node = L1Node::new(&node_config(config()), T).expect("valid");
    let mut out = Outputs::default();
    node.step(&time(0), &Inputs::default(), &mut out);
    assert!(out.command.is_none() && out.telemetry.is_none());
    assert!(out.events.as_slice().is_empty());
}

#[test]
fn the_node_commands_the_baseline_and_reports_the_reference_error() {
    let mut node = L1Node::new(&node_config(config()), T).expect("valid");
    let mut out = Outputs::default();
    // x_p = 0.25 at entry 2; the integrator starts at 0: u_L = −2 · 0.25 = −0.5, u_ad = 0 at t = 0.
    node.step(&time(0), &estimate(&[9.0, 9.0, 0.25]), &mut out);
    let cmd = out.command.expect("command");
    assert_eq!(cmd.values(), &[-0.5]);
    let tel = out.telemetry.expect("telemetry");
    // The first step starts the reference model at the state: e = 0, r = z_c.
    assert_eq!((tel.len, tel.x_m[0], tel.e[0]), (1, 0.25, 0.0));
    assert_eq!((tel.r_len, tel.r[0]), (1, 0.5));
    assert_eq!(tel.adaptation_on, 1);
    // One frame later the integrator holds T (z_c − x_p) = 0.25 ms exactly (ZOH of ẋ_I = z − x).
    out.clear();
    node.step(&time(1), &estimate(&[9.0, 9.0, 0.25]), &mut out);
    let u = out.command.expect("command").values()[0];
    let u_l = -2.0 * 0.25 + 3.0 * (T * 0.25);
    let u_ad = node.core().u_ad()[0];
    assert!((u - (u_l + u_ad)).abs() < 1e-15, "{u} vs {u_l} + {u_ad}");
    // x_m advanced by the exact ZOH of A_m from [0.25, 0] with z = 0.5, against a fine Euler
    // integration of the same ODE done here.
    let (mut a, mut b) = (0.25f64, 0.0f64);
    let n = 100_000;
    let h = T / n as f64;
    for _ in 0..n {
        let (da, db) = (-3.0 * a + 3.0 * b, 0.5 - a);
        a += h * da;
        b += h * db;
    }
    let tel = out.telemetry.expect("telemetry");
    assert!((tel.x_m[0] - a).abs() < 1e-9, "{} vs {a}", tel.x_m[0]);
}

#[test]
fn a_non_finite_command_is_withheld_with_an_event() {
    let mut node = L1Node::new(&node_config(config()), T).expect("valid");
    let mut out = Outputs::default();
    // Finite, but −2 x overflows.
    node.step(&time(0), &estimate(&[0.0, 0.0, f64::MAX]), &mut out);
    assert!(out.command.is_none() && out.telemetry.is_none());
    let codes: Vec<u32> = out.events.as_slice().iter().map(|e| e.code).collect();
    assert!(codes.contains(&event_code::OUTPUT_NON_FINITE), "{codes:?}");
}

#[test]
fn a_too_short_estimate_is_rejected_with_an_event() {
    let mut node = L1Node::new(&node_config(config()), T).expect("valid");
    let mut out = Outputs::default();
    node.step(&time(0), &estimate(&[0.0, 0.0]), &mut out);
    assert!(out.command.is_none());
    assert_eq!(out.events.as_slice()[0].code, event_code::INPUT_REJECTED);
}

#[test]
fn divergence_trips_adaptation_off_once_and_the_baseline_flies() {
    let mut c = config();
    c.divergence.max_u_ad = 1e-3;
    let mut node = L1Node::new(&node_config(c), T).expect("valid");
    let mut out = Outputs::default();
    let (mut trips, mut first_off) = (0, None);
    // A plant the baseline does not know (ẋ = −x + 0.5 u + 1, simulated here): the estimates and
    // u_ad grow until |u_ad| passes 1e-3.
    let mut x = 0.0f64;
    for k in 0..2000u64 {
        out.clear();
        node.step(&time(k), &estimate(&[0.0, 0.0, x]), &mut out);
        trips += out
            .events
            .as_slice()
            .iter()
            .filter(|e| e.code == event_code::ADAPTATION_OFF)
            .count();
        let tel = out.telemetry.expect("telemetry");
        if tel.adaptation_on == 0 && first_off.is_none() {
            first_off = Some(k);
        }
        let core = node.core();
        if first_off.is_some() {
            assert_eq!(tel.adaptation_on, 0, "latched off");
            assert_eq!(core.u_ad(), &[0.0]);
            assert_eq!(core.command(), core.u_l(), "the baseline alone");
        }
        let u = out.command.expect("command").values()[0];
        x += T * (-x + 0.5 * u + 1.0);
    }
    eprintln!("tripped at frame {first_off:?}");
    assert_eq!(trips, 1);
    assert!(first_off.is_some_and(|k| k > 0));
}

#[test]
fn adaptation_runs_only_inside_its_window() {
    let mut c = config();
    c.enable_at_s = 0.5;
    c.disable_at_s = Some(1.0);
    let mut ctl = L1Controller::new(&c, T).expect("valid");
    let mut x = 0.0f64;
    for k in 0..1500 {
        let t = k as f64 * T;
        let out = ctl.step(t, &[x], &[0.5]).expect("lengths");
        let inside = (0.5..1.0).contains(&t);
        assert_eq!(out.status.active, inside, "t = {t}");
        if !inside {
            assert_eq!(ctl.u_ad(), &[0.0]);
            if t < 0.5 {
                // Off before: the predictor sits on the measurement, the estimates at start.
                assert_eq!(ctl.predictor()[0], x);
                assert_eq!(ctl.estimate_norm(), 0.0);
            }
        }
        x += T * (-x + 0.5 * ctl.command()[0] + 1.0);
    }
    // Frozen after the window: the estimates moved inside it.
    assert!(ctl.estimate_norm() > 0.0);
}

#[test]
fn the_nodes_own_checks_name_their_keys() {
    let mut c = node_config(config());
    c.state_indices = vec![0, 1];
    c.reference[0].axis = 3;
    let keys: Vec<String> = c.validate(T).into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["state_indices", "reference[0].axis"]);
    let mut c = node_config(config());
    c.l1.gamma = 0.0;
    let keys: Vec<String> = c.validate(T).into_iter().map(|e| e.key).collect();
    assert_eq!(keys, ["l1.gamma"]);
    assert!(L1Node::new(&c, T).is_err());
}
