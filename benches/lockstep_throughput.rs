//! Lockstep throughput of the scalar study-001 scenario — ticks per second of the six-process
//! group with every node pinned to one core, unpinned, and the same cores in-process — and, in
//! the same sitting, the bound beside the result: a raw six-process token ring with the same
//! event mechanism, sample size and placement, so the tick period can be read in raw hops.
//!
//! **Rounds.** Each mode runs `ROUNDS` times, interleaved, because these machines are shared and
//! noisy: only figures from one interleaved session are comparable. A round is: the pinned
//! group, the pinned ring, the unpinned group, the unpinned ring, in-process — each ring right
//! after the group it stands beside, so both see the same minute of the machine.
//!
//! **Throughput** is measured inside the run, from the wall-clock publish stamps of the first
//! and last tick (the scheduler's clock; in-process, where a tick is not published, the stamp of
//! the frame's start), so process start-up and teardown are left out (they are reported
//! separately as whole-run wall time). Tick-to-tick intervals go into an HDR histogram (ns): its
//! median is the **tick period**.
//!
//! **The raw ring** (`aeroloop_bench::TokenRing`, the latency bench's engine and peers): six
//! processes — an origin standing for the scheduler and five relays for plant, estimator,
//! controller, actuator and logger — pass one token around, each hop an iceoryx2
//! publish-subscribe sample of the `Tick`'s size loaned and written in place, then a notify on
//! the next one's semaphore-based event (aeroloop's `FastIpc` service variant, what the runtime's
//! transport uses) on which that one blocks. All six pinned to the pinned group's CPU beside the
//! pinned mode, unpinned beside the unpinned mode; as many recorded round trips as the run has
//! ticks, after a warm-up. Its **one-way hop** is the round trip's median ÷ 6, and the **tick
//! period in raw hops** is the group's tick period ÷ that hop (same placement). The issue's
//! target: pinned to one core, ≤ 3 raw hops. A lockstep tick of this scenario wakes the
//! scheduler, plant and actuator on every tick and the estimator and controller on every tenth
//! (3.2 wake-ups a tick on average; the logger once per window of 64 frames), the ring six
//! processes per round; in-process has no ring of its own, and its period is shown against the
//! one-core hop only for scale.
//!
//! **Wake-ups per tick** are measured, not estimated: `getrusage(RUSAGE_CHILDREN)` before and
//! after each child (`aeroloop_bench::switches`). The bench reaps `aeroloop run`, whose launcher
//! reaps its node processes, so the children totals hold every process of the group, every
//! thread (the nodes' 50 Hz alarm threads and the launcher's 20 ms supervision included); for
//! the ring, the engine reaps its six peers; in-process it is the one process. Voluntary
//! switches (a process blocked: each one ends with a wake-up) and involuntary ones (preempted
//! while runnable) are reported apart. **Start-up and teardown are subtracted**: each run is
//! preceded by a baseline of the same mode — the scenario for one base period (2 ticks), the
//! ring for one round trip — and the figure is (run − baseline) ÷ (ticks − the baseline's
//! ticks); the baseline's own count is shown as the start-up column. A figure of the group below
//! one voluntary switch per tick would mean the node processes were not counted: the bench says
//! so.
//!
//! **Idle ticks.** Two more modes fly the same flight at a base rate ten times finer with every
//! divider ten times larger — the same work, nine of ten ticks idle (no node runs, so none is
//! issued) — pinned and in-process; the bench reports their simulated seconds per wall second
//! against the plain runs of the same placement and what an idle tick costs (the NCS issue's
//! "ticks where nothing runs should cost nothing").
//!
//! **Batches.** Two more modes issue the ticks in batches of eight (`[scheduler] tick_batch`),
//! pinned and unpinned, against the same placements one tick at a time.
//!
//! Run: `cargo bench --bench lockstep_throughput` (env `AEROLOOP_BENCH_SECONDS`, default 20
//! simulated seconds per run; `AEROLOOP_BENCH_ROUNDS`, default 3). `cargo test --benches` runs it
//! the same way. The bench re-executes this binary as the ring's peers
//! (`lockstep_throughput bench-peer --run-id RUN SPEC`).
use aeroloop_bench::machine::Machine;
use aeroloop_bench::mechanisms::{Mechanism, Payload, Placement, SampleKind};
use aeroloop_bench::ring::in_hops;
use aeroloop_bench::stats::Merged;
use aeroloop_bench::switches::{per_event, PerEvent, Switches};
use aeroloop_bench::{run_as_peer_if_asked, PeerProgram, RingResult, TokenRing};
use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use hdrhistogram::Histogram;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

