//! The process group and how it executes: the [`launcher`] spawns one process per role — the
//! [`scheduler`] that owns time, a [`shell`] around each step core, the [`logger`] — and supervises
//! them; [`inprocess`] runs the same cores, ticks and records in one thread instead.
//!
//! What every process shares (context, errors, start-up, waits, heartbeats, fault injection, the
//! wall clock) lives in [`common`], so no process module imports another; [`signals`] turns
//! termination requests into a flag the processes poll; [`sweep`] finds a run's processes and
//! removes what dead runs left, and [`inject`] signals a running group's processes from outside.
pub mod clock;
pub mod common;
pub mod inject;
pub mod inprocess;
pub mod launcher;
pub mod logger;
pub mod memory;
pub mod observer;
pub mod profile;
pub mod scheduler;
pub mod shell;
pub mod signals;
pub mod sweep;

pub use common::{incarnation_of, NodeContext, NodeError, Parts, INCARNATION_ENV};
