//! Wiring: which component core each role runs, built from the scenario.
//!
//! A core designed for one period (state loop, L1, anti-windup, MIAC, the inner loop, the
//! surface set) cannot simply be given another `dt` when its node's rate group changes
//! (`[nodes.<role>] rate_schedule`): its discretisation, filters and gains belong to the period.
//! So one core per rate group is built here, at load — a design refused at a later period is
//! refused before anything starts — and [`RateScheduled`] steps the one of the frame's rate
//! group, switching at the change frame. None of these cores can carry its state into a core of
//! another period today, so the switch is cold (the new core starts fresh) and raises
//! [`RATE_CHANGED`](aeroloop_schemas::event_code::RATE_CHANGED) with the new period. Cores whose
//! law integrates with the frame's `dt` (the plant, the estimator, the scalar MRAC/OCM family,
//! the first-order actuator) keep one core: the frame time already carries the new `dt`.
//!
//! A node the scheduler may move to a slower rate group at run time (`on_late =
//! "slower_rate"`) gets a second core, built here too for that group's period
//! ([`slower_core_for`]); its runner hands it the frames after the move, warm from the state of
//! the core before it where that core keeps one ([`StepCore::save_state`]).
use crate::scenario::{ActuatorConfig, ControllerConfig, PlantConfig, Scenario};
use aeroloop_components::{
    ActuatorNode, AntiWindupNode, ControllerNode, EstimatorNode, F16PlantNode, InnerLoopNode,
    L1Node, LinearPlantNode, MiacNode, PlantNode, StateLoopNode, SurfaceSetNode,
};
use aeroloop_schemas::{
    event_code, severity, Event, FrameTime, Inputs, NodeRole, Outputs, Sample, StepCore,
};

/// Whether `role`'s core in `s` is designed for one period (and so rebuilt per rate group).
#[must_use]
pub fn period_designed(role: NodeRole, s: &Scenario) -> bool {
    match role {
        NodeRole::Controller => !matches!(s.controller, ControllerConfig::Scalar(_)),
        NodeRole::Actuator => matches!(s.actuator, ActuatorConfig::SurfaceSet(_)),
        _ => false,
    }
}

/// The core of a step-core role (plant, estimator, controller, actuator); with a rate schedule
/// and a period-designed core, one core per rate group behind [`RateScheduled`].
pub fn core_for(role: NodeRole, s: &Scenario) -> anyhow::Result<Box<dyn StepCore>> {
    let node = s.nodes.get(role);
    if node.rate_schedule.is_empty() || !period_designed(role, s) {
        return single_core(role, s);
    }
    let rate = s.scheduler.base_rate_hz;
    let mut groups = vec![(0, s.period_s(role), single_core(role, s)?)];
    for (i, step) in node.rate_schedule.iter().enumerate() {
        let at = s.at_frame(step.frame(rate));
        let period = at.period_s(role);
        let core = single_core(role, &at).map_err(|e| {
            anyhow::anyhow!(
                "nodes.{role}.rate_schedule[{i}]: the {role} cannot be built for its period of {period} s: {e:#}"
            )
        })?;
        groups.push((step.frame(rate), period, core));
    }
    Ok(Box::new(RateScheduled {
        role,
        groups,
        current: 0,
    }))
}

/// A node's cores, one per rate group, each stepped in its group's frames: see the module doc.
/// It keeps no state for a warm start (`StepCore::save_state`'s default): each group's core is
/// designed for its own period, and a restarted node starts them all cold.
pub struct RateScheduled {
    role: NodeRole,
    /// Per rate group in frame order: its first frame, its period (s) and its core.
    groups: Vec<(u64, f64, Box<dyn StepCore>)>,
    /// The group stepped last.
    current: usize,
}

impl StepCore for RateScheduled {
    fn role(&self) -> NodeRole {
        self.role
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let before = self.current;
        while self
            .groups
            .get(self.current + 1)
            .is_some_and(|g| g.0 <= time.frame)
        {
            self.current += 1;
        }
        let (_, period, core) = &mut self.groups[self.current];
        if self.current != before {
            let mut e = Event::new(
                severity::INFO,
                event_code::RATE_CHANGED,
                *period,
                "rate group changed: cold switch",
            );
            e.header = Event::blank(self.role).header;
            outputs.events.push(e);
        }
        core.step(time, inputs, outputs);
    }

    /// Every rate group's core falls back: the switch to a later group keeps the backup law.
    fn fall_back(&mut self) -> bool {
        self.groups
            .iter_mut()
            .fold(true, |all, (_, _, core)| core.fall_back() && all)
    }
}

/// What the estimator subtracts for `[estimator] subtract_trim`: the plant's trimmed outputs
/// (`trim`, named `outputs`), in the order the sensors sample publishes them — the outputs
/// themselves, or with `[sensors]` each sensor's source output (by name).
fn trim_offsets(outputs: &[String], trim: &[f64], sources: Option<&[&str]>) -> Vec<f64> {
    match sources {
        None => trim.to_vec(),
        Some(sources) => sources
            .iter()
            .map(|src| {
                outputs
                    .iter()
                    .position(|n| n == src)
                    .and_then(|i| trim.get(i).copied())
                    .unwrap_or(0.0)
            })
            .collect(),
    }
}

