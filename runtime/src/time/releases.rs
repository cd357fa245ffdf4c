//! Releases: the link table of each tick, from the topology and its links' network models.
//!
//! The topology is a value every process holds alike; the link models have state (the frames in
//! flight, the correlated delay, the Gilbert–Elliott state), so they live here, in the one
//! stateful companion whoever issues ticks owns: the scheduler process (lockstep and real time)
//! and the in-process runner. Each model is stepped once per base tick, in order from tick 0,
//! with the frame its producer makes available at that tick; a link without a model keeps the
//! topology's release (the newest frame by `k − lag`). So every mode releases the same frames
//! from (seed, link, frame), and no process that carries samples computes any.
//!
//! A tick nobody needs is not issued ([`Releases::issue`]): one where no step-core node runs, that
//! is not the end, and at which no modelled link delivered or lost a frame. With a base rate finer
//! than every node's (finer delays for `aeroloop margin` and the link models), most ticks are
//! such, and they then cost a model step, not a publish, a wake-up and a log record. Nothing is
//! lost by it: no node would have stepped, every modelled link would have said "held" — which the
//! log's network section adds back from the gap ([`Tick::header`]'s `seq` counts issued ticks and
//! real-time skips, not idle ones, so `frame − seq` is the idle count) — and every mode leaves out
//! the same ticks.
//!
//! A link may also be cut while the run goes on ([`Releases::cut`], `aeroloop inject RUN
//! TOPIC:CONSUMER cut:DURATION`): for the cut's frames the tick says the link lost its frame,
//! modelled or not, and its consumer holds the last one it had — the model, if any, is stepped on
//! underneath, so the network's course after the cut is as it would have been.
//!
//! Design decision: the releases are computed where the ticks are made and sent in the tick,
//! rather than by each consumer from the same models. Consumers could compute them too — the
//! models are pure — but then every process would have to step every model on every tick, even
//! ticks it does not run in; sending them costs a few bytes per link and keeps one place that
//! says what the network did, which is also what the log records.
use super::network::{LinkBuildError, LinkModel};
use super::Topology;
use aeroloop_schemas::{link_status, LinkRelease, Tick, LINK_MODELLED, NO_RELEASE};

/// The most cuts injected while running that are kept at once (the oldest gives way).
pub const MAX_INJECTED_CUTS: usize = 8;

/// The link models of a run, stepped tick by tick: see the module doc.
///
/// Call contract: made from the run's topology ([`Releases::new`]); then [`Releases::tick`] for
/// ticks in increasing order (a tick skipped in real time is stepped through, so the models stay
/// on the same course). Never allocates after `new`.
#[derive(Debug, Clone)]
pub struct Releases {
    /// Per link of the topology (same index), its model, if it has one.
    models: Vec<Option<LinkModel>>,
    /// The next tick the models have not been stepped through.
    next: u64,
    /// Ticks [`Releases::issue`] found idle so far.
    idle: u64,
    /// Cuts injected while running: (link index, first frame, first frame after).
    cuts: Vec<(usize, u64, u64)>,
}

impl Releases {
    /// The models of `topology`'s links, fresh.
    pub fn new(topology: &Topology) -> Result<Self, LinkBuildError> {
        let models = topology
            .network()
            .iter()
            .enumerate()
            .map(|(i, n)| {
                n.as_ref()
                    .map(|n| topology.model_of(i, &n.plan))
                    .transpose()
            })
            .collect::<Result<_, _>>()?;
        Ok(Releases {
            models,
            next: 0,
            idle: 0,
            cuts: Vec::with_capacity(MAX_INJECTED_CUTS),
        })
    }

    /// Cuts link `link` (its index in the topology's link table) for the frames `from..until`:
    /// each of their ticks says it lost its frame ([`Releases::apply_cuts`]). Cuts that have
    /// ended are forgotten; past [`MAX_INJECTED_CUTS`] at once the oldest gives way. Never
    /// allocates.
    pub fn cut(&mut self, link: usize, from: u64, until: u64) {
        let now = self.next;
        self.cuts.retain(|&(_, _, u)| u > now);
        if self.cuts.len() == MAX_INJECTED_CUTS {
            self.cuts.remove(0);
        }
        self.cuts.push((link, from, until));
    }

