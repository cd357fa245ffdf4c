//! Study 004's model identification adaptive controller (MIAC) as the controller node: an R-S-T
//! pole-placement or GPC controller redesigned online from the estimator's identified ARX model.
//!
//! Why a node of its own: in indirect adaptive control the identifier and the design are apart —
//! the estimator node identifies `θ̂ = [a1 … a_na, b1 … b_nb]` of
//! `A(q⁻¹) y = q⁻ᵈ B(q⁻¹) u` (study 004 eq. 2, [`crate::ident::IdentChannel`]) and publishes it in the
//! estimate's `params`; this node reads its channel's slice, and a [`RedesignSupervisor`] decides
//! when the controller is recomputed from it: every `every_frames` frames or when `θ̂` moved by
//! more than `relative_change`, refusing (and keeping the last good design) when the estimate is
//! non-finite, flagged ill-conditioned by the estimator — this channel's own bit, found by
//! `param_offset` ([`ident_flags::channel_ill_conditioned`]), so another channel's poor
//! excitation does not freeze this design — unstable (with `require_stable_model`), or gives no
//! design. The designs:
//! - **R-S-T** (study 004 eq. 24): `S u + R y = T (B_m/A_m) r`, `A S + q⁻ᵈ B R = P` with the
//!   configured closed-loop poles `P`, `T = P / B(1)`, `A_m` the tracking reference model;
//! - **GPC** (study 004 eqs. 25–27): CARIMA predictor, horizons `n_y = 20`, `n_u = 10` by
//!   default, input weighting `λ`, input and rate limits by clipping.
//!
//! Command: `u = u_trim + u_design + dither` — off-trim (the designs work on deviations of `y`,
//! `r` and `u` from the trims, as the identifier does), plus a seeded PRBS dither (amplitude,
//! clock period in frames) that keeps the loop exciting the identifier (study 004 §V: "a
//! pseudo-random binary sequence was added as a dither to input"). With GPC the total command
//! obeys GPC's limits too (in deviation units): its change from the command applied on the
//! previous frame is clipped to `±du_max`, then its magnitude to `[u_min, u_max]` — so a PRBS
//! flip (a step of twice the amplitude) on top of a full GPC move cannot exceed the rate the
//! limits promise (the interval is never empty: the previous command was inside the magnitude
//! limits).
//!
//! GPC's input history holds the **applied** commands (deviations from trim), dither and both
//! clips included: each frame the node runs GPC, forms the applied command and reports it back
//! ([`GpcController::record_applied`]), so GPC's past moves and `u(t−1)` are the ones the plant
//! received. Why: the receding-horizon move is computed from the CARIMA prediction (study 004
//! eqs. 25–27), and a predictor fed GPC's own moves — inputs the plant never got whenever the
//! dither is on or a clip binds — mispredicts the free response by the dither filtered through
//! the model, every frame. When GPC refuses a sample (non-finite `r` or `y`: its histories do
//! not advance), the node holds the previous applied command without dither, so the plant's
//! input stays the one GPC's history ends with.
//!
//! Before the first redesign, and until `adapt_after_s`, the node flies the fixed design computed
//! from `initial_model` (e.g. the nominal model of the flight condition), so the identifier can
//! converge on a loop that is already stable.
//!
//! Telemetry (one channel): `x_m[0]` the response the design promises (R-S-T:
//! `q⁻ᵈB/B(1) · y*`, the reference-model output `y* = (B_m/A_m) r` through the plant's own zeros
//! and delay, which pole placement does not cancel — with the design model in force; GPC: the
//! setpoint `r`), `e[0] = x_m − y`, `r[0]` the reference
//! schedule, `theta_norm` the norm of the parameters of the design in force, `u_ad_norm` the
//! number of successful redesigns so far (the design counter; MIAC has no adaptive command
//! term), `adaptation_on` 1 once a design from the identified model is in force.
//!
//! Design decision: the node holds the controller as an enum of the two concrete designs and
//! implements [`Redesign`] for it, so one supervisor drives either without a trait object
//! (rejected: `Box<dyn Redesign>`, which would also need a second trait for `step`).
use super::common::{command_non_finite, node_event, publish_telemetry, send_command, PilotInput};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use crate::ident::{ident_events, ident_flags, Prbs, PrbsConfig};
use crate::redesign::{
    ArxModel, DesignError, GpcConfig, GpcController, PoleSpec, PolyError, Redesign, RedesignStatus,
    RedesignSupervisor, Refusal, RstConfig, RstController, SupervisorConfig, POLY_CAPACITY,
    POLY_MAX_DEGREE,
};
use aeroloop_schemas::{
    event_code, severity, ControllerTelemetry, FrameTime, Inputs, NodeRole, Outputs, Sample,
    StepCore, MAX_PARAMS, MAX_STATES,
};
use serde::{Deserialize, Serialize};

