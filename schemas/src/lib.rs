//! aeroloop-schemas: the contract between aeroloop's processes.
//!
//! Everything that crosses a process boundary is defined here and nowhere else: the common
//! [`Header`], the fixed-layout samples ([`Tick`], [`Sensors`], [`Estimate`], [`ActuatorCommand`],
//! [`SurfacePositions`], [`ControllerTelemetry`], [`Heartbeat`], [`Event`]), the [`Topic`] and
//! [`NodeRole`] names, per-sample validation, the step-core interface ([`StepCore`]) that the
//! components implement and the runtime drives, and the framing of the log's records.
//!
//! Design decision: samples are `#[repr(C)]` structs of arrays plus a length, with no pointers and
//! no heap, so that iceoryx2 can hand them across processes without serialisation. The alternative,
//! serialising serde types into byte buffers on every hop, was rejected: it costs a copy and an
//! encode per hop and moves the layout contract out of the type system. The same types derive serde
//! so the log can store them with postcard.
//!
//! iceoryx2's `ZeroCopySend` is derived only with the `zero-copy` feature, so the control laws in
//! `aeroloop-components` build without any iceoryx2 crate in their tree.
//!
//! ```
//! use aeroloop_schemas::{NodeRole, Sample, Sensors, Validate};
//! let mut s = Sensors::blank(NodeRole::Plant);
//! s.set(&[1.0, 2.0]).unwrap();
//! assert!(s.validate().is_ok());
//! s.y[0] = f64::NAN;
//! assert!(s.validate().is_err());
//! assert_eq!(NodeRole::Plant.name(), "plant");
//! ```
#![warn(missing_docs)]
#![warn(unreachable_pub)]

mod channels;
mod core;
mod events;
mod header;
pub mod record;
mod samples;
mod topic;
mod topics;
pub mod trimmed;
mod validate;

pub use crate::core::{FrameTime, StepCore};
pub use channels::Channels;
pub use events::{EventQueue, MAX_EVENTS_PER_STEP};
pub use header::{flags, Header};
pub use samples::*;
pub use topic::{NodeRole, Topic, NODE_ROLES};
pub use topics::{
    DataSample, Fill, Inputs, Latest, Outputs, PerTopic, SampleSink, Slot, Visit, VisitMut, Wire,
};
pub use validate::{SampleError, Validate};

/// Capacity of every state-sized array (sensors, estimate, reference model).
pub const MAX_STATES: usize = 16;
/// Capacity of every surface-sized array (actuator commands, surface positions).
pub const MAX_SURFACES: usize = 8;
/// Capacity of a tick's link table.
pub const MAX_LINKS: usize = 24;
/// Largest magnitude any physical value in a sample may take; beyond it a sample is out of range.
pub const MAX_ABS_VALUE: f64 = 1.0e9;
