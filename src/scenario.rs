//! The scenario file: runtime sections and component configs, loaded and validated once.
use aeroloop_components::actuators::SurfaceSetConfig;
use aeroloop_components::adaptive::StateBaselineConfig;
use aeroloop_components::ident::IdentInput;
use aeroloop_components::linear::{LinearPlant, LinearPlantConfig};
use aeroloop_components::sensors::SensorSetConfig;
use aeroloop_components::{
    AntiWindupNodeConfig, ConfigError, F16PlantConfig, FirstOrderActuatorConfig,
    InnerLoopNodeConfig, L1NodeConfig, MiacNodeConfig, PassThroughEstimatorConfig,
    ScalarControllerConfig, ScalarPlantConfig, StateLoopNodeConfig,
};
use aeroloop_runtime::process::common::{FrameTiming, Profile};
use aeroloop_runtime::process::{NodeContext, Parts};
use aeroloop_runtime::scenario::{
    self as loader, EstimateLoss, FaultSection, LateResponse, LinkSpec, Loaded, NodesSection,
    RunMode, RunSection, ScenarioLoadError, SchedulerSection, ValueError,
};
use aeroloop_runtime::time::network::LinkContext;
use aeroloop_runtime::time::{standard_links, Link, Topology, TopologyError};
use aeroloop_runtime::transport::RunId;
use aeroloop_schemas::{NodeRole, Topic, NODE_ROLES};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// A scenario: what to run, at which rates, on which cores, with which blocks.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// `[run]`: name, duration, seed.
    pub run: RunSection,
    /// `[scheduler]`: base rate, watchdog.
    pub scheduler: SchedulerSection,
    /// `[nodes.<role>]`: rate dividers and CPU pinning.
    #[serde(default)]
    pub nodes: NodesSection,
    /// `[plant]`, chosen by `kind`.
    pub plant: PlantConfig,
    /// `[actuator]`, chosen by `kind`.
    pub actuator: ActuatorConfig,
    /// `[estimator]`.
    #[serde(default)]
    pub estimator: PassThroughEstimatorConfig,
    /// `[controller]`, chosen by `kind`.
    pub controller: ControllerConfig,
    /// `[sensors]`: the plant's outputs measured through sensor models (noise, bias,
    /// quantisation, delay, faults); absent: published exactly.
    #[serde(default)]
    pub sensors: Option<SensorSetConfig>,
    /// `[[fault]]`: injected faults (integration tests).
    #[serde(default)]
    pub fault: Vec<FaultSection>,
    /// `[[link]]`: the network of each link (delays, loss, bus slots, cuts, scheduled changes),
    /// checked at load against the topology and the run, and applied by [`Scenario::topology`]
    /// (seeded from `[run] seed`).
    #[serde(default, rename = "link")]
    pub links: Vec<LinkSpec>,
    /// The folder the scenario was read from, where a link's empirical delay file is found: set
    /// by [`load`]; empty (the working directory) for a scenario parsed from text.
    #[serde(skip)]
    pub base_dir: PathBuf,
}

/// The plant: `kind = "scalar"` (study 001's benchmark), `"linear"` (a state-space model) or
/// `"f16"` (the Stevens & Lewis nonlinear F-16, trimmed at start).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PlantConfig {
    /// `ẋ = a x + b u + θ* x + v(t)`.
    Scalar(ScalarPlantConfig),
    /// `ẋ = A x + B (u + Θ*ᵀΦ(x))`, `y = C x + D u`, with scheduled changes of A and B.
    Linear(Box<LinearPlantConfig>),
    /// The nonlinear six-degree-of-freedom F-16.
    F16(Box<F16PlantConfig>),
}

/// The actuator: `kind = "first_order"` (study 001's `u̇ = ελ(u − u_c)`) or `"surface_set"`
/// (per-surface models, limits, failures and an allocation from virtual controls).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ActuatorConfig {
    /// One first-order surface.
    FirstOrder(FirstOrderActuatorConfig),
    /// A set of surfaces.
    SurfaceSet(SurfaceSetConfig),
}

