//! The Stevens & Lewis F-16 ([`crate::f16`]) as the plant node, trimmed at start.
//!
//! Why a trim inside the node: study 000 flies its failures from a steady test point (Mach 0.5,
//! 15,000 ft on the F-18; DIGEST §000), and its inner loop inverts the *perturbation* dynamics
//! `ẋ = A₁₁ x + A₁₂ z + B₁ u` of Eq. (24) about that point. So the node solves the trim of its
//! config in [`F16PlantNode::new`] (an impossible or out-of-envelope request is a config error,
//! found already by `aeroloop check`), starts exactly there, and reads the surface positions it
//! receives as **deviations from the trim controls** — the `Δδa, Δδe, Δδr` of Eq. (24) — so a
//! controller designed on the linearisation (`aeroloop trim --json`) commands zero to hold trim.
//!
//! # Signals
//! Out (sensors, or through `[sensors]`; names [`STATE_NAMES`]), the 13 states in the model's
//! order and units: `[Vt ft/s, α rad, β rad, φ rad, θ rad, ψ rad, p rad/s, q rad/s, r rad/s,
//! north ft, east ft, altitude ft, power %]` — absolute values, not deviations (rates are
//! deviations anyway at a wings-level trim, where p = q = r = 0).
//!
//! In (surface samples), deg, deviations from trim: the node reads the deflections the plant
//! sees (`SurfacePositions::effective`, so a surface's loss of effectiveness reaches the
//! airframe) of the actuator's **real** surfaces, and maps them to the F-16's effective controls
//! `[elevator, aileron, rudder]` with `effect` (3 rows × one column per received surface). The
//! scenario check requires it to equal the surface set's own `effect` matrix when both are given:
//! for [`crate::actuators::f16_split_elevator`] that is `δe = (δL + δR)/2`,
//! `δa = δ_aileron + k_asym (δL − δR)/2` — the asymmetric-moment model of a split stabilator
//! documented in [`crate::actuators`] (a jammed left half shows as a roll input). Absent,
//! `effect` is the identity: three surfaces `[elevator, aileron, rudder]`.
//! Throttle is not a surface: it is held at its trim value.
//!
//! # Time and failures
//! A step at `t` with period `dt` integrates `[t − dt, t]` by one RK4 step with the surfaces of
//! the previous tick held; the first step integrates nothing and publishes the trim state.
//! Scheduled CG changes (`changes = [{ t = 13.0, xcg = 0.40 }]`: study 000's "[A] matrix" failure,
//! a `C_mα` change, on this aircraft) act on every interval starting at `t_change` or later
//! (within 1e-9 s); the models for them are built in `new`, so the step switches a reference.
use super::common::{node_event, publish_measured, set_sensor_faults, PartFaults};
use crate::config::{Checks, ConfigError, InvalidConfig};
use crate::f16::{
    trim, F16Config, F16Damage, F16Error, Trim, TrimError, TrimRequest, TrimSolverConfig, F16,
    N_CONTROLS, N_STATES, STATE_NAMES,
};
use crate::sensors::{SensorSet, SensorSetConfig};
use aeroloop_schemas::{
    event_code, severity, FrameTime, Inputs, NodeRole, Outputs, PartFault, StepCore, MAX_SURFACES,
};
use serde::{Deserialize, Serialize};

/// Most scheduled CG changes (each holds its own model, built at start).
pub const MAX_CHANGES: usize = 8;

/// The effective controls the `effect` rows produce, in order (the F-16's controls 1–3).
pub const EFFECTIVE_CONTROLS: [&str; 3] = ["elevator_deg", "aileron_deg", "rudder_deg"];

/// A change of the aircraft at a given time: a CG position, a damage, or both; what it does not
/// name stays as the change before left it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct F16Change {
    /// Onset, s (≥ 0; strictly after the previous change).
    pub t: f64,
    /// The new CG position, fraction of the mean aerodynamic chord (0..1).
    #[serde(default)]
    pub xcg: Option<f64>,
    /// The damage from then on (replacing an earlier change's), e.g. study 001's wing loss
    /// `{ rolling_moment = -0.01, mass_factor = 0.988, roll_inertia_factor = 0.88 }`.
    #[serde(default)]
    pub damage: Option<F16Damage>,
}

