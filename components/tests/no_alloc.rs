//! Every node's step path allocates nothing: a counting global allocator proves it.
mod common;
use aeroloop_components::{AdaptiveLaw, CommandForm, LawGain};
use aeroloop_schemas::{FrameTime, Inputs, Outputs, StepCore};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

/// Steps `node` once to warm up, then 1000 more times — saving its state after each step and
/// taking it up again, as a shell restarted on failure and its successor do — and returns the
/// allocations of those 1000.
fn allocations_of(node: &mut dyn StepCore, inputs: &Inputs) -> usize {
    let mut state = [0.0; aeroloop_schemas::MAX_CORE_STATE];
    let mut out = Outputs::default();
    let time = |k: u64| FrameTime {
        frame: k,
        t: k as f64 * common::DT,
        dt: common::DT,
    };
    out.clear();
    node.step(&time(0), inputs, &mut out);
    allocations_in(|| {
        for k in 1..=1000 {
            out.clear();
            node.step(&time(k), inputs, &mut out);
            if let Some(n) = node.save_state(&mut state) {
                // Taken, or refused (the non-finite path's weights are NaN): neither allocates.
                std::hint::black_box(node.warm_start(&state[..n]));
            }
            std::hint::black_box(&out);
        }
    })
}

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

#[test]
fn no_node_allocates_in_its_step() {
    // Inputs every node consumes: take them from a loop that has run a few frames.
    let ctl = common::controller(CommandForm::SlowActuator, AdaptiveLaw::Ocm, LawGain::B);
    let mut lp = common::Loop::new(&ctl, 1);
    for _ in 0..10 {
        let _ = lp.tick();
    }
    let inputs = lp.held;
    assert!(inputs.sensors.is_some() && inputs.estimate.is_some());
    assert!(inputs.command.is_some() && inputs.surfaces.is_some());

    let mut nodes: Vec<(&str, Box<dyn StepCore>)> = Vec::new();
    for (command, law) in [
        (CommandForm::SlowActuator, AdaptiveLaw::Ocm),
        (CommandForm::Unmodified, AdaptiveLaw::Mrac),
    ] {
        let c = common::controller(command, law, LawGain::B1);
        nodes.push(("controller", Box::new(common::Loop::new(&c, 1).controller)));
    }
    let fresh = common::Loop::new(&ctl, 1);
    nodes.push(("plant", Box::new(fresh.plant)));
    nodes.push(("estimator", Box::new(fresh.estimator)));
    nodes.push(("actuator", Box::new(fresh.actuator)));

    // A non-finite command takes the event path; it must not allocate either.
    let mut nan_inputs = inputs;
    if let Some(e) = nan_inputs.estimate.as_mut() {
        e.x[0] = f64::NAN;
    }
    let mut nan_ctl = common::Loop::new(&ctl, 1).controller;

    for (name, node) in &mut nodes {
        assert_eq!(
            allocations_of(node.as_mut(), &inputs),
            0,
            "{name} allocated"
        );
    }
    assert_eq!(
        allocations_of(&mut nan_ctl, &nan_inputs),
        0,
        "non-finite path allocated"
    );
}

#[test]
fn faults_injected_into_sensors_and_surfaces_allocate_nothing() {
    use aeroloop_components::actuators::SurfaceSetConfig;
    use aeroloop_components::sensors::SensorSetConfig;
    use aeroloop_components::{PlantNode, SurfaceSetNode};
    use aeroloop_schemas::{event_code, part_fault, PartFault};
    let sensors: SensorSetConfig =
        toml::from_str(r#"sensors = [{ name = "x_gyro", source = "x", noise_std = 0.01 }]"#)
            .expect("parses");
    let mut plant = PlantNode::new(&common::plant())
        .expect("valid plant")
        .with_sensors(&sensors)
        .expect("valid sensors");
    let surfaces: SurfaceSetConfig = toml::from_str(
        r#"
virtual_controls = ["u"]
effective_controls = ["u"]
allocation = [[1.0], [1.0]]
effect = [[1.0, 1.0]]
surfaces = [
  { name = "left", model = { kind = "first_order", lambda_per_s = 20.0 }, min_deg = -25.0, max_deg = 25.0, rate_limit_deg_s = 60.0 },
  { name = "right", model = { kind = "first_order", lambda_per_s = 20.0 }, min_deg = -25.0, max_deg = 25.0, rate_limit_deg_s = 60.0 },
]
"#,
    )
    .expect("parses");
    let mut actuator = SurfaceSetNode::new(&surfaces, common::DT).expect("valid surfaces");
    let fault = |kind, index, value| PartFault {
        kind,
        index,
        _pad: 0,
        value,
    };
    // Each fault begins, changes and ends while the nodes step: every path, events included.
    let schedule = [
        vec![],
        vec![
            fault(part_fault::STUCK, 0, 0.0),
            fault(part_fault::JAM, 0, 0.0),
        ],
        vec![
            fault(part_fault::BIAS, 0, 0.2),
            fault(part_fault::LOSS, 1, 0.5),
            fault(part_fault::HARD_OVER, 0, -1.0),
        ],
        vec![fault(part_fault::NOISE, 0, 5.0)],
        vec![],
    ];
    let inputs = Inputs::default();
    let mut out = Outputs::default();
    let mut said = 0;
    let n = allocations_in(|| {
        for (k, faults) in (0..1000u64).map(|k| (k, &schedule[(k / 200) as usize])) {
            let time = FrameTime {
                frame: k,
                t: k as f64 * common::DT,
                dt: common::DT,
            };
            for node in [&mut plant as &mut dyn StepCore, &mut actuator] {
                node.set_part_faults(faults);
                out.clear();
                node.step(&time, &inputs, &mut out);
                said += out
                    .events
                    .as_slice()
                    .iter()
                    .filter(|e| e.code == event_code::PART_FAULT)
                    .count();
            }
            std::hint::black_box(&out);
        }
    });
    assert_eq!(n, 0, "allocated");
    // Begun and ended: stuck, jam; stuck→bias, jam→hard_over (each an end and a beginning), loss;
    // bias→noise, hard_over and loss ended; noise ended.
    assert_eq!(said, 2 + 5 + 4 + 1, "part_fault events");
}
