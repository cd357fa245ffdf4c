//! Wiring: which component core each role runs, built from the scenario.
use crate::scenario::{ActuatorConfig, ControllerConfig, PlantConfig, Scenario};
use aeroloop_components::{
    ActuatorNode, AntiWindupNode, ControllerNode, EstimatorNode, F16PlantNode, InnerLoopNode,
    L1Node, LinearPlantNode, MiacNode, PlantNode, StateLoopNode, SurfaceSetNode,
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
            (PlantConfig::F16(p), None) => Box::new(F16PlantNode::new(p)?),
            (PlantConfig::F16(p), Some(m)) => Box::new(F16PlantNode::new(p)?.with_sensors(m)?),
        },
        NodeRole::Estimator => Box::new(EstimatorNode::new(&s.estimator)?),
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
