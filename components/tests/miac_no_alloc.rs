//! The estimator node with identification channels and the MIAC controller node (R-S-T and GPC)
//! allocate nothing per step — redesigns, refusals, refused samples and an estimate without the
//! controlled output (its event) included — measured by a
//! counting global allocator (per thread). Construction may allocate; only steps are counted.
use aeroloop_components::ident::ident_flags;
use aeroloop_components::{EstimatorNode, MiacNode, MiacNodeConfig, PassThroughEstimatorConfig};
use aeroloop_schemas::{
    ActuatorCommand, Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, Sensors, StepCore,
    SurfacePositions,
};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

fn time(k: u64) -> FrameTime {
    FrameTime {
        frame: k,
        t: k as f64 * 0.02,
        dt: 0.02,
    }
}

fn wiggle(k: u64) -> f64 {
    if (k / 3).wrapping_mul(2_654_435_761) % 7 < 3 {
        1.0
    } else {
        -1.0
    }
}

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

#[test]
fn identifying_estimator_steps_do_not_allocate() {
    // Two channels, 4 + 4 = 8 parameters (the estimate's capacity), off-trim on one.
    let c: PassThroughEstimatorConfig = toml::from_str(
        "[[ident]]\noutput = 0\ninput = \"surface\"\nna = 2\nnb = 2\n\
         output_trim = { trim = 1.0, time_constant_s = 5.0 }\n\
         [[ident]]\noutput = 1\ninput = \"command\"\nna = 1\nnb = 3\ndelay = 1\n\
         rls = { forgetting = { kind = \"exponential\", lambda1 = 0.98 } }",
    )
    .unwrap();
    let mut node = EstimatorNode::new(&c).unwrap();
    let (mut y, mut z, mut out) = (0.0, 0.0, Outputs::default());
    let mut sensors = Sensors::blank(NodeRole::Plant);
    let mut surfaces = SurfacePositions::blank(NodeRole::Actuator);
    let mut command = ActuatorCommand::blank(NodeRole::Controller);
    let mut published = 0;
    let n = allocations_in(|| {
        for k in 0..2000u64 {
            let u = wiggle(k);
            y = 0.95 * y + 0.01 * u; // any data will do
            z = 0.5 * z + u;
            let bad = k % 500 == 250;
            let _ = sensors.set(&[if bad { f64::NAN } else { y }, z]);
            let _ = surfaces.set(&[u], &[0.0]);
            let _ = command.set(&[u]);
            let inputs = Inputs {
                sensors: Some(sensors),
                surfaces: Some(surfaces),
                command: Some(command),
                ..Inputs::default()
            };
            out.clear();
            node.step(&time(k), &inputs, &mut out);
            published += usize::from(out.estimate.is_some_and(|e| e.param_len == 8));
        }
    });
    assert_eq!(n, 0, "{n} allocations in 2000 steps");
    assert_eq!(published, 2000);
}

fn miac(design: &str) -> MiacNode {
    let c: MiacNodeConfig = toml::from_str(&format!(
        "na = 2\nnb = 2\nactuator_lambda_per_s = 20.2\n\
         initial_model = {{ a = [-1.948694, 0.951229], b = [-0.0011800, -0.0011605] }}\n\
         design = {design}\nsupervisor = {{ every_frames = 5, require_stable_model = true }}\n\
         dither = {{ amplitude = 0.3, clock_period = 3, seed = 7 }}\n\
         reference = [{{ axis = 0, kind = \"doublet\", amplitude = 2.0, start_s = 1.0, duration_s = 2.0 }}]"
    ))
    .unwrap();
    MiacNode::new(&c, 0.02).unwrap()
}

#[test]
fn miac_steps_do_not_allocate_with_redesigns_and_refusals() {
    let designs = [
        "{ kind = \"rst\", closed_loop_poles = [{ kind = \"continuous\", omega_rad_s = 3.0, zeta = 0.8 }, { kind = \"discrete_real\", z = 0.6676 }, { kind = \"discrete_real\", z = 0.85 }], tracking_poles = [{ kind = \"continuous\", omega_rad_s = 2.0, zeta = 1.0 }] }",
        "{ kind = \"gpc\", ny = 20, nu = 10, lambda = 0.1, u_min = -20.0, u_max = 20.0, du_max = 1.0 }",
    ];
    for design in designs {
        let mut node = miac(design);
        let mut est = Estimate::blank(NodeRole::Estimator);
        let mut out = Outputs::default();
        let n = allocations_in(|| {
            for k in 0..1000u64 {
                // The estimate moves, is flagged now and then (this channel, then another one),
                // is unstable once in a while, and lacks the output for a few frames.
                let s = 1.0 + 0.3 * ((k / 50) % 3) as f64;
                let a2 = if k % 200 == 100 { 1.2 } else { 0.951229 };
                let y = 0.01 * wiggle(k);
                let _ = est.set(if k % 250 < 5 {
                    &[]
                } else {
                    std::slice::from_ref(&y)
                });
                let _ =
                    est.set_params(&[-1.948694, a2, -0.0011800 * s, -0.0011605 * s], &[1e-3; 4]);
                est.estimate_flags = if k % 150 < 10 {
                    ident_flags::ILL_CONDITIONED | ident_flags::ill_conditioned_at(0)
                } else if k % 150 < 20 {
                    ident_flags::ILL_CONDITIONED | ident_flags::ill_conditioned_at(4)
                } else {
                    0
                };
                let inputs = Inputs {
                    estimate: Some(est),
                    ..Inputs::default()
                };
                out.clear();
                node.step(&time(k), &inputs, &mut out);
            }
        });
        assert_eq!(n, 0, "{n} allocations in 1000 steps of {design}");
        assert!(
            node.redesigns() > 10 && node.refusals() > 2,
            "{} {}",
            node.redesigns(),
            node.refusals()
        );
    }
}
