//! The per-frame path of the runtime allocates nothing once warm: the node runner's release check,
//! latching, stepping and stamping, the logger's frame assembly and record encoding, and a link
//! model's step.
use aeroloop_runtime::log::FrameLog;
use aeroloop_runtime::node::{Inbox, NodeRunner};
use aeroloop_runtime::time::network::{
    BusSpec, ChangeSpec, CutSpec, DelaySpec, LinkContext, LinkModel, LinkSpec, LinkStatus,
    LossSpec, SlotSpec,
};
use aeroloop_runtime::time::{standard_links, Releases, Topology};
use aeroloop_schemas::record::RecordEncoder;
use aeroloop_schemas::{
    flags, ActuatorCommand, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore,
    SurfacePositions,
};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts allocations made by the current thread (the test harness's other threads don't count).
struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; counting touches only a thread-local Cell.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.with(|c| c.set(c.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(Cell::get)
}

/// An actuator-shaped core: echoes the command as the surface position.
struct Echo;
impl StepCore for Echo {
    fn role(&self) -> NodeRole {
        NodeRole::Actuator
    }
    fn step(&mut self, _t: &FrameTime, inputs: &Inputs, out: &mut Outputs) {
        let mut s = SurfacePositions::blank(NodeRole::Actuator);
        let u = inputs.command.map_or(0.0, |c| c.u_c[0]);
        let _ = s.set(&[u], &[0.0]);
        out.surfaces = Some(s);
    }
}

#[test]
fn node_runner_and_frame_log_do_not_allocate_per_frame() {
    let topo = Topology::new(1000.0, [1; 6], standard_links(), 10.0).expect("topology");
    let mut runner = NodeRunner::new(Box::new(Echo));
    let mut inbox = Inbox::default();
    let mut log = FrameLog::new();
    let mut enc = RecordEncoder::with_capacity(64 * 1024);
    let mut frame = |k: u64, inbox: &mut Inbox, log: &mut FrameLog, enc: &mut RecordEncoder| {
        let tick = topo.tick(k);
        let mut c = ActuatorCommand::blank(NodeRole::Controller);
        c.header.frame = k;
        c.header.flags = flags::VALID;
        let _ = c.set(&[k as f64 * 1e-3]);
        inbox.put(c);
        assert!(runner.ready(&topo, &tick, inbox));
        let p = *runner.step(&topo, &tick, inbox).expect("scheduled");
        log.push_own(tick, 1);
        log.push(c, 2);
        if let Some(s) = p.outputs.surfaces {
            log.push(s, 3);
        }
        log.push_own(p.heartbeat, 4);
        log.encode(enc);
        enc.clear();
        p.outputs.surfaces.map(|s| s.u[0])
    };
    for k in 0..10 {
        frame(k, &mut inbox, &mut log, &mut enc);
    }
    let before = allocations();
    let mut last = None;
    for k in 10..5000 {
        last = frame(k, &mut inbox, &mut log, &mut enc);
    }
    assert_eq!(allocations() - before, 0, "allocations in 4990 warm frames");
    assert_eq!(last, Some(4.999), "the frames did real work");
    // The counter itself works.
    let before = allocations();
    drop(std::hint::black_box(vec![1u8; 10]));
    assert!(allocations() > before);
}

#[test]
fn a_link_model_step_does_not_allocate() {
    // Every feature at once: an empirical and then a truncated-normal unknown delay, correlated,
    // Gilbert–Elliott loss, duplicates, a bus with bandwidth, a cut and a change.
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(dir.path().join("d.txt"), "0.001\n0.004\n0.009\n").expect("write");
    let mut spec = LinkSpec::ideal(aeroloop_schemas::Topic::ActuatorCommand, NodeRole::Actuator);
    spec.known_delay_s = 0.002;
    spec.unknown_delay = Some(DelaySpec::Empirical {
        file: "d.txt".into(),
        column: None,
    });
    spec.correlation = 0.4;
    spec.max_delay_s = Some(0.05);
    spec.loss = LossSpec::GilbertElliott {
        p_good_to_bad: 0.05,
        p_bad_to_good: 0.3,
        loss_good: 0.01,
        loss_bad: 0.7,
    };
    spec.duplicate = 0.2;
    spec.bandwidth_bytes_per_s = Some(1e6);
    spec.bus = Some(BusSpec {
        period_s: 0.005,
        slots: vec![SlotSpec {
            from_s: 0.001,
            until_s: 0.003,
        }],
    });
    spec.cut = vec![CutSpec {
        from_s: 2.0,
        until_s: 2.5,
    }];
    spec.change = vec![ChangeSpec {
        at_s: 4.0,
        unknown_delay: Some(DelaySpec::Normal {
            mean_s: 0.005,
            std_s: 0.01,
        }),
        ..ChangeSpec::default()
    }];
    let ctx = LinkContext {
        base_dt_ns: 1_000_000,
        duration_s: 10.0,
        base_dir: dir.path(),
    };
    let plan = spec.plan(&ctx).expect("a valid link");
    let mut link = LinkModel::builder(&plan)
        .seed(3)
        .create()
        .expect("buildable");
    let before = allocations();
    let mut delivered = 0u64;
    for k in 0..10_000 {
        let r = link.step(k, Some(k));
        delivered += u64::from(r.status == LinkStatus::New);
    }
    assert_eq!(
        allocations() - before,
        0,
        "allocations in 10,000 link steps"
    );
    assert!(delivered > 1000, "the link did real work");
    assert_eq!(link.overflows(), 0);

    // The same link in a run: the releases of each tick and the actuator's runner reading them
    // (its history sized for the link at start).
    let topo = Topology::new(1000.0, [1; 6], standard_links(), 10.0)
        .and_then(|t| t.with_network(vec![plan], 3))
        .expect("topology");
    let mut releases = Releases::new(&topo).expect("models");
    let mut runner = NodeRunner::new(Box::new(Echo));
    let mut inbox = Inbox::for_node(&topo, NodeRole::Actuator);
    let mut frame = |k: u64| {
        let tick = releases.tick(&topo, k);
        let mut c = ActuatorCommand::blank(NodeRole::Controller);
        c.header.frame = k;
        c.header.flags = flags::VALID;
        let _ = c.set(&[k as f64]);
        inbox.put(c);
        assert!(runner.ready(&topo, &tick, &inbox), "frame {k}");
        runner
            .step(&topo, &tick, &inbox)
            .map(|p| p.heartbeat.held_inputs)
    };
    for k in 0..10 {
        frame(k);
    }
    let before = allocations();
    let mut held = None;
    for k in 10..10_000 {
        held = frame(k);
    }
    assert_eq!(
        allocations() - before,
        0,
        "allocations in 9,990 ticks of releases and steps"
    );
    assert!(
        held.is_some_and(|h| h > 100),
        "the network held inputs: {held:?}"
    );
}
