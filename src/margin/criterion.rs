//! The instability criterion a margin search classifies each run by, and the watched signal.
//!
//! A run is **unstable** when it failed or produced a non-finite value, when its adaptive law
//! tripped (adaptation switched off: the law diverged — unless the caller allows it), or when
//! the peak of the watched signal over the run's last window is more than `growth` times its
//! peak over the window before ("growth of a late-window peak"). A late peak below `floor` is
//! stable whatever the ratio: a loop decayed to rounding noise has nothing left to grow; a late
//! peak above `ceiling`, if one is given, is unstable whatever the ratio.
//!
//! Why a window ratio rather than a threshold on the signal: at the margin the loop oscillates
//! with constant amplitude, just below it the oscillation decays and just above it grows, so the
//! ratio crosses 1 exactly at the margin whatever the loop's gains or units. Each window must
//! cover at least half a period of the critical oscillation for the ratio's sign to follow the
//! growth rate's; the scenario's commands should be over before the earlier window starts.
use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::event_code;
use aeroloop_schemas::record::Record;
use serde::Serialize;
use std::path::Path;

/// The field of a topic the criterion watches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Field {
    /// The sample's values (sensors' measurements, the estimate's states, the commands, the
    /// surface positions).
    Values,
    /// The controller telemetry's tracking error `e`.
    TrackingError,
    /// The controller telemetry's reference-model state `x_m`.
    ReferenceState,
    /// The controller telemetry's `‖Θ‖`.
    ThetaNorm,
    /// The controller telemetry's `‖u_ad‖`.
    UAdNorm,
}

/// A watched signal: one element of a field, or (no index) its largest magnitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Signal {
    /// The topic's name, as in the log.
    pub topic: &'static str,
    /// Which of its fields.
    pub field: Field,
    /// Which element (`None`: the ∞-norm over every element).
    pub index: Option<usize>,
}

/// Why a signal name was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--signal {given:?}: {reason} (known: sensors, estimate, actuator_command, surface_positions, controller_telemetry.e, controller_telemetry.x_m, controller_telemetry.theta_norm, controller_telemetry.u_ad_norm, each optionally [INDEX])")]
pub struct SignalError {
    /// The text given.
    pub given: String,
    /// What is wrong with it.
    pub reason: String,
}

impl std::str::FromStr for Signal {
    type Err = SignalError;

    fn from_str(s: &str) -> Result<Self, SignalError> {
        let err = |reason: &str| SignalError {
            given: s.to_string(),
            reason: reason.to_string(),
        };
        let (name, index) = match s.split_once('[') {
            None => (s, None),
            Some((name, rest)) => {
                let digits = rest
                    .strip_suffix(']')
                    .ok_or_else(|| err("an index is written [N]"))?;
                let i = digits
                    .parse::<usize>()
                    .map_err(|_| err("the index must be a non-negative integer"))?;
                (name, Some(i))
            }
        };
        let (topic, field) = match name {
            "sensors" => ("sensors", Field::Values),
            "estimate" => ("estimate", Field::Values),
            "actuator_command" => ("actuator_command", Field::Values),
            "surface_positions" => ("surface_positions", Field::Values),
            "controller_telemetry.e" => ("controller_telemetry", Field::TrackingError),
            "controller_telemetry.x_m" => ("controller_telemetry", Field::ReferenceState),
            "controller_telemetry.theta_norm" => ("controller_telemetry", Field::ThetaNorm),
            "controller_telemetry.u_ad_norm" => ("controller_telemetry", Field::UAdNorm),
            _ => return Err(err("unknown signal")),
        };
        if index.is_some() && matches!(field, Field::ThetaNorm | Field::UAdNorm) {
            return Err(err("a norm has no index"));
        }
        Ok(Signal {
            topic,
            field,
            index,
        })
    }
}

impl std::fmt::Display for Signal {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let field = match self.field {
            Field::Values => "",
            Field::TrackingError => ".e",
            Field::ReferenceState => ".x_m",
            Field::ThetaNorm => ".theta_norm",
            Field::UAdNorm => ".u_ad_norm",
        };
        write!(f, "{}{field}", self.topic)?;
        if let Some(i) = self.index {
            write!(f, "[{i}]")?;
        }
        Ok(())
    }
}

