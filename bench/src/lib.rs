//! aeroloop-bench: measures latency honestly — one engine behind `aeroloop bench` and
//! `cargo bench --bench latency`.
//!
//! It runs the same two-process **ping-pong** and the same **four-hop pipeline** (a token passed
//! around a ring of four and back to the origin) over iceoryx2 with its default event, iceoryx2
//! with the semaphore event, aeroloop's own transport with real samples, iceoryx2 spinning,
//! Unix-domain datagram and stream sockets, UDP over loopback and crossbeam channels between
//! threads; for the real sample sizes and 4 KiB to 1 MiB; with every participant on one core and
//! spread over cores. Every cell is an HDR histogram of every round trip after the warm-up, and
//! every mechanism is interleaved round by round.
//!
//! Beside the table, a [`TokenRing`] runs one ring of any size on the same engine — one
//! mechanism, payload and placement, its round-trip histogram and its participants' context
//! switches (`switches`) — for a bench that measures its own figure against the raw floor in
//! the same sitting (the lockstep throughput bench's six-process ring).
//!
//! **This crate names iceoryx2 types directly** — the one exception to "only
//! `runtime/transport` names iceoryx2": it compares raw iceoryx2 with aeroloop's transport and
//! with sockets, so it must build raw iceoryx2 ports. It reuses the runtime's service variant
//! (`FastIpc`), run ids, configuration and cleanup, so what it leaves is removed the same way.
//!
//! Design decision: each participant of an inter-process ring is a **fresh process** started
//! from the bench's own binary (`<binary> bench-peer …`) for every measurement, and the engine
//! only supervises. The alternative, long-lived peers serving many measurements, was rejected:
//! a peer that outlives a failed measurement carries its state (half-drained queues, pinned
//! affinity, stale ports) into the next one, and a hung mechanism could not be stopped short of
//! killing the peer anyway. Starting afresh costs a few milliseconds per measurement, outside
//! the timed loop.
//!
//! Rooms: `stats` (histograms, percentiles, warm-up), `machine` (what the machine is),
//! `mechanisms` (the ring and each mechanism's two halves), `peer` (a participant's process),
//! `engine` (plan, interleave, supervise, clean up), `report` (ratios, table, JSON), `ring` (one
//! ring on its own), `switches` (context switches from `getrusage`), `scenario` (the latency
//! profile of a real scenario run: per-link hops, end to end, jitter, execution, per-process
//! memory).
//!
//! ```no_run
//! use aeroloop_bench::{Bench, PeerProgram};
//! # fn main() -> Result<(), aeroloop_bench::BenchError> {
//! // The running binary must hand `bench-peer …` to `aeroloop_bench::peer_main`.
//! let report = Bench::new(PeerProgram::this_binary()?)
//!     .quick()
//!     .run(|line| eprintln!("{line}"))?;
//! print!("{}", report.render());
//! # Ok(())
//! # }
//! ```
#![warn(missing_docs)]
#![warn(unreachable_pub)]

mod engine;
pub mod machine;
pub mod mechanisms;
mod peer;
pub mod report;
pub mod ring;
pub mod scenario;
pub mod stats;
pub mod switches;

pub use engine::{Bench, BenchError, MeasureError, PeerProgram, MAX_RUN_BASE};
pub use peer::{peer_main, run_as_peer_if_asked, PeerError, PEER_SUBCOMMAND};
pub use report::Report;
pub use ring::{RingResult, TokenRing};
