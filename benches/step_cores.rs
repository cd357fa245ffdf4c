//! Per-step cost of the heavier step cores, single-threaded, in simulated time:
//! one RK4 step of the nonlinear F-16 (issue 5: at a 1 kHz plant rate the plant node must stay
//! under 2 % of the 1 ms frame), and one sample of RLS with directional forgetting for 8
//! parameters (issue 4).
//!
//! A custom harness (no criterion, to keep the dependency set to the design card's): each case runs
//! `BATCHES` batches of `n` iterations after a warm-up; the table gives the median, minimum and
//! maximum time per iteration over the batches. Run: `cargo bench --bench step_cores`.
use aeroloop_components::f16::{trim, F16Config, TrimRequest, TrimSolverConfig, F16};
use aeroloop_components::ident::{Forgetting, Rls, RlsConfig};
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
}
