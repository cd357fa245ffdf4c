//! aeroloop-runtime: the process side of aeroloop.
//!
//! Its rooms follow the architecture: [`time`] (base tick, rate groups, links, the tick of each
//! frame), [`node`] (what a node does in a frame, free of I/O), [`transport`] (samples and
//! doorbells over iceoryx2 shared memory — the only room that names iceoryx2), [`process`] (the
//! launcher, the scheduler, the step-core shells, the logger, and the in-process mode), [`log`]
//! (the log file: a frame's records, writer, reader, summary, export) and [`scenario`] (loading
//! with file:line:key diagnostics, and the runtime's own sections).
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
//! use aeroloop_runtime::time::{standard_links, Topology};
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
#![warn(unreachable_pub)]

pub mod log;
pub mod node;
pub mod process;
pub mod scenario;
pub mod time;
pub mod transport;