/// The controller: `kind = "scalar"` (study 001's slow-actuator controller), `"inner_loop"`
/// (study 000's reference model, PI + dynamic inversion and adaptive augmentation),
/// `"state_loop"` (LQR with integral action or state feedback, and augmentation), `"l1"` (study 002),
/// `"anti_windup"` (study 003's Karason–Annaswamy MRAC) or `"miac"` (study 004's controller
/// redesigned from the estimator's identified model).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControllerConfig {
    /// The scalar controller of study 001.
    Scalar(ScalarControllerConfig),
    /// The multi-axis inner loop of study 000.
    InnerLoop(Box<InnerLoopNodeConfig>),
    /// A full-state baseline (LQR with integral action or fixed state feedback) with its closed
    /// loop as the reference model and an optional adaptive augmentation.
    StateLoop(Box<StateLoopNodeConfig>),
    /// L1 adaptive control of study 002.
    L1(Box<L1NodeConfig>),
    /// Anti-windup MRAC of study 003.
    AntiWindup(Box<AntiWindupNodeConfig>),
    /// Model identification adaptive control of study 004.
    Miac(Box<MiacNodeConfig>),
}

fn component(errors: Vec<ConfigError>, table: &str) -> impl Iterator<Item = ValueError> + '_ {
    errors.into_iter().map(move |e| {
        let e = e.within(table);
        ValueError::new(e.key, e.reason)
    })
}

impl Scenario {
    /// Every problem of the scenario's values; files the scenario names (empirical delays) are
    /// read relative to the working directory.
    #[must_use]
    pub fn validate(&self) -> Vec<ValueError> {
        self.validate_in(Path::new(""))
    }

