//! What every node adapter shares: the event constructor, the pilot schedule, the publishing of a
//! plant's measurements and of a controller's command, and the controller prologue (states picked
//! from the estimate by index) and its events.
//!
//! Why one file: each of these was written out once per node kind before; a node kind's own file
//! now holds only what is particular to it, and imports from here — never from another node's
//! file — so a new node kind is one new file that reads this one.
use crate::actuators::CommandTimeoutConfig;
use crate::adaptive::AdaptiveStatus;
use crate::config::Checks;
use crate::sensors::{InjectedSensorFault, SensorSet};
use aeroloop_schemas::{
    event_code, part_fault, severity, ActuatorCommand, ControllerTelemetry, Estimate, Event,
    EventQueue, EventText, FrameTime, Inputs, NodeRole, Outputs, PartFault, Sample, Sensors,
    MAX_PART_FAULTS, MAX_STATES, MAX_SURFACES,
};
use core::fmt::Write as _;
use serde::{Deserialize, Serialize};

/// An event with its header's source set (the shell stamps the rest).
pub(crate) fn node_event(
    role: NodeRole,
    severity: u16,
    code: u32,
    value: f64,
    text: &str,
) -> Event {
    let mut e = Event::new(severity, code, value, text);
    e.header = Event::blank(role).header;
    e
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

/// Publishes `y`, through the sensor set when there is one, as the plant's sensors sample.
/// The changes of the sensor faults injected from outside (`faults`) are said first.
pub(crate) fn publish_measured(
    sensors: &mut Option<SensorSet>,
    faults: &mut PartFaults,
    t: f64,
    y: &[f64],
    outputs: &mut Outputs,
) {
    let names = sensors.as_ref().map_or(&[][..], |s| s.names());
    faults.say(NodeRole::Plant, names, &mut outputs.events);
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

/// The controller prologue: the released estimate, with its entries `indices` copied into `out`
/// ([`pick_states`]). `None` — nothing to do this frame — before a first estimate, and (after the
/// "estimate too short" event) when an index lies beyond it.
pub(crate) fn estimate_states<'a>(
    inputs: &'a Inputs,
    indices: &[usize],
    out: &mut [f64],
    outputs: &mut Outputs,
) -> Option<&'a Estimate> {
    let est = inputs.estimate.as_ref()?;
    pick_states(est.values(), indices, out, outputs).then_some(est)
}

/// The rest of the controller prologue: the estimate entries `indices` of `values` into `out`, in order.
/// When an index lies beyond the estimate, `false` after an [`event_code::INPUT_REJECTED`]
/// event ("estimate too short", the estimate's length as its value): the node outputs nothing
/// this frame.
pub(crate) fn pick_states(
    values: &[f64],
    indices: &[usize],
    out: &mut [f64],
    outputs: &mut Outputs,
) -> bool {
    for (slot, &i) in out.iter_mut().zip(indices) {
        match values.get(i) {
            Some(v) => *slot = *v,
            None => {
                outputs.events.push(node_event(
                    NodeRole::Controller,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    values.len() as f64,
                    "estimate too short",
                ));
                return false;
            }
        }
    }
    true
}

/// The event of adaptation switching itself off on divergence ([`event_code::ADAPTATION_OFF`],
/// the weight or gain norm as its value), raised on the step the trip fires.
pub(crate) fn adaptation_off(outputs: &mut Outputs, weight_norm: f64) {
    outputs.events.push(node_event(
        NodeRole::Controller,
        severity::WARNING,
        event_code::ADAPTATION_OFF,
        weight_norm,
        "adaptation off: divergence",
    ));
}

/// The event of a withheld non-finite command ([`event_code::OUTPUT_NON_FINITE`], `text` naming
/// the controller); the actuator holds the last valid command.
pub(crate) fn command_non_finite(outputs: &mut Outputs, text: &str) {
    outputs.events.push(node_event(
        NodeRole::Controller,
        severity::ERROR,
        event_code::OUTPUT_NON_FINITE,
        0.0,
        text,
    ));
}

