//! The latency bench (`aeroloop_bench`'s engine, the same as `aeroloop bench`): ping-pong and
//! four-hop pipelines over iceoryx2, aeroloop's transport, sockets and crossbeam, interleaved
//! round by round; then the latency profile of a real `deploy/scalar-ocm.toml` run in real time
//! (per-link hops, sensors → command, tick jitter, execution times, per-process memory) flown by
//! the aeroloop binary; a table on the terminal, JSON on request.
//!
//! Run: `cargo bench --bench latency` (env `AEROLOOP_BENCH_ROUNDS`, default 5;
//! `AEROLOOP_BENCH_ITERATIONS`, default 2000 round trips per cell and round;
//! `AEROLOOP_BENCH_QUICK=1` for the smoke-test size; `AEROLOOP_BENCH_JSON=<file>`;
//! `AEROLOOP_BENCH_SCENARIO_SECONDS`, default 10).
//!
//! The bench re-executes this binary as its peers: `latency bench-peer --run-id RUN SPEC`.
use aeroloop_bench::scenario::ScenarioBench;
use aeroloop_bench::{run_as_peer_if_asked, Bench, PeerProgram};
use std::process::ExitCode;

fn env<T: std::str::FromStr>(key: &str) -> Result<Option<T>, String> {
    match std::env::var(key) {
        Ok(v) => v
            .parse()
            .map(Some)
            .map_err(|_| format!("{key}={v:?} is not a valid value")),
        Err(_) => Ok(None),
    }
}

fn main() -> ExitCode {
    if let Some(code) = run_as_peer_if_asked() {
        return code;
    }
    match bench() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

fn bench() -> Result<ExitCode, String> {
    let peer = PeerProgram::this_binary().map_err(|e| e.to_string())?;
    let mut bench = Bench::new(peer);
    if env::<u8>("AEROLOOP_BENCH_QUICK")?.unwrap_or(0) != 0 {
        bench = bench.quick();
    }
    if let Some(n) = env("AEROLOOP_BENCH_ROUNDS")? {
        bench = bench.rounds(n);
    }
    if let Some(n) = env("AEROLOOP_BENCH_ITERATIONS")? {
        bench = bench.iterations(n);
    }
    let json: Option<String> = env("AEROLOOP_BENCH_JSON")?;
    let report = match bench.run(|line| eprintln!("{line}")) {
        Ok(r) => r,
        Err(e @ aeroloop_bench::BenchError::Config(_)) => return Err(e.to_string()),
        Err(e) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::FAILURE);
        }
    };
    print!("{}", report.render());
    let seconds: f64 = env("AEROLOOP_BENCH_SCENARIO_SECONDS")?.unwrap_or(10.0);
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/deploy/scalar-ocm.toml");
    let profile = ScenarioBench::new(
        env!("CARGO_BIN_EXE_aeroloop"),
        scenario,
        &format!("lat{}-scenario", std::process::id() % 1_000_000),
    )
    .seconds(seconds)
    .warmup_s(seconds / 10.0)
    .run();
    let profile = match profile {
        Ok(p) => {
            print!("{}", p.render());
            Some(p)
        }
        Err(e) => {
            eprintln!("error: profiling {scenario}: {e}");
            None
        }
    };
    if let Some(path) = json {
        let mut value: serde_json::Value =
            serde_json::from_str(&report.to_json().map_err(|e| e.to_string())?)
                .map_err(|e| e.to_string())?;
        if let (Some(obj), Some(p)) = (value.as_object_mut(), &profile) {
            obj.insert(
                "scenario".into(),
                serde_json::to_value(p).map_err(|e| e.to_string())?,
            );
        }
        let text = serde_json::to_string_pretty(&value).map_err(|e| e.to_string())?;
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("error: writing {path}: {e}");
            return Ok(ExitCode::FAILURE);
        }
    }
    Ok(if report.any_failed() || profile.is_none() {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}
