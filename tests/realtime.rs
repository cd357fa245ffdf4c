//! Real-time frames on the real process group: ticks on absolute deadlines, a node slower than its
//! frame detected without anything blocking, a stalled logger that neither holds the loop back nor
//! loses track of what it missed, and the profile's bad input refused by key.
//!
//! These machines are shared and noisy: the bounds here are loose on purpose (behaviour, not
//! performance); the figures belong to the benchmark. The tests of this file run one at a time:
//! two real-time groups on two cores would measure each other.
mod common;

use aeroloop_runtime::log::{LogReader, Summary};
use aeroloop_schemas::record::Record;
use common::*;
use std::time::Duration;

/// One real-time group at a time on this machine (common::RealtimeSlot).
fn serial() -> RealtimeSlot {
    RealtimeSlot::take(true)
}

/// scalar-ocm for `seconds` in real time, with `extra` appended.
fn realtime(seconds: f64, extra: &str) -> String {
    let text = deploy_with_duration("scalar-ocm.toml", seconds);
    assert!(text.contains("[run]\n"));
    format!(
        "{}\n{extra}\n",
        text.replace("[run]\n", "[run]\nmode = \"realtime\"\n")
    )
}

/// (frame, due_ns, publish_ns) of every tick in the log.
fn ticks(log: &std::path::Path) -> Vec<(u64, u64, u64)> {
    let mut reader = LogReader::open(log).expect("log");
    let mut out = Vec::new();
    let mut last: Option<(u64, u64)> = None;
    for e in reader.records() {
        match e.expect("record").record {
            Record::Tick(t) => last = Some((t.header.frame, t.due_ns)),
            Record::WallClock(w) if w.topic == aeroloop_schemas::Topic::Tick as u16 => {
                if let Some((frame, due)) = last.take() {
                    out.push((frame, due, w.publish_ns));
                }
            }
            _ => {}
        }
    }
    out
}

fn node<'a>(s: &'a Summary, name: &str) -> &'a aeroloop_runtime::log::NodeTiming {
    s.frames
        .nodes
        .iter()
        .find(|n| n.source == name)
        .unwrap_or_else(|| panic!("no timing of {name}: {:?}", s.frames.nodes))
}

#[test]
fn ten_thousand_ticks_go_out_on_their_absolute_deadlines() {
    let _one_at_a_time = serial();
    let dir = scratch("rt-ticks");
    let log = run_ok(&dir, "ticks", &realtime(10.0, ""), &[]);
    let t = ticks(&log);
    assert!(
        t.len() >= 8_000,
        "at most 20 % of the 10,001 ticks skipped to catch up (a noisy machine's margin; the bench measures it): {} released",
        t.len()
    );
    let (f0, due0, _) = t[0];
    for &(frame, due, publish) in &t {
        // Drift-free: every due time is t0 + k·dt exactly, never the previous wake-up plus dt.
        assert_eq!(
            due - due0,
            (frame - f0) * 1_000_000,
            "frame {frame} is due off the grid"
        );
        // Loose: released within 100 ms of its deadline, never before it.
        assert!(publish >= due, "frame {frame} released before it was due");
        let late = Duration::from_nanos(publish - due);
        assert!(
            late < Duration::from_millis(100),
            "frame {frame} released {late:?} late"
        );
    }
    let s = Summary::from_path(&log).expect("summary");
    assert_eq!(s.mode, "realtime");
    assert!(s.frames.release_jitter.is_some());
    assert_eq!(t.last().map(|x| x.0), Some(10_000), "the end tick goes out");
}