    /// Every problem of the scenario's values; files the scenario names (empirical delays) are
    /// read relative to `base_dir`, the scenario file's folder.
    #[must_use]
    pub fn validate_in(&self, base_dir: &Path) -> Vec<ValueError> {
        let mut out = Vec::new();
        out.extend(self.run.validate("run"));
        out.extend(self.scheduler.validate("scheduler"));
        out.extend(self.nodes.validate("nodes"));
        out.extend(self.nodes.validate_responses("nodes", self.run.mode));
        if matches!(self.controller, ControllerConfig::Miac(_)) {
            let c = &self.nodes.controller;
            for (asked, key) in [
                (c.backup_law, "nodes.controller.backup_law"),
                (
                    c.on_late == LateResponse::BackupLaw,
                    "nodes.controller.on_late",
                ),
            ] {
                if asked {
                    out.push(ValueError::new(
                        key,
                        "a MIAC controller has no fixed baseline to fall back to (its law is the identified model's design)",
                    ));
                }
            }
        }
        out.extend(
            self.nodes
                .validate_timing("nodes", self.scheduler.base_rate_hz),
        );
        let schedule_errors = self.nodes.validate_schedules(
            "nodes",
            self.scheduler.base_rate_hz,
            self.run.duration_s,
        );
        let schedules_ok = schedule_errors.is_empty();
        out.extend(schedule_errors);
        out.extend(FaultSection::validate_all(
            &self.fault,
            "fault",
            self.scheduler.base_rate_hz,
            self.run.duration_s,
        ));
        let plant = match &self.plant {
            PlantConfig::Scalar(p) => p.validate(),
            PlantConfig::Linear(p) => p.validate(),
            PlantConfig::F16(p) => p.validate(),
        };
        let plant_ok = plant.is_empty();
        out.extend(component(plant, "plant"));
        if let Some(sensors) = &self.sensors {
            // Sources name plant outputs: check them against the plant when it is valid.
            let outputs: Vec<String> = match &self.plant {
                PlantConfig::Scalar(_) => vec!["x".to_string()],
                PlantConfig::Linear(p) if plant_ok => LinearPlant::new(p)
                    .map(|lp| lp.output_names().to_vec())
                    .unwrap_or_default(),
                PlantConfig::Linear(_) => Vec::new(),
                PlantConfig::F16(p) => p.output_names(),
            };
            let errors = if outputs.is_empty() {
                sensors.validate()
            } else {
                sensors.validate_for(&outputs)
            };
            out.extend(component(errors, "sensors"));
        }
        let actuator = match &self.actuator {
            ActuatorConfig::FirstOrder(a) => a.validate(),
            ActuatorConfig::SurfaceSet(a) => {
                a.validate_for_period(self.period_s(NodeRole::Actuator))
            }
        };
        let actuator_ok = actuator.is_empty();
        out.extend(component(actuator, "actuator"));
        if plant_ok && actuator_ok {
            out.extend(self.check_surface_count());
            out.extend(self.check_plant_effect());
        }
        let mut estimator = self.estimator.validate();
        if self.estimator.subtract_trim && !matches!(self.plant, PlantConfig::F16(_)) {
            estimator.push(ConfigError::new(
                "subtract_trim",
                "needs an F-16 plant: the trim it subtracts is the one the F-16 plant solves",
            ));
        }
        if self.estimator.subtract_trim
            && self.nodes.controller.on_estimate_lost
                == aeroloop_runtime::scenario::EstimateLoss::RawMeasurements
        {
            out.push(ValueError::new(
                "nodes.controller.on_estimate_lost".to_string(),
                "\"raw_measurements\" with estimator.subtract_trim: the controller reads deviations from trim, which the raw measurements are not; use the default (hold the last estimate)".to_string(),
            ));
        }
        let estimator_ok = estimator.is_empty();
        out.extend(component(estimator, "estimator"));
        let controller = match &self.controller {
            ControllerConfig::Scalar(c) => c.validate(),
            ControllerConfig::InnerLoop(c) => {
                let mut errors = c.validate();
                let period = self.period_s(NodeRole::Controller);
                if (c.inner_loop.period_s - period).abs() > 1e-9 * period {
                    errors.push(ConfigError::new(
                        "inner_loop.period_s",
                        format!("is {} s but the controller runs every {period} s (base rate and rate_divider)", c.inner_loop.period_s),
                    ));
                }
                errors
            }
            ControllerConfig::StateLoop(c) => c.validate(self.period_s(NodeRole::Controller)),
            ControllerConfig::L1(c) => c.validate(self.period_s(NodeRole::Controller)),
            ControllerConfig::AntiWindup(c) => c.validate(self.period_s(NodeRole::Controller)),
            ControllerConfig::Miac(c) => c.validate(self.period_s(NodeRole::Controller)),
        };
        let controller_ok = controller.is_empty();
        out.extend(component(controller, "controller"));
        if controller_ok && actuator_ok {
            out.extend(self.check_command_count());
        }
        if controller_ok && estimator_ok {
            out.extend(self.check_identified_model());
        }
        if plant_ok && actuator_ok && controller_ok && estimator_ok {
            out.extend(self.check_indices());
        }
        for role in NODE_ROLES {
            if let Some(cpu) = self.nodes.get(role).cpu {
                if let Err(reason) = check_cpu(cpu) {
                    out.push(ValueError::new(format!("nodes.{role}.cpu"), reason));
                }
            }
        }
        let topology = self.rate_topology();
        if let Err(e) = &topology {
            // A bad schedule is reported above, under its own key.
            if schedules_ok || !matches!(e, TopologyError::RateSchedule { .. }) {
                out.push(ValueError::new("scheduler", e.to_string()));
            }
        }
        if schedules_ok && out.is_empty() {
            out.extend(self.check_scheduled_periods(base_dir));
        }
        let link_errors = loader::validate_links(
            &self.links,
            "link",
            topology.as_ref().ok(),
            self.run.duration_s,
            base_dir,
        );
        // Links that are right one by one may still be too much for the run together with its
        // rates (a consumer's history): the models are built here as every process will.
        if let (Ok(plain), true) = (topology, link_errors.is_empty()) {
            if let Err((key, e)) = self.with_network(plain, base_dir) {
                out.push(ValueError::new(key, e));
            }
        }
        out.extend(link_errors);
        out
    }

    /// The plant must take as many surface deflections as the actuator publishes (a mismatch
    /// would pass every table's own checks and then reject every surface sample at run time).
    fn check_surface_count(&self) -> Option<ValueError> {
        let published = match &self.actuator {
            ActuatorConfig::FirstOrder(_) => 1,
            ActuatorConfig::SurfaceSet(a) => a.surfaces.len(),
        };
        let (taken, what) = match &self.plant {
            // The scalar plant flies surface 0 of any set.
            PlantConfig::Scalar(_) => return None,
            PlantConfig::Linear(p) => (
                p.b.first().map_or(0, Vec::len),
                "the columns of plant.b (its inputs)",
            ),
            PlantConfig::F16(p) => (p.n_surfaces(), "the columns of plant.effect"),
        };
        let key = match &self.actuator {
            ActuatorConfig::FirstOrder(_) => "actuator",
            ActuatorConfig::SurfaceSet(_) => "actuator.surfaces",
        };
        (taken != published).then(|| {
            ValueError::new(
                key,
                format!(
                    "the actuator publishes {published} surface deflection(s) but the plant takes {taken} ({what})"
                ),
            )
        })
    }

