//! `aeroloop margin`: the time-delay margin of a scenario's loop by simulation (study 002's
//! method: a delay inserted at the plant input, increased until the loop goes unstable, loops
//! broken singly, in pairs or all together), and beside it the jitter margin — the largest
//! random delay variation on top of a nominal delay the loop tolerates (Cervin's jitter margin,
//! found the same way, with a uniform delay drawn per frame from the run's seed).
//!
//! The search flies the scenario in process, many trials at once on every core; each trial is a
//! scenario file of its own with the delay added as a `[[link]]` ([`trial`]), classified by the
//! instability criterion ([`criterion`]); the bracket narrows by multisection ([`search`]). The
//! margin found is then confirmed by flying it once more as a real process group, which must
//! agree with the criterion and write the same records as its in-process twin.
//!
//! Delays are whole base ticks: the margin's resolution is the scenario's tick, and it is the
//! delay *added* to the loop's own (the frame's sampling and the lag-1 surface link are already
//! in every run and not counted).
pub mod criterion;
pub mod search;
pub mod trial;

use crate::scenario;
use aeroloop_runtime::transport::RunId;
use criterion::{Criterion, Verdict};
use search::Bracket;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use trial::{Added, Flown, Loop, Mode, TrialError};

/// Which combinations of the links are searched.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Breaking {
    /// Each link alone.
    Single,
    /// Every pair of links.
    Pairs,
    /// Every link at once.
    All,
}

impl std::str::FromStr for Breaking {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "single" => Ok(Breaking::Single),
            "pairs" => Ok(Breaking::Pairs),
            "all" => Ok(Breaking::All),
            _ => Err(format!("--break {s:?}: one of single, pairs, all")),
        }
    }
}

/// What to search and how.
#[derive(Debug, Clone)]
pub struct MarginOptions {
    /// The loops a delay may be inserted into: links, or channels of one.
    pub loops: Vec<Loop>,
    /// The combinations searched (each present once; in this order in the report).
    pub breaking: Vec<Breaking>,
    /// How a run is classified.
    pub criterion: Criterion,
    /// The largest added delay tried, s.
    pub max_delay_s: f64,
    /// Also search the jitter margin, on top of this nominal delay, s.
    pub jitter_nominal_s: Option<f64>,
    /// Trials flown at once.
    pub jobs: usize,
    /// Confirm each margin with a process-group run.
    pub confirm: bool,
    /// Where trials and confirmations are written.
    pub work_dir: PathBuf,
    /// Keep every trial's scenario and log.
    pub keep_trials: bool,
    /// Show a progress bar.
    pub progress: bool,
    /// The base of every trial's run id (default generated).
    pub run_base: Option<RunId>,
    /// Changes to the scenario before anything is flown (`--set`, `--unset`).
    pub overrides: Vec<trial::Override>,
}

/// What the confirmation of one margin found.
#[derive(Debug, Clone, Serialize)]
pub struct Confirmation {
    /// The process group's verdict at the margin.
    pub verdict: Verdict,
    /// Whether its records equal the in-process trial's, byte for byte.
    pub identical_to_in_process: bool,
    /// The group's log.
    pub log: PathBuf,
    /// The group's run id (its processes and shared memory are named by it).
    pub run_id: String,
}

/// One row of the margin table.
#[derive(Debug, Clone, Serialize)]
pub struct MarginRow {
    /// `delay` or `jitter`.
    pub kind: &'static str,
    /// How the links were broken.
    pub breaking: Breaking,
    /// The loops with the delay (`topic:consumer`, `[channel]` for one channel).
    pub loops: Vec<String>,
    /// The nominal delay under a jitter search, s.
    pub nominal_s: Option<f64>,
    /// The largest added delay (or spread) found stable, s.
    pub margin_s: f64,
    /// The smallest found unstable, s (`None`: stable up to the largest tried).
    pub first_unstable_s: Option<f64>,
    /// The verdict at the margin.
    pub at_margin: Verdict,
    /// The verdict at the first unstable delay.
    pub beyond: Option<Verdict>,
    /// Trials flown for this row.
    pub trials: usize,
    /// The process-group run at the margin.
    pub confirmation: Option<Confirmation>,
}

