//! The command line. Exit codes: 0 success, 1 a run or node failed, 2 bad input (arguments,
//! scenario, log file).
use crate::run::{self, NodeOptions, RunOptions};
use crate::scenario;
use aeroloop_runtime::launcher::SECONDARY_FAILURE_EXIT;
use aeroloop_runtime::log::{export_csv, ExportOptions, Summary};
use aeroloop_runtime::shell::NodeError;
use aeroloop_runtime::transport::RunId;
use aeroloop_schemas::NodeRole;
use clap::{Parser, Subcommand};
use std::path::PathBuf;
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
    Run {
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
    },
    /// Validate a scenario without running it.
    Check {
        /// The scenario file.
        scenario: PathBuf,
    },
    /// One process of a group (started by `aeroloop run`).
    Node {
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
    },
    /// Trim the Stevens & Lewis F-16 and print the trim, its linearisation and modes.
    Trim {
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
    },
    /// Read a log.
    Log {
        #[command(subcommand)]
        command: LogCmd,
    },
}

#[derive(Debug, Subcommand)]
enum LogCmd {
    /// Run metrics: tracking error, control effort, samples per topic, gaps.
    Summary {
        /// The log file.
        log: PathBuf,
        /// JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Export the log as CSV, one file per topic.
    Export {
        /// The log file.
        log: PathBuf,
        /// The output directory.
        #[arg(long)]
        csv: PathBuf,
        /// Add the wall-clock publish/receive columns.
        #[arg(long)]
        wall_clock: bool,
    },
}

/// Exit code for bad input.
const BAD_INPUT: u8 = 2;

fn bad_input(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::from(BAD_INPUT)
}

/// Whether a node stopped because another node failed (exit code
/// [`SECONDARY_FAILURE_EXIT`], so the launcher blames the node that failed first).
fn is_peer_failure(e: &anyhow::Error) -> bool {
    matches!(
        e.downcast_ref::<NodeError>(),
        Some(NodeError::PeerFailed { .. })
    )
}

fn failed(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("error: {msg}");
    ExitCode::FAILURE
}

/// Loads and validates a scenario, then builds its step cores once, so that a config a core
/// refuses (beyond what validation checks) is bad input found before any process starts.
fn load_and_build(
    path: &std::path::Path,
) -> anyhow::Result<aeroloop_runtime::scenario::Loaded<scenario::Scenario>> {
    let loaded = scenario::load(path)?;
    crate::wiring::all_cores(&loaded.value)
        .map_err(|e| anyhow::anyhow!("{}: the blocks cannot be built: {e:#}", path.display()))?;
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
        Cmd::Check { scenario } => match load_and_build(&scenario) {
            Ok(l) => {
                println!(
                    "{}: ok ({} ticks at {} Hz)",
                    scenario.display(),
                    l.value.topology().map(|t| t.last_frame() + 1).unwrap_or(0),
                    l.value.scheduler.base_rate_hz
                );
                ExitCode::SUCCESS
            }
            Err(e) => bad_input(e),
        },
        Cmd::Run {
            scenario,
            in_process,
            log,
            run_id,
            pin_all,
            json,
        } => {
            let loaded = match load_and_build(&scenario) {
                Ok(l) => l,
                Err(e) => return bad_input(e),
            };
            let run_id = match run_id.map(|r| RunId::new(&r)).transpose() {
                Ok(r) => r,
                Err(e) => return bad_input(e),
            };
            if let Some(cpu) = pin_all {
                if let Err(reason) = scenario::check_cpu(cpu) {
                    return bad_input(format!("--pin-all {cpu}: {reason}"));
                }
            }
            let run_id = run_id.unwrap_or_else(RunId::generate);
            let log = log.unwrap_or_else(|| run::default_log_path(&loaded.value, &run_id));
            if let Err(e) = run::prepare_log(&log) {
                return bad_input(format!("--log: {e:#}"));
            }
            let opts = RunOptions {
                in_process,
                log: Some(log),
                run_id: Some(run_id),
                pin_all,
                progress: !json,
            };
            match run::run(&loaded, &opts) {
                Ok(result) => {
                    if json {
                        match Summary::from_path(&result.log)
                            .map_err(anyhow::Error::from)
                            .and_then(|s| Ok(s.to_json()?))
                        {
                            Ok(j) => println!("{j}"),
                            Err(e) => eprintln!("error: summary of {}: {e}", result.log.display()),
                        }
                    } else {
                        print!("{}", run::report(&result));
                    }
                    match &result.group {
                        Some(g) if !g.success() => {
                            let who = g.first_failure.map_or_else(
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
                            );
                            failed(format!("{who}; the log so far is {}", result.log.display()))
                        }
                        _ => ExitCode::SUCCESS,
                    }
                }
                Err(e) => failed(format!("{e:#}")),
            }
        }
        Cmd::Node {
            role,
            run_id,
            scenario,
            log,
            cpu,
        } => {
            let Some(role) = NodeRole::from_name(&role) else {
                return bad_input(format!("unknown node role {role:?}"));
            };
            let run_id = match RunId::new(&run_id) {
                Ok(r) => r,
                Err(e) => return bad_input(e),
            };
            let loaded = match scenario::load(&scenario) {
                Ok(l) => l,
                Err(e) => return bad_input(e),
            };
            match run::node(
                &loaded,
                &NodeOptions {
                    role,
                    run_id,
                    log,
                    cpu,
                },
            ) {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) if is_peer_failure(&e) => {
                    eprintln!("error: aeroloop node {role}: {e:#}");
                    ExitCode::from(SECONDARY_FAILURE_EXIT as u8)
                }
                Err(e) => failed(format!("aeroloop node {role}: {e:#}")),
            }
        }
        Cmd::Trim {
            speed,
            altitude,
            xcg,
            gamma,
            turn_rate,
            pull_up,
            step,
            full,
            json,
        } => {
            let args = crate::trim::TrimArgs {
                speed_ft_s: speed,
                altitude_ft: altitude,
                xcg,
                gamma_deg: gamma,
                turn_rate_rad_s: turn_rate,
                pull_up_rad_s: pull_up,
                step,
            };
            match crate::trim::run(&args) {
                Ok(report) if json => match serde_json::to_string_pretty(&report) {
                    Ok(j) => {
                        println!("{j}");
                        ExitCode::SUCCESS
                    }
                    Err(e) => failed(e),
                },
                Ok(report) => {
                    print!("{}", report.render(full));
                    ExitCode::SUCCESS
                }
                Err(e @ crate::trim::TrimCommandError::BadRequest(_)) => bad_input(e),
                Err(e) => failed(e),
            }
        }
        Cmd::Log {
            command: LogCmd::Summary { log, json },
        } => match Summary::from_path(&log) {
            Ok(s) if json => match s.to_json() {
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
        },
        Cmd::Log {
            command:
                LogCmd::Export {
                    log,
                    csv,
                    wall_clock,
                },
        } => match export_csv(&log, &csv, ExportOptions { wall_clock }) {
            Ok(stats) => {
                for f in &stats.files {
                    println!("{}: {} rows", f.path.display(), f.rows);
                }
                ExitCode::SUCCESS
            }
            Err(e) => bad_input(e),
        },
    }
}
