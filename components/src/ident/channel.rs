//! Study 004's SISO identification channel, as the estimator node runs it.
//!
//! [`IdentChannel`] (study 004 §III): one SISO ARX model
//! `A(q⁻¹) y(t) = q⁻ᵈ B(q⁻¹) u(t)` in Landau's regressor form `y(t+1) = θᵀ φ(t)` (study 004
//! eq. 2), `θ = [a1 … a_na, b1 … b_nb]`, identified by [`Rls`] — directional forgetting with
//! study 004's best tuning `μ = 0.99, ε = 0.001` by default (eqs. 16–23), or any [`Forgetting`](crate::ident::Forgetting) —
//! on **off-trim** values (deviations of `y` and `u` from a trim estimate, [`OffTrim`]: the study
//! found totals converge in minutes and deviations in seconds).
//!
//! **Sample time and alignment.** The identification sample time is the estimator's period (its
//! rate group). `y` is sensors entry `output` of this frame; `u` is what the node's lag-1 links
//! release: the controller's command of the previous estimator frame (`input = "command"`) or the
//! actuator's surface position of the previous frame (`"surface"`). So at frame `t + 1` the node
//! knows `y(t+1)` and `u(t)`: it pushes `(y(t), u(t))` into the regressor, forming `φ(t)`, and
//! updates with `y(t+1)`. With the command as input and the controller running at the estimator's
//! rate, `θ` is the model from the controller's command to `y` — actuator included, and the
//! command reaches the plant one frame after it was computed (a delay `d ≥ 1` in the controller's
//! own time) — which is the model a redesigning controller needs. The estimator and the controller
//! must therefore run at the same rate for `θ` to mean that (the scenario author's to keep).
//!
//! Bad input: a non-finite `y` or `u` (or a missing sensors entry) is refused — `θ̂` and `F` stay
//! exactly as they were, the regressor history restarts (so a gap is never mistaken for
//! consecutive samples) and updates resume once it is full again. Flags per frame:
//! [`estimate_flags::REJECTED`] (refused sample), [`estimate_flags::UNEXCITED`] (dead zone, or no
//! update this frame), [`estimate_flags::BOUNDED`] (the covariance trace bound acted),
//! [`ident_flags::ILL_CONDITIONED`] (the covariance condition estimate exceeds `max_condition`:
//! a rank-deficient regressor over the data seen) and [`ident_flags::UNSTABLE_MODEL`] (`Â` has a
//! root on or outside the unit circle). Events are raised when a condition starts, not every
//! frame it lasts. With several channels the schema's bits are their OR, and each channel's
//! ill-conditioned and unstable bits are also published on their own, keyed by where its `θ̂`
//! starts in `params` (layout in [`ident_flags`]): one unexcited channel must not stop the
//! redesigns of a controller that uses another.
//!
//! Design decision: the channel's orders are chosen in the scenario, but [`Rls`] and
//! [`ArxRegressor`] are sized by a const generic (fixed-size nalgebra types, no heap per sample).
//! The channel holds one boxed `(ArxRegressor<N>, Rls<N>)` for the configured `N = na + nb`
//! (`1 ≤ N ≤` [`MAX_PARAMS`]), chosen at construction by a macro-generated enum. Rejected: one
//! `Rls<MAX_PARAMS>` with zero-padded regressors — the unused parameters would keep their initial
//! covariance, the condition estimate would read as ill-conditioned from the start, and the
//! trace bound would count them; and dynamically sized matrices, which would need their own
//! allocation-free update code next to the tested UD core.
//!
//! Why here, in `ident`: the channel is an identifier — [`Rls`], [`ArxRegressor`] and [`OffTrim`]
//! of this family composed, with the flags and events that say how well it identifies — and the
//! estimator node ([`crate::nodes::EstimatorNode`]) only carries its results on the estimate.
use super::{
    AdaptationStep, ArxConfig, ArxRegressor, BuildError, OffTrim, OffTrimConfig, Rls, RlsConfig,
    Status,
};
use crate::config::{Checks, ConfigError};
use crate::redesign::ArxModel;
use aeroloop_schemas::{estimate_flags, MAX_PARAMS, MAX_STATES, MAX_SURFACES};
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

