//! The flight-computer profile of a process: SCHED_FIFO priority for its main thread and locked
//! memory. What cannot be granted (no CAP_SYS_NICE / RLIMIT_RTPRIO, no CAP_IPC_LOCK /
//! RLIMIT_MEMLOCK) is reported by name, so the launcher can warn once — or refuse to start when
//! the scenario requires real time — before any process is started.
//!
//! Written against libc: `sched_setscheduler` and `mlockall` are two calls each, and the crates
//! that wrap them would add a dependency for little else.
use super::common::Profile;
use aeroloop_schemas::NodeRole;

/// What could not be granted: one line per item, naming the node and the reason.
pub type NotGranted = Vec<String>;

fn os_error() -> String {
    std::io::Error::last_os_error().to_string()
}

/// Sets the calling thread's scheduling to SCHED_FIFO at `priority`.
fn set_fifo(priority: u8) -> Result<(), String> {
    let param = libc::sched_param {
        sched_priority: i32::from(priority),
    };
    // SAFETY: sched_setscheduler(0, ...) changes only the calling thread's policy; the parameter
    // struct is ours and read only.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0 {
        Ok(())
    } else {
        Err(os_error())
    }
}

/// Applies `profile` to this process (memory lock) and its calling thread (priority).
pub fn apply(role: NodeRole, profile: &Profile) -> Result<(), NotGranted> {
    let mut denied = Vec::new();
    if profile.mlockall {
        // SAFETY: mlockall only changes how this process's pages are kept in memory.
        if unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } != 0 {
            denied.push(format!("{role}: mlockall ({})", os_error()));
        }
    }
    if let Some(p) = profile.priority {
        if let Err(e) = set_fifo(p) {
            denied.push(format!("{role}: SCHED_FIFO priority {p} ({e})"));
        }
    }
    if denied.is_empty() {
        Ok(())
    } else {
        Err(denied)
    }
}

/// Tries every profile of `nodes` without keeping anything: the priority on a throw-away thread,
/// the memory lock on this process (undone at once). Returns what would not be granted.
#[must_use]
pub fn probe(nodes: &[(NodeRole, Profile)]) -> NotGranted {
    let mut denied = Vec::new();
    for (role, profile) in nodes {
        if let Some(p) = profile.priority {
            let tried = std::thread::spawn(move || set_fifo(p)).join();
            match tried {
                Ok(Ok(())) => {}
                Ok(Err(e)) => denied.push(format!("{role}: SCHED_FIFO priority {p} ({e})")),
                Err(_) => denied.push(format!("{role}: SCHED_FIFO priority {p} (probe failed)")),
            }
        }
        if profile.mlockall {
            // SAFETY: locking and at once unlocking this process's memory has no other effect.
            let locked = unsafe { libc::mlockall(libc::MCL_CURRENT) } == 0;
            if locked {
                // SAFETY: as above.
                unsafe {
                    libc::munlockall();
                }
            } else {
                denied.push(format!("{role}: mlockall ({})", os_error()));
            }
        }
    }
    denied
}
