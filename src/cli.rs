//! The command line. Exit codes: 0 success, 1 a run or node failed, 2 bad input (arguments,
//! scenario, log file).
use crate::run::{self, NodeOptions, RunOptions};
use crate::scenario;
use aeroloop_runtime::log::{export_csv, export_mcap, read_series, ExportOptions, Summary};
use aeroloop_runtime::process::launcher::{GroupOutcome, SECONDARY_FAILURE_EXIT};
use aeroloop_runtime::process::{profile, NodeError, INCARNATION_ENV};
use aeroloop_runtime::transport::RunId;
use aeroloop_schemas::NodeRole;
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// aeroloop: adaptive flight control as a process group over iceoryx2 shared memory.
#[derive(Debug, Parser)]
#[command(name = "aeroloop", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run a scenario: launch the process group in lockstep (or in one thread), then summarise.
    Run(RunArgs),
    /// Validate a scenario without running it.
    Check(CheckArgs),
    /// Show what loading a scenario computed: gains, reference models and poles, P, Γ, the L1
    /// condition, the F-16 trim and linearisation — read back from the cores the run would step.
    Design(DesignArgs),
    /// One process of a group (started by `aeroloop run`).
    Node(NodeArgs),
    /// Trim the Stevens & Lewis F-16 and print the trim, its linearisation and modes.
    Trim(TrimCmdArgs),
    /// Read a log.
    Log {
        #[command(subcommand)]
        command: LogCmd,
    },
    /// Deploy a scenario on a flight computer.
    Deploy {
        #[command(subcommand)]
        command: DeployCmd,
    },
    /// Measure latency: ping-pong and four-hop pipelines over iceoryx2, aeroloop's transport,
    /// sockets and crossbeam, interleaved round by round.
    Bench(BenchArgs),
    /// One participant of a bench measurement (started by `aeroloop bench`).
    #[command(hide = true)]
    BenchPeer(BenchPeerArgs),
    /// Remove what dead runs left in /dev/shm and /tmp/iceoryx2 (a run whose launcher was
    /// killed); runs with a live process or iceoryx2 node are left alone.
    Clean(CleanArgs),
    /// Inject a fault into a running group from outside: a signal to one of its processes
    /// (kill, term, stop, stop:DURATION — SIGSTOP then SIGCONT —, cont), a corruption of a
    /// node's outputs or a link cut; each recorded in the run's log.
    Inject(InjectArgs),
    /// Find the time-delay margin (and the jitter margin) of a scenario's loop by simulation:
    /// a delay added on chosen links, bisected between stable and unstable, on every core.
    Margin(Box<MarginArgs>),
    /// Fly a study of deploy/studies/ — every variant its own process group, several at once —
    /// and write its report: figures, a metrics table, the paper's claims judged.
    Study(StudyArgs),
    /// The runs alive on this machine, with their scenario, log and processes.
    Ps(crate::observe::PsArgs),
    /// Serve a running group to Foxglove over its WebSocket protocol, read-only.
    Live(LiveArgs),
    /// Look at a running group's topics from outside, read-only: list, echo, hz, iox2-config.
    Topic {
        #[command(subcommand)]
        command: crate::observe::TopicCmd,
    },
}

// The arguments of `aeroloop study` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct StudyArgs {
    /// The studies, by number (000 … 004).
    #[arg(required_unless_present = "all")]
    ids: Vec<String>,
    /// Every study in the studies' folder.
    #[arg(long, conflicts_with = "ids")]
    all: bool,
    /// The studies' folder.
    #[arg(long, default_value = "deploy/studies")]
    dir: PathBuf,
    /// The report folder (default runs/study-<id>); with several studies, one folder per study
    /// (study-<id>) under it.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Variants flown at once (default: the machine's cores).
    #[arg(long, value_parser = clap::value_parser!(u16).range(1..=256))]
    jobs: Option<u16>,
    /// Fly every variant for at most this many simulated seconds (the report says so).
    #[arg(long)]
    duration: Option<f64>,
    /// Leave each lockstep variant's processes to the OS scheduler instead of pinning its group
    /// to one core (a core per variant flown at once).
    #[arg(long)]
    no_pin: bool,
}

#[derive(Debug, Subcommand)]
enum DeployCmd {
    /// Write the systemd unit that starts the scenario's process group at boot.
    Systemd(SystemdArgs),
}

// The arguments of `aeroloop deploy systemd` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct SystemdArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// Where to write the unit (default: the current directory).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Fly on wall-clock frames whatever the scenario's `[run] mode` says.
    #[arg(long)]
    realtime: bool,
    /// The aeroloop binary the unit starts (default: this one).
    #[arg(long)]
    binary: Option<PathBuf>,
}

#[derive(Debug, Subcommand)]
enum LogCmd {
    /// Run metrics: tracking error, control effort, samples per topic, gaps.
    Summary(SummaryArgs),
    /// Export the log as CSV (one file per topic) or MCAP (for Foxglove, PlotJuggler).
    Export(ExportArgs),
    /// Draw signals of the log against time into a PNG.
    Plot(PlotArgs),
}

// The arguments of `aeroloop run` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct RunArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// Step the same cores in one thread, without IPC.
    #[arg(long)]
    in_process: bool,
    /// Where to write the log (default runs/<name>-<run id>.alog).
    #[arg(long)]
    log: Option<PathBuf>,
    /// Run id (names the run's shared memory; default generated).
    #[arg(long)]
    run_id: Option<String>,
    /// Pin every node to this CPU (overrides the scenario's [nodes.*] cpu).
    #[arg(long)]
    pin_all: Option<usize>,
    /// Print the summary as JSON instead of tables.
    #[arg(long)]
    json: bool,
    /// Fly on wall-clock frames at the base rate (as `[run] mode = "realtime"`).
    #[arg(long, conflicts_with = "in_process")]
    realtime: bool,
    /// Serve the running group to Foxglove (WebSocket, foxglove.websocket.v1) on this address
    /// (default 127.0.0.1:8765).
    #[arg(long, num_args = 0..=1, default_missing_value = crate::live::DEFAULT_ADDR, conflicts_with = "in_process")]
    live: Option<String>,
}