/// The core of `role` for the period `s` gives it from the start.
fn single_core(role: NodeRole, s: &Scenario) -> anyhow::Result<Box<dyn StepCore>> {
    Ok(match role {
        NodeRole::Plant => match (&s.plant, &s.sensors) {
            (PlantConfig::Scalar(p), None) => Box::new(PlantNode::new(p)?),
            (PlantConfig::Scalar(p), Some(m)) => Box::new(PlantNode::new(p)?.with_sensors(m)?),
            (PlantConfig::Linear(p), None) => Box::new(LinearPlantNode::new(p)?),
            (PlantConfig::Linear(p), Some(m)) => {
                Box::new(LinearPlantNode::new(p)?.with_sensors(m)?)
            }
            (PlantConfig::F16(p), None) => Box::new(F16PlantNode::new(p)?),
            (PlantConfig::F16(p), Some(m)) => Box::new(F16PlantNode::new(p)?.with_sensors(m)?),
        },
        NodeRole::Estimator => {
            let node = EstimatorNode::new(&s.estimator)?;
            match (&s.plant, s.estimator.subtract_trim) {
                // The F-16 plant trims itself on construction: its trimmed state is what the
                // estimate is the deviation from — the plant publishes its state, or with
                // [sensors] each sensor measures one of its outputs, by name.
                (PlantConfig::F16(p), true) => {
                    let trim = F16PlantNode::new(p)?.trim().state;
                    let sources: Option<Vec<&str>> = s
                        .sensors
                        .as_ref()
                        .map(|set| set.sensors.iter().map(|m| m.source.as_str()).collect());
                    let offsets = trim_offsets(&p.output_names(), &trim, sources.as_deref());
                    Box::new(node.with_offsets(&offsets))
                }
                (_, true) => anyhow::bail!(
                    "estimator.subtract_trim needs an F-16 plant (the trim it subtracts)"
                ),
                (_, false) => Box::new(node),
            }
        }
        NodeRole::Controller => match &s.controller {
            ControllerConfig::Scalar(c) => Box::new(ControllerNode::new(c)?),
            ControllerConfig::InnerLoop(c) => Box::new(InnerLoopNode::new(c)?),
            ControllerConfig::StateLoop(c) => Box::new(StateLoopNode::new(c, s.period_s(role))?),
            ControllerConfig::L1(c) => Box::new(L1Node::new(c, s.period_s(role))?),
            ControllerConfig::AntiWindup(c) => Box::new(AntiWindupNode::new(c, s.period_s(role))?),
            ControllerConfig::Miac(c) => Box::new(MiacNode::new(c, s.period_s(role))?),
        },
        NodeRole::Actuator => match &s.actuator {
            ActuatorConfig::FirstOrder(a) => Box::new(ActuatorNode::new(a)?),
            ActuatorConfig::SurfaceSet(a) => {
                Box::new(SurfaceSetNode::new(a, s.period_s(NodeRole::Actuator))?)
            }
        },
        NodeRole::Scheduler | NodeRole::Logger => anyhow::bail!("{role} is not a step core"),
    })
}

/// The step-core roles in data-flow order.
pub const CORE_ROLES: [NodeRole; 4] = [
    NodeRole::Plant,
    NodeRole::Estimator,
    NodeRole::Controller,
    NodeRole::Actuator,
];

/// Every step core of the scenario, in data-flow order.
pub fn all_cores(s: &Scenario) -> anyhow::Result<Vec<Box<dyn StepCore>>> {
    CORE_ROLES.iter().map(|r| core_for(*r, s)).collect()
}

/// The core `role` flies once the scheduler moved it to its slower rate group (`[nodes.<role>]
/// on_late = "slower_rate"`), built for that group's period; `None` when it has none.
///
/// # Errors
/// The core cannot be built for the slower period (named by `slower_rate_divider`).
pub fn slower_core_for(role: NodeRole, s: &Scenario) -> anyhow::Result<Option<Box<dyn StepCore>>> {
    let Some(at) = s.slowed(role) else {
        return Ok(None);
    };
    let period = at.period_s(role);
    single_core(role, &at).map(Some).map_err(|e| {
        anyhow::anyhow!(
            "nodes.{role}.slower_rate_divider: the {role} cannot be built for its slower period of {period} s: {e:#}"
        )
    })
}

/// Every slower rate group's core of the scenario ([`slower_core_for`]), to check they can be
/// built before anything starts.
pub fn slower_cores(s: &Scenario) -> anyhow::Result<Vec<Box<dyn StepCore>>> {
    let mut cores = Vec::new();
    for role in CORE_ROLES {
        cores.extend(slower_core_for(role, s)?);
    }
    Ok(cores)
}

#[cfg(test)]
mod tests {
    use super::trim_offsets;

    #[test]
    fn the_trim_is_subtracted_from_each_sensor_by_its_source() {
        let outputs = ["vt_ft_s", "alpha_rad", "q_rad_s"].map(String::from);
        let trim = [528.1, 0.064, 0.0];
        assert_eq!(trim_offsets(&outputs, &trim, None), trim);
        // Sensors in another order, one measuring the same output twice.
        assert_eq!(
            trim_offsets(
                &outputs,
                &trim,
                Some(&["alpha_rad", "vt_ft_s", "alpha_rad"])
            ),
            [0.064, 528.1, 0.064]
        );
    }
}