fn yes() -> bool {
    true
}

/// The R-S-T design's poles (the sample period is the controller's).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RstDesignConfig {
    /// Closed-loop (regulation) poles `P`; the rest of `deg P` at `z = 0`.
    pub closed_loop_poles: Vec<PoleSpec>,
    /// The tracking reference model `A_m` (`B_m = A_m(1)`); empty: `y* = r`.
    #[serde(default)]
    pub tracking_poles: Vec<PoleSpec>,
    /// An integrator in `S` (default true).
    #[serde(default = "yes")]
    pub integrator: bool,
}

/// Which controller is redesigned.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MiacDesignConfig {
    /// R-S-T pole placement (study 004 eq. 24).
    Rst(RstDesignConfig),
    /// Generalised predictive control (study 004 eqs. 25–27); limits in deviation units.
    Gpc(GpcConfig),
}

/// The model the node starts with: `A = 1 + a1 q⁻¹ + …`, `B = b1 q⁻¹ + …` (delay from the
/// node's `delay`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct InitialModelConfig {
    /// `a1 … a_na`.
    pub a: Vec<f64>,
    /// `b1 … b_nb`.
    pub b: Vec<f64>,
}

/// The node's config (`[controller] kind = "miac"`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MiacNodeConfig {
    /// Estimate entry of the controlled output `y` (default 0).
    #[serde(default)]
    pub output: usize,
    /// Index in the estimate's `params` where this channel's `θ̂` starts (default 0).
    #[serde(default)]
    pub param_offset: usize,
    /// Order of `A` (as the estimator's channel).
    pub na: usize,
    /// Order of `B` (as the estimator's channel, ≥ 1).
    pub nb: usize,
    /// Delay `d` of `q⁻ᵈ B`, from this node's command to `y` (as the estimator's channel when it
    /// identifies from the command).
    #[serde(default)]
    pub delay: usize,
    /// The fixed design flown until the first redesign.
    pub initial_model: InitialModelConfig,
    /// R-S-T or GPC.
    pub design: MiacDesignConfig,
    /// When to redesign (default every 50 frames or on a 5 % move).
    #[serde(default)]
    pub supervisor: SupervisorConfig,
    /// No redesign before this time, s (default 0): the identifier's warm-up.
    #[serde(default)]
    pub adapt_after_s: f64,
    /// PRBS dither added to the command (absent: none); `clock_period` in frames.
    #[serde(default)]
    pub dither: Option<PrbsConfig>,
    /// The reference schedule (summed; `axis` must be 0), in output units.
    #[serde(default)]
    pub reference: Vec<PilotInput>,
    /// Trim of the output (default 0).
    #[serde(default)]
    pub output_trim: f64,
    /// Trim of the command (default 0).
    #[serde(default)]
    pub command_trim: f64,
    /// A known first-order actuator `u̇ = λ (u_c − u)` between this node's command and the input
    /// the estimator identified from (its `input = "surface"`), 1/s; absent: the identified model
    /// is already the one from the command. With it, each design model is the identified one
    /// times the actuator at this node's period, `α = e^{−λT}`: `A (1 − α q⁻¹)`, `(1 − α) B`,
    /// one more frame of delay. The extra delay is the zero-order-hold discretisation of the lag,
    /// `p(t+1) = α p(t) + (1 − α) u_c(t)`, i.e. `(1 − α) q⁻¹ / (1 − α q⁻¹)`: the position at the
    /// end of a frame is moved only by the command held over that frame. That is how the
    /// actuator node (`SurfaceSetNode`) advances — it integrates `[t − T, t]` with the command
    /// latched before, publishes, then latches the new one — so the surface it publishes at `t`
    /// does not yet contain the command of `t`.
    #[serde(default)]
    pub actuator_lambda_per_s: Option<f64>,
}