// The arguments of `aeroloop live` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct LiveArgs {
    /// The run id (`aeroloop ps` lists them).
    run: String,
    /// The address to serve on.
    #[arg(long, default_value = crate::live::DEFAULT_ADDR)]
    addr: String,
    /// Seconds to wait for the run to come alive (when started beside it).
    #[arg(long, default_value_t = 0.0)]
    wait: f64,
}

// The arguments of `aeroloop design` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct DesignArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// JSON instead of text.
    #[arg(long)]
    json: bool,
}

// The arguments of `aeroloop check` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct CheckArgs {
    /// The scenario file.
    scenario: PathBuf,
}

// The arguments of `aeroloop node` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct NodeArgs {
    /// scheduler, plant, estimator, controller, actuator or logger.
    role: String,
    /// The run this node belongs to.
    #[arg(long)]
    run_id: String,
    /// The scenario file.
    #[arg(long)]
    scenario: PathBuf,
    /// The log file (logger only).
    #[arg(long)]
    log: Option<PathBuf>,
    /// Pin to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Real time whatever the scenario's `[run] mode` says.
    #[arg(long)]
    realtime: bool,
    /// The fingerprint of the scenario the run was started with (set by the launcher): a file
    /// that no longer matches it is refused.
    #[arg(long)]
    scenario_crc: Option<String>,
}

// The arguments of `aeroloop trim` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct TrimCmdArgs {
    /// True airspeed, ft/s.
    #[arg(long)]
    speed: f64,
    /// Altitude, ft.
    #[arg(long, default_value_t = 0.0)]
    altitude: f64,
    /// Centre of gravity, fraction of the mean aerodynamic chord.
    #[arg(long, default_value_t = 0.35)]
    xcg: f64,
    /// Flight-path angle, deg.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    gamma: f64,
    /// Coordinated turn at this turn rate, rad/s.
    #[arg(long, allow_negative_numbers = true)]
    turn_rate: Option<f64>,
    /// Steady pull-up at this pitch rate, rad/s.
    #[arg(long, allow_negative_numbers = true)]
    pull_up: Option<f64>,
    /// Relative central-difference step of the linearisation.
    #[arg(long, default_value_t = 1e-5)]
    step: f64,
    /// Also print the 13-state A and B.
    #[arg(long)]
    full: bool,
    /// JSON instead of tables.
    #[arg(long)]
    json: bool,
}

// The arguments of `aeroloop log summary` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct SummaryArgs {
    /// The log file.
    log: PathBuf,
    /// JSON instead of a table.
    #[arg(long)]
    json: bool,
}

// The arguments of `aeroloop log export` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct ExportArgs {
    /// The log file.
    log: PathBuf,
    /// Write one CSV file per topic into this directory.
    #[arg(long, required_unless_present = "mcap")]
    csv: Option<PathBuf>,
    /// Write an MCAP file: a channel per topic and source, JSON messages, log time = simulated time.
    #[arg(long)]
    mcap: Option<PathBuf>,
    /// Add the wall-clock publish/receive columns to the CSV (the MCAP file always has them).
    #[arg(long)]
    wall_clock: bool,
}

// The arguments of `aeroloop log plot` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct PlotArgs {
    /// The log file.
    log: PathBuf,
    /// A signal, TOPIC.FIELD or TOPIC/SOURCE.FIELD (e.g. sensors.phi_rad,
    /// controller_telemetry.e_q_rad_s); the fields are the CSV export's columns. Repeat it.
    #[arg(long = "signal", required = true)]
    signals: Vec<String>,
    /// The PNG to write (default: the log's path with .png).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Every signal in one panel instead of one panel each.
    #[arg(long)]
    overlay: bool,
}

// The arguments of `aeroloop bench` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct BenchArgs {
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Rounds: every cell once per round (default 5; 1 with --quick).
    #[arg(long)]
    rounds: Option<u32>,
    /// Round trips recorded per cell and round, after the warm-up (default 2000; 200 with --quick).
    #[arg(long)]
    iterations: Option<u64>,
    /// The smoke-test size: one round of 200 round trips, the sensors sample and 1 MiB.
    #[arg(long)]
    quick: bool,
    /// The base of every measurement's run id (default generated).
    #[arg(long)]
    run_id: Option<String>,
    /// The scenario whose run is profiled after the mechanisms (per-link hops, sensors →
    /// command, tick jitter, execution times, per-process memory).
    #[arg(long, default_value = "deploy/scalar-ocm.toml")]
    scenario: PathBuf,
    /// Simulated seconds the scenario flies (default 10; 2 with --quick); the first tenth is
    /// left out of the timing figures.
    #[arg(long)]
    scenario_seconds: Option<f64>,
    /// Fly the scenario lockstep instead of in real time.
    #[arg(long)]
    lockstep: bool,
    /// Measure the mechanisms only.
    #[arg(long)]
    no_scenario: bool,
}

// The arguments of `aeroloop clean` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct CleanArgs {
    /// List what would be removed, remove nothing.
    #[arg(long)]
    dry_run: bool,
}

