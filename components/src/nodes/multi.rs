//! Node adapters for multi-axis loops: a linear state-space plant, a surface set of actuators and
//! study 000's inner loop (reference model, PI + dynamic inversion, adaptive augmentation).
//!
//! Same time convention as the scalar nodes: a step at `time.t` with period `time.dt` covers
//! `[t − dt, t]`; a node's first step integrates nothing and outputs its initial state. Which
//! sample entries mean what is fixed by the configs (the plant's output names, the controller's
//! `rate_indices`/`other_indices`), not by the runtime.
use super::node_event;
use crate::actuators::{SurfaceSet, SurfaceSetConfig};
use crate::adaptive::{
    AdaptiveStatus, BasisTerm, InnerLoopConfig, InnerLoopController, InnerLoopInputs,
};
use crate::config::{Checks, ConfigError, InvalidConfig};
use crate::linear::{LinearPlant, LinearPlantConfig};
use crate::sensors::{SensorSet, SensorSetConfig};
use aeroloop_schemas::{
    event_code, severity, ActuatorCommand, ControllerTelemetry, FrameTime, Inputs, NodeRole,
    Outputs, Sample, Sensors, StepCore, SurfacePositions, MAX_STATES, MAX_SURFACES,
};
use serde::{Deserialize, Serialize};

/// The end of a step every augmented controller node shares: a non-finite command is withheld
/// with an [`event_code::OUTPUT_NON_FINITE`] event (`non_finite_text`); adaptation tripping off
/// raises [`event_code::ADAPTATION_OFF`]; `was_active` follows the law; the command is
/// published. Returns the weight norm for the telemetry (0 without augmentation), or `None` when
/// no command was published.
pub(crate) fn publish_command(
    outputs: &mut Outputs,
    command: &[f64],
    finite: bool,
    adaptation: Option<AdaptiveStatus>,
    was_active: &mut bool,
    non_finite_text: &str,
) -> Option<f64> {
    if !finite {
        outputs.events.push(node_event(
            NodeRole::Controller,
            severity::ERROR,
            event_code::OUTPUT_NON_FINITE,
            0.0,
            non_finite_text,
        ));
        return None;
    }
    let mut weight_norm = 0.0;
    if let Some(a) = adaptation {
        weight_norm = a.weight_norm;
        if a.diverged {
            outputs.events.push(node_event(
                NodeRole::Controller,
                severity::WARNING,
                event_code::ADAPTATION_OFF,
                a.weight_norm,
                "adaptation off: divergence",
            ));
        }
        *was_active = a.active;
    }
    let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
    cmd.set(command).ok()?;
    outputs.command = Some(cmd);
    Some(weight_norm)
}

/// The linear plant as a node: surface positions in (one per plant input, in order), outputs
/// `y = C x + D u` out as sensors.
///
/// Contract: before the first surface sample the inputs are zero. The first step outputs `y(x0)`;
/// every later step integrates `[t − dt, t]` with the surfaces held, then outputs `y(t)`. A surface
/// sample of the wrong length is not used (an event is raised; the last inputs are held).
#[derive(Debug, Clone)]
pub struct LinearPlantNode {
    core: LinearPlant,
    u: [f64; MAX_SURFACES],
    started: bool,
    sensors: Option<SensorSet>,
}

impl LinearPlantNode {
    /// A plant node, or every problem of `config` (including more outputs than a sensor sample
    /// holds).
    pub fn new(config: &LinearPlantConfig) -> Result<Self, InvalidConfig> {
        let core = LinearPlant::new(config)?;
        if core.n_outputs() > MAX_STATES || core.n_inputs() > MAX_SURFACES {
            return Err(InvalidConfig {
                errors: vec![ConfigError::new(
                    "c",
                    format!(
                        "{} outputs and {} inputs exceed the samples' {MAX_STATES} and {MAX_SURFACES}",
                        core.n_outputs(),
                        core.n_inputs()
                    ),
                )],
            });
        }
        Ok(LinearPlantNode {
            core,
            u: [0.0; MAX_SURFACES],
            started: false,
            sensors: None,
        })
    }

    /// Measures the outputs through `config`'s sensors (noise, bias, quantisation, delay, faults)
    /// instead of publishing them exactly; every problem of `config` against the plant's output
    /// names otherwise.
    pub fn with_sensors(mut self, config: &SensorSetConfig) -> Result<Self, InvalidConfig> {
        self.sensors = Some(SensorSet::new(config, self.core.output_names())?);
        Ok(self)
    }
}

