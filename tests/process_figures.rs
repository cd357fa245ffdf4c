//! What the real process group reports about itself: per node process its steady-state
//! allocations, peak RSS and wake-ups (`aeroloop run --json`, `processes`), and per link the hop
//! latency from the producer's publish stamp to the consumer's own receive stamp (the summary's
//! `frames.links`). No timing is asserted: only that the figures exist, come from where they say,
//! and that the steady state allocates nothing of our own.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use aeroloop_schemas::NodeRole;
use common::*;
use serde_json::Value;
use std::collections::BTreeMap;

/// Samples each source published with a frame in `from..to`, every topic (heartbeats and events
/// included): iceoryx2 0.10 allocates one small shared-state object per loan
/// (`Publisher::loan_uninit`), so this is what a process may allocate in its window.
fn published_between(log: &std::path::Path, from: u64, to: u64) -> BTreeMap<u16, u64> {
    let mut n = BTreeMap::new();
    let mut reader = LogReader::open(log).expect("log");
    for e in reader.records() {
        let rec = e.expect("record").record;
        if let (Some(h), false) = (rec.header(), matches!(rec, Record::WallClock(_))) {
            if (from..to).contains(&h.frame) {
                *n.entry(h.source).or_default() += 1;
            }
        }
    }
    n
}

#[test]
fn every_node_process_allocates_only_iceoryx2s_loans_in_its_steady_state() {
    let dir = scratch("process-figures");
    let guard = RunGuard::new("mem");
    let scenario = write(
        &dir,
        "scalar.toml",
        &deploy_with_duration("scalar-ocm.toml", 8.0),
    );
    let log = dir.join("scalar.alog");
    let out = run(&scenario, &guard.run, &log, &["--json"]);
    assert!(out.status.success(), "{}", text(&out));
    assert_clean(&guard.run);
    let json: Value = serde_json::from_slice(&out.stdout).expect("--json prints JSON");
    let processes = json["processes"].as_array().expect("processes");
    assert_eq!(processes.len(), 6, "six node processes");
    for p in processes {
        let role = p["role"].as_str().expect("role");
        let m = &p["memory"];
        assert_eq!(
            m["counting"], true,
            "{role}: the counting allocator is installed"
        );
        assert_eq!(
            m["window_complete"], true,
            "{role}: went through its window"
        );
        let u = &p["usage"];
        let rss = u["peak_rss_kib"].as_u64().expect("peak RSS");
        // A process of this binary maps at least a few MiB, and none should be near 1 GiB.
        assert!(
            (1024..1024 * 1024).contains(&rss),
            "{role}: peak RSS {rss} KiB"
        );
        assert!(
            u["voluntary_switches"].as_u64().expect("switches") > 0,
            "{role}: a node waits on its doorbell"
        );
    }
    // The window (the middle half of the run) is the same in every process.
    let window = &processes[0]["memory"]["window"];
    let (from, to) = (
        window[0].as_u64().expect("from"),
        window[1].as_u64().expect("to"),
    );
    assert_eq!((from, to), (2000, 6000), "the middle half of 8001 frames");
    // Allowed: one loan per sample published in the window. The window opens and closes at the
    // first frame each process reaches at or past its ends, so a slower rate group (the
    // controller's 10 frames) or the logger's batches (its window of 64 frames) blur the ends by
    // at most that many frames' samples — far fewer than one stray allocation per step would add.
    let slack = 128;
    let inner = published_between(&log, from + slack, to.saturating_sub(slack));
    let outer = published_between(&log, from.saturating_sub(slack), to + slack);
    for p in processes {
        let role = NodeRole::from_name(p["role"].as_str().expect("role")).expect("a role");
        let allocations = p["memory"]["allocations"].as_u64().expect("allocations");
        let (lo, hi) = if role == NodeRole::Logger {
            // The logger logs a heartbeat of its own per frame but sends one per batch: in
            // lockstep a batch is a window of 64 frames (the scheduler rings it when the window
            // is full); twice that many is the most it may send.
            (1, 2 * (to - from) / 64)
        } else {
            (
                inner.get(&(role as u16)).copied().unwrap_or(0),
                outer.get(&(role as u16)).copied().unwrap_or(0),
            )
        };
        assert!(
            lo > 0 && (lo..=hi).contains(&allocations),
            "{role}: {allocations} allocations in frames {from}..{to}, expected one per \
             published sample ({lo}..={hi}): something of ours allocates in the steady state"
        );
    }

    // Every link of the scenario has its hop latency, measured at the consumer.
    let links = json["frames"]["links"].as_array().expect("frames.links");
    let hop = |topic: &str, consumer: &str| {
        links
            .iter()
            .find(|l| l["topic"] == topic && l["consumer"] == consumer)
            .map(|l| l["hop"]["count"].as_u64().expect("count"))
    };
    for (topic, consumer, every) in [
        ("tick", "plant", 1),
        ("tick", "actuator", 1),
        ("sensors", "estimator", 10),
        ("estimate", "controller", 10),
        ("actuator_command", "actuator", 10),
        ("surface_positions", "plant", 1),
    ] {
        let n = hop(topic, consumer).unwrap_or_else(|| panic!("no hops for {topic} → {consumer}"));
        // One per new sample the consumer steps with: the controller's command (100 Hz) is
        // released again to the 1 kHz actuator for ten frames, but received once.
        let expected = 8001 / every;
        assert!(
            n + 2 >= expected && n <= 8001,
            "{topic} → {consumer}: {n} hops, expected about {expected}"
        );
    }
    assert!(
        hop("sensors", "logger").is_some(),
        "the logger is a consumer too"
    );
}

#[test]
fn in_process_runs_report_no_hops() {
    let dir = scratch("process-figures-inproc");
    let log = run_ok(
        &dir,
        "inproc",
        &deploy_with_duration("scalar-ocm.toml", 1.0),
        &["--in-process"],
    );
    let s = aeroloop_runtime::log::Summary::from_path(&log).expect("summary");
    assert!(
        s.frames.links.is_empty(),
        "nothing is published in-process, so no hop is measured: {:?}",
        s.frames.links
    );
}