// The arguments of `aeroloop inject` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct InjectArgs {
    /// The run id of the running group (`aeroloop run --run-id`, or the one it printed).
    run: String,
    /// Whom: a node (plant, estimator, controller, actuator, logger, scheduler), `launcher`, a
    /// link TOPIC:CONSUMER (e.g. actuator_command:actuator), a sensor of the plant sensor:NAME or
    /// a surface of the actuator surface:NAME (their names in the scenario).
    node: String,
    /// The fault: kill, term, stop, stop:DURATION (e.g. stop:300ms, stop:1.5s), cont; for a node
    /// that publishes data, corrupt:HOW[:DURATION] (HOW: nan, infinity, out_of_range, stale_seq,
    /// wrong_schema, wrong_frame) or slow:COMPUTE[:DURATION] (e.g. slow:15ms:300ms); for a link
    /// cut:DURATION; for a sensor stuck, bias=VALUE or noise=FACTOR, for a surface jam,
    /// loss=FACTOR or hard_over=max|min, each [:DURATION]. Without a duration: to the end of
    /// the run.
    fault: String,
}

// The arguments of `aeroloop margin` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
struct MarginArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// A link the delay is added on, TOPIC:CONSUMER (repeat for several loops).
    #[arg(long = "link", default_value = "actuator_command:actuator")]
    links: Vec<String>,
    /// Put the delay into these channels of the (one) link, each its own loop — a surface's
    /// command, a measurement (comma-separated indices; default: the whole sample).
    #[arg(long, value_delimiter = ',')]
    channels: Vec<usize>,
    /// How the loops are broken: single, pairs, all (comma-separated).
    #[arg(
        long = "break",
        value_delimiter = ',',
        default_value = "single,pairs,all"
    )]
    breaking: Vec<String>,
    /// The signal the criterion watches: a topic (sensors, estimate, actuator_command,
    /// surface_positions: the largest magnitude of its values) or controller_telemetry.e /
    /// .x_m / .theta_norm / .u_ad_norm, optionally one element, e.g. sensors[1].
    #[arg(long, default_value = "sensors")]
    signal: String,
    /// The length of each of the two windows at the end of the run, s (default: a quarter of
    /// the run).
    #[arg(long)]
    window: Option<f64>,
    /// Unstable when the last window's peak exceeds this times the window's before.
    #[arg(long, default_value_t = 1.05)]
    growth: f64,
    /// A last-window peak at or below this is stable whatever the ratio.
    #[arg(long, default_value_t = 1e-9)]
    floor: f64,
    /// A last-window peak above this is unstable whatever the ratio (a bounded limit cycle).
    #[arg(long)]
    ceiling: Option<f64>,
    /// Do not count a tripped adaptive law (adaptation switched off) as unstable.
    #[arg(long)]
    allow_adaptation_off: bool,
    /// The largest delay tried, s (default: a quarter of the run, at most 1 s).
    #[arg(long)]
    max_delay: Option<f64>,
    /// Also find the jitter margin: the largest uniform random delay on top of this nominal
    /// delay, s.
    #[arg(long)]
    jitter: Option<f64>,
    /// Trials flown at once (default: the cores this process may run on).
    #[arg(long)]
    jobs: Option<usize>,
    /// Skip the process-group run that confirms each margin.
    #[arg(long)]
    no_confirm: bool,
    /// Where trials and confirmations are written (default runs/margin-<name>-<run id>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Keep every trial's scenario and log.
    #[arg(long)]
    keep_trials: bool,
    /// Also write the report as JSON to this file.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Also write the table as CSV to this file.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// The base of every trial's run id (default generated).
    #[arg(long)]
    run_id: Option<String>,
    /// Change the scenario before the search: KEY=VALUE, a dotted key and a TOML value (e.g.
    /// controller.l1.gamma=1e4; estimator.ident[0].na=1 for a table of an array); repeatable.
    #[arg(long = "set")]
    set: Vec<String>,
    /// Remove a key of the scenario before the search (e.g. controller.l1.lipschitz); repeatable.
    #[arg(long = "unset")]
    unset: Vec<String>,
}

// The arguments of `aeroloop bench-peer`, handed unparsed to the bench engine's peer.
#[derive(Debug, Args)]
struct BenchPeerArgs {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
    args: Vec<String>,
}

/// Exit code for bad input.
const BAD_INPUT: u8 = 2;

pub(crate) fn bad_input(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(BAD_INPUT)
}

/// Whether a node stopped because another node failed (exit code
/// [`SECONDARY_FAILURE_EXIT`], so the launcher blames the node that failed first).
fn is_peer_failure(e: &anyhow::Error) -> bool {
    matches!(
        e.downcast_ref::<NodeError>(),
        Some(NodeError::PeerFailed { .. } | NodeError::DeclaredFailed { .. })
    )
}

pub(crate) fn failed(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::FAILURE
}

/// Loads and validates a scenario, then builds its step cores once, so that a config a core
/// refuses (beyond what validation checks) is bad input found before any process starts; and
/// tries the nodes' real-time profiles: what cannot be granted is refused when the scenario
/// requires real time, and warned about (one line) otherwise.
fn load_and_build(
    path: &std::path::Path,
) -> anyhow::Result<aeroloop_runtime::scenario::Loaded<scenario::Scenario>> {
    let loaded = scenario::load(path)?;
    crate::wiring::all_cores(&loaded.value)
        .and_then(|_| crate::wiring::slower_cores(&loaded.value))
        .map_err(|e| anyhow::anyhow!("{}: the blocks cannot be built: {e:#}", path.display()))?;
    let denied = profile::probe(&loaded.value.profiles());
    if !denied.is_empty() {
        if loaded.value.run.require_realtime {
            anyhow::bail!(
                "{}: run.require_realtime: the real-time profile cannot be granted: {}",
                path.display(),
                denied.join("; ")
            );
        }
        eprintln!(
            "warning: real-time profile not granted, running without it: {}",
            denied.join("; ")
        );
    }
    Ok(loaded)
}

