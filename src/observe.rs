//! `aeroloop ps` and `aeroloop topic …`: a running group looked at from outside, read-only
//! (`aeroloop_runtime::process::observer` does the looking; this is the command line's side).
use crate::cli::{bad_input, failed};
use aeroloop_runtime::process::observer::{
    find_topic, iox2_config, rate_of, running_groups, topics_of, AnySubscriber, ObserveError,
    Observer, SampleText,
};
use aeroloop_runtime::process::signals;
use clap::{Args, Subcommand};
use std::io::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// `aeroloop topic …`.
#[derive(Debug, Subcommand)]
pub(crate) enum TopicCmd {
    /// The topics of a running group, with their publisher and the nodes attached.
    List(TopicListArgs),
    /// Print a live topic's samples, named as the scenario names its signals.
    Echo(TopicEchoArgs),
    /// A live topic's rate and jitter, from the publisher's stamps.
    Hz(TopicHzArgs),
    /// Write the run's iceoryx2 configuration, for iceoryx2's own tools (`iox2 service list`).
    #[command(name = "iox2-config")]
    Iox2Config(Iox2ConfigArgs),
}

// The arguments of `aeroloop ps` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
pub(crate) struct PsArgs {
    /// JSON instead of a table.
    #[arg(long)]
    json: bool,
}

// The arguments of `aeroloop topic list` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
pub(crate) struct TopicListArgs {
    /// The run id (`aeroloop ps` lists them).
    run: String,
    /// JSON instead of a table.
    #[arg(long)]
    json: bool,
}

// The arguments of `aeroloop topic echo` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
pub(crate) struct TopicEchoArgs {
    /// The run id.
    run: String,
    /// The topic: `sensors`, `estimate`, `actuator_command`, `surface_positions`,
    /// `controller_telemetry`, `tick`, or `heartbeat/<node>`, `event/<node>`.
    topic: String,
    /// One JSON object per sample (the MCAP export's message) instead of a line of text.
    #[arg(long)]
    json: bool,
    /// Stop after this many samples (default: until the run ends or Ctrl-C).
    #[arg(long)]
    count: Option<u64>,
}

// The arguments of `aeroloop topic hz` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
pub(crate) struct TopicHzArgs {
    /// The run id.
    run: String,
    /// The topic, as for `topic echo`.
    topic: String,
    /// Seconds per report.
    #[arg(long, default_value_t = 1.0)]
    window: f64,
    /// Stop after this many reports (default: until the run ends or Ctrl-C).
    #[arg(long)]
    reports: Option<u64>,
    /// One JSON object per report.
    #[arg(long)]
    json: bool,
}

// The arguments of `aeroloop topic iox2-config` (a plain comment: a doc comment here would replace the subcommand's).
#[derive(Debug, Args)]
pub(crate) struct Iox2ConfigArgs {
    /// The run id.
    run: String,
    /// Write it here (e.g. config/iceoryx2.toml, where iceoryx2's tools look first) instead of
    /// printing it.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn refused(e: ObserveError) -> ExitCode {
    match e {
        ObserveError::Transport(_) => failed(format!("{:#}", anyhow::Error::new(e))),
        other => bad_input(other),
    }
}

/// `aeroloop ps`: the runs alive on this machine and their processes.
pub(crate) fn ps(args: &PsArgs) -> ExitCode {
    let groups = running_groups();
    if args.json {
        return match serde_json::to_string_pretty(&groups) {
            Ok(j) => {
                println!("{j}");
                ExitCode::SUCCESS
            }
            Err(e) => failed(e),
        };
    }
    if groups.is_empty() {
        println!("no aeroloop run is alive on this machine");
        return ExitCode::SUCCESS;
    }
    for g in &groups {
        match &g.info {
            Some(i) => println!(
                "{}  {} ({}), {}, log {}",
                g.run_id,
                i.name,
                i.scenario,
                i.mode,
                i.log.display()
            ),
            None => println!("{}", g.run_id),
        }
        for p in &g.processes {
            println!("  {:<10} pid {}", p.role, p.pid);
        }
    }
    ExitCode::SUCCESS
}

/// `aeroloop topic …`.
pub(crate) fn topic(cmd: &TopicCmd) -> ExitCode {
    match cmd {
        TopicCmd::List(a) => list(a),
        TopicCmd::Echo(a) => echo(a),
        TopicCmd::Hz(a) => hz(a),
        TopicCmd::Iox2Config(a) => iox2(a),
    }
}

fn list(args: &TopicListArgs) -> ExitCode {
    let run = match aeroloop_runtime::process::observer::alive_run(&args.run) {
        Ok(r) => r,
        Err(e) => return refused(e),
    };
    let topics = match topics_of(&run) {
        Ok(t) => t,
        Err(e) => return refused(e),
    };
    if args.json {
        let rows: Vec<serde_json::Value> = topics
            .iter()
            .map(|(t, s)| {
                serde_json::json!({
                    "topic": t.name(),
                    "publisher": t.source.name(),
                    "service": s.name,
                    "nodes": s.nodes,
                    "queue_depth": s.depth,
                })
            })
            .collect();
        println!("{}", serde_json::Value::Array(rows));
        return ExitCode::SUCCESS;
    }
    println!(
        "{:<26} {:<11} {:>5} {:>6}  service",
        "topic", "publisher", "nodes", "depth"
    );
    for (t, s) in &topics {
        println!(
            "{:<26} {:<11} {:>5} {:>6}  {}",
            t.name(),
            t.source.name(),
            s.nodes,
            s.depth,
            s.name
        );
    }
    ExitCode::SUCCESS
}

