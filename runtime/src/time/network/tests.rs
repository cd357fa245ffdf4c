//! The link model, tick by tick: every expected release is worked out here from the model's
//! definition (arrival = send + delay rounded up to ticks, then the next bus slot; the policy
//! at each tick), never copied from a run.
use super::*;
use crate::time::{Link, Topology};
use aeroloop_schemas::{ActuatorCommand, NodeRole, Topic, NO_RELEASE};
use std::path::Path;

const MS: u64 = 1_000_000;

fn ctx(dt_ns: u64, duration_s: f64) -> LinkContext<'static> {
    LinkContext {
        base_dt_ns: dt_ns,
        duration_s,
        base_dir: Path::new("."),
    }
}

fn command() -> LinkSpec {
    LinkSpec::ideal(Topic::ActuatorCommand, NodeRole::Actuator)
}

fn model(spec: &LinkSpec, dt_ns: u64, duration_s: f64, divider: u32) -> LinkModel {
    let plan = spec.plan(&ctx(dt_ns, duration_s)).expect("a valid link");
    LinkModel::builder(&plan)
        .seed(7)
        .link_index(4)
        .producer_divider(divider)
        .create()
        .expect("a buildable link")
}

/// Steps `m` through ticks `0..n` with a producer that sends every `divider`-th tick.
fn run(m: &mut LinkModel, n: u64, divider: u64) -> Vec<Release> {
    (0..n)
        .map(|k| m.step(k, k.is_multiple_of(divider).then_some(k)))
        .collect()
}

#[test]
fn an_ideal_link_releases_what_the_topology_releases() {
    for (dividers, lag) in [
        ([1, 1, 1, 1, 1, 1], 0),
        ([1, 1, 10, 10, 3, 1], 0),
        ([1, 2, 1, 1, 5, 1], 1),
    ] {
        for link in [
            Link {
                topic: Topic::ActuatorCommand,
                consumer: NodeRole::Actuator,
                lag,
            },
            Link {
                topic: Topic::SurfacePositions,
                consumer: NodeRole::Plant,
                lag: 1,
            },
        ] {
            let topo = Topology::new(1000.0, dividers, vec![link], 0.5).expect("topology");
            let producer = link.topic.producer().expect("a data topic");
            let spec = LinkSpec::ideal(link.topic, link.consumer);
            let mut m = model(&spec, topo.base_dt_ns(), 0.5, dividers[producer as usize]);
            let mut previous = None;
            for k in 0..=topo.last_frame() {
                let produced = k
                    .checked_sub(u64::from(link.lag))
                    .filter(|at| topo.runs(producer, *at));
                let r = m.step(k, produced);
                assert_eq!(r.tick_frame(), topo.release(&link, k), "{link:?} at {k}");
                let status = if r.frame != previous {
                    LinkStatus::New
                } else {
                    LinkStatus::Held
                };
                assert_eq!(r.status, status, "{link:?} at {k}");
                assert_eq!(r.delay_ticks, 0);
                previous = r.frame;
            }
        }
    }
    // Nothing before the first frame.
    let mut m = model(&command(), MS, 1.0, 1);
    let r = m.step(0, None);
    assert_eq!(
        (r.frame, r.status, r.tick_frame()),
        (None, LinkStatus::Held, NO_RELEASE)
    );
}

#[test]
fn delays_round_up_to_the_base_tick_and_a_finer_tick_gives_finer_delays() {
    let delay_at = |known_s: f64, dt_ns: u64| {
        let mut spec = command();
        spec.known_delay_s = known_s;
        let mut m = model(&spec, dt_ns, 1.0, 1);
        let releases = run(&mut m, 400, 1);
        let first = releases
            .iter()
            .position(|r| r.frame.is_some())
            .expect("a delivery");
        assert_eq!(releases[first].frame, Some(0));
        assert_eq!(releases[first].delay_ticks, first as u64);
        first as u64
    };
    // 20 ms is exactly 20 ticks of 1 ms; 20.5 ms is 21 (a sample never arrives early), and 205
    // ticks of 0.1 ms: the finer tick resolves the half millisecond.
    assert_eq!(delay_at(0.020, MS), 20);
    assert_eq!(delay_at(0.0205, MS), 21);
    assert_eq!(delay_at(0.0205, MS / 10), 205);
    assert_eq!(delay_at(0.0, MS), 0);
}

