//! The engine: plans every cell (mechanism × pattern × placement × payload), runs them
//! interleaved round by round (A B C … A B C …), and collects each cell's samples.
//!
//! Why interleaved and not one cell after another: single runs on these machines vary by ±40 %
//! (another tenant, a frequency change), and a drift that lasts a minute would otherwise land on
//! one mechanism only. Every round visits every cell once, so a drift spreads over all of them,
//! and the per-round medians show how much a cell moved.
//!
//! Each measurement starts its participants afresh, one after the other (each ready before the
//! next starts, so no two create the same iceoryx2 service at once), under a run id of its own.
//! A [`Measurement`] guard kills whatever is left of it and removes its shared memory
//! (`cleanup_run`) when dropped — after success, on an error, and while unwinding from a panic;
//! the peers' `PR_SET_PDEATHSIG` covers an engine killed outright.
use crate::machine::Machine;
use crate::mechanisms::{
    probe_datagram_limit, Mechanism, Pattern, Payload, Placement, RingSpec, SampleKind,
};
use crate::peer::PEER_SUBCOMMAND;
use crate::report::{CellResult, Report, RunConfig, Status};
use crate::stats::{Merged, Recorder, StatsError};
use aeroloop_runtime::transport::{cleanup_run, RunId};
use std::ffi::OsString;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// How long a participant may take to get ready.
const READY_TIMEOUT: Duration = Duration::from_secs(20);
/// How long a measurement may take beyond its round trips' own allowance.
const RUN_TIMEOUT: Duration = Duration::from_secs(30);
/// The allowance per round trip (generous: a loaded machine, a 1 MiB pipeline).
const PER_ROUND_TRIP: Duration = Duration::from_millis(5);
/// How long participants get to exit after the engine hangs up.
const EXIT_TIMEOUT: Duration = Duration::from_secs(5);
/// The longest measurement base id (a measurement adds `-<n>-h<h>`, and a run id has 24 bytes).
pub const MAX_RUN_BASE: usize = 12;

