//! aeroloop-components: the blocks of the loop as pure step cores.
//!
//! What it holds: the study-001 scalar benchmark's blocks — the plant ([`ScalarPlant`]), the
//! first-order actuator ([`FirstOrderActuator`]), a pass-through estimator
//! ([`PassThroughEstimator`]) and the adaptive controller ([`ScalarController`]: slow-actuator or
//! unmodified command, MRAC or OCM) — each with a typed, validated config, and the adapters
//! ([`PlantNode`], [`EstimatorNode`], [`ControllerNode`], [`ActuatorNode`]) that make them
//! [`aeroloop_schemas::StepCore`]s for the runtime. No core reads a clock, does I/O, touches IPC
//! or allocates in its step; time arrives as values.
//!
//! Design decision: each block is a numeric core with `f64` arguments (`step(u, t, dt)`) plus a
//! thin node adapter that maps samples to core calls. The alternative, cores implementing
//! `StepCore` directly on samples, was rejected: every maths test would have to build samples,
//! and the conventions of the loop (first frame, held inputs, which interval a frame covers)
//! would be scattered through the control laws instead of written once in [`nodes`].
//!
//! ```
//! use aeroloop_components::{FirstOrderActuator, FirstOrderActuatorConfig};
//! let config = FirstOrderActuatorConfig { epsilon: 0.1, lambda: -1.0, u0: 0.0 };
//! assert!(config.validate().is_empty());
//! let mut act = FirstOrderActuator::new(&config)?;
//! let s = act.step(1.0, 10.0); // hold u_c = 1 for 10 s: u = 1 − e^{−1}
//! assert!((s.position - (1.0 - (-1.0f64).exp())).abs() < 1e-12);
//! # Ok::<(), aeroloop_components::InvalidConfig>(())
//! ```
#![warn(missing_docs)]

pub mod actuator;
pub mod actuators;
pub mod adaptive;
pub mod config;
pub mod controller;
pub mod estimator;
pub mod f16;
pub mod ident;
pub mod linear;
pub mod math;
pub mod nodes;
pub mod plant;
pub mod redesign;
pub mod reference;
pub mod sensors;

pub use actuator::{ActuatorState, FirstOrderActuator, FirstOrderActuatorConfig};
pub use config::{ConfigError, InvalidConfig};
pub use controller::{
    AdaptiveLaw, CommandForm, ControllerOutput, EpsilonSource, LawGain, ScalarController,
    ScalarControllerConfig,
};
pub use estimator::{PassThroughEstimator, PassThroughEstimatorConfig};
pub use nodes::{
    ActuatorNode, AntiWindupNode, AntiWindupNodeConfig, ControllerNode, EstimatorNode,
    F16PlantConfig, F16PlantNode, InnerLoopNode, InnerLoopNodeConfig, L1Node, L1NodeConfig,
    LinearPlantNode, MiacNode, MiacNodeConfig, PilotInput, PilotShape, PlantNode, StateLoopNode,
    StateLoopNodeConfig, SurfaceSetNode,
};
pub use plant::{ScalarPlant, ScalarPlantConfig};
pub use reference::ReferenceConfig;
