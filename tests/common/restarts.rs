//! Restart measurements shared by tests/restarts.rs (which asserts on them) and
//! benches/fault_responses.rs (which reports their medians): a real-time process group with
//! restarting nodes, SIGKILLs from `aeroloop inject`, and the frames read back from its log.
use super::*;
use aeroloop_schemas::{event_code, Topic};
use std::time::{Duration, Instant};

/// The events of `code` from `source`: (frame, value).
pub fn events(log: &Path, source: NodeRole, code: u32) -> Vec<(u64, f64)> {
    events_of(log, source, code)
        .into_iter()
        .map(|(k, v, _)| (k, v))
        .collect()
}

/// The last frame due at or before `ns` (CLOCK_MONOTONIC).
pub fn frame_at(due: &[(u64, u64)], ns: u64) -> u64 {
    due.iter()
        .take_while(|(_, d)| *d <= ns)
        .last()
        .map(|(k, _)| *k)
        .expect("a tick before")
}

/// `aeroloop inject RUN NODE kill`; returns when the signal was sent (CLOCK_MONOTONIC ns).
pub fn kill(run: &RunId, node: &str) -> u64 {
    number_after(&inject_ok(run, node, "kill"), "at monotonic")
}

/// Waits until `role` of `run` is a live process other than `old`; returns its pid.
pub fn successor(run: &RunId, role: &str, old: u32) -> u32 {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        if let Some(pid) = pid_of(run, role).filter(|p| *p != old) {
            return pid;
        }
        assert!(Instant::now() < deadline, "{role} was never restarted");
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// scalar-ocm in real time for `seconds` with the actuator's command timeout (50 ms) and
/// `roles` restarted on failure (backoff 50 ms, `max` within `window_s`); the controller also
/// watched by liveness (warned at 5 of its frames, declared failed at 20) and, with `backup`,
/// flying its backup law once restarted.
pub fn restarting(seconds: f64, roles: &[&str], max: u32, window_s: f64, backup: bool) -> String {
    let mut text = realtime_with_command_timeout(seconds);
    let policy = format!(
        "on_failure = \"restart\"\nrestart_max = {max}\nrestart_window_s = {window_s:?}\nrestart_backoff_ms = 50\n"
    );
    for role in roles {
        let header = format!("[nodes.{role}]\n");
        let mut section = format!("{header}{policy}");
        if *role == "controller" {
            section.push_str("liveness_warn_frames = 5\nliveness_fatal_frames = 20\n");
            if backup {
                section.push_str("backup_law = true\n");
            }
        }
        text = if text.contains(&header) {
            text.replace(&header, &section)
        } else {
            format!("{text}\n{section}")
        };
    }
    assert!(text.matches("on_failure = \"restart\"").count() == roles.len());
    text
}

/// What followed one SIGKILL of the controller, in frames of the 1 kHz base tick.
#[derive(Debug, Clone)]
pub struct ControllerKill {
    /// The frame the kill fell in.
    pub killed: u64,
    /// The actuator held the command (the next command frame the controller missed).
    pub hold: u64,
    /// The actuator went to its safe state, and how old its newest command was then (s).
    pub safe: (u64, f64),
    /// The restarted controller's first step (`node_restarted`).
    pub rejoined: u64,
    /// Its first command the actuator took (`command_restored`): the backup law flying.
    pub restored: u64,
    /// The restarted controller's `backup_law` events.
    pub backup: Vec<(u64, f64)>,
    /// Its `node_restarted` events.
    pub restarted: Vec<(u64, f64)>,
    /// The scheduler's `node_declared_failed` events.
    pub declared: Vec<(u64, f64)>,
    /// The scheduler's `node_gone` events (iceoryx2's notifier-dead event on its doorbell).
    pub gone: Vec<(u64, f64)>,
    /// From the kill to the successor's process seen alive, ms.
    pub spawned_ms: f64,
    /// What the launcher said.
    pub said: String,
    /// The successor's pid.
    pub successor: u32,
    /// The run's log.
    pub log: PathBuf,
}

/// One SIGKILL of a restarting node in a real-time run that flew on.
pub struct OneKill {
    /// The run's log.
    pub log: PathBuf,
    /// The frame the kill fell in.
    pub killed: u64,
    /// What the launcher and the nodes said.
    pub said: String,
    /// The successor's pid.
    pub successor: u32,
    /// From the kill to the successor's process seen alive, ms.
    pub spawned_ms: f64,
}

/// Flies `scenario` (real time, `role` restarted on failure) from `dir`, SIGKILLs `role` once
/// the log is half a megabyte, waits for its successor and the end. Panics if the group does not
/// fly on, or leaves anything behind.
pub fn kill_once(dir: &Path, tag: &str, scenario: &str, role: &str) -> OneKill {
    let path = write(dir, &format!("{tag}.toml"), scenario);
    let guard = RunGuard::realtime(tag);
    let log = dir.join(format!("{tag}.alog"));
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let old = pid_of(&guard.run, role).expect("the node runs");
    let killed_ns = kill(&guard.run, role);
    let successor = successor(&guard.run, role, old);
    let spawned_ms = (aeroloop_runtime::process::clock::monotonic_ns() - killed_ns) as f64 * 1e-6;
    let said = flew_on(child, &guard.run);
    OneKill {
        killed: frame_at(&due_times(&log), killed_ns),
        log,
        said,
        successor,
        spawned_ms,
    }
}

/// Flies scalar-ocm in real time for 4 s with the controller restarted on its backup law,
/// SIGKILLs the controller about 1 s in, and reads back what followed. Panics if the group
/// does not fly on, or leaves anything behind.
pub fn kill_the_controller_once(dir: &Path, tag: &str) -> ControllerKill {
    let OneKill {
        log,
        killed,
        said,
        successor,
        spawned_ms,
    } = kill_once(
        dir,
        tag,
        &restarting(4.0, &["controller"], 3, 10.0, true),
        "controller",
    );
    let held = events(&log, NodeRole::Actuator, event_code::INPUT_HELD);
    let safe = events(&log, NodeRole::Actuator, event_code::SAFE_STATE);
    let restored = events(&log, NodeRole::Actuator, event_code::COMMAND_RESTORED);
    let restarted = events(&log, NodeRole::Controller, event_code::NODE_RESTARTED);
    let hold = held
        .iter()
        .find(|(k, topic)| *k > killed && *topic == f64::from(Topic::ActuatorCommand as u16))
        .expect("the actuator held the command")
        .0;
    // The responses to the kill: a loaded machine's start-up may have sent the actuator safe
    // (and back) before it, which says nothing of the kill.
    let safe = *safe
        .iter()
        .find(|(k, _)| *k > killed)
        .expect("the actuator went safe");
    ControllerKill {
        killed,
        hold,
        safe,
        rejoined: restarted.first().expect("the controller restarted").0,
        restored: restored
            .iter()
            .find(|(k, _)| *k >= safe.0)
            .expect("a fresh command")
            .0,
        backup: events(&log, NodeRole::Controller, event_code::BACKUP_LAW),
        restarted,
        declared: events(&log, NodeRole::Scheduler, event_code::NODE_DECLARED_FAILED),
        gone: events(&log, NodeRole::Scheduler, event_code::NODE_GONE),
        spawned_ms,
        said,
        successor,
        log,
    }
}

/// Flies scalar-ocm in real time for 5 s with `roles` restarted on failure, SIGKILLs each in
/// turn (400 ms apart, each once its predecessor's successor is alive), and returns per role the
/// frame of the kill and of its successor's first step (`node_restarted`s, every one).
pub fn kill_each_once(dir: &Path, tag: &str, roles: &[&str]) -> Vec<(String, u64, Vec<u64>)> {
    let path = write(
        dir,
        &format!("{tag}.toml"),
        &restarting(5.0, roles, 3, 10.0, false),
    );
    let guard = RunGuard::realtime(tag);
    let log = dir.join(format!("{tag}.alog"));
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let mut kills = Vec::new();
    for role in roles {
        let old = pid_of(&guard.run, role).expect("running");
        let at = kill(&guard.run, role);
        successor(&guard.run, role, old);
        kills.push((*role, at));
        std::thread::sleep(Duration::from_millis(400));
    }
    flew_on(child, &guard.run);
    assert!(positions(&log).iter().all(|(_, u)| u.is_finite()));
    let due = due_times(&log);
    kills
        .into_iter()
        .map(|(role, at)| {
            let r = NodeRole::from_name(role).expect("a role");
            let steps = events(&log, r, event_code::NODE_RESTARTED)
                .into_iter()
                .map(|(k, _)| k)
                .collect();
            (role.to_string(), frame_at(&due, at), steps)
        })
        .collect()
}

/// The run's resources on this machine: `/dev/shm` files, iceoryx2 node entries and services.
fn resources(run: &RunId) -> (usize, usize, usize) {
    let prefix = run.file_prefix();
    let shm = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
                .count()
        })
        .unwrap_or(0);
    let entries = |dir: &str| {
        std::fs::read_dir(run.root_dir().join(dir))
            .map(|d| d.count())
            .unwrap_or(0)
    };
    (shm, entries("nodes"), entries("services"))
}

