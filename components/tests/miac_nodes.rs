//! The estimator node's identification channels and the MIAC controller node, driven in process
//! through the `StepCore` interface as the runtime would (lag-1 surface/command inputs).
//!
//! Known answers: the true ARX coefficients of the zero-order-hold model are computed here from
//! the continuous model by a series matrix exponential (independent of the crate's `zoh` and of
//! the RK4 plant that generates the data); the MIAC checks use closed forms of pole placement
//! (`y = q⁻ᵈB/B(1) · y*` for an exact model, unit static gain with the integrator).
use aeroloop_components::ident::{ident_events, ident_flags};
use aeroloop_components::linear::{LinearPlant, LinearPlantConfig};
use aeroloop_components::{EstimatorNode, MiacNode, MiacNodeConfig, PassThroughEstimatorConfig};
use aeroloop_schemas::{
    estimate_flags, event_code, Estimate, FrameTime, Inputs, NodeRole, Outputs, Sample, Sensors,
    StepCore, SurfacePositions, Topic,
};

const T: f64 = 0.02;
const A: [[f64; 2]; 2] = [[-1.0, 1.0], [-5.0, -1.5]];
const B: [f64; 2] = [0.0, -6.0];

fn expm(m: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut sum = [[0.0; 3]; 3];
    for (i, row) in sum.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let mut term = sum;
    for k in 1..40 {
        let mut next = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                next[i][j] = (0..3).map(|l| term[i][l] * m[l][j]).sum::<f64>() / k as f64;
            }
        }
        term = next;
        for i in 0..3 {
            for j in 0..3 {
                sum[i][j] += term[i][j];
            }
        }
    }
    sum
}

/// `[a1, a2, b1, b2]` of `y = x₀` under ZOH at `T` (characteristic polynomial and adjugate of Φ).
fn true_theta(a: [[f64; 2]; 2], b: [f64; 2]) -> [f64; 4] {
    let e = expm(&[
        [a[0][0] * T, a[0][1] * T, b[0] * T],
        [a[1][0] * T, a[1][1] * T, b[1] * T],
        [0.0, 0.0, 0.0],
    ]);
    [
        -(e[0][0] + e[1][1]),
        e[0][0] * e[1][1] - e[0][1] * e[1][0],
        e[0][2],
        e[0][1] * e[1][2] - e[1][1] * e[0][2],
    ]
}

fn rel_err(est: &[f64], truth: &[f64]) -> f64 {
    est.iter()
        .zip(truth)
        .map(|(e, t)| (e - t).abs() / t.abs())
        .fold(0.0, f64::max)
}

fn plant(x0: [f64; 2]) -> LinearPlant {
    let c: LinearPlantConfig = toml::from_str(&format!(
        "a = {A:?}\nb = [[{}], [{}]]\nc = [[1.0, 0.0]]\nx0 = {x0:?}",
        B[0], B[1]
    ))
    .unwrap();
    LinearPlant::new(&c).unwrap()
}

fn estimator(extra: &str) -> EstimatorNode {
    let c: PassThroughEstimatorConfig = toml::from_str(&format!(
        "[[ident]]\noutput = 0\ninput = \"surface\"\nna = 2\nnb = 2\n{extra}"
    ))
    .unwrap();
    EstimatorNode::new(&c).unwrap()
}

fn time(k: u64) -> FrameTime {
    FrameTime {
        frame: k,
        t: k as f64 * T,
        dt: T,
    }
}

fn sensors(y: f64) -> Sensors {
    let mut s = Sensors::blank(NodeRole::Plant);
    s.set(&[y]).unwrap();
    s
}

fn surfaces(u: f64) -> SurfacePositions {
    let mut s = SurfacePositions::blank(NodeRole::Actuator);
    s.set(&[u], &[0.0]).unwrap();
    s
}

/// A ±1 pseudo-random binary input held 10 frames (a small LCG; the identifier never sees it).
/// Slow bits move α by most of its static gain, so every parameter direction is informed well
/// above the prior `F(0)⁻¹ = 1e-6` (whose pull towards θ = 0 directional forgetting never
/// forgets in directions the data do not revisit).
fn prbs(k: u64) -> f64 {
    let mut s = (k / 10)
        .wrapping_mul(6_364_136_223_846_793_005)
        .wrapping_add(1);
    s ^= s >> 29;
    if s & 1 == 0 {
        1.0
    } else {
        -1.0
    }
}