/// Processes of the ring: the scheduler's stand-in and five relays.
const RING: usize = 6;
/// Round trips run and dropped before recording, per ring.
const RING_WARMUP: u64 = 500;
/// The issue's target for the pinned group: tick period ≤ this many raw one-way hops.
const TARGET_HOPS: f64 = 3.0;
/// The NCS issue's target: link models on every link cost under this share of the throughput.
const TARGET_NETWORK_SLOWDOWN: f64 = 0.10;

/// How much finer the base rate of the `fine` modes is.
const FINE: u32 = 10;
/// The `tick_batch` of the batched modes.
const BATCH: u32 = 8;

/// A random delay and loss on every data link of scalar-ocm (the modes "with link models").
const LINK_MODELS: &str = r#"
[[link]]
topic = "sensors"
consumer = "estimator"
unknown_delay = { kind = "uniform", min_s = 0.0, max_s = 0.003 }
loss = { kind = "bernoulli", p = 0.01 }

[[link]]
topic = "estimate"
consumer = "controller"
known_delay_s = 0.001
unknown_delay = { kind = "exponential", mean_s = 0.002 }
max_delay_s = 0.02
loss = { kind = "gilbert_elliott", p_good_to_bad = 0.01, p_bad_to_good = 0.3, loss_good = 0.0, loss_bad = 0.5 }

[[link]]
topic = "actuator_command"
consumer = "actuator"
unknown_delay = { kind = "uniform", min_s = 0.0, max_s = 0.003 }
loss = { kind = "bernoulli", p = 0.01 }

[[link]]
topic = "surface_positions"
consumer = "plant"
unknown_delay = { kind = "uniform", min_s = 0.0, max_s = 0.002 }
loss = { kind = "bernoulli", p = 0.01 }
"#;

struct Mode {
    name: String,
    /// Fly the scenario with [`LINK_MODELS`] on every link.
    network: bool,
    /// Fly it at a base rate [`FINE`] times finer, every divider × [`FINE`]: the same work, and
    /// `FINE − 1` of every `FINE` ticks idle (no node runs).
    fine: bool,
    /// `[scheduler] tick_batch`: ticks issued at once.
    batch: u32,
    /// The arguments of `aeroloop run`.
    args: Vec<String>,
    /// The ring beside it, if any.
    ring: Option<Placement>,
}

/// One child run's figures.
struct Run {
    ticks: u64,
    switches: Switches,
    ticks_per_s: f64,
    /// Simulated seconds flown per wall second (the same as ticks/s ÷ the base rate when every
    /// tick is issued).
    sim_s_per_s: f64,
    wall_s: f64,
    interval_ns: Histogram<u64>,
}

/// A mode's figures over the rounds.
#[derive(Default)]
struct Rows {
    ticks_per_s: Vec<f64>,
    sim_s_per_s: Vec<f64>,
    wall_s: Vec<f64>,
    interval_ns: Option<Histogram<u64>>,
    wakeups: Vec<PerEvent>,
    startup: Vec<Switches>,
    ring: Merged,
    ring_wakeups: Vec<PerEvent>,
    ring_startup: Vec<Switches>,
}

/// The bench's scratch directory, removed however the bench ends.
struct Scratch(PathBuf);

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn env_or<T: std::str::FromStr>(key: &str, default: T) -> T {
    std::env::var(key)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn interval_histogram() -> Histogram<u64> {
    Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).expect("histogram")
}