/// Parses the arguments and runs the command.
#[must_use]
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(BAD_INPUT)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    match cli.command {
        Cmd::Check(args) => check(&args),
        Cmd::Run(args) => run_scenario(args),
        Cmd::Node(args) => node(args),
        Cmd::Trim(args) => trim(&args),
        Cmd::Log {
            command: LogCmd::Summary(args),
        } => log_summary(&args),
        Cmd::Log {
            command: LogCmd::Export(args),
        } => log_export(&args),
        Cmd::Log {
            command: LogCmd::Plot(args),
        } => log_plot(&args),
        Cmd::Deploy {
            command: DeployCmd::Systemd(args),
        } => deploy_systemd(&args),
        Cmd::Bench(args) => bench(&args),
        Cmd::BenchPeer(args) => bench_peer(&args),
        Cmd::Margin(args) => margin(&args),
        Cmd::Clean(args) => clean(&args),
        Cmd::Ps(args) => crate::observe::ps(&args),
        Cmd::Design(args) => design(&args),
        Cmd::Study(args) => study(&args),
        Cmd::Live(args) => live(&args),
        Cmd::Topic { command } => crate::observe::topic(&command),
        Cmd::Inject(args) => inject(&args),
    }
}

/// `aeroloop deploy systemd`: writes the scenario's unit.
fn deploy_systemd(args: &SystemdArgs) -> ExitCode {
    let loaded = match load_and_build(&args.scenario) {
        Ok(l) => l,
        Err(e) => return bad_input(e),
    };
    let absolute = |p: &std::path::Path, what: &str| {
        std::fs::canonicalize(p).map_err(|e| format!("{what} {}: {e}", p.display()))
    };
    let scenario = match absolute(&args.scenario, "the scenario") {
        Ok(p) => p,
        Err(e) => return bad_input(e),
    };
    let binary = match args.binary.clone().map_or_else(
        || std::env::current_exe().map_err(|e| format!("locating the aeroloop binary: {e}")),
        |b| absolute(&b, "--binary"),
    ) {
        Ok(p) => p,
        Err(e) => return bad_input(e),
    };
    let opts = crate::deploy::UnitOptions {
        binary,
        scenario,
        realtime: args.realtime,
    };
    let dir = args.out.clone().unwrap_or_else(|| PathBuf::from("."));
    let path = dir.join(crate::deploy::unit_name(&loaded.value.run.name));
    match std::fs::create_dir_all(&dir)
        .and_then(|()| std::fs::write(&path, crate::deploy::unit(&loaded, &opts)))
    {
        Ok(()) => {
            println!("{}", path.display());
            ExitCode::SUCCESS
        }
        Err(e) => bad_input(format!("--out: writing {}: {e}", path.display())),
    }
}

/// `aeroloop check`: validates a scenario and builds its cores, starting nothing.
fn check(args: &CheckArgs) -> ExitCode {
    match load_and_build(&args.scenario) {
        Ok(l) => {
            println!(
                "{}: ok ({} ticks at {} Hz)",
                args.scenario.display(),
                l.value.topology().map(|t| t.last_frame() + 1).unwrap_or(0),
                l.value.scheduler.base_rate_hz
            );
            ExitCode::SUCCESS
        }
        Err(e) => bad_input(e),
    }
}

/// `aeroloop design`: what loading the scenario computed.
fn design(args: &DesignArgs) -> ExitCode {
    let loaded = match load_and_build(&args.scenario) {
        Ok(l) => l,
        Err(e) => return bad_input(e),
    };
    match crate::design::design(&loaded.value) {
        Ok(d) if args.json => match serde_json::to_string_pretty(&d) {
            Ok(j) => {
                println!("{j}");
                ExitCode::SUCCESS
            }
            Err(e) => failed(e),
        },
        Ok(d) => {
            print!("{}", d.render());
            ExitCode::SUCCESS
        }
        Err(e) => failed(format!("{e:#}")),
    }
}

