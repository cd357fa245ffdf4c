//! The studies' wall time and their parallel speed-up: each study flown by `aeroloop study ID`
//! with its variants one at a time (`--jobs 1`) and several at once (`--jobs N`, the machine's
//! cores), the two interleaved round by round so both see the same machine.
//!
//! `AEROLOOP_BENCH_ROUNDS` (default 1) rounds; `AEROLOOP_BENCH_STUDIES` (default every study of
//! deploy/studies, comma-separated) which ones. Medians over the rounds, every round printed.
//! Run: `cargo bench --bench studies`.
use aeroloop_bench::stats::median;
use std::path::PathBuf;
use std::process::Command;
use std::time::Instant;

/// Flies study `id` with `jobs` at once into `out`; its wall time, s.
fn fly(id: &str, jobs: usize, out: &PathBuf) -> f64 {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let start = Instant::now();
    let o = Command::new(env!("CARGO_BIN_EXE_aeroloop"))
        .args(["study", id, "--jobs", &jobs.to_string(), "--dir"])
        .arg(root.join("deploy/studies"))
        .arg("--out")
        .arg(out)
        .output()
        .expect("aeroloop study starts");
    let wall = start.elapsed().as_secs_f64();
    assert!(
        o.status.success(),
        "study {id} --jobs {jobs}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    wall
}

fn main() {
    let rounds: usize = std::env::var("AEROLOOP_BENCH_ROUNDS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1);
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let studies: Vec<String> = match std::env::var("AEROLOOP_BENCH_STUDIES") {
        Ok(list) => list.split(',').map(|s| s.trim().to_string()).collect(),
        Err(_) => ["000", "001", "002", "003", "004"]
            .map(String::from)
            .to_vec(),
    };
    let dir = std::env::temp_dir().join(format!("aeroloop-bench-studies-{}", std::process::id()));
    let mut rows = Vec::new();
    for id in &studies {
        let (mut one, mut many) = (Vec::new(), Vec::new());
        for round in 0..rounds {
            // Alternate which goes first, so neither always meets a warmer machine.
            let order = if round % 2 == 0 {
                [1, cores]
            } else {
                [cores, 1]
            };
            for jobs in order {
                let wall = fly(id, jobs, &dir.join(format!("{id}-{jobs}")));
                println!("round {round}: study {id} --jobs {jobs}: {wall:.1} s");
                if jobs == 1 {
                    one.push(wall);
                } else {
                    many.push(wall);
                }
            }
        }
        rows.push((id.clone(), median(one), median(many)));
    }
    let _ = std::fs::remove_dir_all(&dir);
    println!("\nmedians over {rounds} round(s), {cores} cores:");
    println!("  study  one at a time  {cores} at once  speed-up");
    for (id, one, many) in &rows {
        println!(
            "  {id}    {one:>10.1} s  {many:>8.1} s  {:>7.2}×",
            one / many
        );
    }
    let (a, b): (f64, f64) = rows
        .iter()
        .map(|(_, o, m)| (*o, *m))
        .fold((0.0, 0.0), |s, x| (s.0 + x.0, s.1 + x.1));
    println!("  all    {a:>10.1} s  {b:>8.1} s  {:>7.2}×", a / b);
}