    /// An F-16 plant maps the real surfaces to its effective controls with its own `effect`;
    /// given beside a surface set, it must be the set's own map (two different maps would make
    /// the controller's allocation and the airframe disagree about what a surface does).
    fn check_plant_effect(&self) -> Option<ValueError> {
        let (PlantConfig::F16(p), ActuatorConfig::SurfaceSet(a)) = (&self.plant, &self.actuator)
        else {
            return None;
        };
        let effect = p.effect.as_ref()?;
        (effect != &a.effect).then(|| {
            ValueError::new(
                "plant.effect",
                "differs from actuator.effect: the plant must map the real surfaces to elevator, aileron and rudder exactly as the surface set does",
            )
        })
    }

    /// The controller must command as many virtual controls as the actuator takes (a mismatch
    /// would pass every table's own checks and then reject every command at run time).
    fn check_command_count(&self) -> Option<ValueError> {
        let taken = match &self.actuator {
            ActuatorConfig::FirstOrder(_) => 1,
            ActuatorConfig::SurfaceSet(a) => a.virtual_controls.len(),
        };
        let (sent, what) = self.commands_sent();
        let key = match &self.actuator {
            ActuatorConfig::FirstOrder(_) => "actuator",
            ActuatorConfig::SurfaceSet(_) => "actuator.virtual_controls",
        };
        (sent != taken).then(|| {
            ValueError::new(
                key,
                format!(
                    "the actuator takes {taken} command(s) but the controller sends {sent} ({what})"
                ),
            )
        })
    }

    /// How many commands the controller sends, and what says so.
    fn commands_sent(&self) -> (usize, &'static str) {
        let columns = |rows: &[Vec<f64>]| rows.first().map_or(0, Vec::len);
        match &self.controller {
            ControllerConfig::Scalar(_) => (1, "one command"),
            ControllerConfig::Miac(_) => (1, "one command (a SISO channel)"),
            ControllerConfig::InnerLoop(c) => (
                c.inner_loop.baseline.surfaces(),
                "the columns of controller.inner_loop.baseline.b1",
            ),
            ControllerConfig::StateLoop(c) => match &c.baseline {
                StateBaselineConfig::LqrIntegral(b) => {
                    (columns(&b.b), "the columns of controller.baseline.b")
                }
                StateBaselineConfig::StateFeedback(b) => {
                    (b.k.len(), "the rows of controller.baseline.k")
                }
                StateBaselineConfig::SlowActuator(b) => {
                    (columns(&b.b), "the columns of controller.baseline.b")
                }
            },
            ControllerConfig::L1(c) => (columns(&c.l1.b1), "the columns of controller.l1.b1"),
            ControllerConfig::AntiWindup(c) => {
                (columns(&c.law.b), "the columns of controller.law.b")
            }
        }
    }

    /// How many surfaces the actuator publishes.
    fn surfaces_published(&self) -> usize {
        match &self.actuator {
            ActuatorConfig::FirstOrder(_) => 1,
            ActuatorConfig::SurfaceSet(a) => a.surfaces.len(),
        }
    }

    /// How many measurements the plant publishes (the estimate carries them through): its
    /// sensors when `[sensors]` is given, its outputs otherwise.
    fn plant_outputs(&self) -> Option<usize> {
        if let Some(sensors) = &self.sensors {
            return Some(sensors.sensors.len());
        }
        match &self.plant {
            PlantConfig::Scalar(_) => Some(1),
            PlantConfig::Linear(p) => Some(p.n_outputs()),
            PlantConfig::F16(p) => Some(p.output_names().len()),
        }
    }