/// Runs `scenario` once in `mode` under its own run id and log, and reads the run's ticks.
fn measure(scenario: &Path, dir: &Path, mode: &Mode, run_id: &str) -> Run {
    let log = dir.join(format!("{run_id}.alog"));
    let before = Switches::of_reaped_children().expect("getrusage");
    let started = Instant::now();
    // `output` waits for the child: it and every process it reaped are in the totals after.
    let out = Command::new(env!("CARGO_BIN_EXE_aeroloop"))
        .arg("run")
        .arg(scenario)
        .arg("--run-id")
        .arg(run_id)
        .arg("--log")
        .arg(&log)
        .arg("--json")
        .args(&mode.args)
        .output()
        .expect("aeroloop runs");
    let wall_s = started.elapsed().as_secs_f64();
    let switches = Switches::of_reaped_children()
        .expect("getrusage")
        .since(before);
    assert!(
        out.status.success(),
        "{}: {}",
        mode.name,
        String::from_utf8_lossy(&out.stderr)
    );
    let mut reader = LogReader::open(&log).expect("log");
    let mut stamps = Vec::new();
    let mut sim_ns = Vec::new();
    for e in reader.records() {
        let record = e.expect("record").record;
        if let Record::Tick(t) = &record {
            sim_ns.push(t.header.sample_time_ns);
        }
        if let Record::WallClock(w) = record {
            if w.topic == aeroloop_schemas::Topic::Tick as u16 {
                // The logger receives ticks in batches of its window: the publish stamp is when
                // the scheduler released the tick.
                stamps.push(if w.publish_ns != 0 {
                    w.publish_ns
                } else {
                    w.receive_ns
                });
            }
        }
    }
    let _ = std::fs::remove_file(&log);
    assert!(stamps.len() >= 2, "{}: fewer than two ticks", mode.name);
    let mut interval_ns = interval_histogram();
    for w in stamps.windows(2) {
        let _ = interval_ns.record(w[1].saturating_sub(w[0]).max(1));
    }
    assert_eq!(sim_ns.len(), stamps.len(), "a wall-clock record per tick");
    let span_s = (stamps[stamps.len() - 1] - stamps[0]) as f64 * 1e-9;
    Run {
        ticks: stamps.len() as u64,
        switches,
        ticks_per_s: (stamps.len() - 1) as f64 / span_s,
        sim_s_per_s: (sim_ns[sim_ns.len() - 1] - sim_ns[0]) as f64 * 1e-9 / span_s,
        wall_s,
        interval_ns,
    }
}

