//! Topic and node names: one name for one thing across code, configs, logs and docs.
use serde::{Deserialize, Serialize};

/// The roles of the six processes of a run.
#[repr(u16)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NodeRole {
    /// Owns time: publishes ticks, enforces the lockstep barrier.
    Scheduler = 0,
    /// The plant simulation; publishes sensors.
    Plant = 1,
    /// The state estimator; publishes the estimate.
    Estimator = 2,
    /// The adaptive controller; publishes actuator commands and telemetry.
    Controller = 3,
    /// The actuator model; publishes surface positions.
    Actuator = 4,
    /// Writes every sample of every topic to the log.
    Logger = 5,
}

/// Every role, in the order data flows within a tick.
pub const NODE_ROLES: [NodeRole; 6] = [
    NodeRole::Scheduler,
    NodeRole::Plant,
    NodeRole::Estimator,
    NodeRole::Controller,
    NodeRole::Actuator,
    NodeRole::Logger,
];

impl NodeRole {
    /// The role's name as used in commands, configs, service names and logs.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            NodeRole::Scheduler => "scheduler",
            NodeRole::Plant => "plant",
            NodeRole::Estimator => "estimator",
            NodeRole::Controller => "controller",
            NodeRole::Actuator => "actuator",
            NodeRole::Logger => "logger",
        }
    }

    /// Parses a role name.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        NODE_ROLES.iter().copied().find(|r| r.name() == name)
    }

    /// The role for a numeric id (as stored in [`crate::Header::source`]).
    #[must_use]
    pub fn from_id(id: u16) -> Option<Self> {
        NODE_ROLES.get(usize::from(id)).copied()
    }

    /// The bit of this role in a tick's run mask.
    #[must_use]
    pub fn bit(self) -> u32 {
        1 << (self as u32)
    }
}

impl core::fmt::Display for NodeRole {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

/// A published topic. Heartbeats and events have one publisher per node; the header's `source`
/// tells them apart.
#[repr(u16)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Topic {
    /// [`crate::Tick`], from the scheduler.
    Tick = 1,
    /// [`crate::Sensors`], from the plant.
    Sensors = 2,
    /// [`crate::Estimate`], from the estimator.
    Estimate = 3,
    /// [`crate::ActuatorCommand`], from the controller.
    ActuatorCommand = 4,
    /// [`crate::SurfacePositions`], from the actuator.
    SurfacePositions = 5,
    /// [`crate::ControllerTelemetry`], from the controller.
    ControllerTelemetry = 6,
    /// [`crate::Heartbeat`], from every node.
    Heartbeat = 7,
    /// [`crate::Event`], from any node.
    Event = 8,
    /// [`crate::CoreState`], from a step node that is restarted on failure: what its core has
    /// learned, for the launcher to warm-start its successor with. Not a logged topic (not in
    /// [`Topic::ALL`]): it is the launcher's, and the log already has what the core did.
    CoreState = 9,
}

impl Topic {
    /// Every topic, in the canonical order the logger writes a frame's records.
    pub const ALL: [Topic; 8] = [
        Topic::Tick,
        Topic::Sensors,
        Topic::Estimate,
        Topic::ActuatorCommand,
        Topic::SurfacePositions,
        Topic::ControllerTelemetry,
        Topic::Heartbeat,
        Topic::Event,
    ];

    /// The topic's name as used in service names, logs and exports.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Topic::Tick => "tick",
            Topic::Sensors => "sensors",
            Topic::Estimate => "estimate",
            Topic::ActuatorCommand => "actuator_command",
            Topic::SurfacePositions => "surface_positions",
            Topic::ControllerTelemetry => "controller_telemetry",
            Topic::Heartbeat => "heartbeat",
            Topic::Event => "event",
            Topic::CoreState => "core_state",
        }
    }

    /// The topic for a numeric id (as stored in a log record or a header's `schema_id`).
    #[must_use]
    pub fn from_id(id: u16) -> Option<Self> {
        Self::ALL.iter().copied().find(|t| *t as u16 == id)
    }

    /// The topic for a name.
    #[must_use]
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.iter().copied().find(|t| t.name() == name)
    }

    /// The node that publishes this topic (None: every node publishes its own).
    #[must_use]
    pub fn producer(self) -> Option<NodeRole> {
        match self {
            Topic::Tick => Some(NodeRole::Scheduler),
            Topic::Sensors => Some(NodeRole::Plant),
            Topic::Estimate => Some(NodeRole::Estimator),
            Topic::ActuatorCommand | Topic::ControllerTelemetry => Some(NodeRole::Controller),
            Topic::SurfacePositions => Some(NodeRole::Actuator),
            Topic::Heartbeat | Topic::Event | Topic::CoreState => None,
        }
    }
}

impl core::fmt::Display for Topic {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for r in NODE_ROLES {
            assert_eq!(NodeRole::from_name(r.name()), Some(r));
            assert_eq!(NodeRole::from_id(r as u16), Some(r));
        }
        for t in Topic::ALL {
            assert_eq!(Topic::from_name(t.name()), Some(t));
            assert_eq!(Topic::from_id(t as u16), Some(t));
        }
        assert_eq!(NodeRole::from_name("autopilot"), None);
        assert_eq!(Topic::from_id(0), None);
        // Not logged: no log record names it.
        assert_eq!(Topic::from_id(Topic::CoreState as u16), None);
    }
}