impl Signal {
    /// The signal's magnitude in `record`, with the record's sample time (s), if the record is of
    /// the signal's topic. An index past the sample's length reads nothing.
    fn read(&self, record: &Record) -> Option<(f64, f64)> {
        let pick = |values: &[f64]| match self.index {
            Some(i) => values.get(i).map(|v| v.abs()),
            None => Some(values.iter().fold(0.0_f64, |m, v| {
                if v.is_nan() {
                    f64::NAN
                } else {
                    m.max(v.abs())
                }
            })),
        };
        let (time_ns, value) = match (record, self.field) {
            (Record::Sensors(s), Field::Values) if self.topic == "sensors" => {
                (s.header.sample_time_ns, pick(s.values()))
            }
            (Record::Estimate(s), Field::Values) if self.topic == "estimate" => {
                (s.header.sample_time_ns, pick(s.values()))
            }
            (Record::ActuatorCommand(s), Field::Values) if self.topic == "actuator_command" => {
                (s.header.sample_time_ns, pick(s.values()))
            }
            (Record::SurfacePositions(s), Field::Values) if self.topic == "surface_positions" => {
                (s.header.sample_time_ns, pick(s.values()))
            }
            (Record::ControllerTelemetry(s), field) if self.topic == "controller_telemetry" => {
                let len = (s.len as usize).min(s.e.len());
                let v = match field {
                    Field::TrackingError => pick(&s.e[..len]),
                    Field::ReferenceState => pick(&s.x_m[..len]),
                    Field::ThetaNorm => Some(s.theta_norm.abs()),
                    Field::UAdNorm => Some(s.u_ad_norm.abs()),
                    Field::Values => None,
                };
                (s.header.sample_time_ns, v)
            }
            _ => return None,
        };
        // Sample times are whole nanoseconds of simulated time: exact as f64 seconds to well
        // below a tick for any run of under a century.
        value.map(|v| (time_ns as f64 * 1e-9, v))
    }
}

/// How a run is classified.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Criterion {
    /// The watched signal.
    pub signal: Signal,
    /// The length of each of the two windows at the end of the run, s.
    pub window_s: f64,
    /// Unstable when the late window's peak exceeds this times the earlier window's.
    pub growth: f64,
    /// A late peak at or below this is stable whatever the ratio.
    pub floor: f64,
    /// A late peak above this is unstable whatever the ratio (a loop caught in a bounded limit
    /// cycle — saturated surfaces, projected estimates — grows no more, yet has left the
    /// envelope).
    pub ceiling: Option<f64>,
    /// Whether a tripped adaptive law (adaptation switched off) counts as unstable.
    pub adaptation_off_is_unstable: bool,
}

/// What one run came to under the criterion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// Whether the run counts as stable.
    pub stable: bool,
    /// The late window's peak of the signal.
    pub late_peak: f64,
    /// The earlier window's peak.
    pub earlier_peak: f64,
    /// Why it was classified so, in a few words.
    pub reason: String,
}

/// Why a run's log could not be classified.
#[derive(Debug, thiserror::Error)]
pub enum CriterionError {
    /// The log could not be read.
    #[error("reading the trial's log {path}")]
    Read {
        /// The log.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: aeroloop_runtime::log::LogReadError,
    },
    /// The signal never appeared in either window.
    #[error("the signal {signal} has no sample in the last {windows_s} s of the run (does the scenario publish it?)")]
    NoSamples {
        /// The signal.
        signal: String,
        /// The span of both windows, s.
        windows_s: f64,
    },
}

impl Criterion {
    /// Classifies the run logged at `log`, `duration_s` long.
    pub fn classify(&self, log: &Path, duration_s: f64) -> Result<Verdict, CriterionError> {
        let read_err = |source| CriterionError::Read {
            path: log.to_path_buf(),
            source,
        };
        let mut reader = LogReader::open(log).map_err(read_err)?;
        let late_from = duration_s - self.window_s;
        let earlier_from = duration_s - 2.0 * self.window_s;
        let (mut late, mut earlier) = (Peak::default(), Peak::default());
        let mut tripped = false;
        let mut non_finite_event = false;
        for entry in reader.records() {
            let record = entry.map_err(read_err)?.record;
            if let Record::Event(e) = &record {
                tripped |= e.code == event_code::ADAPTATION_OFF;
                non_finite_event |= e.code == event_code::OUTPUT_NON_FINITE;
                continue;
            }
            let Some((t, v)) = self.signal.read(&record) else {
                continue;
            };
            if t >= late_from {
                late.add(v);
            } else if t >= earlier_from {
                earlier.add(v);
            }
        }
        self.verdict(&late, &earlier, tripped, non_finite_event)
    }