/// What `aeroloop margin` found.
#[derive(Debug, Clone, Serialize)]
pub struct MarginReport {
    /// The scenario.
    pub scenario: PathBuf,
    /// The base tick (the delay quantum), s.
    pub tick_s: f64,
    /// The largest added delay tried, s.
    pub max_delay_s: f64,
    /// The criterion.
    pub criterion: Criterion,
    /// The run without added delay.
    pub nominal: Verdict,
    /// One row per search.
    pub rows: Vec<MarginRow>,
    /// Trials flown in all (the nominal one and the confirmations aside).
    pub trials: usize,
    /// Trials flown at once.
    pub jobs: usize,
    /// Wall time of the whole search, s.
    pub wall_s: f64,
}

/// Why a margin could not be found.
#[derive(Debug, thiserror::Error)]
pub enum MarginError {
    /// A value given is unusable.
    #[error("{0}")]
    Options(String),
    /// The loop is unstable with no delay added: there is no margin to find.
    #[error("the scenario is unstable with no delay added ({0}): no margin to find; check the criterion (--signal, --window, --growth) or the scenario")]
    NominalUnstable(String),
    /// A trial failed to be made or flown.
    #[error(transparent)]
    Trial(#[from] TrialError),
    /// The work folder could not be made.
    #[error("creating {path}")]
    WorkDir {
        /// The folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// One search: a set of links and what is added on them.
#[derive(Debug, Clone)]
struct Search {
    breaking: Breaking,
    loops: Vec<Loop>,
    /// `None`: the constant delay; `Some(nominal ticks)`: the jitter spread.
    jitter_nominal: Option<u64>,
    bracket: Bracket,
    /// The in-process trial at the bracket's stable delay (the delay, the trial), kept for the
    /// confirmation to compare with rather than flown again.
    at_margin: Option<(u64, Flown)>,
    beyond: Option<Verdict>,
    trials: usize,
}

impl Search {
    fn added(&self, ticks: u64) -> Added {
        match self.jitter_nominal {
            None => Added::Delay { ticks },
            Some(nominal_ticks) => Added::Jitter {
                nominal_ticks,
                spread_ticks: ticks,
            },
        }
    }
}

/// The loop sets of each way of breaking the loops, each set once.
fn loop_sets(links: &[Loop], breaking: &[Breaking]) -> Vec<(Breaking, Vec<Loop>)> {
    let mut out: Vec<(Breaking, Vec<Loop>)> = Vec::new();
    let mut push = |b: Breaking, set: Vec<Loop>| {
        if !out.iter().any(|(_, s)| *s == set) {
            out.push((b, set));
        }
    };
    for b in breaking {
        match b {
            Breaking::Single => links.iter().for_each(|l| push(*b, vec![*l])),
            Breaking::Pairs => {
                for (i, a) in links.iter().enumerate() {
                    for c in &links[i + 1..] {
                        push(*b, vec![*a, *c]);
                    }
                }
            }
            Breaking::All => push(*b, links.to_vec()),
        }
    }
    out
}

/// Finds the margins of the scenario at `path` as `opts` asks.
pub fn find(path: &Path, opts: &MarginOptions) -> Result<MarginReport, MarginError> {
    let started = std::time::Instant::now();
    let created = !opts.work_dir.exists();
    std::fs::create_dir_all(&opts.work_dir).map_err(|source| MarginError::WorkDir {
        path: opts.work_dir.clone(),
        source,
    })?;
    let found = find_in(path, opts, started);
    if created && matches!(found, Err(MarginError::Options(_))) {
        // Refused input leaves nothing behind: the folder this call made holds at most the
        // edited scenario it refused.
        let _ = std::fs::remove_dir_all(&opts.work_dir);
    }
    found
}

fn find_in(
    path: &Path,
    opts: &MarginOptions,
    started: std::time::Instant,
) -> Result<MarginReport, MarginError> {
    // The scenario as searched: the file, or with the overrides applied — written beside the
    // trials and loaded (checked) like any scenario, so a bad override is refused by its key.
    let searched = if opts.overrides.is_empty() {
        path.to_path_buf()
    } else {
        let original = std::fs::read_to_string(path)
            .map_err(|e| MarginError::Options(format!("{}: {e}", path.display())))?;
        let text =
            trial::apply_overrides(&original, &opts.overrides).map_err(MarginError::Options)?;
        let at = opts.work_dir.join("scenario.toml");
        std::fs::write(&at, text).map_err(|source| MarginError::WorkDir {
            path: at.clone(),
            source,
        })?;
        at
    };
    let loaded = scenario::load(&searched).map_err(|e| MarginError::Options(format!("{e}")))?;
    crate::wiring::all_cores(&loaded.value).map_err(|e| {
        MarginError::Options(format!(
            "{}: the blocks cannot be built: {e:#}",
            searched.display()
        ))
    })?;
    let s = &loaded.value;
    let topology = s
        .topology()
        .map_err(|e| MarginError::Options(format!("{}: {e}", path.display())))?;
    let dt_ns = topology.base_dt_ns();
    let tick_s = dt_ns as f64 * 1e-9;
    let duration = s.run.duration_s;
    if opts.loops.is_empty() {
        return Err(MarginError::Options("--link: at least one link".into()));
    }
    for l in opts.loops.iter().map(|l| l.link) {
        if !topology
            .links()
            .iter()
            .any(|t| t.topic == l.topic && t.consumer == l.consumer)
        {
            return Err(MarginError::Options(format!(
                "--link {l}: {} does not consume {} in this scenario",
                l.consumer.name(),
                l.topic.name()
            )));
        }
    }
    if !(opts.max_delay_s.is_finite() && opts.max_delay_s >= tick_s && opts.max_delay_s < duration)
    {
        return Err(MarginError::Options(format!(
            "--max-delay {}: must be at least one tick ({tick_s} s) and shorter than the run ({duration} s)",
            opts.max_delay_s
        )));
    }
    let w = opts.criterion.window_s;
    if !(w.is_finite() && w > 0.0 && 2.0 * w <= duration) {
        return Err(MarginError::Options(format!(
            "--window {w}: the two windows must fit in the run ({duration} s)"
        )));
    }
    let max_ticks = (opts.max_delay_s / tick_s).floor() as u64;
    let jitter_nominal = match opts.jitter_nominal_s {
        None => None,
        Some(n) if n.is_finite() && n >= 0.0 && n + opts.max_delay_s < duration => {
            Some((n / tick_s).round() as u64)
        }
        Some(n) => {
            return Err(MarginError::Options(format!(
                "--jitter {n}: the nominal delay must be ≥ 0 and, with --max-delay, shorter than the run"
            )))
        }
    };
    let base_dir = path
        .parent()
        .map(|p| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf()))
        .unwrap_or_default();
    let run_base = opts.run_base.clone().unwrap_or_else(RunId::generate);
    let ctx = Context {
        text: &loaded.text,
        base_dir: &base_dir,
        dir: &opts.work_dir,
        dt_ns,
        criterion: &opts.criterion,
        run_base: run_base.as_str(),
        counter: AtomicUsize::new(0),
    };

    let nominal = ctx.fly(&[], Added::Delay { ticks: 0 }, Mode::InProcess)?;
    discard(&nominal, opts.keep_trials);
    if !nominal.verdict.stable {
        return Err(MarginError::NominalUnstable(nominal.verdict.reason));
    }

    let mut searches: Vec<Search> = Vec::new();
    for (breaking, loops) in loop_sets(&opts.loops, &opts.breaking) {
        let nominals = std::iter::once(None).chain(jitter_nominal.map(Some));
        for j in nominals {
            searches.push(Search {
                breaking,
                loops: loops.clone(),
                jitter_nominal: j,
                bracket: Bracket::new(max_ticks),
                at_margin: None,
                beyond: None,
                trials: 0,
            });
        }
    }
    let bar = progress_bar(opts.progress, &searches, opts.jobs);
    let jobs = opts.jobs.max(1);
    loop {
        let open: Vec<usize> = (0..searches.len())
            .filter(|i| !searches[*i].bracket.done())
            .collect();
        if open.is_empty() {
            break;
        }
        let per = (jobs / open.len()).max(1);
        let round: Vec<(usize, u64)> = open
            .iter()
            .flat_map(|i| {
                searches[*i]
                    .bracket
                    .points(per)
                    .into_iter()
                    .map(move |d| (*i, d))
            })
            .collect();
        let flown = ctx.fly_all(&round, &searches, jobs, &bar)?;
        for i in open {
            let results: Vec<(u64, bool)> = flown
                .iter()
                .filter(|(j, ..)| *j == i)
                .map(|(_, d, f)| (*d, f.verdict.stable))
                .collect();
            let s = &mut searches[i];
            s.trials += results.len();
            s.bracket.update(&results);
        }
        for (i, d, f) in flown {
            let s = &mut searches[i];
            if Some(d) == s.bracket.unstable {
                s.beyond = Some(f.verdict.clone());
            }
            if d == s.bracket.stable {
                if let Some((_, old)) = s.at_margin.replace((d, f)) {
                    discard(&old, opts.keep_trials);
                }
            } else {
                discard(&f, opts.keep_trials);
            }
        }
        bar.set_length(bar.position() + remaining_estimate(&searches, jobs));
    }
    bar.finish_and_clear();

    let mut rows = Vec::new();
    let trials = searches.iter().map(|s| s.trials).sum();
    for s in &searches {
        let kept = s
            .at_margin
            .as_ref()
            .filter(|(d, _)| *d == s.bracket.stable)
            .map(|(_, f)| f);
        let at_margin = kept.map_or_else(|| nominal.verdict.clone(), |f| f.verdict.clone());
        let confirmation = if opts.confirm {
            Some(ctx.confirm(s, kept)?)
        } else {
            None
        };
        if let Some((_, f)) = &s.at_margin {
            discard(f, opts.keep_trials);
        }
        rows.push(MarginRow {
            kind: if s.jitter_nominal.is_some() {
                "jitter"
            } else {
                "delay"
            },
            breaking: s.breaking,
            loops: s.loops.iter().map(ToString::to_string).collect(),
            nominal_s: s.jitter_nominal.map(|n| n as f64 * tick_s),
            margin_s: s.bracket.stable as f64 * tick_s,
            first_unstable_s: s.bracket.unstable.map(|u| u as f64 * tick_s),
            at_margin,
            beyond: s.beyond.clone(),
            trials: s.trials,
            confirmation,
        });
    }
    Ok(MarginReport {
        scenario: path.to_path_buf(),
        tick_s,
        max_delay_s: max_ticks as f64 * tick_s,
        criterion: opts.criterion,
        nominal: nominal.verdict,
        rows,
        trials,
        jobs,
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// One flown trial of a round: its search, its delay (ticks) and the trial.
type RoundResult = (usize, u64, Flown);

/// What every trial of one search shares.
struct Context<'a> {
    text: &'a str,
    base_dir: &'a Path,
    dir: &'a Path,
    dt_ns: u64,
    criterion: &'a Criterion,
    run_base: &'a str,
    counter: AtomicUsize,
}

impl Context<'_> {
    fn run_id(&self, n: usize) -> Result<RunId, TrialError> {
        RunId::new(&format!("{}m{n}", self.run_base))
            .map_err(|e| TrialError::Toml(format!("run id: {e}")))
    }

    fn fly(&self, loops: &[Loop], added: Added, mode: Mode) -> Result<Flown, TrialError> {
        let n = self.counter.fetch_add(1, Ordering::Relaxed);
        let text = trial::scenario_text(self.text, self.base_dir, loops, added, self.dt_ns)?;
        let name = match mode {
            Mode::InProcess => format!("trial-{n:05}"),
            Mode::Group => format!("confirm-{n:05}"),
        };
        trial::fly(
            &text,
            self.dir,
            &name,
            self.run_id(n)?,
            mode,
            self.criterion,
        )
    }

    /// Flies a round's trials on `jobs` threads; results as (search, delay, verdict).
    fn fly_all(
        &self,
        round: &[(usize, u64)],
        searches: &[Search],
        jobs: usize,
        bar: &indicatif::ProgressBar,
    ) -> Result<Vec<RoundResult>, TrialError> {
        let next = AtomicUsize::new(0);
        let results: Mutex<Vec<Result<RoundResult, TrialError>>> = Mutex::new(Vec::new());
        std::thread::scope(|scope| {
            for _ in 0..jobs.min(round.len()) {
                scope.spawn(|| loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(i, d)) = round.get(k) else { break };
                    let s = &searches[i];
                    let r = self
                        .fly(&s.loops, s.added(d), Mode::InProcess)
                        .map(|f| (i, d, f));
                    bar.inc(1);
                    if let Ok(mut v) = results.lock() {
                        v.push(r);
                    }
                });
            }
        });
        let mut out = Vec::new();
        for r in results.into_inner().unwrap_or_default() {
            out.push(r?);
        }
        // Rounds are applied in delay order, whatever order the threads finished in.
        out.sort_by_key(|(i, d, _)| (*i, *d));
        Ok(out)
    }

    /// Flies the margin of `s` as a process group and compares it with its in-process twin:
    /// `twin`, the search's own trial at that delay, or (none kept: the margin is no added delay)
    /// one flown now.
    fn confirm(&self, s: &Search, twin: Option<&Flown>) -> Result<Confirmation, TrialError> {
        let added = s.added(s.bracket.stable);
        let group = self.fly(&s.loops, added, Mode::Group)?;
        let identical = match twin {
            Some(t) => {
                trial::deterministic_bytes(&group.log)? == trial::deterministic_bytes(&t.log)?
            }
            None => {
                let t = self.fly(&s.loops, added, Mode::InProcess)?;
                let same =
                    trial::deterministic_bytes(&group.log)? == trial::deterministic_bytes(&t.log)?;
                trial::remove(&t);
                same
            }
        };
        Ok(Confirmation {
            verdict: group.verdict,
            identical_to_in_process: identical,
            log: group.log,
            run_id: group.run_id,
        })
    }
}

/// Removes a trial's files unless every trial is kept.
fn discard(f: &Flown, keep: bool) {
    if !keep {
        trial::remove(f);
    }
}

fn rounds_left(b: &Bracket, per: usize) -> u64 {
    if b.done() {
        return 0;
    }
    let gap = b.unstable.unwrap_or(b.max + 1).saturating_sub(b.stable) as f64;
    (gap.ln() / ((per + 1) as f64).ln()).ceil().max(1.0) as u64
}

fn remaining_estimate(searches: &[Search], jobs: usize) -> u64 {
    let open = searches.iter().filter(|s| !s.bracket.done()).count().max(1);
    let per = (jobs / open).max(1);
    searches
        .iter()
        .map(|s| rounds_left(&s.bracket, per) * per as u64)
        .sum()
}

fn progress_bar(enabled: bool, searches: &[Search], jobs: usize) -> indicatif::ProgressBar {
    if !enabled {
        return indicatif::ProgressBar::hidden();
    }
    let bar = indicatif::ProgressBar::new(remaining_estimate(searches, jobs));
    if let Ok(style) =
        indicatif::ProgressStyle::with_template("{spinner} margin [{bar:40}] {pos}/{len} trials")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

/// The report as a table, like study 002's Tables 2–3.
#[must_use]
pub fn table(r: &MarginReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "time-delay margins of {} (added delay, tick {} ms, searched up to {} s; {} trials on {} threads in {:.1} s)",
        r.scenario.display(),
        r.tick_s * 1e3,
        r.max_delay_s,
        r.trials,
        r.jobs,
        r.wall_s
    );
    let _ = writeln!(
        out,
        "criterion: {} — unstable when its peak over the last {} s exceeds {} × the {} s before (floor {:e}){}{}",
        r.criterion.signal,
        r.criterion.window_s,
        r.criterion.growth,
        r.criterion.window_s,
        r.criterion.floor,
        r.criterion
            .ceiling
            .map_or(String::new(), |c| format!(" or exceeds {c}")),
        if r.criterion.adaptation_off_is_unstable {
            ", or the adaptive law trips"
        } else {
            ""
        }
    );
    let width = r
        .rows
        .iter()
        .map(|row| row.loops.join(" + ").chars().count())
        .max()
        .unwrap_or(0)
        .max(5);
    let _ = writeln!(
        out,
        "{:<8} {:<7} {:<width$} {:>10} {:>10} {:>7}  confirmed",
        "kind", "broken", "loops", "margin s", "unstable", "trials"
    );
    for row in &r.rows {
        let kind = match row.nominal_s {
            Some(n) => format!("{}@{n}", row.kind),
            None => row.kind.to_string(),
        };
        let beyond = row
            .first_unstable_s
            .map_or_else(|| format!("> {}", r.max_delay_s), |u| format!("{u:.4}"));
        let confirmed = match &row.confirmation {
            None => "-".to_string(),
            Some(c) => format!(
                "{} as a group{}",
                if c.verdict.stable {
                    "stable"
                } else {
                    "UNSTABLE"
                },
                if c.identical_to_in_process {
                    ", records identical to in-process"
                } else {
                    ", RECORDS DIFFER from in-process"
                }
            ),
        };
        let breaking = match row.breaking {
            Breaking::Single => "single",
            Breaking::Pairs => "pair",
            Breaking::All => "all",
        };
        let _ = writeln!(
            out,
            "{kind:<8} {breaking:<7} {:<width$} {:>10.4} {beyond:>10} {:>7}  {confirmed}",
            row.loops.join(" + "),
            row.margin_s,
            row.trials
        );
    }
    out
}

/// The report as CSV: one line per row.
#[must_use]
pub fn csv(r: &MarginReport) -> String {
    use std::fmt::Write as _;
    let mut out = String::from(
        "kind,breaking,loops,nominal_s,margin_s,first_unstable_s,trials,confirmed_stable,identical_to_in_process\n",
    );
    for row in &r.rows {
        let b = match row.breaking {
            Breaking::Single => "single",
            Breaking::Pairs => "pairs",
            Breaking::All => "all",
        };
        let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x}"));
        let (cs, ci) = row
            .confirmation
            .as_ref()
            .map_or((String::new(), String::new()), |c| {
                (
                    c.verdict.stable.to_string(),
                    c.identical_to_in_process.to_string(),
                )
            });
        let _ = writeln!(
            out,
            "{},{b},{},{},{},{},{},{cs},{ci}",
            row.kind,
            row.loops.join(" "),
            opt(row.nominal_s),
            row.margin_s,
            opt(row.first_unstable_s),
            row.trials
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroloop_schemas::{NodeRole, Topic};
    use trial::LinkRef;

    #[test]
    fn link_sets_break_singly_in_pairs_and_all_each_once() {
        let l = |t| Loop {
            link: LinkRef {
                topic: t,
                consumer: NodeRole::Estimator,
            },
            channel: None,
        };
        let links = [
            l(Topic::Sensors),
            l(Topic::SurfacePositions),
            l(Topic::Tick),
        ];
        let sets = loop_sets(&links, &[Breaking::Single, Breaking::Pairs, Breaking::All]);
        assert_eq!(sets.len(), 3 + 3 + 1);
        let one = loop_sets(&links[..1], &[Breaking::Single, Breaking::All]);
        assert_eq!(one.len(), 1, "one link broken singly is all of them");
    }
}