/// Attaches to `run`'s `topic`: the observer and its subscriber.
fn attach(run: &str, topic: &str) -> Result<(Observer, AnySubscriber), ObserveError> {
    let observer = Observer::attach(run)?;
    let ts = find_topic(&observer.run, topic)?;
    let sub = AnySubscriber::observe(&observer.transport, ts)?;
    Ok((observer, sub))
}

/// How often a tool looks at its subscriber when it found nothing, and at whether the group is
/// still alive.
const POLL: Duration = Duration::from_micros(500);
const ALIVE_EVERY: Duration = Duration::from_millis(250);

fn echo(args: &TopicEchoArgs) -> ExitCode {
    if let Err(e) = signals::install() {
        return failed(format!("installing the signal handlers: {e}"));
    }
    let (observer, sub) = match attach(&args.run, &args.topic) {
        Ok(a) => a,
        Err(e) => return refused(e),
    };
    let mut text = SampleText::default();
    let (mut printed, mut last_seq, mut missed) = (0u64, None::<u64>, 0u64);
    let mut looked = Instant::now();
    while args.count.is_none_or(|n| printed < n) && !signals::termination_requested() {
        match sub.receive() {
            Ok(Some(record)) => {
                if let Some(h) = record.header() {
                    if let Some(prev) = last_seq {
                        missed += h.seq.saturating_sub(prev).saturating_sub(1);
                    }
                    last_seq = Some(h.seq);
                }
                let line = if args.json {
                    text.json(&record, &observer.names).to_string()
                } else {
                    text.line(&record, &observer.names)
                };
                // A closed pipe (`| head`) ends the echo.
                if writeln!(std::io::stdout().lock(), "{line}").is_err() {
                    break;
                }
                printed += 1;
            }
            Ok(None) => {
                if looked.elapsed() > ALIVE_EVERY {
                    if !observer.alive() {
                        break;
                    }
                    looked = Instant::now();
                }
                std::thread::sleep(POLL);
            }
            Err(e) => return failed(e),
        }
    }
    eprintln!("{printed} samples; {missed} missed (published while this tool was behind)");
    ExitCode::SUCCESS
}

fn hz(args: &TopicHzArgs) -> ExitCode {
    let window = match Duration::try_from_secs_f64(args.window) {
        Ok(w) if !w.is_zero() => w,
        _ => {
            return bad_input(format!(
                "--window {}: give a positive number of seconds",
                args.window
            ))
        }
    };
    if let Err(e) = signals::install() {
        return failed(format!("installing the signal handlers: {e}"));
    }
    let (observer, sub) = match attach(&args.run, &args.topic) {
        Ok(a) => a,
        Err(e) => return refused(e),
    };
    let mut reports = 0u64;
    // The first sample is the service's history (the last one before this tool came): skipped.
    let mut first = true;
    'reports: while args.reports.is_none_or(|n| reports < n) {
        let (mut stamps, mut seqs) = (Vec::new(), Vec::new());
        let began = Instant::now();
        while began.elapsed() < window {
            if signals::termination_requested() {
                break 'reports;
            }
            match sub.receive() {
                Ok(Some(record)) => {
                    if std::mem::take(&mut first) {
                        continue;
                    }
                    if let Some(h) = record.header() {
                        stamps.push(h.publish_ns);
                        seqs.push(h.seq);
                    }
                }
                Ok(None) => std::thread::sleep(POLL),
                Err(e) => return failed(e),
            }
        }
        reports += 1;
        match rate_of(&stamps, &seqs) {
            Some(r) if args.json => match serde_json::to_string(&r) {
                Ok(j) => println!("{j}"),
                Err(e) => return failed(e),
            },
            Some(r) => println!(
                "{}: {:.1} Hz over {} samples; period mean {:.3} ms, min {:.3}, max {:.3}, std {:.3} ms; missed {}",
                args.topic, r.hz, r.samples, r.mean_ms, r.min_ms, r.max_ms, r.std_ms, r.missed
            ),
            None => {
                println!("{}: fewer than two samples in {} s", args.topic, args.window);
                if !observer.alive() {
                    break;
                }
            }
        }
    }
    ExitCode::SUCCESS
}

fn iox2(args: &Iox2ConfigArgs) -> ExitCode {
    let run = match aeroloop_runtime::process::observer::alive_run(&args.run) {
        Ok(r) => r,
        Err(e) => return refused(e),
    };
    match iox2_config(&run, args.out.as_deref()) {
        Ok(text) => {
            match &args.out {
                Some(p) => println!(
                    "{}: the iceoryx2 configuration of run {run} (its prefix {} and root {}); \
                     iceoryx2's tools read config/iceoryx2.toml in their working directory first",
                    p.display(),
                    run.file_prefix(),
                    run.root_dir().display()
                ),
                None => print!("{text}"),
            }
            ExitCode::SUCCESS
        }
        Err(e @ ObserveError::Write { .. }) => bad_input(e),
        Err(e) => refused(e),
    }
}