/// Publishes `y`, through the sensor set when there is one, as the plant's sensors sample.
pub(crate) fn publish_measured(
    sensors: &mut Option<SensorSet>,
    t: f64,
    y: &[f64],
    outputs: &mut Outputs,
) {
    let mut s = Sensors::blank(NodeRole::Plant);
    let ok = match sensors {
        Some(set) => {
            let mut m = [0.0; MAX_STATES];
            let n = set.len().min(MAX_STATES);
            set.step(t, y, &mut m[..n]).is_ok() && s.set(&m[..n]).is_ok()
        }
        None => s.set(y).is_ok(),
    };
    if ok {
        outputs.sensors = Some(s);
    }
}

impl StepCore for LinearPlantNode {
    fn role(&self) -> NodeRole {
        NodeRole::Plant
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let m = self.core.n_inputs();
        if let Some(s) = inputs.surfaces.as_ref() {
            if s.effective_values().len() == m {
                self.u[..m].copy_from_slice(s.effective_values());
            } else {
                outputs.events.push(node_event(
                    NodeRole::Plant,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    s.effective_values().len() as f64,
                    "surfaces: wrong length",
                ));
            }
        }
        if self.started {
            if self
                .core
                .step(&self.u[..m], time.t - time.dt, time.dt)
                .is_err()
            {
                return;
            }
        } else {
            self.started = true;
        }
        let mut y = [0.0; MAX_STATES];
        let p = self.core.n_outputs();
        if self.core.output(&self.u[..m], &mut y[..p]).is_err() {
            return;
        }
        publish_measured(&mut self.sensors, time.t, &y[..p], outputs);
    }
}

/// A surface set as the actuator node: virtual commands in, real surface deflections and rates
/// out, with position/rate saturation flags (bit i: surface i limited this frame).
///
/// Each surface publishes its position and rate (what an actuator position sensor measures) and,
/// apart, the deflection the plant sees, `effectiveness · position`: a loss of effectiveness (a
/// damaged surface that moves but produces less force) reaches every plant this way, whatever
/// its model; with effectiveness 1 the two are equal.
///
/// Contract: built for one frame period; the first step outputs the initial positions; every later
/// step advances `[t − dt, t]` with the command held from before (zero at first), outputs, then
/// latches the command released this frame. A command of the wrong length is not used (event).
#[derive(Debug, Clone)]
pub struct SurfaceSetNode {
    core: SurfaceSet,
    v: [f64; MAX_SURFACES],
    n_virtual: usize,
    started: bool,
}

impl SurfaceSetNode {
    /// A surface-set node stepping every `period_s`, or every problem of `config`.
    pub fn new(config: &SurfaceSetConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let core = SurfaceSet::new(config, period_s)?;
        Ok(SurfaceSetNode {
            core,
            v: [0.0; MAX_SURFACES],
            n_virtual: config.virtual_controls.len(),
            started: false,
        })
    }
}

impl StepCore for SurfaceSetNode {
    fn role(&self) -> NodeRole {
        NodeRole::Actuator
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let n = self.core.len();
        let mut u = [0.0; MAX_SURFACES];
        let mut rate = [0.0; MAX_SURFACES];
        let mut effective = [0.0; MAX_SURFACES];
        let mut saturated = 0u32;
        if self.started {
            match self
                .core
                .step(&self.v[..self.n_virtual], time.t - time.dt, time.dt)
            {
                Ok(out) => {
                    for (i, s) in out.surfaces().iter().enumerate() {
                        u[i] = s.position;
                        rate[i] = s.rate;
                        // What the plant sees: a loss of effectiveness scales the deflection.
                        effective[i] = s.effective;
                        if s.position_saturated || s.rate_saturated {
                            saturated |= 1 << i;
                        }
                    }
                }
                Err(_) => return,
            }
        } else {
            self.started = true;
            for i in 0..n {
                if let Some(s) = self.core.surface(i) {
                    u[i] = s.position();
                    effective[i] = s.effectiveness_at(time.t) * s.position();
                }
            }
        }
        if let Some(c) = inputs.command.as_ref() {
            if c.values().len() == self.n_virtual {
                self.v[..self.n_virtual].copy_from_slice(c.values());
            } else {
                outputs.events.push(node_event(
                    NodeRole::Actuator,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    c.values().len() as f64,
                    "command: wrong length",
                ));
            }
        }
        let mut s = SurfacePositions::blank(NodeRole::Actuator);
        if s.set_with_effective(&u[..n], &rate[..n], &effective[..n])
            .is_ok()
        {
            s.saturated = saturated;
            outputs.surfaces = Some(s);
        }
    }
}

