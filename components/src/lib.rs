//! aeroloop-components: the blocks of the loop as pure step cores.
//!
//! What it holds, one room per family of blocks (each folder's `mod.rs` says what lives there):
//! - [`linear`]: plants that are linear in the state — study 001's scalar plant
//!   ([`ScalarPlant`]) and general state-space plants with uncertainty and scheduled changes;
//! - [`f16`](mod@f16): the Stevens & Lewis F-16 (tables, 6-DOF model, trim, linearisation);
//! - [`actuators`]: actuator models — study 001's first-order actuator ([`FirstOrderActuator`]),
//!   per-surface models with limits and failures, surface sets;
//! - [`sensors`]: noise, bias, quantisation, delay and sensor faults;
//! - [`estimator`]: the pass-through state estimate ([`PassThroughEstimator`]) and the config
//!   of what rides on it;
//! - [`ident`]: online identification — RLS, normalised gradient, study 001's ε estimator,
//!   ARX/ARMAX regressors, PRBS, off-trim, study 004's identification channel;
//! - [`adaptive`]: reference models, baselines and the adaptive controllers — study 001's scalar
//!   controller ([`ScalarController`]), the MRAC family, the inner and full-state loops, L1,
//!   anti-windup;
//! - [`redesign`]: polynomial tools, R-S-T pole placement and GPC with a redesign supervisor;
//! - [`math`]: Lyapunov, Riccati/LQR, ZOH discretisation, filters, projection, allocation;
//! - [`config`]: the validated-config machinery (every problem named by key);
//! - [`nodes`]: the adapters ([`PlantNode`], [`EstimatorNode`], [`ControllerNode`],
//!   [`ActuatorNode`], …) that make the cores [`aeroloop_schemas::StepCore`]s for the runtime.
//!
//! No core reads a clock, does I/O, touches IPC or allocates in its step; time arrives as values,
//! first in every `step` (`step(t, dt, inputs…)`).
//!
//! Design decision: each block is a numeric core with `f64` arguments (`step(t, dt, u)`) plus a
//! thin node adapter that maps samples to core calls. The alternative, cores implementing
//! `StepCore` directly on samples, was rejected: every maths test would have to build samples,
//! and the conventions of the loop (first frame, held inputs, which interval a frame covers)
//! would be scattered through the control laws instead of written once in [`nodes`].
//!
//! ```
//! use aeroloop_components::{FirstOrderActuator, FirstOrderActuatorConfig};
//! let config = FirstOrderActuatorConfig { epsilon: 0.1, lambda: -1.0, u0: 0.0, command_timeout: None };
//! assert!(config.validate().is_empty());
//! let mut act = FirstOrderActuator::new(&config)?;
//! let s = act.step(10.0, 1.0); // hold u_c = 1 for 10 s: u = 1 − e^{−1}
//! assert!((s.position - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
//! # Ok::<(), aeroloop_components::InvalidConfig>(())
//! ```
#![warn(missing_docs)]
#![warn(unreachable_pub)]

pub mod actuators;
pub mod adaptive;
pub mod config;
pub mod estimator;
pub mod f16;
pub mod ident;
pub mod linear;
pub mod math;
pub mod nodes;
pub mod redesign;
pub mod sensors;

pub use actuators::{ActuatorState, FirstOrderActuator, FirstOrderActuatorConfig};
pub use adaptive::reference::ReferenceConfig;
pub use adaptive::scalar::{
    AdaptiveLaw, CommandForm, ControllerOutput, EpsilonSource, LawGain, ScalarController,
    ScalarControllerConfig,
};
pub use config::{ConfigError, InvalidConfig};
pub use estimator::{PassThroughEstimator, PassThroughEstimatorConfig};
pub use linear::{ScalarPlant, ScalarPlantConfig};
pub use nodes::{
    ActuatorNode, AntiWindupNode, AntiWindupNodeConfig, ControllerNode, EstimatorNode,
    F16PlantConfig, F16PlantNode, InnerLoopNode, InnerLoopNodeConfig, L1Node, L1NodeConfig,
    LinearPlantNode, MiacNode, MiacNodeConfig, PilotInput, PilotShape, PlantNode, StateLoopNode,
    StateLoopNodeConfig, SurfaceSetNode,
};
