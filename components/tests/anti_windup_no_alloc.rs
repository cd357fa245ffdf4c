//! One step of the anti-windup MRAC (with the integrator, rate limit, projection bound and a full
//! `Γ`, adapting and saturating) and of its node allocates nothing: a counting global allocator
//! (per thread) proves it. Construction may allocate; only steps are measured.
use aeroloop_components::adaptive::anti_windup::{
    AntiWindupConfig, AntiWindupDivergence, AntiWindupMrac, IntegralConfig, LambdaBounds,
};
use aeroloop_components::adaptive::{GainConfig, LinearReferenceConfig, WeightBoundConfig};
use aeroloop_components::nodes::{PilotInput, PilotShape};
use aeroloop_components::AntiWindupNode;
use aeroloop_components::AntiWindupNodeConfig;
use aeroloop_schemas::{Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

fn config() -> AntiWindupConfig {
    AntiWindupConfig {
        reference: LinearReferenceConfig {
            a_m: vec![vec![-8.0, -16.0], vec![1.0, 0.0]],
            b_m: vec![vec![0.0], vec![-1.0]],
            x_m0: None,
        },
        b: vec![vec![1.0], vec![0.0]],
        lambda_sign: vec![1.0],
        lambda0: None,
        lambda_bounds: LambdaBounds {
            min: 0.25,
            max: 4.0,
        },
        q: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
        gamma: GainConfig::Matrix(vec![
            vec![2.0, 0.1, 0.0],
            vec![0.1, 2.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ]),
        gamma_lambda: GainConfig::Scalar(1.0),
        u_min: vec![-5.0],
        u_max: vec![5.0],
        rate_max: Some(vec![10.0]),
        anti_windup: true,
        k0: None,
        // A full Γ: the clip (the projection refuses a non-scalar Γ).
        bound: WeightBoundConfig::NormClip { max_norm: 50.0 },
        divergence: AntiWindupDivergence {
            max_gain_norm: 49.0,
            max_command: 1e6,
        },
        regressor_max: 5.0,
        enable_at_s: 0.0,
        disable_at_s: None,
        integral: Some(IntegralConfig {
            h: vec![vec![1.0]],
            limit: vec![0.5],
            reset: true,
            reset_u0: 1.0,
        }),
    }
}

#[test]
fn core_steps_do_not_allocate() {
    let dt = 1e-3;
    let mut law = AntiWindupMrac::new(&config(), dt).expect("valid");
    let mut saturated = 0;
    let mut active = 0;
    let n = allocations_in(|| {
        for k in 0..5000 {
            let t = k as f64 * dt;
            let x = 3.0 * (0.7 * t).sin();
            let status = law.step(t, &[x], &[4.0]).expect("lengths");
            saturated += usize::from(status.saturated);
            active += usize::from(status.active);
        }
    });
    assert_eq!(n, 0, "{n} allocations in 5000 steps");
    assert!(
        saturated > 100 && active == 5000,
        "saturated {saturated}, active {active}"
    );
}

#[test]
fn node_steps_do_not_allocate_and_wait_for_an_estimate() {
    let dt = 1e-3;
    let node_config = AntiWindupNodeConfig {
        state_indices: vec![0],
        pilot: vec![PilotInput {
            axis: 0,
            kind: PilotShape::Doublet,
            amplitude: 4.0,
            start_s: 0.1,
            duration_s: 1.0,
        }],
        law: config(),
    };
    let mut node = AntiWindupNode::new(&node_config, dt).expect("valid");
    // No estimate yet: no output.
    let mut outputs = Outputs::default();
    let time = FrameTime {
        frame: 0,
        t: 0.0,
        dt,
    };
    node.step(&time, &Inputs::default(), &mut outputs);
    assert!(outputs.command.is_none() && outputs.telemetry.is_none());
    let mut est = Estimate::blank(NodeRole::Estimator);
    let n = allocations_in(|| {
        for k in 1..3000u64 {
            let t = k as f64 * dt;
            est.set(&[0.5 * (t).sin()]).expect("capacity");
            let inputs = Inputs {
                estimate: Some(est),
                ..Inputs::default()
            };
            let mut outputs = Outputs::default();
            node.step(&FrameTime { frame: k, t, dt }, &inputs, &mut outputs);
            assert!(outputs.command.is_some());
        }
    });
    assert_eq!(n, 0, "{n} allocations in the node's steps");
}
