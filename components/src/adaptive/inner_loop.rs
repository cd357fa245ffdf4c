//! Study 000's inner loop assembled: second-order reference model → PI + dynamic inversion with
//! pseudo-inverse allocation → optional adaptive augmentation `u_ad = Θᵀ Φ` (Fig. 1, Eqs.
//! (19)–(31)).
//!
//! Why one core: the pieces must be called in a fixed order within a step (the reference
//! sample, the basis, `u_ad` from the weights before their update, the inversion, the weight
//! update with the error of this step), and the error dynamics the law is designed on follow from
//! the baseline's gains (Eqs. (25)–(27), [`ErrorDynamics::pi_rate_loop`]). Writing that order
//! once here keeps every scenario from wiring it differently. Other baselines
//! ([`super::LqrIntegral`], [`super::StateFeedback`]) compose with [`AdaptiveLaw`] the same way.
use super::baseline::{PiDynamicInversion, PiDynamicInversionConfig};
use super::basis::{Basis, BasisConfig, BasisInputs, PlantDimensions};
use super::common::AdaptiveStatus;
use super::law::{
    AdaptiveLaw, AdaptiveLawConfig, AdaptiveLawError, ErrorDynamics, ErrorPropagation,
};
use super::reference::{SecondOrderReferenceConfig, SecondOrderReferenceModel};
use super::slow_surface::{SlowSurface, SlowSurfaceConfig};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, LengthMismatch};
use serde::{Deserialize, Serialize};

/// The adaptive augmentation: a law and its basis.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AugmentationConfig {
    /// The law, `Γ`, `Q` and the safeguards.
    pub law: AdaptiveLawConfig,
    /// The basis `Φ`.
    pub basis: BasisConfig,
}

/// Study 000's inner loop.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InnerLoopConfig {
    /// The controller period `T`, s (> 0): models are discretised and laws integrated at it.
    pub period_s: f64,
    /// The handling-qualities model, one axis per rate.
    pub reference: SecondOrderReferenceConfig,
    /// The PI + dynamic-inversion baseline.
    pub baseline: PiDynamicInversionConfig,
    /// The adaptive augmentation; absent: the baseline alone.
    #[serde(default)]
    pub augmentation: Option<AugmentationConfig>,
    /// Study 001's singular-perturbation command for a slow surface (its row of the command, and
    /// the law designed on where the weight error then enters); absent: dynamic inversion of
    /// every surface.
    #[serde(default)]
    pub slow_surface: Option<SlowSurfaceConfig>,
}

impl InnerLoopConfig {
    /// The dimensions the basis sees: `x` (axes), `z`, `u` (surfaces), `r` (pilot inputs, one per
    /// axis).
    #[must_use]
    pub fn dimensions(&self) -> PlantDimensions {
        let k = self.baseline.axes();
        PlantDimensions {
            states: k,
            other_states: self.baseline.other_states(),
            commands: self.baseline.surfaces(),
            references: k,
        }
    }

    /// The error dynamics the law is designed on: [`ErrorDynamics::pi_rate_loop`] of the gains,
    /// with `B = [0; G]` when a surface is slow ([`SlowSurfaceConfig`]); and the slow surface's
    /// command. `Err((key, why))` when the slow surface's command is not defined.
    fn law_dynamics(
        &self,
        baseline: &PiDynamicInversion,
    ) -> Result<(ErrorDynamics, Option<SlowSurface>), (String, String)> {
        let pi = ErrorDynamics::pi_rate_loop(baseline.k_p(), baseline.k_i());
        let Some(slow) = &self.slow_surface else {
            return Ok((pi, None));
        };
        let within = |(key, why): (String, String)| (format!("slow_surface.{key}"), why);
        let parts = slow
            .parts(
                baseline.a11(),
                baseline.a12(),
                baseline.allocation().matrix(),
            )
            .map_err(within)?;
        let k = baseline.axes();
        let mut b = nalgebra::DMatrix::zeros(2 * k, k);
        b.view_mut((k, 0), (k, k)).copy_from(&parts.g);
        let surface = SlowSurface::new(slow, parts, baseline.other_states(), self.period_s);
        Ok((ErrorDynamics::new(pi.a_m, b), Some(surface)))
    }

