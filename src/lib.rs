//! aeroloop: the binary's library — the scenario type, the wiring of component cores into runtime
//! shells, and the command-line interface. `main.rs` only calls [`cli::main`].
//!
//! This is the one place that knows both the runtime and the components: the runtime drives any
//! `StepCore`, the components know nothing of processes, and [`wiring`] connects the two.
#![warn(missing_docs)]
#![warn(unreachable_pub)]

pub mod cli;
pub mod deploy;
pub mod design;
pub mod live;
pub mod margin;
pub(crate) mod observe;
pub mod overrides;
pub mod plot;
pub mod run;
pub mod scenario;
pub mod signals;
pub mod study;
pub mod trim;
pub mod wiring;
