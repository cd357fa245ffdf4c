//! `aeroloop study ID`: a study of `deploy/studies/<id>/` flown and reported.
//!
//! Every variant of the manifest ([`manifest`]) is its scenario with the keys it names changed,
//! checked as `aeroloop check` would, written beside the report (so `aeroloop run` on that copy
//! flies it again), and flown as its own process group (`aeroloop run`, a child process per
//! variant, a run id each), several at once. The metrics and figures are read back from the logs
//! ([`metrics`], [`report`]), the paper's claims are judged from the metrics, and the report
//! folder gets `report.md`, `report.json`, `metrics.csv`, the figures as PNG and the data each
//! figure plots as CSV.
pub mod manifest;
pub mod margins;
pub mod metrics;
pub mod report;

use crate::overrides::apply_overrides;
use indicatif::{ProgressBar, ProgressStyle};
use manifest::{Manifest, ManifestError, Variant};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// Why a study cannot be flown or reported.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// The manifest is wrong.
    #[error(transparent)]
    Manifest(#[from] ManifestError),
    /// No such study.
    #[error("there is no study {id:?} in {dir} (studies: {known})")]
    Unknown {
        /// The id asked for.
        id: String,
        /// The studies' folder.
        dir: PathBuf,
        /// The ids there are.
        known: String,
    },
    /// A variant's scenario cannot be built.
    #[error("study {study}, variant {variant:?}: {why}")]
    Variant {
        /// The study.
        study: String,
        /// The variant.
        variant: String,
        /// Why.
        why: String,
    },
    /// A margin's scenario cannot be built.
    #[error("study {study}, margin {margin:?}: {why}")]
    Margin {
        /// The study.
        study: String,
        /// The margin.
        margin: String,
        /// Why.
        why: String,
    },
    /// The report folder cannot be used or written.
    #[error("{path}: {why}")]
    Output {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        why: String,
    },
}

/// How to fly a study.
#[derive(Debug, Clone)]
pub struct StudyOptions {
    /// The report folder.
    pub out: PathBuf,
    /// Variants flown at once.
    pub jobs: usize,
    /// Every variant shortened to at most this many simulated seconds (said in the report).
    pub duration_s: Option<f64>,
    /// The `aeroloop` binary that flies each variant.
    pub exe: PathBuf,
    /// The command line that made the report, as the report quotes it.
    pub command: String,
    /// Draw a progress bar (on a terminal).
    pub progress: bool,
    /// Pin each lockstep variant's group to one core, a core per variant flown at once
    /// (`--pin-all`): a lockstep group's processes take turns, and spread over idle cores a
    /// handoff probably waits for one to wake (measured: an F-16 flight 2.6× faster on one core).
    pub pin: bool,
}

/// The ids of the studies in `dir` (folders holding a `study.toml`), sorted.
pub fn study_ids(dir: &Path) -> Result<Vec<String>, StudyError> {
    let entries = std::fs::read_dir(dir).map_err(|e| StudyError::Output {
        path: dir.to_path_buf(),
        why: format!("cannot list the studies: {e}"),
    })?;
    let mut ids: Vec<String> = entries
        .filter_map(Result::ok)
        .filter(|e| e.path().join("study.toml").is_file())
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .collect();
    ids.sort();
    Ok(ids)
}

/// The manifest of study `id` in `dir`.
pub fn load(dir: &Path, id: &str) -> Result<Manifest, StudyError> {
    let path = dir.join(id).join("study.toml");
    if !path.is_file() {
        return Err(StudyError::Unknown {
            id: id.to_string(),
            dir: dir.to_path_buf(),
            known: study_ids(dir)?.join(", "),
        });
    }
    let m = Manifest::load(&path)?;
    if m.id != id {
        return Err(StudyError::Manifest(ManifestError::Invalid {
            path,
            key: "id".into(),
            why: format!("{:?} is not its folder's name {id:?}", m.id),
        }));
    }
    Ok(m)
}

/// A variant ready to fly: its scenario's text written to the report folder.
#[derive(Debug, Clone)]
pub struct Prepared {
    /// The variant.
    pub variant: Variant,
    /// The scenario copy it flies.
    pub scenario: PathBuf,
    /// Its log.
    pub log: PathBuf,
    /// Its simulated duration, s.
    pub duration_s: f64,
    /// Whether it flies in lockstep (only then is its group pinned to one core).
    pub lockstep: bool,
}

/// What flying a variant gave.
#[derive(Debug, Clone)]
pub struct Flown {
    /// The variant, prepared.
    pub prepared: Prepared,
    /// `Err(why)` when its group did not end well.
    pub outcome: Result<(), String>,
    /// Its wall time, s.
    pub wall_s: f64,
}