    /// Every problem of this config (empty when valid), keys dotted from this table
    /// (`reference.axes[0].zeta`, `baseline.b1`, `augmentation.law.gamma`,
    /// `augmentation.basis.terms[2]`...): each part's own checks, plus the reference model having
    /// one axis per baseline axis and the basis, `Γ`, `Q`, `Θ₀` fitting the plant's dimensions.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("period_s", self.period_s);
        c.nested("reference", self.reference.validate());
        let baseline_errors = self.baseline.validate();
        let baseline_ok = baseline_errors.is_empty();
        c.nested("baseline", baseline_errors);
        let k = self.baseline.axes();
        if baseline_ok && self.reference.axes.len() != k {
            c.fail(
                "reference.axes",
                &format!(
                    "must have one axis per baseline axis ({k}), got {}",
                    self.reference.axes.len()
                ),
            );
        }
        let slow_errors = self
            .slow_surface
            .as_ref()
            .map_or_else(Vec::new, SlowSurfaceConfig::validate);
        let slow_ok = slow_errors.is_empty();
        c.nested("slow_surface", slow_errors);
        // The baseline as built (validated above), for the slow surface's parts.
        let built = (baseline_ok && self.period_s > 0.0)
            .then(|| PiDynamicInversion::new(&self.baseline, self.period_s).ok())
            .flatten();
        // The law's error dynamics; none while the baseline or the slow surface is invalid
        // (their own errors are reported above).
        let dynamics = match built
            .as_ref()
            .filter(|_| slow_ok)
            .map(|b| self.law_dynamics(b))
        {
            Some(Ok((d, _))) => Some(d),
            Some(Err((key, why))) => {
                c.fail(&key, &why);
                None
            }
            None => None,
        };
        if let Some(aug) = &self.augmentation {
            if baseline_ok {
                let dims = self.dimensions();
                let basis_errors = aug.basis.validate_for(dims);
                let n = aug.basis.len_for(dims);
                if basis_errors.is_empty() {
                    let law_errors = aug.law.validate_for(n, 2 * k, k);
                    if let Some(dynamics) = dynamics.as_ref().filter(|_| law_errors.is_empty()) {
                        c.nested(
                            "augmentation.law",
                            aug.law.validate_discretisation(
                                dynamics,
                                self.period_s,
                                ErrorPropagation::Euler,
                            ),
                        );
                    }
                    c.nested("augmentation.law", law_errors);
                } else {
                    c.nested("augmentation.law", aug.law.validate());
                }
                c.nested("augmentation.basis", basis_errors);
            } else {
                c.nested("augmentation.law", aug.law.validate());
            }
        }
        c.finish()
    }
}

/// The signals of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnerLoopInputs<'a> {
    /// Pilot inputs `δ` (one per axis).
    pub delta: &'a [f64],
    /// Measured rates `x` (one per axis).
    pub x: &'a [f64],
    /// Other states `z` (as many as `A₁₂` has columns).
    pub z: &'a [f64],
    /// Dynamic pressure `q̄` (for sigma-pi terms; any value otherwise).
    pub dynamic_pressure: f64,
    /// Angle of attack `α`, rad (for sigma-pi terms).
    pub alpha: f64,
    /// Sideslip `β`, rad (for sigma-pi terms).
    pub beta: f64,
}

/// What one step produced (the commands are read with [`InnerLoopController::command`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InnerLoopOutput {
    /// The augmentation's status; `None` without augmentation.
    pub adaptation: Option<AdaptiveStatus>,
    /// Whether every surface command is finite (a non-finite measurement gives a non-finite
    /// command, which the caller must not forward).
    pub command_finite: bool,
}

#[derive(Debug, Clone, PartialEq)]
struct Augmentation {
    law: AdaptiveLaw,
    basis: Basis,
    phi: Vec<f64>,
}

/// Study 000's inner loop (Fig. 1): reference model, PI/DI with allocation, optional law.
///
/// Call contract:
/// - [`InnerLoopController::new`] validates the whole config ([`InnerLoopConfig::validate`]),
///   builds the parts (the law on [`ErrorDynamics::pi_rate_loop`] of the baseline's gains) and
///   preallocates; the model is at rest, the integral zero, `Θ = Θ₀`, the previous command zero.
/// - [`InnerLoopController::step`]`(t, inputs)` for `[t, t + T]`: takes the reference sample at
///   `t` (`x_m`, `ẋ_m`), evaluates `Φ` (with the previous step's command), gets `u_ad = Θᵀ Φ`
///   and advances `Θ` with `e = [∫(x_m − x); x_m − x]`, writes `u_c` by dynamic inversion with
///   `u_ad` subtracted ([`InnerLoopController::command`]), advances the integral and the model.
///   No allocation, no clock.
/// - [`InnerLoopController::reset`] returns to the state after `new`.
#[derive(Debug, Clone, PartialEq)]
pub struct InnerLoopController {
    reference: SecondOrderReferenceModel,
    baseline: PiDynamicInversion,
    augmentation: Option<Augmentation>,
    slow_surface: Option<SlowSurface>,
    dynamics: ErrorDynamics,
    xdot_d: Vec<f64>,
    x_m: Vec<f64>,
    xdot_m: Vec<f64>,
    e: Vec<f64>,
    zero_u_ad: Vec<f64>,
    u_c: Vec<f64>,
    u_prev: Vec<f64>,
}

