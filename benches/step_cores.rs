//! Per-step cost of the heavier step cores, single-threaded, in simulated time:
//! - one RK4 step of the nonlinear F-16, alone and with its split-elevator surface set of
//!   fourth-order actuators (issue 5: at a 1 kHz plant rate the plant node must stay under 2 % of
//!   the 1 ms frame);
//! - one step of a 3-axis PI + dynamic-inversion loop with OCM over 31 basis functions (issue 3:
//!   target under 5 µs);
//! - one sample of RLS with directional forgetting for 8 parameters, one GPC redesign with
//!   n_y = 20, n_u = 10 and one GPC step (issue 4).
//!
//! A custom harness (no criterion, to keep the dependency set to the design card's): each case runs
//! `BATCHES` batches of `n` iterations after a warm-up; the table gives the median, minimum and
//! maximum time per iteration over the batches. Run: `cargo bench --bench step_cores`.
use aeroloop_components::actuators::{f16_split_elevator, study_000_fourth_order, SurfaceSet};
use aeroloop_components::adaptive::{InnerLoopConfig, InnerLoopController, InnerLoopInputs};
use aeroloop_components::f16::{trim, F16Config, TrimRequest, TrimSolverConfig, F16};
use aeroloop_components::ident::{Forgetting, Rls, RlsConfig};
use aeroloop_components::redesign::{ArxModel, GpcConfig, GpcController, Redesign};
use nalgebra::SVector;
use std::hint::black_box;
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
        x = model.rk4_step(black_box(&x), &u, 1e-3);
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
        let out = set.step(&v, i as f64 * 1e-3, 1e-3).expect("actuators");
        let eff = out.effective();
        u[1..4].copy_from_slice(&eff[..3]);
        x = model.rk4_step(black_box(&x), &u, 1e-3);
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
