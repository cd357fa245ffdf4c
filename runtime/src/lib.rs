//! aeroloop-runtime: the process side of aeroloop.
//!
//! It moves [`aeroloop_schemas`] samples between processes over iceoryx2 shared memory
//! ([`transport`]), owns time ([`scheduler`], [`topology`]), wraps step cores in process shells
//! ([`shell`]), launches and supervises a process group ([`launcher`]), runs the same cores in one
//! thread ([`inprocess`]), writes and reads the log ([`log`]) and loads scenarios ([`scenario`]).
//!
//! Design decision: the runtime never names a control law. It drives any
//! [`aeroloop_schemas::StepCore`]; the binary builds the cores from the scenario and hands them in.
//! The alternative, a runtime that constructs components itself, would tie every new law to a
//! runtime change and put iceoryx2 one `use` away from the control code.
#![warn(missing_docs)]

pub mod frame_log;
pub mod inprocess;
pub mod launcher;
pub mod log;
pub mod logger;
pub mod node;
pub mod scenario;
pub mod scheduler;
pub mod shell;
pub mod signals;
pub mod topology;
pub mod transport;
