//! One token ring on its own, outside the latency table: `participants` processes, one mechanism,
//! one payload, one placement — the raw floor another bench measures beside its own figure (the
//! throughput bench's six-process ring beside the lockstep tick: same event mechanism, same
//! sample size, same placement, same number of processes).
//!
//! It runs on the engine's machinery — the same peers, line protocol, supervision, guard and
//! cleanup — so its round trip is measured exactly as a latency-table cell's is, and it adds the
//! participants' context switches, read around the measurement ([`crate::switches`]).
//!
//! Design decision: a builder of its own rather than a `Pattern` of the table with a participant
//! count. The table is every mechanism × pattern × placement × payload; a six-process pattern
//! there would add 72 cells to every latency run to serve one row of another bench, and a
//! caller that interleaves its own work (a lockstep run, then its ring) needs one measurement at
//! a time anyway.
use crate::engine::{measure_ring, plan_cell, BenchError, PeerProgram, Plan, RingPlan};
use crate::machine::Machine;
use crate::mechanisms::{hop_run, Mechanism, Payload, Placement};
use crate::stats::{Recorder, Summary};
use crate::switches::Switches;
use aeroloop_runtime::transport::RunId;
use std::sync::atomic::{AtomicU64, Ordering};

/// The most participants a ring may have.
pub const MAX_PARTICIPANTS: usize = 64;

/// Serial numbers of this process's rings, for their default run ids.
static SERIAL: AtomicU64 = AtomicU64::new(0);

/// A ring of `participants` processes passing one token around (builder setters, then
/// [`TokenRing::run`]).
#[derive(Debug, Clone)]
pub struct TokenRing {
    peer: PeerProgram,
    mechanism: Mechanism,
    payload: Payload,
    participants: usize,
    placement: Placement,
    iterations: u64,
    warmup: u64,
    run_id: Option<String>,
}

/// What one ring measured.
#[derive(Debug, Clone)]
pub struct RingResult {
    /// The mechanism.
    pub mechanism: Mechanism,
    /// What each hop carried.
    pub payload: Payload,
    /// Participants (= processes, = hops per round trip).
    pub participants: usize,
    /// Where they ran.
    pub placement: Placement,
    /// Every participant's core; empty when none was pinned.
    pub cores: Vec<usize>,
    /// The run id it ran under.
    pub run_id: String,
    /// Round trips run, warm-up included (every participant woke this many times).
    pub round_trips: u64,
    /// Every round trip after the warm-up (merge rounds with [`crate::stats::Merged`]).
    pub recorder: Recorder,
    /// The participants' context switches over their whole lives: start-up, the round trips
    /// (warm-up included) and teardown.
    pub switches: Switches,
}

impl RingResult {
    /// The round trip's figures per hop (round trip ÷ participants: the one-way hop).
    #[must_use]
    pub fn per_hop(&self) -> Summary {
        self.recorder.summary().per(self.participants as u64)
    }
}

impl TokenRing {
    /// A ring of `participants` over `mechanism` carrying `payload`; every participant pinned to
    /// one core, 2,000 round trips recorded after 200 of warm-up.
    #[must_use]
    pub fn new(
        peer: PeerProgram,
        mechanism: Mechanism,
        payload: Payload,
        participants: usize,
    ) -> Self {
        TokenRing {
            peer,
            mechanism,
            payload,
            participants,
            placement: Placement::OneCore,
            iterations: 2_000,
            warmup: 200,
            run_id: None,
        }
    }

    /// Where the participants run.
    #[must_use]
    pub fn placement(mut self, placement: Placement) -> Self {
        self.placement = placement;
        self
    }

    /// Round trips recorded (warm-up not included); at least 1.
    #[must_use]
    pub fn iterations(mut self, n: u64) -> Self {
        self.iterations = n;
        self
    }

    /// Round trips run and dropped before recording.
    #[must_use]
    pub fn warmup(mut self, n: u64) -> Self {
        self.warmup = n;
        self
    }

    /// The measurement's run id (lowercase letters, digits and '-'; short enough for a run id
    /// with `-h<hop>` appended). Default `r<pid>-<n>`, a new one for every run of this process.
    #[must_use]
    pub fn run_id(mut self, id: &str) -> Self {
        self.run_id = Some(id.to_string());
        self
    }

