//! The link models in the running group: every mode releases the same frames from the same seed,
//! the log's realised delays and losses match what each `[[link]]` says, and a controller flies
//! through a delayed, lossy link with its inputs held and flagged as the log says.
mod common;

use aeroloop_runtime::log::{LogReader, Summary};
use aeroloop_schemas::record::Record;
use aeroloop_schemas::{flags, link_status, NodeRole, Topic};
use common::*;
use std::path::Path;

/// scalar-ocm for `seconds` with `seed` and the `[[link]]` tables of `links`.
fn scenario(seconds: f64, seed: u64, links: &str) -> String {
    let text = deploy_with_duration("scalar-ocm.toml", seconds);
    assert!(text.contains("seed = 1\n"), "scalar-ocm says `seed = 1`");
    format!(
        "{}\n{links}",
        text.replace("seed = 1\n", &format!("seed = {seed}\n"))
    )
}

#[test]
fn the_same_seed_gives_the_same_releases_in_every_mode_and_another_seed_others() {
    let dir = scratch("net-modes");
    let text = scenario(2.0, 11, TWO_LINK_MODELS);
    let lockstep = run_ok(&dir, "lockstep", &text, &[]);
    let in_process = run_ok(&dir, "in-process", &text, &["--in-process"]);
    let realtime = run_ok(&dir, "realtime", &text, &["--realtime"]);
    assert!(
        record_bytes(&lockstep) == record_bytes(&in_process),
        "lockstep multi-process and in-process records differ"
    );
    let reference = link_tables(&lockstep);
    assert_eq!(reference.len(), 2001);
    assert_eq!(link_tables(&in_process), reference);
    // Real time may skip ticks to catch up; every tick it did release carries the same table.
    let rt = link_tables(&realtime);
    assert!(rt.len() > 1000, "real time released {} ticks", rt.len());
    for (k, table) in &rt {
        assert_eq!(Some(table), reference.get(k), "real-time tick {k}");
    }
    // The network did something, and another seed makes it do something else.
    let lost = |log: &Path| {
        link_of(log, Topic::ActuatorCommand, NodeRole::Actuator)
            .iter()
            .filter(|(_, l)| l.status == link_status::LOST)
            .count()
    };
    assert!(lost(&lockstep) > 5);
    let other = run_ok(&dir, "seed-12", &scenario(2.0, 12, TWO_LINK_MODELS), &[]);
    assert_ne!(link_tables(&other), reference);
}

/// z-tolerance for proportions and means: four standard deviations.
const Z: f64 = 4.0;

fn assert_near(what: &str, got: f64, want: f64, sd: f64) {
    assert!(
        (got - want).abs() <= Z * sd,
        "{what}: {got} is not within {Z}σ = {} of {want}",
        Z * sd
    );
}

