//! Per-step cost of the heavier step cores, single-threaded, in simulated time:
//! - one RK4 step of the nonlinear F-16, alone and with its split-elevator surface set of
//!   fourth-order actuators (issue 5: at a 1 kHz plant rate the plant node must stay under 2 % of
//!   the 1 ms frame);
//! - one step of a 3-axis PI + dynamic-inversion loop with OCM over 31 basis functions (issue 3:
//!   target under 5 µs);
//! - one sample of RLS with directional forgetting for 8 parameters, one GPC redesign with
//!   n_y = 20, n_u = 10, one GPC step and one R-S-T redesign (issue 4);
//! - one step of the F-16 plant node of `deploy/f16-ocm-aft-cg.toml` through `StepCore`;
//! - the controller cores of studies 002–004 at the settings of their shipped scenarios: the L1
//!   controller of `deploy/linear-l1.toml`, the anti-windup MRAC of
//!   `deploy/scalar-anti-windup.toml`, the LQR-with-integral state loop with OCM of
//!   `deploy/linear-lqr-ocm.toml`, and the MIAC controller and identifying estimator nodes of
//!   `deploy/linear-miac-gpc.toml`.
//!
//! The scenario rows replay the scenario itself: it is loaded and validated by the scenario loader,
//! flown once in-process (the runtime's own links, lags and holds) while the controller and
//! estimator cores record what they were given each frame, and each batch then replays that whole
//! flight on a fresh copy of the core. A core is deterministic, so the replay *is* the closed-loop
//! flight (checked: the replayed node publishes what the flown one published), and the figure is
//! the mean step cost over the scenario — adaptation, saturation, redesigns and all.
//!
//! A custom harness (no criterion, to keep the dependency set to the design card's): each case runs
//! `BATCHES` batches of `n` iterations after a warm-up; the table gives the median, minimum and
//! maximum time per iteration over the batches. Run: `cargo bench --bench step_cores`.
use aeroloop::run::log_header;
use aeroloop::scenario::{self, ControllerConfig, PlantConfig, Scenario};
use aeroloop::wiring::all_cores;
use aeroloop_components::actuators::{f16_split_elevator, study_000_fourth_order, SurfaceSet};
use aeroloop_components::adaptive::anti_windup::AntiWindupMrac;
use aeroloop_components::adaptive::l1::L1Controller;
use aeroloop_components::adaptive::{
    InnerLoopConfig, InnerLoopController, InnerLoopInputs, StateLoopConfig, StateLoopController,
};
use aeroloop_components::f16::{trim, F16Config, TrimRequest, TrimSolverConfig, F16};
use aeroloop_components::ident::{Forgetting, Rls, RlsConfig};
use aeroloop_components::nodes::PilotInput;
use aeroloop_components::redesign::{
    ArxModel, GpcConfig, GpcController, PoleSpec, Redesign, RstConfig, RstController,
};
use aeroloop_components::{EstimatorNode, F16PlantNode, MiacNode};
use aeroloop_runtime::log::LogWriter;
use aeroloop_runtime::process::inprocess::run_in_process;
use aeroloop_runtime::transport::RunId;
use aeroloop_schemas::{FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore, SurfacePositions};
use nalgebra::SVector;
use std::hint::black_box;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Instant;

const BATCHES: usize = 15;

/// Median, min and max ns per iteration of `f` over `BATCHES` batches of `n` calls.
fn measure(n: usize, mut f: impl FnMut(usize)) -> (f64, f64, f64) {
    for i in 0..n {
        f(i);
    }
    let mut per: Vec<f64> = (0..BATCHES)
        .map(|_| {
            let t = Instant::now();
            for i in 0..n {
                f(i);
            }
            t.elapsed().as_nanos() as f64 / n as f64
        })
        .collect();
    per.sort_by(f64::total_cmp);
    (per[BATCHES / 2], per[0], per[BATCHES - 1])
}

fn row(name: &str, (med, lo, hi): (f64, f64, f64), note: &str) {
    println!(
        "{name:<52} {:>10.3} {:>10.3} {:>10.3}  {note}",
        med / 1000.0,
        lo / 1000.0,
        hi / 1000.0
    );
}