/// A pilot input on one axis: a step or a doublet (`+amplitude` then `−amplitude`, each for
/// `duration_s`), starting at `start_s`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PilotInput {
    /// The axis (index into the reference model's axes).
    pub axis: usize,
    /// `step` or `doublet`.
    pub kind: PilotShape,
    /// Amplitude, in the reference model's input units.
    pub amplitude: f64,
    /// Start time, s.
    pub start_s: f64,
    /// Duration of a step (0: held to the end) or of each half of a doublet, s.
    #[serde(default)]
    pub duration_s: f64,
}

/// The shape of a [`PilotInput`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PilotShape {
    /// A step (held for `duration_s`, or to the end when 0).
    Step,
    /// A doublet.
    Doublet,
}

impl PilotInput {
    /// Checks the schedule `key = [...]`: each entry's axis below `axes` (otherwise the reason
    /// `axis_reason(axis)`), a finite amplitude, a non-negative start and duration.
    pub(crate) fn check_schedule(
        c: &mut Checks,
        key: &str,
        schedule: &[PilotInput],
        axes: usize,
        axis_reason: impl Fn(usize) -> String,
    ) {
        for (i, p) in schedule.iter().enumerate() {
            if p.axis >= axes {
                c.fail(&format!("{key}[{i}].axis"), &axis_reason(p.axis));
            }
            c.finite(&format!("{key}[{i}].amplitude"), p.amplitude);
            c.non_negative(&format!("{key}[{i}].start_s"), p.start_s);
            c.non_negative(&format!("{key}[{i}].duration_s"), p.duration_s);
        }
    }

    /// Adds each entry's value at `t` to its axis of `r` (an axis beyond `r` is ignored;
    /// [`PilotInput::check_schedule`] refuses one at validation).
    pub(crate) fn sum_into(schedule: &[PilotInput], t: f64, r: &mut [f64]) {
        for p in schedule {
            if let Some(slot) = r.get_mut(p.axis) {
                *slot += p.at(t);
            }
        }
    }

    /// The input's value at `t`.
    #[must_use]
    pub fn at(&self, t: f64) -> f64 {
        let s = t - self.start_s;
        if s < 0.0 {
            return 0.0;
        }
        match self.kind {
            PilotShape::Step if self.duration_s == 0.0 || s < self.duration_s => self.amplitude,
            PilotShape::Step => 0.0,
            PilotShape::Doublet if s < self.duration_s => self.amplitude,
            PilotShape::Doublet if s < 2.0 * self.duration_s => -self.amplitude,
            PilotShape::Doublet => 0.0,
        }
    }
}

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
        let errors = config.validate();
        if !errors.is_empty() {
            return Err(InvalidConfig { errors });
        }
        Ok(InnerLoopNode {
            core: InnerLoopController::new(&config.inner_loop)?,
            config: config.clone(),
            was_active: false,
        })
    }
}

impl StepCore for InnerLoopNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let Some(est) = inputs.estimate.as_ref() else {
            return;
        };
        let values = est.values();
        let pick = |indices: &[usize], out: &mut [f64; MAX_STATES]| -> bool {
            for (slot, &i) in out.iter_mut().zip(indices) {
                match values.get(i) {
                    Some(v) => *slot = *v,
                    None => return false,
                }
            }
            true
        };
        let (mut x, mut z, mut delta) = ([0.0; MAX_STATES], [0.0; MAX_STATES], [0.0; MAX_STATES]);
        let (nx, nz) = (
            self.config.rate_indices.len(),
            self.config.other_indices.len(),
        );
        if !pick(&self.config.rate_indices, &mut x) || !pick(&self.config.other_indices, &mut z) {
            outputs.events.push(node_event(
                NodeRole::Controller,
                severity::WARNING,
                event_code::INPUT_REJECTED,
                values.len() as f64,
                "estimate too short",
            ));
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
        tel.r_len = nr as u32;
        tel.r[..nr].copy_from_slice(&delta[..nr]);
        tel.theta_norm = weight_norm;
        tel.u_ad_norm = self.core.u_ad().iter().map(|v| v * v).sum::<f64>().sqrt();
        tel.adaptation_on = u32::from(self.was_active);
        outputs.telemetry = Some(tel);
    }
}