#[test]
fn a_uniform_delay_is_realised_as_its_quantised_distribution() {
    // U[10, 20] ms on 1 ms ticks: ceil(d / 1 ms) is uniform on 11..=20 (the end points have no
    // mass): mean 15.5, variance (10² − 1)/12. One frame every 20 ticks, so each frame arrives
    // before the next is sent and every delay shows.
    let mut spec = command();
    spec.unknown_delay = Some(DelaySpec::Uniform {
        min_s: 0.010,
        max_s: 0.020,
    });
    let n = 4000u64;
    let mut m = model(&spec, MS, n as f64 * 0.02 + 1.0, 20);
    let delays: Vec<f64> = (0..n * 20 + 20)
        .map(|k| m.step(k, (k % 20 == 0 && k < n * 20).then_some(k)))
        .filter(|r| r.status == LinkStatus::New)
        .map(|r| r.delay_ticks as f64)
        .collect();
    assert_eq!(delays.len() as u64, n);
    assert!(delays.iter().all(|d| (11.0..=20.0).contains(d)));
    let nf = n as f64;
    let mean = delays.iter().sum::<f64>() / nf;
    let var = delays.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / nf;
    let (mu, s2) = (15.5, 99.0 / 12.0);
    assert!((mean - mu).abs() < 5.0 * (s2 / nf).sqrt(), "{mean}");
    // The discrete uniform's kurtosis is about 1.78; bound it by 1.8.
    assert!(
        (var - s2).abs() < 5.0 * (0.8 * s2 * s2 / nf).sqrt(),
        "{var}"
    );
}

#[test]
fn bandwidth_adds_the_transmission_time() {
    // 1000 bytes at 100 kB/s take 10 ms; with 5 ms known, 15 ticks of 1 ms.
    let mut spec = command();
    spec.known_delay_s = 0.005;
    spec.bandwidth_bytes_per_s = Some(100_000.0);
    let plan = spec.plan(&ctx(MS, 1.0)).expect("valid");
    let mut m = LinkModel::builder(&plan)
        .sample_bytes(1000)
        .create()
        .expect("buildable");
    let r = run(&mut m, 30, 1);
    assert_eq!((r[15].frame, r[15].delay_ticks), (Some(0), 15));
    assert_eq!(r[14].frame, None);
    // By default the sample is the topic's own: size_of the command sample.
    assert_eq!(
        sample_bytes(Topic::ActuatorCommand),
        core::mem::size_of::<ActuatorCommand>()
    );
    assert_eq!(sample_bytes(Topic::Tick), 0);
    let bytes = core::mem::size_of::<ActuatorCommand>() as f64;
    spec.bandwidth_bytes_per_s = Some(bytes / 0.0031); // 3.1 ms per sample
    let mut m = model(&spec, MS, 1.0, 1);
    let r = run(&mut m, 30, 1);
    assert_eq!(r.iter().position(|r| r.frame.is_some()), Some(9)); // ceil(8.1 ms)
}

