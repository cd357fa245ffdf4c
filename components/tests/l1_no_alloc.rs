//! One step of study 002's L1 controller allocates nothing — the core with a third-order shaped
//! filter and sub-steps, and the controller node around it — while adapting: a counting global
//! allocator (per thread) proves it. Construction may allocate; only steps are measured.
use aeroloop_components::adaptive::l1::{
    L1BaselineConfig, L1BoundsConfig, L1Config, L1Controller, L1FilterConfig, L1TelemetryKind,
};
use aeroloop_components::adaptive::DivergenceConfig;
use aeroloop_components::{L1Node, L1NodeConfig, PilotInput, PilotShape};
use aeroloop_schemas::{Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

const T: f64 = 0.001;

/// A 3-axis rate loop with integrators: `x = [p, q, r, ∫e_p, ∫e_q, ∫e_r]`, the paper's shaped
/// `D1` (corrected, see `adaptive::l1`), 4 sub-steps.
fn config() -> L1Config {
    let mut a = vec![vec![0.0; 6]; 6];
    let ap = [[-2.0, 0.0, 0.3], [0.0, -1.2, 0.0], [-0.2, 0.0, -0.6]];
    for i in 0..3 {
        a[i][..3].copy_from_slice(&ap[i]);
        a[3 + i][i] = -1.0;
    }
    let bp = [[0.35, 0.0, 0.05], [0.0, -0.2, 0.0], [0.01, 0.0, -0.08]];
    let mut b1 = vec![vec![0.0; 3]; 6];
    let mut b2 = vec![vec![0.0; 3]; 6];
    for i in 0..3 {
        b1[i].copy_from_slice(&bp[i]);
        b2[3 + i][i] = 1.0;
    }
    let diag = |n: usize, v: &[f64]| -> Vec<Vec<f64>> {
        (0..n)
            .map(|i| (0..n).map(|j| if i == j { v[i] } else { 0.0 }).collect())
            .collect()
    };
    L1Config {
        a,
        b1,
        b2,
        measured_states: Some(3),
        baseline: L1BaselineConfig::Lqr {
            q: diag(6, &[1.0, 1.0, 1.0, 10.0, 10.0, 10.0]),
            r: diag(3, &[0.01, 0.01, 0.01]),
            k_z: vec![],
        },
        lyapunov_q: diag(6, &[1.0; 6]),
        gamma: 1e4,
        omega_lower: 0.1,
        omega_upper: 1.5,
        omega0: vec![],
        bounds: L1BoundsConfig {
            theta: 50.0,
            sigma: 50.0,
            k_x: 100.0,
            k_z: 100.0,
            epsilon: 0.1,
        },
        k: vec![20.0; 3],
        filter: L1FilterConfig::TransferFunction {
            num: vec![36.0, 12.0, 1.0],
            den: vec![64.0, 576.0, 81.0, 0.0],
        },
        substeps: 4,
        regressor_bound: 1.0,
        divergence: DivergenceConfig {
            max_weight_norm: 250.0,
            max_u_ad: 1e6,
        },
        enable_at_s: 0.0,
        disable_at_s: None,
        lipschitz: None,
    }
}

#[test]
fn an_l1_core_step_does_not_allocate() {
    let mut ctl = L1Controller::new(&config(), T).expect("valid");
    // Off-nominal states so that every estimate moves.
    let x = [0.1, -0.05, 0.02];
    let z = [0.2, 0.1, -0.1];
    let first = ctl.step(0.0, &x, &z).expect("lengths");
    assert!(first.status.active);
    let mut last = first;
    let n = allocations_in(|| {
        for k in 1..=1000 {
            last = ctl.step(k as f64 * T, &x, &z).expect("lengths");
        }
    });
    assert_eq!(n, 0, "allocations in 1000 steps");
    assert!(last.status.active && last.status.weight_norm > 0.0);
    assert!(ctl.u_ad().iter().any(|v| *v != 0.0));
}

#[test]
fn an_l1_node_step_does_not_allocate() {
    let config = L1NodeConfig {
        l1: config(),
        state_indices: vec![0, 1, 2],
        reference: vec![PilotInput {
            axis: 1,
            kind: PilotShape::Doublet,
            amplitude: 0.1,
            start_s: 0.1,
            duration_s: 0.2,
        }],
        telemetry: L1TelemetryKind::Predictor,
    };
    let mut node = L1Node::new(&config, T).expect("valid");
    let mut est = Estimate::blank(NodeRole::Estimator);
    est.set(&[0.1, -0.05, 0.02]).expect("capacity");
    let inputs = Inputs {
        estimate: Some(est),
        ..Inputs::default()
    };
    let mut out = Outputs::default();
    let time = |k: u64| FrameTime {
        frame: k,
        t: k as f64 * T,
        dt: T,
    };
    node.step(&time(0), &inputs, &mut out);
    assert!(out.command.is_some() && out.telemetry.is_some());
    let n = allocations_in(|| {
        for k in 1..=1000 {
            out.clear();
            node.step(&time(k), &inputs, &mut out);
            std::hint::black_box(&out);
        }
    });
    assert_eq!(n, 0, "allocations in 1000 node steps");
    let tel = out.telemetry.expect("telemetry");
    assert_eq!(tel.adaptation_on, 1);
}