#[test]
fn a_node_slower_than_its_frame_is_detected_and_nothing_blocks() {
    let _one_at_a_time = serial();
    // From 1 s on the controller computes 1.5 ms per step against its 1 ms budget: every one of
    // its ~400 later frames overruns.
    let text = realtime(
        5.0,
        "[[fault]]\nnode = \"controller\"\nkind = \"slow\"\nat_s = 1.0\ncompute_us = 1500",
    );
    let dir = scratch("rt-slow");
    let log = run_ok(&dir, "slow", &text, &[]);
    let s = Summary::from_path(&log).expect("summary");
    let controller = node(&s, "controller");
    assert!(
        controller.overruns >= 300,
        "the slow controller's overruns are counted: {controller:?}"
    );
    assert!(
        controller.exec.as_ref().is_some_and(|e| e.p50_us >= 1500.0),
        "its execution time shows the compute: {controller:?}"
    );
    // The others keep their period: the plant steps nearly every frame, on time.
    let plant_steps = s
        .streams
        .iter()
        .find(|st| st.topic == "sensors")
        .map_or(0, |st| st.samples);
    assert!(
        plant_steps >= 4_500,
        "the plant kept its 1 kHz: {plant_steps} of 5001 frames"
    );
    let plant = node(&s, "plant");
    assert!(
        plant.overruns < 500,
        "the plant is not dragged into overrunning with the controller: {plant:?}"
    );
    let overrun_events = s
        .events
        .iter()
        .find(|e| e.name == "overrun")
        .map_or(0, |e| e.count);
    assert!(
        (1..=3 * 4).contains(&overrun_events),
        "the first overruns are evented, the rest only counted: {overrun_events}"
    );
}

#[test]
fn a_stalled_logger_does_not_hold_the_loop_and_accounts_for_what_it_missed() {
    let _one_at_a_time = serial();
    let dir = scratch("rt-logger");
    let path = write(&dir, "scenario.toml", &realtime(6.0, ""));
    let guard = RunGuard::new("rtlog");
    let log = dir.join("run.alog");
    let child = spawn_ticking(&path, &guard.run, &log, 100_000);
    let logger = pid_of(&guard.run, "logger").expect("the logger runs");
    stop_for(logger, Duration::from_millis(1500));
    flew_on(child, &guard.run);

    let s = Summary::from_path(&log).expect("the log stays readable");
    assert!(s.tail.is_clean());
    // The loop kept its period while the logger slept: the plant's last heartbeat counts its
    // steps, and most of the 6001 frames were stepped (80 %: a noisy machine skips some to
    // catch up; a loop held by the logger for its 1.5 s would step at most 4,500).
    let mut reader = LogReader::open(&log).expect("log");
    let mut plant_steps = 0;
    for e in reader.records() {
        if let Record::Heartbeat(h) = e.expect("record").record {
            if h.header.source == aeroloop_schemas::NodeRole::Plant as u16 {
                plant_steps = h.steps;
            }
        }
    }
    assert!(
        plant_steps >= 4_800,
        "the loop went on without the logger: {plant_steps} plant steps"
    );
    // Every sample the plant published is in the log or counted missing.
    let sensors = s
        .streams
        .iter()
        .find(|st| st.topic == "sensors")
        .expect("sensors stream");
    assert!(
        sensors.missing > 0,
        "a 1.5 s stall loses samples, and they are counted"
    );
    assert_eq!(
        sensors.samples + sensors.missing,
        sensors.last_seq + 1,
        "samples written + missing account for every sequence number"
    );
    assert!(
        sensors.last_seq + 1 >= plant_steps.saturating_sub(1),
        "the log reaches the end of the run"
    );
}