/// Open loop: the plant integrates `[k−1, k]` with the surface of frame `k − 1`, the estimator
/// sees `y(k)` and (lag 1) that surface. Returns the outputs of every frame.
struct OpenLoop {
    plant: LinearPlant,
    node: EstimatorNode,
    k: u64,
    u_prev: Option<f64>,
}

impl OpenLoop {
    fn new(node: EstimatorNode, x0: [f64; 2]) -> Self {
        OpenLoop {
            plant: plant(x0),
            node,
            k: 0,
            u_prev: None,
        }
    }

    /// One frame with `y` replaced by `y_override` when given (bad input), then `u` applied.
    fn frame(&mut self, u: f64, y_override: Option<f64>, u_seen: Option<f64>) -> Outputs {
        if let (Some(up), true) = (self.u_prev, self.k > 0) {
            // Ten RK4 substeps per frame with the input held: the data are the ZOH model's to
            // ~1e-12 (one 20 ms RK4 step would be off by ~(hA)⁵/120, ~1e-4 of b).
            for i in 0..10 {
                let t0 = (self.k - 1) as f64 * T + f64::from(i) * T / 10.0;
                self.plant.step(t0, T / 10.0, &[up]).unwrap();
            }
        }
        let mut y = [0.0];
        self.plant.output(&[0.0], &mut y).unwrap();
        let inputs = Inputs {
            sensors: Some(sensors(y_override.unwrap_or(y[0]))),
            surfaces: u_seen.or(self.u_prev).map(surfaces),
            ..Inputs::default()
        };
        let mut out = Outputs::default();
        self.node.step(&time(self.k), &inputs, &mut out);
        self.u_prev = Some(u);
        self.k += 1;
        out
    }
}

fn estimate(out: &Outputs) -> Estimate {
    out.estimate.expect("an estimate every frame")
}

#[test]
fn the_identified_theta_is_the_zoh_arx_model_of_the_plant() {
    let truth = true_theta(A, B);
    // Study 004's default forgetting (directional, μ = 0.99, ε = 0.001), a large F(0).
    let mut ol = OpenLoop::new(
        estimator("rls = { initial_covariance = 1e8, max_trace_per_parameter = 1e8 }"),
        [0.0, 0.0],
    );
    let mut settled_at = None;
    let mut last = Estimate::default();
    for k in 0..500u64 {
        let e = estimate(&ol.frame(prbs(k), None, None));
        assert_eq!(
            e.values().len(),
            1,
            "the state estimate is still the measurement"
        );
        if e.parameters().len() == 4 && rel_err(e.parameters(), &truth) < 1e-5 {
            settled_at.get_or_insert(k);
        } else {
            settled_at = None;
        }
        last = e;
    }
    let err = rel_err(last.parameters(), &truth);
    eprintln!(
        "θ̂ {:?} vs ZOH {truth:?}: relative error {err:.1e}, within 1e-5 from frame {settled_at:?}; \
         F diagonal {:?}, excitation {:.2e}",
        last.parameters(),
        &last.param_variance[..4],
        last.excitation
    );
    // The data are exact; what is left is the prior F(0)⁻¹ = 1e-8 pulling towards θ = 0 in the
    // weakly excited directions (it scales with 1/F(0): 2.4e-4 with F(0) = 1e6).
    assert!(err < 1e-5, "relative error {err}");
    assert!(settled_at.is_some_and(|k| k < 250), "{settled_at:?}");
    // F is far below F(0) = 1e8 in every direction (≈ 8 along the a's, 0.01 along the b's).
    assert!(last.param_variance[..4]
        .iter()
        .all(|v| *v > 0.0 && *v < 100.0));
    assert!(last.excitation >= 0.0);
    assert_eq!(
        last.estimate_flags & (estimate_flags::REJECTED | ident_flags::ILL_CONDITIONED),
        0
    );
}

