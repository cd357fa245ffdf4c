//! What the network did, per link with a model (`[[link]]`), read from the ticks' link tables:
//! the delays frames were delivered with, how many were lost, reordered or duplicated, and the
//! longest the consumer went without a delivery. [`Summary`](super::Summary) carries it as its
//! `network` section.
//!
//! Design decision: the delays are counted exactly, by tick (a map from delay to count), not in a
//! histogram of a few significant digits: a delay is a whole number of base ticks with few
//! distinct values, so the percentiles are exact and a test can check them against the model.
use aeroloop_schemas::{link_status, NodeRole, Tick, Topic};
use serde::Serialize;
use std::collections::BTreeMap;

/// The network of one modelled link over the run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkNetwork {
    /// The link's topic.
    pub topic: String,
    /// The link's consumer.
    pub consumer: String,
    /// Ticks of the run that carried the link: those in the log and the idle ticks between them
    /// (never issued; the link held at each).
    pub ticks: u64,
    /// Ticks at which a frame was delivered (new, reordered or duplicate).
    pub delivered: u64,
    /// Of those, frames delivered new.
    pub new: u64,
    /// Frames delivered after a newer one (policy `newest`).
    pub reordered: u64,
    /// Frames delivered again (a duplicate).
    pub duplicates: u64,
    /// Ticks at which nothing arrived and the frame before stayed.
    pub held: u64,
    /// Ticks at which a frame due was lost (the loss model, a cut, `max_delay_s`, or too late for
    /// `drop_older`).
    pub lost: u64,
    /// Lost over lost plus delivered new or reordered: the share of due frames the consumer never
    /// had (a tick counts once, however many frames it lost).
    pub loss_rate: f64,
    /// The delays frames were delivered with, ms (`None`: nothing delivered).
    pub delay_ms: Option<DelayPercentiles>,
    /// The most consecutive ticks without a delivery (held or lost), the start before the first
    /// delivery included; a slower producer's frames are held between them too.
    pub longest_hold_ticks: u64,
}

/// Percentiles of the delivered frames' delays, ms, exact (nearest rank over every delivery).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DelayPercentiles {
    /// Deliveries.
    pub count: u64,
    /// Mean.
    pub mean_ms: f64,
    /// Smallest.
    pub min_ms: f64,
    /// Median.
    pub p50_ms: f64,
    /// 90th percentile.
    pub p90_ms: f64,
    /// 99th percentile.
    pub p99_ms: f64,
    /// Largest.
    pub max_ms: f64,
}

#[derive(Debug, Default)]
struct Acc {
    ticks: u64,
    new: u64,
    reordered: u64,
    duplicates: u64,
    held: u64,
    lost: u64,
    /// Delivery delays, ticks → count.
    delays: BTreeMap<u64, u64>,
    /// Ticks without a delivery since the last one.
    hold: u64,
    longest_hold: u64,
}

/// Builds the per-link network section one tick at a time.
#[derive(Debug, Default)]
pub(super) struct NetworkBuilder {
    links: BTreeMap<(u16, u16), Acc>,
    dt_ns: u64,
    /// Idle ticks before the last tick pushed.
    idle_so_far: u64,
}

impl NetworkBuilder {
    /// Accounts for one tick's link table.
    pub(super) fn push(&mut self, tick: &Tick) {
        self.dt_ns = tick.dt_ns;
        // The idle ticks since the tick before, never issued: at each, every modelled link held
        // (that is what made them idle), so they are counted as such. `frame − seq` is the
        // count of idle ticks so far (real-time skips and ticks not logged leave it alone).
        let idle_so_far = tick.header.frame.saturating_sub(tick.header.seq);
        let idle = idle_so_far.saturating_sub(self.idle_so_far);
        self.idle_so_far = idle_so_far;
        for l in tick.links().iter().filter(|l| l.modelled()) {
            let a = self.links.entry((l.topic, l.consumer)).or_default();
            a.ticks += 1 + idle;
            a.held += idle;
            a.hold += idle;
            a.longest_hold = a.longest_hold.max(a.hold);
            match l.status {
                link_status::NEW => a.new += 1,
                link_status::REORDERED => a.reordered += 1,
                link_status::DUPLICATE => a.duplicates += 1,
                link_status::LOST => a.lost += 1,
                _ => a.held += 1,
            }
            if matches!(
                l.status,
                link_status::NEW | link_status::REORDERED | link_status::DUPLICATE
            ) {
                *a.delays.entry(l.delay_ticks).or_default() += 1;
                a.hold = 0;
            } else {
                a.hold += 1;
                a.longest_hold = a.longest_hold.max(a.hold);
            }
        }
    }