pub mod ident_flags {
    //! The identification condition bits of `Estimate::estimate_flags` an identifying
    //! estimator sets (the schema's [`estimate_flags`](aeroloop_schemas::estimate_flags), under
    //! the names this module uses), and where each channel's own condition is published.
    //!
    //! Layout of `estimate_flags` with identification channels (bit 0 least significant):
    //!
    //! | bits   | meaning                                                                  |
    //! |--------|--------------------------------------------------------------------------|
    //! | 0–4    | the schema's bits, OR-ed over all channels ("any channel")               |
    //! | 8 + o  | [`ILL_CONDITIONED`] of the channel whose `θ̂` starts at `params[o]`       |
    //! | 16 + o | [`UNSTABLE_MODEL`] of the channel whose `θ̂` starts at `params[o]`        |
    //! | others | 0                                                                        |
    //!
    //! Why the channel is named by its parameter offset `o` rather than by its index: a
    //! consumer (the MIAC controller) already names its channel by `param_offset`, so it needs
    //! no second index that could disagree with it, and `o < MAX_PARAMS = 8` fits one byte for
    //! any number of channels (each has ≥ 1 parameter). Bits 0–4 keep the schema's meaning, so a
    //! reader that knows only the schema sees "some channel is ill-conditioned", and with one
    //! channel they are exactly that channel's flags. A reader that wants one channel's
    //! condition uses [`channel_ill_conditioned`], which falls back on the summary bit when the
    //! per-channel byte is empty (an estimator that publishes only the schema's bits:
    //! conservative, never permissive). `excitation` stays the smallest over the channels (the
    //! sample has no per-channel slot for it).
    pub use aeroloop_schemas::estimate_flags::{ILL_CONDITIONED, UNSTABLE_MODEL};
    use aeroloop_schemas::MAX_PARAMS;

    /// First bit of the per-channel [`ILL_CONDITIONED`] byte.
    pub const ILL_CONDITIONED_AT_SHIFT: u32 = 8;
    /// First bit of the per-channel [`UNSTABLE_MODEL`] byte.
    pub const UNSTABLE_MODEL_AT_SHIFT: u32 = 16;
    /// The per-channel [`ILL_CONDITIONED`] byte.
    pub const ILL_CONDITIONED_BY_CHANNEL: u32 = 0xff << ILL_CONDITIONED_AT_SHIFT;

    // One bit per possible parameter offset must fit the byte.
    const _: () = assert!(MAX_PARAMS <= 8);

    /// The bit saying the channel starting at `params[offset]` is ill-conditioned (0 for an
    /// offset beyond the estimate).
    #[must_use]
    pub const fn ill_conditioned_at(offset: usize) -> u32 {
        if offset < MAX_PARAMS {
            1 << (ILL_CONDITIONED_AT_SHIFT + offset as u32)
        } else {
            0
        }
    }

    /// The bit saying the channel starting at `params[offset]` has an unstable `Â` (0 for an
    /// offset beyond the estimate).
    #[must_use]
    pub const fn unstable_model_at(offset: usize) -> u32 {
        if offset < MAX_PARAMS {
            1 << (UNSTABLE_MODEL_AT_SHIFT + offset as u32)
        } else {
            0
        }
    }

    /// Whether the channel starting at `params[offset]` is ill-conditioned according to
    /// `flags`: its own bit when the estimator published per-channel bits, the "any channel"
    /// summary otherwise.
    #[must_use]
    pub const fn channel_ill_conditioned(flags: u32, offset: usize) -> bool {
        if flags & ILL_CONDITIONED_BY_CHANNEL != 0 {
            flags & ill_conditioned_at(offset) != 0
        } else {
            flags & ILL_CONDITIONED != 0
        }
    }
}

/// Event codes of identification and redesign (the schema's, under the names this module uses).
pub mod ident_events {
    pub use aeroloop_schemas::event_code::{
        MODEL_ILL_CONDITIONED as ILL_CONDITIONED, MODEL_UNSTABLE as UNSTABLE_MODEL,
        REDESIGN_REFUSED,
    };
}

/// Which lag-1 link feeds an identification channel's input `u`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IdentInput {
    /// The controller's command of the previous frame (`ActuatorCommand`): the model includes
    /// the actuator.
    #[default]
    Command,
    /// The actuator's surface position of the previous frame (`SurfacePositions`): the model is
    /// the airframe's alone.
    Surface,
}

fn default_true() -> bool {
    true
}