#[test]
fn a_non_finite_sample_is_refused_and_leaves_theta_and_covariance_alone() {
    let truth = true_theta(A, B);
    let mut ol = OpenLoop::new(
        estimator("rls = { initial_covariance = 1e8, max_trace_per_parameter = 1e8 }"),
        [0.0, 0.0],
    );
    let mut before = Estimate::default();
    for k in 0..60 {
        before = estimate(&ol.frame(prbs(k), None, None));
    }
    // A NaN output, then a NaN surface: each refused, flagged and evented once.
    for (y, u, topic) in [
        (Some(f64::NAN), None, Topic::Sensors),
        (None, Some(f64::INFINITY), Topic::SurfacePositions),
    ] {
        let out = ol.frame(prbs(ol.k), y, u);
        let e = estimate(&out);
        assert_ne!(e.estimate_flags & estimate_flags::REJECTED, 0);
        assert_eq!(e.parameters(), before.parameters(), "θ̂ untouched");
        assert_eq!(e.param_variance, before.param_variance, "F untouched");
        let ev = out.events.as_slice();
        assert_eq!(ev.len(), 1);
        assert_eq!(ev[0].code, event_code::INPUT_REJECTED);
        assert_eq!(ev[0].value, f64::from(topic as u16));
        // The regressor restarts: the next frames do not update until it is full again.
        let e = estimate(&ol.frame(prbs(ol.k), None, None));
        assert_eq!(e.estimate_flags & estimate_flags::REJECTED, 0);
        assert_ne!(e.estimate_flags & estimate_flags::UNEXCITED, 0);
        assert_eq!(e.parameters(), before.parameters());
        before = e;
    }
    let mut last = before;
    for _ in 0..400 {
        last = estimate(&ol.frame(prbs(ol.k), None, None));
    }
    assert!(
        rel_err(last.parameters(), &truth) < 1e-5,
        "{:?}",
        last.parameters()
    );
}

#[test]
fn a_rank_deficient_regressor_is_flagged_and_the_covariance_stays_bounded() {
    let truth = true_theta(A, B);
    // At rest under a constant input, φ = [−y, −y, u, u] never changes: rank one.
    let u = 1.0;
    let det = A[0][0] * A[1][1] - A[0][1] * A[1][0];
    let x_ss = [
        -(A[1][1] * B[0] - A[0][1] * B[1]) * u / det,
        -(-A[1][0] * B[0] + A[0][0] * B[1]) * u / det,
    ];
    let max_trace = 1e8;
    let mut ol = OpenLoop::new(
        estimator("rls = { initial_covariance = 1e8, max_trace_per_parameter = 1e8 }"),
        x_ss,
    );
    ol.u_prev = Some(u);
    let (mut flagged, mut events, mut last) = (None, 0, Estimate::default());
    for k in 0..2000 {
        let out = ol.frame(u, None, None);
        last = estimate(&out);
        if last.estimate_flags & ident_flags::ILL_CONDITIONED != 0 {
            flagged.get_or_insert(k);
        }
        events += out
            .events
            .as_slice()
            .iter()
            .filter(|e| e.code == ident_events::ILL_CONDITIONED)
            .count();
        let v = &last.param_variance[..4];
        assert!(
            v.iter().all(|x| x.is_finite() && *x > 0.0) && v.iter().sum::<f64>() <= 4.0 * max_trace,
            "frame {k}: {v:?}"
        );
        assert!(last.parameters().iter().all(|p| p.is_finite()));
    }
    eprintln!(
        "rank one: flagged from frame {flagged:?}, {events} event(s), F diagonal {:?}",
        &last.param_variance[..4]
    );
    assert!(flagged.is_some_and(|k| k < 20), "{flagged:?}");
    assert_ne!(last.estimate_flags & ident_flags::ILL_CONDITIONED, 0);
    assert_eq!(events, 1, "one event when the condition starts");
    // The covariance is still a good one: excitation brings θ̂ to the truth.
    for _ in 0..500 {
        last = estimate(&ol.frame(u + prbs(ol.k), None, None));
    }
    let err = rel_err(last.parameters(), &truth);
    assert!(err < 1e-5, "after excitation: {err}");
    assert_eq!(last.estimate_flags & ident_flags::ILL_CONDITIONED, 0);
}

