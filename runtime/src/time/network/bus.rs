//! The bus schedule: the known, scheduled part of a networked loop's delay (study 003).
//!
//! A time-triggered bus (TDMA-like) gives each link slots in a cyclic schedule: the cycle repeats
//! every `period_s` from t = 0, and a link delivers only within its slots, so a sample that has
//! crossed the network waits for the next tick inside one of them. Slots are given in seconds
//! and hold the base ticks whose time falls in `[from_s, until_s)` of the cycle; the cycle must
//! be a whole number of base ticks, so every cycle holds the same ticks.
//!
//! The schedule is resolved at build into a table, per tick of the cycle, of the ticks to wait
//! until the next slot tick: delivery is then one look-up.
use super::config::{check_finite_at_least, check_positive, LinkConfigError};
use serde::{Deserialize, Serialize};

/// One slot of the cycle, seconds from the cycle's start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SlotSpec {
    /// Start of the slot, s from the cycle's start; ≥ 0.
    pub from_s: f64,
    /// End of the slot (excluded), s; > `from_s`, ≤ the period.
    pub until_s: f64,
}

/// A link's bus schedule as configured: `bus = { period_s = 0.01, slots = [{ from_s = 0.0,
/// until_s = 0.002 }] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSpec {
    /// The cycle, s; > 0 and a whole number of base ticks.
    pub period_s: f64,
    /// The link's slots, in time order, not overlapping; at least one.
    pub slots: Vec<SlotSpec>,
}

impl BusSpec {
    /// Value checks, keys relative to the bus table.
    pub(super) fn validate(&self) -> Vec<LinkConfigError> {
        let mut out = Vec::new();
        check_positive(&mut out, "period_s", self.period_s);
        if self.slots.is_empty() {
            out.push(LinkConfigError::new(
                "slots",
                "needs at least one slot: a link with no slot never delivers",
            ));
        }
        let mut end = 0.0;
        for (i, s) in self.slots.iter().enumerate() {
            let key = |f: &str| format!("slots[{i}].{f}");
            if !(s.from_s.is_finite() && s.from_s >= 0.0) {
                check_finite_at_least(&mut out, &key("from_s"), s.from_s, 0.0);
            } else if s.from_s < end {
                out.push(LinkConfigError::new(
                    key("from_s"),
                    format!(
                        "must not start before slots[{}] ends ({end} s): slots in time order, not overlapping; got {}",
                        i - 1,
                        s.from_s
                    ),
                ));
            }
            if !(s.until_s.is_finite() && s.until_s > s.from_s) {
                out.push(LinkConfigError::new(
                    key("until_s"),
                    format!("must be after from_s ({} s), got {}", s.from_s, s.until_s),
                ));
            } else if self.period_s.is_finite() && self.period_s > 0.0 && s.until_s > self.period_s
            {
                out.push(LinkConfigError::new(
                    key("until_s"),
                    format!(
                        "must be within the cycle (period_s = {} s), got {}",
                        self.period_s, s.until_s
                    ),
                ));
            }
            if s.until_s.is_finite() {
                end = s.until_s.max(end);
            }
        }
        out
    }
}

/// A bus schedule resolved to base ticks.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct BusSchedule {
    /// For each tick of the cycle, the ticks to wait until the next tick inside a slot.
    wait: Vec<u32>,
}

/// Whole nanoseconds of `s` seconds.
pub(super) fn ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