#[test]
fn the_real_time_profile_is_checked_and_bad_values_are_refused_by_key() {
    let dir = scratch("rt-bad");
    let check = |name: &str, text: &str| {
        let path = write(&dir, name, text);
        aeroloop().arg("check").arg(&path).output().expect("check")
    };
    for (name, extra, key) in [
        (
            "prio.toml",
            "[nodes.plant]\npriority = 120\n",
            "nodes.plant.priority",
        ),
        (
            "logger-prio.toml",
            "[nodes.logger]\npriority = 20\n",
            "nodes.logger.priority",
        ),
        (
            "phase.toml",
            "[nodes.actuator]\nphase_us = 600\nbudget_us = 500\n",
            "nodes.actuator.budget_us",
        ),
    ] {
        let out = check(name, &realtime(1.0, extra));
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out));
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(key),
            "{name}: the key {key} is named: {}",
            text(&out)
        );
    }
    // A negative spin time does not even parse as a duration.
    let spin = realtime(1.0, "").replace("[scheduler]\n", "[scheduler]\nspin_us = -5\n");
    let out = check("spin.toml", &spin);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("scheduler.spin_us"),
        "{}",
        text(&out)
    );

    // require_realtime without the permission: run as an unprivileged user (needs root to drop
    // to one; skipped with a message otherwise).
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 || which("setpriv").is_none() {
        eprintln!("skipped: require_realtime without permission needs root and setpriv");
        return;
    }
    let open = std::env::temp_dir().join(format!("aeroloop-rt-perm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&open);
    std::fs::create_dir_all(&open).expect("dir");
    let bin = open.join("aeroloop");
    std::fs::copy(env!("CARGO_BIN_EXE_aeroloop"), &bin).expect("copy binary");
    let required = realtime(1.0, "[nodes.plant]\npriority = 50\n")
        .replace("[run]\n", "[run]\nrequire_realtime = true\n");
    let scenario = open.join("required.toml");
    std::fs::write(&scenario, required).expect("scenario");
    use std::os::unix::fs::PermissionsExt;
    for p in [&open, &bin, &scenario] {
        let mode = if p.is_dir() || *p == bin {
            0o755
        } else {
            0o644
        };
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(mode)).expect("chmod");
    }
    let out = std::process::Command::new("setpriv")
        .args([
            "--reuid=65534",
            "--regid=65534",
            "--clear-groups",
            "--inh-caps=-all",
        ])
        .arg(&bin)
        .arg("check")
        .arg(&scenario)
        .output()
        .expect("setpriv runs");
    let _ = std::fs::remove_dir_all(&open);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("run.require_realtime") && err.contains("SCHED_FIFO priority 50"),
        "names the key and what was not granted: {}",
        text(&out)
    );
}

/// The path of `tool` on PATH, if any.
fn which(tool: &str) -> Option<std::path::PathBuf> {
    std::env::var_os("PATH")?
        .to_str()?
        .split(':')
        .map(|d| std::path::Path::new(d).join(tool))
        .find(|p| p.is_file())
}

#[test]
fn a_rate_schedule_and_link_models_fly_in_real_time_with_the_lockstep_releases() {
    let _one = serial();
    let dir = scratch("rt-ncs");
    // Study 003's NCS case shortened: the 1 ms -> 10 ms switch (and the pitch break) at 1.5 s.
    let text =
        std::fs::read_to_string(root().join("deploy/ncs-sampling-switch.toml")).expect("deploy");
    let short = text
        .replace("duration_s = 30.0", "duration_s = 3.0")
        .replace(
            "at_s = 10.0, rate_divider = 10",
            "at_s = 1.5, rate_divider = 10",
        )
        .replace("changes = [{ t = 10.0,", "changes = [{ t = 1.5,");
    assert_eq!(
        short.matches("at_s = 1.5").count(),
        2,
        "both schedules moved"
    );
    let lockstep = run_ok(&dir, "lockstep", &short, &[]);
    let rt = run_ok(&dir, "realtime", &short, &["--realtime"]);
    let s = Summary::from_path(&rt).expect("summary");
    assert_eq!(s.mode, "realtime");

    // Every tick the real-time scheduler issued carries the releases the lockstep one computed
    // for that frame: the same seeded models, stepped through skipped ticks too.
    let (want, got) = (link_tables(&lockstep), link_tables(&rt));
    assert!(got.len() > 2400, "{} of 3001 ticks issued", got.len());
    for (frame, table) in &got {
        assert_eq!(Some(table), want.get(frame), "frame {frame}");
    }
    // The controller runs every tick before the switch and every 10th from tick 1500 on.
    let mut reader = LogReader::open(&rt).expect("log");
    let mut commands = Vec::new();
    for e in reader.records() {
        if let Record::ActuatorCommand(c) = e.expect("record").record {
            commands.push(c.header.frame);
        }
    }
    assert!(
        commands.iter().any(|f| *f < 1500 && f % 10 != 0),
        "1 ms before the switch"
    );
    let after: Vec<u64> = commands.iter().copied().filter(|f| *f >= 1500).collect();
    assert!(
        !after.is_empty() && after.iter().all(|f| f % 10 == 0),
        "{after:?}"
    );
}