#[test]
fn an_unstable_identified_model_is_flagged() {
    // y(t+1) = 1.05 y(t) + u(t): a1 = −1.05, A has its root at 1.05.
    let c: PassThroughEstimatorConfig = toml::from_str(
        "[[ident]]\noutput = 0\ninput = \"command\"\nna = 1\nnb = 1\n\
         rls = { initial_covariance = 1e8, max_trace_per_parameter = 1e8 }",
    )
    .unwrap();
    let mut node = EstimatorNode::new(&c).unwrap();
    let (mut y, mut u_prev, mut events, mut last) = (0.0, None::<f64>, 0, Estimate::default());
    for k in 0..40u64 {
        if let Some(u) = u_prev {
            y = 1.05 * y + u;
        }
        let mut cmd = aeroloop_schemas::ActuatorCommand::blank(NodeRole::Controller);
        let inputs = Inputs {
            sensors: Some(sensors(y)),
            command: u_prev.map(|u| {
                cmd.set(&[u]).unwrap();
                cmd
            }),
            ..Inputs::default()
        };
        let mut out = Outputs::default();
        node.step(&time(k), &inputs, &mut out);
        last = estimate(&out);
        events += out
            .events
            .as_slice()
            .iter()
            .filter(|e| e.code == ident_events::UNSTABLE_MODEL)
            .count();
        u_prev = Some(prbs(k) * 0.1);
    }
    assert!(
        (last.parameters()[0] + 1.05).abs() < 1e-6,
        "{:?}",
        last.parameters()
    );
    assert_ne!(last.estimate_flags & ident_flags::UNSTABLE_MODEL, 0);
    assert_eq!(events, 1);
}

/// The controller's view of the plant: the airframe's ZOH model behind the first-order actuator
/// `α_a = e^{−λT}`, as difference equations on deviations (the node's trims applied around it).
struct ArxLoop {
    theta: [f64; 4],
    alpha: f64,
    y: [f64; 2],
    p: [f64; 2],
}

impl ArxLoop {
    /// Applies command deviation `c` (latched by the actuator this frame) and returns the next
    /// output deviation.
    fn step(&mut self, c: f64) -> f64 {
        let [a1, a2, b1, b2] = self.theta;
        let y = -a1 * self.y[0] - a2 * self.y[1] + b1 * self.p[0] + b2 * self.p[1];
        let p = self.alpha * self.p[0] + (1.0 - self.alpha) * c;
        self.y = [y, self.y[0]];
        self.p = [p, self.p[0]];
        y
    }
}

fn miac(design: &str, extra: &str, theta0: [f64; 4]) -> MiacNode {
    let text = format!(
        "na = 2\nnb = 2\nactuator_lambda_per_s = 20.2\n\
         initial_model = {{ a = [{}, {}], b = [{}, {}] }}\n\
         design = {design}\nsupervisor = {{ every_frames = 25 }}\n{extra}",
        theta0[0], theta0[1], theta0[2], theta0[3]
    );
    let c: MiacNodeConfig = toml::from_str(&text).unwrap();
    MiacNode::new(&c, T).unwrap()
}

const RST: &str = "{ kind = \"rst\", closed_loop_poles = [{ kind = \"continuous\", omega_rad_s = 3.0, zeta = 0.8 }, { kind = \"discrete_real\", z = 0.6676 }, { kind = \"discrete_real\", z = 0.85 }, { kind = \"discrete_real\", z = 0.85 }, { kind = \"discrete_real\", z = 0.85 }], tracking_poles = [{ kind = \"continuous\", omega_rad_s = 2.0, zeta = 1.0 }] }";

fn estimate_of(y: f64, theta: &[f64; 4], flags: u32) -> Estimate {
    let mut e = Estimate::blank(NodeRole::Estimator);
    e.set(&[y]).unwrap();
    e.set_params(theta, &[1e-6; 4]).unwrap();
    e.estimate_flags = flags;
    e
}