impl MiacNodeConfig {
    /// Every problem of this config for a controller running every `period_s` seconds.
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("period_s", period_s);
        if self.output >= MAX_STATES {
            c.fail(
                "output",
                &format!("entry {} is beyond an estimate's {MAX_STATES}", self.output),
            );
        }
        if self.nb == 0 {
            c.fail("nb", "must be >= 1 (no input, nothing to control)");
        }
        let n = self.na + self.nb;
        if self.param_offset + n > MAX_PARAMS {
            c.fail(
                "param_offset",
                &format!(
                    "param_offset + na + nb = {} exceeds an estimate's {MAX_PARAMS} parameters",
                    self.param_offset + n
                ),
            );
        }
        let extra = usize::from(self.actuator_lambda_per_s.is_some());
        if let Some(l) = self.actuator_lambda_per_s {
            c.positive("actuator_lambda_per_s", l);
        }
        if self.na + self.nb + self.delay + 2 * extra > POLY_MAX_DEGREE {
            c.fail(
                "delay",
                &format!("na + nb + delay exceeds the polynomial degree {POLY_MAX_DEGREE}"),
            );
        }
        if self.initial_model.a.len() != self.na {
            c.fail(
                "initial_model.a",
                &format!(
                    "has {} values; na = {}",
                    self.initial_model.a.len(),
                    self.na
                ),
            );
        }
        if self.initial_model.b.len() != self.nb {
            c.fail(
                "initial_model.b",
                &format!(
                    "has {} values; nb = {}",
                    self.initial_model.b.len(),
                    self.nb
                ),
            );
        }
        for (i, v) in self.initial_model.a.iter().enumerate() {
            c.finite(&format!("initial_model.a[{i}]"), *v);
        }
        for (i, v) in self.initial_model.b.iter().enumerate() {
            c.finite(&format!("initial_model.b[{i}]"), *v);
        }
        c.nested("supervisor", self.supervisor.validate());
        c.non_negative("adapt_after_s", self.adapt_after_s);
        if let Some(d) = &self.dither {
            c.nested("dither", d.validate());
        }
        PilotInput::check_schedule(&mut c, "reference", &self.reference, 1, |_| {
            "must be 0 (one SISO channel)".to_string()
        });
        c.finite("output_trim", self.output_trim);
        c.finite("command_trim", self.command_trim);
        let design_errors = match &self.design {
            MiacDesignConfig::Rst(r) => self.rst_config(r, period_s).validate(),
            MiacDesignConfig::Gpc(g) => g.validate(),
        };
        let design_ok = design_errors.is_empty();
        c.nested("design", design_errors);
        let mut errors = c.finish();
        if errors.is_empty() && design_ok {
            // The fixed initial design must exist: build it once.
            if let Err(e) = self.initial_design(period_s) {
                errors.push(ConfigError::new(
                    "initial_model",
                    format!("gives no design: {e}"),
                ));
            }
        }
        errors
    }

    fn rst_config(&self, r: &RstDesignConfig, period_s: f64) -> RstConfig {
        RstConfig {
            sample_period_s: period_s,
            closed_loop_poles: r.closed_loop_poles.clone(),
            tracking_poles: r.tracking_poles.clone(),
            integrator: r.integrator,
        }
    }

    /// The actuator pole `α = e^{−λT}` at period `period_s`, when an actuator is configured.
    fn actuator_pole(&self, period_s: f64) -> Option<f64> {
        self.actuator_lambda_per_s.map(|l| (-l * period_s).exp())
    }

    fn initial_design(&self, period_s: f64) -> Result<(Design, ArxModel), String> {
        let model = design_model(
            &self.initial_model.a,
            &self.initial_model.b,
            self.delay,
            self.actuator_pole(period_s),
        )
        .map_err(|e| e.to_string())?;
        let design = match &self.design {
            MiacDesignConfig::Rst(r) => Design::Rst(Box::new(
                RstController::new(&self.rst_config(r, period_s), &model)
                    .map_err(|e| e.to_string())?,
            )),
            MiacDesignConfig::Gpc(g) => Design::Gpc(Box::new(
                GpcController::new(g, &model).map_err(|e| e.to_string())?,
            )),
        };
        Ok((design, model))
    }
}