#[test]
fn the_logged_delays_and_losses_match_each_model() {
    // The estimator and the controller run every 10th tick (100 Hz) and every delay is shorter:
    // each of their frames arrives before the next is sent, so every one is delivered (or lost)
    // once and the log shows each frame's own delay.
    let links = r#"
[[link]]
topic = "estimate"
consumer = "controller"
known_delay_s = 0.004
[[link.change]]
at_s = 1.5
known_delay_s = 0.007

[[link]]
topic = "actuator_command"
consumer = "actuator"
unknown_delay = { kind = "uniform", min_s = 0.0, max_s = 0.009 }

[[link]]
topic = "actuator_command"
consumer = "estimator"
unknown_delay = { kind = "exponential", mean_s = 0.002 }
max_delay_s = 0.009

[[link]]
topic = "sensors"
consumer = "estimator"
loss = { kind = "bernoulli", p = 0.2 }

[[link]]
topic = "surface_positions"
consumer = "plant"
loss = { kind = "gilbert_elliott", p_good_to_bad = 0.05, p_bad_to_good = 0.25 }

[[link]]
topic = "surface_positions"
consumer = "estimator"
[[link.cut]]
from_s = 2.0
until_s = 2.5
"#;
    let dir = scratch("net-stats");
    let log = run_ok(&dir, "stats", &scenario(4.0, 5, links), &[]);
    let delivered = |topic, consumer| -> Vec<(u64, u64)> {
        link_of(&log, topic, consumer)
            .into_iter()
            .filter(|(_, l)| l.status == link_status::NEW)
            .map(|(k, l)| (k, l.delay_ticks))
            .collect()
    };

    // Constant, then changed at 1.5 s: frames sent before tick 1500 take 4 ticks, after it 7.
    let est = delivered(Topic::Estimate, NodeRole::Controller);
    // The last frame (4000) would arrive after the run.
    assert_eq!(est.len(), 400, "every estimate delivered once");
    for (k, d) in &est {
        let sent = k - d;
        assert_eq!(
            *d,
            if sent < 1500 { 4 } else { 7 },
            "estimate sent at {sent}"
        );
        assert_eq!(sent % 10, 0, "the estimator's frames");
    }
    assert!(
        est.iter().any(|(k, _)| *k == 1507),
        "the change applies from its tick"
    );

    // Uniform on (0, 9 ms], rounded up to whole ticks: 1..=9 ticks, each with probability 1/9.
    let cmd = delivered(Topic::ActuatorCommand, NodeRole::Actuator);
    let n = cmd.len() as f64;
    assert_eq!(cmd.len(), 400);
    let mean = cmd.iter().map(|(_, d)| *d as f64).sum::<f64>() / n;
    assert_near(
        "uniform mean (ticks)",
        mean,
        5.0,
        (80.0f64 / 12.0).sqrt() / n.sqrt(),
    );
    for j in 1..=9u64 {
        let f = cmd.iter().filter(|(_, d)| *d == j).count() as f64 / n;
        let p = 1.0 / 9.0;
        assert_near(
            &format!("uniform P({j} ticks)"),
            f,
            p,
            (p * (1.0 - p) / n).sqrt(),
        );
    }
    assert!(cmd.iter().all(|(_, d)| (1..=9).contains(d)));

    // Exponential, mean 2 ms, capped at 9 ms: P(j ticks) = e^{-(j-1)/2} − e^{-j/2}, j = 1..=9;
    // longer is lost, with probability e^{-9/2}.
    let link = link_of(&log, Topic::ActuatorCommand, NodeRole::Estimator);
    let exp: Vec<u64> = link
        .iter()
        .filter(|(_, l)| l.status == link_status::NEW)
        .map(|(_, l)| l.delay_ticks)
        .collect();
    let lost = link
        .iter()
        .filter(|(_, l)| l.status == link_status::LOST)
        .count() as f64;
    let frames = exp.len() as f64 + lost;
    assert!(
        (400.0..=401.0).contains(&frames),
        "every command delivered or lost once: {frames}"
    );
    let p_lost = (-4.5f64).exp();
    assert_near(
        "exponential loss beyond max_delay_s",
        lost / frames,
        p_lost,
        (p_lost * (1.0 - p_lost) / frames).sqrt().max(1.0 / frames),
    );
    let pj = |j: u64| (-((j - 1) as f64) / 2.0).exp() - (-(j as f64) / 2.0).exp();
    let kept = 1.0 - p_lost;
    let want_mean = (1..=9).map(|j| j as f64 * pj(j)).sum::<f64>() / kept;
    let want_sq = (1..=9).map(|j| (j * j) as f64 * pj(j)).sum::<f64>() / kept;
    let m = exp.len() as f64;
    let got_mean = exp.iter().map(|d| *d as f64).sum::<f64>() / m;
    assert_near(
        "exponential mean (ticks)",
        got_mean,
        want_mean,
        (want_sq - want_mean * want_mean).sqrt() / m.sqrt(),
    );
    assert!(exp.iter().all(|d| (1..=9).contains(d)));

    // Bernoulli, p = 0.2, on a link that sends a frame every tick with no delay: a tick is lost or
    // new, independently.
    let s = link_of(&log, Topic::Sensors, NodeRole::Estimator);
    let n = s.len() as f64;
    let lost = s
        .iter()
        .filter(|(_, l)| l.status == link_status::LOST)
        .count() as f64;
    assert_near("Bernoulli loss", lost / n, 0.2, (0.2 * 0.8 / n).sqrt());

    // Gilbert–Elliott (lose every frame in the bad state): stationary loss p_gb / (p_gb + p_bg)
    // = 1/6, in bursts of mean 1/p_bg = 4 frames. Successive frames are correlated (λ = 0.7),
    // which widens the loss rate's spread by (1 + λ)/(1 − λ).
    let g = link_of(&log, Topic::SurfacePositions, NodeRole::Plant);
    let statuses: Vec<bool> = g
        .iter()
        .filter(|(k, _)| *k >= 1)
        .map(|(_, l)| l.status == link_status::LOST)
        .collect();
    let n = statuses.len() as f64;
    let rate = statuses.iter().filter(|l| **l).count() as f64 / n;
    let pi = 1.0 / 6.0;
    assert_near(
        "Gilbert–Elliott loss",
        rate,
        pi,
        (pi * (1.0 - pi) * (1.7 / 0.3) / n).sqrt(),
    );
    let mut bursts = Vec::new();
    let mut run = 0u64;
    for lost in &statuses {
        if *lost {
            run += 1;
        } else if run > 0 {
            bursts.push(run as f64);
            run = 0;
        }
    }
    let b = bursts.len() as f64;
    let mean_burst = bursts.iter().sum::<f64>() / b;
    assert_near(
        "Gilbert–Elliott burst length",
        mean_burst,
        4.0,
        (0.75f64).sqrt() / 0.25 / b.sqrt(),
    );

    // A cut from 2.0 to 2.5 s: every frame sent in it is lost, and none other.
    for (k, l) in link_of(&log, Topic::SurfacePositions, NodeRole::Estimator) {
        let want = match k {
            0 => link_status::HELD,
            2000..=2499 => link_status::LOST,
            _ => link_status::NEW,
        };
        assert_eq!(l.status, want, "tick {k}");
    }

    // The summary's network section says the same.
    let summary = Summary::from_path(&log).expect("summary");
    let find = |t: &str, c: &str| {
        summary
            .network
            .iter()
            .find(|l| l.topic == t && l.consumer == c)
            .unwrap_or_else(|| panic!("{t} → {c} in {:?}", summary.network))
            .clone()
    };
    let e = find("estimate", "controller");
    let d = e.delay_ms.expect("delays");
    assert_eq!((d.min_ms, d.max_ms, d.count), (4.0, 7.0, 400));
    assert_eq!(e.lost, 0);
    let cut = find("surface_positions", "estimator");
    assert_eq!((cut.lost, cut.longest_hold_ticks), (500, 500));
    let b = find("sensors", "estimator");
    assert!((b.loss_rate - 0.2).abs() < 0.03, "{b:?}");
    assert_eq!(summary.network.len(), 6);
    assert!(summary.render_table().contains("network      "));
}