impl InnerLoopController {
    /// The loop, or every problem of `config`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key (an error of the law's construction that validation
    /// did not foresee is reported under `augmentation.law`).
    pub fn new(config: &InnerLoopConfig) -> Result<Self, InvalidConfig> {
        into_result(config.validate())?;
        let t = config.period_s;
        let within = |parent: &str| {
            let parent = parent.to_owned();
            move |e: InvalidConfig| InvalidConfig {
                errors: e.errors.into_iter().map(|x| x.within(&parent)).collect(),
            }
        };
        let reference =
            SecondOrderReferenceModel::new(&config.reference, t).map_err(within("reference"))?;
        let baseline = PiDynamicInversion::new(&config.baseline, t).map_err(within("baseline"))?;
        let k = baseline.axes();
        let (dynamics, slow_surface) =
            config
                .law_dynamics(&baseline)
                .map_err(|(key, why)| InvalidConfig {
                    errors: vec![ConfigError::new(key, why)],
                })?;
        let augmentation = match &config.augmentation {
            None => None,
            Some(aug) => {
                let basis = Basis::new(&aug.basis, config.dimensions())
                    .map_err(within("augmentation.basis"))?;
                let law =
                    AdaptiveLaw::new(&aug.law, &dynamics, basis.len(), t).map_err(|e| match e {
                        AdaptiveLawError::Config(c) => within("augmentation.law")(c),
                        other => InvalidConfig {
                            errors: vec![ConfigError::new("augmentation.law", other.to_string())],
                        },
                    })?;
                Some(Augmentation {
                    phi: vec![0.0; basis.len()],
                    law,
                    basis,
                })
            }
        };
        let m = baseline.surfaces();
        Ok(InnerLoopController {
            reference,
            baseline,
            augmentation,
            slow_surface,
            dynamics,
            xdot_d: vec![0.0; k],
            x_m: vec![0.0; k],
            xdot_m: vec![0.0; k],
            e: vec![0.0; 2 * k],
            zero_u_ad: vec![0.0; k],
            u_c: vec![0.0; m],
            u_prev: vec![0.0; m],
        })
    }

    /// One step (see the call contract). No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] on a signal of the wrong length, checked before anything changes.
    pub fn step(
        &mut self,
        t: f64,
        inputs: &InnerLoopInputs<'_>,
    ) -> Result<InnerLoopOutput, LengthMismatch> {
        let k = self.baseline.axes();
        check_len("delta", k, inputs.delta.len())?;
        check_len("x", k, inputs.x.len())?;
        check_len("z", self.baseline.other_states(), inputs.z.len())?;
        let sample = self.reference.step(inputs.delta)?;
        self.x_m.copy_from_slice(sample.rate);
        self.xdot_m.copy_from_slice(sample.acceleration);
        self.baseline
            .tracking_error(inputs.x, &self.x_m, &mut self.e)?;
        let mut adaptation = None;
        if let Some(aug) = &mut self.augmentation {
            let basis_inputs = BasisInputs {
                x: inputs.x,
                z: inputs.z,
                u: &self.u_prev,
                r: inputs.delta,
                dynamic_pressure: inputs.dynamic_pressure,
                alpha: inputs.alpha,
                beta: inputs.beta,
            };
            aug.basis.evaluate(&basis_inputs, &mut aug.phi)?;
            adaptation = Some(aug.law.step(t, &self.e, &aug.phi)?);
        }
        let u_ad = match &self.augmentation {
            Some(aug) => aug.law.u_ad(),
            None => &self.zero_u_ad,
        };
        // The slow surface's command needs ẋ_d with this step's integral, before it advances.
        let slow_command = match &mut self.slow_surface {
            Some(slow) => {
                self.baseline.desired_rate_derivative(
                    inputs.x,
                    &self.x_m,
                    &self.xdot_m,
                    &mut self.xdot_d,
                );
                // Computed every step (ż needs the previous z), flown once engaged.
                let u = slow.command(inputs.x, inputs.z, &self.xdot_d, u_ad);
                slow.engaged(t).then_some((slow.surface(), u))
            }
            None => None,
        };
        self.baseline.step(
            inputs.x,
            inputs.z,
            &self.x_m,
            &self.xdot_m,
            u_ad,
            &mut self.u_c,
        )?;
        if let Some((j, u)) = slow_command {
            self.u_c[j] = u;
        }
        self.u_prev.copy_from_slice(&self.u_c);
        Ok(InnerLoopOutput {
            adaptation,
            command_finite: self.u_c.iter().all(|v| v.is_finite()),
        })
    }

