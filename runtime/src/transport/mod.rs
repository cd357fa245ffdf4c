//! Transport: typed iceoryx2 publishers, subscribers and doorbells for one run.
//!
//! Every port of a run is built here, through [`Transport`], so that every service gets the same
//! quality of service and every service name carries the run id (`aeroloop/<run id>/<topic>`).
//! Each run also gets its own iceoryx2 file prefix and root directory, so two runs (two tests) on one
//! machine share nothing and a run's leftovers can be found and removed ([`cleanup_run`]).
//!
//! Wake-ups go through one **doorbell** per node: an event service the node listens on, rung by every
//! producer whose output it consumes. The node blocks on its doorbell, then drains all its
//! subscribers. We use iceoryx2's semaphore-based counting event ([`FastIpc`]): it has no file
//! descriptor, so it cannot join a WaitSet, but a single doorbell needs none, and it halves the
//! default event's wake cost on one core (see `IOX2_NOTES.md`).
//!
//! This is the only room of the crate that names iceoryx2 types. Rooms: the service variant
//! (`service`), a run's identity and cleanup (`run`), the attachment that builds ports (`attach`),
//! the ports (`ports`) and the ports by data topic (`sets`), the alarm thread (`alarm`), the run's
//! command channel to the scheduler (`command`), and the errors (`error`).
mod alarm;
mod attach;
mod command;
mod error;
mod ports;
mod run;
mod service;
mod sets;

pub use alarm::Alarm;
pub use attach::{quiet_iceoryx2, Transport, TransportBuilder, OBSERVER_RESERVE};
pub use command::{CommandClient, CommandError, CommandServer};
pub use error::{IoError, TransportError};
pub use ports::{Doorbell, Publisher, Ring, Ringer, Rings, Subscriber};
pub use run::{
    cleanup_run, has_live_node, leftovers, newest_change_age, remove_dead_nodes, run_config,
    runs_present, services_of, CleanupReport, RunId, RunIdError, ServiceListing,
};
pub use service::{FastIpc, QueueDepth, Svc};
pub use sets::{
    drain, publish, publishers, subscribers, update_connections, Publishing, Subscribing,
};