#[test]
fn the_controller_flies_through_a_delayed_lossy_link_holding_as_the_log_says() {
    let links = r#"
[[link]]
topic = "estimate"
consumer = "controller"
known_delay_s = 0.020

[[link]]
topic = "actuator_command"
consumer = "actuator"
loss = { kind = "bernoulli", p = 0.05 }
"#;
    let dir = scratch("net-fly");
    let text = scenario(10.0, 3, links);
    let log = run_ok(&dir, "fly", &text, &[]);
    let s = Summary::from_path(&log).expect("summary");
    assert_eq!(s.ticks, 10_001, "every tick, nothing stalled");
    assert!(s.tail.is_clean());
    let rms = s.tracking.rms_e.expect("tracking");
    assert!(
        rms.is_finite() && rms < 1.0,
        "the loop still tracks: rms e {rms}"
    );
    // Every command frame lost on the way is an INPUT_LOST event of the actuator in that frame
    // (it runs every tick), and its surfaces of that frame are flagged held.
    let lost_ticks: Vec<u64> = link_of(&log, Topic::ActuatorCommand, NodeRole::Actuator)
        .into_iter()
        .filter(|(_, l)| l.status == link_status::LOST)
        .map(|(k, _)| k)
        .collect();
    assert!(lost_ticks.len() > 20);
    let mut reader = LogReader::open(&log).expect("log");
    let mut lost_events = Vec::new();
    let mut held_surfaces = std::collections::BTreeSet::new();
    let mut held_commands = 0u64;
    for e in reader.records() {
        match e.expect("record").record {
            Record::Event(ev)
                if ev.code == aeroloop_schemas::event_code::INPUT_LOST
                    && ev.header.source == NodeRole::Actuator as u16 =>
            {
                lost_events.push(ev.header.frame);
            }
            Record::SurfacePositions(p) if p.header.flags & flags::INPUT_HELD != 0 => {
                held_surfaces.insert(p.header.frame);
            }
            Record::ActuatorCommand(c) if c.header.flags & flags::INPUT_HELD != 0 => {
                held_commands += 1;
            }
            _ => {}
        }
    }
    assert_eq!(lost_events, lost_ticks, "one INPUT_LOST per lost frame");
    assert!(lost_ticks.iter().all(|k| held_surfaces.contains(k)));
    // The controller's first two frames see no estimate yet (20 ms), and are flagged held; later
    // ones each get the estimate of two frames before, fresh.
    assert_eq!(
        held_commands, 2,
        "the controller holds only before the first estimate"
    );
    let est = link_of(&log, Topic::Estimate, NodeRole::Controller);
    assert!(est
        .iter()
        .filter(|(k, _)| *k >= 20 && k % 10 == 0)
        .all(|(k, l)| l.frame == k - 20 && l.status == link_status::NEW && l.delay_ticks == 20));
    // The same flight in one process writes the same records.
    let in_process = run_ok(&dir, "fly-in-process", &text, &["--in-process"]);
    assert!(record_bytes(&log) == record_bytes(&in_process));
}