/// The plant's config (`[plant] kind = "f16"`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct F16PlantConfig {
    /// CG position at start (fraction of MAC; the book's nominal 0.35). The trim is solved at it.
    #[serde(default = "default_xcg")]
    pub xcg: f64,
    /// The trim to start from: `{ vt_ft_s, altitude_ft, flight_path_deg, manoeuvre }`.
    pub trim: TrimRequest,
    /// Trim solver settings (tolerance, iterations).
    #[serde(default)]
    pub solver: TrimSolverConfig,
    /// Map from the received surface positions to the effective `[elevator, aileron, rudder]`
    /// deviations: 3 rows, one column per surface (1..=`MAX_SURFACES`). Absent: identity.
    #[serde(default)]
    pub effect: Option<Vec<Vec<f64>>>,
    /// Scheduled CG changes, in time order (at most 8, `MAX_CHANGES`).
    #[serde(default)]
    pub changes: Vec<F16Change>,
}

fn default_xcg() -> f64 {
    F16Config::default().xcg
}

/// What `new` builds from a valid config.
struct Built {
    models: Vec<F16>,
    trim: Trim,
}

fn trim_error(e: TrimError) -> Vec<ConfigError> {
    match e {
        TrimError::OutOfEnvelope(inv) => inv.errors.into_iter().map(|e| e.within("trim")).collect(),
        TrimError::Solver(inv) => inv.errors.into_iter().map(|e| e.within("solver")).collect(),
        other => vec![ConfigError::new("trim", other.to_string())],
    }
}

/// The model's own errors: its config's keys (`xcg`) are this config's; a table file that does
/// not parse (guarded by the f16 tests) is reported against the plant's `kind`.
fn model_error(e: F16Error) -> Vec<ConfigError> {
    match e {
        F16Error::Config(inv) => inv.errors,
        F16Error::Tables(t) => vec![ConfigError::new("kind", format!("F-16 tables: {t}"))],
    }
}

