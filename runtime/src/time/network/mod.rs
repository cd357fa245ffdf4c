//! The network of a networked control system, per link: delay, loss, duplication, reordering,
//! bus slots and cuts, as a pure, seeded state machine owned by the topology.
//!
//! A **link** is a publisher topic as seen by one consumer. Its model, a [`LinkModel`], is
//! stepped once per base tick and says which upstream frame the consumer sees at that tick and
//! how ([`Release`]: new, held, lost, reordered, duplicate, and the delay it came with). The
//! samples themselves still travel at once over shared memory; the model only decides which of
//! them the tick releases, so the network acts on the blocks through the tick's link table,
//! from one seeded place, and is recorded in the log.
//!
//! Design decision: the model is a pure function of (plan, seed, link, ticks stepped), computed
//! by whoever issues ticks — the scheduler process, or the in-process runner — never by the
//! processes that carry the samples. The alternative, delaying the samples themselves on the
//! way (as netem delays live traffic), would make lockstep runs depend on scheduling and make
//! the multi-process and in-process runs differ; here they release the same frames, in real time
//! too. Randomness is counter-based ([`Generator`]): a number depends on (seed, link, frame,
//! purpose) only, not on what was drawn before.
//!
//! Rooms: `config` (the `[[link]]` description, its checks, the [`LinkPlan`] resolved for a
//! run), `generator`, `delay` (the distributions, the empirical file, netem's correlation),
//! `loss` (Bernoulli, Gilbert–Elliott), `bus` (the cyclic slot schedule) and `model` (the
//! state machine). Nothing here does I/O but reading an empirical delay file when a plan is
//! made, and nothing reads a clock.
//!
//! ```
//! use aeroloop_runtime::time::network::{LinkContext, LinkModel, LinkSpec, LinkStatus};
//! use aeroloop_schemas::{NodeRole, Topic};
//! use std::path::Path;
//! // The controller's command reaches the actuator 2.5 ms late, on a 1 ms base tick.
//! let mut spec = LinkSpec::ideal(Topic::ActuatorCommand, NodeRole::Actuator);
//! spec.known_delay_s = 0.0025;
//! let ctx = LinkContext { base_dt_ns: 1_000_000, duration_s: 1.0, base_dir: Path::new(".") };
//! let plan = spec.plan(&ctx).unwrap();
//! let mut link = LinkModel::builder(&plan).seed(42).create().unwrap();
//! let releases: Vec<_> = (0..4).map(|k| link.step(k, Some(k))).collect();
//! // Rounded up to 3 ticks: frame 0 is seen from tick 3.
//! assert_eq!(releases[2].frame, None);
//! assert_eq!((releases[3].frame, releases[3].status), (Some(0), LinkStatus::New));
//! assert_eq!(releases[3].delay_ticks, 3);
//! ```
mod bus;
mod config;
mod delay;
mod generator;
mod loss;
mod model;
#[cfg(test)]
mod tests;

pub use bus::{BusSpec, SlotSpec};
pub use config::{
    channel_capacity, check_links, sample_bytes, ChangeSpec, CutSpec, LinkConfigError, LinkContext,
    LinkPlan, LinkSpec, Policy,
};
pub use delay::{parse_empirical, read_empirical, DelaySpec, EmpiricalError};
pub use generator::{Generator, Purpose};
pub use loss::LossSpec;
pub use model::{LinkBuildError, LinkModel, LinkModelBuilder, LinkStatus, Release, MAX_IN_FLIGHT};
