//! The commands that run things: `aeroloop run` (multi-process or in-process) and
//! `aeroloop node` (one process of a group, started by the launcher).
use crate::scenario::Scenario;
use crate::wiring;
use aeroloop_runtime::log::{segment_path, LogWriter, Summary};
use aeroloop_runtime::process::common::{park_as_standby, queue_depth, wall_now_ns};
use aeroloop_runtime::process::launcher::{self, GroupOutcome, Member, SchedulerWatch};
use aeroloop_runtime::process::memory::ProcessMemory;
use aeroloop_runtime::process::observer::{run_info_path, RunInfo};
use aeroloop_runtime::process::{inprocess, logger, scheduler, shell};
use aeroloop_runtime::scenario::{FaultKind, Loaded, RunMode};
use aeroloop_runtime::transport::RunId;
use aeroloop_schemas::record::{schema_descriptions, LogHeader, Provenance, FORMAT_VERSION};
use aeroloop_schemas::NodeRole;
use anyhow::Context;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Options of `aeroloop run`.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Run in one thread without IPC.
    pub in_process: bool,
    /// Where to write the log (default under `runs/`).
    pub log: Option<PathBuf>,
    /// Run id (default: generated).
    pub run_id: Option<RunId>,
    /// Pin every node to this CPU (overrides the scenario).
    pub pin_all: Option<usize>,
    /// Show a progress bar (when stderr is a terminal).
    pub progress: bool,
    /// Fly on wall-clock frames whatever `[run] mode` says.
    pub realtime: bool,
}

/// What a run came to.
#[derive(Debug)]
pub struct RunResult {
    /// The log written.
    pub log: PathBuf,
    /// Ticks issued (for a failed group, as far as the launcher saw).
    pub frames: u64,
    /// Wall time of the run.
    pub wall: std::time::Duration,
    /// The group's outcome (multi-process only).
    pub group: Option<GroupOutcome>,
}

/// The default log path of a run.
#[must_use]
pub fn default_log_path(s: &Scenario, run: &RunId) -> PathBuf {
    PathBuf::from("runs").join(format!("{}-{}.alog", s.run.name, run))
}

/// The log header of a run.
#[must_use]
pub fn log_header(loaded: &Loaded<Scenario>, run: &RunId, mode: &str) -> LogHeader {
    LogHeader {
        format_version: FORMAT_VERSION,
        schemas: schema_descriptions(),
        scenario_path: loaded.path.display().to_string(),
        scenario_text: loaded.text.clone(),
        seed: loaded.value.run.seed,
        provenance: Provenance {
            run_id: run.to_string(),
            started_wall_ns: wall_now_ns(),
            host: std::fs::read_to_string("/proc/sys/kernel/hostname")
                .unwrap_or_default()
                .trim()
                .to_string(),
            aeroloop_version: env!("CARGO_PKG_VERSION").to_string(),
            mode: mode.to_string(),
        },
        signals: loaded.value.signal_names(),
    }
}

fn progress_bar(enabled: bool, frames: u64) -> indicatif::ProgressBar {
    if !enabled {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(frames);
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{spinner} [{elapsed_precise}] {bar:40} {pos}/{len} ticks ({per_sec}, eta {eta})",
    ) {
        bar.set_style(style);
    }
    bar
}

/// Makes `log` ready for a run: removes a log (and its segments) an earlier run left there (it must not pass for
/// this run's if the logger fails before creating its file) and checks the path can be written,
/// so a bad path is refused with its reason before any process starts.
pub fn prepare_log(log: &Path) -> anyhow::Result<()> {
    match std::fs::remove_file(log) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(e).with_context(|| format!("replacing the log {}", log.display())),
    }
    // The segments a restarted logger of an earlier run wrote beside it: read after the log,
    // they would pass for this run's (the reader refuses another run's, but names it an error).
    for n in 1.. {
        let segment = segment_path(log, n);
        match std::fs::remove_file(&segment) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => break,
            Err(e) => {
                return Err(e)
                    .with_context(|| format!("removing the log segment {}", segment.display()))
            }
        }
    }
    if let Some(dir) = log.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the log directory {}", dir.display()))?;
    }
    std::fs::File::create(log)
        .and_then(|_| std::fs::remove_file(log))
        .with_context(|| format!("the log {} cannot be written", log.display()))
}