#[test]
fn a_bus_delivers_only_in_the_links_slots() {
    // 1 ms known delay; a 10 ms cycle with a slot [2, 4) ms: ticks 2 and 3 of each cycle.
    let mut spec = command();
    spec.known_delay_s = 0.001;
    spec.bus = Some(BusSpec {
        period_s: 0.010,
        slots: vec![SlotSpec {
            from_s: 0.002,
            until_s: 0.004,
        }],
    });
    let mut m = model(&spec, MS, 1.0, 1);
    assert_eq!(m.max_delay_ticks(), 1 + 8); // from tick 4 the next slot tick is 12
    let releases = run(&mut m, 100, 1);
    let arrival = |s: u64| (s + 1..).find(|t| matches!(t % 10, 2 | 3)).expect("a slot");
    for (k, r) in releases.iter().enumerate() {
        let k = k as u64;
        // The newest frame whose arrival is this tick, if any.
        match (0..=k).rev().find(|s| arrival(*s) == k) {
            Some(s) => {
                assert_eq!((r.frame, r.status), (Some(s), LinkStatus::New), "tick {k}");
                assert_eq!(r.delay_ticks, k - s);
            }
            None => assert_eq!(r.status, LinkStatus::Held, "tick {k}"),
        }
        if r.status == LinkStatus::New {
            assert!(matches!(k % 10, 2 | 3), "delivered outside a slot at {k}");
        }
    }
}

/// Frame 0 sent with a 10 ms delay, then (a change at 1 ms) 2 ms: frame 5 arrives at 7, before
/// frame 0 at 10; frame 10 at 12.
fn overtaking(policy: Policy) -> Vec<Release> {
    let mut spec = command();
    spec.policy = policy;
    spec.known_delay_s = 0.010;
    spec.change = vec![ChangeSpec {
        at_s: 0.001,
        known_delay_s: Some(0.002),
        ..ChangeSpec::default()
    }];
    let mut m = model(&spec, MS, 1.0, 5);
    run(&mut m, 14, 5)
}

#[test]
fn newest_delivers_a_late_frame_as_reordered() {
    let r = overtaking(Policy::Newest);
    let see = |k: usize| (r[k].frame, r[k].status, r[k].delay_ticks);
    assert_eq!(see(6), (None, LinkStatus::Held, 0));
    assert_eq!(see(7), (Some(5), LinkStatus::New, 2));
    assert_eq!(see(9), (Some(5), LinkStatus::Held, 2));
    assert_eq!(see(10), (Some(0), LinkStatus::Reordered, 10));
    assert_eq!(see(11), (Some(0), LinkStatus::Held, 10));
    assert_eq!(see(12), (Some(10), LinkStatus::New, 2));
}

#[test]
fn drop_older_drops_a_late_frame_as_lost() {
    let r = overtaking(Policy::DropOlder);
    let see = |k: usize| (r[k].frame, r[k].status, r[k].delay_ticks);
    assert_eq!(see(7), (Some(5), LinkStatus::New, 2));
    assert_eq!(see(10), (Some(5), LinkStatus::Lost, 2));
    assert_eq!(see(11), (Some(5), LinkStatus::Held, 2));
    assert_eq!(see(12), (Some(10), LinkStatus::New, 2));
}

#[test]
fn a_change_applies_from_its_scheduled_tick() {
    // The GTM stress case's analog delay: 20 ms, then 60 ms from t = 0.25 s (tick 250).
    let mut spec = command();
    spec.known_delay_s = 0.020;
    spec.change = vec![ChangeSpec {
        at_s: 0.25,
        known_delay_s: Some(0.060),
        ..ChangeSpec::default()
    }];
    let mut m = model(&spec, MS, 1.0, 1);
    let r = run(&mut m, 400, 1);
    assert_eq!(
        (r[269].frame, r[269].status, r[269].delay_ticks),
        (Some(249), LinkStatus::New, 20)
    );
    for (k, rel) in r.iter().enumerate().take(310).skip(270) {
        assert_eq!(
            (rel.frame, rel.status),
            (Some(249), LinkStatus::Held),
            "tick {k}"
        );
    }
    assert_eq!(
        (r[310].frame, r[310].status, r[310].delay_ticks),
        (Some(250), LinkStatus::New, 60)
    );
    assert_eq!(m.max_delay_ticks(), 60);
}