/// One SISO identification channel (`[[estimator.ident]]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct IdentChannelConfig {
    /// Sensors entry of the output `y`.
    pub output: usize,
    /// Where the input `u` comes from (default the command).
    #[serde(default)]
    pub input: IdentInput,
    /// Entry of the command or surface sample (default 0).
    #[serde(default)]
    pub input_index: usize,
    /// Order of `A` (past outputs).
    pub na: usize,
    /// Order of `B` (≥ 1).
    pub nb: usize,
    /// Delay `d` of `q⁻ᵈ B` in samples (default 0).
    #[serde(default)]
    pub delay: usize,
    /// The identifier: initial covariance, forgetting (default directional, μ = 0.99,
    /// ε = 0.001), trace bound, condition threshold.
    #[serde(default)]
    pub rls: RlsConfig,
    /// `θ̂(0)` (`na + nb` values; empty: zero).
    #[serde(default)]
    pub initial_theta: Vec<f64>,
    /// Trim of `y` (fixed, or slowly updated with a time constant); absent: `y` itself.
    #[serde(default)]
    pub output_trim: Option<OffTrimConfig>,
    /// Trim of `u`; absent: `u` itself.
    #[serde(default)]
    pub input_trim: Option<OffTrimConfig>,
    /// Check the identified `A` for stability every frame (flag and event); default true.
    #[serde(default = "default_true")]
    pub check_stability: bool,
}

impl IdentChannelConfig {
    /// Number of parameters `na + nb`.
    #[must_use]
    pub fn parameters(&self) -> usize {
        self.na + self.nb
    }

    fn arx(&self) -> ArxConfig {
        ArxConfig {
            na: self.na,
            nb: self.nb,
            delay: self.delay,
        }
    }

    /// Every problem of this channel's config.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if self.output >= MAX_STATES {
            c.fail(
                "output",
                &format!(
                    "entry {} is beyond a sensors sample's {MAX_STATES}",
                    self.output
                ),
            );
        }
        if self.input_index >= MAX_SURFACES {
            c.fail(
                "input_index",
                &format!(
                    "entry {} is beyond a command's {MAX_SURFACES}",
                    self.input_index
                ),
            );
        }
        let mut errors = c.finish();
        errors.extend(self.arx().validate());
        let n = self.parameters();
        if n > MAX_PARAMS {
            errors.push(ConfigError::new(
                "nb",
                format!("na + nb = {n} exceeds an estimate's {MAX_PARAMS} parameters"),
            ));
        }
        if self.na + self.nb + self.delay > crate::redesign::POLY_MAX_DEGREE {
            errors.push(ConfigError::new(
                "delay",
                format!(
                    "na + nb + delay = {} exceeds the polynomial degree {}",
                    self.na + self.nb + self.delay,
                    crate::redesign::POLY_MAX_DEGREE
                ),
            ));
        }
        errors.extend(self.rls.validate().into_iter().map(|e| e.within("rls")));
        let mut c = Checks::default();
        if !self.initial_theta.is_empty() && self.initial_theta.len() != n {
            c.fail(
                "initial_theta",
                &format!("has {} values; na + nb = {n}", self.initial_theta.len()),
            );
        }
        for (i, v) in self.initial_theta.iter().enumerate() {
            c.finite(&format!("initial_theta[{i}]"), *v);
        }
        if let Some(t) = &self.output_trim {
            c.nested("output_trim", t.validate());
        }
        if let Some(t) = &self.input_trim {
            c.nested("input_trim", t.validate());
        }
        errors.extend(c.finish());
        errors
    }
}

