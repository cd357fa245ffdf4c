//! The study-001 scalar adaptive controller: reference model, command law, adaptive law.
//!
//! Why here, with the MRAC family: it is the scalar case of the structure every law of
//! [`crate::adaptive`] flies — a reference model to track, a command that makes the nominal plant
//! follow it, a weight update on the tracking error — written in closed form for one state, so
//! study 001's comparison runs on exactly the equations of the paper. Config in `config`, the
//! core in `core`, its tests in `tests`.
//!
//! Why one core holds all four variants (two command forms × two adaptive laws): the study is a
//! comparison of exactly these variants on one plant, and a scenario switches between them by
//! config. They share the reference model, the tracking error and the weight update's shape;
//! splitting them into four cores would copy that shared part four times.
//!
//! Discretisation (stated once, tested in `tests`):
//! - the reference model is propagated **exactly** for the sine reference
//!   ([`ReferenceConfig`](crate::adaptive::reference::ReferenceConfig));
//! - the weights are updated by **forward Euler**: `Θ(t + dt) = Θ(t) + dt · Θ̇(t)`, with `Θ̇`
//!   evaluated from `e(t)`, `Φ(t)` and `Θ(t)`;
//! - the command at `t` uses `Θ(t)` (the weights before the update), so the command never depends
//!   on the measurement through the update of the same step.
mod config;
mod core;

pub use self::config::{AdaptiveLaw, CommandForm, EpsilonSource, LawGain, ScalarControllerConfig};
pub use self::core::{ControllerOutput, ScalarController};

#[cfg(test)]
mod tests;
