//! Scenarios: loading a TOML file to a typed, validated value, or errors that name the file, the
//! line and the full dotted key, like a compiler's diagnostics.
//!
//! A scenario's top-level type belongs to the binary (it composes the runtime's sections below with
//! the components' configs), so [`load`] is generic over it and takes the semantic validation as a
//! closure. Loading runs three checks, each reported with its own [`ScenarioLoadError`] variant:
//! 1. TOML syntax ([`ScenarioLoadError::Syntax`]);
//! 2. structure against the type: unknown keys (every section is `deny_unknown_fields`), missing
//!    fields, wrong types ([`ScenarioLoadError::Structure`]);
//! 3. values: every [`ValueError`] the validation returns, all at once, each located in the file
//!    ([`ScenarioLoadError::Values`]).
//!
//! Design decision: validation returns key paths (`"nodes.plant.rate_divider"`) and this module
//! finds them in the parsed document's spans, instead of deserializing every field as
//! `toml::Spanned<T>`. The config types stay plain (cores take them as they are) and the location
//! logic lives in one place.
//!
//! ```
//! use aeroloop_runtime::scenario::{load_str, RunSection, ScenarioLoadError};
//! use std::path::Path;
//! #[derive(serde::Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Scenario { run: RunSection }
//! let text = "[run]\nname = \"hover\"\nduration_s = -1.0\n";
//! let err = load_str::<Scenario>(Path::new("x.toml"), text, |s| s.run.validate("run"))
//!     .err()
//!     .unwrap();
//! assert_eq!(err.to_string(), "x.toml:3:1: run.duration_s: must be finite and > 0, got -1");
//! ```
//!
//! Rooms: [`load`](load()) (syntax, structure, values located in the file), the runtime's own
//! sections (`[run]`, `[scheduler]`, `[nodes.<role>]`, `[[fault]]`) and `[[link]]`
//! ([`LinkSpec`], checked by [`validate_links`]), and the faults an operator injects into a
//! running group ([`Injection`], [`Target`]: the command line's words and the scheduler's
//! request).
mod injection;
mod links;
mod load;
mod sections;
#[cfg(test)]
mod tests;

pub use crate::time::network::LinkSpec;
pub use injection::{Injection, InjectionParseError, PartInjection, PartName, Target};
pub use links::validate_links;
pub use load::{load, load_str, Loaded, LocatedValueError, ScenarioLoadError, ValueError};
pub use sections::{
    CatchUp, Corruption, EstimateLoss, FailureResponse, FaultKind, FaultSection, LateResponse,
    LogDurability, NodeSection, NodesSection, OverrunPolicy, RateStep, RestartPolicy, RunMode,
    RunSection, SchedulerSection, WaitStrategy, DEFAULT_LOG_WINDOW, DEFAULT_TICK_BATCH,
    MAX_BASE_RATE_HZ, MAX_LOG_WINDOW, MAX_OVERRUN_WARN_FRAMES, MAX_PRIORITY,
    MAX_RESTART_BACKOFF_MS, MAX_RESTART_WINDOW_S, RESTARTABLE_ROLES,
};
