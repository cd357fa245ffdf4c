//! Termination requests (SIGTERM, SIGINT, SIGHUP, SIGQUIT) as a flag the shells poll between
//! waits: a closed terminal or a quit key stops a run as cleanly as Ctrl-C (the launcher still
//! reaps the group and removes its shared memory).
//!
//! iceoryx2's own signal handling is turned off ([`crate::transport::TransportBuilder`]) so that one
//! place owns signals; `signal-hook` sets the flag from the handler, async-signal-safely.
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();

/// Installs the handlers (idempotent). A failure to install is returned, not ignored.
pub fn install() -> std::io::Result<()> {
    let flag = FLAG.get_or_init(|| Arc::new(AtomicBool::new(false)));
    use signal_hook::consts::{SIGHUP, SIGINT, SIGQUIT, SIGTERM};
    for sig in [SIGTERM, SIGINT, SIGHUP, SIGQUIT] {
        signal_hook::flag::register(sig, Arc::clone(flag))?;
    }
    Ok(())
}

/// Whether a termination was requested since [`install`].
#[must_use]
pub fn termination_requested() -> bool {
    FLAG.get().is_some_and(|f| f.load(Ordering::Relaxed))
}