fn main() {
    println!(
        "{:<52} {:>10} {:>10} {:>10}",
        "step", "median µs", "min µs", "max µs"
    );

    let model = F16::new(&F16Config { xcg: 0.35 }).expect("F-16 model");
    let t = trim(
        &model,
        &TrimRequest::wings_level(502.0, 0.0),
        &TrimSolverConfig::default(),
    )
    .expect("trim");
    let mut x = t.state;
    let mut u = t.control;
    let f16 = measure(20_000, |i| {
        // A small elevator doublet keeps the state moving, so nothing is optimised away.
        u[1] = t.control[1] + if (i / 500) % 2 == 0 { 0.1 } else { -0.1 };
        x = model.rk4_step(1e-3, black_box(&x), &u);
    });
    black_box(x);
    let share = f16.0 / 1e6 * 100.0;
    row(
        "F-16 RK4 step (13 states, 4 derivative calls)",
        f16,
        &format!("{share:.3} % of a 1 ms frame"),
    );

    let cfg = RlsConfig {
        forgetting: Forgetting::Directional {
            mu: 0.99,
            threshold: 0.001,
        },
        ..RlsConfig::default()
    };
    let mut rls = Rls::<8>::new(&cfg).expect("RLS");
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut noise = move || {
        // xorshift64*: a cheap deterministic excitation.
        seed ^= seed >> 12;
        seed ^= seed << 25;
        seed ^= seed >> 27;
        (seed.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let theta = SVector::<f64, 8>::from_fn(|i, _| 0.1 * (i as f64 + 1.0));
    let regressors: Vec<SVector<f64, 8>> = (0..1024)
        .map(|_| SVector::from_fn(|_, _| noise()))
        .collect();
    let rls_cost = measure(50_000, |i| {
        let phi = &regressors[i % regressors.len()];
        let y = theta.dot(phi);
        black_box(rls.step(black_box(phi), y));
    });
    row(
        "RLS, directional forgetting, 8 parameters",
        rls_cost,
        "per sample",
    );

    let mut set =
        SurfaceSet::new(&f16_split_elevator(study_000_fourth_order()), 1e-3).expect("surface set");
    let (mut x, mut u) = (t.state, t.control);
    let virtual_trim = [t.control[1], t.control[2], t.control[3]];
    let with_actuators = measure(20_000, |i| {
        let mut v = virtual_trim;
        v[0] += if (i / 500) % 2 == 0 { 0.1 } else { -0.1 };
        let out = set.step(i as f64 * 1e-3, 1e-3, &v).expect("actuators");
        let eff = out.effective();
        u[1..4].copy_from_slice(&eff[..3]);
        x = model.rk4_step(1e-3, black_box(&x), &u);
    });
    black_box(x);
    let share = with_actuators.0 / 1e6 * 100.0;
    row(
        "F-16 RK4 step + 4 fourth-order surfaces (split elevator)",
        with_actuators,
        &format!("{share:.3} % of a 1 ms frame"),
    );

    let cfg: InnerLoopConfig = toml::from_str(INNER_LOOP).expect("inner-loop config");
    let mut ctl = InnerLoopController::new(&cfg).expect("inner loop");
    let n_basis = ctl.basis_len();
    // Deviations from trim (Δφ, Δα, Δβ, ΔV, Δh, Δθ), small as in an inner loop about a trim.
    let z = [0.01, 0.02, -0.01, 0.5, 1.0, 0.03];
    // Close the loop around the rate dynamics the design assumes (ẋ = A11 x + A12 z + B1 u plus a
    // matched uncertainty), so the law adapts to something and stays inside its bounds.
    let a11 = [[-2.0, 0.1, 0.3], [0.05, -1.2, 0.0], [-0.2, 0.0, -0.6]];
    let b1 = [[8.0, 0.5, 0.3], [-0.4, -6.0, 0.0], [0.2, 0.1, -3.0]];
    let mut x = [0.0f64; 3];
    let mut frame = 0u64;
    let inner = measure(20_000, |_| {
        frame += 1;
        let tk = frame as f64 * 0.01;
        let delta = [0.2 * (0.5 * tk).sin(), 0.1 * (0.3 * tk).cos(), 0.05];
        let inputs = InnerLoopInputs {
            delta: &delta,
            x: &x,
            z: &z,
            dynamic_pressure: 300.0,
            alpha: 0.05,
            beta: 0.0,
        };
        black_box(ctl.step(tk, &inputs).expect("step"));
        let u = ctl.command();
        let mut xdot = [0.0; 3];
        for r in 0..3 {
            xdot[r] = (0..3)
                .map(|c| a11[r][c] * x[c] + b1[r][c] * (u[c] + 0.2 * x[c]))
                .sum::<f64>();
        }
        for r in 0..3 {
            x[r] += 0.01 * xdot[r];
        }
    });
    // The figure is only meaningful while the law adapts (a tripped law skips its update).
    let probe = InnerLoopInputs {
        delta: &[0.0, 0.0, 0.0],
        x: &x,
        z: &z,
        dynamic_pressure: 300.0,
        alpha: 0.05,
        beta: 0.0,
    };
    let status = ctl
        .step((frame + 1) as f64 * 0.01, &probe)
        .expect("step")
        .adaptation;
    assert!(
        status.is_some_and(|s| s.active && !s.tripped && s.weight_norm > 0.0),
        "adaptation must be on: {status:?}"
    );
    row(
        &format!("3-axis PI+DI with OCM, {n_basis} basis functions"),
        inner,
        "per controller step (target < 5 µs)",
    );

    let arx =
        |a1: f64| ArxModel::from_coefficients(&[a1, 0.7, -0.05], &[1.0, 0.5], 1).expect("model");
    let models: Vec<ArxModel> = (0..64).map(|k| arx(-1.5 + 1e-3 * k as f64)).collect();
    let mut gpc = GpcController::new(
        &GpcConfig {
            ny: 20,
            nu: 10,
            ..GpcConfig::default()
        },
        &models[0],
    )
    .expect("GPC");
    let redesign = measure(5_000, |i| {
        gpc.redesign(black_box(&models[i % models.len()]))
            .expect("redesign");
    });
    row("GPC redesign, n_y = 20, n_u = 10", redesign, "per redesign");
    let gpc_step = measure(50_000, |i| {
        let _ = black_box(gpc.step(1.0, black_box(0.001 * (i % 1000) as f64)));
    });
    row(
        "GPC step (receding horizon, first move)",
        gpc_step,
        "per sample",
    );

    let rst_cfg = RstConfig {
        sample_period_s: 0.02,
        closed_loop_poles: vec![PoleSpec::Continuous {
            omega_rad_s: 5.0,
            zeta: 0.7,
        }],
        tracking_poles: vec![],
        integrator: true,
    };
    let mut rst = RstController::new(&rst_cfg, &models[0]).expect("R-S-T");
    let rst_redesign = measure(5_000, |i| {
        rst.redesign(black_box(&models[i % models.len()]))
            .expect("redesign");
    });
    row(
        "R-S-T redesign (pole placement, Sylvester 7×7)",
        rst_redesign,
        "per redesign",
    );

    f16_node_row();

    l1_row();
    anti_windup_row();
    state_loop_row();
    miac_rows();
}

/// The 3-axis inner loop of study 000 (reference model ω = 2.0, 1.5, 1.0 rad/s, ζ = 1/√2; PI +
/// dynamic inversion; OCM over state, rate products, other states, commands, bias and the sigma-pi
/// state terms), as a scenario would give it.
const INNER_LOOP: &str = r#"
period_s = 0.01

[reference]
axes = [
  { omega_rad_s = 2.0, zeta = 0.7071067811865476, gain = 1.0 },
  { omega_rad_s = 1.5, zeta = 0.7071067811865476, gain = 1.0 },
  { omega_rad_s = 1.0, zeta = 0.7071067811865476, gain = 1.0 },
]

[baseline]
k_p = [2.8284271247461903, 2.1213203435596424, 1.4142135623730951]
k_i = [4.0, 2.25, 1.0]
a11 = [[-2.0, 0.1, 0.3], [0.05, -1.2, 0.0], [-0.2, 0.0, -0.6]]
a12 = [[0.0, 0.0, -4.0, 0.01, 0.0, 0.0], [0.0, -3.0, 0.0, 0.02, 0.0, 0.0], [0.0, 0.0, 2.0, 0.0, 0.0, 0.0]]
b1 = [[8.0, 0.5, 0.3], [-0.4, -6.0, 0.0], [0.2, 0.1, -3.0]]

[augmentation.law]
law = { kind = "ocm", nu = 1.0 }
gamma = 10.0  # Γ·dt well below 1: forward-Euler adaptation at 100 Hz (Γ = 1000 diverges here)
q = [[2.0, 0, 0, 0, 0, 0], [0, 2.0, 0, 0, 0, 0], [0, 0, 2.0, 0, 0, 0], [0, 0, 0, 2.0, 0, 0], [0, 0, 0, 0, 2.0, 0], [0, 0, 0, 0, 0, 2.0]]
bound = { kind = "projection", theta_max = 10.0, epsilon = 0.1 }
divergence = { max_weight_norm = 1000.0, max_u_ad = 1000.0 }
enable_at_s = 0.0

[augmentation.basis]
terms = ["state", "rate_products", "other_states", "commands", "bias", "sigma_pi_state"]
dynamic_pressure_ref = 10000.0
"#;

/// What one core was given each frame it ran, and what it published on the last.
#[derive(Default)]
struct Tape {
    frames: Vec<(FrameTime, Inputs)>,
    last: Outputs,
}

/// A core that records its inputs (a bench-only wrapper; the runtime sees the inner core's role).
struct Recorder {
    core: Box<dyn StepCore>,
    tape: Arc<Mutex<Tape>>,
}

impl StepCore for Recorder {
    fn role(&self) -> NodeRole {
        self.core.role()
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        self.core.step(time, inputs, outputs);
        if let Ok(mut tape) = self.tape.lock() {
            tape.frames.push((*time, *inputs));
            tape.last = *outputs;
        }
    }
}

/// A shipped scenario flown once in-process, with its estimator's and controller's tapes.
struct Flight {
    scenario: Scenario,
    estimator: Tape,
    controller: Tape,
}

impl Flight {
    /// The frame period of `role`, ns.
    fn period_ns(&self, role: NodeRole) -> f64 {
        self.scenario.period_s(role) * 1e9
    }
}

/// Loads (and validates) `deploy/<file>` and flies it in-process, recording the estimator and the
/// controller. The log goes to a scratch file that is removed afterwards.
fn fly(file: &str) -> Flight {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("deploy")
        .join(file);
    let loaded = scenario::load(&path).expect("deploy scenario");
    let run = RunId::new("bench-step-cores").expect("run id");
    let log =
        std::env::temp_dir().join(format!("aeroloop-bench-{}-{file}.log", std::process::id()));
    let _ = std::fs::remove_file(&log);
    let mut writer = LogWriter::create(&log, &log_header(&loaded, &run, "bench")).expect("log");
    let estimator = Arc::new(Mutex::new(Tape::default()));
    let controller = Arc::new(Mutex::new(Tape::default()));
    let cores = all_cores(&loaded.value)
        .expect("cores")
        .into_iter()
        .map(|core| -> Box<dyn StepCore> {
            let tape = match core.role() {
                NodeRole::Estimator => &estimator,
                NodeRole::Controller => &controller,
                _ => return core,
            };
            Box::new(Recorder {
                core,
                tape: Arc::clone(tape),
            })
        })
        .collect();
    let topology = loaded.value.topology().expect("topology");
    run_in_process(&topology, cores, &[], &mut writer, |_| {}).expect("in-process run");
    writer.finish().expect("log");
    let _ = std::fs::remove_file(&log);
    let take = |t: &Arc<Mutex<Tape>>| std::mem::take(&mut *t.lock().expect("tape"));
    Flight {
        estimator: take(&estimator),
        controller: take(&controller),
        scenario: loaded.value,
    }
}

/// The core-level inputs of a state-feedback controller node, frame by frame: `t`, the measured
/// states (the estimate's entries at `indices`, as the node picks them) and the pilot's reference
/// per axis (`n_ref` axes, summed as the node sums them). Frames without an estimate, on which the
/// node does not step its core, are left out.
struct CoreTape {
    t: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
    n_x: usize,
    n_ref: usize,
}

impl CoreTape {
    fn new(tape: &Tape, indices: &[usize], pilot: &[PilotInput], n_ref: usize) -> Self {
        let mut c = CoreTape {
            t: Vec::new(),
            x: Vec::new(),
            r: Vec::new(),
            n_x: indices.len(),
            n_ref,
        };
        for (time, inputs) in &tape.frames {
            let Some(est) = inputs.estimate.as_ref() else {
                continue;
            };
            c.t.push(time.t);
            c.x.extend(indices.iter().map(|&i| est.values()[i]));
            let mut r = vec![0.0; n_ref];
            for p in pilot {
                r[p.axis] += p.at(time.t);
            }
            c.r.extend(r);
        }
        c
    }

    fn len(&self) -> usize {
        self.t.len()
    }

    /// Frame `k`: `(t, x, r)`.
    fn at(&self, k: usize) -> (f64, &[f64], &[f64]) {
        (
            self.t[k],
            &self.x[k * self.n_x..(k + 1) * self.n_x],
            &self.r[k * self.n_ref..(k + 1) * self.n_ref],
        )
    }
}

/// Times `step` over `frames` recorded frames per batch, each batch (and the warm-up) starting
/// from a fresh copy of `core`: every batch replays the recorded flight from its start. The copies
/// are made before the clock starts and swapped in, so no batch pays for a clone or a drop.
/// Returns the cost and the copy that ran the last batch.
fn replay<C: Clone>(
    core: &C,
    frames: usize,
    mut step: impl FnMut(&mut C, usize),
) -> ((f64, f64, f64), C) {
    let mut fresh: Vec<C> = (0..=BATCHES).map(|_| core.clone()).collect();
    let mut current = core.clone();
    let mut pass = 0;
    let cost = measure(frames, |i| {
        if i == 0 {
            std::mem::swap(&mut current, &mut fresh[pass]);
            pass += 1;
        }
        step(&mut current, i);
    });
    (cost, current)
}

fn share(cost: (f64, f64, f64), period_ns: f64) -> String {
    format!(
        "{:.3} % of a {} ms frame",
        cost.0 / period_ns * 100.0,
        period_ns / 1e6
    )
}

/// Study 002's L1 controller as `deploy/linear-l1.toml` flies it: 6 extended states, 3 inputs,
/// `D(s) = 1/s` with k = 20, Γ = 10⁵, 4 predictor/law sub-steps per 1 ms frame, through the
/// elevator/rudder effectiveness loss at 5 s.
/// The F-16 plant node of `deploy/f16-ocm-aft-cg.toml` through `StepCore`: RK4, the effect map,
/// the sensors — what the plant process does each 1 ms frame. The flight restarts from the trim
/// every 5 s of simulated time (before the scenario's CG shift at 13 s, after which the airframe
/// departs without its controller), so every step is a step of a flight near trim.
fn f16_node_row() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy/f16-ocm-aft-cg.toml");
    let loaded = scenario::load(&path).expect("scenario");
    let PlantConfig::F16(config) = &loaded.value.plant else {
        panic!("f16-ocm-aft-cg flies the F-16");
    };
    let mut trimmed = F16PlantNode::new(config).expect("F-16 plant");
    if let Some(sensors) = &loaded.value.sensors {
        trimmed = trimmed.with_sensors(sensors).expect("sensors");
    }
    let mut node = trimmed.clone();
    let mut surfaces = SurfacePositions::blank(NodeRole::Actuator);
    let mut out = Outputs::default();
    let mut published = 0u64;
    let cost = measure(20_000, |i| {
        let k = (i % 5000) as u64;
        if k == 0 {
            node = trimmed.clone();
        }
        // A 0.5° elevator doublet about trim (the scenario's surfaces: elevator, aileron, rudder,
        // as deviations from trim).
        let d = if (k / 500).is_multiple_of(2) {
            0.5
        } else {
            -0.5
        };
        surfaces
            .set(&[d, 0.0, 0.0], &[0.0; 3])
            .expect("elevator, aileron, rudder");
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
        node.step(&time, black_box(&inputs), &mut out);
        published += u64::from(out.sensors.is_some());
    });
    assert_eq!(
        published,
        20_000 * (BATCHES as u64 + 1),
        "the plant node published every step"
    );
    row(
        "F-16 plant node step (f16-ocm-aft-cg, via StepCore)",
        cost,
        &format!("{:.3} % of a 1 ms frame", cost.0 / 1e6 * 100.0),
    );
}

fn l1_row() {
    let flight = fly("linear-l1.toml");
    let ControllerConfig::L1(cfg) = &flight.scenario.controller else {
        panic!("deploy/linear-l1.toml has no L1 controller");
    };
    let period = flight.scenario.period_s(NodeRole::Controller);
    let ctl = L1Controller::new(&cfg.l1, period).expect("L1 controller");
    let n_ref = cfg.l1.b2.first().map_or(0, Vec::len);
    let tape = CoreTape::new(
        &flight.controller,
        &cfg.state_indices,
        &cfg.reference,
        n_ref,
    );
    let (mut active, mut tripped, mut moved, mut norm) = (0, false, 0, 0.0);
    let (cost, _) = replay(&ctl, tape.len(), |ctl, k| {
        if k == 0 {
            (active, tripped, moved) = (0, false, 0);
        }
        let (t, x, z) = tape.at(k);
        let out = black_box(ctl.step(t, x, z).expect("lengths"));
        active += usize::from(out.status.active);
        tripped |= out.status.tripped;
        moved += usize::from(ctl.u_ad().iter().any(|u| *u != 0.0));
        norm = out.status.weight_norm;
    });
    // Adapting throughout (no trip), with estimates away from their start and u_ad flying.
    assert!(
        active == tape.len() && !tripped && moved > tape.len() / 2 && norm > 0.0,
        "L1 must adapt: active {active}/{}, tripped {tripped}, u_ad ≠ 0 on {moved}, ‖θ̂‖ {norm}",
        tape.len()
    );
    row(
        &format!(
            "L1, linear-l1 ({} sub-steps, Γ = {:.0e})",
            cfg.l1.substeps, cfg.l1.gamma
        ),
        cost,
        &format!(
            "{}; {} frames",
            share(cost, flight.period_ns(NodeRole::Controller)),
            tape.len()
        ),
    );
}

/// Study 003's anti-windup MRAC as `deploy/scalar-anti-windup.toml` flies it: the doublets drive
/// the command into the ±5 magnitude and 10 /s rate limits while the gains and λ̂ adapt.
fn anti_windup_row() {
    let flight = fly("scalar-anti-windup.toml");
    let ControllerConfig::AntiWindup(cfg) = &flight.scenario.controller else {
        panic!("deploy/scalar-anti-windup.toml has no anti-windup controller");
    };
    let period = flight.scenario.period_s(NodeRole::Controller);
    let law = AntiWindupMrac::new(&cfg.law, period).expect("anti-windup MRAC");
    let tape = CoreTape::new(
        &flight.controller,
        &cfg.state_indices,
        &cfg.pilot,
        law.references(),
    );
    let (mut active, mut saturated, mut tripped) = (0, 0, false);
    let (cost, law) = replay(&law, tape.len(), |law, k| {
        if k == 0 {
            (active, saturated, tripped) = (0, 0, false);
        }
        let (t, x, r) = tape.at(k);
        let status = black_box(law.step(t, x, r).expect("lengths"));
        active += usize::from(status.active);
        saturated += usize::from(status.saturated);
        tripped |= status.tripped;
    });
    let gains = law.gains().iter().map(|g| g * g).sum::<f64>().sqrt();
    assert!(
        active == tape.len() && !tripped && saturated > tape.len() / 100 && gains > 0.1,
        "anti-windup must adapt and saturate: active {active}/{}, saturated {saturated}, \
         tripped {tripped}, ‖K‖ {gains}",
        tape.len()
    );
    row(
        "anti-windup MRAC, scalar-anti-windup",
        cost,
        &format!(
            "{}; saturated on {:.1} % of {} frames",
            share(cost, flight.period_ns(NodeRole::Controller)),
            saturated as f64 / tape.len() as f64 * 100.0,
            tape.len()
        ),
    );
}

/// The full-state loop of `deploy/linear-lqr-ocm.toml`: LQR with integral action on the F-16 short
/// period, its closed loop as the reference model, OCM over [state, bias] (Γ = 100, ν = 1) at the
/// 100 Hz controller rate, through the pitch break at 10 s.
fn state_loop_row() {
    let flight = fly("linear-lqr-ocm.toml");
    let ControllerConfig::StateLoop(cfg) = &flight.scenario.controller else {
        panic!("deploy/linear-lqr-ocm.toml has no state-loop controller");
    };
    let period = flight.scenario.period_s(NodeRole::Controller);
    let ctl = StateLoopController::new(
        &StateLoopConfig {
            baseline: cfg.baseline.clone(),
            augmentation: cfg.augmentation.clone(),
        },
        period,
    )
    .expect("state loop");
    let tape = CoreTape::new(
        &flight.controller,
        &cfg.state_indices,
        &cfg.pilot,
        ctl.references(),
    );
    let (mut active, mut tripped, mut norm) = (0, false, 0.0);
    let (cost, _) = replay(&ctl, tape.len(), |ctl, k| {
        if k == 0 {
            (active, tripped) = (0, false);
        }
        let (t, x, r) = tape.at(k);
        let out = black_box(ctl.step(t, x, r).expect("lengths"));
        if let Some(s) = out.adaptation {
            active += usize::from(s.active);
            tripped |= s.tripped;
            norm = s.weight_norm;
        }
    });
    assert!(
        active == tape.len() && !tripped && norm > 0.0,
        "OCM must adapt: active {active}/{}, tripped {tripped}, ‖Θ‖ {norm}",
        tape.len()
    );
    row(
        "LQR-I state loop + OCM, linear-lqr-ocm",
        cost,
        &format!(
            "{}; {} frames",
            share(cost, flight.period_ns(NodeRole::Controller)),
            tape.len()
        ),
    );
}

/// Study 004's MIAC of `deploy/linear-miac-gpc.toml` at 50 Hz: the controller node (GPC,
/// n_y = 20, n_u = 10, redesigned from θ̂ every 25 frames or on a 5 % move) and the estimator node
/// identifying the 4-parameter ARX airframe by RLS, each driven through `StepCore::step` with the
/// samples it was given in flight.
fn miac_rows() {
    let flight = fly("linear-miac-gpc.toml");
    let ControllerConfig::Miac(cfg) = &flight.scenario.controller else {
        panic!("deploy/linear-miac-gpc.toml has no MIAC controller");
    };
    let node = MiacNode::new(cfg, flight.scenario.period_s(NodeRole::Controller)).expect("MIAC");
    let frames = &flight.controller.frames;
    let mut out = Outputs::default();
    let (cost, node) = replay(&node, frames.len(), |node, k| {
        out.clear();
        let (time, inputs) = &frames[k];
        node.step(time, inputs, &mut out);
        black_box(&out);
    });
    // The replay is the flight: the same last command, after many redesigns.
    assert!(
        out.command.is_some() && out.command == flight.controller.last.command,
        "the replayed MIAC node must publish what the flown one did"
    );
    assert!(
        node.redesigns() > 10,
        "MIAC must redesign: {}",
        node.redesigns()
    );
    row(
        "MIAC controller node (GPC 20/10), linear-miac-gpc",
        cost,
        &format!(
            "{}; {} redesigns in {} frames",
            share(cost, flight.period_ns(NodeRole::Controller)),
            node.redesigns(),
            frames.len()
        ),
    );

    let est = EstimatorNode::new(&flight.scenario.estimator).expect("estimator");
    let frames = &flight.estimator.frames;
    let mut out = Outputs::default();
    let (cost, _) = replay(&est, frames.len(), |est, k| {
        out.clear();
        let (time, inputs) = &frames[k];
        est.step(time, inputs, &mut out);
        black_box(&out);
    });
    let theta = out.estimate.map(|e| e.parameters().to_vec());
    assert!(
        out.estimate.is_some() && out.estimate == flight.estimator.last.estimate,
        "the replayed estimator must publish what the flown one did"
    );
    // Identifying: the published θ̂ has left its zero start, a1 near the airframe's −1.95.
    assert!(
        theta
            .as_ref()
            .is_some_and(|t| t.len() == 4 && (t[0] + 1.95).abs() < 0.1),
        "θ̂ = {theta:?}"
    );
    row(
        "estimator node (RLS ARX 2/2), linear-miac-gpc",
        cost,
        &format!(
            "{}; {} frames",
            share(cost, flight.period_ns(NodeRole::Estimator)),
            frames.len()
        ),
    );
}