#[test]
fn with_the_true_model_rst_delivers_the_promised_response_around_trim() {
    let theta = true_theta(A, B);
    let (y_trim, u_trim) = (5.0, 3.0);
    let mut node = miac(
        RST,
        "adapt_after_s = 1.0\noutput_trim = 5.0\ncommand_trim = 3.0\n\
         reference = [{ axis = 0, kind = \"step\", amplitude = 6.0, start_s = 0.2 }]",
        theta,
    );
    let mut plant = ArxLoop {
        theta,
        alpha: (-20.2 * T).exp(),
        y: [0.0; 2],
        p: [0.0; 2],
    };
    let (mut y_dev, mut worst, mut calls) = (0.0, 0.0f64, 0u64);
    let mut last = None;
    for k in 0..600u64 {
        let t = time(k);
        if t.t >= 1.0 {
            calls += 1;
        }
        let inputs = Inputs {
            estimate: Some(estimate_of(y_trim + y_dev, &theta, 0)),
            ..Inputs::default()
        };
        let mut out = Outputs::default();
        node.step(&t, &inputs, &mut out);
        let u = out.command.expect("a command").values()[0];
        let tel = out.telemetry.expect("telemetry");
        // Pole placement on the exact model: y = q⁻ᵈB/B(1) · y*, which is what x_m reports.
        worst = worst.max((tel.x_m[0] - (y_trim + y_dev)).abs());
        assert_eq!(tel.e[0], tel.x_m[0] - (y_trim + y_dev));
        assert_eq!(tel.r[0], if t.t >= 0.2 { 6.0 } else { 0.0 });
        y_dev = plant.step(u - u_trim);
        last = Some(tel);
    }
    let tel = last.unwrap();
    eprintln!(
        "promised vs actual: max |x_m − y| {worst:.1e}; final y {:.12}; {} redesigns",
        y_trim + y_dev,
        tel.u_ad_norm
    );
    // Round-off only: T = P/B(1) has coefficients ~1e3 here (B(1) ≈ −8e-4).
    assert!(worst < 1e-7, "{worst}");
    // Unit static gain (integrator): the total output settles on r = 6 (trim 5 + deviation 1).
    assert!((y_trim + y_dev - 6.0).abs() < 1e-6, "{}", y_trim + y_dev);
    // The supervisor's schedule: one redesign every 25 frames from adapt_after_s on.
    assert_eq!(tel.u_ad_norm, (calls / 25) as f64);
    assert_eq!(tel.adaptation_on, 1);
}

#[test]
fn a_flagged_estimate_keeps_the_last_good_design_with_one_event() {
    let theta = true_theta(A, B);
    let moved = [theta[0], theta[1], 2.0 * theta[2], 2.0 * theta[3]];
    let mut node = miac(RST, "", theta);
    let design0: Vec<f64> = node.design_parameters().collect();
    let mut refusals = 0;
    for k in 0..200u64 {
        let inputs = Inputs {
            estimate: Some(estimate_of(0.0, &moved, ident_flags::ILL_CONDITIONED)),
            ..Inputs::default()
        };
        let mut out = Outputs::default();
        node.step(&time(k), &inputs, &mut out);
        refusals += out
            .events
            .as_slice()
            .iter()
            .filter(|e| e.code == ident_events::REDESIGN_REFUSED)
            .count();
        assert_eq!(out.telemetry.unwrap().adaptation_on, 0);
    }
    assert_eq!(node.redesigns(), 0);
    assert!(node.refusals() > 1, "{}", node.refusals());
    assert_eq!(refusals, 1, "one event for the streak");
    assert_eq!(node.design_parameters().collect::<Vec<_>>(), design0);
    // The flag clears: the moved model is taken.
    let mut out = Outputs::default();
    let inputs = Inputs {
        estimate: Some(estimate_of(0.0, &moved, 0)),
        ..Inputs::default()
    };
    for k in 200..225 {
        node.step(&time(k), &inputs, &mut out);
    }
    assert_eq!(node.redesigns(), 1, "taken at the next scheduled redesign");
}