/// The fingerprint of a scenario's text the launcher hands every node (`--scenario-crc`): a
/// node that loads a file that has changed since the run started refuses to join. CRC-32 of the
/// text with its length — a check against a file edited under a starting run, not an adversary.
#[must_use]
pub fn scenario_crc(text: &str) -> String {
    format!("{:08x}-{}", crc32fast::hash(text.as_bytes()), text.len())
}

/// Why `s` cannot fly in process (`--in-process`), if it cannot: a `[[fault]]` other than
/// `corrupt` is a fault of a process (an exit, an abort, a failed start, a slow step), and one
/// thread has none — refused by key rather than ignored.
#[must_use]
pub fn in_process_refusal(s: &Scenario) -> Option<String> {
    s.fault.iter().enumerate().find_map(|(i, f)| {
        let kind = match f.kind {
            FaultKind::Corrupt => return None,
            FaultKind::FailAtStart => "fail_at_start",
            FaultKind::Exit => "exit",
            FaultKind::Abort => "abort",
            FaultKind::Slow => "slow",
        };
        Some(format!(
            "fault[{i}].kind: \"{kind}\" is a fault of a process and --in-process runs one thread: run it as a process group (only corrupt faults fly in process)"
        ))
    })
}

/// Runs a loaded scenario to the end (call [`prepare_log`] on the log path first).
pub fn run(loaded: &Loaded<Scenario>, opts: &RunOptions) -> anyhow::Result<RunResult> {
    let s = &loaded.value;
    let run = opts.run_id.clone().unwrap_or_else(RunId::generate);
    let log = opts
        .log
        .clone()
        .unwrap_or_else(|| default_log_path(s, &run));
    let topo = s.topology()?;
    let frames = topo.last_frame() + 1;
    let bar = progress_bar(opts.progress, frames);
    let started = std::time::Instant::now();
    if opts.in_process {
        if let Some(why) = in_process_refusal(s) {
            anyhow::bail!(why);
        }
        let cores = wiring::all_cores(s)?;
        let mut writer = LogWriter::create(&log, &log_header(loaded, &run, "in-process"))?;
        inprocess::run_in_process(&topo, cores, &s.fault, &mut writer, |k| {
            if k % 256 == 0 {
                bar.set_position(k + 1);
            }
        })?;
        writer.finish()?;
        bar.finish_and_clear();
        return Ok(RunResult {
            log,
            frames,
            wall: started.elapsed(),
            group: None,
        });
    }
    let exe = std::env::current_exe().context("locating the aeroloop binary")?;
    let order = [
        NodeRole::Logger,
        NodeRole::Plant,
        NodeRole::Estimator,
        NodeRole::Controller,
        NodeRole::Actuator,
        NodeRole::Scheduler,
    ];
    let nodes = order
        .iter()
        .map(|role| {
            let mut cmd = Command::new(&exe);
            cmd.arg("node")
                .arg(role.name())
                .arg("--run-id")
                .arg(run.as_str())
                .arg("--scenario")
                .arg(&loaded.path)
                .arg("--scenario-crc")
                .arg(scenario_crc(&loaded.text));
            if *role == NodeRole::Logger {
                cmd.arg("--log").arg(&log);
            }
            if let Some(cpu) = opts.pin_all {
                cmd.arg("--cpu").arg(cpu.to_string());
            }
            if opts.realtime {
                cmd.arg("--realtime");
            }
            cmd.stdin(Stdio::null())
                .stdout(Stdio::null())
                .stderr(Stdio::inherit());
            Member {
                role: *role,
                command: cmd,
                restart: s.nodes.get(*role).restart_policy(),
            }
        })
        .collect();
    let depth = queue_depth(&topo, s.scheduler.log_window);
    // Real time: the launcher watches the scheduler's own liveness from its ticks.
    let watched = s.nodes.get(NodeRole::Scheduler);
    let scheduler_watch = (s.mode(opts.realtime) == RunMode::Realtime
        && (watched.liveness_warn_frames.is_some() || watched.liveness_fatal_frames.is_some()))
    .then(|| SchedulerWatch {
        period: std::time::Duration::from_nanos(topo.base_dt_ns()),
        tick_gap_frames: topo.longest_tick_gap(),
        warn_frames: watched.liveness_warn_frames,
        fatal_frames: watched.liveness_fatal_frames,
    });
    // What the run is, for the tools that look at it from outside (`aeroloop ps`, `topic`).
    let info = RunInfo {
        run_id: run.to_string(),
        name: s.run.name.clone(),
        scenario: loaded.path.display().to_string(),
        log: log.clone(),
        mode: s.mode(opts.realtime).name().to_string(),
        launcher_pid: std::process::id(),
        started_wall_ns: wall_now_ns(),
        base_rate_hz: s.scheduler.base_rate_hz,
        signals: s.signal_names(),
    };
    if let Err(e) = info.write(&run) {
        eprintln!(
            "aeroloop: warning: cannot write {}: `aeroloop ps` and `topic` will not name this run's signals ({e})",
            run_info_path(&run).display()
        );
    }
    let outcome = launcher::launch(&run, depth, nodes, scheduler_watch, |k| {
        bar.set_position(k + 1)
    })?;
    bar.finish_and_clear();
    Ok(RunResult {
        log,
        frames,
        wall: outcome.wall,
        group: Some(outcome),
    })
}

