//! A step of a 4-surface set with fourth-order actuators, delays and failures allocates nothing.
use aeroloop_components::actuators::{
    f16_split_elevator, study_000_fourth_order, ActuatorModelConfig, FailureConfig, FailureMode,
    HardOverDirection, SecondOrderSection, SurfaceSet,
};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

#[test]
fn a_set_step_with_fourth_order_actuators_and_failures_does_not_allocate() {
    let mut config = f16_split_elevator(study_000_fourth_order());
    // A fractional delay on the rudder (2.5 frames at 1 kHz): the split-frame path.
    config.surfaces[3].model = ActuatorModelConfig::FourthOrder {
        section1: SecondOrderSection {
            omega_n_rad_s: 40.0,
            zeta: 0.7,
        },
        section2: SecondOrderSection {
            omega_n_rad_s: 80.0,
            zeta: 0.7,
        },
        delay_s: 0.0025,
    };
    let failure = |surface: &str, at_s: f64, mode| FailureConfig {
        surface: surface.into(),
        at_s,
        mode,
    };
    config.failures = vec![
        failure(
            "elevator_left",
            0.3,
            FailureMode::Jam {
                angle_deg: Some(2.5),
            },
        ),
        failure(
            "elevator_right",
            0.2,
            FailureMode::SlowDown { epsilon: 0.1 },
        ),
        failure(
            "elevator_right",
            0.6,
            FailureMode::LossOfEffectiveness { factor: 0.5 },
        ),
        failure(
            "aileron",
            0.4,
            FailureMode::HardOver {
                toward: HardOverDirection::Min,
            },
        ),
        failure(
            "rudder",
            0.5,
            FailureMode::Float {
                angle_deg: 0.0,
                lambda_per_s: 5.0,
            },
        ),
    ];
    let dt = 0.001;
    let mut set = SurfaceSet::new(&config, dt).expect("valid");
    let v = |t: f64| [5.0 * (4.0 * t).sin(), 3.0 * (7.0 * t).cos(), 2.0];
    let _ = set.step(0.0, dt, &v(0.0)).expect("warm-up");
    let mut sum = 0.0;
    let n = allocations_in(|| {
        for k in 1..=1000 {
            let t = k as f64 * dt;
            let out = set.step(t, dt, &v(t)).expect("step");
            sum += std::hint::black_box(out).effective()[1];
        }
    });
    println!("1000 steps through every failure onset: {n} allocations (sum {sum:.3})");
    assert_eq!(n, 0);
}
