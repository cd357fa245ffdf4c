//! Study 000's inner loop (reference model, PI + dynamic inversion, adaptive augmentation;
//! [`crate::adaptive::InnerLoopController`]) as the controller node, with the air data its
//! sigma-pi basis terms multiply by.
//!
//! The rates `x` and other states `z` are picked from the estimate by index (`rate_indices`,
//! `other_indices`), the pilot inputs come from a schedule.
use super::common::{
    estimate_states, node_event, norm, pick_states, publish_command, publish_telemetry, PilotInput,
};
use crate::adaptive::scalar::EpsilonSource;
use crate::adaptive::{BasisTerm, InnerLoopConfig, InnerLoopController, InnerLoopInputs};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use aeroloop_schemas::{
    event_code, severity, ControllerTelemetry, FrameTime, Inputs, NodeRole, Outputs, Sample,
    StepCore, MAX_STATES, MAX_SURFACES,
};
use serde::{Deserialize, Serialize};

/// The inner-loop controller node's config: the loop itself, which estimate entries are the
/// rates `x` and the other states `z`, and the pilot's inputs.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InnerLoopNodeConfig {
    /// The loop: reference model, baseline, augmentation.
    pub inner_loop: InnerLoopConfig,
    /// Estimate entries of the rates `x`, one per axis.
    pub rate_indices: Vec<usize>,
    /// Estimate entries of the other states `z` (as many as `A₁₂` has columns).
    #[serde(default)]
    pub other_indices: Vec<usize>,
    /// Pilot inputs.
    #[serde(default)]
    pub pilot: Vec<PilotInput>,
    /// Dynamic pressure for sigma-pi basis terms when `air_data` does not measure it (a
    /// constant).
    #[serde(default)]
    pub dynamic_pressure: f64,
    /// Where the sigma-pi terms' air data come from (study 001 Eqs. (86)–(88)); absent: `α = β = 0`
    /// and the constant `dynamic_pressure`.
    #[serde(default)]
    pub air_data: Option<AirDataIndices>,
    /// Where the slow surface's command takes ε from: its configured `epsilon`, or the
    /// estimator's ε̂ (`[estimator.epsilon]`, study 001 Eqs. (96)–(97)) when it publishes one.
    #[serde(default)]
    pub epsilon_source: EpsilonSource,
}

/// Estimate entries of the air data the sigma-pi basis terms multiply by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct AirDataIndices {
    /// Angle of attack `α`, rad.
    #[serde(default)]
    pub alpha_index: Option<usize>,
    /// Sideslip `β`, rad.
    #[serde(default)]
    pub beta_index: Option<usize>,
    /// True airspeed (ft/s) and altitude (ft): `q̄ = ½ ρ(h) V²` with the standard atmosphere of
    /// [`crate::f16::atmosphere`] (lbf/ft², the units of the F-16 plant's outputs). Both or
    /// neither.
    #[serde(default)]
    pub airspeed_index: Option<usize>,
    /// See `airspeed_index`.
    #[serde(default)]
    pub altitude_index: Option<usize>,
}

impl AirDataIndices {
    /// `(q̄, α, β)` from the estimate `values`, `q̄` defaulting to `dynamic_pressure`; `None`
    /// when an index is beyond `values`.
    fn read(&self, values: &[f64], dynamic_pressure: f64) -> Option<(f64, f64, f64)> {
        let get = |i: Option<usize>, default: f64| match i {
            None => Some(default),
            Some(i) => values.get(i).copied(),
        };
        let alpha = get(self.alpha_index, 0.0)?;
        let beta = get(self.beta_index, 0.0)?;
        let qbar = match (self.airspeed_index, self.altitude_index) {
            (Some(v), Some(h)) => {
                let (v, h) = (*values.get(v)?, *values.get(h)?);
                crate::f16::atmosphere::air_data(v, h).qbar_psf
            }
            _ => dynamic_pressure,
        };
        Some((qbar, alpha, beta))
    }
}

impl InnerLoopNodeConfig {
    /// Every problem of this config.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.nested("inner_loop", self.inner_loop.validate());
        let axes = self.inner_loop.reference.axes.len();
        if self.rate_indices.len() != axes {
            c.fail(
                "rate_indices",
                &format!(
                    "has {} entries, the reference model {axes} axes",
                    self.rate_indices.len()
                ),
            );
        }
        for (i, idx) in self
            .rate_indices
            .iter()
            .chain(&self.other_indices)
            .enumerate()
        {
            if *idx >= MAX_STATES {
                c.fail(
                    if i < self.rate_indices.len() {
                        "rate_indices"
                    } else {
                        "other_indices"
                    },
                    &format!("index {idx} is beyond an estimate's {MAX_STATES} entries"),
                );
            }
        }
        let uses_sigma_pi = self.inner_loop.augmentation.as_ref().is_some_and(|aug| {
            aug.basis.terms.iter().any(|t| {
                matches!(
                    t,
                    BasisTerm::SigmaPiState | BasisTerm::SigmaPiAero | BasisTerm::SigmaPiCommands
                )
            })
        });
        let measured_qbar = self
            .air_data
            .is_some_and(|a| a.airspeed_index.is_some() && a.altitude_index.is_some());
        if uses_sigma_pi && !measured_qbar {
            c.finite_and(
                "dynamic_pressure",
                self.dynamic_pressure,
                self.dynamic_pressure > 0.0,
                "must be > 0 for the sigma-pi basis terms when air_data does not measure q̄",
            );
        } else {
            c.finite("dynamic_pressure", self.dynamic_pressure);
        }
        if let Some(a) = &self.air_data {
            for (key, idx) in [
                ("air_data.alpha_index", a.alpha_index),
                ("air_data.beta_index", a.beta_index),
                ("air_data.airspeed_index", a.airspeed_index),
                ("air_data.altitude_index", a.altitude_index),
            ] {
                if let Some(i) = idx.filter(|i| *i >= MAX_STATES) {
                    c.fail(
                        key,
                        &format!("index {i} is beyond an estimate's {MAX_STATES} entries"),
                    );
                }
            }
            if a.airspeed_index.is_some() != a.altitude_index.is_some() {
                c.fail(
                    "air_data",
                    "airspeed_index and altitude_index give the dynamic pressure together: set both or neither",
                );
            }
        }
        if self.epsilon_source == EpsilonSource::Estimator && self.inner_loop.slow_surface.is_none()
        {
            c.fail(
                "epsilon_source",
                "\"estimator\" feeds the slow surface's command: configure inner_loop.slow_surface",
            );
        }
        PilotInput::check_schedule(&mut c, "pilot", &self.pilot, axes, |axis| {
            format!("axis {axis} does not exist (the reference model has {axes})")
        });
        c.finish()
    }
}