/// The model a design is computed from: the identified `(a, b, d)`, times the actuator
/// `(1 − α) q⁻¹ / (1 − α q⁻¹)` when `alpha` is given. No allocation.
fn design_model(
    a: &[f64],
    b: &[f64],
    delay: usize,
    alpha: Option<f64>,
) -> Result<ArxModel, PolyError> {
    let Some(alpha) = alpha else {
        return ArxModel::from_coefficients(a, b, delay);
    };
    let (na, nb) = (a.len(), b.len());
    if na + 1 > POLY_MAX_DEGREE || nb > POLY_CAPACITY {
        return Err(PolyError::DegreeOverflow { degree: na + 1 });
    }
    // A (1 − α q⁻¹): coefficient k is a_k − α a_{k−1}, with a_0 = 1.
    let mut at = [0.0; POLY_CAPACITY];
    for (k, slot) in at.iter_mut().enumerate().take(na + 1) {
        let ak = a.get(k).copied().unwrap_or(0.0); // a_{k+1} (a is 1-based)
        let prev = if k == 0 { 1.0 } else { a[k - 1] };
        *slot = ak - alpha * prev;
    }
    let mut bt = [0.0; POLY_CAPACITY];
    for (slot, bi) in bt.iter_mut().zip(b) {
        *slot = (1.0 - alpha) * bi;
    }
    ArxModel::from_coefficients(&at[..na + 1], &bt[..nb], delay + 1)
}

/// The controller in force.
#[derive(Debug, Clone, PartialEq)]
enum Design {
    Rst(Box<RstController>),
    Gpc(Box<GpcController>),
}

impl Redesign for Design {
    fn redesign(&mut self, model: &ArxModel) -> Result<(), DesignError> {
        match self {
            Design::Rst(c) => c.redesign(model),
            Design::Gpc(c) => c.redesign(model),
        }
    }
}

/// Study 004's MIAC as the controller node (module docs).
///
/// Contract: built for the controller's period `period_s` (the R-S-T poles are mapped with it;
/// the estimator must run at the same period for `θ̂` to be a model at this sample time). No
/// estimate yet: no output. An estimate without entry `output`: no output, and an
/// [`event_code::INPUT_REJECTED`] event when that starts (control is lost until it returns).
/// Each step: from `adapt_after_s` on, when the estimate carries this channel's parameters, the
/// supervisor may redesign (a refusal that starts a streak raises
/// [`ident_events::REDESIGN_REFUSED`]); then the design computes the
/// deviation command from `r − y_trim` and `y − y_trim`, the dither is added (with GPC: the sum
/// rate- and magnitude-limited against the previous applied command, and the result reported
/// back to GPC as the applied input) and the command published with the telemetry. A non-finite command is withheld with an
/// [`event_code::OUTPUT_NON_FINITE`] event. No allocation per step.
#[derive(Debug, Clone)]
pub struct MiacNode {
    config: MiacNodeConfig,
    design: Design,
    supervisor: RedesignSupervisor,
    dither: Option<Prbs>,
    identified_in_force: bool,
    refusing: bool,
    short_estimate: bool,
    /// The estimate lacked entry `output` on the last step (event raised).
    missing_output: bool,
    /// `y*(t), y*(t−1), …` (R-S-T), for the promised response.
    y_star: [f64; POLY_CAPACITY],
    /// The actuator pole at this node's period, when configured.
    alpha: Option<f64>,
}