#[test]
fn gpc_commands_respect_the_limits_around_trim() {
    let theta = true_theta(A, B);
    let gpc = "{ kind = \"gpc\", lambda = 0.1, u_min = -2.0, u_max = 2.0, du_max = 0.1 }";
    let mut node = miac(
        gpc,
        "command_trim = 1.0\ndither = { amplitude = 0.05, clock_period = 2 }\n\
         reference = [{ axis = 0, kind = \"doublet\", amplitude = 10.0, start_s = 0.1, duration_s = 2.0 }]",
        theta,
    );
    let mut plant = ArxLoop {
        theta,
        alpha: (-20.2 * T).exp(),
        y: [0.0; 2],
        p: [0.0; 2],
    };
    // The applied command starts from trim + u_initial (0), where GPC's own history starts.
    let (mut y, mut at_limit, mut at_rate, mut prev, mut worst_rate) = (0.0, 0, 0, 1.0, 0.0f64);
    for k in 0..400u64 {
        let inputs = Inputs {
            estimate: Some(estimate_of(y, &theta, 0)),
            ..Inputs::default()
        };
        let mut out = Outputs::default();
        node.step(&time(k), &inputs, &mut out);
        let u = out.command.unwrap().values()[0];
        assert!((-1.0..=3.0).contains(&u), "frame {k}: u = {u}");
        if u == -1.0 || u == 3.0 {
            at_limit += 1;
        }
        // The total command — GPC's move plus a dither flip of up to 2 × 0.05 — keeps du_max.
        let rate = (u - prev).abs();
        worst_rate = worst_rate.max(rate);
        assert!(rate <= 0.1 + 1e-12, "frame {k}: |Δu| = {rate}");
        if rate > 0.1 - 1e-12 {
            at_rate += 1;
        }
        prev = u;
        y = plant.step(u - 1.0);
    }
    eprintln!("gpc limits: {at_limit} frames at ±2, {at_rate} at |Δu| = 0.1 (max {worst_rate})");
    assert!(at_limit > 10, "the limits were exercised: {at_limit}");
    assert!(at_rate > 10, "the rate limit was exercised: {at_rate}");
}

#[test]
fn gpc_history_holds_the_applied_commands_dither_and_clips_included() {
    // The deploy's dither (±0.3, bit held 3 frames) with a rate limit of 0.1 (which a dither flip
    // always hits) and of 1.0 (which the dither alone seldom hits): the applied command differs
    // from GPC's own on most frames, by the dither and by the clip. GPC's history must be the
    // applied one: u(t−1) = the last command − trim, and the past moves Δu(t−1−i) = the
    // differences of the published commands (u(−1) = trim + u_initial = trim).
    let theta = true_theta(A, B);
    let trim = 1.0;
    for (du_max, clip_frames) in [(0.1, 300..=400), (1.0, 1..=100)] {
        let gpc = format!(
            "{{ kind = \"gpc\", lambda = 0.1, u_min = -2.0, u_max = 2.0, du_max = {du_max:?} }}"
        );
        let mut node = miac(
            &gpc,
            "command_trim = 1.0\ndither = { amplitude = 0.3, clock_period = 3, seed = 7 }\n\
             reference = [{ axis = 0, kind = \"doublet\", amplitude = 10.0, start_s = 0.1, duration_s = 2.0 }]",
            theta,
        );
        let mut plant = ArxLoop {
            theta,
            alpha: (-20.2 * T).exp(),
            y: [0.0; 2],
            p: [0.0; 2],
        };
        let (mut y, mut applied, mut at_rate) = (0.0, vec![0.0], 0);
        let mut worst = 0.0f64;
        for k in 0..400u64 {
            let inputs = Inputs {
                estimate: Some(estimate_of(y, &theta, 0)),
                ..Inputs::default()
            };
            let mut out = Outputs::default();
            node.step(&time(k), &inputs, &mut out);
            let u = out.command.unwrap().values()[0];
            applied.push(u - trim);
            let n = applied.len();
            at_rate += usize::from((applied[n - 1] - applied[n - 2]).abs() > du_max - 1e-12);
            let g = node.gpc().expect("a GPC design");
            worst = worst.max((g.last_input() - applied[n - 1]).abs());
            for (i, du) in g.past_moves().iter().enumerate() {
                // Move i back: applied[n−1−i] − applied[n−2−i]; zero before the first frame.
                let expected = if i + 2 <= n {
                    applied[n - 1 - i] - applied[n - 2 - i]
                } else {
                    0.0
                };
                worst = worst.max((du - expected).abs());
            }
            y = plant.step(u - trim);
        }
        eprintln!(
            "du_max {du_max}: gpc history vs applied commands: max difference {worst:.1e}; rate \
             clip bound on {at_rate} of 400 frames"
        );
        // Round-off of the trim only (u − 1 + 1): GPC's own moves would be off by the dither.
        assert!(worst < 1e-14, "du_max {du_max}: {worst}");
        assert!(clip_frames.contains(&at_rate), "du_max {du_max}: {at_rate}");
    }
}

