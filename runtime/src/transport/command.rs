//! The run's command channel: an operator's request to the scheduler (`aeroloop inject`) and its
//! answer, over an iceoryx2 request-response service (`aeroloop/<run>/command`).
//!
//! Why request-response and not a topic: the sender is a short-lived process. A published sample
//! lives in its publisher's shared memory, which goes when the process exits — possibly before
//! the scheduler has read it; a request is answered, so the sender knows it arrived, and learns
//! the frame at which it was recorded. Both directions carry an [`Event`]: the request says what
//! is injected (its text) and for how long (its value), the answer the frame (its header) and
//! whether it was taken (its value, 1 or 0, the text saying why not).
use super::error::IoError;
use super::service::Svc;
use aeroloop_schemas::Event;
use iceoryx2::pending_response::PendingResponse;
use iceoryx2::port::client::Client;
use iceoryx2::port::server::Server;
use std::time::{Duration, Instant};

type Pending = PendingResponse<Svc, Event, (), Event, ()>;

/// The scheduler's end: requests in, answers out.
pub struct CommandServer {
    pub(super) port: Server<Svc, Event, (), Event, ()>,
    pub(super) service: String,
}

impl CommandServer {
    /// Answers every pending request with `answer(request)`.
    pub fn serve(&self, mut answer: impl FnMut(&Event) -> Event) -> Result<(), IoError> {
        while let Some(request) = self.port.receive().map_err(|source| IoError::Receive {
            service: self.service.clone(),
            source,
        })? {
            let reply = answer(request.payload());
            // A sender that gave up waiting is gone: its answer has nowhere to go.
            let _ = request.send_copy(reply);
        }
        Ok(())
    }
}

/// An operator's end: one request at a time, answered or timed out.
pub struct CommandClient {
    pub(super) port: Client<Svc, Event, (), Event, ()>,
    pub(super) service: String,
}

/// Why a request was not answered.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// Sending the request failed.
    #[error("sending a request on {service}: {reason}")]
    Send {
        /// Service name.
        service: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// Receiving the answer failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// No answer within the time given (the scheduler is stopped, hung or gone).
    #[error("no answer on {service} within {waited:?}")]
    Timeout {
        /// Service name.
        service: String,
        /// How long it waited.
        waited: Duration,
    },
}

impl CommandClient {
    /// Sends `request` and waits up to `patience` for its answer.
    pub fn request(&self, request: &Event, patience: Duration) -> Result<Event, CommandError> {
        let pending: Pending = self
            .port
            .send_copy(*request)
            .map_err(|e| CommandError::Send {
                service: self.service.clone(),
                reason: format!("{e:?}"),
            })?;
        let since = Instant::now();
        loop {
            let answer = pending.receive().map_err(|source| IoError::Receive {
                service: self.service.clone(),
                source,
            })?;
            if let Some(a) = answer {
                return Ok(*a.payload());
            }
            if since.elapsed() >= patience {
                return Err(CommandError::Timeout {
                    service: self.service.clone(),
                    waited: since.elapsed(),
                });
            }
            std::thread::sleep(Duration::from_micros(500));
        }
    }
}