    fn verdict(
        &self,
        late: &Peak,
        earlier: &Peak,
        tripped: bool,
        non_finite_event: bool,
    ) -> Result<Verdict, CriterionError> {
        if late.samples == 0 && earlier.samples == 0 && !non_finite_event {
            return Err(CriterionError::NoSamples {
                signal: self.signal.to_string(),
                windows_s: 2.0 * self.window_s,
            });
        }
        let unstable = |reason: String| Verdict {
            stable: false,
            late_peak: late.peak,
            earlier_peak: earlier.peak,
            reason,
        };
        if non_finite_event || late.non_finite || earlier.non_finite {
            return Ok(unstable("a non-finite value".into()));
        }
        if tripped && self.adaptation_off_is_unstable {
            return Ok(unstable("the adaptive law tripped (adaptation off)".into()));
        }
        if late.samples == 0 {
            // The run ended before the late window (the group stopped early).
            return Ok(unstable("no sample in the late window".into()));
        }
        if let Some(c) = self.ceiling.filter(|c| late.peak > *c) {
            return Ok(unstable(format!(
                "late peak {:.3e} above the ceiling {c:e}",
                late.peak
            )));
        }
        if late.peak <= self.floor {
            return Ok(Verdict {
                stable: true,
                late_peak: late.peak,
                earlier_peak: earlier.peak,
                reason: format!("late peak {:.3e} at or below the floor", late.peak),
            });
        }
        let ratio = late.peak / earlier.peak;
        Ok(Verdict {
            stable: ratio <= self.growth,
            late_peak: late.peak,
            earlier_peak: earlier.peak,
            reason: format!("late/earlier peak {ratio:.4}"),
        })
    }
}

/// The largest magnitude over a window.
#[derive(Debug, Default)]
struct Peak {
    peak: f64,
    samples: u64,
    non_finite: bool,
}

impl Peak {
    fn add(&mut self, v: f64) {
        self.samples += 1;
        if v.is_finite() {
            self.peak = self.peak.max(v);
        } else {
            self.non_finite = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn criterion() -> Criterion {
        Criterion {
            signal: "sensors".parse().expect("a known signal"),
            window_s: 1.0,
            growth: 1.0,
            floor: 1e-9,
            ceiling: None,
            adaptation_off_is_unstable: true,
        }
    }

    fn peak(values: &[f64]) -> Peak {
        let mut p = Peak::default();
        for v in values {
            p.add(*v);
        }
        p
    }

    #[test]
    fn signals_parse_and_print_back() {
        for s in [
            "sensors",
            "sensors[2]",
            "actuator_command[0]",
            "controller_telemetry.e[1]",
            "controller_telemetry.theta_norm",
        ] {
            let parsed: Signal = s.parse().expect("a known signal");
            assert_eq!(parsed.to_string(), s);
        }
        for bad in [
            "sensor",
            "sensors[",
            "sensors[-1]",
            "controller_telemetry.theta_norm[0]",
        ] {
            let e = bad.parse::<Signal>().expect_err("refused");
            assert!(e.to_string().contains(bad), "{e}");
        }
    }

    #[test]
    fn growth_over_the_ratio_is_unstable_and_decay_is_stable() {
        let c = criterion();
        let v = c
            .verdict(&peak(&[0.5, 2.0]), &peak(&[1.0]), false, false)
            .expect("classified");
        assert!(!v.stable, "{v:?}");
        let v = c
            .verdict(&peak(&[0.9]), &peak(&[1.0, 0.2]), false, false)
            .expect("classified");
        assert!(v.stable, "{v:?}");
    }

    #[test]
    fn a_late_peak_under_the_floor_is_stable_and_non_finite_is_not() {
        let c = criterion();
        let v = c
            .verdict(&peak(&[1e-12]), &peak(&[1e-13]), false, false)
            .expect("classified");
        assert!(v.stable, "{v:?}");
        let v = c
            .verdict(&peak(&[f64::NAN]), &peak(&[1.0]), false, false)
            .expect("classified");
        assert!(!v.stable && v.reason.contains("non-finite"), "{v:?}");
        let v = c
            .verdict(&peak(&[0.1]), &peak(&[1.0]), true, false)
            .expect("classified");
        assert!(!v.stable && v.reason.contains("tripped"), "{v:?}");
        let lenient = Criterion {
            adaptation_off_is_unstable: false,
            ..c
        };
        let v = lenient
            .verdict(&peak(&[0.1]), &peak(&[1.0]), true, false)
            .expect("classified");
        assert!(v.stable, "{v:?}");
    }

    #[test]
    fn a_late_peak_over_the_ceiling_is_unstable_however_it_grows() {
        let c = Criterion {
            ceiling: Some(0.5),
            ..criterion()
        };
        let v = c
            .verdict(&peak(&[0.9]), &peak(&[1.0]), false, false)
            .expect("classified");
        assert!(!v.stable && v.reason.contains("ceiling"), "{v:?}");
        let v = c
            .verdict(&peak(&[0.4]), &peak(&[1.0]), false, false)
            .expect("classified");
        assert!(v.stable, "{v:?}");
    }

    #[test]
    fn no_samples_at_all_is_an_error_naming_the_signal() {
        let e = criterion()
            .verdict(&Peak::default(), &Peak::default(), false, false)
            .expect_err("nothing to classify");
        assert!(e.to_string().contains("sensors"), "{e}");
    }
}