/// `aeroloop study`: flies each study asked for and writes its report; exit 1 when a variant
/// failed or a claim was not judged as its manifest expects, 2 on bad input.
fn study(args: &StudyArgs) -> ExitCode {
    use crate::study;
    if let Some(d) = args.duration.filter(|d| !d.is_finite() || *d <= 0.0) {
        return bad_input(format!("--duration {d}: give a positive number of seconds"));
    }
    let ids = if args.all {
        match study::study_ids(&args.dir) {
            Ok(ids) if !ids.is_empty() => ids,
            Ok(_) => {
                return bad_input(format!(
                    "{}: no study.toml in any folder",
                    args.dir.display()
                ))
            }
            Err(e) => return bad_input(e),
        }
    } else {
        args.ids.clone()
    };
    // Every manifest is checked before anything flies.
    let mut manifests = Vec::new();
    for id in &ids {
        match study::load(&args.dir, id) {
            Ok(m) => manifests.push(m),
            Err(e) => return bad_input(e),
        }
    }
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return failed(format!("cannot find the aeroloop binary: {e}")),
    };
    let jobs = args.jobs.map_or_else(
        || std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get),
        usize::from,
    );
    let command = std::iter::once("aeroloop".to_string())
        .chain(std::env::args().skip(1))
        .collect::<Vec<_>>()
        .join(" ");
    let mut all_well = true;
    for m in &manifests {
        let out = match (&args.out, manifests.len()) {
            (Some(o), 1) => o.clone(),
            (Some(o), _) => o.join(format!("study-{}", m.id)),
            (None, _) => PathBuf::from("runs").join(format!("study-{}", m.id)),
        };
        let opts = study::StudyOptions {
            out,
            jobs,
            duration_s: args.duration,
            exe: exe.clone(),
            command: command.clone(),
            progress: std::io::IsTerminal::is_terminal(&std::io::stderr()),
            pin: !args.no_pin,
        };
        let started = std::time::Instant::now();
        let prepared = match study::prepare(m, &opts) {
            Ok(p) => p,
            Err(e @ study::StudyError::Output { .. }) => return failed(e),
            Err(e) => return bad_input(e),
        };
        let margins = match study::margins::prepare(m, &opts) {
            Ok(p) => p,
            Err(e) => return bad_input(e),
        };
        eprintln!(
            "study {}: {} variants, {} at once, then {} margins, report in {}",
            m.id,
            prepared.len(),
            jobs.min(prepared.len()),
            margins.len(),
            opts.out.display()
        );
        let flown = study::fly(&m.id, &prepared, &opts);
        let measured = study::margins::measure(&m.id, &margins, &opts);
        let report = match study::report::write(m, &flown, &measured, &opts, started) {
            Ok(r) => r,
            Err(e) => return failed(e),
        };
        println!("study {} — {}", report.id, report.title);
        for c in &report.claims {
            let mark = if c.as_expected() { "ok " } else { "!! " };
            println!("  {mark}{:?}: {} — {}", c.verdict, c.says, c.evidence);
        }
        let failures = report
            .variants
            .iter()
            .filter(|v| v.failed.is_some())
            .count()
            + report.margins.iter().filter(|x| x.failed.is_some()).count();
        let unexpected = report.claims.iter().filter(|c| !c.as_expected()).count();
        println!(
            "  {} variants and {} margins ({failures} failed), {} claims ({unexpected} not as expected), {} figures; {:.1} s wall, {:.1} s of variants; {}",
            report.variants.len(),
            report.margins.len(),
            report.claims.len(),
            report.figures.iter().filter(|f| f.failed.is_none()).count(),
            report.wall_s,
            report.variants_wall_s,
            opts.out.join("report.md").display()
        );
        all_well &= failures == 0 && unexpected == 0;
    }
    if all_well {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// `aeroloop run`: checks everything it was given, runs the scenario, prints the report.
fn run_scenario(args: RunArgs) -> ExitCode {
    let loaded = match load_and_build(&args.scenario) {
        Ok(l) => l,
        Err(e) => return bad_input(e),
    };
    let run_id = match args.run_id.map(|r| RunId::new(&r)).transpose() {
        Ok(r) => r,
        Err(e) => return bad_input(e),
    };
    if let Some(cpu) = args.pin_all {
        if let Err(reason) = scenario::check_cpu(cpu) {
            return bad_input(format!("--pin-all {cpu}: {reason}"));
        }
    }
    let run_id = run_id.unwrap_or_else(RunId::generate);
    let log = args
        .log
        .unwrap_or_else(|| run::default_log_path(&loaded.value, &run_id));
    if let Err(e) = run::prepare_log(&log) {
        return bad_input(format!("--log: {e:#}"));
    }
    if args.in_process {
        if let Some(why) = run::in_process_refusal(&loaded.value) {
            return bad_input(format!("{}: {why}", args.scenario.display()));
        }
    }
    if !args.in_process {
        // What a killed launcher left is removed before this run adds its own.
        for s in aeroloop_runtime::process::sweep::sweep(RUN_SWEEP_MIN_AGE, false) {
            if s.removed() {
                eprintln!("aeroloop: {}", swept_line(&s));
            }
        }
    }
    // The live view: a process of its own beside the group, which ends with the run.
    let mut live_view = match &args.live {
        Some(addr) => {
            let exe = match std::env::current_exe() {
                Ok(e) => e,
                Err(e) => return failed(format!("locating the aeroloop binary: {e}")),
            };
            match std::process::Command::new(exe)
                .args(["live", run_id.as_str(), "--addr", addr, "--wait", "30"])
                .stdin(std::process::Stdio::null())
                .spawn()
            {
                Ok(child) => Some(child),
                Err(e) => return failed(format!("starting the live view: {e}")),
            }
        }
        None => None,
    };
    let opts = RunOptions {
        in_process: args.in_process,
        log: Some(log),
        run_id: Some(run_id),
        pin_all: args.pin_all,
        progress: !args.json,
        realtime: args.realtime,
    };
    let result = run::run(&loaded, &opts);
    if let Some(child) = live_view.as_mut() {
        // It ends by itself once no process of the run is left; this bounds the wait.
        if !exited_within(child, std::time::Duration::from_secs(2)) {
            // Told to stop, it closes its viewers and says what it sent.
            if let Ok(pid) = libc::pid_t::try_from(child.id()) {
                // SAFETY: a signal to our own child, which has not been reaped yet.
                unsafe {
                    libc::kill(pid, libc::SIGTERM);
                }
            }
            if !exited_within(child, std::time::Duration::from_secs(1)) {
                let _ = child.kill();
            }
        }
        let _ = child.wait();
    }
    match result {
        Ok(result) => {
            if args.json {
                match run::report_json(&result) {
                    Ok(j) => println!("{j}"),
                    Err(e) => eprintln!("error: summary of {}: {e}", result.log.display()),
                }
            } else {
                print!("{}", run::report(&result));
            }
            match &result.group {
                Some(g) if !g.success() => failed(format!(
                    "{}; the log so far is {}",
                    blame(g),
                    result.log.display()
                )),
                _ => ExitCode::SUCCESS,
            }
        }
        Err(e) => failed(format!("{e:#}")),
    }
}

/// Whether `child` has exited (or cannot be waited for) within `patience`.
fn exited_within(child: &mut std::process::Child, patience: std::time::Duration) -> bool {
    let deadline = std::time::Instant::now() + patience;
    loop {
        if !matches!(child.try_wait(), Ok(None)) {
            return true;
        }
        if std::time::Instant::now() >= deadline {
            return false;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// `aeroloop live`: a running group served to Foxglove.
fn live(args: &LiveArgs) -> ExitCode {
    let Ok(wait) = std::time::Duration::try_from_secs_f64(args.wait) else {
        return bad_input(format!("--wait {}: give seconds, 0 or more", args.wait));
    };
    let served = crate::live::serve(&args.run, &args.addr, wait, |at| {
        eprintln!("aeroloop: live view of run {} on ws://{at} (Foxglove: open a connection, Foxglove WebSocket)", args.run)
    });
    match served {
        Ok(s) => {
            eprintln!(
                "aeroloop: live view ended: {} viewer(s), {} messages sent, {} dropped (a viewer slower than the run)",
                s.viewers, s.sent, s.dropped
            );
            ExitCode::SUCCESS
        }
        Err(crate::live::LiveError::Observe(
            e @ aeroloop_runtime::process::observer::ObserveError::Transport(_),
        )) => failed(format!("{:#}", anyhow::Error::new(e))),
        Err(e @ crate::live::LiveError::Signals(_)) => failed(e),
        Err(e) => bad_input(e),
    }
}

/// Who a failed group run is blamed on, as the report says it.
fn blame(g: &GroupOutcome) -> String {
    g.first_failure.map_or_else(
        || "the launcher was interrupted".to_string(),
        |r| {
            let exit = g
                .nodes
                .iter()
                .find(|n| n.role == r)
                .map(|n| n.exit.to_string())
                .unwrap_or_default();
            format!("node {r} failed ({exit})")
        },
    )
}

/// `aeroloop node`: one process of a group, as the launcher starts it.
fn node(args: NodeArgs) -> ExitCode {
    let Some(role) = NodeRole::from_name(&args.role) else {
        return bad_input(format!("unknown node role {:?}", args.role));
    };
    let run_id = match RunId::new(&args.run_id) {
        Ok(r) => r,
        Err(e) => return bad_input(e),
    };
    let loaded = match scenario::load(&args.scenario) {
        Ok(l) => l,
        Err(e) => return bad_input(e),
    };
    if let Some(expected) = &args.scenario_crc {
        let found = run::scenario_crc(&loaded.text);
        if &found != expected {
            return bad_input(format!(
                "aeroloop node {role}: {}: the scenario changed since the run started (fingerprint {found}, the run's {expected}): every node must fly the file the run was started with",
                args.scenario.display()
            ));
        }
    }
    // Set by the launcher on a restarted node only.
    let incarnation = match std::env::var(INCARNATION_ENV) {
        Err(_) => 0,
        Ok(v) => match v.parse::<u32>() {
            Ok(n) => n,
            Err(_) => {
                return bad_input(format!(
                    "aeroloop node {role}: {INCARNATION_ENV} = {v:?} is not a restart count"
                ))
            }
        },
    };
    let opts = NodeOptions {
        role,
        run_id,
        log: args.log,
        cpu: args.cpu,
        realtime: args.realtime,
        incarnation,
    };
    match run::node(&loaded, &opts) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if is_peer_failure(&e) => {
            eprintln!("error: aeroloop node {role}: {e:#}");
            ExitCode::from(SECONDARY_FAILURE_EXIT as u8)
        }
        Err(e) => failed(format!("aeroloop node {role}: {e:#}")),
    }
}

/// `aeroloop trim`: trims the F-16 and prints the trim, its linearisation and modes.
fn trim(args: &TrimCmdArgs) -> ExitCode {
    let request = crate::trim::TrimArgs {
        speed_ft_s: args.speed,
        altitude_ft: args.altitude,
        xcg: args.xcg,
        gamma_deg: args.gamma,
        turn_rate_rad_s: args.turn_rate,
        pull_up_rad_s: args.pull_up,
        step: args.step,
    };
    match crate::trim::run(&request) {
        Ok(report) if args.json => match serde_json::to_string_pretty(&report) {
            Ok(j) => {
                println!("{j}");
                ExitCode::SUCCESS
            }
            Err(e) => failed(e),
        },
        Ok(report) => {
            print!("{}", report.render(args.full));
            ExitCode::SUCCESS
        }
        Err(e @ crate::trim::TrimCommandError::BadRequest(_)) => bad_input(e),
        Err(e) => failed(e),
    }
}

/// `aeroloop log summary`: the run metrics of a log.
fn log_summary(args: &SummaryArgs) -> ExitCode {
    match Summary::from_path(&args.log) {
        Ok(s) if args.json => match s.to_json() {
            Ok(j) => {
                println!("{j}");
                ExitCode::SUCCESS
            }
            Err(e) => failed(e),
        },
        Ok(s) => {
            print!("{}", s.render_table());
            ExitCode::SUCCESS
        }
        Err(e) => bad_input(e),
    }
}

/// `aeroloop log export`: one CSV file per topic, an MCAP file, or both.
fn log_export(args: &ExportArgs) -> ExitCode {
    if let Some(dir) = &args.csv {
        let opts = ExportOptions {
            wall_clock: args.wall_clock,
        };
        match export_csv(&args.log, dir, opts) {
            Ok(stats) => {
                for f in &stats.files {
                    println!("{}: {} rows", f.path.display(), f.rows);
                }
            }
            Err(e) => return bad_input(e),
        }
    }
    if let Some(file) = &args.mcap {
        if let Err(e) = not_the_log(file, &args.log, "--mcap") {
            return bad_input(e);
        }
        match export_mcap(&args.log, file) {
            Ok(stats) => {
                let messages: u64 = stats.channels.iter().map(|c| c.messages).sum();
                println!(
                    "{}: {messages} messages on {} channels",
                    stats.path.display(),
                    stats.channels.len()
                );
            }
            Err(e) => return bad_input(e),
        }
    }
    ExitCode::SUCCESS
}

/// Refuses an output that is the log being read (writing it would destroy what is read).
fn not_the_log(out: &Path, log: &Path, flag: &str) -> Result<(), String> {
    let same = match (std::fs::canonicalize(out), std::fs::canonicalize(log)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        Err(format!(
            "{flag} {}: that is the log being read; choose another file",
            out.display()
        ))
    } else {
        Ok(())
    }
}

/// `aeroloop log plot`: signals of a log against simulated time, into a PNG.
fn log_plot(args: &PlotArgs) -> ExitCode {
    let series = match read_series(&args.log, &args.signals) {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| args.log.with_extension("png"));
    if let Err(e) = not_the_log(&out, &args.log, "--out") {
        return bad_input(e);
    }
    let title = args.log.display().to_string();
    let panels = if args.overlay {
        vec![crate::plot::Panel::overlaid(
            &args.signals.join(", "),
            series,
        )]
    } else {
        crate::plot::Panel::one_per_series(series)
    };
    match crate::plot::draw(&out, &title, &panels) {
        Ok(()) => {
            let points: usize = panels
                .iter()
                .flat_map(|p| p.series.iter())
                .map(|s| s.points.len())
                .sum();
            println!(
                "{}: {} signals, {points} points",
                out.display(),
                args.signals.len()
            );
            ExitCode::SUCCESS
        }
        Err(e @ crate::plot::PlotError::Font) => failed(e),
        Err(e) => bad_input(e),
    }
}

/// `aeroloop bench`: the latency bench; the table on stdout, progress on stderr, JSON on request.
fn bench(args: &BenchArgs) -> ExitCode {
    use aeroloop_bench::scenario::{ScenarioBench, ScenarioBenchError};
    use aeroloop_bench::{Bench, BenchError, PeerProgram};
    let peer_exe = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => return failed(format!("locating the aeroloop binary: {e}")),
    };
    let peer = match PeerProgram::this_binary() {
        Ok(p) => p,
        Err(e) => return failed(e),
    };
    if let Some(path) = &args.json {
        if let Err(e) = std::fs::write(path, "") {
            return bad_input(format!("--json {}: {e}", path.display()));
        }
    }
    let mut bench = Bench::new(peer);
    if args.quick {
        bench = bench.quick();
    }
    if let Some(n) = args.rounds {
        bench = bench.rounds(n);
    }
    if let Some(n) = args.iterations {
        bench = bench.iterations(n);
    }
    if let Some(id) = &args.run_id {
        bench = bench.run_base(id);
    }
    let seconds = args
        .scenario_seconds
        .unwrap_or(if args.quick { 2.0 } else { 10.0 });
    let base = args
        .run_id
        .clone()
        .unwrap_or_else(|| format!("b{}", std::process::id() % 10_000_000));
    let scenario = ScenarioBench::new(&peer_exe, &args.scenario, &format!("{base}-scenario"))
        .seconds(seconds)
        .warmup_s(seconds / 10.0)
        .realtime(!args.lockstep);
    if !args.no_scenario {
        // Refused before anything is measured.
        if let Err(e) = scenario.check() {
            return bad_input(e);
        }
    }
    let report = match bench.run(|line| eprintln!("{line}")) {
        Ok(r) => r,
        Err(e @ BenchError::Config(_)) => return bad_input(e),
        Err(e) => return failed(format!("{:#}", anyhow::Error::from(e))),
    };
    print!("{}", report.render());
    let profile = if args.no_scenario {
        None
    } else {
        eprintln!(
            "profiling {} ({} s, {})",
            args.scenario.display(),
            seconds,
            if args.lockstep {
                "lockstep"
            } else {
                "real time"
            }
        );
        match scenario.run() {
            Ok(p) => {
                print!("{}", p.render());
                Some(p)
            }
            Err(e @ ScenarioBenchError::Scenario { .. }) => return bad_input(e),
            Err(e) => return failed(format!("{:#}", anyhow::Error::from(e))),
        }
    };
    if let Some(path) = &args.json {
        let written = report
            .to_json()
            .map_err(anyhow::Error::from)
            .and_then(|j| {
                let mut value: serde_json::Value = serde_json::from_str(&j)?;
                if let (Some(obj), Some(p)) = (value.as_object_mut(), &profile) {
                    obj.insert("scenario".into(), serde_json::to_value(p)?);
                }
                Ok(serde_json::to_string_pretty(&value)?)
            })
            .and_then(|j| Ok(std::fs::write(path, j)?));
        if let Err(e) = written {
            return failed(format!("--json {}: {e:#}", path.display()));
        }
    }
    if report.any_failed() {
        failed("a measurement failed (see the table)")
    } else {
        ExitCode::SUCCESS
    }
}

/// `aeroloop bench-peer`: one participant of a bench measurement, as the engine starts it.
fn bench_peer(args: &BenchPeerArgs) -> ExitCode {
    match aeroloop_bench::peer_main(&args.args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e @ aeroloop_bench::PeerError::Args(_)) => bad_input(e),
        Err(e) => failed(format!("{:#}", anyhow::Error::from(e))),
    }
}

/// `aeroloop margin`: the margin table of a scenario.
fn margin(args: &MarginArgs) -> ExitCode {
    use crate::margin::{self, Breaking, MarginError, MarginOptions};
    let loaded = match load_and_build(&args.scenario) {
        Ok(l) => l,
        Err(e) => return bad_input(e),
    };
    let links: Vec<margin::trial::LinkRef> = match args
        .links
        .iter()
        .map(|l| l.parse())
        .collect::<Result<Vec<_>, _>>()
    {
        Ok(l) => l,
        Err(e) => return bad_input(e),
    };
    let loops: Vec<margin::trial::Loop> = if args.channels.is_empty() {
        links
            .iter()
            .map(|l| margin::trial::Loop {
                link: *l,
                channel: None,
            })
            .collect()
    } else if let [link] = links.as_slice() {
        args.channels
            .iter()
            .map(|c| margin::trial::Loop {
                link: *link,
                channel: Some(*c),
            })
            .collect()
    } else {
        return bad_input("--channels: the channels of one --link; give exactly one");
    };
    let breaking = match args
        .breaking
        .iter()
        .map(|b| b.parse::<Breaking>())
        .collect::<Result<Vec<_>, _>>()
    {
        Ok(b) => b,
        Err(e) => return bad_input(e),
    };
    let signal = match args.signal.parse() {
        Ok(s) => s,
        Err(e) => return bad_input(e),
    };
    for (name, v) in [
        ("--growth", args.growth),
        ("--floor", args.floor),
        ("--ceiling", args.ceiling.unwrap_or(0.0)),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return bad_input(format!("{name} {v}: must be finite and >= 0"));
        }
    }
    if args.jobs == Some(0) {
        return bad_input("--jobs 0: at least one");
    }
    let run_base = match args.run_id.as_deref().map(RunId::new).transpose() {
        Ok(r) => r,
        Err(e) => return bad_input(format!("--run-id: {e}")),
    };
    let mut overrides = Vec::new();
    for s in &args.set {
        match margin::trial::Override::set(s) {
            Ok(o) => overrides.push(o),
            Err(e) => return bad_input(e),
        }
    }
    overrides.extend(args.unset.iter().map(|k| margin::trial::Override::unset(k)));
    let duration = loaded.value.run.duration_s;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let work_dir = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(format!(
            "margin-{}-{}",
            loaded.value.run.name,
            RunId::generate()
        ))
    });
    let opts = MarginOptions {
        loops,
        breaking,
        criterion: margin::criterion::Criterion {
            signal,
            window_s: args.window.unwrap_or(duration / 4.0),
            growth: args.growth,
            floor: args.floor,
            ceiling: args.ceiling,
            adaptation_off_is_unstable: !args.allow_adaptation_off,
        },
        max_delay_s: args.max_delay.unwrap_or((duration / 4.0).min(1.0)),
        jitter_nominal_s: args.jitter,
        jobs,
        confirm: !args.no_confirm,
        work_dir,
        keep_trials: args.keep_trials,
        progress: true,
        run_base,
        overrides,
    };
    let report = match margin::find(&args.scenario, &opts) {
        Ok(r) => r,
        Err(e @ MarginError::Options(_)) => return bad_input(e),
        Err(e) => return failed(format!("{:#}", anyhow::Error::from(e))),
    };
    print!("{}", margin::table(&report));
    if let Some(path) = &args.json {
        let written = serde_json::to_string_pretty(&report)
            .map_err(|e| e.to_string())
            .and_then(|j| std::fs::write(path, j + "\n").map_err(|e| e.to_string()));
        if let Err(e) = written {
            return failed(format!("--json {}: {e}", path.display()));
        }
    }
    if let Some(path) = &args.csv {
        if let Err(e) = std::fs::write(path, margin::csv(&report)) {
            return failed(format!("--csv {}: {e}", path.display()));
        }
    }
    let unconfirmed = report.rows.iter().any(|r| {
        r.confirmation
            .as_ref()
            .is_some_and(|c| !c.verdict.stable || !c.identical_to_in_process)
    });
    if unconfirmed {
        return failed("a margin was not confirmed by its process-group run (see the table)");
    }
    ExitCode::SUCCESS
}