#[test]
fn miac_config_problems_are_named_by_key() {
    let c: MiacNodeConfig = toml::from_str(
        "na = 2\nnb = 7\nparam_offset = 1\noutput = 40\nadapt_after_s = -1.0\n\
         initial_model = { a = [1.0], b = [0.1] }\n\
         design = { kind = \"gpc\", nu = 30 }\n\
         dither = { amplitude = 1.0, clock_period = 0 }\n\
         reference = [{ axis = 1, kind = \"step\", amplitude = 1.0, start_s = 0.0 }]\n\
         actuator_lambda_per_s = -3.0",
    )
    .unwrap();
    let keys: Vec<_> = c.validate(T).into_iter().map(|e| e.key).collect();
    assert_eq!(
        keys,
        [
            "output",
            "param_offset",
            "actuator_lambda_per_s",
            "initial_model.a",
            "initial_model.b",
            "adapt_after_s",
            "dither.clock_period",
            "reference[0].axis",
            "design.nu"
        ]
    );
    assert!(toml::from_str::<MiacNodeConfig>(
        "na = 1\nnb = 1\ninitial_model = { a = [0.5], b = [1.0] }\n\
         design = { kind = \"gpc\", lamda = 1.0 }"
    )
    .is_err());
    // A model without static gain gives no initial design: named too.
    let c: MiacNodeConfig = toml::from_str(&format!(
        "na = 1\nnb = 2\ninitial_model = {{ a = [-0.5], b = [1.0, -1.0] }}\ndesign = {RST}"
    ))
    .unwrap();
    let e = c.validate(T);
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].key, "initial_model");
    assert!(MiacNode::new(&c, T).is_err());
}

/// Drives a [`MiacNode`] with one estimate and counts the events of `code`.
fn step_counting(node: &mut MiacNode, k: u64, est: Estimate, code: u32) -> (Outputs, usize) {
    let inputs = Inputs {
        estimate: Some(est),
        ..Inputs::default()
    };
    let mut out = Outputs::default();
    node.step(&time(k), &inputs, &mut out);
    let n = out
        .events
        .as_slice()
        .iter()
        .filter(|e| e.code == code)
        .count();
    (out, n)
}