/// Options of `aeroloop node`.
#[derive(Debug, Clone)]
pub struct NodeOptions {
    /// The role to play.
    pub role: NodeRole,
    /// The run.
    pub run_id: RunId,
    /// The log path (logger only).
    pub log: Option<PathBuf>,
    /// Pin to this CPU.
    pub cpu: Option<usize>,
    /// Real time whatever `[run] mode` says.
    pub realtime: bool,
    /// How many times this node has been restarted (0: its first start).
    pub incarnation: u32,
}

/// Runs one node process of a group.
pub fn node(loaded: &Loaded<Scenario>, opts: &NodeOptions) -> anyhow::Result<()> {
    let s = &loaded.value;
    let mut ctx = s.node_context(&opts.run_id, opts.role, opts.cpu, s.mode(opts.realtime))?;
    ctx.incarnation = opts.incarnation;
    match opts.role {
        NodeRole::Scheduler => scheduler::run_scheduler(&ctx)?,
        NodeRole::Logger => {
            let default = default_log_path(s, &opts.run_id);
            let path: &Path = opts.log.as_deref().unwrap_or(&default);
            let mode = s.mode(opts.realtime).name();
            logger::run_logger(&ctx, path, &log_header(loaded, &opts.run_id, mode))?;
        }
        role => {
            // Built first: a standby parks with its cores ready, the costly part of a start.
            let core = wiring::core_for(role, s)?;
            let slower = wiring::slower_core_for(role, s)?;
            if park_as_standby().context("parking as a standby")? {
                eprintln!("aeroloop {role}: standby woken, taking over");
            }
            shell::run_core_node(&ctx, core, slower)?;
        }
    }
    // Only a node that finished its run reports: the launcher then reads the file.
    ProcessMemory::now().write_if_asked()?;
    Ok(())
}