/// The folders of a report: made empty of an earlier report's files, never of anything else.
fn clear_out(out: &Path) -> Result<(), StudyError> {
    let err = |why: String| StudyError::Output {
        path: out.to_path_buf(),
        why,
    };
    const OURS: [&str; 8] = [
        "scenarios",
        "logs",
        "margins",
        "figures",
        "report.md",
        "report.json",
        "metrics.csv",
        ".aeroloop-study",
    ];
    if out.exists() {
        let entries = std::fs::read_dir(out).map_err(|e| err(format!("cannot read: {e}")))?;
        let names: Vec<String> = entries
            .filter_map(Result::ok)
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        if !names.is_empty() && !out.join(".aeroloop-study").is_file() {
            return Err(err(
                "is not empty and not a study's report folder: give --out a new or empty folder"
                    .into(),
            ));
        }
        for n in names.iter().filter(|n| OURS.contains(&n.as_str())) {
            let p = out.join(n);
            let removed = if p.is_dir() {
                std::fs::remove_dir_all(&p)
            } else {
                std::fs::remove_file(&p)
            };
            removed.map_err(|e| err(format!("cannot remove the earlier {n}: {e}")))?;
        }
    }
    for sub in ["scenarios", "logs", "figures", "margins"] {
        std::fs::create_dir_all(out.join(sub))
            .map_err(|e| err(format!("cannot create {sub}/: {e}")))?;
    }
    std::fs::write(
        out.join(".aeroloop-study"),
        "a report folder of aeroloop study\n",
    )
    .map_err(|e| err(format!("cannot write: {e}")))?;
    Ok(())
}

/// Each variant's scenario built (overrides applied, shortened, checked by loading it and
/// building its cores) and written to `<out>/scenarios/<variant>.toml`.
pub fn prepare(m: &Manifest, opts: &StudyOptions) -> Result<Vec<Prepared>, StudyError> {
    clear_out(&opts.out)?;
    let mut out = Vec::with_capacity(m.variants.len());
    for v in &m.variants {
        let bad = |why: String| StudyError::Variant {
            study: m.id.clone(),
            variant: v.name.clone(),
            why,
        };
        let written =
            write_scenario(m, "variant", v, &format!("{}.toml", v.name), opts).map_err(bad)?;
        out.push(Prepared {
            variant: v.clone(),
            log: opts.out.join("logs").join(format!("{}.alog", v.name)),
            scenario: written.path,
            duration_s: written.duration_s,
            lockstep: written.mode == aeroloop_runtime::scenario::RunMode::Lockstep,
        });
    }
    Ok(out)
}

/// A variant's scenario as [`write_scenario`] wrote it.
pub(crate) struct Written {
    /// The copy.
    pub path: PathBuf,
    /// Its simulated duration, s.
    pub duration_s: f64,
    /// Its run mode.
    pub mode: aeroloop_runtime::scenario::RunMode,
}

/// `v`'s scenario with its changes (and the study's --duration) applied, loaded and its cores
/// built as `aeroloop check` would, written to `<out>/scenarios/<file>` with a header saying what
/// it is.
pub(crate) fn write_scenario(
    m: &Manifest,
    what: &str,
    v: &Variant,
    file: &str,
    opts: &StudyOptions,
) -> Result<Written, String> {
    let base = m.dir.join(&v.scenario);
    let original = std::fs::read_to_string(&base)
        .map_err(|e| format!("{}: cannot read: {e}", base.display()))?;
    let mut overrides = v.overrides();
    let load = |text: &str| {
        crate::scenario::load_text(&base, text)
            .map_err(|e| format!("with its changes ({}): {e:#}", describe_changes(v)))
    };
    let mut text = apply_overrides(&original, &overrides)?;
    let mut loaded = load(&text)?;
    // Shortened after the variant's own changes, which may set the duration themselves.
    let mut duration_s = loaded.value.run.duration_s;
    if let Some(d) = opts.duration_s.filter(|d| *d < duration_s) {
        overrides.push(crate::overrides::Override {
            key: "run.duration_s".into(),
            value: Some(toml::Value::Float(d)),
        });
        text = apply_overrides(&original, &overrides)?;
        loaded = load(&text)?;
        duration_s = d;
    }
    crate::wiring::all_cores(&loaded.value)
        .map_err(|e| format!("the blocks cannot be built: {e:#}"))?;
    let scenario = opts.out.join("scenarios").join(file);
    let header = format!(
        "# Study {} {what} {:?}, written by aeroloop study: {}\n# with {}\n# {}\n\n",
        m.id,
        v.name,
        base.display(),
        describe_changes(v),
        v.reproduces.replace('\n', " ")
    );
    std::fs::write(&scenario, header + &text)
        .map_err(|e| format!("{}: cannot write: {e}", scenario.display()))?;
    Ok(Written {
        path: scenario,
        duration_s,
        mode: loaded.value.run.mode,
    })
}

/// `set a = 1, unset b`, or `no changes`.
#[must_use]
pub fn describe_changes(v: &Variant) -> String {
    let mut parts: Vec<String> = v.set.iter().map(|(k, x)| format!("{k} = {x}")).collect();
    parts.extend(v.unset.iter().map(|k| format!("unset {k}")));
    if parts.is_empty() {
        "no changes".to_string()
    } else {
        parts.join(", ")
    }
}

