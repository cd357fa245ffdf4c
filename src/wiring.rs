//! Wiring: which component core each role runs, built from the scenario.
use crate::scenario::{ActuatorConfig, ControllerConfig, PlantConfig, Scenario};
use aeroloop_components::{
    ActuatorNode, ControllerNode, EstimatorNode, InnerLoopNode, LinearPlantNode, PlantNode,
    SurfaceSetNode,
};
use aeroloop_schemas::{NodeRole, StepCore};

/// The core of a step-core role (plant, estimator, controller, actuator).
pub fn core_for(role: NodeRole, s: &Scenario) -> anyhow::Result<Box<dyn StepCore>> {
    Ok(match role {
        NodeRole::Plant => match (&s.plant, &s.sensors) {
            (PlantConfig::Scalar(p), None) => Box::new(PlantNode::new(p)?),
            (PlantConfig::Scalar(p), Some(m)) => Box::new(PlantNode::new(p)?.with_sensors(m)?),
            (PlantConfig::Linear(p), None) => Box::new(LinearPlantNode::new(p)?),
            (PlantConfig::Linear(p), Some(m)) => {
                Box::new(LinearPlantNode::new(p)?.with_sensors(m)?)
            }
        },
        NodeRole::Estimator => Box::new(EstimatorNode::new(&s.estimator)?),
        NodeRole::Controller => match &s.controller {
            ControllerConfig::Scalar(c) => Box::new(ControllerNode::new(c)?),
            ControllerConfig::InnerLoop(c) => Box::new(InnerLoopNode::new(c)?),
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
