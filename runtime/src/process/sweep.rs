//! Removing what dead runs left behind. A run's launcher removes its shared memory whatever
//! happened to the group — unless the launcher itself was killed (SIGKILL cannot be caught: its
//! children die with it through PR_SET_PDEATHSIG, but nobody is left to clean). `aeroloop clean`,
//! and every `aeroloop run` before it starts, sweep such runs: a run is removed only when no
//! process carries its run id, none of its iceoryx2 nodes is alive, and nothing of it changed
//! for `min_age` (a run that is starting has files before it has processes).
pub use super::common::processes_of;
use crate::transport::{
    cleanup_run, has_live_node, leftovers, newest_change_age, runs_present, CleanupReport, RunId,
};
use std::time::Duration;

/// What the sweep did with one run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SweepOutcome {
    /// Its resources were removed (or, dry, would be: the paths).
    Removed(CleanupReport),
    /// A dry sweep's list of what would be removed.
    WouldRemove(Vec<std::path::PathBuf>),
    /// Processes of the run are alive (their pids).
    Alive(Vec<u32>),
    /// An iceoryx2 node of the run is alive (or its state cannot be read).
    LiveNode,
    /// Something of the run changed this recently.
    Recent(Duration),
}

/// One run the sweep looked at.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Swept {
    /// The run.
    pub run: RunId,
    /// What became of it.
    pub outcome: SweepOutcome,
}

impl Swept {
    /// Whether the run's resources were (or would be) removed.
    #[must_use]
    pub fn removed(&self) -> bool {
        matches!(
            self.outcome,
            SweepOutcome::Removed(_) | SweepOutcome::WouldRemove(_)
        )
    }
}

/// Sweeps every run with resources on this machine; `dry` lists instead of removing.
#[must_use]
pub fn sweep(min_age: Duration, dry: bool) -> Vec<Swept> {
    runs_present()
        .into_iter()
        .map(|run| {
            let outcome = judge(&run, min_age, dry);
            Swept { run, outcome }
        })
        .collect()
}

fn judge(run: &RunId, min_age: Duration, dry: bool) -> SweepOutcome {
    let pids = processes_of(run);
    if !pids.is_empty() {
        return SweepOutcome::Alive(pids);
    }
    if has_live_node(run) {
        return SweepOutcome::LiveNode;
    }
    if let Some(age) = newest_change_age(run).filter(|a| *a < min_age) {
        return SweepOutcome::Recent(age);
    }
    if dry {
        SweepOutcome::WouldRemove(leftovers(run))
    } else {
        SweepOutcome::Removed(cleanup_run(run))
    }
}