    /// Every index into another node's sample must point at something that node publishes: the
    /// estimator's identification channels into the plant's outputs, the controller's command
    /// or the actuator's surfaces; the controller's states into the estimate. An index past the
    /// end passes each table's own checks and then flies with no identification or no control.
    fn check_indices(&self) -> Vec<ValueError> {
        let mut out = Vec::new();
        let Some(outputs) = self.plant_outputs() else {
            return out;
        };
        let (commands, _) = self.commands_sent();
        let surfaces = self.surfaces_published();
        for (i, ch) in self.estimator.ident.iter().enumerate() {
            if ch.output >= outputs {
                out.push(ValueError::new(
                    format!("estimator.ident[{i}].output"),
                    format!(
                        "output {} does not exist: the plant publishes {outputs} measurements",
                        ch.output
                    ),
                ));
            }
            let (published, what) = match ch.input {
                IdentInput::Command => (commands, "command(s) the controller sends"),
                IdentInput::Surface => (surfaces, "surface(s) the actuator publishes"),
            };
            if ch.input_index >= published {
                out.push(ValueError::new(
                    format!("estimator.ident[{i}].input_index"),
                    format!(
                        "input {} does not exist: there are {published} {what}",
                        ch.input_index
                    ),
                ));
            }
        }
        for (i, link) in self.links.iter().enumerate() {
            let (width, what) = match link.topic {
                Topic::Sensors => (outputs, "measurements the plant publishes"),
                Topic::Estimate => (outputs, "measurements the estimate carries"),
                Topic::ActuatorCommand => (commands, "command(s) the controller sends"),
                Topic::SurfacePositions => (surfaces, "surface(s) the actuator publishes"),
                _ => continue,
            };
            for (j, c) in link.channels.iter().enumerate() {
                if *c >= width {
                    out.push(ValueError::new(
                        format!("link[{i}].channels[{j}]"),
                        format!("channel {c} does not exist: there are {width} {what}"),
                    ));
                }
            }
        }
        let mut states = |key: &str, indices: &[usize]| {
            if let Some(i) = indices.iter().find(|i| **i >= outputs) {
                out.push(ValueError::new(
                    format!("controller.{key}"),
                    format!("entry {i} does not exist: the estimate carries the plant's {outputs} measurements"),
                ));
            }
        };
        match &self.controller {
            ControllerConfig::Scalar(_) => {}
            ControllerConfig::InnerLoop(c) => {
                states("rate_indices", &c.rate_indices);
                states("other_indices", &c.other_indices);
                if let Some(a) = &c.air_data {
                    for (key, idx) in [
                        ("air_data.alpha_index", a.alpha_index),
                        ("air_data.beta_index", a.beta_index),
                        ("air_data.airspeed_index", a.airspeed_index),
                        ("air_data.altitude_index", a.altitude_index),
                    ] {
                        if let Some(i) = idx {
                            states(key, &[i]);
                        }
                    }
                }
            }
            ControllerConfig::StateLoop(c) => states("state_indices", &c.state_indices),
            ControllerConfig::L1(c) => states("state_indices", &c.state_indices),
            ControllerConfig::AntiWindup(c) => states("state_indices", &c.state_indices),
            ControllerConfig::Miac(c) => states("output", &[c.output]),
        }
        out
    }

    /// A MIAC controller redesigns from one identification channel of the estimator: its
    /// parameters must start at the controller's `param_offset`, with the same orders and delay,
    /// identified at the controller's own period.
    fn check_identified_model(&self) -> Vec<ValueError> {
        let ControllerConfig::Miac(c) = &self.controller else {
            return Vec::new();
        };
        let mut out = Vec::new();
        let mut start = 0;
        let mut channel = None;
        let mut starts = Vec::new();
        for ch in &self.estimator.ident {
            starts.push(start.to_string());
            if start == c.param_offset {
                channel = Some(ch);
            }
            start += ch.parameters();
        }
        let Some(ch) = channel else {
            out.push(ValueError::new(
                "controller.param_offset",
                format!(
                    "no [[estimator.ident]] channel starts at parameter {} (channels start at: {})",
                    c.param_offset,
                    if starts.is_empty() {
                        "none configured".to_string()
                    } else {
                        starts.join(", ")
                    }
                ),
            ));
            return out;
        };
        if c.output != ch.output {
            out.push(ValueError::new(
                "controller.output",
                format!(
                    "controls output {} but the estimator channel at parameter {} identifies output {}: the design would come from another transfer function",
                    c.output, c.param_offset, ch.output
                ),
            ));
        }
        match (ch.input, c.actuator_lambda_per_s) {
            (IdentInput::Surface, None) => out.push(ValueError::new(
                "controller.actuator_lambda_per_s",
                "is required: the channel identifies from the surface position (input = \"surface\"), so the design must add the actuator back",
            )),
            (IdentInput::Command, Some(_)) => out.push(ValueError::new(
                "controller.actuator_lambda_per_s",
                "must not be set: the channel identifies from the command (input = \"command\"), so the identified model already includes the actuator",
            )),
            _ => {}
        }
        for (key, mine, theirs) in [
            ("controller.na", c.na, ch.na),
            ("controller.nb", c.nb, ch.nb),
            ("controller.delay", c.delay, ch.delay),
        ] {
            if mine != theirs {
                out.push(ValueError::new(
                    key,
                    format!(
                        "is {mine} but the estimator channel at parameter {} has {theirs}",
                        c.param_offset
                    ),
                ));
            }
        }
        let (te, tc) = (
            self.period_s(NodeRole::Estimator),
            self.period_s(NodeRole::Controller),
        );
        if (te - tc).abs() > 1e-9 * tc {
            out.push(ValueError::new(
                "nodes.controller.rate_divider",
                format!(
                    "the controller runs every {tc} s but its model is identified every {te} s (nodes.estimator.rate_divider): the discrete model only holds at the period it was identified at"
                ),
            ));
        }
        out
    }

