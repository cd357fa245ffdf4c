//! Bad scenarios are refused by `check` and `run` with exit code 2 and a diagnostic naming the file,
//! the line and the key, before any process is started.
mod common;

use common::*;
use std::path::Path;

/// The 1-based line of the first line of `text` that starts with `prefix`.
fn line_of(text: &str, prefix: &str) -> usize {
    text.lines()
        .position(|l| l.starts_with(prefix))
        .map(|i| i + 1)
        .unwrap_or_else(|| panic!("no line starts with {prefix:?}"))
}

/// Replaces the one line starting with `prefix` by `with`.
fn edit(text: &str, prefix: &str, with: &str) -> String {
    assert_eq!(
        text.lines().filter(|l| l.starts_with(prefix)).count(),
        1,
        "{prefix:?} is not unique"
    );
    text.lines()
        .map(|l| {
            if l.starts_with(prefix) {
                with.to_string()
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Runs `check` and `run` on the scenario; both must exit 2 and name `file:line` and `key`.
fn refused(name: &str, text: &str, line: usize, key: &str) {
    let dir = scratch(&format!("bad-{name}"));
    let path = write(&dir, &format!("{name}.toml"), text);
    let want = format!("{}:{line}:", path.display());

    let check = aeroloop()
        .arg("check")
        .arg(&path)
        .output()
        .expect("check runs");
    let err = String::from_utf8_lossy(&check.stderr);
    assert_eq!(
        check.status.code(),
        Some(2),
        "check {name}: {}",
        text_of(&check)
    );
    assert!(
        err.contains(&want),
        "check {name}: expected {want:?} in {err:?}"
    );
    assert!(
        err.contains(key),
        "check {name}: expected key {key:?} in {err:?}"
    );

    let guard = RunGuard::new("bad");
    let log = dir.join("never.alog");
    let out = run(&path, &guard.run, &log, &[]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "run {name}: {}", text_of(&out));
    assert!(
        err.contains(&want) && err.contains(key),
        "run {name}: {err:?}"
    );
    assert!(
        !log.exists(),
        "run {name}: no log may be written for a refused scenario"
    );
    assert_clean(&guard.run);
}

fn text_of(o: &std::process::Output) -> String {
    text(o)
}

fn ocm() -> String {
    std::fs::read_to_string(root().join("deploy/scalar-ocm.toml")).expect("deploy scenario")
}

#[test]
fn syntax_error() {
    let t = edit(&ocm(), "duration_s", "duration_s = = 100.0");
    refused("syntax", &t, line_of(&t, "duration_s"), "TOML syntax error");
}

#[test]
fn unknown_key() {
    let t = edit(&ocm(), "gamma =", "gamma = 1000.0\ngama = 10.0");
    refused("unknown-key", &t, line_of(&t, "gama"), "controller.gama");
}

#[test]
fn missing_field() {
    let t = edit(&ocm(), "gamma =", "");
    refused(
        "missing-field",
        &t,
        line_of(&t, "[controller]"),
        "controller.gamma",
    );
}

#[test]
fn non_positive_epsilon() {
    // The actuator table comes first, so its `epsilon` is the first one in the file.
    let t = ocm();
    let at = line_of(&t, "epsilon");
    let lines: Vec<String> = t
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == at {
                "epsilon = 0.0".into()
            } else {
                l.into()
            }
        })
        .collect();
    refused("epsilon", &lines.join("\n"), at, "actuator.epsilon");
}

#[test]
fn negative_rate() {
    let t = edit(&ocm(), "base_rate_hz", "base_rate_hz = -1000.0");
    refused(
        "rate",
        &t,
        line_of(&t, "base_rate_hz"),
        "scheduler.base_rate_hz",
    );
}

#[test]
fn zero_rate_divider() {
    let t = edit(
        &ocm(),
        "rate_divider = 10         # 100 Hz control frame",
        "rate_divider = 0",
    );
    refused(
        "divider",
        &t,
        line_of(&t, "rate_divider = 0"),
        "nodes.controller.rate_divider",
    );
}

#[test]
fn missing_file_is_bad_input() {
    let out = aeroloop()
        .arg("check")
        .arg(Path::new("deploy/does-not-exist.toml"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("does-not-exist.toml"));
}

#[test]
fn an_unwritable_log_path_is_bad_input_and_starts_nothing() {
    let guard = RunGuard::new("badlog");
    let log = Path::new("/proc/aeroloop-no-such-dir/run.alog");
    let out = run(&root().join("deploy/scalar-ocm.toml"), &guard.run, log, &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--log") && err.contains("/proc/aeroloop-no-such-dir"),
        "{err}"
    );
    assert_clean(&guard.run);
}

/// The split-elevator F-16 scenario with the plant's `effect` matrix (the first one in the file,
/// under `[plant]`) replaced by `effect`.
fn stab_jam_with_plant_effect(effect: &str) -> String {
    let text =
        std::fs::read_to_string(root().join("deploy/f16-ocm-stab-jam.toml")).expect("deploy");
    let plant_effect =
        "effect = [[0.5, 0.5, 0.0, 0.0], [-0.175, 0.175, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]";
    let first = text.find(plant_effect).expect("the plant's effect matrix");
    let mut bad = text.clone();
    bad.replace_range(first..first + plant_effect.len(), effect);
    bad
}

#[test]
fn a_plant_that_takes_fewer_surfaces_than_the_actuator_publishes() {
    // The actuator publishes four surfaces; a plant `effect` with three columns would reject
    // every surface sample at run time, so `check` refuses it.
    let bad = stab_jam_with_plant_effect(
        "effect = [[0.5, 0.5, 0.0], [-0.175, 0.175, 1.0], [0.0, 0.0, 0.0]]",
    );
    refused(
        "surface-count",
        &bad,
        line_of(&bad, "surfaces = ["),
        "actuator.surfaces",
    );
}

#[test]
fn a_controller_that_sends_fewer_commands_than_the_actuator_takes() {
    // Study 001's scalar controller sends one command; a surface set with two virtual controls
    // (both allocated to one surface) would reject every command at run time.
    let text = ocm();
    let start = text.find("[actuator]").expect("an actuator table");
    let end = text.find("[controller]").expect("a controller table");
    let mut bad = text.clone();
    bad.replace_range(
        start..end,
        r#"[actuator]
kind = "surface_set"
virtual_controls = ["a", "b"]
effective_controls = ["u"]
allocation = [[0.5, 0.5]]
effect = [[1.0]]
surfaces = [{ name = "u", model = { kind = "first_order", lambda_per_s = 0.1 }, min_deg = -90.0, max_deg = 90.0, rate_limit_deg_s = 1000.0 }]

"#,
    );
    refused(
        "command-count",
        &bad,
        line_of(&bad, "virtual_controls"),
        "actuator.virtual_controls",
    );
}

#[test]
fn a_miac_controller_that_does_not_match_its_identification_channel() {
    let text = std::fs::read_to_string(root().join("deploy/linear-miac-gpc.toml")).expect("deploy");
    // Parameters of the only channel start at 0.
    let bad = text.replacen("[controller]\n", "[controller]\nparam_offset = 1\n", 1);
    refused(
        "miac-offset",
        &bad,
        line_of(&bad, "param_offset"),
        "controller.param_offset",
    );
    // The controller at half the estimator's rate: the discrete model would not hold.
    let bad = text.replacen(
        "[plant]\n",
        "[nodes.controller]\nrate_divider = 2\n\n[plant]\n",
        1,
    );
    refused(
        "miac-period",
        &bad,
        line_of(&bad, "rate_divider"),
        "nodes.controller.rate_divider",
    );
}

#[test]
fn an_f16_plant_whose_effect_map_differs_from_the_surface_sets() {
    // The same shape, but no asymmetric moment from the split elevator.
    let effect = "effect = [[0.5, 0.5, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]";
    let bad = stab_jam_with_plant_effect(effect);
    refused("plant-effect", &bad, line_of(&bad, effect), "plant.effect");
}

#[test]
fn pinning_to_a_cpu_outside_the_affinity_set_is_refused() {
    use std::os::unix::process::CommandExt;
    let text = format!("{}\n[nodes.plant]\ncpu = 1\n", ocm());
    let dir = scratch("bad-cpu");
    let path = write(&dir, "cpu.toml", &text);
    // `check` restricted to CPU 0, like `taskset -c 0` or a cgroup-limited container: CPU 1 may
    // exist on the machine but not for this process.
    let mut cmd = aeroloop();
    cmd.arg("check").arg(&path);
    // SAFETY: sched_setaffinity on the child itself, between fork and exec; it touches no memory
    // of the parent.
    unsafe {
        cmd.pre_exec(|| {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(0, &mut set);
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = cmd.output().expect("check runs");
    assert_eq!(out.status.code(), Some(2), "{}", text_of(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nodes.plant.cpu") && err.contains("allowed: 0"),
        "{err}"
    );
    // `--pin-all` is checked the same way, before anything starts.
    let out = aeroloop()
        .args(["run", "--pin-all", "4096"])
        .arg(root().join("deploy/scalar-ocm.toml"))
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(2), "{}", text_of(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--pin-all 4096"));
}

#[test]
fn indices_into_other_nodes_samples_must_exist() {
    let text = std::fs::read_to_string(root().join("deploy/linear-miac-rst.toml")).expect("deploy");
    // The plant publishes α and q (2 measurements): output 5 of the identification channel and
    // the controller's output 7 point at nothing.
    let bad = text.replacen(
        "[[estimator.ident]]\noutput = 0",
        "[[estimator.ident]]\noutput = 5",
        1,
    );
    assert_ne!(bad, text, "the channel's output line moved");
    refused(
        "ident-output",
        &bad,
        line_of(&bad, "output = 5"),
        "estimator.ident[0].output",
    );
    // The controller controlling α while its channel identifies q: another transfer function.
    let bad = text.replacen(
        "[[estimator.ident]]\noutput = 0",
        "[[estimator.ident]]\noutput = 1",
        1,
    );
    refused(
        "miac-output",
        &bad,
        line_of(&bad, "output = 0"),
        "controller.output",
    );
}

#[test]
fn a_miac_design_that_counts_the_actuator_twice_is_refused() {
    // The channel identifies from the command (its model includes the actuator) while the design
    // adds the actuator lag again.
    let text = std::fs::read_to_string(root().join("deploy/linear-miac-rst.toml")).expect("deploy");
    let line = text
        .lines()
        .find(|l| l.starts_with("input = \"surface\""))
        .expect("the channel's input");
    let bad = text.replacen(line, "input = \"command\"", 1);
    refused(
        "miac-actuator",
        &bad,
        line_of(&bad, "actuator_lambda_per_s"),
        "controller.actuator_lambda_per_s",
    );
}

#[test]
fn a_controller_state_index_past_the_estimate_is_refused() {
    let text = std::fs::read_to_string(root().join("deploy/linear-lqr-ocm.toml")).expect("deploy");
    let bad = edit(&text, "state_indices = [0, 1]", "state_indices = [0, 7]");
    refused(
        "state-index",
        &bad,
        line_of(&bad, "state_indices"),
        "controller.state_indices",
    );
}

/// The OCM scenario with `link` (a `[[link]]` table and what follows it) appended.
fn with_link(link: &str) -> String {
    format!("{}\n{link}", ocm())
}

const COMMAND_LINK: &str = "[[link]]\ntopic = \"actuator_command\"\nconsumer = \"actuator\"\n";

#[test]
fn a_link_with_a_negative_delay() {
    let t = with_link(&format!("{COMMAND_LINK}known_delay_s = -0.01\n"));
    refused(
        "link-delay",
        &t,
        line_of(&t, "known_delay_s"),
        "link[0].known_delay_s",
    );
}

#[test]
fn a_link_loss_probability_outside_0_1() {
    let t = with_link(&format!(
        "{COMMAND_LINK}loss = {{ kind = \"bernoulli\", p = 1.5 }}\n"
    ));
    refused("link-loss", &t, line_of(&t, "loss ="), "link[0].loss.p");
}

#[test]
fn a_link_to_a_node_that_does_not_consume_the_topic() {
    let t = with_link("[[link]]\ntopic = \"actuator_command\"\nconsumer = \"plant\"\n");
    refused(
        "link-consumer",
        &t,
        line_of(&t, "consumer = \"plant\""),
        "link[0].consumer",
    );
    let t = with_link("[[link]]\ntopic = \"actuator_command\"\nconsumer = \"pilot\"\n");
    refused(
        "link-no-node",
        &t,
        line_of(&t, "consumer = \"pilot\""),
        "link[0].consumer",
    );
}

#[test]
fn link_changes_out_of_time_order() {
    let t = with_link(&format!(
        "{COMMAND_LINK}known_delay_s = 0.02\n\n[[link.change]]\nat_s = 50.0\nknown_delay_s = 0.06\n\n[[link.change]]\nat_s = 40.0\nknown_delay_s = 0.02\n"
    ));
    refused(
        "link-order",
        &t,
        line_of(&t, "at_s = 40.0"),
        "link[0].change[1].at_s",
    );
}

#[test]
fn a_link_delay_longer_than_the_run() {
    let t = with_link(&format!("{COMMAND_LINK}known_delay_s = 150.0\n"));
    refused(
        "link-long",
        &t,
        line_of(&t, "known_delay_s"),
        "link[0].known_delay_s",
    );
}

#[test]
fn an_empirical_delay_file_is_read_from_the_scenario_folder_and_checked_by_line() {
    let dir = scratch("link-empirical");
    let scenario = with_link(&format!(
        "{COMMAND_LINK}unknown_delay = {{ kind = \"empirical\", file = \"delays.csv\", column = 2 }}\n"
    ));
    let path = write(&dir, "s.toml", &scenario);
    write(&dir, "delays.csv", "t,delay_s\n0.0,0.012\n0.1,0.015\n");
    let ok = aeroloop()
        .arg("check")
        .arg(&path)
        .output()
        .expect("check runs");
    assert_eq!(ok.status.code(), Some(0), "{}", text(&ok));
    write(&dir, "delays.csv", "t,delay_s\n0.0,0.012\n0.1,late\n");
    let bad = aeroloop()
        .arg("check")
        .arg(&path)
        .output()
        .expect("check runs");
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    let err = String::from_utf8_lossy(&bad.stderr);
    // Located at the `file` key inside the inline table.
    let line = line_of(&scenario, "unknown_delay");
    let column = scenario
        .lines()
        .nth(line - 1)
        .and_then(|l| l.find("file ="))
        .expect("key")
        + 1;
    let want = format!(
        "{}:{line}:{column}: link[0].unknown_delay.file: {}:3: not a delay in seconds: `late`",
        path.display(),
        dir.join("delays.csv").display()
    );
    assert!(err.contains(&want), "expected {want:?} in {err:?}");
    std::fs::remove_file(dir.join("delays.csv")).expect("remove");
    let missing = aeroloop()
        .arg("check")
        .arg(&path)
        .output()
        .expect("check runs");
    assert_eq!(missing.status.code(), Some(2), "{}", text(&missing));
    assert!(
        String::from_utf8_lossy(&missing.stderr).contains("delays.csv: cannot read"),
        "{}",
        text(&missing)
    );
}

#[test]
fn a_link_whose_delay_needs_too_long_a_history_is_refused_by_name() {
    // 5 s of frames of a 1 kHz producer: more than a consumer may keep (time::MAX_HISTORY).
    let t =
        with_link("[[link]]\ntopic = \"sensors\"\nconsumer = \"estimator\"\nknown_delay_s = 5.0\n");
    refused(
        "link-history",
        &t,
        line_of(&t, "[[link]]"),
        "link[0]: link sensors → estimator: its longest delay (5000 ticks) needs a history of",
    );
}

/// scalar-ocm with the controller's rate group changing as `schedule` says.
fn ocm_scheduled(schedule: &str) -> String {
    edit(
        &ocm(),
        "rate_divider = 10         # 100 Hz control frame",
        &format!("rate_divider = 10\nrate_schedule = {schedule}"),
    )
}

#[test]
fn rate_schedule_out_of_time_order() {
    let t = ocm_scheduled("[{ at_s = 5.0, rate_divider = 5 }, { at_s = 2.0, rate_divider = 2 }]");
    refused(
        "schedule-order",
        &t,
        line_of(&t, "rate_schedule"),
        "nodes.controller.rate_schedule[1].at_s",
    );
}

#[test]
fn rate_schedule_zero_divider() {
    let t = ocm_scheduled("[{ at_s = 5.0, rate_divider = 0 }]");
    refused(
        "schedule-divider",
        &t,
        line_of(&t, "rate_schedule"),
        "nodes.controller.rate_schedule[0].rate_divider",
    );
}

#[test]
fn rate_schedule_after_the_run() {
    let t = ocm_scheduled("[{ at_s = 100.0, rate_divider = 5 }]");
    refused(
        "schedule-end",
        &t,
        line_of(&t, "rate_schedule"),
        "nodes.controller.rate_schedule[0].at_s",
    );
}

#[test]
fn rate_schedule_for_the_logger() {
    let t = format!(
        "{}\n[nodes.logger]\nrate_schedule = [{{ at_s = 1.0, rate_divider = 1 }}]\n",
        ocm()
    );
    refused(
        "schedule-logger",
        &t,
        line_of(&t, "rate_schedule"),
        "nodes.logger.rate_schedule",
    );
}

#[test]
fn rate_schedule_to_a_period_the_design_refuses() {
    // The anti-windup MRAC's forward-Euler stability check holds at 1 ms, not at 10 ms.
    let text = std::fs::read_to_string(root().join("deploy/scalar-anti-windup.toml"))
        .expect("deploy scenario");
    let t = format!(
        "{text}\n[nodes.controller]\nrate_schedule = [{{ at_s = 1.0, rate_divider = 10 }}]\n"
    );
    refused(
        "schedule-period",
        &t,
        line_of(&t, "rate_schedule"),
        "nodes.controller.rate_schedule[0].rate_divider",
    );
    let dir = scratch("schedule-period-why");
    let path = write(&dir, "p.toml", &t);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("0.01 s") && err.contains("controller.law.gamma"),
        "names the period and the check: {err}"
    );
}

#[test]
fn a_gpc_horizon_past_its_bound() {
    // Once accepted, and `check` died allocating 8 TB for it.
    let text = std::fs::read_to_string(root().join("deploy/linear-miac-gpc.toml")).expect("deploy");
    let bad = text.replacen("ny = 20,", "ny = 999999999999,", 1);
    refused(
        "gpc-ny",
        &bad,
        line_of(&bad, "design = "),
        "controller.design.ny",
    );
}

#[test]
fn a_fault_after_the_run_or_given_both_by_time_and_frame() {
    // A fault that would never happen is refused, not silently ignored; so is an ambiguous one.
    let fault = |start: &str| {
        format!(
            "{}\n[[fault]]\nnode = \"plant\"\nkind = \"exit\"\n{start}\n",
            ocm()
        )
    };
    let t = fault("at_frame = 99999999");
    refused(
        "fault-frame",
        &t,
        line_of(&t, "at_frame"),
        "fault[0].at_frame",
    );
    let t = fault("at_s = 9999.0");
    refused(
        "fault-late",
        &t,
        line_of(&t, "at_s = 9999"),
        "fault[0].at_s",
    );
    let t = fault("at_s = 1.0\nat_frame = 5");
    refused(
        "fault-both",
        &t,
        line_of(&t, "at_frame"),
        "fault[0].at_frame",
    );
}

#[test]
fn a_restart_that_cannot_be_or_a_budget_that_is_not_one() {
    // Each refused by key at its line, with why — before any process starts.
    let realtime = ocm().replace("seed = 1\n", "seed = 1\nmode = \"realtime\"\n");
    let with = |base: &str, section: &str, lines: &str| {
        base.replace(
            &format!("[{section}]\n"),
            &format!("[{section}]\n{lines}\n"),
        )
    };
    let cases: Vec<(&str, String, &str, &str, &str)> = vec![
        (
            "restart-plant",
            format!("{realtime}\n[nodes.plant]\non_failure = \"restart\"\n"),
            "on_failure",
            "nodes.plant.on_failure",
            "the plant is the aircraft",
        ),
        (
            "restart-lockstep",
            with(&ocm(), "nodes.controller", "on_failure = \"restart\""),
            "on_failure",
            "nodes.controller.on_failure",
            "needs [run] mode = \"realtime\"",
        ),
        (
            "backup-no-restart",
            with(&realtime, "nodes.controller", "backup_law = true"),
            "backup_law",
            "nodes.controller.backup_law",
            "with on_failure = \"restart\"",
        ),
        (
            "restart-max-zero",
            with(
                &realtime,
                "nodes.controller",
                "on_failure = \"restart\"\nrestart_max = 0",
            ),
            "restart_max",
            "nodes.controller.restart_max",
            "must be >= 1 restart",
        ),
        (
            "late-estimator",
            with(
                &realtime,
                "nodes.estimator",
                "liveness_warn_frames = 5\non_late = \"backup_law\"",
            ),
            "on_late",
            "nodes.estimator.on_late",
            "is for the controller only",
        ),
        (
            "late-no-warn",
            with(&realtime, "nodes.controller", "on_late = \"backup_law\""),
            "on_late",
            "nodes.controller.on_late",
            "needs liveness_warn_frames",
        ),
        (
            "slower-plant",
            format!(
                "{realtime}\n[nodes.plant]\noverrun_warn_frames = 3\non_late = \"slower_rate\"\nslower_rate_divider = 2\n"
            ),
            "on_late",
            "nodes.plant.on_late",
            "is for the estimator and the controller only",
        ),
        (
            "slower-not-slower",
            with(
                &realtime,
                "nodes.controller",
                "overrun_warn_frames = 3\non_late = \"slower_rate\"\nslower_rate_divider = 10",
            ),
            "on_late",
            "nodes.controller.on_late",
            "needs slower_rate_divider, larger than rate_divider",
        ),
        (
            "standby-no-restart",
            with(&realtime, "nodes.controller", "standby = true"),
            "standby",
            "nodes.controller.standby",
            "is for an estimator, controller or actuator with on_failure = \"restart\"",
        ),
        (
            "slower-divider-alone",
            with(&realtime, "nodes.controller", "slower_rate_divider = 20"),
            "slower_rate_divider",
            "nodes.controller.slower_rate_divider",
            "is for on_late = \"slower_rate\"",
        ),
        (
            "overrun-warn-too-many",
            with(&realtime, "nodes.controller", "overrun_warn_frames = 33"),
            "overrun_warn_frames",
            "nodes.controller.overrun_warn_frames",
            "must be at most 32 frames, got 33",
        ),
        (
            "late-lockstep",
            with(
                &ocm(),
                "nodes.controller",
                "liveness_warn_frames = 5\non_late = \"backup_law\"",
            ),
            "on_late",
            "nodes.controller.on_late",
            "in lockstep no node is ever late",
        ),
        (
            "raw-no-timeout",
            with(
                &realtime,
                "nodes.controller",
                "on_estimate_lost = \"raw_measurements\"",
            ),
            "on_estimate_lost",
            "nodes.controller.on_estimate_lost",
            "needs input_timeout_s",
        ),
        (
            "raw-actuator",
            format!("{realtime}\n[nodes.actuator]\ninput_timeout_s = 0.05\non_estimate_lost = \"raw_measurements\"\n"),
            "on_estimate_lost",
            "nodes.actuator.on_estimate_lost",
            "is for the controller only",
        ),
        (
            "restart-window",
            with(
                &realtime,
                "nodes.controller",
                "on_failure = \"restart\"\nrestart_window_s = -1.0",
            ),
            "restart_window_s",
            "nodes.controller.restart_window_s",
            "must be finite, > 0",
        ),
    ];
    for (name, text, line, key, why) in cases {
        refused(name, &text, line_of(&text, line), key);
        let dir = scratch(&format!("bad-{name}-why"));
        let said = check_refused(&write(&dir, "s.toml", &text));
        assert!(said.contains(why), "{name}: {said}");
    }
    // A MIAC controller has no fixed baseline to fly once restarted.
    let miac = std::fs::read_to_string(root().join("deploy/linear-miac-gpc.toml"))
        .expect("deploy")
        .replacen("[run]\n", "[run]\nmode = \"realtime\"\n", 1);
    let miac = format!("{miac}\n[nodes.controller]\non_failure = \"restart\"\nbackup_law = true\n");
    assert_eq!(miac.matches("[nodes.controller]").count(), 1, "one section");
    refused(
        "backup-miac",
        &miac,
        line_of(&miac, "backup_law"),
        "nodes.controller.backup_law",
    );
    // Nor one to be degraded to.
    let miac = miac.replace(
        "backup_law = true\n",
        "liveness_warn_frames = 5\non_late = \"backup_law\"\n",
    );
    assert!(miac.contains("on_late"));
    refused(
        "late-miac",
        &miac,
        line_of(&miac, "on_late"),
        "nodes.controller.on_late",
    );
}

#[test]
fn a_process_fault_in_process_is_refused_by_key_not_ignored() {
    // One thread has no process to exit, abort, fail at start or slow: `--in-process` refuses
    // those by key, before anything is flown (a corrupt fault flies in process:
    // tests/fault_responses.rs compares it with the process group's records).
    for (i, kind) in ["exit", "abort", "fail_at_start", "slow"]
        .into_iter()
        .enumerate()
    {
        let extra = if kind == "slow" {
            "compute_us = 100\n"
        } else {
            ""
        };
        let text = format!(
            "{}\n[[fault]]\nnode = \"controller\"\nkind = \"corrupt\"\ncorrupt = \"nan\"\nat_s = 1.0\n\n[[fault]]\nnode = \"estimator\"\nkind = \"{kind}\"\nat_s = 1.0\n{extra}",
            ocm()
        );
        let dir = scratch(&format!("bad-in-process-{i}"));
        let path = write(&dir, "s.toml", &text);
        let log = dir.join("run.alog");
        let out = aeroloop()
            .arg("run")
            .arg(&path)
            .arg("--in-process")
            .arg("--log")
            .arg(&log)
            .output()
            .expect("aeroloop run");
        let said = text_of(&out);
        assert_eq!(out.status.code(), Some(2), "{kind}: {said}");
        assert!(
            said.contains(&format!(
                "fault[1].kind: \"{kind}\" is a fault of a process"
            )),
            "{kind}: {said}"
        );
        assert!(!log.exists(), "{kind}: nothing flown");
    }
}

#[test]
fn an_f16_damage_that_changes_nothing_or_too_much_and_a_slow_surface_that_is_not_there() {
    let text = std::fs::read_to_string(root().join("deploy/f16-ocm-damage.toml")).expect("deploy");
    let line = line_of(&text, "changes = [");
    refused(
        "damage-nothing",
        &edit(&text, "changes = [", "changes = [{ t = 10.0 }]"),
        line,
        "plant.changes[0]: changes nothing: give xcg, damage or both",
    );
    refused(
        "damage-too-much",
        &edit(
            &text,
            "changes = [",
            "changes = [{ t = 10.0, damage = { rolling_moment = -0.5, mass_factor = 0.3 } }]",
        ),
        line,
        "plant.changes[0].damage.rolling_moment",
    );
    // A slow surface the inner loop does not have (its b1 has three columns).
    let slow = text.replace(
        "[controller.inner_loop.reference]",
        "[controller.inner_loop.slow_surface]\nsurface = 3\nepsilon = 0.01\nlambda_per_s = 50.0\n\n[controller.inner_loop.reference]",
    );
    assert_ne!(slow, text);
    refused(
        "slow-surface-missing",
        &slow,
        line_of(&slow, "surface = 3"),
        "controller.inner_loop.slow_surface.surface: 3 is not a surface (0..3)",
    );
    // ε̂ for a command that does not divide by it.
    let stray = edit(
        &text,
        "air_data = {",
        "air_data = { alpha_index = 1, beta_index = 2 }\nepsilon_source = \"estimator\"",
    );
    refused(
        "epsilon-source-stray",
        &stray,
        line_of(&stray, "epsilon_source = "),
        "controller.epsilon_source: \"estimator\" feeds the slow surface's command",
    );
}