impl MiacNode {
    /// A node running every `period_s` seconds, or every problem of `config`.
    pub fn new(config: &MiacNodeConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        into_result(config.validate(period_s))?;
        let fail = |key: &str, reason: String| InvalidConfig {
            errors: vec![ConfigError::new(key, reason)],
        };
        let (design, model) = config
            .initial_design(period_s)
            .map_err(|e| fail("initial_model", e))?;
        let supervisor =
            RedesignSupervisor::new(&config.supervisor, &model).map_err(|e| InvalidConfig {
                errors: e
                    .errors
                    .into_iter()
                    .map(|e| e.within("supervisor"))
                    .collect(),
            })?;
        let dither = match &config.dither {
            Some(d) => Some(Prbs::new(d).map_err(|e| fail("dither", e.to_string()))?),
            None => None,
        };
        Ok(MiacNode {
            config: config.clone(),
            design,
            supervisor,
            dither,
            identified_in_force: false,
            refusing: false,
            short_estimate: false,
            missing_output: false,
            y_star: [0.0; POLY_CAPACITY],
            alpha: config.actuator_pole(period_s),
        })
    }

    /// Successful redesigns so far.
    #[must_use]
    pub fn redesigns(&self) -> u64 {
        self.supervisor.redesigns()
    }

    /// Refused redesigns so far.
    #[must_use]
    pub fn refusals(&self) -> u64 {
        self.supervisor.refusals()
    }

    /// The GPC controller (its applied-input history), when the design is GPC.
    #[must_use]
    pub fn gpc(&self) -> Option<&GpcController> {
        match &self.design {
            Design::Gpc(c) => Some(c),
            Design::Rst(_) => None,
        }
    }

    /// The R-S-T design in force (`R`, `S`, `T` and the closed-loop polynomial), when the design
    /// is R-S-T.
    #[must_use]
    pub fn rst(&self) -> Option<&RstController> {
        match &self.design {
            Design::Rst(c) => Some(c),
            Design::Gpc(_) => None,
        }
    }

    /// The parameters `[a…, b…]` of the design in force.
    pub fn design_parameters(&self) -> impl Iterator<Item = f64> + '_ {
        self.supervisor.last_good().parameters()
    }

    /// The supervisor's step on this frame's estimate, with the events it calls for.
    fn supervise(&mut self, params: &[f64], flags: u32, outputs: &mut Outputs) {
        let c = &self.config;
        let (o, na, nb) = (c.param_offset, c.na, c.nb);
        let Some(theta) = params.get(o..o + na + nb) else {
            if !self.short_estimate {
                outputs.events.push(node_event(
                    NodeRole::Controller,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    params.len() as f64,
                    "miac: estimate lacks params",
                ));
            }
            self.short_estimate = true;
            return;
        };
        self.short_estimate = false;
        let Ok(model) = design_model(&theta[..na], &theta[na..], c.delay, self.alpha) else {
            return;
        };
        let ill = ident_flags::channel_ill_conditioned(flags, o);
        let step = self.supervisor.step(&model, ill, &mut self.design);
        match step.status {
            RedesignStatus::Held => {}
            RedesignStatus::Redesigned(_) => {
                self.identified_in_force = true;
                self.refusing = false;
            }
            RedesignStatus::KeptLastGood { reason, .. } => {
                if !self.refusing {
                    let text = match reason {
                        Refusal::NonFinite => "redesign refused: non-finite",
                        Refusal::IllConditionedEstimate => "redesign refused: ill-cond.",
                        Refusal::UnstableModel => "redesign refused: unstable",
                        Refusal::Design(_) => "redesign refused: no design",
                    };
                    let value = if step.relative_change.is_finite() {
                        step.relative_change.min(1e300)
                    } else {
                        0.0
                    };
                    outputs.events.push(node_event(
                        NodeRole::Controller,
                        severity::WARNING,
                        ident_events::REDESIGN_REFUSED,
                        value,
                        text,
                    ));
                }
                self.refusing = true;
            }
        }
    }
}