fn open_fds(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| d.count())
        .unwrap_or(0)
}

/// What a run's processes hold: (processes, the scheduler's, actuator's and controller's open
/// descriptors, `/dev/shm` files, iceoryx2 nodes, services).
pub type Held = (usize, usize, usize, usize, usize, usize, usize);

/// `cycles` SIGKILL/restart cycles of the controller (each waits for the successor to exist
/// and 120 ms more, for its first step), counted before (after one cycle, so both sides count a
/// restarted controller's connections) and after: (before, after, cycles per minute, the log).
pub fn kill_restart_cycles(dir: &Path, tag: &str, cycles: u32) -> (Held, Held, f64, PathBuf) {
    // Restarts counted over 0.1 s: each one is the first of its window (50 ms backoff).
    let path = write(
        dir,
        &format!("{tag}.toml"),
        &restarting(60.0, &["controller"], 1000, 0.1, true),
    );
    let guard = RunGuard::realtime(tag);
    let log = dir.join(format!("{tag}.alog"));
    let mut child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let count = || -> Held {
        let procs = processes_of(&guard.run).len();
        let scheduler = pid_of(&guard.run, "scheduler").expect("scheduler");
        let actuator = pid_of(&guard.run, "actuator").expect("actuator");
        let controller = pid_of(&guard.run, "controller").expect("controller");
        let (shm, nodes, services) = resources(&guard.run);
        (
            procs,
            open_fds(scheduler),
            open_fds(actuator),
            open_fds(controller),
            shm,
            nodes,
            services,
        )
    };
    let settle = || std::thread::sleep(Duration::from_millis(1500));
    let mut pid = pid_of(&guard.run, "controller").expect("running");
    kill(&guard.run, "controller");
    pid = successor(&guard.run, "controller", pid);
    settle();
    let before = count();
    let started = Instant::now();
    for _ in 0..cycles {
        kill(&guard.run, "controller");
        pid = successor(&guard.run, "controller", pid);
        // A cycle ends when the successor has its iceoryx2 node (the dead one's was removed
        // before it was spawned): a kill while it is still creating it would leave a node
        // iceoryx2 calls undefined, not dead — a different fault (a death during start-up),
        // whose entry only the run's end removes.
        let deadline = Instant::now() + Duration::from_secs(5);
        while resources(&guard.run).1 < before.5 && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(2));
        }
        std::thread::sleep(Duration::from_millis(120));
    }
    let per_minute = f64::from(cycles) / started.elapsed().as_secs_f64() * 60.0;
    settle();
    let after = count();
    // SAFETY: SIGTERM to our own launcher child: it stops the group cleanly.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let _ = child.wait();
    assert_clean(&guard.run);
    (before, after, per_minute, log)
}

