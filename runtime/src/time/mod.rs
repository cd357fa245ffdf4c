//! Time: the base tick, the rate groups and the links — which node runs in which frame and which
//! upstream frame each link releases to its consumer. Pure, and shared by the scheduler process
//! and the in-process runner, so both give a node the same inputs in the same frame. The network
//! model of a networked control system (link delays, loss, bus slots, cuts) lives in
//! [`network`]; [`Releases`] steps a run's link models and puts what they release in each tick.
pub mod network;
mod releases;
mod topology;

pub use releases::{Releases, MAX_INJECTED_CUTS};
pub use topology::{
    standard_links, Link, RateChange, Topology, TopologyError, MAX_FRAMES, MAX_HISTORY, STEP_ROLES,
};