/// What went wrong in a bench.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A setting is out of range (bad input: exit code 2 at the binary's edge).
    #[error("{0}")]
    Config(String),
    /// The peer program could not be found.
    #[error("cannot find the bench's own binary")]
    Exe(#[source] std::io::Error),
    /// A histogram refused a sample.
    #[error("statistics")]
    Stats(#[from] StatsError),
    /// The JSON could not be written.
    #[error("writing {path}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// The report could not be serialised.
    #[error("serialising the report")]
    Json(#[source] serde_json::Error),
    /// A [`crate::TokenRing`] cannot run on this machine or with this payload; why.
    #[error("{0}")]
    NotApplicable(String),
    /// A [`crate::TokenRing`]'s measurement failed.
    #[error("the ring's measurement")]
    Measure(#[from] MeasureError),
    /// The context switches could not be read (`getrusage`).
    #[error("reading the context switches")]
    Switches(#[source] std::io::Error),
}

/// Why one measurement failed (in the latency table the cell is reported failed and the bench
/// goes on; a [`crate::TokenRing`] returns it).
#[derive(Debug, thiserror::Error)]
pub enum MeasureError {
    /// A participant's process could not be started.
    #[error("cannot start participant {index}: {source}")]
    Spawn {
        /// The participant.
        index: usize,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A participant reported an error (`error <message>`) or exited early.
    #[error("{message} (participant {index})")]
    Peer {
        /// The participant.
        index: usize,
        /// What it said.
        message: String,
    },
    /// A participant said something outside the line protocol.
    #[error("participant {index} said {line:?}")]
    Protocol {
        /// The participant.
        index: usize,
        /// The line.
        line: String,
    },
    /// A participant did not answer in time.
    #[error("timed out waiting for {what}")]
    Timeout {
        /// What was awaited.
        what: String,
    },
    /// The origin's round-trip line held something that is not a number.
    #[error("a round-trip time {0:?} is not a number")]
    Sample(String),
    /// The measurement's run id is not a valid run id.
    #[error("bad run id: {0}")]
    RunId(String),
    /// The pipe to a participant failed.
    #[error("talking to participant {index}: {source}")]
    Pipe {
        /// The participant.
        index: usize,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

/// How to start a peer: the program and the arguments before `--run-id`.
#[derive(Debug, Clone)]
pub struct PeerProgram {
    program: PathBuf,
    args: Vec<OsString>,
}

impl PeerProgram {
    /// The running binary itself, as `<this binary> bench-peer` (it must dispatch that
    /// subcommand to [`crate::peer_main`]).
    pub fn this_binary() -> Result<Self, BenchError> {
        Ok(PeerProgram {
            program: std::env::current_exe().map_err(BenchError::Exe)?,
            args: vec![PEER_SUBCOMMAND.into()],
        })
    }
}

/// A bench: its settings (builder setters) and [`Bench::run`].
#[derive(Debug, Clone)]
pub struct Bench {
    peer: PeerProgram,
    rounds: u32,
    iterations: u64,
    warmup: u64,
    payloads: Vec<Payload>,
    quick: bool,
    run_base: String,
}

impl Bench {
    /// The full bench: 5 rounds of 2,000 round trips after 200 of warm-up, every payload.
    #[must_use]
    pub fn new(peer: PeerProgram) -> Self {
        Bench {
            peer,
            rounds: 5,
            iterations: 2_000,
            warmup: 200,
            payloads: Payload::all(),
            quick: false,
            run_base: format!("b{}", std::process::id() % 10_000_000),
        }
    }

    /// The smoke-test size: 1 round of 200 round trips after 20 of warm-up, over the sensors
    /// sample and 1 MiB (which exercises every "n/a"). Later setters override.
    #[must_use]
    pub fn quick(mut self) -> Self {
        self.quick = true;
        self.rounds = 1;
        self.iterations = 200;
        self.warmup = 20;
        self.payloads = vec![
            Payload::Sample(SampleKind::Sensors),
            Payload::Bytes(1 << 20),
        ];
        self
    }

    /// Rounds (every cell once per round).
    #[must_use]
    pub fn rounds(mut self, n: u32) -> Self {
        self.rounds = n;
        self
    }

    /// Round trips recorded per cell and round (warm-up not included).
    #[must_use]
    pub fn iterations(mut self, n: u64) -> Self {
        self.iterations = n;
        self
    }

    /// Round trips run and dropped before recording, per cell and round.
    #[must_use]
    pub fn warmup(mut self, n: u64) -> Self {
        self.warmup = n;
        self
    }

    /// The payloads.
    #[must_use]
    pub fn payloads(mut self, p: Vec<Payload>) -> Self {
        self.payloads = p;
        self
    }

    /// The base of every measurement's run id (`<base>-<n>`): lowercase letters, digits and
    /// '-', at most [`MAX_RUN_BASE`] bytes. Default `b<pid>`.
    #[must_use]
    pub fn run_base(mut self, base: &str) -> Self {
        self.run_base = base.to_string();
        self
    }

    fn check(&self) -> Result<(), BenchError> {
        if self.rounds == 0 {
            return Err(BenchError::Config("rounds must be at least 1".into()));
        }
        if self.iterations == 0 {
            return Err(BenchError::Config("iterations must be at least 1".into()));
        }
        if self.iterations.saturating_add(self.warmup) > 100_000_000 {
            return Err(BenchError::Config(
                "iterations + warm-up must be at most 100,000,000".into(),
            ));
        }
        if self.payloads.is_empty() {
            return Err(BenchError::Config("no payload to measure".into()));
        }
        if self.run_base.len() > MAX_RUN_BASE
            || RunId::new(&format!("{}-0-h0", self.run_base)).is_err()
        {
            return Err(BenchError::Config(format!(
                "run id {:?}: use 1 to {MAX_RUN_BASE} of a-z, 0-9 and '-'",
                self.run_base
            )));
        }
        Ok(())
    }

    /// Runs every cell, interleaved, and returns the report. `progress` hears one line per
    /// round and per failed measurement.
    pub fn run(&self, mut progress: impl FnMut(&str)) -> Result<Report, BenchError> {
        self.check()?;
        let mut machine = Machine::read();
        let cells = self.plan(&machine.affinity);
        let mut state: Vec<CellState> = cells.iter().map(|_| CellState::default()).collect();
        let mut serial = 0u64;
        for round in 0..self.rounds {
            let started = Instant::now();
            for (cell, st) in cells.iter().zip(state.iter_mut()) {
                let Plan::Run(cores) = &cell.plan else {
                    continue;
                };
                if st.failure.is_some() {
                    continue;
                }
                serial += 1;
                match self.measure(cell, cores, serial) {
                    Ok(rtts) => {
                        let mut rec = Recorder::new(self.warmup);
                        rec.record_all(&rtts)?;
                        st.round_medians.push(rec.summary().p50_ns);
                        st.merged.add(&rec)?;
                    }
                    Err(e) => {
                        progress(&format!(
                            "{} {} {} {}: failed: {e}",
                            cell.mechanism.name(),
                            cell.pattern.name(),
                            cell.placement.name(),
                            cell.payload.label()
                        ));
                        st.failure = Some(e.to_string());
                    }
                }
            }
            machine.note_load();
            progress(&format!(
                "round {}/{} done in {:.1} s",
                round + 1,
                self.rounds,
                started.elapsed().as_secs_f64()
            ));
        }
        machine.finish();
        let results = cells
            .into_iter()
            .zip(state)
            .map(|(cell, st)| {
                let status = match (&cell.plan, st.failure) {
                    (Plan::NotApplicable(why), _) => Status::NotApplicable(why.clone()),
                    (Plan::Run(_), Some(why)) => Status::Failed(why),
                    (Plan::Run(_), None) => Status::Ok,
                };
                let ok = status == Status::Ok;
                CellResult::new(
                    cell.mechanism,
                    cell.pattern,
                    cell.placement,
                    cell.payload,
                    status,
                    ok.then(|| st.merged.summary()),
                    st.round_medians,
                )
            })
            .collect();
        Ok(Report::new(
            machine,
            RunConfig {
                rounds: self.rounds,
                iterations: self.iterations,
                warmup: self.warmup,
                quick: self.quick,
            },
            results,
        ))
    }

    /// Every cell in table order, each with its plan: the cores of its participants, or why it
    /// cannot run here.
    fn plan(&self, affinity: &[usize]) -> Vec<Cell> {
        let mut cells = Vec::new();
        for pattern in Pattern::ALL {
            for placement in Placement::ALL {
                for &payload in &self.payloads {
                    for mechanism in Mechanism::ALL {
                        let plan = plan_cell(
                            mechanism,
                            pattern.participants(),
                            placement,
                            payload,
                            affinity,
                        );
                        cells.push(Cell {
                            mechanism,
                            pattern,
                            placement,
                            payload,
                            plan,
                        });
                    }
                }
            }
        }
        cells
    }

    /// One measurement of `cell`: its participants started, connected, run and stopped; the
    /// origin's round-trip times.
    fn measure(&self, cell: &Cell, cores: &[usize], serial: u64) -> Result<Vec<u64>, MeasureError> {
        measure_ring(
            &self.peer,
            &format!("{}-{serial}", self.run_base),
            &RingPlan {
                mechanism: cell.mechanism,
                payload: cell.payload,
                participants: cell.pattern.participants(),
                cores,
                round_trips: self.warmup + self.iterations,
            },
        )
    }
}

/// What one ring measurement runs: a cell's mechanism, payload, participants and cores, and how
/// many round trips (warm-up included).
pub(crate) struct RingPlan<'a> {
    pub(crate) mechanism: Mechanism,
    pub(crate) payload: Payload,
    pub(crate) participants: usize,
    /// Every participant's core; empty when nobody is pinned.
    pub(crate) cores: &'a [usize],
    pub(crate) round_trips: u64,
}

/// One measurement under the run id `run`: the participants started one by one, connected, run
/// and stopped — every one of them reaped (or killed and reaped) and the run's shared memory
/// removed before this returns, whatever happened; the origin's round-trip times.
pub(crate) fn measure_ring(
    peer: &PeerProgram,
    run: &str,
    plan: &RingPlan<'_>,
) -> Result<Vec<u64>, MeasureError> {
    let k = plan.participants;
    let mut guard = Measurement::new(run, k)?;
    let processes = if plan.mechanism.in_one_process() {
        1
    } else {
        k
    };
    let round_trips = plan.round_trips;
    let (lines_tx, lines) = mpsc::channel::<(usize, Option<String>)>();

    let mut addresses = Vec::with_capacity(processes);
    for index in 0..processes {
        let spec = RingSpec {
            mechanism: plan.mechanism,
            payload: plan.payload,
            participants: k,
            index,
            run: run.to_string(),
            cores: plan.cores.to_vec(),
            round_trips,
        };
        guard.spawn(peer, &spec, lines_tx.clone())?;
        let line = expect_line(&lines, index, Instant::now() + READY_TIMEOUT, "ready")?;
        let address = line
            .strip_prefix("ready ")
            .ok_or_else(|| MeasureError::Protocol {
                index,
                line: line.clone(),
            })?;
        addresses.push(address.to_string());
    }
    drop(lines_tx);
    for index in 0..processes {
        let next = &addresses[(index + 1) % processes];
        guard.tell(index, &format!("go {next}"))?;
    }

    let deadline = Instant::now()
        + RUN_TIMEOUT
        + PER_ROUND_TRIP.saturating_mul(u32::try_from(round_trips).unwrap_or(u32::MAX));
    let mut rtts = None;
    let mut done = 0;
    while done < processes {
        let (index, line) = next_line(&lines, deadline, "the round trips")?;
        match line {
            Some(l) if index == 0 && l.starts_with("rtt") => {
                rtts = Some(parse_rtts(&l)?);
                done += 1;
            }
            Some(l) if index != 0 && l == "done" => done += 1,
            Some(l) => return Err(peer_said(index, l)),
            None => {
                return Err(MeasureError::Peer {
                    index,
                    message: "exited early".into(),
                })
            }
        }
    }
    guard.finish();
    rtts.ok_or_else(|| MeasureError::Timeout {
        what: "the origin's round trips".into(),
    })
}

/// Whether and where a ring of `k` participants runs.
pub(crate) fn plan_cell(
    mechanism: Mechanism,
    k: usize,
    placement: Placement,
    payload: Payload,
    affinity: &[usize],
) -> Plan {
    let Some(cores) = placement.cores(k, affinity) else {
        return Plan::NotApplicable(format!(
            "{} needs 2 cores, the affinity set has {}",
            placement.name(),
            affinity.len()
        ));
    };
    if mechanism == Mechanism::Aeroloop && matches!(payload, Payload::Bytes(_)) {
        return Plan::NotApplicable(
            "aeroloop's transport carries only the schemas' samples".into(),
        );
    }
    if mechanism.spins() {
        if placement == Placement::OneCore {
            return Plan::NotApplicable(
                "spinning on one shared core waits out the scheduler's time slice".into(),
            );
        }
        if affinity.len() < k {
            return Plan::NotApplicable(format!(
                "spinning needs a core per participant ({k}), the affinity set has {}",
                affinity.len()
            ));
        }
    }
    if let Some(why) = probe_datagram_limit(mechanism, payload.size()) {
        return Plan::NotApplicable(why);
    }
    Plan::Run(cores)
}

struct Cell {
    mechanism: Mechanism,
    pattern: Pattern,
    placement: Placement,
    payload: Payload,
    plan: Plan,
}

pub(crate) enum Plan {
    Run(Vec<usize>),
    NotApplicable(String),
}

#[derive(Default)]
struct CellState {
    merged: Merged,
    round_medians: Vec<u64>,
    failure: Option<String>,
}

/// The participants of one measurement and its run ids; dropping it kills what is left and
/// removes the shared memory.
struct Measurement {
    children: Vec<Child>,
    stdins: Vec<Option<ChildStdin>>,
    runs: Vec<RunId>,
}

impl Measurement {
    fn new(run: &str, hops: usize) -> Result<Self, MeasureError> {
        let id = |s: String| RunId::new(&s).map_err(|e| MeasureError::RunId(e.to_string()));
        let mut runs = vec![id(run.to_string())?];
        for h in 0..hops {
            runs.push(id(crate::mechanisms::hop_run(run, h))?);
        }
        Ok(Measurement {
            children: Vec::new(),
            stdins: Vec::new(),
            runs,
        })
    }

    fn spawn(
        &mut self,
        peer: &PeerProgram,
        spec: &RingSpec,
        lines: mpsc::Sender<(usize, Option<String>)>,
    ) -> Result<(), MeasureError> {
        let index = spec.index;
        let spawn_err = |source| MeasureError::Spawn { index, source };
        let json = serde_json::to_string(spec)
            .map_err(|e| spawn_err(std::io::Error::other(e.to_string())))?;
        let mut cmd = Command::new(&peer.program);
        cmd.args(&peer.args)
            .arg("--run-id")
            .arg(&spec.run)
            .arg(json)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        let engine = std::process::id();
        // SAFETY: prctl and getppid are async-signal-safe and touch no memory of the parent;
        // prctl only asks the kernel to kill this child when the engine dies.
        unsafe {
            cmd.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if libc::getppid() as u32 != engine {
                    return Err(std::io::Error::other(
                        "the bench exited while starting a peer",
                    ));
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn().map_err(spawn_err)?;
        let stdout = child.stdout.take();
        self.stdins.push(child.stdin.take());
        self.children.push(child);
        if let Some(out) = stdout {
            std::thread::spawn(move || {
                for line in BufReader::new(out).lines() {
                    let Ok(line) = line else { break };
                    if lines.send((index, Some(line))).is_err() {
                        return;
                    }
                }
                let _ = lines.send((index, None));
            });
        }
        Ok(())
    }

    fn tell(&mut self, index: usize, line: &str) -> Result<(), MeasureError> {
        let pipe_err = |source| MeasureError::Pipe { index, source };
        let stdin = self
            .stdins
            .get_mut(index)
            .and_then(Option::as_mut)
            .ok_or_else(|| pipe_err(std::io::Error::other("stdin closed")))?;
        writeln!(stdin, "{line}")
            .and_then(|()| stdin.flush())
            .map_err(pipe_err)
    }

    /// Hangs up on every participant (they exit on EOF) and waits for them a while.
    fn finish(&mut self) {
        self.stdins.clear();
        let deadline = Instant::now() + EXIT_TIMEOUT;
        for c in &mut self.children {
            while Instant::now() < deadline {
                match c.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                }
            }
        }
    }
}

impl Drop for Measurement {
    fn drop(&mut self) {
        self.stdins.clear();
        for c in &mut self.children {
            if matches!(c.try_wait(), Ok(None)) {
                let _ = c.kill();
            }
            let _ = c.wait();
        }
        for r in &self.runs {
            cleanup_run(r);
        }
    }
}

fn next_line(
    lines: &mpsc::Receiver<(usize, Option<String>)>,
    deadline: Instant,
    what: &str,
) -> Result<(usize, Option<String>), MeasureError> {
    let left = deadline.saturating_duration_since(Instant::now());
    lines.recv_timeout(left).map_err(|_| MeasureError::Timeout {
        what: what.to_string(),
    })
}

/// The next line of participant `index` (which is the only one talking while it starts).
fn expect_line(
    lines: &mpsc::Receiver<(usize, Option<String>)>,
    index: usize,
    deadline: Instant,
    what: &str,
) -> Result<String, MeasureError> {
    match next_line(
        lines,
        deadline,
        &format!("participant {index} to be {what}"),
    )? {
        (i, Some(l)) if i == index && !l.starts_with("error") => Ok(l),
        (i, Some(l)) => Err(peer_said(i, l)),
        (i, None) => Err(MeasureError::Peer {
            index: i,
            message: "exited before it was ready".into(),
        }),
    }
}

fn peer_said(index: usize, line: String) -> MeasureError {
    match line.strip_prefix("error ") {
        Some(message) => MeasureError::Peer {
            index,
            message: message.to_string(),
        },
        None => MeasureError::Protocol { index, line },
    }
}

fn parse_rtts(line: &str) -> Result<Vec<u64>, MeasureError> {
    line.split_ascii_whitespace()
        .skip(1)
        .map(|v| v.parse().map_err(|_| MeasureError::Sample(v.to_string())))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cells_that_cannot_run_say_why() {
        let na = |m, pat: Pattern, pl, pay, aff: &[usize]| match plan_cell(
            m,
            pat.participants(),
            pl,
            pay,
            aff,
        ) {
            Plan::NotApplicable(why) => Some(why),
            Plan::Run(_) => None,
        };
        let small = Payload::Sample(SampleKind::Tick);
        let two = [0, 1];
        assert!(na(
            Mechanism::Aeroloop,
            Pattern::PingPong,
            Placement::OneCore,
            small,
            &two
        )
        .is_none());
        assert!(na(
            Mechanism::Aeroloop,
            Pattern::PingPong,
            Placement::OneCore,
            Payload::Bytes(4096),
            &two
        )
        .is_some());
        assert!(na(
            Mechanism::Iox2Spin,
            Pattern::PingPong,
            Placement::OneCore,
            small,
            &two
        )
        .is_some());
        assert!(na(
            Mechanism::Iox2Spin,
            Pattern::PingPong,
            Placement::Spread,
            small,
            &two
        )
        .is_none());
        assert!(na(
            Mechanism::Iox2Spin,
            Pattern::Pipeline,
            Placement::Spread,
            small,
            &two
        )
        .is_some());
        assert!(na(
            Mechanism::Udp,
            Pattern::PingPong,
            Placement::Spread,
            small,
            &[0]
        )
        .is_some());
    }

    #[test]
    fn bad_settings_are_refused() {
        let peer = PeerProgram {
            program: "x".into(),
            args: vec![],
        };
        assert!(Bench::new(peer.clone()).check().is_ok());
        assert!(Bench::new(peer.clone()).rounds(0).check().is_err());
        assert!(Bench::new(peer.clone()).iterations(0).check().is_err());
        assert!(Bench::new(peer.clone()).run_base("Bad Id").check().is_err());
        assert!(Bench::new(peer)
            .run_base("much-too-long-id")
            .check()
            .is_err());
    }

    #[test]
    fn round_trips_are_parsed_strictly() {
        assert_eq!(parse_rtts("rtt 1 22 333").unwrap(), vec![1, 22, 333]);
        assert!(parse_rtts("rtt 1 x").is_err());
    }
}
