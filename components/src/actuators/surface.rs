//! One surface: linear actuator, position and rate limits, scheduled failures.
//!
//! Why the limiter sits on the output and feeds back into the model: the limits are physical
//! (a mechanical stop, the valve's maximum flow), so the published position must obey them
//! exactly, and the model must continue from where the surface really is — a model that kept
//! integrating past the stop would wind up and release the surface late. The rejected
//! alternative, limiting only the command, cannot bound the overshoot of a second-order model.
use super::config::{FailureConfig, FailureMode, HardOverDirection, SurfaceConfig};
use super::model::{Discrete, LinearModel};
use super::{ActuatorStepError, MAX_FAILURES_PER_SURFACE, PERIOD_TOLERANCE, TIME_TOLERANCE_S};
use crate::config::{into_result, Checks, InvalidConfig};

/// Which motion failure is in effect (loss of effectiveness is reported as
/// [`SurfaceOutput::effectiveness`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActiveFailure {
    /// [`FailureMode::Jam`].
    Jam,
    /// [`FailureMode::SlowDown`].
    SlowDown,
    /// [`FailureMode::HardOver`].
    HardOver,
    /// [`FailureMode::Float`].
    Float,
}

/// A failure given to one surface from outside while it runs (an operator's injection,
/// [`Surface::set_injected`]): the scenario's own modes that need nothing computed ahead,
/// begun and lifted at the caller's word rather than at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InjectedSurfaceFault {
    /// [`FailureMode::Jam`] where the surface is.
    Jam,
    /// [`FailureMode::LossOfEffectiveness`] with this factor (on top of a scheduled one).
    Loss(f64),
    /// [`FailureMode::HardOver`] toward this limit.
    HardOver(HardOverDirection),
}

/// The motion index ([`Surface::motion`]) of an injected motion failure: past every slot.
const INJECTED: usize = MAX_FAILURES_PER_SURFACE;

/// A surface at the end of a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceOutput {
    /// Position `u` at `t + dt`, deg; always within `[min_deg, max_deg]`.
    pub position: f64,
    /// Mean rate over the frame `(u(t + dt) − u(t)) / dt`, deg/s; `|rate| ≤ rate_limit_deg_s`.
    pub rate: f64,
    /// Effectiveness factor in effect (1 unless loss of effectiveness).
    pub effectiveness: f64,
    /// The deflection the plant sees, `effectiveness · position`.
    pub effective: f64,
    /// The position limit acted this frame: the command was outside the limits (while the
    /// surface follows commands) or the unlimited output would have passed a limit.
    pub position_saturated: bool,
    /// The rate limit acted this frame: the unlimited output moved more than
    /// `rate_limit_deg_s · dt`.
    pub rate_saturated: bool,
    /// The motion failure in effect, if any.
    pub failure: Option<ActiveFailure>,
}

/// A scheduled failure, time-sorted.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Scheduled {
    at_s: f64,
    mode: FailureMode,
}

/// One actuated surface: the model of [`super::ActuatorModelConfig`], exact position and rate
/// limits, and failures scheduled by time.
///
/// Call contract:
/// - [`Surface::new`]`(config, failures, dt)` validates everything (keys as in
///   [`super::SurfaceSetConfig::validate`]) and precomputes the discrete matrices for the frame
///   period `dt` (nominal and one set per slow-down failure); the surface starts at rest at
///   `initial_deg`. This is the only allocation.
/// - [`Surface::step`]`(t, dt, u_c)` holds the command `u_c` (deg) over the frame `[t, t + dt]`
///   and returns the state at `t + dt`. `dt` must equal the construction period (relative
///   tolerance 1e-9). A failure with onset `at_s` is in effect for every frame with
///   `t ≥ at_s − 1e-9`, so onsets act at frame resolution. Order per frame: failures in effect →
///   command clamped to the position limits → model (exact ZOH, or the failure's own motion) →
///   limiter `u ∈ [max(min, u⁻ − r·dt), min(max, u⁻ + r·dt)]` → the model's output state is set
///   to the limited value. No allocation, no clock; a non-finite input is refused and leaves the
///   state unchanged.
/// - [`Surface::reset`] returns to the initial state (failures re-arm).
#[derive(Debug, Clone, PartialEq)]
pub struct Surface {
    model: LinearModel,
    /// `[nominal, one per failure slot]`.
    discrete: [Discrete; MAX_FAILURES_PER_SURFACE + 1],
    failures: [Option<Scheduled>; MAX_FAILURES_PER_SURFACE],
    min: f64,
    max: f64,
    rate: f64,
    u0: f64,
    period: f64,
    position: f64,
    /// Index of the motion failure in effect at the previous frame.
    motion: Option<usize>,
    /// Angle a position-holding jam holds.
    held: f64,
    /// The failure injected from outside in force (it wins over a scheduled motion failure).
    injected: Option<InjectedSurfaceFault>,
}