/// One boxed `(regressor, identifier)` pair per parameter count, so that the step path works on
/// fixed-size types whatever the configured orders.
macro_rules! sized_channels {
    ($($n:literal => $variant:ident),* $(,)?) => {
        #[derive(Debug, Clone, PartialEq)]
        enum Sized {
            $($variant(Box<(ArxRegressor<$n>, Rls<$n>)>),)*
        }

        impl Sized {
            fn new(arx: &ArxConfig, rls: &RlsConfig, theta0: &[f64]) -> Result<Self, BuildError> {
                match arx.parameters() {
                    $($n => {
                        let th = SVector::<f64, $n>::from_fn(|i, _| {
                            theta0.get(i).copied().unwrap_or(0.0)
                        });
                        Ok(Sized::$variant(Box::new((
                            ArxRegressor::new(arx)?,
                            Rls::new(rls)?.with_initial_theta(th),
                        ))))
                    })*
                    n => Err(BuildError::Dimension { structure: n, parameters: MAX_PARAMS }),
                }
            }

            fn push(&mut self, y: f64, u: f64) {
                match self {
                    $(Sized::$variant(b) => b.0.push(y, u),)*
                }
            }

            fn filled(&self) -> bool {
                match self {
                    $(Sized::$variant(b) => b.0.filled(),)*
                }
            }

            fn reset_regressor(&mut self) {
                match self {
                    $(Sized::$variant(b) => b.0.reset(),)*
                }
            }

            /// One RLS update with the current regressor and `y`; `θ̂` and the covariance
            /// diagonal are copied into `theta` and `variance`.
            fn update(&mut self, y: f64, theta: &mut [f64], variance: &mut [f64]) -> AdaptationStep {
                match self {
                    $(Sized::$variant(b) => {
                        let phi = b.0.regressor();
                        let s = b.1.step(&phi, y);
                        theta[..$n].copy_from_slice(b.1.theta().as_slice());
                        variance[..$n].copy_from_slice(b.1.covariance_diagonal().as_slice());
                        s
                    })*
                }
            }

            fn read(&self, theta: &mut [f64], variance: &mut [f64]) {
                match self {
                    $(Sized::$variant(b) => {
                        theta[..$n].copy_from_slice(b.1.theta().as_slice());
                        variance[..$n].copy_from_slice(b.1.covariance_diagonal().as_slice());
                    })*
                }
            }
        }
    };
}

sized_channels!(1 => P1, 2 => P2, 3 => P3, 4 => P4, 5 => P5, 6 => P6, 7 => P7, 8 => P8);

/// What one frame of an [`IdentChannel`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub struct ChannelStep {
    /// [`estimate_flags`] and [`ident_flags`] bits of this frame.
    pub flags: u32,
    /// `φᵀ F φ` of this frame's update (0 when there was none).
    pub excitation: f64,
    /// The RLS step, when an update was attempted.
    pub update: Option<AdaptationStep>,
    /// The refusal of a non-finite sample started this frame.
    pub rejected_started: bool,
    /// The ill-conditioned flag rose this frame.
    pub ill_conditioned_started: bool,
    /// The unstable-model flag rose this frame.
    pub unstable_started: bool,
}

/// A SISO ARX identification channel: off-trim, regressor and RLS (module docs).
///
/// Call contract: [`IdentChannel::new`] validates the config and starts at `θ̂(0)`,
/// `F = p0 I`. Each frame [`IdentChannel::step`]`(dt, y(t+1), u(t))` — `u` `None` while the input
/// link has released nothing — pushes the previous frame's output deviation with `u(t)` and
/// updates `θ̂` with `y(t+1)` once the regressor history is full; a non-finite `y` or `u` is
/// refused without touching `θ̂` or `F`. [`IdentChannel::theta`] and
/// [`IdentChannel::variance`] are the estimate and covariance diagonal after the step. No
/// allocation, no clock.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentChannel {
    config: IdentChannelConfig,
    core: Sized,
    y_trim: Option<OffTrim>,
    u_trim: Option<OffTrim>,
    /// The output deviation of the previous frame, `y(t)`.
    prev_y: Option<f64>,
    theta: [f64; MAX_PARAMS],
    variance: [f64; MAX_PARAMS],
    was_rejected: bool,
    was_ill: bool,
    was_unstable: bool,
}

fn channel_error(e: BuildError) -> Vec<ConfigError> {
    match e {
        BuildError::InvalidConfig(errors) => errors.errors,
        other => vec![ConfigError::new("nb", other.to_string())],
    }
}

impl IdentChannel {
    /// A channel, or every problem of `config` (keys relative to the channel).
    pub fn new(config: &IdentChannelConfig) -> Result<Self, Vec<ConfigError>> {
        let errors = config.validate();
        if !errors.is_empty() {
            return Err(errors);
        }
        let core =
            Sized::new(&config.arx(), &config.rls, &config.initial_theta).map_err(channel_error)?;
        let trim = |t: &Option<OffTrimConfig>, key: &str| -> Result<Option<OffTrim>, _> {
            t.as_ref()
                .map(|t| {
                    OffTrim::new(t).map_err(|e| {
                        channel_error(e)
                            .into_iter()
                            .map(|err| err.within(key))
                            .collect::<Vec<_>>()
                    })
                })
                .transpose()
        };
        let mut ch = IdentChannel {
            config: config.clone(),
            core,
            y_trim: trim(&config.output_trim, "output_trim")?,
            u_trim: trim(&config.input_trim, "input_trim")?,
            prev_y: None,
            theta: [0.0; MAX_PARAMS],
            variance: [0.0; MAX_PARAMS],
            was_rejected: false,
            was_ill: false,
            was_unstable: false,
        };
        ch.core.read(&mut ch.theta, &mut ch.variance);
        Ok(ch)
    }