#[test]
fn a_cut_delivers_nothing_and_loses_what_is_sent_during_it() {
    // 5 ms delay, cut over [100, 200) ms. Frames due at 100..=104 arrive in the cut, frames sent
    // in it are lost: from tick 100 to 204 the consumer keeps frame 94, flagged lost; frame 200
    // arrives at 205.
    let mut spec = command();
    spec.known_delay_s = 0.005;
    spec.cut = vec![CutSpec {
        from_s: 0.1,
        until_s: 0.2,
    }];
    let mut m = model(&spec, MS, 1.0, 1);
    let r = run(&mut m, 300, 1);
    for (k, rel) in r.iter().enumerate() {
        let k = k as u64;
        let expected = match k {
            0..=4 => (None, LinkStatus::Held),
            5..=99 | 205.. => (Some(k - 5), LinkStatus::New),
            _ => (Some(94), LinkStatus::Lost),
        };
        assert_eq!((rel.frame, rel.status), expected, "tick {k}");
    }
}

#[test]
fn bernoulli_loss_shows_as_lost_ticks() {
    let mut spec = command();
    spec.loss = LossSpec::Bernoulli { p: 0.3 };
    let n = 20_000;
    let mut m = model(&spec, MS, 30.0, 1);
    let r = run(&mut m, n, 1);
    // No delay: each tick delivers its own frame or shows it lost.
    assert!(r
        .iter()
        .all(|r| matches!(r.status, LinkStatus::New | LinkStatus::Lost)));
    let lost = r.iter().filter(|r| r.status == LinkStatus::Lost).count() as f64 / n as f64;
    assert!(
        (lost - 0.3).abs() < 5.0 * (0.21 / n as f64).sqrt(),
        "{lost}"
    );
}

#[test]
fn a_frame_later_than_max_delay_is_lost() {
    // Exponential delays of mean 5 ms, given up after 20 ms: P(d > 20 ms) = e^(−4). One frame
    // every 25 ticks, so each frame settles alone.
    let mut spec = command();
    spec.unknown_delay = Some(DelaySpec::Exponential { mean_s: 0.005 });
    spec.max_delay_s = Some(0.020);
    let n = 8000u64;
    let mut m = model(&spec, MS, n as f64 * 0.025 + 1.0, 25);
    assert_eq!(m.max_delay_ticks(), 20);
    let r = run(&mut m, n * 25, 25);
    assert!(r.iter().all(|r| r.delay_ticks <= 20));
    let lost = r.iter().filter(|r| r.status == LinkStatus::Lost).count() as f64 / n as f64;
    let p = (-4f64).exp();
    assert!(
        (lost - p).abs() < 5.0 * (p * (1.0 - p) / n as f64).sqrt(),
        "{lost}"
    );
    assert_eq!(
        r.iter().filter(|r| r.status == LinkStatus::New).count() as u64
            + r.iter().filter(|r| r.status == LinkStatus::Lost).count() as u64,
        n
    );
}

