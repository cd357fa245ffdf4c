//! The alarm: a thread that rings a node's own doorbell periodically, so a node blocked on it looks
//! at signals and its watchdog even when no producer rings (iceoryx2 0.10's timed wait on the
//! semaphore event polls; see [`super::Doorbell::wait`]).
use super::attach::TransportBuilder;
use super::error::TransportError;
use super::ports::Ring;
use super::run::RunId;
use aeroloop_schemas::NodeRole;
use std::time::Duration;

/// Rings a node's doorbell every `period` from a thread of its own, so that a node blocked on its
/// doorbell looks at signals and its watchdog at least that often even when no producer rings.
/// Stops (and joins its thread) when dropped.
pub struct Alarm {
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Alarm {
    /// Starts ringing `node`'s doorbell of `run` every `period`.
    pub fn start(run: &RunId, node: NodeRole, period: Duration) -> Result<Alarm, TransportError> {
        use std::sync::atomic::{AtomicBool, Ordering};
        let stop = std::sync::Arc::new(AtomicBool::new(false));
        let (ready_tx, ready_rx) = std::sync::mpsc::channel();
        let (run, stop_flag) = (run.clone(), std::sync::Arc::clone(&stop));
        let thread = std::thread::Builder::new()
            .name(format!("{}-alarm", node.name()))
            .spawn(move || {
                // iceoryx2 ports are not Send: the thread makes its own node and notifier.
                let made = TransportBuilder::new(run, &format!("{}-alarm", node.name()))
                    .create()
                    .and_then(|t| t.ringer(node).map(|r| (t, r)));
                let (_transport, ringer) = match made {
                    Ok(x) => {
                        let _ = ready_tx.send(Ok(()));
                        x
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                        return;
                    }
                };
                while !stop_flag.load(Ordering::Relaxed) {
                    std::thread::sleep(period);
                    let _ = ringer.ring_as(Ring::Alarm);
                }
            })
            .map_err(|source| TransportError::AlarmThread {
                node: node.name(),
                source,
            })?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Alarm {
                stop,
                thread: Some(thread),
            }),
            Ok(Err(e)) => Err(e),
            Err(_) => Err(TransportError::AlarmGone { node: node.name() }),
        }
    }
}

impl Drop for Alarm {
    fn drop(&mut self) {
        self.stop.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