    /// The surface commands `u_c` of the last step.
    #[must_use]
    pub fn command(&self) -> &[f64] {
        &self.u_c
    }

    /// The reference rates `x_m` used by the last step.
    #[must_use]
    pub fn reference_rate(&self) -> &[f64] {
        &self.x_m
    }

    /// The error `e = [∫(x_m − x); x_m − x]` of the last step.
    #[must_use]
    pub fn error(&self) -> &[f64] {
        &self.e
    }

    /// The adaptive command `u_ad` of the last step (zeros without augmentation).
    #[must_use]
    pub fn u_ad(&self) -> &[f64] {
        match &self.augmentation {
            Some(aug) => aug.law.u_ad(),
            None => &self.zero_u_ad,
        }
    }

    /// The reference model, as discretised for the loop's period.
    #[must_use]
    pub fn reference(&self) -> &SecondOrderReferenceModel {
        &self.reference
    }

    /// The baseline (its pseudo-control, gains, allocation).
    #[must_use]
    pub fn baseline(&self) -> &PiDynamicInversion {
        &self.baseline
    }

    /// The error dynamics the law is designed on (`B = [0; I]`, or `[0; G]` with a slow surface).
    #[must_use]
    pub fn error_dynamics(&self) -> &ErrorDynamics {
        &self.dynamics
    }

    /// The slow surface's command, when configured.
    #[must_use]
    pub fn slow_surface(&self) -> Option<&SlowSurface> {
        self.slow_surface.as_ref()
    }

    /// Gives the slow surface's command an estimate ε̂ ([`SlowSurface::set_epsilon`]); whether
    /// it was taken (false without a slow surface).
    pub fn set_slow_surface_epsilon(&mut self, epsilon: f64) -> bool {
        self.slow_surface
            .as_mut()
            .is_some_and(|s| s.set_epsilon(epsilon))
    }

    /// The adaptive law, when configured.
    #[must_use]
    pub fn law(&self) -> Option<&AdaptiveLaw> {
        self.augmentation.as_ref().map(|a| &a.law)
    }

    /// The number of basis functions (0 without augmentation).
    #[must_use]
    pub fn basis_len(&self) -> usize {
        self.augmentation.as_ref().map_or(0, |a| a.basis.len())
    }

    /// What the adaptive law has learned ([`AdaptiveLaw::save`]); `None` without an
    /// augmentation (nothing is learned) or when `out` is too short. The reference model and
    /// the baseline's integrators are not part of it: a successor starts them as any start does,
    /// from the measurements it then has, which a state saved frames before would contradict.
    pub fn save_state(&self, out: &mut [f64]) -> Option<usize> {
        self.augmentation.as_ref()?.law.save(out)
    }

    /// Takes up what [`Self::save_state`] wrote ([`AdaptiveLaw::restore`]); whether it did.
    pub fn warm_start(&mut self, state: &[f64]) -> bool {
        self.augmentation
            .as_mut()
            .is_some_and(|aug| aug.law.restore(state))
    }

    /// Adaptation off for good: the baseline alone flies (the backup law of a restarted
    /// controller); without an augmentation it already does.
    pub fn switch_off_adaptation(&mut self) {
        if let Some(aug) = &mut self.augmentation {
            aug.law.switch_off();
        }
    }

    /// Back to the state after `new`.
    pub fn reset(&mut self) {
        self.reference.reset();
        self.baseline.reset();
        if let Some(aug) = &mut self.augmentation {
            aug.law.reset();
        }
        if let Some(slow) = &mut self.slow_surface {
            slow.reset();
        }
        self.u_prev.fill(0.0);
        self.u_c.fill(0.0);
    }
}