#[test]
fn a_duplicate_arrives_again_with_its_own_delay() {
    // Every frame duplicated; delays U[0, 5] ms, one frame every 10 ticks: each frame is
    // delivered once as new, and again as a duplicate whenever its two copies arrive at
    // different ticks. Dropping older frames, the copy is never delivered.
    let mut spec = command();
    spec.unknown_delay = Some(DelaySpec::Uniform {
        min_s: 0.0,
        max_s: 0.005,
    });
    spec.duplicate = 1.0;
    let n = 500u64;
    let mut m = model(&spec, MS, 10.0, 10);
    let r = run(&mut m, n * 10, 10);
    for f in 0..n {
        let frame = f * 10;
        let window = &r[frame as usize..(frame + 10) as usize];
        let new = window
            .iter()
            .filter(|r| r.status == LinkStatus::New)
            .count();
        assert_eq!(new, 1, "frame {frame}");
        assert!(window.iter().all(|r| r.frame.is_none_or(|s| s <= frame)));
        let dups: Vec<_> = window
            .iter()
            .filter(|r| r.status == LinkStatus::Duplicate)
            .collect();
        assert!(dups.len() <= 1);
        assert!(dups
            .iter()
            .all(|d| d.frame == Some(frame) && d.delay_ticks <= 5));
    }
    let dups = r
        .iter()
        .filter(|r| r.status == LinkStatus::Duplicate)
        .count();
    // Two independent draws of ceil(U·5) on 0..=5 (0 with no mass) agree with probability 1/5.
    let expected = 0.8 * n as f64;
    assert!(
        (dups as f64 - expected).abs() < 5.0 * (n as f64 * 0.16).sqrt(),
        "{dups}"
    );
    spec.policy = Policy::DropOlder;
    let mut m = model(&spec, MS, 10.0, 10);
    let dropped = run(&mut m, n * 10, 10);
    // The late copy of a frame the consumer had is nothing: neither a duplicate nor a loss.
    assert!(dropped
        .iter()
        .all(|r| !matches!(r.status, LinkStatus::Duplicate | LinkStatus::Lost)));
    assert_eq!(
        dropped
            .iter()
            .filter(|r| r.status == LinkStatus::New)
            .count() as u64,
        n
    );
}

/// A link with every random feature on.
fn noisy() -> LinkSpec {
    let mut spec = command();
    spec.known_delay_s = 0.002;
    spec.unknown_delay = Some(DelaySpec::Uniform {
        min_s: 0.0,
        max_s: 0.030,
    });
    spec.correlation = 0.3;
    spec.loss = LossSpec::GilbertElliott {
        p_good_to_bad: 0.05,
        p_bad_to_good: 0.3,
        loss_good: 0.01,
        loss_bad: 0.8,
    };
    spec.duplicate = 0.1;
    spec
}

#[test]
fn the_same_seed_gives_the_same_releases_and_another_seed_others() {
    let plan = noisy().plan(&ctx(MS, 10.0)).expect("valid");
    let releases = |seed: u64, index: u64| {
        let mut m = LinkModel::builder(&plan)
            .seed(seed)
            .link_index(index)
            .create()
            .expect("buildable");
        run(&mut m, 5000, 1)
    };
    let a = releases(1, 0);
    assert_eq!(a, releases(1, 0));
    assert_ne!(a, releases(2, 0));
    assert_ne!(a, releases(1, 1));
    // Every status shows up on such a link.
    for s in [
        LinkStatus::New,
        LinkStatus::Held,
        LinkStatus::Lost,
        LinkStatus::Reordered,
        LinkStatus::Duplicate,
    ] {
        assert!(a.iter().any(|r| r.status == s), "{}", s.name());
    }
}

#[test]
fn the_buffers_hold_what_the_link_can_have_in_flight() {
    // Constant 20 ms, producer every 10 ticks: 2·(20/10 + 2) entries; a consumer every 5 ticks
    // on a lag-1 link needs (20 + 1 + 5 − 1)/10 + 2 frames.
    let mut spec = command();
    spec.known_delay_s = 0.020;
    let m = model(&spec, MS, 1.0, 10);
    assert_eq!(m.max_in_flight(), 8);
    assert_eq!(m.history_needed(1, 5), 4);
    // On a noisy link, stepped as a producer every `dp` ticks and a consumer every `dc` ticks
    // would see it: nothing overflows, and every frame delivered since the consumer's last step
    // lies within history_needed of the producer's newest frame.
    for (dp, dc) in [(1u64, 1u64), (3, 7), (10, 1)] {
        let plan = noisy().plan(&ctx(MS, 10.0)).expect("valid");
        let mut m = LinkModel::builder(&plan)
            .producer_divider(dp as u32)
            .create()
            .expect("buildable");
        let need = m.history_needed(0, dc as u32) as u64;
        let mut delivered_since = Vec::new();
        for k in 0..5000u64 {
            let produced = k.is_multiple_of(dp).then_some(k);
            let r = m.step(k, produced);
            if r.status.delivered() {
                delivered_since.push(r.frame.expect("delivered"));
            }
            if k.is_multiple_of(dc) {
                let newest = k / dp * dp;
                if let Some(f) = r.frame.filter(|f| delivered_since.contains(f)) {
                    assert!((newest - f) / dp < need, "frame {f} at {k}: {need} kept");
                }
                delivered_since.clear();
            }
        }
        assert_eq!(m.overflows(), 0);
    }
}

