//! Fault responses in real time, measured on real process groups: the figures of supervision.
//!
//! Per round (interleaved, `AEROLOOP_BENCH_ROUNDS`, default 3):
//! - **SIGKILL of the controller** (scalar-ocm at 1 kHz, the controller every 10 ms restarted on
//!   its backup law, the actuator's `command_timeout` 50 ms, restart backoff 50 ms): frames from
//!   the kill to the actuator's hold, to its safe state, to the restarted controller's first
//!   step, and to its backup law commanding (the actuator's `command_restored`);
//! - **restart time of each node kind**: the estimator, actuator and controller SIGKILLed in
//!   turn, ms from the kill to the successor's first step (`node_restarted`; frames at 1 kHz);
//! - **a standby's takeover**: the controller with `standby = true` SIGKILLed, ms from the kill
//!   to its standby's first step (no backoff: the standby is woken, not spawned).
//!
//! Then once, **kill/restart cycles** (`AEROLOOP_BENCH_CYCLES`, default 50) of the controller:
//! cycles per minute, and what the group holds before and after (processes, descriptors,
//! `/dev/shm` files, iceoryx2 nodes and services), which must be equal.
//!
//! Medians over the rounds, every round printed. The restart backoff (50 ms) is part of every
//! restart time. Run: `cargo bench --bench fault_responses`. The measurements are the ones
//! tests/restarts.rs asserts on (tests/common/restarts.rs), here repeated and summarised.
#[path = "../tests/common/mod.rs"]
mod common;

use common::restarts::{
    kill_each_once, kill_restart_cycles, kill_the_controller_once, kill_with_a_standby,
};
use common::scratch;

use aeroloop_bench::stats::median;

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let rounds: usize = env_or("AEROLOOP_BENCH_ROUNDS", 3);
    let cycles: u32 = env_or("AEROLOOP_BENCH_CYCLES", 50);
    let dir = scratch("bench-fault-responses");
    // (hold, safe, first step, backup law commanding, successor spawned ms, node_gone) per round.
    let mut controller: Vec<[f64; 6]> = Vec::new();
    // (estimator, actuator, controller) restart ms per round.
    let mut kinds: Vec<[f64; 3]> = Vec::new();
    // The standby's takeover, ms per round.
    let mut standby: Vec<f64> = Vec::new();
    let roles = ["estimator", "actuator", "controller"];
    for round in 0..rounds {
        let k = kill_the_controller_once(&dir, &format!("bfc{round}"));
        let row = [
            (k.hold - k.killed) as f64,
            (k.safe.0 - k.killed) as f64,
            (k.rejoined - k.killed) as f64,
            (k.restored - k.killed) as f64,
            k.spawned_ms,
            k.gone
                .first()
                .map_or(f64::NAN, |(f, _)| f.saturating_sub(k.killed) as f64),
        ];
        println!(
            "round {round}: controller SIGKILL at frame {}: the scheduler told +{}, hold +{}, safe +{}, first step +{}, backup law commanding +{} frames; successor spawned {:.0} ms after",
            k.killed, row[5], row[0], row[1], row[2], row[3], row[4]
        );
        controller.push(row);
        let mut ms = [f64::NAN; 3];
        for (i, (role, killed, steps)) in kill_each_once(&dir, &format!("bfk{round}"), &roles)
            .into_iter()
            .enumerate()
        {
            let first = steps.first().copied().unwrap_or(killed);
            ms[i] = (first - killed) as f64;
            println!(
                "round {round}: {role} SIGKILL at frame {killed}: successor's first step +{} ms",
                ms[i]
            );
        }
        kinds.push(ms);
        let s = kill_with_a_standby(&dir, &format!("bfs{round}"));
        println!(
            "round {round}: controller with a standby SIGKILLed at frame {}: the standby's first step +{} ms",
            s.killed,
            s.rejoined - s.killed
        );
        standby.push((s.rejoined - s.killed) as f64);
        let _ = std::fs::remove_file(&s.log);
        let _ = std::fs::remove_file(&k.log);
    }
    let column = |rows: &[[f64; 6]], i: usize| median(rows.iter().map(|r| r[i]).collect());
    println!();
    println!("medians over {rounds} rounds (real time, 1 kHz base tick; frames = ms):");
    println!(
        "  controller SIGKILL → the scheduler told of it (node_gone) {:.0}, actuator hold {:.0}, safe state {:.0}, restarted controller's first step {:.0}, backup law commanding {:.0} frames; successor spawned {:.0} ms after the kill",
        column(&controller, 5),
        column(&controller, 0),
        column(&controller, 1),
        column(&controller, 2),
        column(&controller, 3),
        column(&controller, 4)
    );
    for (i, role) in roles.iter().enumerate() {
        println!(
            "  restart time of the {role}: {:.0} ms (SIGKILL → first step; 50 ms of it the backoff)",
            median(kinds.iter().map(|r| r[i]).collect())
        );
    }
    println!(
        "  takeover by the controller's standby: {:.0} ms (SIGKILL → its first step; no backoff)",
        median(standby)
    );
    let (before, after, per_minute, _log) = kill_restart_cycles(&dir, "bfl", cycles);
    println!(
        "  {} kill/restart cycles of the controller at {per_minute:.0} per minute; held before {before:?}, after {after:?} (processes, scheduler/actuator/controller descriptors, /dev/shm files, iceoryx2 nodes, services): {}",
        cycles + 1,
        if before == after { "no leak" } else { "LEAK" }
    );
    let _ = std::fs::remove_dir_all(&dir);
    if before != after {
        std::process::exit(1);
    }
}