impl F16PlantConfig {
    /// Every problem of this config: each field's own checks, then — when those pass — the trim
    /// itself (an impossible trim, e.g. beyond maximum thrust, is reported under `trim`).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        self.build().err().unwrap_or_default()
    }

    /// The names of the published outputs, in order (what `[sensors]` sources refer to): the
    /// model's [`STATE_NAMES`], units in the names.
    #[must_use]
    pub fn output_names(&self) -> Vec<String> {
        STATE_NAMES.iter().map(|s| (*s).to_owned()).collect()
    }

    /// The number of surfaces the node expects per surface sample (columns of `effect`).
    #[must_use]
    pub fn n_surfaces(&self) -> usize {
        self.effect
            .as_ref()
            .map_or(EFFECTIVE_CONTROLS.len(), |e| e.first().map_or(0, Vec::len))
    }

    fn static_checks(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.nested("", F16Config { xcg: self.xcg }.validate());
        c.nested("trim", self.trim.validate());
        c.nested("solver", self.solver.validate());
        if let Some(effect) = &self.effect {
            if effect.len() != EFFECTIVE_CONTROLS.len() {
                c.fail(
                    "effect",
                    &format!(
                        "must have one row per effective control {EFFECTIVE_CONTROLS:?}, got {}",
                        effect.len()
                    ),
                );
            }
            let cols = self.n_surfaces();
            if cols == 0 || cols > MAX_SURFACES {
                c.fail(
                    "effect",
                    &format!("must have 1 to {MAX_SURFACES} columns (surfaces), got {cols}"),
                );
            }
            for (i, row) in effect.iter().enumerate() {
                if row.len() != cols {
                    c.fail(
                        &format!("effect[{i}]"),
                        &format!("must have {cols} entries like row 0, got {}", row.len()),
                    );
                }
                for (j, v) in row.iter().enumerate() {
                    c.finite(&format!("effect[{i}][{j}]"), *v);
                }
            }
        }
        if self.changes.len() > MAX_CHANGES {
            c.fail(
                "changes",
                &format!("at most {MAX_CHANGES} changes, got {}", self.changes.len()),
            );
        }
        for (i, ch) in self.changes.iter().enumerate() {
            c.non_negative(&format!("changes[{i}].t"), ch.t);
            if i > 0 && ch.t.is_finite() && ch.t <= self.changes[i - 1].t {
                c.fail(
                    &format!("changes[{i}].t"),
                    &format!(
                        "must be after the previous change at {} s, got {}",
                        self.changes[i - 1].t,
                        ch.t
                    ),
                );
            }
            if let Some(xcg) = ch.xcg {
                c.nested(&format!("changes[{i}]"), F16Config { xcg }.validate());
            }
            if let Some(d) = &ch.damage {
                c.nested(&format!("changes[{i}].damage"), d.validate());
            }
            if ch.xcg.is_none() && ch.damage.is_none() {
                c.fail(
                    &format!("changes[{i}]"),
                    "changes nothing: give xcg, damage or both",
                );
            }
        }
        c.finish()
    }

    /// The models (start and one per change) and the trim, or every problem.
    fn build(&self) -> Result<Built, Vec<ConfigError>> {
        let errors = self.static_checks();
        if !errors.is_empty() {
            return Err(errors);
        }
        let model = F16::new(&F16Config { xcg: self.xcg }).map_err(model_error)?;
        let trim = trim(&model, &self.trim, &self.solver).map_err(trim_error)?;
        let mut models = Vec::with_capacity(1 + self.changes.len());
        let data = model.data().clone();
        models.push(model);
        // Each change's model: what it names, the rest as the model before it.
        let (mut xcg, mut damage) = (self.xcg, F16Damage::default());
        for (i, ch) in self.changes.iter().enumerate() {
            xcg = ch.xcg.unwrap_or(xcg);
            damage = ch.damage.unwrap_or(damage);
            let key = format!("changes[{i}]");
            let m = F16::with_data(data.clone(), &F16Config { xcg })
                .and_then(|m| m.with_damage(&damage))
                .map_err(|e| {
                    e.errors
                        .into_iter()
                        .map(|e| e.within(&key))
                        .collect::<Vec<_>>()
                })?;
            models.push(m);
        }
        Ok(Built { models, trim })
    }
}

/// The nonlinear F-16 as the plant node (see the module docs for signals, units and timing).
///
/// Contract: [`F16PlantNode::new`] validates, trims (refusing an impossible trim) and builds one
/// model per CG change; the state starts at the trim, the controls at the trim controls. The
/// first step publishes the trim state; every later step first applies the CG changes due at
/// `t − dt`, integrates `[t − dt, t]` by RK4 with the controls held, then publishes. A surface
/// sample of the wrong length or with a non-finite entry is not used: an
/// [`event_code::INPUT_REJECTED`] event is raised and the last controls are held. A step that
/// would make the state non-finite (a departure beyond any physical state) keeps the last
/// state, raises [`event_code::OUTPUT_NON_FINITE`] and publishes nothing. No allocation.
#[derive(Debug, Clone)]
pub struct F16PlantNode {
    models: Vec<F16>,
    changes: Vec<F16Change>,
    active: usize,
    trim: Trim,
    effect: [[f64; MAX_SURFACES]; 3],
    n_surfaces: usize,
    x: [f64; N_STATES],
    u: [f64; N_CONTROLS],
    started: bool,
    sensors: Option<SensorSet>,
    /// The sensor faults injected from outside.
    part_faults: PartFaults,
}

/// A change with onset `t` acts on intervals starting at `t ≥ onset − CHANGE_TOLERANCE_S`, so an
/// onset on a frame boundary computed as `k·dt` is not missed by rounding.
const CHANGE_TOLERANCE_S: f64 = 1e-9;