/// Study 000's inner loop as the controller node: estimate in (rates and other states picked by
/// index), surface commands and telemetry out.
///
/// Contract: runs at the loop's `period_s` (the controller's rate group must match; checked by the
/// scenario). No estimate yet: no output. Telemetry carries the rate reference `x_m`, the rate error
/// `e = x_m − x`, the pilot inputs as `r`, ‖Θ‖ and ‖u_ad‖. Adaptation switching off on divergence
/// raises [`event_code::ADAPTATION_OFF`] once; a non-finite command is withheld with an event.
#[derive(Debug, Clone)]
pub struct InnerLoopNode {
    core: InnerLoopController,
    config: InnerLoopNodeConfig,
    was_active: bool,
}

impl InnerLoopNode {
    /// A controller node, or every problem of `config`.
    pub fn new(config: &InnerLoopNodeConfig) -> Result<Self, InvalidConfig> {
        into_result(config.validate())?;
        Ok(InnerLoopNode {
            core: InnerLoopController::new(&config.inner_loop)?,
            config: config.clone(),
            was_active: false,
        })
    }

    /// The controller core it steps (for `aeroloop design`, which shows what it was built with).
    #[must_use]
    pub fn core(&self) -> &InnerLoopController {
        &self.core
    }
}

impl StepCore for InnerLoopNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let (mut x, mut z, mut delta) = ([0.0; MAX_STATES], [0.0; MAX_STATES], [0.0; MAX_STATES]);
        let (nx, nz) = (
            self.config.rate_indices.len(),
            self.config.other_indices.len(),
        );
        let Some(est) = estimate_states(inputs, &self.config.rate_indices, &mut x, outputs) else {
            return;
        };
        let values = est.values();
        if !pick_states(values, &self.config.other_indices, &mut z, outputs) {
            return;
        }
        PilotInput::sum_into(&self.config.pilot, time.t, &mut delta);
        let (dynamic_pressure, alpha, beta) = match &self.config.air_data {
            None => (self.config.dynamic_pressure, 0.0, 0.0),
            Some(a) => match a.read(values, self.config.dynamic_pressure) {
                Some(air) => air,
                None => {
                    outputs.events.push(node_event(
                        NodeRole::Controller,
                        severity::WARNING,
                        event_code::INPUT_REJECTED,
                        values.len() as f64,
                        "estimate too short for air data",
                    ));
                    return;
                }
            },
        };
        let step_inputs = InnerLoopInputs {
            delta: &delta[..nx],
            x: &x[..nx],
            z: &z[..nz],
            dynamic_pressure,
            alpha,
            beta,
        };
        if self.config.epsilon_source == EpsilonSource::Estimator {
            // ε̂ of study 001's actuator estimator; a missing or non-positive one keeps the last.
            if let Some(&eps) = est.parameters().first() {
                let _ = self.core.set_slow_surface_epsilon(eps);
            }
        }
        let Ok(out) = self.core.step(time.t, &step_inputs) else {
            return;
        };
        let Some(weight_norm) = publish_command(
            outputs,
            self.core.command(),
            out.command_finite,
            out.adaptation,
            &mut self.was_active,
            "inner loop u_c non-finite",
        ) else {
            return;
        };
        let mut tel = ControllerTelemetry::blank(NodeRole::Controller);
        let n = nx.min(MAX_STATES);
        let x_m = self.core.reference_rate();
        let e = self.core.error();
        tel.len = n as u32;
        for i in 0..n {
            tel.x_m[i] = x_m.get(i).copied().unwrap_or(0.0);
            // `error()` is [∫(x_m − x); x_m − x]: the rate error is the second half.
            tel.e[i] = e.get(n + i).copied().unwrap_or(0.0);
        }
        let nr = nx.min(MAX_SURFACES);
        publish_telemetry(
            outputs,
            tel,
            &delta[..nr],
            weight_norm,
            norm(self.core.u_ad()),
            self.was_active,
        );
    }

    /// The backup law: the baseline, adaptation off for good.
    fn fall_back(&mut self) -> bool {
        self.core.switch_off_adaptation();
        true
    }

    fn save_state(&self, out: &mut [f64]) -> Option<usize> {
        self.core.save_state(out)
    }

    fn warm_start(&mut self, values: &[f64]) -> bool {
        self.core.warm_start(values)
    }
}