/// One GPC frame: GPC's command plus `dither`, clipped — rate first, around the previous applied
/// command, then magnitude: `[max(prev − du_max, u_min), min(prev + du_max, u_max)]` holds
/// `prev`, so it is not empty — and recorded in GPC's history as the applied input (module docs).
/// Deviation units. A refused sample holds `prev`; a non-finite result (returned, so the node
/// withholds it) records `prev`, which the actuator keeps.
fn gpc_applied(c: &mut GpcController, r: f64, y: f64, dither: f64) -> f64 {
    let prev = c.last_input();
    let o = c.step(r, y);
    if o.rejected {
        return prev;
    }
    let g = c.config();
    let lo = (prev - g.du_max).max(g.u_min);
    let hi = (prev + g.du_max).min(g.u_max);
    let u = (o.u + dither).clamp(lo, hi);
    let recorded = c.record_applied(if u.is_finite() { u } else { prev });
    debug_assert!(recorded, "an accepted step and a command within the limits");
    u
}

impl StepCore for MiacNode {
    fn role(&self) -> NodeRole {
        NodeRole::Controller
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let Some(est) = inputs.estimate.as_ref() else {
            return;
        };
        let Some(&y) = est.values().get(self.config.output) else {
            if !self.missing_output {
                outputs.events.push(node_event(
                    NodeRole::Controller,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    est.values().len() as f64,
                    "miac: estimate lacks output",
                ));
            }
            self.missing_output = true;
            return;
        };
        self.missing_output = false;
        if time.t >= self.config.adapt_after_s {
            self.supervise(est.parameters(), est.estimate_flags, outputs);
        }
        let r: f64 = self.config.reference.iter().map(|p| p.at(time.t)).sum();
        let (y_trim, u_trim) = (self.config.output_trim, self.config.command_trim);
        let (dr, dy) = (r - y_trim, y - y_trim);
        let dither = self.dither.as_mut().map_or(0.0, Prbs::next_sample);
        let (u, x_m) = match &mut self.design {
            Design::Rst(c) => {
                let o = c.step(dr, dy);
                if !o.rejected {
                    self.y_star.copy_within(0..POLY_CAPACITY - 1, 1);
                    self.y_star[0] = o.y_star;
                }
                // y = q⁻ᵈB/B(1) · y* for the design model (Landau: T = P/B(1)).
                let b = self.supervisor.last_good().b();
                let promised = b
                    .coefficients()
                    .iter()
                    .zip(&self.y_star)
                    .map(|(bi, v)| bi * v)
                    .sum::<f64>()
                    / b.eval(1.0);
                (u_trim + o.u + dither, promised + y_trim)
            }
            Design::Gpc(c) => (u_trim + gpc_applied(c, dr, dy, dither), r),
        };
        if !u.is_finite() {
            command_non_finite(outputs, "miac u non-finite");
            return;
        }
        if !send_command(outputs, &[u]) {
            return;
        }
        let mut tel = ControllerTelemetry::blank(NodeRole::Controller);
        tel.len = 1;
        tel.x_m[0] = x_m;
        tel.e[0] = x_m - y;
        let theta_norm = self
            .supervisor
            .last_good()
            .parameters()
            .map(|p| p * p)
            .sum::<f64>()
            .sqrt();
        publish_telemetry(
            outputs,
            tel,
            &[r],
            theta_norm,
            self.supervisor.redesigns() as f64,
            self.identified_in_force,
        );
    }
}