    /// Every frame at which some node's rate group changes, the whole scenario as it is from then
    /// on is checked — each node at the divider in force, so nodes scheduled together (a MIAC
    /// controller and its estimator) are checked together. A problem is keyed to the schedule
    /// entry of the first node changing at that frame.
    fn check_scheduled_periods(&self, base_dir: &Path) -> Vec<ValueError> {
        let rate = self.scheduler.base_rate_hz;
        let mut out = Vec::new();
        let mut checked: Vec<u64> = Vec::new();
        for role in NODE_ROLES {
            for (i, step) in self.nodes.get(role).rate_schedule.iter().enumerate() {
                let frame = step.frame(rate);
                if checked.contains(&frame) {
                    continue;
                }
                checked.push(frame);
                let at = self.at_frame(frame);
                let period = at.period_s(role);
                let divider = step.rate_divider;
                for e in at.validate_in(base_dir) {
                    out.push(ValueError::new(
                        format!("nodes.{role}.rate_schedule[{i}].rate_divider"),
                        format!(
                            "at the {role}'s period of {period} s (rate_divider {divider}, from {} s) the design is refused: {}: {}",
                            step.at_s, e.key, e.reason
                        ),
                    ));
                }
            }
        }
        out
    }

    /// This scenario as it is from base frame `frame` on, frozen: every node at the rate divider
    /// in force at that frame and no rate schedule — what a core designed for one period is built
    /// and checked from.
    #[must_use]
    pub fn at_frame(&self, frame: u64) -> Scenario {
        let rate = self.scheduler.base_rate_hz;
        let mut s = self.clone();
        for r in NODE_ROLES {
            let node = s.nodes.get_mut(r);
            if let Some(step) = node
                .rate_schedule
                .iter()
                .rev()
                .find(|st| st.frame(rate) <= frame)
            {
                node.rate_divider = step.rate_divider;
            }
            node.rate_schedule.clear();
        }
        s.design_inner_loop_at_its_period();
        s
    }

    /// The inner loop states its design period (`period_s`, the first rate group's): a scenario
    /// of a later rate group designs it at the controller's period then in force.
    fn design_inner_loop_at_its_period(&mut self) {
        let period = self.period_s(NodeRole::Controller);
        if let ControllerConfig::InnerLoop(c) = &mut self.controller {
            c.inner_loop.period_s = period;
        }
    }

    /// The scenario as `role` runs once moved to its slower rate group (`[nodes.<role>] on_late
    /// = "slower_rate"`: its `slower_rate_divider`, the inner loop designed at that period);
    /// `None` when it has none.
    #[must_use]
    pub fn slowed(&self, role: NodeRole) -> Option<Scenario> {
        let node = self.nodes.get(role);
        let divider = node
            .slower_rate_divider
            .filter(|_| node.on_late == LateResponse::SlowerRate)?;
        let mut s = self.clone();
        s.nodes.get_mut(role).rate_divider = divider;
        s.design_inner_loop_at_its_period();
        Some(s)
    }