/// One ring beside a mode: `iterations` recorded round trips after the warm-up (0 and 1 for the
/// baseline).
fn ring(
    peer: &PeerProgram,
    placement: Placement,
    warmup: u64,
    iterations: u64,
    run_id: &str,
) -> RingResult {
    TokenRing::new(
        peer.clone(),
        Mechanism::Iox2Semaphore,
        Payload::Sample(SampleKind::Tick),
        RING,
    )
    .placement(placement)
    .warmup(warmup)
    .iterations(iterations)
    .run_id(run_id)
    .run()
    .expect("the raw ring runs")
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The medians of per-round voluntary and involuntary shares.
fn median_per(v: &[PerEvent]) -> (f64, f64) {
    (
        median(v.iter().map(|p| p.voluntary).collect()),
        median(v.iter().map(|p| p.involuntary).collect()),
    )
}

/// A share with two decimals, a rounding of zero written as 0.00 (not -0.00).
fn share(x: f64) -> String {
    let x = if x.abs() < 0.005 { 0.0 } else { x };
    format!("{x:.2}")
}

fn median_switches(v: &[Switches]) -> (f64, f64) {
    (
        median(v.iter().map(|s| s.voluntary as f64).collect()),
        median(v.iter().map(|s| s.involuntary as f64).collect()),
    )
}

fn main() -> ExitCode {
    if let Some(code) = run_as_peer_if_asked() {
        return code;
    }
    // `cargo bench` passes `--bench`; `cargo test --benches` passes nothing we need: run either way.
    bench();
    ExitCode::SUCCESS
}

fn bench() {
    let seconds: f64 = env_or("AEROLOOP_BENCH_SECONDS", 20.0);
    let rounds: usize = env_or("AEROLOOP_BENCH_ROUNDS", 3);
    let peer = PeerProgram::this_binary().expect("the bench's own binary");
    let mut machine = Machine::read();
    let cpu = *machine.affinity.first().expect("an affinity set");
    let modes = [
        Mode {
            name: format!("multi-process, all nodes pinned to CPU {cpu}"),
            network: false,
            fine: false,
            batch: 1,
            args: vec!["--pin-all".into(), cpu.to_string()],
            ring: Some(Placement::OneCore),
        },
        Mode {
            name: "multi-process, unpinned".into(),
            network: false,
            fine: false,
            batch: 1,
            args: vec![],
            ring: Some(Placement::Unpinned),
        },
        Mode {
            name: "in-process (one thread)".into(),
            network: false,
            fine: false,
            batch: 1,
            args: vec!["--in-process".into()],
            ring: None,
        },
        Mode {
            name: format!("  the same, pinned to CPU {cpu}, link models"),
            network: true,
            fine: false,
            batch: 1,
            args: vec!["--pin-all".into(), cpu.to_string()],
            ring: None,
        },
        Mode {
            name: "  the same, in-process, link models".into(),
            network: true,
            fine: false,
            batch: 1,
            args: vec!["--in-process".into()],
            ring: None,
        },
        Mode {
            name: format!("  pinned to CPU {cpu}, base rate ×{FINE}, idle ticks"),
            network: false,
            fine: true,
            batch: 1,
            args: vec!["--pin-all".into(), cpu.to_string()],
            ring: None,
        },
        Mode {
            name: format!("  in-process, base rate ×{FINE}, idle ticks"),
            network: false,
            fine: true,
            batch: 1,
            args: vec!["--in-process".into()],
            ring: None,
        },
        Mode {
            name: format!("  pinned to CPU {cpu}, tick_batch = {BATCH}"),
            network: false,
            fine: false,
            batch: BATCH,
            args: vec!["--pin-all".into(), cpu.to_string()],
            ring: None,
        },
        Mode {
            name: format!("  unpinned, tick_batch = {BATCH}"),
            network: false,
            fine: false,
            batch: BATCH,
            args: vec![],
            ring: None,
        },
    ];

    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("deploy/scalar-ocm.toml"))
        .expect("deploy/scalar-ocm.toml");
    assert!(text.contains("duration_s = 100.0"));
    let dir = Scratch(std::env::temp_dir().join(format!("aeroloop-bench-{}", std::process::id())));
    std::fs::create_dir_all(&dir.0).expect("bench dir");
    assert!(text.contains("base_rate_hz = 1000.0") && text.contains("rate_divider = 10 "));
    assert!(text.contains("watchdog_ms = 5000\n"));
    let scenario = |name: &str, s: f64, network: bool, fine: bool, batch: u32| {
        let path = dir.0.join(name);
        let mut t = text
            .replace("duration_s = 100.0", &format!("duration_s = {s:?}"))
            .replace(
                "watchdog_ms = 5000\n",
                &format!("watchdog_ms = 5000\ntick_batch = {batch}\n"),
            );
        if network {
            t.push_str(LINK_MODELS);
        }
        if fine {
            t = t
                .replace(
                    "base_rate_hz = 1000.0",
                    &format!("base_rate_hz = {}.0", 1000 * FINE),
                )
                .replace("rate_divider = 10 ", &format!("rate_divider = {} ", 10 * FINE))
                .replace(
                    "[nodes.estimator]",
                    &format!(
                        "[nodes.plant]\nrate_divider = {FINE}\n[nodes.actuator]\nrate_divider = {FINE}\n[nodes.estimator]"
                    ),
                );
        }
        std::fs::write(&path, t).expect("write");
        path
    };
    let full = scenario("scalar-ocm.toml", seconds, false, false, 1);
    let full_net = scenario("scalar-ocm-net.toml", seconds, true, false, 1);
    let full_fine = scenario("scalar-ocm-fine.toml", seconds, false, true, 1);
    let full_batch = scenario("scalar-ocm-batch.toml", seconds, false, false, BATCH);
    // One base period: two ticks, everything else a run pays (start-up, join, teardown).
    let brief = scenario("scalar-ocm-brief.toml", 0.001, false, false, 1);
    let brief_net = scenario("scalar-ocm-net-brief.toml", 0.05, true, false, 1);
    let brief_fine = scenario("scalar-ocm-fine-brief.toml", 0.001, false, true, 1);
    let ring_iterations = (seconds * 1000.0).round().max(1.0) as u64;

    let pid = std::process::id() % 10_000_000;
    let mut rows: Vec<Rows> = modes.iter().map(|_| Rows::default()).collect();
    for round in 0..rounds {
        for (i, (mode, row)) in modes.iter().zip(rows.iter_mut()).enumerate() {
            // Every child its own run id: lockstep `l…`, ring `r…`; baseline `b`, measured `m`.
            let (brief, full) = match (mode.network, mode.fine, mode.batch > 1) {
                (true, _, _) => (&brief_net, &full_net),
                (false, true, _) => (&brief_fine, &full_fine),
                // The brief run is two ticks: one batch whatever its width.
                (false, false, true) => (&brief, &full_batch),
                (false, false, false) => (&brief, &full),
            };
            let base = measure(brief, &dir.0, mode, &format!("l{pid}-{round}-{i}b"));
            let run = measure(full, &dir.0, mode, &format!("l{pid}-{round}-{i}m"));
            let wake = per_event(run.switches, run.ticks, base.switches, base.ticks)
                .expect("the run has more ticks than its baseline");
            eprintln!(
                "round {round}: {:<44} {:>9.0} ticks/s, {} + {} switches a tick",
                mode.name,
                run.ticks_per_s,
                share(wake.voluntary),
                share(wake.involuntary)
            );
            if !mode.args.iter().any(|a| a == "--in-process") && wake.voluntary < 1.0 {
                eprintln!(
                    "  warning: fewer than one voluntary switch a tick: the node processes' \
                     switches seem not to be counted"
                );
            }
            row.ticks_per_s.push(run.ticks_per_s);
            row.sim_s_per_s.push(run.sim_s_per_s);
            row.wall_s.push(run.wall_s);
            match &mut row.interval_ns {
                Some(h) => h.add(&run.interval_ns).expect("histograms merge"),
                None => row.interval_ns = Some(run.interval_ns),
            }
            row.wakeups.push(wake);
            row.startup.push(base.switches);

            if let Some(placement) = mode.ring {
                let rb = ring(&peer, placement, 0, 1, &format!("r{pid}-{round}-{i}b"));
                let r = ring(
                    &peer,
                    placement,
                    RING_WARMUP,
                    ring_iterations,
                    &format!("r{pid}-{round}-{i}m"),
                );
                let rw = per_event(r.switches, r.round_trips, rb.switches, rb.round_trips)
                    .expect("the ring has more round trips than its baseline");
                eprintln!(
                    "round {round}: {:<44} ring of {RING} {:>7.1} µs a round, {:.2} + {:.2} switches a round",
                    format!("  raw ring, {}", placement.name()),
                    r.recorder.summary().p50_ns as f64 / 1e3,
                    rw.voluntary,
                    rw.involuntary
                );
                row.ring.add(&r.recorder).expect("histograms merge");
                row.ring_wakeups.push(rw);
                row.ring_startup.push(rb.switches);
            }
        }
        machine.note_load();
    }

    machine.finish();
    let in_process = median(rows[2].ticks_per_s.clone());
    let ticks = (seconds * 1000.0) as u64 + 1;
    println!();
    println!(
        "lockstep throughput, scalar-ocm ({seconds} s simulated = {ticks} ticks at 1 kHz), \
         {rounds} interleaved rounds, medians"
    );
    println!("{}", machine.line());
    println!(
        "{:<44} {:>9} {:>15} {:>10} {:>10} {:>11} {:>10}",
        "mode", "ticks/s", "min..max", "tick p50", "tick p99", "run wall s", "÷ in-proc"
    );
    let tick_p50_ns = |row: &Rows, q: f64| {
        row.interval_ns
            .as_ref()
            .map_or(f64::NAN, |h| h.value_at_quantile(q) as f64)
    };
    for (mode, row) in modes.iter().zip(&rows) {
        let (lo, hi) = row
            .ticks_per_s
            .iter()
            .fold((f64::MAX, 0.0f64), |(a, b), &x| (a.min(x), b.max(x)));
        let med = median(row.ticks_per_s.clone());
        println!(
            "{:<44} {:>9.0} {:>7.0}..{:<7.0} {:>8.1}µs {:>8.1}µs {:>11.2} {:>10.4}",
            mode.name,
            med,
            lo,
            hi,
            tick_p50_ns(row, 0.5) / 1e3,
            tick_p50_ns(row, 0.99) / 1e3,
            median(row.wall_s.clone()),
            med / in_process
        );
    }

    // What the link models cost: each networked mode against its plain twin, same sitting.
    println!();
    for (net, plain) in [(3, 0), (4, 2)] {
        let ratio = median(rows[net].ticks_per_s.clone()) / median(rows[plain].ticks_per_s.clone());
        let slowdown = 1.0 - ratio;
        println!(
            "link models on every link ({}): {:.4} × the throughput without, {:.1} % slower — target under {:.0} %: {}",
            modes[plain].name,
            ratio,
            100.0 * slowdown,
            100.0 * TARGET_NETWORK_SLOWDOWN,
            if slowdown < TARGET_NETWORK_SLOWDOWN { "met" } else { "NOT met" }
        );
    }

    // What idle ticks cost: the same flight at a base rate FINE times finer, against the plain
    // run of the same placement, in simulated seconds per wall second.
    println!();
    for (fine, plain) in [(5, 0), (6, 2)] {
        let (f, p) = (
            median(rows[fine].sim_s_per_s.clone()),
            median(rows[plain].sim_s_per_s.clone()),
        );
        // Per simulated second the fine run has 1000·(FINE − 1) idle ticks more.
        let per_idle_ns = (1.0 / f - 1.0 / p) * 1e9 / (1000.0 * f64::from(FINE - 1));
        println!(
            "base rate ×{FINE}, {} of {FINE} ticks idle ({}): {:.4} × the simulated seconds per wall second of the plain run, {:+.0} ns per idle tick — target: they cost nothing",
            FINE - 1,
            modes[plain].name,
            f / p,
            per_idle_ns
        );
    }

    // What batches of ticks save: the scheduler is woken once per batch instead of per tick.
    println!();
    // A batch's ticks go out together, so the interval between tick stamps is not the period
    // there: the period is 1 / throughput, shown in raw hops of the ring of the same placement.
    for (batched, plain) in [(7, 0), (8, 1)] {
        let (b, p) = (
            median(rows[batched].ticks_per_s.clone()),
            median(rows[plain].ticks_per_s.clone()),
        );
        let ring = rows[plain].ring.summary().p50_ns as f64;
        let hops = |ticks_per_s: f64| in_hops(1e9 / ticks_per_s, ring, RING).unwrap_or(f64::NAN);
        println!(
            "tick_batch = {BATCH} ({}): {:.4} × the throughput of one tick at a time; mean tick {:.1} µs = {:.2} raw hops (one at a time: {:.1} µs = {:.2})",
            modes[plain].name,
            b / p,
            1e6 / b,
            hops(b),
            1e6 / p,
            hops(p)
        );
    }
    println!(
        "  (a batch's ticks are published together: the tick p50 of the batched rows above is the \
         interval between them, not the period)"
    );

    // The bound beside the result.
    let one_core = rows[0].ring.summary().p50_ns as f64;
    println!();
    println!(
        "the bound beside it: a raw ring of {RING} processes (iceoryx2 publish-subscribe of a \
         {}-byte sample + the semaphore event), {ring_iterations} round trips a round after \
         {RING_WARMUP} of warm-up; switches a tick (a round) beyond a baseline run, \
         voluntary + involuntary",
        SampleKind::Tick.size()
    );
    println!(
        "{:<44} {:>9} {:>11} {:>9} {:>12} {:>15} {:>15} {:>15}",
        "mode",
        "tick p50",
        "ring p50",
        "raw hop",
        "tick ÷ hop",
        "wake-ups/tick",
        "ring wake/round",
        "start-up sw"
    );
    for (mode, row) in modes.iter().zip(&rows) {
        let tick = tick_p50_ns(row, 0.5);
        let (round, note) = match mode.ring {
            Some(_) => (row.ring.summary().p50_ns as f64, ""),
            None => (one_core, " (÷ the one-core hop, for scale)"),
        };
        let hops = in_hops(tick, round, RING).unwrap_or(f64::NAN);
        let (wv, wi) = median_per(&row.wakeups);
        let ring_wake = if mode.ring.is_some() {
            let (rv, ri) = median_per(&row.ring_wakeups);
            format!("{} + {}", share(rv), share(ri))
        } else {
            "-".into()
        };
        let (sv, si) = median_switches(&row.startup);
        let verdict = if mode.ring == Some(Placement::OneCore) {
            if hops <= TARGET_HOPS {
                format!(" target ≤ {TARGET_HOPS}: met")
            } else {
                format!(" target ≤ {TARGET_HOPS}: NOT met")
            }
        } else {
            note.to_string()
        };
        println!(
            "{:<44} {:>7.1}µs {:>9.1}µs {:>7.2}µs {:>12.2} {:>15} {:>15} {:>15}{verdict}",
            mode.name,
            tick / 1e3,
            round / 1e3,
            round / RING as f64 / 1e3,
            hops,
            format!("{} + {}", share(wv), share(wi)),
            ring_wake,
            format!("{sv:.0} + {si:.0}"),
        );
    }
    for (mode, row) in modes.iter().zip(&rows) {
        if mode.ring.is_some() {
            let (v, i) = median_switches(&row.ring_startup);
            println!(
                "  ring beside {:<32} start-up and teardown of its baseline: {v:.0} + {i:.0} switches",
                mode.name
            );
        }
    }
}
