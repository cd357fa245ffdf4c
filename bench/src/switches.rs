//! Context switches, measured rather than estimated: what `getrusage(RUSAGE_CHILDREN)` counts for
//! the processes a bench started and reaped.
//!
//! A process that blocks (on its doorbell, a futex, a pipe, a sleep) gives its CPU up: one
//! **voluntary** switch, so every wake-up of a blocked process ends one. A process taken off a CPU
//! while it could still run (its time slice over, a woken process preferred) is an **involuntary**
//! switch. The kernel counts both per thread and sums them per process.
//!
//! Why `RUSAGE_CHILDREN`: when a parent reaps a child, the kernel adds the child's counts — every
//! thread's, and its own reaped children's — to the parent's children totals. A bench that reaps
//! `aeroloop run`, whose launcher reaps its node processes, therefore sees the whole group's
//! switches in one number, and the engine, which reaps a ring's peers, sees theirs. The
//! alternative, reading `/proc/<pid>/status` of every process while it lives, was rejected: it
//! needs the pids of grandchildren, and misses what a process does between the last read and its
//! exit.
//!
//! The price: the counts are of whole processes, start-up and teardown included, and of every
//! child reaped between two readings (the caller must reap no other child meanwhile). What the
//! work itself costs is the difference against a baseline — the same thing run as briefly as it
//! can be — per unit of work beyond the baseline's ([`per_event`]).
use serde::Serialize;

/// Context switches: voluntary (the process blocked) and involuntary (it was preempted).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Switches {
    /// Switches where the process gave the CPU up to wait.
    pub voluntary: u64,
    /// Switches where the process was taken off a CPU while runnable.
    pub involuntary: u64,
}

impl Switches {
    /// The totals of every child this process has reaped so far (and of their reaped
    /// descendants), from `getrusage(RUSAGE_CHILDREN)`.
    pub fn of_reaped_children() -> Result<Switches, std::io::Error> {
        // SAFETY: rusage is plain old data; getrusage fills the one we own and we read it only
        // on success.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut usage) } != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Switches {
            voluntary: u64::try_from(usage.ru_nvcsw).unwrap_or(0),
            involuntary: u64::try_from(usage.ru_nivcsw).unwrap_or(0),
        })
    }

    /// What was added since `earlier` (a reading of the same totals); zero where a count went
    /// down, which totals never do.
    #[must_use]
    pub fn since(self, earlier: Switches) -> Switches {
        Switches {
            voluntary: self.voluntary.saturating_sub(earlier.voluntary),
            involuntary: self.involuntary.saturating_sub(earlier.involuntary),
        }
    }
}

/// Context switches per unit of work (a tick, a round trip).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PerEvent {
    /// Voluntary switches per unit.
    pub voluntary: f64,
    /// Involuntary switches per unit.
    pub involuntary: f64,
}

/// The switches per unit of work of `run` (`events` units) beyond a `baseline` of the same kind
/// (`baseline_events` units): `(run − baseline) / (events − baseline_events)`, so start-up and
/// teardown, which both pay, cancel. Signed: a baseline that happened to switch more than the
/// run gives a negative share rather than a hidden zero. `None` when the run did no more work
/// than the baseline.
#[must_use]
pub fn per_event(
    run: Switches,
    events: u64,
    baseline: Switches,
    baseline_events: u64,
) -> Option<PerEvent> {
    let units = events.checked_sub(baseline_events).filter(|&u| u > 0)? as f64;
    let share = |a: u64, b: u64| (a as f64 - b as f64) / units;
    Some(PerEvent {
        voluntary: share(run.voluntary, baseline.voluntary),
        involuntary: share(run.involuntary, baseline.involuntary),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sw(voluntary: u64, involuntary: u64) -> Switches {
        Switches {
            voluntary,
            involuntary,
        }
    }

    #[test]
    fn start_up_cancels_against_the_baseline() {
        // 2,000 switches of start-up and teardown in both; 3.2 voluntary and 0.1 involuntary per
        // tick beyond: 20,001 ticks against the baseline's 2.
        let baseline = sw(2_000, 300);
        let run = sw(2_000 + 64_000, 300 + 2_000);
        let per = per_event(run, 20_002, baseline, 2).unwrap();
        assert!((per.voluntary - 3.2).abs() < 1e-12, "{per:?}");
        assert!((per.involuntary - 0.1).abs() < 1e-12, "{per:?}");
    }

    #[test]
    fn a_noisy_baseline_shows_as_a_negative_share() {
        let per = per_event(sw(100, 10), 11, sw(110, 10), 1).unwrap();
        assert!((per.voluntary + 1.0).abs() < 1e-12, "{per:?}");
        assert_eq!(per.involuntary, 0.0);
    }

    #[test]
    fn no_work_beyond_the_baseline_has_no_share() {
        assert_eq!(per_event(sw(5, 5), 2, sw(1, 1), 2), None);
        assert_eq!(per_event(sw(5, 5), 1, sw(1, 1), 2), None);
    }

    #[test]
    fn readings_subtract_and_never_wrap() {
        assert_eq!(sw(10, 4).since(sw(7, 1)), sw(3, 3));
        assert_eq!(sw(1, 1).since(sw(7, 0)), sw(0, 1));
    }

    #[test]
    fn this_process_can_read_its_children() {
        // Only that the call works: the counts depend on what the test runner reaped.
        let a = Switches::of_reaped_children().unwrap();
        let b = Switches::of_reaped_children().unwrap();
        assert!(b.voluntary >= a.voluntary && b.involuntary >= a.involuntary);
    }
}
