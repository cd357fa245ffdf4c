//! When to redesign, and when not to: the redesign supervisor.
use super::{ArxModel, DesignError, Redesign};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use serde::{Deserialize, Serialize};

fn default_every() -> u64 {
    50
}
fn default_change() -> f64 {
    0.05
}

/// Config of a [`RedesignSupervisor`].
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorConfig {
    /// Redesign every this many frames (default 50; 0: never on schedule).
    #[serde(default = "default_every")]
    pub every_frames: u64,
    /// Redesign when `‖θ̂ − θ_d‖₂ / ‖θ_d‖₂` exceeds this, `θ_d` the parameters of the last good
    /// design (default 0.05; > 0, `inf` to disable).
    #[serde(default = "default_change")]
    pub relative_change: f64,
    /// Refuse an identified model whose `A` has a root on or outside the unit circle (for
    /// designs that must not rely on an unstable model); default false.
    #[serde(default)]
    pub require_stable_model: bool,
}

impl Default for SupervisorConfig {
    fn default() -> Self {
        SupervisorConfig {
            every_frames: default_every(),
            relative_change: default_change(),
            require_stable_model: false,
        }
    }
}

impl SupervisorConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if self.relative_change.is_nan() || self.relative_change <= 0.0 {
            c.fail("relative_change", "must be > 0 (inf to disable)");
        } else if self.every_frames == 0 && self.relative_change == f64::INFINITY {
            c.fail(
                "every_frames",
                "both triggers are disabled (every_frames = 0, relative_change = inf)",
            );
        }
        c.finish()
    }
}

/// What made a redesign due.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Trigger {
    /// `every_frames` frames since the last attempt.
    Schedule,
    /// The estimate moved by more than `relative_change` from the last good design's.
    Moved,
}

/// Why a due redesign was refused (the last good design stays).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// A model coefficient is non-finite.
    #[error("the estimate is non-finite")]
    NonFinite,
    /// The identifier flagged the estimate ill-conditioned (poorly excited directions).
    #[error("the identifier flagged the estimate ill-conditioned")]
    IllConditionedEstimate,
    /// `A` is unstable and the config requires a stable model.
    #[error("the identified model is unstable")]
    UnstableModel,
    /// The design itself failed (e.g. a singular Sylvester matrix: a common factor in A, B).
    #[error(transparent)]
    Design(#[from] DesignError),
}

/// What the supervisor did this frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RedesignStatus {
    /// No redesign due; the design stays.
    Held,
    /// The controller was redesigned from this frame's estimate.
    Redesigned(Trigger),
    /// A redesign was due but refused; the last good design stays.
    KeptLastGood {
        /// What made it due.
        trigger: Trigger,
        /// Why it was refused.
        reason: Refusal,
    },
}

/// One frame's result of [`RedesignSupervisor::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub struct SupervisorStep {
    /// What happened.
    pub status: RedesignStatus,
    /// `‖θ̂ − θ_d‖₂ / ‖θ_d‖₂` against the last good design (NaN for a non-finite estimate).
    pub relative_change: f64,
}

/// Decides when a [`Redesign`] controller is redesigned from the identifier's estimate.
///
/// Call contract: [`RedesignSupervisor::new`] takes the model the controller was built from (its
/// first good design). Each frame, [`RedesignSupervisor::step`]`(model, ill_conditioned,
/// controller)` takes the current estimate and the identifier's ill-conditioning flag
/// ([`AdaptationStep::ill_conditioned`](crate::ident::AdaptationStep::ill_conditioned)). A
/// redesign is due when `every_frames` frames passed since the last attempt or the relative
/// parameter change exceeds `relative_change` (a non-finite estimate counts as moved). A due
/// redesign is refused — the controller untouched — when the estimate is non-finite, flagged,
/// unstable with `require_stable_model`, or when the design fails; the reason is reported.
/// Every attempt restarts the schedule count; a refused estimate that stays far from the last
/// good design is retried each frame. No allocation.
#[derive(Debug, Clone, PartialEq)]
pub struct RedesignSupervisor {
    config: SupervisorConfig,
    last_good: ArxModel,
    frames_since: u64,
    redesigns: u64,
    refusals: u64,
}

impl RedesignSupervisor {
    /// A supervisor whose last good design is the one of `initial`.
    pub fn new(config: &SupervisorConfig, initial: &ArxModel) -> Result<Self, InvalidConfig> {
        into_result(config.validate())?;
        Ok(RedesignSupervisor {
            config: *config,
            last_good: *initial,
            frames_since: 0,
            redesigns: 0,
            refusals: 0,
        })
    }

    /// One frame: redesign `controller` from `model` if due and acceptable.
    pub fn step<C: Redesign>(
        &mut self,
        model: &ArxModel,
        ill_conditioned: bool,
        controller: &mut C,
    ) -> SupervisorStep {
        self.frames_since = self.frames_since.saturating_add(1);
        let relative_change = self.relative_change(model);
        let trigger = if relative_change.is_nan() || relative_change > self.config.relative_change {
            Trigger::Moved
        } else if self.config.every_frames > 0 && self.frames_since >= self.config.every_frames {
            Trigger::Schedule
        } else {
            return SupervisorStep {
                status: RedesignStatus::Held,
                relative_change,
            };
        };
        self.frames_since = 0;
        let refused = if !model.is_finite() {
            Some(Refusal::NonFinite)
        } else if ill_conditioned {
            Some(Refusal::IllConditionedEstimate)
        } else if self.config.require_stable_model && !model.a().is_stable() {
            Some(Refusal::UnstableModel)
        } else {
            controller.redesign(model).err().map(Refusal::Design)
        };
        let status = match refused {
            None => {
                self.last_good = *model;
                self.redesigns += 1;
                RedesignStatus::Redesigned(trigger)
            }
            Some(reason) => {
                self.refusals += 1;
                RedesignStatus::KeptLastGood { trigger, reason }
            }
        };
        SupervisorStep {
            status,
            relative_change,
        }
    }

    /// `‖θ̂ − θ_d‖₂ / ‖θ_d‖₂` of `model` against the last good design's parameters.
    #[must_use]
    pub fn relative_change(&self, model: &ArxModel) -> f64 {
        let (mut diff, mut norm) = (0.0, 0.0);
        for (x, d) in model.parameters().zip(self.last_good.parameters()) {
            diff += (x - d) * (x - d);
            norm += d * d;
        }
        (diff / norm.max(f64::MIN_POSITIVE)).sqrt()
    }

    /// The model of the last good design.
    #[must_use]
    pub fn last_good(&self) -> &ArxModel {
        &self.last_good
    }

    /// Successful redesigns so far.
    #[must_use]
    pub fn redesigns(&self) -> u64 {
        self.redesigns
    }

    /// Refused redesigns so far.
    #[must_use]
    pub fn refusals(&self) -> u64 {
        self.refusals
    }
}