/// Flies every prepared variant as its own process group, `opts.jobs` at once, in the order
/// given; a progress bar counts them on a terminal.
#[must_use]
pub fn fly(study: &str, prepared: &[Prepared], opts: &StudyOptions) -> Vec<Flown> {
    let bar = if opts.progress {
        ProgressBar::new(prepared.len() as u64)
    } else {
        ProgressBar::hidden()
    };
    let style = ProgressStyle::with_template(
        "study {prefix} [{elapsed_precise}] {bar:30} {pos}/{len} variants  {wide_msg}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_prefix(study.to_string());
    bar.enable_steady_tick(Duration::from_millis(200));
    let next = AtomicUsize::new(0);
    let running: Mutex<Vec<String>> = Mutex::new(Vec::new());
    let results: Mutex<Vec<Option<Flown>>> = Mutex::new(vec![None; prepared.len()]);
    let jobs = opts.jobs.clamp(1, prepared.len().max(1));
    // The cores this process may run on: worker w pins its groups to the w-th (round the list
    // when there are more workers than cores).
    let cores: Vec<usize> = if opts.pin {
        core_affinity::get_core_ids()
            .unwrap_or_default()
            .into_iter()
            .map(|c| c.id)
            .collect()
    } else {
        Vec::new()
    };
    std::thread::scope(|s| {
        for w in 0..jobs {
            let (next, running, results, bar) = (&next, &running, &results, &bar);
            let cpu = (!cores.is_empty()).then(|| cores[w % cores.len()]);
            s.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(p) = prepared.get(i) else { break };
                set_running(bar, running, &p.variant.name, true);
                let flown = fly_one(study, i, p, opts, cpu.filter(|_| p.lockstep));
                set_running(bar, running, &p.variant.name, false);
                let line = match &flown.outcome {
                    Ok(()) => format!("  {:<28} {:>6.1} s", p.variant.name, flown.wall_s),
                    Err(e) => format!("  {:<28} FAILED: {e}", p.variant.name),
                };
                if bar.is_hidden() {
                    eprintln!("{line}");
                } else {
                    bar.println(line);
                }
                bar.inc(1);
                if let Ok(mut r) = results.lock() {
                    r[i] = Some(flown);
                }
            });
        }
    });
    bar.finish_and_clear();
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

fn set_running(bar: &ProgressBar, running: &Mutex<Vec<String>>, name: &str, on: bool) {
    if let Ok(mut r) = running.lock() {
        if on {
            r.push(name.to_string());
        } else {
            r.retain(|n| n != name);
        }
        bar.set_message(r.join(", "));
    }
}

/// One variant: `aeroloop run COPY --log LOG --run-id ID --json [--pin-all CPU]`, its summary
/// and its stderr kept beside the log.
fn fly_one(
    study: &str,
    index: usize,
    p: &Prepared,
    opts: &StudyOptions,
    cpu: Option<usize>,
) -> Flown {
    let start = Instant::now();
    // 1 to 24 of a-z, 0-9, '-': unique per study, process and variant.
    let run_id = format!("s{study}-{}-{index}", std::process::id() % 1_000_000);
    let summary = p.log.with_extension("summary.json");
    let stderr = p.log.with_extension("stderr.txt");
    let mut command = Command::new(&opts.exe);
    command
        .arg("run")
        .arg(&p.scenario)
        .arg("--log")
        .arg(&p.log)
        .args(["--run-id", &run_id, "--json"]);
    if let Some(cpu) = cpu {
        command.arg("--pin-all").arg(cpu.to_string());
    }
    let outcome = run_child(&mut command, &summary, &stderr);
    Flown {
        prepared: p.clone(),
        outcome,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

/// Runs a child `aeroloop` (`command`, its arguments given) with no stdin, its stdout into
/// `stdout` and its stderr into `stderr`; a failure says the exit status and the last line the
/// child printed, naming the file that holds the rest.
pub(crate) fn run_child(command: &mut Command, stdout: &Path, stderr: &Path) -> Result<(), String> {
    let out_file = std::fs::File::create(stdout)
        .map_err(|e| format!("{}: cannot create: {e}", stdout.display()))?;
    let err_file = std::fs::File::create(stderr)
        .map_err(|e| format!("{}: cannot create: {e}", stderr.display()))?;
    let status = command
        .stdin(Stdio::null())
        .stdout(out_file)
        .stderr(err_file)
        .status()
        .map_err(|e| {
            format!(
                "cannot start {}: {e}",
                command.get_program().to_string_lossy()
            )
        })?;
    if status.success() {
        return Ok(());
    }
    let said = std::fs::read_to_string(stderr).unwrap_or_default();
    let last = said
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or("");
    Err(format!(
        "{status}; {last} (all of it in {})",
        stderr.display()
    ))
}
