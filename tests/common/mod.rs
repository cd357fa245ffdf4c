//! Helpers shared by the integration tests: the real `aeroloop` binary, a run id per run, and a
//! guard that kills whatever is left of a run and removes its shared memory even when a test fails.
#![allow(dead_code)] // each test binary uses a different subset of these helpers

pub mod restarts;

use aeroloop_runtime::log::LogReader;
use aeroloop_runtime::transport::{cleanup_run, leftovers, RunId};
use aeroloop_schemas::record::Record;
use aeroloop_schemas::NodeRole;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicU32, Ordering};

/// The binary under test.
pub fn aeroloop() -> Command {
    Command::new(env!("CARGO_BIN_EXE_aeroloop"))
}

/// The repository root (deploy/ lives there).
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A fresh directory for one test's files, removed when the test ends well and kept, for a
/// look, when it fails (a test's logs can be hundreds of MB: left behind, a few hundred runs
/// of the suite filled this machine's disk).
pub struct Scratch(PathBuf);

impl std::ops::Deref for Scratch {
    type Target = PathBuf;

    fn deref(&self) -> &PathBuf {
        &self.0
    }
}

impl AsRef<Path> for Scratch {
    fn as_ref(&self) -> &Path {
        &self.0
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("kept for a look: {}", self.0.display());
        } else {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

/// Directories removed when the test process exits ([`Scratch::until_exit`]).
static AT_EXIT: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());

extern "C" fn remove_at_exit() {
    if let Ok(dirs) = AT_EXIT.lock() {
        for d in dirs.iter() {
            let _ = std::fs::remove_dir_all(d);
        }
    }
}

impl Scratch {
    /// The directory for the rest of the test process (files a `static` shares between its
    /// tests), removed when the process exits — whether its tests passed or not (an exit
    /// handler cannot tell).
    pub fn until_exit(self) -> PathBuf {
        let dir = self.0.clone();
        std::mem::forget(self);
        if let Ok(mut dirs) = AT_EXIT.lock() {
            if dirs.is_empty() {
                // SAFETY: registers a plain function with no captured state; it runs once at exit.
                unsafe {
                    libc::atexit(remove_at_exit);
                }
            }
            dirs.push(dir.clone());
        }
        dir
    }
}

/// A fresh directory for one test's files ([`Scratch`]).
pub fn scratch(name: &str) -> Scratch {
    let dir = std::env::temp_dir().join(format!("aeroloop-test-{}-{}", name, std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    Scratch(dir)
}

static NEXT: AtomicU32 = AtomicU32::new(0);

/// A run id unique to this test process and call, so tests can run in parallel.
pub fn run_id(tag: &str) -> RunId {
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    RunId::new(&format!("t{}-{}-{}", tag, std::process::id() % 100_000, n)).expect("valid run id")
}

/// Process ids (not zombies) whose command line carries `--run-id <run>`: the runtime's own
/// look, the one `aeroloop clean` trusts.
pub fn processes_of(run: &RunId) -> Vec<u32> {
    aeroloop_runtime::process::sweep::processes_of(run)
}

/// Kills every process of a run and removes its iceoryx2 resources when dropped — on success and on
/// a failing assertion alike.
pub struct RunGuard {
    pub run: RunId,
    /// The run's share of the machine ([`RealtimeSlot`]), given back after the cleanup.
    _slot: RealtimeSlot,
}

impl RunGuard {
    /// A lockstep run's guard: deterministic whatever else runs, so any number at once — but
    /// never beside a real-time run, which would see their load as its own lateness.
    pub fn new(tag: &str) -> Self {
        let slot = RealtimeSlot::take(false);
        RunGuard {
            run: run_id(tag),
            _slot: slot,
        }
    }

    /// A real-time run's guard: it waits until it has the machine to itself and holds it until
    /// the run is cleaned up.
    pub fn realtime(tag: &str) -> Self {
        let slot = RealtimeSlot::take(true);
        RunGuard {
            run: run_id(tag),
            _slot: slot,
        }
    }
}

/// A real-time process group runs alone on this machine, whichever test binary or thread starts
/// it: it measures its frames against the clock, and any other group on the two cores makes it
/// late — a test of what follows a fault would then see its neighbour's load as a response.
/// Lockstep groups share the machine with each other. A flock(2) on a file in the temporary
/// directory — exclusive for a real-time run, shared for a lockstep one — taken by a thread's
/// first guard and released (the file closed) when its last is dropped: a test may hold several.
pub struct RealtimeSlot(std::marker::PhantomData<*const ()>);

thread_local! {
    /// This thread's lock file, whether it holds it exclusively, and how many of its slots live.
    static HELD: std::cell::RefCell<Option<(std::fs::File, bool, u32)>> =
        const { std::cell::RefCell::new(None) };
}

impl RealtimeSlot {
    /// Waits for the machine: to itself (`exclusive`, a real-time run) or shared.
    pub fn take(exclusive: bool) -> Self {
        use std::os::fd::AsRawFd;
        let lock = |file: &std::fs::File, exclusive: bool| {
            let how = if exclusive {
                libc::LOCK_EX
            } else {
                libc::LOCK_SH
            };
            // SAFETY: flock(2) on a descriptor kept open for as long as the lock is held.
            let locked = unsafe { libc::flock(file.as_raw_fd(), how) };
            assert_eq!(locked, 0, "flock of the real-time slot");
        };
        HELD.with(|held| {
            let mut held = held.borrow_mut();
            if let Some((file, ex, n)) = held.as_mut() {
                if exclusive && !*ex {
                    // Shared → exclusive (flock lets go of the shared lock first: no deadlock).
                    lock(file, true);
                    *ex = true;
                }
                *n += 1;
                return;
            }
            let path = std::env::temp_dir().join("aeroloop-tests-realtime.lock");
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .expect("the real-time slot's lock file");
            lock(&file, exclusive);
            *held = Some((file, exclusive, 1));
        });
        RealtimeSlot(std::marker::PhantomData)
    }
}

impl Drop for RealtimeSlot {
    fn drop(&mut self) {
        HELD.with(|held| {
            let mut held = held.borrow_mut();
            if let Some((_, _, n)) = held.as_mut() {
                *n -= 1;
                if *n == 0 {
                    // Closing the file releases the lock.
                    *held = None;
                }
            }
        });
    }
}

impl Drop for RunGuard {
    fn drop(&mut self) {
        for pid in processes_of(&self.run) {
            // SAFETY: plain kill(2) of a pid read from /proc; at worst the process is already gone.
            unsafe {
                libc::kill(pid as libc::pid_t, libc::SIGKILL);
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
        cleanup_run(&self.run);
    }
}

/// Waits for the launcher `child` of `run` to end, asserts the group flew on to the end (exit
/// 0) and left nothing behind ([`assert_clean`]); returns what it said.
pub fn flew_on(child: std::process::Child, run: &RunId) -> String {
    let out = child.wait_with_output().expect("launcher exits");
    let said = text(&out);
    assert!(out.status.success(), "the group flies on: {said}");
    assert_clean(run);
    said
}

/// Asserts that nothing of `run` is left: no process, no shared-memory file, no iceoryx2 directory.
pub fn assert_clean(run: &RunId) {
    let procs = processes_of(run);
    assert!(
        procs.is_empty(),
        "processes of run {run} still alive: {procs:?}"
    );
    let left = leftovers(run);
    assert!(
        left.is_empty(),
        "resources of run {run} left behind: {left:?}"
    );
}

/// Runs `aeroloop run <scenario> --run-id <run> --log <log> <extra...>`.
pub fn run(scenario: &Path, run: &RunId, log: &Path, extra: &[&str]) -> Output {
    aeroloop()
        .arg("run")
        .arg(scenario)
        .arg("--run-id")
        .arg(run.as_str())
        .arg("--log")
        .arg(log)
        .args(extra)
        .output()
        .expect("aeroloop runs")
}

/// The text of a deploy scenario with `duration_s` replaced (checked to have happened).
pub fn deploy_with_duration(name: &str, duration_s: f64) -> String {
    let text = std::fs::read_to_string(root().join("deploy").join(name)).expect("deploy scenario");
    let from = "duration_s = 100.0";
    assert!(text.contains(from), "{name} no longer says `{from}`");
    text.replace(from, &format!("duration_s = {duration_s:?}"))
}

/// Random delay and loss on two links of scalar-ocm: the command to the actuator (uniform delay
/// up to 9 ms, 10 % Bernoulli loss) and the estimate to the controller (exponential delay, mean
/// 3 ms, at most 9 ms).
pub const TWO_LINK_MODELS: &str = r#"
[[link]]
topic = "actuator_command"
consumer = "actuator"
unknown_delay = { kind = "uniform", min_s = 0.0, max_s = 0.009 }
loss = { kind = "bernoulli", p = 0.1 }

[[link]]
topic = "estimate"
consumer = "controller"
unknown_delay = { kind = "exponential", mean_s = 0.003 }
max_delay_s = 0.009
"#;

/// `text` (scalar-ocm) at a base rate ten times finer with every divider ten times larger: the
/// same work, and no node runs in nine of ten ticks.
pub fn ten_times_finer(text: &str) -> String {
    assert!(text.contains("base_rate_hz = 1000.0") && text.contains("rate_divider = 10 "));
    text.replace("base_rate_hz = 1000.0", "base_rate_hz = 10000.0")
        .replace("rate_divider = 10 ", "rate_divider = 100 ")
        .replace(
            "[nodes.estimator]",
            "[nodes.plant]\nrate_divider = 10\n[nodes.actuator]\nrate_divider = 10\n[nodes.estimator]",
        )
}

/// Writes `text` as `<dir>/<name>` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write scenario");
    p
}

/// stdout and stderr of a finished command, for assertion messages.
pub fn text(o: &Output) -> String {
    format!(
        "status {:?}\n--- stdout\n{}\n--- stderr\n{}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Writes `scenario_text` as `<dir>/<name>.toml`, runs it with its own run id (`extra` may add
/// `--in-process`), asserts success and that nothing of the run is left, and returns the log.
pub fn run_ok(dir: &Path, name: &str, scenario_text: &str, extra: &[&str]) -> PathBuf {
    let realtime = extra.contains(&"--realtime") || scenario_text.contains("mode = \"realtime\"");
    let guard = if realtime {
        RunGuard::realtime("ok")
    } else {
        RunGuard::new("ok")
    };
    let scenario = write(dir, &format!("{name}.toml"), scenario_text);
    let log = dir.join(format!("{name}.alog"));
    let out = run(&scenario, &guard.run, &log, extra);
    assert!(out.status.success(), "{name}: {}", text(&out));
    assert_clean(&guard.run);
    log
}

/// Flies `scenario_text` multi-process in lockstep (`<name>.alog`) and in process
/// (`<name>-in-process.alog`), asserts their records are the same, and returns the lockstep log.
pub fn run_ok_both_modes(dir: &Path, name: &str, scenario_text: &str) -> PathBuf {
    let lockstep = run_ok(dir, name, scenario_text, &[]);
    let in_process = run_ok(
        dir,
        &format!("{name}-in-process"),
        scenario_text,
        &["--in-process"],
    );
    assert!(
        record_bytes(&lockstep) == record_bytes(&in_process),
        "{name}: multi-process and in-process records differ"
    );
    lockstep
}

/// Runs `aeroloop check` on `scenario`, asserts it refuses it, and returns what it said.
pub fn check_refused(scenario: &Path) -> String {
    let out = aeroloop()
        .arg("check")
        .arg(scenario)
        .output()
        .expect("check runs");
    assert!(
        !out.status.success(),
        "check accepted {}",
        scenario.display()
    );
    text(&out)
}

/// The log's deterministic record bytes: every record but the wall-clock ones.
pub fn record_bytes(log: &Path) -> Vec<u8> {
    aeroloop_runtime::log::LogReader::open(log)
        .unwrap_or_else(|e| panic!("{}: {e}", log.display()))
        .deterministic_bytes()
        .unwrap_or_else(|e| panic!("{}: {e}", log.display()))
}

/// RMS of the controller telemetry's error `e` over samples with `from ≤ t < to` — every entry,
/// or only `entry` — and whether every such sample had adaptation on.
pub fn telemetry_error_rms(log: &Path, from: f64, to: f64, entry: Option<usize>) -> (f64, bool) {
    use aeroloop_schemas::record::Record;
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    let (mut sum, mut n, mut all_on) = (0.0, 0usize, true);
    for e in reader.records() {
        if let Record::ControllerTelemetry(t) = e.expect("record").record {
            let ts = t.header.sample_time_ns as f64 * 1e-9;
            if ts >= from && ts < to {
                let values = &t.e[..t.len as usize];
                for v in entry.map_or(values, |i| &values[i..=i]) {
                    sum += v * v;
                    n += 1;
                }
                all_on &= t.adaptation_on == 1;
            }
        }
    }
    assert!(n > 0, "no telemetry between {from} and {to} s");
    ((sum / n as f64).sqrt(), all_on)
}

/// The controller's commands (surface 0) in log order, one per controller frame.
pub fn commands(log: &Path) -> Vec<f64> {
    use aeroloop_schemas::record::Record;
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    reader
        .records()
        .filter_map(|e| match e.expect("record").record {
            Record::ActuatorCommand(c) => c.values().first().copied(),
            _ => None,
        })
        .collect()
}

/// The largest change of the command between consecutive controller frames.
pub fn max_rate(u: &[f64]) -> f64 {
    u.windows(2)
        .map(|w| (w[1] - w[0]).abs())
        .fold(0.0, f64::max)
}

/// RMS of the error `e` of `(t, e, _)` telemetry samples with `from ≤ t < to`.
pub fn rms(tel: &[(f64, f64, f64)], from: f64, to: f64) -> f64 {
    let v: Vec<f64> = tel
        .iter()
        .filter(|(t, _, _)| *t >= from && *t < to)
        .map(|(_, e, _)| e * e)
        .collect();
    assert!(!v.is_empty(), "no telemetry in [{from}, {to})");
    (v.iter().sum::<f64>() / v.len() as f64).sqrt()
}

/// The pid of `role`'s process of `run` (`aeroloop node <role> ...`), once it exists.
pub fn pid_of(run: &RunId, role: &str) -> Option<u32> {
    use aeroloop_runtime::process::inject::{process_of, Target};
    process_of(run, role.parse::<Target>().expect("a node name"))
}

/// Starts `aeroloop run <scenario> --run-id <run> --log <log>` in the background (stdout and
/// stderr piped) and returns once the run is ticking: its log has grown past `past_bytes`.
pub fn spawn_ticking(
    scenario: &Path,
    run: &RunId,
    log: &Path,
    past_bytes: u64,
) -> std::process::Child {
    let child = aeroloop()
        .arg("run")
        .arg(scenario)
        .arg("--run-id")
        .arg(run.as_str())
        .arg("--log")
        .arg(log)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn aeroloop run");
    let mut child = child;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(30);
    while !std::fs::metadata(log)
        .map(|m| m.len() > past_bytes)
        .unwrap_or(false)
    {
        if child.try_wait().is_ok_and(|s| s.is_some()) {
            let out = child.wait_with_output().expect("its output");
            panic!(
                "the run ended before its log reached {past_bytes} bytes: {}",
                text(&out)
            );
        }
        if std::time::Instant::now() >= deadline {
            let _ = child.kill();
            let out = child.wait_with_output().expect("its output");
            panic!("the run never started ticking: {}", text(&out));
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    child
}

/// Stops process `pid` (SIGSTOP) for `stopped`, then lets it go on (SIGCONT).
pub fn stop_for(pid: u32, stopped: std::time::Duration) {
    // SAFETY: SIGSTOP / SIGCONT of a process of the caller's own run.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGSTOP) }, 0);
    std::thread::sleep(stopped);
    // SAFETY: as above.
    assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGCONT) }, 0);
}

/// One link table entry of a tick: topic, consumer, released frame, status, delay ticks.
pub type LinkEntry = (u16, u16, u64, u16, u64);

/// Per tick, the link table (frame, status, delay of every link), in tick order.
pub fn link_tables(log: &Path) -> std::collections::BTreeMap<u64, Vec<LinkEntry>> {
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    let mut out = std::collections::BTreeMap::new();
    for e in reader.records() {
        if let aeroloop_schemas::record::Record::Tick(t) = e.expect("record").record {
            let table = t
                .links()
                .iter()
                .map(|l| (l.topic, l.consumer, l.frame, l.status, l.delay_ticks))
                .collect();
            out.insert(t.header.frame, table);
        }
    }
    out
}

/// One link's entries, tick by tick: (tick frame, its release).
pub fn link_of(
    log: &Path,
    topic: aeroloop_schemas::Topic,
    consumer: aeroloop_schemas::NodeRole,
) -> Vec<(u64, aeroloop_schemas::LinkRelease)> {
    let mut reader = aeroloop_runtime::log::LogReader::open(log).expect("log");
    reader
        .records()
        .filter_map(|e| match e.expect("record").record {
            aeroloop_schemas::record::Record::Tick(t) => t
                .link(topic, consumer)
                .copied()
                .map(|l| (t.header.frame, l)),
            _ => None,
        })
        .collect()
}

/// The log's last record (its wall-clock stamp aside), which must be the logger's
/// `group_stopped` event: (blamed role id, cause).
pub fn last_record_verdict(log: &Path) -> (f64, String) {
    let mut reader = LogReader::open(log).expect("log");
    let last = reader
        .records()
        .map(|r| r.expect("record").record)
        .filter(|r| !matches!(r, Record::WallClock(_)))
        .last()
        .expect("records");
    match last {
        Record::Event(e)
            if e.code == aeroloop_schemas::event_code::GROUP_STOPPED
                && e.header.source == NodeRole::Logger as u16 =>
        {
            (e.value, e.text().to_string())
        }
        other => panic!("the last record is not the verdict: {other:?}"),
    }
}

/// The events of `code` from `source`: (frame, value, text).
pub fn events_of(log: &Path, source: NodeRole, code: u32) -> Vec<(u64, f64, String)> {
    let mut reader = LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::Event(ev) = e.expect("record").record {
            if ev.code == code && ev.header.source == source as u16 {
                out.push((ev.header.frame, ev.value, ev.text().to_string()));
            }
        }
    }
    out
}

/// Surface 0's position, frame by frame.
pub fn positions(log: &Path) -> Vec<(u64, f64)> {
    let mut reader = LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::SurfacePositions(s) = e.expect("record").record {
            out.push((s.header.frame, s.u[0]));
        }
    }
    out
}

/// The tick records, by frame.
pub fn ticks_of(log: &Path) -> Vec<(u64, aeroloop_schemas::Tick)> {
    let mut reader = LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::Tick(t) = e.expect("record").record {
            out.push((t.header.frame, t));
        }
    }
    out
}

/// The tick records' due times (real time), frame → CLOCK_MONOTONIC ns.
pub fn due_times(log: &Path) -> Vec<(u64, u64)> {
    ticks_of(log)
        .into_iter()
        .map(|(k, t)| (k, t.due_ns))
        .collect()
}

/// The controller's first command value, by the frame it was published for (as logged, damaged
/// or not).
pub fn commands_by_frame(log: &Path) -> Vec<(u64, f64)> {
    let mut reader = LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::ActuatorCommand(c) = e.expect("record").record {
            if let Some(u) = c.u_c.first() {
                out.push((c.header.frame, *u));
            }
        }
    }
    out
}

/// `aeroloop inject RUN TARGET FAULT`, which must succeed: what it said.
pub fn inject_ok(run: &RunId, target: &str, fault: &str) -> String {
    let out = aeroloop()
        .args(["inject", run.as_str(), target, fault])
        .output()
        .expect("aeroloop inject runs");
    assert!(out.status.success(), "{}", text(&out));
    text(&out)
}

/// `aeroloop inject RUN TARGET FAULT` for a fault the scheduler does (a cut, a corruption, a
/// slowing, a sensor's or surface's fault), which must succeed: the frame it was recorded at.
pub fn inject_recorded(run: &RunId, target: &str, fault: &str) -> u64 {
    let said = inject_ok(run, target, fault);
    assert!(said.contains("by its scheduler"), "{said}");
    number_after(&said, "recorded in the log at frame")
}

/// The number after the first `word` in `text` (a frame, a monotonic stamp).
pub fn number_after(text: &str, word: &str) -> u64 {
    let at = text
        .find(word)
        .unwrap_or_else(|| panic!("`{word}` in {text}"))
        + word.len();
    text[at..]
        .split_whitespace()
        .next()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("a number after `{word}` in {text}"))
}

/// scalar-ocm in real time for `seconds`, with the actuator's command timeout of 50 ms (safe
/// command 0.25).
pub fn realtime_with_command_timeout(seconds: f64) -> String {
    let scenario = deploy_with_duration("scalar-ocm.toml", seconds)
        .replace("seed = 1\n", "seed = 1\nmode = \"realtime\"\n")
        .replace(
            "u0 = 0.0\n",
            "u0 = 0.0\ncommand_timeout = { timeout_s = 0.05, safe_command = [0.25] }\n",
        );
    assert!(scenario.contains("mode = \"realtime\"") && scenario.contains("command_timeout"));
    scenario
}

/// The controller's telemetry: (frame, ‖Θ‖, adaptation on).
pub fn telemetry(log: &Path) -> Vec<(u64, f64, bool)> {
    let mut reader = LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::ControllerTelemetry(t) = e.expect("record").record {
            out.push((t.header.frame, t.theta_norm, t.adaptation_on != 0));
        }
    }
    out
}
