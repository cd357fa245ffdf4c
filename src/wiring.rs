//! Wiring: which component core each role runs, built from the scenario.
use crate::scenario::Scenario;
use aeroloop_components::{ActuatorNode, ControllerNode, EstimatorNode, PlantNode};
use aeroloop_schemas::{NodeRole, StepCore};

/// The core of a step-core role (plant, estimator, controller, actuator).
pub fn core_for(role: NodeRole, s: &Scenario) -> anyhow::Result<Box<dyn StepCore>> {
    Ok(match role {
        NodeRole::Plant => Box::new(PlantNode::new(&s.plant)?),
        NodeRole::Estimator => Box::new(EstimatorNode::new(&s.estimator)?),
        NodeRole::Controller => Box::new(ControllerNode::new(&s.controller)?),
        NodeRole::Actuator => Box::new(ActuatorNode::new(&s.actuator)?),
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