    /// Marks in `t` every link cut at its frame as releasing nothing ([`Releases::cut`]): lost
    /// where a new frame was due, held otherwise; ticks
    /// from [`Releases::tick`] have it done already.
    pub fn apply_cuts(&self, t: &mut Tick) {
        let k = t.header.frame;
        for &(i, from, until) in &self.cuts {
            if from <= k && k < until {
                if let Some(l) = t.links.get_mut(i) {
                    // Lost where a new frame was due, held between (as a modelled cut says).
                    let status = if l.status == link_status::NEW {
                        link_status::LOST
                    } else {
                        link_status::HELD
                    };
                    *l = LinkRelease {
                        status,
                        link_flags: LINK_MODELLED,
                        frame: NO_RELEASE,
                        delay_ticks: 0,
                        ..*l
                    };
                }
            }
        }
    }

    /// The tick of frame `k` if it is needed, `None` for an idle one (see the module doc): its
    /// `seq` is `k` less the idle ticks before it. Same call contract as [`Releases::tick`].
    pub fn issue(&mut self, topology: &Topology, k: u64) -> Option<Tick> {
        let nobody = topology.chain(k).next().is_none() && k != topology.last_frame();
        if nobody && !self.any() {
            // Without models only the nodes make a tick needed: an idle one is not even built.
            self.next = k + 1;
            self.idle += 1;
            return None;
        }
        let mut t = self.tick(topology, k);
        let quiet = t
            .links()
            .iter()
            .all(|l| !l.modelled() || l.status == link_status::HELD);
        if nobody && quiet {
            self.idle += 1;
            return None;
        }
        t.header.seq = k - self.idle;
        Some(t)
    }

    /// Whether any link has a model.
    #[must_use]
    pub fn any(&self) -> bool {
        self.models.iter().any(Option::is_some)
    }