/// The parked standby of `role` in `run` (`[nodes.<role>] standby`), other than `not`, once
/// there is one (10 s at most).
pub fn parked_standby(run: &RunId, role: &str, not: Option<u32>) -> u32 {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let found = processes_of(run).into_iter().find(|pid| {
            Some(*pid) != not
                && aeroloop_runtime::process::common::is_parked_standby(*pid)
                && std::fs::read(format!("/proc/{pid}/cmdline")).is_ok_and(|c| {
                    let args: Vec<&[u8]> = c.split(|b| *b == 0).collect();
                    args.windows(2)
                        .any(|w| w[0] == b"node" && w[1] == role.as_bytes())
                })
        });
        if let Some(pid) = found {
            return pid;
        }
        assert!(Instant::now() < deadline, "no standby of {role} parked");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// One SIGKILL of a controller that has a standby (`standby = true`, restarted warm, no backup
/// law): what took over, and when.
#[derive(Debug, Clone)]
pub struct StandbyKill {
    /// The frame the kill fell in.
    pub killed: u64,
    /// The successor's first step (`node_restarted`), and what it said.
    pub rejoined: u64,
    /// What the successor's `node_restarted` said.
    pub what: String,
    /// The standby parked before the kill.
    pub parked: u32,
    /// The controller killed.
    pub old: u32,
    /// The controller after it.
    pub new: u32,
    /// The standby parked behind the one that took over.
    pub behind: u32,
    /// What the launcher and the nodes said.
    pub said: String,
    /// The run's log.
    pub log: PathBuf,
}

/// Flies scalar-ocm in real time for 4 s with the controller restarted on failure through a
/// standby, SIGKILLs it once the log is half a megabyte, and reads back what followed. Panics if
/// the group does not fly on, restarts it more than once, or leaves anything behind.
pub fn kill_with_a_standby(dir: &Path, tag: &str) -> StandbyKill {
    let scenario = restarting(4.0, &["controller"], 3, 10.0, false).replace(
        "on_failure = \"restart\"\n",
        "on_failure = \"restart\"\nstandby = true\n",
    );
    assert!(scenario.contains("standby = true"));
    let path = write(dir, &format!("{tag}.toml"), &scenario);
    let guard = RunGuard::realtime(tag);
    let log = dir.join(format!("{tag}.alog"));
    let child = spawn_ticking(&path, &guard.run, &log, 500_000);
    let parked = parked_standby(&guard.run, "controller", None);
    let old = pid_of(&guard.run, "controller").expect("the controller runs");
    let killed_ns = kill(&guard.run, "controller");
    let new = successor(&guard.run, "controller", old);
    let behind = parked_standby(&guard.run, "controller", Some(parked));
    // Nothing of the run is left: the one parked behind ended with the group.
    let said = flew_on(child, &guard.run);
    let killed = frame_at(&due_times(&log), killed_ns);
    let restarted = events_of(&log, NodeRole::Controller, event_code::NODE_RESTARTED);
    assert_eq!(restarted.len(), 1, "{restarted:?}");
    let (rejoined, n, what) = restarted[0].clone();
    assert_eq!(n, 1.0, "the first restart");
    StandbyKill {
        killed,
        rejoined,
        what,
        parked,
        old,
        new,
        behind,
        said,
        log,
    }
}