impl Surface {
    /// The surface of `config` with the failures `failures` (every one must name this surface),
    /// for frame period `dt`, or every problem found.
    ///
    /// # Errors
    /// [`InvalidConfig`] listing each bad key (`rate_limit_deg_s`, `model.zeta`,
    /// `model.delay_s`, `failures[0].surface`, `dt`...).
    pub fn new(
        config: &SurfaceConfig,
        failures: &[FailureConfig],
        dt: f64,
    ) -> Result<Self, InvalidConfig> {
        let mut c = Checks::default();
        c.positive("dt", dt);
        c.nested("", config.validate());
        c.nested("model", config.model.validate_for_period(dt));
        for (i, f) in failures.iter().enumerate() {
            c.nested(
                &format!("failures[{i}]"),
                f.validate(std::slice::from_ref(config)),
            );
        }
        if failures.len() > MAX_FAILURES_PER_SURFACE {
            c.fail(
                "failures",
                &format!(
                    "at most {MAX_FAILURES_PER_SURFACE} failures per surface, got {}",
                    failures.len()
                ),
            );
        }
        into_result(c.finish())?;
        Self::build(config, failures.iter(), dt)
    }

    /// Builds from a validated config.
    pub(crate) fn build<'a>(
        config: &SurfaceConfig,
        failures: impl Iterator<Item = &'a FailureConfig>,
        dt: f64,
    ) -> Result<Self, InvalidConfig> {
        let mut slots = [None; MAX_FAILURES_PER_SURFACE];
        let mut n = 0;
        for f in failures.take(MAX_FAILURES_PER_SURFACE) {
            slots[n] = Some(Scheduled {
                at_s: f.at_s,
                mode: f.mode,
            });
            n += 1;
        }
        // Stable sort by onset (later entries win ties, as in the file).
        slots[..n].sort_by(|a, b| match (a, b) {
            (Some(a), Some(b)) => a.at_s.total_cmp(&b.at_s),
            _ => std::cmp::Ordering::Equal,
        });
        let mut scales = [1.0; MAX_FAILURES_PER_SURFACE + 1];
        for (i, s) in slots.iter().enumerate() {
            if let Some(Scheduled {
                mode: FailureMode::SlowDown { epsilon },
                ..
            }) = s
            {
                scales[i + 1] = *epsilon;
            }
        }
        let mut discrete = [LinearModel::placeholder(); MAX_FAILURES_PER_SURFACE + 1];
        let model = LinearModel::new(
            &config.model,
            dt,
            config.initial_deg,
            &scales,
            &mut discrete,
        )
        .map_err(|e| InvalidConfig { errors: vec![e] })?;
        Ok(Surface {
            model,
            discrete,
            failures: slots,
            min: config.min_deg,
            max: config.max_deg,
            rate: config.rate_limit_deg_s,
            u0: config.initial_deg,
            period: dt,
            position: config.initial_deg,
            motion: None,
            held: config.initial_deg,
            injected: None,
        })
    }

    /// The current position, deg.
    #[must_use]
    pub fn position(&self) -> f64 {
        self.position
    }

    /// The effectiveness in effect at scenario time `t` (the factor of a loss-of-effectiveness
    /// failure that has started by then, 1 otherwise): what [`Surface::step`] reports for a frame
    /// starting at `t`.
    #[must_use]
    pub fn effectiveness_at(&self, t: f64) -> f64 {
        let mut effectiveness = 1.0;
        for s in self.failures.iter().flatten() {
            if let FailureMode::LossOfEffectiveness { factor } = s.mode {
                if t + TIME_TOLERANCE_S >= s.at_s {
                    effectiveness = factor;
                }
            }
        }
        effectiveness
    }

    /// The frame period the surface was built for, s.
    #[must_use]
    pub fn period(&self) -> f64 {
        self.period
    }

    /// `(min_deg, max_deg, rate_limit_deg_s)`.
    #[must_use]
    pub fn limits(&self) -> (f64, f64, f64) {
        (self.min, self.max, self.rate)
    }

    /// Back to rest at the initial position; the failures re-arm (an injected one is lifted).
    pub fn reset(&mut self) {
        self.model.reset(self.u0);
        self.position = self.u0;
        self.motion = None;
        self.held = self.u0;
        self.injected = None;
    }

    /// Puts the surface under `fault` from its next frame on (`None`: lifts the one it is under;
    /// the same fault again changes nothing — a jammed surface keeps its angle). No allocation.
    pub fn set_injected(&mut self, fault: Option<InjectedSurfaceFault>) {
        if self.injected != fault {
            self.injected = fault;
            // A jam from the next frame holds where the surface is now (a jam that follows a
            // hard-over keeps the same motion index, so `advance` would not refresh it).
            self.held = self.position;
        }
    }

    /// Checks the frame arguments (shared with the set).
    pub(crate) fn check_frame(&self, t: f64, dt: f64) -> Result<(), ActuatorStepError> {
        if !t.is_finite() {
            return Err(ActuatorStepError::NonFiniteTime { t });
        }
        if !(dt.is_finite() && (dt - self.period).abs() <= PERIOD_TOLERANCE * self.period) {
            return Err(ActuatorStepError::PeriodMismatch {
                expected: self.period,
                got: dt,
            });
        }
        Ok(())
    }

    /// Holds `u_c` (deg) over `[t, t + dt]` and returns the surface at `t + dt`.
    ///
    /// # Errors
    /// [`ActuatorStepError`]: non-finite `u_c` or `t`, or `dt` not the construction period; the
    /// state is then unchanged.
    pub fn step(&mut self, t: f64, dt: f64, u_c: f64) -> Result<SurfaceOutput, ActuatorStepError> {
        self.check_frame(t, dt)?;
        if !u_c.is_finite() {
            return Err(ActuatorStepError::NonFiniteCommand {
                surface: 0,
                value: u_c,
            });
        }
        Ok(self.advance(t, u_c))
    }

    /// One frame with checked arguments.
    pub(crate) fn advance(&mut self, t: f64, u_c: f64) -> SurfaceOutput {
        let dt = self.period;
        let mut motion = None;
        let mut effectiveness = 1.0;
        for (i, s) in self.failures.iter().enumerate() {
            if let Some(s) = s {
                if t + TIME_TOLERANCE_S >= s.at_s {
                    match s.mode {
                        FailureMode::LossOfEffectiveness { factor } => effectiveness = factor,
                        _ => motion = Some(i),
                    }
                }
            }
        }
        let injected = match self.injected {
            Some(InjectedSurfaceFault::Loss(factor)) => {
                effectiveness *= factor;
                None
            }
            Some(InjectedSurfaceFault::Jam) => {
                motion = Some(INJECTED);
                Some(FailureMode::Jam { angle_deg: None })
            }
            Some(InjectedSurfaceFault::HardOver(toward)) => {
                motion = Some(INJECTED);
                Some(FailureMode::HardOver { toward })
            }
            None => None,
        };
        if motion != self.motion {
            self.held = self.position;
            self.motion = motion;
        }
        let command = u_c.clamp(self.min, self.max);
        let prev = self.position;
        let mode = injected.or_else(|| motion.and_then(|i| self.failures[i].map(|s| s.mode)));
        let (candidate, follows_command, failure) = match mode {
            None => (self.model.step(command, &self.discrete[0]), true, None),
            Some(FailureMode::SlowDown { .. }) => {
                let d = motion.map_or(0, |i| i + 1);
                let y = self.model.step(command, &self.discrete[d]);
                (y, true, Some(ActiveFailure::SlowDown))
            }
            Some(FailureMode::Jam { angle_deg }) => {
                self.model.push(command);
                (
                    angle_deg.unwrap_or(self.held),
                    false,
                    Some(ActiveFailure::Jam),
                )
            }
            Some(FailureMode::HardOver { toward }) => {
                self.model.push(command);
                let limit = match toward {
                    HardOverDirection::Max => self.max,
                    HardOverDirection::Min => self.min,
                };
                (limit, false, Some(ActiveFailure::HardOver))
            }
            Some(FailureMode::Float {
                angle_deg,
                lambda_per_s,
            }) => {
                self.model.push(command);
                let y = angle_deg + (prev - angle_deg) * (-lambda_per_s * dt).exp();
                (y, false, Some(ActiveFailure::Float))
            }
            // Never a motion failure (filtered above).
            Some(FailureMode::LossOfEffectiveness { .. }) => (prev, false, None),
        };
        let step = self.rate * dt;
        let lo = self.min.max(prev - step);
        let hi = self.max.min(prev + step);
        let position = candidate.clamp(lo, hi);
        let beyond = candidate > self.max || candidate < self.min;
        let position_saturated = beyond || (follows_command && command != u_c);
        let rate_saturated = (candidate - prev).abs() > step;
        let mean_rate = (position - prev) / dt;
        if !follows_command {
            self.model.set_output(position, mean_rate);
        } else if position != candidate {
            let state_rate = if beyond && (position == self.max || position == self.min) {
                0.0
            } else {
                self.model
                    .output_rate()
                    .unwrap_or(mean_rate)
                    .clamp(-self.rate, self.rate)
            };
            self.model.set_output(position, state_rate);
        }
        self.position = position;
        SurfaceOutput {
            position,
            rate: mean_rate,
            effectiveness,
            effective: effectiveness * position,
            position_saturated,
            rate_saturated,
            failure,
        }
    }
}