/// How recently a run's files may have changed for `aeroloop clean` to take it as dead.
const CLEAN_MIN_AGE: std::time::Duration = std::time::Duration::from_secs(5);
/// The same for the sweep every `aeroloop run` does before it starts: long enough that a run
/// starting beside it (files before processes) is never taken.
const RUN_SWEEP_MIN_AGE: std::time::Duration = std::time::Duration::from_secs(60);

/// One line of what the sweep did with a run.
fn swept_line(s: &aeroloop_runtime::process::sweep::Swept) -> String {
    use aeroloop_runtime::process::sweep::SweepOutcome;
    match &s.outcome {
        SweepOutcome::Removed(r) => format!(
            "removed run {}: {} shared-memory file(s), {} dead iceoryx2 node(s){}",
            s.run,
            r.shm_files,
            r.dead_nodes,
            if r.root_dir_removed {
                ", its root directory"
            } else {
                ""
            }
        ),
        SweepOutcome::WouldRemove(paths) => format!(
            "would remove run {}: {}",
            s.run,
            paths
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
        SweepOutcome::Alive(pids) => format!("kept run {}: alive (pids {pids:?})", s.run),
        SweepOutcome::LiveNode => format!("kept run {}: an iceoryx2 node of it is alive", s.run),
        SweepOutcome::Recent(age) => format!(
            "kept run {}: changed {:.1} s ago (starting?)",
            s.run,
            age.as_secs_f64()
        ),
    }
}

/// `aeroloop inject`: a fault into a running group; exit 2 for a run, node or fault that is not
/// one (or one the scheduler would not do), 1 when the signal fails.
fn inject(args: &InjectArgs) -> ExitCode {
    use aeroloop_runtime::process::inject::{inject, Injection, Target};
    let run = match RunId::new(&args.run) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: run id `{}`: {e}", args.run);
            return ExitCode::from(2);
        }
    };
    let target = match args.node.parse::<Target>() {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let fault = match args.fault.parse::<Injection>() {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match inject(&run, target, fault) {
        Ok(done) => {
            // The monotonic stamps are the clock of the log's wall-clock records.
            let cont = done
                .continued_ns
                .map(|c| format!(", SIGCONT at monotonic {c} ns"))
                .unwrap_or_default();
            let pid = done
                .pid
                .map_or_else(|| "by its scheduler".to_string(), |p| format!("pid {p}"));
            let recorded = match &done.recorded {
                Ok(k) => format!("recorded in the log at frame {k}"),
                Err(why) => format!("not recorded in the log: {why}"),
            };
            println!(
                "injected {} into {target} of run {run} ({pid}) at monotonic {} ns{cont}; {recorded}",
                args.fault, done.sent_ns
            );
            ExitCode::SUCCESS
        }
        Err(e @ aeroloop_runtime::process::inject::InjectError::Signal { .. }) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(2)
        }
    }
}

/// `aeroloop clean`: removes what dead runs left behind.
fn clean(args: &CleanArgs) -> ExitCode {
    let swept = aeroloop_runtime::process::sweep::sweep(CLEAN_MIN_AGE, args.dry_run);
    if swept.is_empty() {
        println!("nothing to clean: no aeroloop run has resources on this machine");
    }
    for s in &swept {
        println!("{}", swept_line(s));
    }
    ExitCode::SUCCESS
}