/// Per modelled link: ticks, new, lost, held, longest hold — what the summary's network section
/// says, counted here over every tick.
type Tally = (u64, u64, u64, u64, u64);

#[test]
fn ticks_where_nothing_runs_are_not_issued_and_the_log_loses_nothing_by_it() {
    use aeroloop_runtime::time::{Releases, STEP_ROLES};
    let dir = scratch("net-idle");
    let text = ten_times_finer(&scenario(2.0, 5, TWO_LINK_MODELS));
    let lockstep = run_ok(&dir, "lockstep", &text, &[]);
    let in_process = run_ok(&dir, "in-process", &text, &["--in-process"]);
    let realtime = run_ok(&dir, "realtime", &text, &["--realtime"]);
    assert!(
        record_bytes(&lockstep) == record_bytes(&in_process),
        "lockstep multi-process and in-process records differ"
    );
    // A log window narrower than the gaps between issued ticks (the logger is then rung for
    // nearly every tick, and a tick may be past its window) writes the same records.
    assert!(text.contains(
        "watchdog_ms = 5000
"
    ));
    let narrow_text = text.replace(
        "watchdog_ms = 5000
",
        "watchdog_ms = 5000
log_window = 2
",
    );
    let narrow = run_ok(&dir, "narrow", &narrow_text, &[]);
    assert!(
        record_bytes(&narrow) == record_bytes(&lockstep),
        "a log window of 2 changes the records"
    );

    // Every tick, one by one, from the scenario's own topology and link models: the ones a node
    // runs in, the network delivers or loses at, and the end are wanted; the rest are idle.
    let loaded =
        aeroloop::scenario::load_text(&dir.join("lockstep.toml"), &text).expect("scenario");
    let topo = loaded.value.topology().expect("topology");
    let mut releases = Releases::new(&topo).expect("link models");
    let mut wanted = std::collections::BTreeMap::new();
    let mut tally: std::collections::BTreeMap<(u16, u16), (Tally, u64)> = Default::default();
    for k in 0..=topo.last_frame() {
        let t = releases.tick(&topo, k);
        let runs = STEP_ROLES.iter().any(|r| t.runs(*r));
        let mut network = false;
        for l in t.links().iter().filter(|l| l.modelled()) {
            let ((ticks, new, lost, held, longest), hold) =
                tally.entry((l.topic, l.consumer)).or_default();
            *ticks += 1;
            match l.status {
                link_status::NEW => *new += 1,
                link_status::LOST => *lost += 1,
                link_status::HELD => *held += 1,
                _ => {}
            }
            if l.status == link_status::HELD || l.status == link_status::LOST {
                *hold += 1;
                *longest = (*longest).max(*hold);
            } else {
                *hold = 0;
            }
            network |= l.status != link_status::HELD;
        }
        if runs || network || t.is_end() {
            let table: Vec<LinkEntry> = t
                .links()
                .iter()
                .map(|l| (l.topic, l.consumer, l.frame, l.status, l.delay_ticks))
                .collect();
            wanted.insert(k, table);
        }
    }
    let frames = topo.last_frame() + 1;
    let idle = frames - wanted.len() as u64;
    eprintln!(
        "{frames} frames: {} ticks issued, {idle} idle",
        wanted.len()
    );
    assert!(
        idle > frames * 3 / 4,
        "most ticks are idle: {idle} of {frames}"
    );
    assert!(
        wanted.len() as u64 > 2001,
        "deliveries between node ticks are issued too"
    );
    let logged = link_tables(&lockstep);
    assert!(logged == wanted, "the issued ticks or their tables differ");

    // The summary counts the idle ticks and says what the network did as if every tick had been
    // logged.
    let s = Summary::from_path(&lockstep).expect("summary");
    assert_eq!((s.ticks, s.ticks_idle), (wanted.len() as u64, idle));
    assert_eq!(s.network.len(), tally.len());
    for n in &s.network {
        let topic = Topic::from_name(&n.topic).expect("topic");
        let consumer = NodeRole::from_name(&n.consumer).expect("consumer");
        let (counted, _) = tally[&(topic as u16, consumer as u16)];
        assert_eq!(
            (n.ticks, n.new, n.lost, n.held, n.longest_hold_ticks),
            counted,
            "{} → {}",
            n.topic,
            n.consumer
        );
    }
    assert!(s.render_table().contains("idle, not issued"));

    // Real time issues the same ticks with the same tables (it may skip some to catch up).
    let rt = link_tables(&realtime);
    assert!(rt.len() > 1000, "real time released {} ticks", rt.len());
    for (k, table) in &rt {
        assert_eq!(Some(table), wanted.get(k), "real-time tick {k}");
    }
}