/// Publishes `u` as the controller's command; `false` (nothing published) when it does not fit
/// a command sample.
pub(crate) fn send_command(outputs: &mut Outputs, u: &[f64]) -> bool {
    let mut cmd = ActuatorCommand::blank(NodeRole::Controller);
    if cmd.set(u).is_err() {
        return false;
    }
    outputs.command = Some(cmd);
    true
}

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
        command_non_finite(outputs, non_finite_text);
        return None;
    }
    let mut weight_norm = 0.0;
    if let Some(a) = adaptation {
        weight_norm = a.weight_norm;
        if a.diverged {
            adaptation_off(outputs, a.weight_norm);
        }
        *was_active = a.active;
    }
    send_command(outputs, command).then_some(weight_norm)
}

/// Completes a controller's telemetry — `tel` with `len`, `x_m` and `e` filled by the node — with
/// the references `r`, the weight norm, `‖u_ad‖` and whether adaptation is on, and publishes it.
pub(crate) fn publish_telemetry(
    outputs: &mut Outputs,
    mut tel: ControllerTelemetry,
    r: &[f64],
    theta_norm: f64,
    u_ad_norm: f64,
    adaptation_on: bool,
) {
    tel.r_len = r.len() as u32;
    tel.r[..r.len()].copy_from_slice(r);
    tel.theta_norm = theta_norm;
    tel.u_ad_norm = u_ad_norm;
    tel.adaptation_on = u32::from(adaptation_on);
    outputs.telemetry = Some(tel);
}

/// `‖v‖₂`, as the telemetry's `u_ad_norm` reports it.
pub(crate) fn norm(v: &[f64]) -> f64 {
    v.iter().map(|v| v * v).sum::<f64>().sqrt()
}

/// The actuator's command watch ([`CommandTimeoutConfig`]): the command to latch each frame —
/// the one released, while it is fresh; the safe command once the newest command is older than
/// the timeout; back to the released one when a fresh command arrives. Events on each switch.
///
/// A command's age is the frame's time less the command's own sample time: a held command (none
/// arrived, or the one that did failed validation and the last valid one was kept) ages, a
/// delayed one arrives already aged. Pure: the sample times are the ones in the samples.
#[derive(Debug, Clone)]
pub(crate) struct CommandWatch {
    timeout_s: f64,
    safe: [f64; MAX_SURFACES],
    n: usize,
    /// Sample time of the newest command seen, s (the run's start before any).
    newest_s: f64,
    /// Since when the safe state is commanded, s.
    safe_since: Option<f64>,
}

impl CommandWatch {
    /// A watch for a command of `initial.len()` entries (at most [`MAX_SURFACES`]), whose safe
    /// command is the config's or `initial` (what the actuator holds before a first command).
    pub(crate) fn new(config: &CommandTimeoutConfig, initial: &[f64]) -> Self {
        let n = initial.len().min(MAX_SURFACES);
        let mut safe = [0.0; MAX_SURFACES];
        let from = config.safe_command.as_deref().unwrap_or(initial);
        for (s, v) in safe.iter_mut().zip(from).take(n) {
            *s = *v;
        }
        CommandWatch {
            timeout_s: config.timeout_s,
            safe,
            n,
            newest_s: 0.0,
            safe_since: None,
        }
    }

    /// The command to latch at `time` given the one released (`None` before a first): the
    /// released values while fresh, the safe ones while stale.
    pub(crate) fn command<'a>(
        &'a mut self,
        time: &FrameTime,
        released: Option<&'a ActuatorCommand>,
        events: &mut EventQueue,
    ) -> Option<&'a [f64]> {
        if let Some(c) = released {
            self.newest_s = self.newest_s.max(c.header.sample_time_ns as f64 * 1e-9);
        }
        let age = time.t - self.newest_s;
        if age > self.timeout_s {
            if self.safe_since.is_none() {
                self.safe_since = Some(time.t);
                events.push(node_event(
                    NodeRole::Actuator,
                    severity::ERROR,
                    event_code::SAFE_STATE,
                    age,
                    "command stale: safe state",
                ));
            }
            return Some(&self.safe[..self.n]);
        }
        if let Some(since) = self.safe_since.take() {
            events.push(node_event(
                NodeRole::Actuator,
                severity::WARNING,
                event_code::COMMAND_RESTORED,
                time.t - since,
                "command fresh again",
            ));
        }
        released.map(ActuatorCommand::values)
    }
}

