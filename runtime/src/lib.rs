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
//!
//! The pure parts can be driven without any process; the tick of a frame says who runs and which
//! upstream frame each link releases:
//!
//! ```
//! use aeroloop_runtime::topology::{standard_links, Topology};
//! use aeroloop_schemas::{NodeRole, Topic};
//! // 1 kHz base tick; estimator and controller every 10th tick; 1 s.
//! let topo = Topology::new(1000.0, [1, 1, 10, 10, 1, 1], standard_links(), 1.0).unwrap();
//! let tick = topo.tick(27);
//! assert!(tick.runs(NodeRole::Plant) && !tick.runs(NodeRole::Controller));
//! // The actuator sees the controller's command of frame 20; the plant the actuator's of frame 26.
//! assert_eq!(tick.release(Topic::ActuatorCommand, NodeRole::Actuator), Some(20));
//! assert_eq!(tick.release(Topic::SurfacePositions, NodeRole::Plant), Some(26));
//! ```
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
