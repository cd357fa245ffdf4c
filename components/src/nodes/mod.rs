//! The cores as [`StepCore`](aeroloop_schemas::StepCore)s: the node adapters the runtime drives.
//!
//! A **node adapter** wraps one step core of this crate and makes it a `StepCore`: it decides
//! which entry of which input sample feeds which core call, what happens before a first sample
//! arrives, which interval a frame integrates over, which events a refused input or a withheld
//! output raises, and what goes into the output samples. The shell stamps the headers; the nodes
//! fill payloads.
//!
//! Why adapters rather than cores implementing `StepCore` directly: the cores' maths is tested
//! with plain numbers (closed forms, hand-computed updates), and the mapping between samples and
//! core calls is one concern of its own, written once here.
//!
//! The node kinds, one file each:
//! - plants: [`PlantNode`] (study 001's scalar plant, `scalar`), [`LinearPlantNode`]
//!   (`linear_plant`), [`F16PlantNode`] (the nonlinear F-16, trimmed in `new`; `f16`);
//! - the estimator: [`EstimatorNode`] (pass-through, ε estimator, RLS identification channels;
//!   `estimator`);
//! - controllers: [`ControllerNode`] (study 001's scalar controller, `scalar`), [`InnerLoopNode`]
//!   (study 000's inner loop, with air data for the sigma-pi terms; `inner_loop`),
//!   [`StateLoopNode`] (`state_loop`), [`L1Node`] (study 002, `l1`), [`AntiWindupNode`]
//!   (study 003, `anti_windup`), [`MiacNode`] (study 004, `miac`);
//! - actuators: [`ActuatorNode`] (study 001's first-order actuator, `scalar`), [`SurfaceSetNode`]
//!   (a set of per-surface actuator models, `surface_set`).
//!
//! What they share lives in `common` (the event constructor, [`PilotInput`] schedules, the
//! publishing of measurements and commands, the controller prologue that picks states from the
//! estimate by index); a node file imports from there, never from another node's file.
//!
//! Time convention shared by the nodes: a node's step at frame time `t` with period `dt`
//! covers `[t − dt, t]`. The plants and actuators integrate that interval with their input held
//! from before; the controllers advance their weights and reference models over it (with the
//! error of their previous step) before computing the command at `t`. Each node's first step
//! integrates nothing and outputs its initial state.
mod anti_windup;
mod common;
mod estimator;
mod f16;
mod inner_loop;
mod l1;
mod linear_plant;
mod miac;
mod scalar;
mod state_loop;
mod surface_set;

pub use anti_windup::{AntiWindupNode, AntiWindupNodeConfig};
pub use common::{PilotInput, PilotShape};
pub use estimator::EstimatorNode;
pub use f16::{F16Change, F16PlantConfig, F16PlantNode, EFFECTIVE_CONTROLS, MAX_CHANGES};
pub use inner_loop::{AirDataIndices, InnerLoopNode, InnerLoopNodeConfig};
pub use l1::{L1Node, L1NodeConfig};
pub use linear_plant::LinearPlantNode;
pub use miac::{InitialModelConfig, MiacDesignConfig, MiacNode, MiacNodeConfig, RstDesignConfig};
pub use scalar::{ActuatorNode, ControllerNode, PlantNode};
pub use state_loop::{EpsilonEstimate, StateLoopNode, StateLoopNodeConfig};
pub use surface_set::SurfaceSetNode;

#[cfg(test)]
mod tests;