    fn check(&self, run: &str) -> Result<(), BenchError> {
        if !(2..=MAX_PARTICIPANTS).contains(&self.participants) {
            return Err(BenchError::Config(format!(
                "a ring needs 2 to {MAX_PARTICIPANTS} participants, not {}",
                self.participants
            )));
        }
        if self.iterations == 0 {
            return Err(BenchError::Config("iterations must be at least 1".into()));
        }
        if self.iterations.saturating_add(self.warmup) > 100_000_000 {
            return Err(BenchError::Config(
                "iterations + warm-up must be at most 100,000,000".into(),
            ));
        }
        // The guard names every hop's run too (`<run>-h<h>`).
        if RunId::new(&hop_run(run, self.participants - 1)).is_err() {
            return Err(BenchError::Config(format!(
                "run id {run:?}: use a-z, 0-9 and '-', short enough for a run id with \
                 \"-h{}\" appended",
                self.participants - 1
            )));
        }
        Ok(())
    }

    /// Runs the ring once: its participants started, run, reaped and cleaned up. The caller must
    /// reap no other child process meanwhile (the switches are this process's children totals).
    pub fn run(&self) -> Result<RingResult, BenchError> {
        let run = self.run_id.clone().unwrap_or_else(|| {
            format!(
                "r{}-{}",
                std::process::id() % 10_000_000,
                SERIAL.fetch_add(1, Ordering::Relaxed)
            )
        });
        self.check(&run)?;
        let affinity = Machine::read().affinity;
        let cores = match plan_cell(
            self.mechanism,
            self.participants,
            self.placement,
            self.payload,
            &affinity,
        ) {
            Plan::Run(cores) => cores,
            Plan::NotApplicable(why) => return Err(BenchError::NotApplicable(why)),
        };
        let round_trips = self.warmup + self.iterations;
        let before = Switches::of_reaped_children().map_err(BenchError::Switches)?;
        // Every participant is reaped before this returns, so its switches are in `after`.
        let rtts = measure_ring(
            &self.peer,
            &run,
            &RingPlan {
                mechanism: self.mechanism,
                payload: self.payload,
                participants: self.participants,
                cores: &cores,
                round_trips,
            },
        )?;
        let after = Switches::of_reaped_children().map_err(BenchError::Switches)?;
        let mut recorder = Recorder::new(self.warmup);
        recorder.record_all(&rtts)?;
        Ok(RingResult {
            mechanism: self.mechanism,
            payload: self.payload,
            participants: self.participants,
            placement: self.placement,
            cores,
            run_id: run,
            round_trips,
            recorder,
            switches: after.since(before),
        })
    }
}

/// The one-way hop of a ring: its round trip ÷ its participants.
#[must_use]
pub fn one_way_ns(round_trip_ns: f64, participants: usize) -> f64 {
    round_trip_ns / participants.max(1) as f64
}

/// A period in hops of a ring: `period ÷ (round trip ÷ participants)` — e.g. a lockstep tick
/// period in raw one-way hops. `None` when the hop is not a positive time.
#[must_use]
pub fn in_hops(period_ns: f64, round_trip_ns: f64, participants: usize) -> Option<f64> {
    let hop = one_way_ns(round_trip_ns, participants);
    (hop > 0.0 && hop.is_finite()).then(|| period_ns / hop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring() -> TokenRing {
        TokenRing::new(
            PeerProgram::this_binary().unwrap(),
            Mechanism::Iox2Semaphore,
            Payload::Sample(crate::mechanisms::SampleKind::Tick),
            6,
        )
    }

    #[test]
    fn a_period_is_counted_in_one_way_hops() {
        // A 48 µs round of six: 8 µs a hop; a 22 µs tick is 2.75 of them.
        assert_eq!(one_way_ns(48_000.0, 6), 8_000.0);
        let h = in_hops(22_000.0, 48_000.0, 6).unwrap();
        assert!((h - 2.75).abs() < 1e-12, "{h}");
        assert_eq!(in_hops(22_000.0, 0.0, 6), None);
        assert_eq!(in_hops(22_000.0, f64::NAN, 6), None);
    }

    #[test]
    fn bad_rings_are_refused() {
        assert!(ring().check("r1-0").is_ok());
        let small = TokenRing {
            participants: 1,
            ..ring()
        };
        assert!(matches!(small.check("r1-0"), Err(BenchError::Config(_))));
        assert!(matches!(
            ring().iterations(0).check("r1-0"),
            Err(BenchError::Config(_))
        ));
        assert!(ring().check("Bad Id").is_err());
        assert!(
            ring().check("twenty-two-bytes-long1").is_err(),
            "no room for -h5"
        );
    }
}