#[test]
fn building_refuses_a_zero_divider_and_an_oversized_buffer() {
    let plan = command().plan(&ctx(MS, 1.0)).expect("valid");
    assert_eq!(
        LinkModel::builder(&plan)
            .producer_divider(0)
            .create()
            .unwrap_err(),
        LinkBuildError::Divider
    );
    let mut spec = command();
    spec.known_delay_s = 50.0;
    let plan = spec.plan(&ctx(MS, 100.0)).expect("valid");
    assert!(matches!(
        LinkModel::builder(&plan).create().unwrap_err(),
        LinkBuildError::TooManyInFlight { ticks: 50_000, .. }
    ));
}

/// The keys of every problem `spec` has against a 1 kHz, 10 s run.
fn problems(spec: &LinkSpec) -> Vec<String> {
    match spec.plan(&ctx(MS, 10.0)) {
        Ok(_) => Vec::new(),
        Err(errors) => errors.into_iter().map(|e| e.key).collect(),
    }
}

#[test]
fn every_bad_value_is_named_by_its_key() {
    let bad = |f: &dyn Fn(&mut LinkSpec)| {
        let mut spec = command();
        f(&mut spec);
        problems(&spec)
    };
    assert!(bad(&|_| {}).is_empty());
    assert_eq!(bad(&|s| s.known_delay_s = -0.001), ["known_delay_s"]);
    assert_eq!(
        bad(&|s| s.unknown_delay = Some(DelaySpec::Uniform {
            min_s: -1.0,
            max_s: 0.01
        })),
        ["unknown_delay.min_s"]
    );
    assert_eq!(
        bad(&|s| s.unknown_delay = Some(DelaySpec::Uniform {
            min_s: 0.02,
            max_s: 0.01
        })),
        ["unknown_delay.max_s"]
    );
    assert_eq!(
        bad(&|s| {
            s.unknown_delay = Some(DelaySpec::Normal {
                mean_s: -0.01,
                std_s: -1.0,
            });
            s.max_delay_s = Some(0.1);
        }),
        ["unknown_delay.mean_s", "unknown_delay.std_s"]
    );
    assert_eq!(
        bad(&|s| {
            s.unknown_delay = Some(DelaySpec::Pareto {
                scale_s: 0.0,
                shape: f64::NAN,
            });
            s.max_delay_s = Some(0.1);
        }),
        ["unknown_delay.scale_s", "unknown_delay.shape"]
    );
    assert_eq!(
        bad(&|s| s.unknown_delay = Some(DelaySpec::Exponential { mean_s: 0.01 })),
        ["max_delay_s"]
    );
    assert_eq!(bad(&|s| s.correlation = 1.0), ["correlation"]);
    assert_eq!(bad(&|s| s.correlation = -0.1), ["correlation"]);
    assert_eq!(bad(&|s| s.duplicate = 1.5), ["duplicate"]);
    assert_eq!(
        bad(&|s| s.loss = LossSpec::Bernoulli { p: -0.1 }),
        ["loss.p"]
    );
    assert_eq!(
        bad(&|s| {
            s.loss = LossSpec::GilbertElliott {
                p_good_to_bad: 2.0,
                p_bad_to_good: 0.5,
                loss_good: 0.0,
                loss_bad: f64::NAN,
            }
        }),
        ["loss.p_good_to_bad", "loss.loss_bad"]
    );
    assert_eq!(
        bad(&|s| s.bandwidth_bytes_per_s = Some(0.0)),
        ["bandwidth_bytes_per_s"]
    );
    assert_eq!(
        bad(&|s| s.bandwidth_bytes_per_s = Some(-5.0)),
        ["bandwidth_bytes_per_s"]
    );
    assert!(bad(&|s| s.bandwidth_bytes_per_s = Some(f64::INFINITY)).is_empty());
    assert_eq!(
        bad(&|s| s.bus = Some(BusSpec {
            period_s: 0.0105,
            slots: vec![SlotSpec {
                from_s: 0.0,
                until_s: 0.001
            }]
        })),
        ["bus.period_s"]
    );
    assert_eq!(
        bad(&|s| s.cut = vec![
            CutSpec {
                from_s: 0.5,
                until_s: 0.5
            },
            CutSpec {
                from_s: -1.0,
                until_s: 1.0
            }
        ]),
        ["cut[0].until_s", "cut[1].from_s"]
    );
    assert_eq!(
        bad(&|s| s.cut = vec![CutSpec {
            from_s: 11.0,
            until_s: 12.0
        }]),
        ["cut[0].from_s"]
    );
    // Delays longer than the run (10 s).
    assert_eq!(bad(&|s| s.known_delay_s = 11.0), ["known_delay_s"]);
    assert_eq!(
        bad(&|s| s.unknown_delay = Some(DelaySpec::Uniform {
            min_s: 0.0,
            max_s: 12.0
        })),
        ["unknown_delay"]
    );
    assert_eq!(
        bad(&|s| {
            s.unknown_delay = Some(DelaySpec::Exponential { mean_s: 0.01 });
            s.max_delay_s = Some(20.0);
        }),
        ["max_delay_s"]
    );
    assert_eq!(
        bad(&|s| {
            s.known_delay_s = 0.05;
            s.max_delay_s = Some(0.01);
        }),
        ["max_delay_s"]
    );
}