    /// The section, links in topic then consumer order.
    pub(super) fn finish(&self) -> Vec<LinkNetwork> {
        let ms = |ticks: u64| ticks as f64 * self.dt_ns as f64 * 1e-6;
        self.links
            .iter()
            .map(|((t, c), a)| {
                let delivered = a.new + a.reordered + a.duplicates;
                let due = a.lost + a.new + a.reordered;
                LinkNetwork {
                    topic: Topic::from_id(*t)
                        .map_or_else(|| format!("#{t}"), |t| t.name().to_string()),
                    consumer: NodeRole::from_id(*c)
                        .map_or_else(|| format!("#{c}"), |r| r.name().to_string()),
                    ticks: a.ticks,
                    delivered,
                    new: a.new,
                    reordered: a.reordered,
                    duplicates: a.duplicates,
                    held: a.held,
                    lost: a.lost,
                    loss_rate: if due > 0 {
                        a.lost as f64 / due as f64
                    } else {
                        0.0
                    },
                    delay_ms: percentiles(&a.delays, delivered).map(|p| DelayPercentiles {
                        count: delivered,
                        mean_ms: p.mean * ms(1),
                        min_ms: ms(p.min),
                        p50_ms: ms(p.p50),
                        p90_ms: ms(p.p90),
                        p99_ms: ms(p.p99),
                        max_ms: ms(p.max),
                    }),
                    longest_hold_ticks: a.longest_hold,
                }
            })
            .collect()
    }
}

struct Ranks {
    mean: f64,
    min: u64,
    p50: u64,
    p90: u64,
    p99: u64,
    max: u64,
}

/// Nearest-rank percentiles of a counted set of `n` values.
fn percentiles(counts: &BTreeMap<u64, u64>, n: u64) -> Option<Ranks> {
    if n == 0 {
        return None;
    }
    let at = |q: f64| {
        let rank = ((q * n as f64).ceil() as u64).clamp(1, n);
        let mut seen = 0;
        for (v, c) in counts {
            seen += c;
            if seen >= rank {
                return *v;
            }
        }
        counts.keys().next_back().copied().unwrap_or(0)
    };
    let sum: f64 = counts.iter().map(|(v, c)| *v as f64 * *c as f64).sum();
    Some(Ranks {
        mean: sum / n as f64,
        min: counts.keys().next().copied().unwrap_or(0),
        p50: at(0.5),
        p90: at(0.9),
        p99: at(0.99),
        max: counts.keys().next_back().copied().unwrap_or(0),
    })
}

/// The section as lines for the summary's table (nothing without modelled links).
pub(super) fn render(links: &[LinkNetwork], o: &mut String) {
    use std::fmt::Write as _;
    for (i, l) in links.iter().enumerate() {
        let delay = l
            .delay_ms
            .as_ref()
            .map_or("none delivered".to_string(), |d| {
                format!(
                    "delay ms p50 {} p90 {} p99 {} max {} (mean {:.3}, {} delivered)",
                    d.p50_ms, d.p90_ms, d.p99_ms, d.max_ms, d.mean_ms, d.count
                )
            });
        // Writing to a String cannot fail.
        let _ = writeln!(
            o,
            "{:<12} {} → {}: {delay}; lost {} ({:.2} %), reordered {}, duplicate {}; longest hold {} ticks",
            if i == 0 { "network" } else { "" },
            l.topic,
            l.consumer,
            l.lost,
            100.0 * l.loss_rate,
            l.reordered,
            l.duplicates,
            l.longest_hold_ticks
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroloop_schemas::{LinkRelease, Sample, LINK_MODELLED};

    fn tick(status: u16, delay: u64, modelled: bool) -> Tick {
        let mut t = Tick::blank(NodeRole::Scheduler);
        t.dt_ns = 1_000_000;
        t.links[0] = LinkRelease {
            topic: Topic::Estimate as u16,
            consumer: NodeRole::Controller as u16,
            status,
            link_flags: if modelled { LINK_MODELLED } else { 0 },
            frame: 0,
            delay_ticks: delay,
        };
        t.link_count = 1;
        t
    }

    #[test]
    fn delays_losses_and_holds_are_counted_per_modelled_link() {
        let mut b = NetworkBuilder::default();
        for (s, d) in [
            (link_status::HELD, 0),
            (link_status::NEW, 2),
            (link_status::LOST, 2),
            (link_status::LOST, 2),
            (link_status::HELD, 2),
            (link_status::NEW, 4),
            (link_status::REORDERED, 6),
            (link_status::DUPLICATE, 6),
        ] {
            b.push(&tick(s, d, true));
        }
        b.push(&tick(link_status::HELD, 0, false));
        let n = b.finish();
        assert_eq!(n.len(), 1);
        let l = &n[0];
        assert_eq!((l.ticks, l.delivered, l.lost, l.held), (8, 4, 2, 2));
        assert_eq!((l.reordered, l.duplicates, l.longest_hold_ticks), (1, 1, 3));
        assert!((l.loss_rate - 2.0 / 5.0).abs() < 1e-12);
        let d = l.delay_ms.as_ref().unwrap();
        assert_eq!(
            (d.min_ms, d.p50_ms, d.max_ms, d.mean_ms),
            (2.0, 4.0, 6.0, 4.5)
        );
        let mut o = String::new();
        render(&n, &mut o);
        assert!(
            o.starts_with("network      estimate → controller: delay ms p50 4"),
            "{o}"
        );
    }
}