impl BusSchedule {
    /// The schedule of a valid `spec` on a base tick of `dt_ns`: the cycle must be a whole
    /// number of ticks and every slot must hold a tick (errors keyed relative to the bus).
    pub(super) fn new(spec: &BusSpec, dt_ns: u64) -> Result<Self, Vec<LinkConfigError>> {
        let period_ns = ns(spec.period_s);
        if period_ns == 0 || !period_ns.is_multiple_of(dt_ns) {
            return Err(vec![LinkConfigError::new(
                "period_s",
                format!(
                    "must be a whole number of base ticks ({} s), got {}",
                    dt_ns as f64 * 1e-9,
                    spec.period_s
                ),
            )]);
        }
        let ticks = period_ns / dt_ns;
        let in_slot: Vec<bool> = (0..ticks)
            .map(|j| {
                let t = j * dt_ns;
                spec.slots
                    .iter()
                    .any(|s| ns(s.from_s) <= t && t < ns(s.until_s))
            })
            .collect();
        let empty: Vec<LinkConfigError> = spec
            .slots
            .iter()
            .enumerate()
            .filter(|(_, s)| {
                !(0..ticks).any(|j| ns(s.from_s) <= j * dt_ns && j * dt_ns < ns(s.until_s))
            })
            .map(|(i, s)| {
                LinkConfigError::new(
                    format!("slots[{i}]"),
                    format!(
                        "[{}, {}) s holds no base tick (one every {} s): the slot could never deliver",
                        s.from_s,
                        s.until_s,
                        dt_ns as f64 * 1e-9
                    ),
                )
            })
            .collect();
        if !empty.is_empty() {
            return Err(empty);
        }
        // Walk the cycle backwards twice: the second lap carries the distance to the first slot
        // tick of the next cycle into the end of this one.
        let n = ticks as usize;
        let mut wait = vec![0u32; n];
        let mut next: Option<u32> = None;
        for lap in 0..2 {
            for j in (0..n).rev() {
                next = if in_slot[j] {
                    Some(0)
                } else {
                    next.map(|w| w + 1)
                };
                if lap == 1 {
                    wait[j] = next.unwrap_or(0);
                }
            }
        }
        Ok(BusSchedule { wait })
    }

    /// The first tick at or after `tick` inside one of the link's slots.
    pub(super) fn deliver_at(&self, tick: u64) -> u64 {
        let phase = (tick % self.wait.len() as u64) as usize;
        tick + u64::from(self.wait[phase])
    }

    /// The longest a sample may wait for a slot, ticks.
    pub(super) fn max_wait(&self) -> u64 {
        self.wait.iter().copied().max().map_or(0, u64::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bus(period_s: f64, slots: &[(f64, f64)]) -> BusSpec {
        BusSpec {
            period_s,
            slots: slots
                .iter()
                .map(|&(from_s, until_s)| SlotSpec { from_s, until_s })
                .collect(),
        }
    }

    #[test]
    fn delivery_waits_for_the_next_slot_tick() {
        // 1 kHz ticks, a 10 ms cycle with slots [2, 4) ms and [7, 8) ms: ticks 2, 3 and 7 of
        // each cycle deliver.
        let spec = bus(0.010, &[(0.002, 0.004), (0.007, 0.008)]);
        assert!(spec.validate().is_empty());
        let s = BusSchedule::new(&spec, 1_000_000).expect("valid");
        let delivers = |t: u64| matches!(t % 10, 2 | 3 | 7);
        for tick in 0..40 {
            // The first delivering tick at or after `tick`, by search.
            let expected = (tick..).find(|t| delivers(*t)).expect("a slot");
            assert_eq!(s.deliver_at(tick), expected, "from tick {tick}");
        }
        // From tick 8 the next slot tick is 12: the longest wait is 4 ticks.
        assert_eq!(s.max_wait(), 4);
        // A finer base tick resolves the slots finer: at 10 kHz [7, 8) ms is ticks 70..80.
        let fine = BusSchedule::new(&spec, 100_000).expect("valid");
        assert_eq!(fine.deliver_at(45), 70);
        assert_eq!(fine.deliver_at(79), 79);
        assert_eq!(fine.deliver_at(80), 120);
    }

    #[test]
    fn bad_schedules_name_their_key() {
        let keys = |spec: &BusSpec| -> Vec<String> {
            spec.validate().into_iter().map(|e| e.key).collect()
        };
        assert_eq!(keys(&bus(0.0, &[(0.0, 0.001)])), ["period_s"]);
        assert_eq!(keys(&bus(0.01, &[])), ["slots"]);
        assert_eq!(
            keys(&bus(0.01, &[(0.002, 0.001), (-1.0, 0.02)])),
            ["slots[0].until_s", "slots[1].from_s", "slots[1].until_s"]
        );
        let overlapping = bus(0.01, &[(0.0, 0.005), (0.004, 0.006)]);
        let errors = overlapping.validate();
        assert_eq!(errors[0].key, "slots[1].from_s");
        assert!(
            errors[0].reason.contains("not overlapping"),
            "{}",
            errors[0].reason
        );
        // Against the base tick: a cycle of 2.5 ticks, and a slot between two ticks.
        let e = BusSchedule::new(&bus(0.0025, &[(0.0, 0.001)]), 1_000_000).unwrap_err();
        assert_eq!(e[0].key, "period_s");
        let e =
            BusSchedule::new(&bus(0.01, &[(0.0, 0.001), (0.0012, 0.0018)]), 1_000_000).unwrap_err();
        assert_eq!(e[0].key, "slots[1]");
    }
}