#[test]
fn changes_are_checked_in_time_order_and_by_key() {
    let change = |at_s: f64| ChangeSpec {
        at_s,
        known_delay_s: Some(0.01),
        ..ChangeSpec::default()
    };
    let mut spec = command();
    spec.change = vec![change(2.0), change(1.0), change(3.0), change(3.0)];
    assert_eq!(problems(&spec), ["change[1].at_s", "change[3].at_s"]);
    spec.change = vec![
        change(1.0),
        ChangeSpec {
            at_s: 2.0,
            correlation: Some(1.2),
            loss: Some(LossSpec::Bernoulli { p: 2.0 }),
            duplicate: Some(-1.0),
            bandwidth_bytes_per_s: Some(0.0),
            known_delay_s: Some(-1.0),
            ..ChangeSpec::default()
        },
        ChangeSpec {
            at_s: 3.0,
            ..ChangeSpec::default()
        },
        ChangeSpec {
            at_s: 4.0,
            known_delay_s: Some(30.0),
            ..ChangeSpec::default()
        },
        change(11.0),
    ];
    let errors = problems(&spec);
    assert_eq!(
        errors,
        [
            "change[1].known_delay_s",
            "change[1].correlation",
            "change[1].loss.p",
            "change[1].duplicate",
            "change[1].bandwidth_bytes_per_s",
            "change[2].at_s",
        ]
    );
    // Against the run once the values are sound: after the end, longer than the run.
    spec.change.remove(2);
    spec.change.remove(1);
    assert_eq!(
        problems(&spec),
        ["change[2].at_s", "change[1].known_delay_s"]
    );
}