#[test]
fn an_ill_conditioned_channel_does_not_block_another_channels_redesigns() {
    // Two channels from one command: channel 0 (params 0..2) sees y0(k) = 0.9 y0(k−1) +
    // 0.5 u(k−1) under a PRBS; channel 1 (params 2..4) sees y1 ≡ 0, so φ1 = [0, u] has rank one
    // and that channel is ill-conditioned (as in the rank-one test above).
    let c: PassThroughEstimatorConfig = toml::from_str(
        "[[ident]]\noutput = 0\ninput = \"command\"\nna = 1\nnb = 1\n\
         [[ident]]\noutput = 1\ninput = \"command\"\nna = 1\nnb = 1\n\
         rls = { initial_covariance = 1e8, max_trace_per_parameter = 1e8 }",
    )
    .unwrap();
    let mut est_node = EstimatorNode::new(&c).unwrap();
    let controller = |output: usize, offset: usize| {
        let c: MiacNodeConfig = toml::from_str(&format!(
            "output = {output}\nparam_offset = {offset}\nna = 1\nnb = 1\nadapt_after_s = 1.0\n\
             initial_model = {{ a = [-0.8], b = [0.4] }}\ndesign = {{ kind = \"gpc\" }}\n\
             supervisor = {{ every_frames = 25 }}"
        ))
        .unwrap();
        MiacNode::new(&c, T).unwrap()
    };
    let (mut miac0, mut miac1) = (controller(0, 0), controller(1, 2));
    let (mut y0, mut u_prev) = (0.0, None::<f64>);
    let (mut refused0, mut refused1) = (0, 0);
    for k in 0..300u64 {
        if let Some(u) = u_prev {
            y0 = 0.9 * y0 + 0.5 * u;
        }
        let mut s = Sensors::blank(NodeRole::Plant);
        s.set(&[y0, 0.0]).unwrap();
        let mut cmd = aeroloop_schemas::ActuatorCommand::blank(NodeRole::Controller);
        let inputs = Inputs {
            sensors: Some(s),
            command: u_prev.map(|u| {
                cmd.set(&[u]).unwrap();
                cmd
            }),
            ..Inputs::default()
        };
        let mut out = Outputs::default();
        est_node.step(&time(k), &inputs, &mut out);
        let est = estimate(&out);
        if time(k).t >= 1.0 {
            // The summary says "some channel is ill-conditioned" (what the controller used to
            // read), the per-channel bits say which one.
            let f = est.estimate_flags;
            assert_ne!(f & ident_flags::ILL_CONDITIONED, 0, "frame {k}: {f:#x}");
            assert_ne!(
                f & ident_flags::ill_conditioned_at(2),
                0,
                "frame {k}: {f:#x}"
            );
            assert_eq!(
                f & ident_flags::ill_conditioned_at(0),
                0,
                "frame {k}: {f:#x}"
            );
        }
        refused0 += step_counting(&mut miac0, k, est, ident_events::REDESIGN_REFUSED).1;
        refused1 += step_counting(&mut miac1, k, est, ident_events::REDESIGN_REFUSED).1;
        u_prev = Some(prbs(k));
    }
    let design0: Vec<f64> = miac0.design_parameters().collect();
    eprintln!(
        "two channels: MIAC 0 {} redesigns, design {design0:?}; MIAC 1 {} redesigns, {} refusals",
        miac0.redesigns(),
        miac1.redesigns(),
        miac1.refusals()
    );
    // Channel 0's controller redesigns on schedule (frames 50..300, every 25) from the true model.
    assert_eq!(refused0, 0);
    assert_eq!(miac0.refusals(), 0);
    assert!(miac0.redesigns() >= 10, "{}", miac0.redesigns());
    assert!(
        (design0[0] + 0.9).abs() < 1e-5 && (design0[1] - 0.5).abs() < 1e-5,
        "{design0:?}"
    );
    // Channel 1's controller refuses its own ill-conditioned estimate, with one event.
    assert_eq!(miac1.redesigns(), 0);
    assert!(miac1.refusals() >= 10, "{}", miac1.refusals());
    assert_eq!(refused1, 1);
}

#[test]
fn per_channel_flags_fall_back_on_the_summary_bit() {
    use ident_flags::{channel_ill_conditioned, ill_conditioned_at, ILL_CONDITIONED};
    // The layout of the estimator docs: bit 8 + offset.
    assert_eq!(ill_conditioned_at(0), 1 << 8);
    assert_eq!(ill_conditioned_at(7), 1 << 15);
    assert_eq!(ill_conditioned_at(8), 0);
    assert_eq!(ident_flags::unstable_model_at(3), 1 << 19);
    // An estimator that publishes only the schema's bit: every channel counts as flagged.
    assert!(channel_ill_conditioned(ILL_CONDITIONED, 0));
    assert!(channel_ill_conditioned(ILL_CONDITIONED, 4));
    // With per-channel bits, only the named channel.
    let f = ILL_CONDITIONED | ill_conditioned_at(4);
    assert!(channel_ill_conditioned(f, 4));
    assert!(!channel_ill_conditioned(f, 0));
    assert!(!channel_ill_conditioned(0, 0));
}

#[test]
fn an_estimate_without_the_output_raises_one_event_per_loss() {
    let theta = true_theta(A, B);
    let mut node = miac(RST, "output = 3", theta);
    let short = estimate_of(0.0, &theta, 0); // one entry: no entry 3
    let mut full = short;
    full.set(&[0.0; 4]).unwrap();
    let mut events = 0;
    for k in 0..50u64 {
        let (out, n) = step_counting(&mut node, k, short, event_code::INPUT_REJECTED);
        assert!(
            out.command.is_none() && out.telemetry.is_none(),
            "frame {k}"
        );
        events += n;
    }
    assert_eq!(events, 1, "one event when the loss starts");
    for k in 50..60u64 {
        let (out, n) = step_counting(&mut node, k, full, event_code::INPUT_REJECTED);
        assert!(out.command.is_some(), "frame {k}: control resumes");
        assert_eq!(n, 0);
    }
    let (out, n) = step_counting(&mut node, 60, short, event_code::INPUT_REJECTED);
    assert!(out.command.is_none());
    assert_eq!(n, 1, "a new loss is reported again");
}
