//! The F-16 plant node's `step` allocates nothing — through a CG change, sensors, a rejected
//! surface sample with its event — counted by a per-thread counting global allocator. The time
//! per step is measured by `cargo bench --bench step_cores`.
use aeroloop_components::sensors::SensorSetConfig;
use aeroloop_components::{F16PlantConfig, F16PlantNode};
use aeroloop_schemas::{FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore, SurfacePositions};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn the_f16_plant_node_steps_without_allocating() {
    let config: F16PlantConfig = match toml::from_str(
        "trim = { vt_ft_s = 528.1, altitude_ft = 15000.0 }\n\
         effect = [[0.5, 0.5, 0.0, 0.0], [-0.175, 0.175, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]\n\
         changes = [{ t = 0.5, xcg = 0.40 }]",
    ) {
        Ok(c) => c,
        Err(e) => panic!("{e}"),
    };
    let sensors: SensorSetConfig = match toml::from_str(
        r#"seed = 3
        sensors = [
            { name = "q", source = "q_rad_s", noise_std = 0.001, delay_samples = 5 },
            { name = "alpha", source = "alpha_rad", quantum = 0.001 },
        ]"#,
    ) {
        Ok(s) => s,
        Err(e) => panic!("{e}"),
    };
    let mut node = match F16PlantNode::new(&config).and_then(|n| n.with_sensors(&sensors)) {
        Ok(n) => n,
        Err(e) => panic!("{e}"),
    };
    let mut good = SurfacePositions::blank(NodeRole::Actuator);
    let mut bad = SurfacePositions::blank(NodeRole::Actuator);
    assert!(good.set(&[0.0; 4], &[0.0; 4]).is_ok());
    assert!(bad.set(&[0.0; 3], &[0.0; 3]).is_ok());
    // The counter works: a Vec allocates.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 8]))) >= 1);
    let (mut published, mut events) = (0, 0);
    let n = allocations_in(|| {
        let mut out = Outputs::default();
        for k in 0..1000u64 {
            good.u[0] = if k % 200 < 100 { 1.0 } else { -1.0 };
            good.u[1] = good.u[0];
            let surfaces = if k == 700 { bad } else { good };
            let inputs = Inputs {
                surfaces: Some(surfaces),
                ..Inputs::default()
            };
            let time = FrameTime {
                frame: k,
                t: k as f64 * 1e-3,
                dt: 1e-3,
            };
            out.clear();
            node.step(&time, &inputs, &mut out);
            published += usize::from(out.sensors.is_some());
            events += out.events.as_slice().len();
        }
    });
    println!(
        "allocations in 1000 steps: {n}; xcg now {}",
        node.model().xcg()
    );
    assert_eq!(n, 0);
    assert_eq!(published, 1000);
    assert_eq!(events, 1, "the wrong-length sample raised its event");
    assert_eq!(
        node.model().xcg(),
        0.40,
        "the CG change happened inside the loop"
    );
}