/// The log's summary as JSON, with the group's processes under `processes` (multi-process runs):
/// per node its pid, exit, what the kernel counted (`usage`: peak RSS, context switches, CPU
/// time) and its steady-state allocations (`memory`).
pub fn report_json(result: &RunResult) -> anyhow::Result<String> {
    let summary = Summary::from_path(&result.log)?;
    let mut value = serde_json::to_value(&summary)?;
    if let (Some(g), Some(obj)) = (&result.group, value.as_object_mut()) {
        let nodes: Vec<serde_json::Value> = g
            .nodes
            .iter()
            .map(|n| {
                serde_json::json!({
                    "role": n.role.name(),
                    "pid": n.pid,
                    "exit": n.exit.to_string(),
                    "stopped_by_launcher": n.stopped_by_launcher,
                    "usage": n.usage,
                    "memory": n.memory,
                    "restarts": n.restarts.iter().map(|r| serde_json::json!({
                        "exit": r.exit.to_string(),
                        "respawned_after_ms": r.after.as_secs_f64() * 1e3,
                        "standby": r.standby,
                    })).collect::<Vec<_>>(),
                })
            })
            .collect();
        obj.insert("processes".into(), serde_json::Value::Array(nodes));
    }
    Ok(serde_json::to_string_pretty(&value)?)
}

/// The report printed after a run: the group, then the log's summary.
pub fn report(result: &RunResult) -> String {
    let mut out = String::new();
    if let Some(g) = &result.group {
        out.push_str(&format!(
            "run {} of the process group ({:.2} s wall)\n",
            if g.success() { "completed" } else { "FAILED" },
            g.wall.as_secs_f64()
        ));
        let (from, to) = g
            .nodes
            .iter()
            .find_map(|n| n.memory.map(|m| m.window))
            .unwrap_or((0, 0));
        out.push_str(&format!(
            "  node        pid      peak RSS   wake-ups/tick  allocs in frames {from}..{to}  exit\n"
        ));
        let ticks = result.frames.max(1) as f64;
        for n in &g.nodes {
            let note = if n.stopped_by_launcher {
                " (stopped by the launcher)"
            } else {
                ""
            };
            let rss = n.usage.map_or("-".to_string(), |u| {
                format!("{:.1} MiB", u.peak_rss_kib as f64 / 1024.0)
            });
            let wakes = n.usage.map_or("-".to_string(), |u| {
                format!("{:.2}", u.voluntary_switches as f64 / ticks)
            });
            let allocs = match n.memory {
                Some(m) if m.counting && m.window_complete => m.allocations.to_string(),
                Some(_) => "not measured".to_string(),
                None => "-".to_string(),
            };
            out.push_str(&format!(
                "  {:<11} {:<8} {:>9}  {:>13}  {:>22}  {}{}\n",
                n.role.name(),
                n.pid,
                rss,
                wakes,
                allocs,
                n.exit,
                note
            ));
            for (i, r) in n.restarts.iter().enumerate() {
                out.push_str(&format!(
                    "  {:<11} restart {}: the process before ended ({}), its successor {} {:.0} ms later\n",
                    "",
                    i + 1,
                    r.exit,
                    if r.standby {
                        "(its standby) woken"
                    } else {
                        "spawned"
                    },
                    r.after.as_secs_f64() * 1e3
                ));
            }
        }
        out.push_str(&format!(
            "  cleanup: {} dead node(s), {} shared-memory file(s), root dir removed: {}\n",
            g.cleanup.dead_nodes, g.cleanup.shm_files, g.cleanup.root_dir_removed
        ));
    }
    let secs = result.wall.as_secs_f64();
    if secs > 0.0 {
        out.push_str(&format!(
            "throughput: {:.0} ticks/s ({} ticks in {:.2} s)\n",
            result.frames as f64 / secs,
            result.frames,
            secs
        ));
    }
    match Summary::from_path(&result.log) {
        Ok(summary) => out.push_str(&summary.render_table()),
        Err(e) => out.push_str(&format!("log {}: {e}\n", result.log.display())),
    }
    out.push_str(&format!("log: {}\n", result.log.display()));
    out
}