#[test]
fn an_empirical_file_is_read_when_planned_and_its_errors_name_file_and_line() {
    let dir = tempfile::tempdir().expect("temp dir");
    std::fs::write(dir.path().join("good.txt"), "0.010\n0.012\n0.030\n").expect("write");
    std::fs::write(dir.path().join("bad.csv"), "t,d\n0,0.01\n1,soon\n").expect("write");
    let ctx = LinkContext {
        base_dir: dir.path(),
        ..ctx(MS, 10.0)
    };
    let with = |file: &str, column| {
        let mut spec = command();
        spec.unknown_delay = Some(DelaySpec::Empirical {
            file: file.into(),
            column,
        });
        spec.plan(&ctx)
    };
    let plan = with("good.txt", None).expect("readable");
    let m = LinkModel::builder(&plan).create().expect("buildable");
    assert_eq!(m.max_delay_ticks(), 30);
    let e = with("bad.csv", Some(2)).unwrap_err();
    assert_eq!(e.len(), 1);
    assert_eq!(e[0].key, "unknown_delay.file");
    let bad = dir.path().join("bad.csv");
    assert_eq!(
        e[0].reason,
        format!("{}:3: not a delay in seconds: `soon`", bad.display())
    );
    let e = with("missing.txt", None).unwrap_err();
    assert_eq!(e[0].key, "unknown_delay.file");
    assert!(
        e[0].reason.contains("missing.txt: cannot read"),
        "{}",
        e[0].reason
    );
    let e = with("good.txt", Some(0)).unwrap_err();
    assert_eq!(e[0].key, "unknown_delay.column");
}

#[test]
fn links_must_name_a_topic_and_consumer_the_topology_has() {
    let existing = [
        (Topic::Sensors, NodeRole::Estimator),
        (Topic::ActuatorCommand, NodeRole::Estimator),
        (Topic::ActuatorCommand, NodeRole::Actuator),
    ];
    let specs = [
        command(),
        LinkSpec::ideal(Topic::ActuatorCommand, NodeRole::Plant),
        LinkSpec::ideal(Topic::ControllerTelemetry, NodeRole::Logger),
        command(),
    ];
    let errors = check_links(&specs, &existing, "link");
    let found: Vec<(&str, &str)> = errors
        .iter()
        .map(|e| (e.key.as_str(), e.reason.as_str()))
        .collect();
    assert_eq!(
        found,
        [
            (
                "link[1].consumer",
                "plant does not consume actuator_command (its consumers: estimator, actuator)"
            ),
            (
                "link[2].topic",
                "no node consumes controller_telemetry through a link"
            ),
            (
                "link[3].topic",
                "the link actuator_command → actuator is already described by link[0]"
            ),
        ]
    );
}

#[test]
fn channels_are_checked_against_the_sample_and_become_a_mask() {
    let mut spec = command();
    spec.known_delay_s = 0.01;
    spec.channels = vec![0, 2];
    let plan = spec.plan(&ctx(1_000_000, 1.0)).expect("valid");
    assert_eq!(plan.channels(), 0b101);
    assert_eq!(
        command()
            .plan(&ctx(1_000_000, 1.0))
            .expect("valid")
            .channels(),
        0
    );

    spec.channels = vec![1, 1, 8];
    let keys: Vec<String> = spec
        .plan(&ctx(1_000_000, 1.0))
        .expect_err("refused")
        .into_iter()
        .map(|e| e.key)
        .collect();
    assert_eq!(keys, ["channels[1]"], "values first: the duplicate");
    spec.channels = vec![1, 8];
    let errors = spec.plan(&ctx(1_000_000, 1.0)).expect_err("refused");
    assert_eq!(errors.len(), 1);
    assert_eq!(errors[0].key, "channels[1]");
    assert!(errors[0].reason.contains("beyond the 8"), "{}", errors[0]);

    let mut telemetry = LinkSpec::ideal(Topic::ControllerTelemetry, NodeRole::Logger);
    telemetry.channels = vec![0];
    let errors = telemetry.plan(&ctx(1_000_000, 1.0)).expect_err("refused");
    assert_eq!(errors[0].key, "channels");
    assert_eq!(
        channel_capacity(Topic::Sensors),
        aeroloop_schemas::MAX_STATES
    );
    assert_eq!(channel_capacity(Topic::Tick), 0);
}
