//! The linear plant's RK4 step and a sensor set's step allocate nothing: a counting global
//! allocator proves it.
use aeroloop_components::linear::{LinearPlant, LinearPlantConfig};
use aeroloop_components::sensors::{SensorSet, SensorSetConfig};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

const DT: f64 = 1e-3;

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

#[test]
fn linear_plant_step_does_not_allocate() {
    // Uncertainty, an unmatched term and changes inside the window: every path of the step.
    let config: LinearPlantConfig = toml::from_str(
        r#"
        a = [[0.0, 1.0, 0.0], [-2.0, -3.0, 0.5], [0.0, 0.0, -1.0]]
        b = [[0.0, 0.0], [1.0, 0.2], [0.0, 1.0]]
        c = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
        d = [[0.0, 0.0], [0.0, 0.1]]
        theta_star = [[0.1, 0.0], [0.0, 0.2], [0.0, 0.0], [0.05, 0.0]]
        unmatched = { b_u = [[1.0], [0.0], [0.0]], theta_u = [[0.0], [0.1], [0.0], [0.0]] }
        changes = [{ t = 0.3005, delta_a = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]] },
                   { t = 0.6, b_scale = [0.5, 1.0], delta_b = [[0.0, 0.0], [0.0, 0.0], [0.1, 0.0]] }]
        "#,
    )
    .expect("parses");
    let mut plant = LinearPlant::new(&config).expect("valid");
    let u = [0.1, -0.2];
    let mut y = [0.0; 2];
    let n = allocations_in(|| {
        for k in 0..1000 {
            let t = k as f64 * DT;
            let x = plant.step(t, DT, &u).expect("sizes fit");
            std::hint::black_box(x);
            plant.output(&u, &mut y).expect("sizes fit");
            std::hint::black_box(&y);
        }
    });
    assert_eq!(n, 0);
}

#[test]
fn sensor_set_step_does_not_allocate() {
    let config: SensorSetConfig = toml::from_str(
        r#"
        seed = 3
        sensors = [
            { name = "a", source = "y0", noise_std = 0.1, bias = 0.01, quantum = 0.001, delay_samples = 20 },
            { name = "b", source = "y1", noise_std = 0.2 },
        ]
        faults = [
            { sensor = "a", kind = "stuck", t = 0.8 },
            { sensor = "b", kind = "bias_jump", t = 0.2, bias = 1.0 },
            { sensor = "b", kind = "noise_burst", t = 0.4, t_end = 0.5, factor = 5.0 },
        ]
        "#,
    )
    .expect("parses");
    let mut set = SensorSet::new(&config, &["y0", "y1"]).expect("valid");
    let mut m = [0.0; 2];
    let n = allocations_in(|| {
        for k in 0..1000 {
            let t = k as f64 * DT;
            set.step(t, &[t.sin(), t.cos()], &mut m).expect("sizes fit");
            std::hint::black_box(&m);
        }
        set.reset();
    });
    assert_eq!(n, 0);
}