    /// The period of `role`'s rate group, s.
    #[must_use]
    pub fn period_s(&self, role: NodeRole) -> f64 {
        f64::from(self.nodes.get(role).rate_divider) / self.scheduler.base_rate_hz
    }

    /// The rate groups and links of this scenario, with the network model of every `[[link]]`
    /// (empirical files read from [`Scenario::base_dir`]), seeded from `[run] seed`.
    pub fn topology(&self) -> anyhow::Result<Topology> {
        let plain = self.rate_topology()?;
        self.with_network(plain, &self.base_dir)
            .map_err(|(key, reason)| anyhow::anyhow!("{key}: {reason}"))
    }

    /// `plain` with the network models of the `[[link]]` array; an error names its key.
    fn with_network(&self, plain: Topology, base_dir: &Path) -> Result<Topology, (String, String)> {
        let ctx = LinkContext {
            base_dt_ns: plain.base_dt_ns(),
            duration_s: self.run.duration_s,
            base_dir,
        };
        let plans = self
            .links
            .iter()
            .enumerate()
            .map(|(i, l)| {
                l.plan(&ctx).map_err(|errors| {
                    let reasons: Vec<String> = errors.iter().map(ToString::to_string).collect();
                    (format!("link[{i}]"), reasons.join("; "))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        plain.with_network(plans, self.run.seed).map_err(|e| {
            let key = match &e {
                TopologyError::UnknownLink { topic, consumer }
                | TopologyError::LinkModel {
                    topic, consumer, ..
                }
                | TopologyError::HistoryTooLong {
                    topic, consumer, ..
                } => self
                    .links
                    .iter()
                    .position(|l| l.topic == *topic && l.consumer == *consumer)
                    .map_or_else(|| "link".to_string(), |i| format!("link[{i}]")),
                _ => "link".to_string(),
            };
            (key, e.to_string())
        })
    }

    /// The rate groups and links of this scenario, without network models.
    pub fn rate_topology(&self) -> Result<Topology, TopologyError> {
        let mut dividers = [1u32; NODE_ROLES.len()];
        for role in NODE_ROLES {
            dividers[role as usize] = self.nodes.get(role).rate_divider;
        }
        let raw = self.nodes.controller.on_estimate_lost == EstimateLoss::RawMeasurements;
        let mut links = standard_links();
        if raw {
            // The raw measurements the controller flies on once its estimate is lost.
            links.push(Link {
                topic: Topic::Sensors,
                consumer: NodeRole::Controller,
                lag: 0,
            });
        }
        let mut t = Topology::new(
            self.scheduler.base_rate_hz,
            dividers,
            links,
            self.run.duration_s,
        )?;
        for role in NODE_ROLES {
            let node = self.nodes.get(role);
            if !node.rate_schedule.is_empty() {
                t = t.with_rate_schedule(role, node.rate_changes(self.scheduler.base_rate_hz))?;
            }
            t = t.with_input_timeout(role, node.input_timeout_s.map(|s| (s * 1e9).round() as u64));
            if let Some(d) = node
                .slower_rate_divider
                .filter(|_| node.on_late == LateResponse::SlowerRate)
            {
                t = t.with_slower_rate(role, d)?;
            }
        }
        if raw {
            t = t.with_raw_stand_in(NodeRole::Controller)?;
        }
        Ok(t)
    }

    /// What a node process of run `run` needs; `cpu` overrides the scenario's pinning and
    /// `mode` its `[run] mode` (`aeroloop run --realtime`).
    pub fn node_context(
        &self,
        run: &RunId,
        role: NodeRole,
        cpu: Option<usize>,
        mode: RunMode,
    ) -> anyhow::Result<NodeContext> {
        let topology = self.topology()?;
        let node = self.nodes.get(role);
        let mut restarts = [false; NODE_ROLES.len()];
        let mut degrade = [false; NODE_ROLES.len()];
        for r in NODE_ROLES {
            restarts[r as usize] = self.nodes.get(r).restart_policy().is_some();
            degrade[r as usize] = self.nodes.get(r).on_late == LateResponse::BackupLaw;
        }
        let parts = Parts {
            sensors: self
                .sensors
                .as_ref()
                .map(|s| s.sensors.iter().map(|s| s.name.clone()).collect())
                .unwrap_or_default(),
            surfaces: match &self.actuator {
                ActuatorConfig::SurfaceSet(a) => {
                    a.surfaces.iter().map(|s| s.name.clone()).collect()
                }
                ActuatorConfig::FirstOrder(_) => Vec::new(),
            },
        };
        Ok(NodeContext {
            parts,
            restarts,
            degrade,
            incarnation: 0,
            backup_law: node.backup_law,
            run: run.clone(),
            watchdog: Duration::from_millis(self.scheduler.watchdog_ms),
            faults: self.fault.clone(),
            cpu: cpu.or(node.cpu),
            log_window: self.scheduler.log_window,
            tick_batch: self.scheduler.tick_batch(),
            log_durability: self.scheduler.log_durability,
            mode,
            frames: self.frame_timing(topology.base_dt_ns()),
            profile: Profile {
                priority: node.priority,
                mlockall: node.mlockall,
                wait: node.wait,
                required: self.run.require_realtime,
            },
            topology,
        })
    }

    /// Every node's release and deadline within the base frame of `base_dt_ns`.
    #[must_use]
    pub fn frame_timing(&self, base_dt_ns: u64) -> FrameTiming {
        let mut t = FrameTiming::whole_frame(base_dt_ns);
        t.spin_ns = self.scheduler.spin_us.saturating_mul(1000);
        t.catch_up = self.scheduler.catch_up;
        for role in aeroloop_schemas::NODE_ROLES {
            let n = self.nodes.get(role);
            let i = role as usize;
            t.phase_ns[i] = n.phase_us.saturating_mul(1000);
            t.deadline_ns[i] = match n.budget_us {
                Some(b) => t.phase_ns[i] + b.saturating_mul(1000),
                None => base_dt_ns,
            };
            t.overrun[i] = n.overrun;
            t.liveness_warn[i] = n.liveness_warn_frames;
            t.overrun_warn[i] = n.overrun_warn_frames;
            t.liveness_fatal[i] = n.liveness_fatal_frames;
        }
        t
    }

    /// The flight-computer profile of every node that has one (`priority` or `mlockall`).
    #[must_use]
    pub fn profiles(&self) -> Vec<(NodeRole, Profile)> {
        NODE_ROLES
            .iter()
            .map(|r| {
                let n = self.nodes.get(*r);
                (
                    *r,
                    Profile {
                        priority: n.priority,
                        mlockall: n.mlockall,
                        wait: n.wait,
                        required: self.run.require_realtime,
                    },
                )
            })
            .filter(|(_, p)| p.priority.is_some() || p.mlockall)
            .collect()
    }

    /// The run's mode: real time when `realtime` (the command line) says so, else `[run] mode`.
    #[must_use]
    pub fn mode(&self, realtime: bool) -> RunMode {
        if realtime {
            RunMode::Realtime
        } else {
            self.run.mode
        }
    }
}

/// Whether a node may be pinned to `cpu`: it must be in this process's affinity set (which a
/// container or `taskset` can make smaller than the machine), not merely below the CPU count.
pub fn check_cpu(cpu: usize) -> Result<(), String> {
    let allowed: Vec<usize> = core_affinity::get_core_ids()
        .unwrap_or_default()
        .into_iter()
        .map(|c| c.id)
        .collect();
    if allowed.contains(&cpu) {
        return Ok(());
    }
    let list: Vec<String> = allowed.iter().map(ToString::to_string).collect();
    Err(format!(
        "CPU {cpu} is not one this process may run on (allowed: {})",
        if list.is_empty() {
            "unknown".to_string()
        } else {
            list.join(", ")
        }
    ))
}

/// Loads and validates the scenario at `path`.
pub fn load(path: &Path) -> Result<Loaded<Scenario>, ScenarioLoadError> {
    let text = std::fs::read_to_string(path).map_err(|source| ScenarioLoadError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    load_text(path, &text)
}

/// Loads and validates `text` as the scenario file at `path` (which names it in errors and
/// places its relative files): what [`load`] does after reading the file.
pub fn load_text(path: &Path, text: &str) -> Result<Loaded<Scenario>, ScenarioLoadError> {
    let base_dir = path.parent().unwrap_or(Path::new(""));
    let mut loaded = loader::load_str(path, text, |s: &Scenario| s.validate_in(base_dir))?;
    loaded.value.base_dir = base_dir.to_path_buf();
    Ok(loaded)
}
