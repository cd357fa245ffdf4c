//! The processes' clock: CLOCK_MONOTONIC in nanoseconds, and sleeping until an absolute deadline
//! on it — drift-free, since every deadline is computed from the run's start, never from the
//! previous wake-up.
//!
//! Written against libc directly: `clock_nanosleep` with `TIMER_ABSTIME` is one call, and the
//! crates that wrap it (nix, ...) would add a dependency for it alone.
use std::hint::spin_loop;

/// CLOCK_MONOTONIC now, ns (the same clock in every process of the machine).
#[must_use]
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec we own; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    (ts.tv_sec as u64)
        .saturating_mul(1_000_000_000)
        .saturating_add(ts.tv_nsec as u64)
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns`: in the kernel until `spin_ns` before it,
/// then spinning to it (for the last microseconds, where a wake-up from the kernel is too late).
/// Returns at once if the deadline has passed, and early when a termination is requested (the
/// caller looks at signals after it); other signals do not shorten the sleep.
pub fn sleep_until(deadline_ns: u64, spin_ns: u64) {
    let wake = deadline_ns.saturating_sub(spin_ns);
    let ts = libc::timespec {
        tv_sec: (wake / 1_000_000_000) as libc::time_t,
        tv_nsec: (wake % 1_000_000_000) as libc::c_long,
    };
    while monotonic_ns() < wake {
        // SAFETY: clock_nanosleep reads the timespec we own; with TIMER_ABSTIME the remainder
        // argument is unused and may be null.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if rc == libc::EINTR && super::signals::termination_requested() {
            return;
        }
    }
    if spin_ns > 0 {
        while monotonic_ns() < deadline_ns {
            spin_loop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_clock_moves_forward_and_a_past_deadline_does_not_sleep() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a && a > 0);
        // A deadline in the past returns at once (no assertion on how long: only that it does).
        sleep_until(a.saturating_sub(1_000_000), 0);
        let deadline = monotonic_ns() + 200_000;
        sleep_until(deadline, 50_000);
        assert!(monotonic_ns() >= deadline, "woke before the deadline");
    }
}