    /// The channel's config.
    #[must_use]
    pub fn config(&self) -> &IdentChannelConfig {
        &self.config
    }

    /// `θ̂ = [a1 … a_na, b1 … b_nb]`.
    #[must_use]
    pub fn theta(&self) -> &[f64] {
        &self.theta[..self.config.parameters()]
    }

    /// The covariance diagonal `F_ii`.
    #[must_use]
    pub fn variance(&self) -> &[f64] {
        &self.variance[..self.config.parameters()]
    }

    /// Whether the identified `A(q⁻¹)` is stable (true for `na = 0`).
    #[must_use]
    pub fn model_is_stable(&self) -> bool {
        let (a, b) = self.theta().split_at(self.config.na);
        ArxModel::from_coefficients(a, b, self.config.delay).is_ok_and(|m| m.a().is_stable())
    }

    /// One frame: `y` is `y(t+1)`, `u` is `u(t)` (module docs), `dt` the frame period.
    pub fn step(&mut self, dt: f64, y: f64, u: Option<f64>) -> ChannelStep {
        let mut out = ChannelStep {
            flags: 0,
            excitation: 0.0,
            update: None,
            rejected_started: false,
            ill_conditioned_started: false,
            unstable_started: false,
        };
        if !y.is_finite() || u.is_some_and(|u| !u.is_finite()) {
            // Refused: the estimate stays, and the history restarts so that the samples on
            // either side of the gap are never taken for neighbours.
            self.core.reset_regressor();
            self.prev_y = None;
            out.flags |= estimate_flags::REJECTED | estimate_flags::UNEXCITED;
            out.rejected_started = !self.was_rejected;
            self.was_rejected = true;
            self.finish(&mut out);
            return out;
        }
        self.was_rejected = false;
        let dy = match self.y_trim.as_mut() {
            Some(t) => t.step(dt, y),
            None => y,
        };
        let du = u.map(|u| match self.u_trim.as_mut() {
            Some(t) => t.step(dt, u),
            None => u,
        });
        let mut updated = false;
        if let (Some(py), Some(du)) = (self.prev_y, du) {
            self.core.push(py, du);
            if self.core.filled() {
                let s = self.core.update(dy, &mut self.theta, &mut self.variance);
                match s.status {
                    Status::Updated => updated = true,
                    Status::DeadZone => {}
                    Status::RejectedNonFinite | Status::RejectedOverflow => {
                        out.flags |= estimate_flags::REJECTED;
                    }
                }
                if s.covariance_bounded {
                    out.flags |= estimate_flags::BOUNDED;
                }
                if s.ill_conditioned {
                    out.flags |= ident_flags::ILL_CONDITIONED;
                }
                if s.excitation.is_finite() {
                    out.excitation = s.excitation.max(0.0);
                }
                out.update = Some(s);
            }
        }
        if !updated {
            out.flags |= estimate_flags::UNEXCITED;
        }
        self.prev_y = Some(dy);
        self.finish(&mut out);
        out
    }

    /// The flags that do not depend on this frame's update, and the rising edges.
    fn finish(&mut self, out: &mut ChannelStep) {
        if out.update.is_none() && self.was_ill {
            // No update this frame: the condition of the data seen is unchanged.
            out.flags |= ident_flags::ILL_CONDITIONED;
        }
        let ill = out.flags & ident_flags::ILL_CONDITIONED != 0;
        out.ill_conditioned_started = ill && !self.was_ill;
        self.was_ill = ill;
        let unstable = self.config.check_stability && !self.model_is_stable();
        if unstable {
            out.flags |= ident_flags::UNSTABLE_MODEL;
        }
        out.unstable_started = unstable && !self.was_unstable;
        self.was_unstable = unstable;
    }
}