/// The sensor or surface faults injected from outside that one node's parts are under
/// ([`aeroloop_schemas::StepCore::set_part_faults`]): each frame's set is compared with the
/// last, a change is applied to the part at once and said at the next step (`part_fault`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct PartFaults {
    /// Whether this node's parts are sensors (the plant) or surfaces (the actuator).
    sensors: bool,
    /// Those in force, of this node's parts.
    now: [PartFault; MAX_PART_FAULTS],
    /// The changes not yet said: the fault, and whether it began (else it ended).
    unsaid: [(PartFault, bool); 2 * MAX_PART_FAULTS],
    n_unsaid: usize,
}

impl PartFaults {
    /// None yet, for a node whose parts are sensors (`sensors`) or surfaces.
    pub(crate) fn new(sensors: bool) -> Self {
        PartFaults {
            sensors,
            now: [PartFault::default(); MAX_PART_FAULTS],
            unsaid: [(PartFault::default(), false); 2 * MAX_PART_FAULTS],
            n_unsaid: 0,
        }
    }

    /// Takes the faults in force this frame (of every role: those of other parts are passed
    /// over): `apply(index, None)` for each that ended, then `apply(index, Some(fault))` for each
    /// that began — a part whose fault changed gets the new one.
    pub(crate) fn update(
        &mut self,
        faults: &[PartFault],
        mut apply: impl FnMut(usize, Option<&PartFault>),
    ) {
        let sensors = self.sensors;
        let mine = move |f: &&PartFault| {
            f.kind != part_fault::NONE && part_fault::is_sensor(f.kind) == sensors
        };
        let now = self.now;
        for old in now.iter().filter(mine) {
            if !faults.iter().any(|f| f == old) {
                apply(old.index as usize, None);
                self.note(*old, false);
            }
        }
        for new in faults.iter().filter(mine) {
            if !now.iter().any(|f| f == new) {
                apply(new.index as usize, Some(new));
                self.note(*new, true);
            }
        }
        self.now = [PartFault::default(); MAX_PART_FAULTS];
        for (slot, f) in self.now.iter_mut().zip(faults.iter().filter(mine)) {
            *slot = *f;
        }
    }

    fn note(&mut self, fault: PartFault, began: bool) {
        if let Some(slot) = self.unsaid.get_mut(self.n_unsaid) {
            *slot = (fault, began);
            self.n_unsaid += 1;
        }
    }

    /// Says the changes since the last step as `part_fault` events of `role`, naming each part
    /// by `names` (`sensor q: bias`, value 0.02; `surface elevator: jam ended`).
    pub(crate) fn say(&mut self, role: NodeRole, names: &[String], events: &mut EventQueue) {
        let part = if self.sensors { "sensor" } else { "surface" };
        for (f, began) in &self.unsaid[..self.n_unsaid] {
            let name = names.get(f.index as usize).map_or("?", String::as_str);
            let mut text = EventText::default();
            let _ = write!(
                text,
                "{part} {name}: {}{}",
                part_fault::name(f.kind),
                if *began { "" } else { " ended" }
            );
            events.push(node_event(
                role,
                severity::WARNING,
                event_code::PART_FAULT,
                f.value,
                text.as_str(),
            ));
        }
        self.n_unsaid = 0;
    }
}

/// A plant's [`aeroloop_schemas::StepCore::set_part_faults`]: its sensors' faults (a plant
/// without `[sensors]` has none to take — the scheduler names no sensor of it).
pub(crate) fn set_sensor_faults(
    parts: &mut PartFaults,
    sensors: &mut Option<SensorSet>,
    faults: &[PartFault],
) {
    parts.update(faults, |i, f| {
        if let Some(set) = sensors {
            set.set_injected(
                i,
                f.map(|f| match f.kind {
                    part_fault::STUCK => InjectedSensorFault::Stuck,
                    part_fault::BIAS => InjectedSensorFault::Bias(f.value),
                    _ => InjectedSensorFault::Noise(f.value),
                }),
            );
        }
    });
}