    /// The tick of frame `k` ([`Topology::tick`]) with each modelled link's release, status and
    /// delay from its model; the models are stepped through every tick up to `k` not stepped
    /// yet. `k` must not be before a tick already issued.
    pub fn tick(&mut self, topology: &Topology, k: u64) -> Tick {
        let mut t = topology.tick(k);
        if !self.any() {
            self.next = k + 1;
            self.apply_cuts(&mut t);
            return t;
        }
        debug_assert!(k >= self.next, "ticks are issued in order");
        let links = topology.links();
        while self.next <= k {
            let at = self.next;
            for (i, model) in self.models.iter_mut().enumerate() {
                let Some(model) = model else { continue };
                let link = &links[i];
                // The producer's frame made available at `at`: the one it made at `at − lag`, if
                // it ran then.
                let produced = at
                    .checked_sub(u64::from(link.lag))
                    .filter(|&f| link.topic.producer().is_some_and(|p| topology.runs(p, f)));
                let r = model.step(at, produced);
                if at == k {
                    t.links[i] = LinkRelease {
                        topic: link.topic as u16,
                        consumer: link.consumer as u16,
                        status: r.status.code(),
                        link_flags: LINK_MODELLED,
                        frame: r.tick_frame(),
                        delay_ticks: r.delay_ticks,
                    };
                }
            }
            self.next = at + 1;
        }
        self.apply_cuts(&mut t);
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::time::network::{LinkContext, LinkSpec, LossSpec};
    use crate::time::standard_links;
    use aeroloop_schemas::{link_status, NodeRole, Topic};
    use std::path::Path;

    fn topology(dividers: [u32; 6]) -> Topology {
        Topology::new(1000.0, dividers, standard_links(), 1.0).unwrap()
    }

    fn plan(spec: &LinkSpec) -> crate::time::network::LinkPlan {
        let ctx = LinkContext {
            base_dt_ns: 1_000_000,
            duration_s: 1.0,
            base_dir: Path::new("."),
        };
        spec.plan(&ctx).unwrap()
    }

    #[test]
    fn an_ideal_model_on_every_link_releases_what_the_topology_does() {
        // Controller and estimator at 100 Hz: a slower producer's frame is held between its frames.
        let plain = topology([1, 1, 10, 10, 1, 1]);
        let plans = plain
            .links()
            .iter()
            .map(|l| plan(&LinkSpec::ideal(l.topic, l.consumer)))
            .collect();
        let modelled = plain.clone().with_network(plans, 7).unwrap();
        let mut releases = Releases::new(&modelled).unwrap();
        for k in 0..=plain.last_frame() {
            let (a, b) = (plain.tick(k), releases.tick(&modelled, k));
            for (x, y) in a.links().iter().zip(b.links()) {
                assert!(y.modelled() && !x.modelled());
                assert_eq!(
                    (x.frame, x.status, x.delay_ticks),
                    (y.frame, y.status, y.delay_ticks),
                    "tick {k}, link {}>{}",
                    x.topic,
                    x.consumer
                );
            }
        }
    }

    #[test]
    fn a_cut_link_releases_nothing_for_its_frames_lost_where_a_frame_was_due() {
        // The controller at 100 Hz: its command is new every 10th tick, held between.
        let topo = topology([1, 1, 1, 10, 1, 1]);
        let i = topo
            .links()
            .iter()
            .position(|l| l.topic == Topic::ActuatorCommand && l.consumer == NodeRole::Actuator)
            .unwrap();
        for with_model in [false, true] {
            let topo = if with_model {
                let spec = LinkSpec::ideal(Topic::Sensors, NodeRole::Estimator);
                topo.clone().with_network(vec![plan(&spec)], 1).unwrap()
            } else {
                topo.clone()
            };
            let (mut cut, mut plain) =
                (Releases::new(&topo).unwrap(), Releases::new(&topo).unwrap());
            for k in 0..40u64 {
                if k == 12 {
                    cut.cut(i, 12, 32);
                }
                let (a, b) = (cut.tick(&topo, k), plain.tick(&topo, k));
                if (12..32).contains(&k) {
                    let l = a.links[i];
                    assert_eq!(l.released(), None, "tick {k}");
                    let due = b.links[i].status == link_status::NEW;
                    assert_eq!(
                        l.status,
                        if due {
                            link_status::LOST
                        } else {
                            link_status::HELD
                        },
                        "tick {k}"
                    );
                    assert!(l.modelled());
                    // Every other link is as it was.
                    for j in (0..topo.links().len()).filter(|j| *j != i) {
                        assert_eq!(a.links[j], b.links[j]);
                    }
                } else {
                    assert_eq!(a, b, "tick {k}: outside the cut nothing changes");
                }
            }
        }
    }

    #[test]
    fn a_delayed_link_releases_late_and_the_others_do_not_change() {
        let plain = topology([1; 6]);
        let mut spec = LinkSpec::ideal(Topic::Estimate, NodeRole::Controller);
        spec.known_delay_s = 0.020;
        let topo = plain.clone().with_network(vec![plan(&spec)], 1).unwrap();
        assert_eq!(
            topo.history_needed(Topic::Estimate, NodeRole::Controller),
            Some(22)
        );
        assert_eq!(
            topo.history_needed(Topic::Sensors, NodeRole::Estimator),
            None
        );
        let mut r = Releases::new(&topo).unwrap();
        for k in 0..100 {
            let t = r.tick(&topo, k);
            let l = t.link(Topic::Estimate, NodeRole::Controller).unwrap();
            if k < 20 {
                assert_eq!((l.released(), l.status), (None, link_status::HELD));
            } else {
                assert_eq!(
                    (l.frame, l.status, l.delay_ticks),
                    (k - 20, link_status::NEW, 20)
                );
            }
            let s = plain.tick(k);
            assert_eq!(
                t.link(Topic::Sensors, NodeRole::Estimator),
                s.link(Topic::Sensors, NodeRole::Estimator)
            );
        }
    }

    #[test]
    fn an_idle_tick_is_not_issued_and_the_seq_counts_only_the_issued_and_skipped() {
        // Every node every 10th tick: without models, ticks 1..9 of each 10 are idle.
        let plain = topology([10; 6]);
        let mut r = Releases::new(&plain).unwrap();
        let issued: Vec<(u64, u64)> = (0..=plain.last_frame())
            .filter_map(|k| r.issue(&plain, k))
            .map(|t| (t.header.frame, t.header.seq))
            .collect();
        assert_eq!(issued.len(), 101);
        assert!(issued
            .iter()
            .enumerate()
            .all(|(i, &(f, seq))| f == 10 * i as u64 && seq == i as u64));
        // A delay that delivers between the nodes' ticks makes those ticks needed, with the
        // same tables as stepping every tick; a lost frame too.
        let mut spec = LinkSpec::ideal(Topic::Estimate, NodeRole::Controller);
        spec.known_delay_s = 0.003;
        let mut lossy = LinkSpec::ideal(Topic::ActuatorCommand, NodeRole::Actuator);
        lossy.loss = LossSpec::Bernoulli { p: 0.5 };
        let topo = plain
            .clone()
            .with_network(vec![plan(&spec), plan(&lossy)], 9)
            .unwrap();
        let (mut every, mut needed) =
            (Releases::new(&topo).unwrap(), Releases::new(&topo).unwrap());
        let mut idle = 0;
        for k in 0..=topo.last_frame() {
            let all = every.tick(&topo, k);
            let wanted = k % 10 == 0
                || all
                    .links()
                    .iter()
                    .any(|l| l.modelled() && l.status != link_status::HELD);
            match needed.issue(&topo, k) {
                Some(t) => {
                    assert!(wanted, "tick {k} issued");
                    assert_eq!((t.links, t.header.seq), (all.links, k - idle));
                }
                None => {
                    assert!(!wanted, "tick {k} not issued");
                    idle += 1;
                }
            }
        }
        // The estimate of frame 10j arrives at 10j + 3, issued; the commands, lost or not, are
        // released at 10j itself (lag 0): 8 of every 10 ticks idle.
        assert_eq!(idle, 800);
    }

    #[test]
    fn skipped_ticks_are_stepped_through_so_the_course_is_the_same() {
        let mut spec = LinkSpec::ideal(Topic::ActuatorCommand, NodeRole::Actuator);
        spec.loss = LossSpec::Bernoulli { p: 0.3 };
        let topo = topology([1; 6]).with_network(vec![plan(&spec)], 3).unwrap();
        let (mut every, mut some) = (Releases::new(&topo).unwrap(), Releases::new(&topo).unwrap());
        let all: Vec<Tick> = (0..200).map(|k| every.tick(&topo, k)).collect();
        for k in (0..200).step_by(7) {
            assert_eq!(some.tick(&topo, k).links, all[k as usize].links);
        }
    }

    #[test]
    fn a_link_the_topology_lacks_or_a_history_too_long_is_refused_by_name() {
        let sparse = Topology::new(1000.0, [1; 6], standard_links()[..1].to_vec(), 10.0).unwrap();
        let spec = LinkSpec::ideal(Topic::Estimate, NodeRole::Controller);
        assert!(matches!(
            sparse.with_network(vec![plan(&spec)], 0),
            Err(crate::time::TopologyError::UnknownLink { .. })
        ));
        let long = Topology::new(1000.0, [1; 6], standard_links(), 10.0).unwrap();
        let mut spec = LinkSpec::ideal(Topic::Estimate, NodeRole::Controller);
        spec.known_delay_s = 5.0;
        let ctx = LinkContext {
            base_dt_ns: 1_000_000,
            duration_s: 10.0,
            base_dir: Path::new("."),
        };
        let err = long
            .with_network(vec![spec.plan(&ctx).unwrap()], 0)
            .unwrap_err();
        assert!(
            err.to_string().starts_with("link estimate → controller:"),
            "{err}"
        );
        assert!(matches!(
            err,
            crate::time::TopologyError::HistoryTooLong { .. }
        ));
    }
}
