//! Every node's step path allocates nothing: a counting global allocator proves it.
mod common;
use aeroloop_components::{AdaptiveLaw, CommandForm, LawGain};
use aeroloop_schemas::{FrameTime, Inputs, Outputs, StepCore};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

/// Steps `node` once to warm up, then 1000 more times, and returns the allocations of those 1000.
fn allocations_of(node: &mut dyn StepCore, inputs: &Inputs) -> usize {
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