impl F16PlantNode {
    /// A plant node at the trim of `config`, or every problem of `config` (an impossible trim
    /// included, under `trim`).
    pub fn new(config: &F16PlantConfig) -> Result<Self, InvalidConfig> {
        let built = config.build().map_err(|errors| InvalidConfig { errors })?;
        let mut effect = [[0.0; MAX_SURFACES]; 3];
        match &config.effect {
            Some(rows) => {
                for (dst, src) in effect.iter_mut().zip(rows) {
                    dst[..src.len()].copy_from_slice(src);
                }
            }
            None => {
                for (i, row) in effect.iter_mut().enumerate() {
                    row[i] = 1.0;
                }
            }
        }
        Ok(F16PlantNode {
            models: built.models,
            changes: config.changes.clone(),
            active: 0,
            x: built.trim.state,
            u: built.trim.control,
            trim: built.trim,
            effect,
            n_surfaces: config.n_surfaces(),
            started: false,
            sensors: None,
            part_faults: PartFaults::new(true),
        })
    }

    /// Measures the outputs through `config`'s sensors instead of publishing them exactly; every
    /// problem of `config` against [`STATE_NAMES`] otherwise.
    pub fn with_sensors(mut self, config: &SensorSetConfig) -> Result<Self, InvalidConfig> {
        self.sensors = Some(SensorSet::new(config, &STATE_NAMES)?);
        Ok(self)
    }

    /// The trim the node started from.
    #[must_use]
    pub fn trim(&self) -> &Trim {
        &self.trim
    }

    /// The current state.
    #[must_use]
    pub fn state(&self) -> &[f64; N_STATES] {
        &self.x
    }

    /// The controls in use `[throttle, elevator, aileron, rudder]` (absolute: trim + deviation).
    #[must_use]
    pub fn controls(&self) -> &[f64; N_CONTROLS] {
        &self.u
    }

    /// The model in effect (its CG is the current one).
    #[must_use]
    pub fn model(&self) -> &F16 {
        &self.models[self.active]
    }

    /// Takes a surface sample's positions, or says why not.
    fn take_surfaces(&mut self, s: &[f64]) -> Result<(), (f64, &'static str)> {
        if s.len() != self.n_surfaces {
            return Err((s.len() as f64, "surfaces: wrong length"));
        }
        if let Some(bad) = s.iter().position(|v| !v.is_finite()) {
            return Err((bad as f64, "surfaces: non-finite"));
        }
        for (k, row) in self.effect.iter().enumerate() {
            let d: f64 = row.iter().zip(s).map(|(e, v)| e * v).sum();
            // Controls 1..=3 are elevator, aileron, rudder; throttle (0) stays at trim.
            self.u[k + 1] = self.trim.control[k + 1] + d;
        }
        Ok(())
    }
}

impl StepCore for F16PlantNode {
    fn role(&self) -> NodeRole {
        NodeRole::Plant
    }

    fn set_part_faults(&mut self, faults: &[PartFault]) {
        set_sensor_faults(&mut self.part_faults, &mut self.sensors, faults);
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        if let Some(s) = inputs.surfaces.as_ref() {
            if let Err((value, text)) = self.take_surfaces(s.effective_values()) {
                outputs.events.push(node_event(
                    NodeRole::Plant,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    value,
                    text,
                ));
            }
        }
        if self.started {
            let start = time.t - time.dt;
            while self.active < self.changes.len()
                && start >= self.changes[self.active].t - CHANGE_TOLERANCE_S
            {
                self.active += 1;
            }
            let next = self.models[self.active].rk4_step(time.dt, &self.x, &self.u);
            if next.iter().all(|v| v.is_finite()) {
                self.x = next;
            } else {
                outputs.events.push(node_event(
                    NodeRole::Plant,
                    severity::ERROR,
                    event_code::OUTPUT_NON_FINITE,
                    time.t,
                    "f16 state non-finite",
                ));
                return;
            }
        } else {
            self.started = true;
        }
        publish_measured(
            &mut self.sensors,
            &mut self.part_faults,
            time.t,
            &self.x,
            outputs,
        );
    }
}
