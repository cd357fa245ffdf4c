//! The scenario file: runtime sections and component configs, loaded and validated once.
use aeroloop_components::{
    ConfigError, FirstOrderActuatorConfig, PassThroughEstimatorConfig, ScalarControllerConfig,
    ScalarPlantConfig,
};
use aeroloop_runtime::scenario::{
    self as loader, FaultSection, Loaded, NodesSection, RunSection, ScenarioLoadError,
    SchedulerSection, ValueError,
};
use aeroloop_runtime::shell::NodeContext;
use aeroloop_runtime::topology::{standard_links, Topology};
use aeroloop_runtime::transport::RunId;
use aeroloop_schemas::{NodeRole, NODE_ROLES};
use serde::Deserialize;
use std::path::Path;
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
    /// `[plant]`.
    pub plant: ScalarPlantConfig,
    /// `[actuator]`.
    pub actuator: FirstOrderActuatorConfig,
    /// `[estimator]`.
    #[serde(default)]
    pub estimator: PassThroughEstimatorConfig,
    /// `[controller]`.
    pub controller: ScalarControllerConfig,
    /// `[[fault]]`: injected faults (integration tests).
    #[serde(default)]
    pub fault: Vec<FaultSection>,
}

fn component(errors: Vec<ConfigError>, table: &str) -> impl Iterator<Item = ValueError> + '_ {
    errors.into_iter().map(move |e| {
        let e = e.within(table);
        ValueError::new(e.key, e.reason)
    })
}

impl Scenario {
    /// Every problem of the scenario's values.
    #[must_use]
    pub fn validate(&self) -> Vec<ValueError> {
        let mut out = Vec::new();
        out.extend(self.run.validate("run"));
        out.extend(self.scheduler.validate("scheduler"));
        out.extend(self.nodes.validate("nodes"));
        out.extend(FaultSection::validate_all(&self.fault, "fault"));
        out.extend(component(self.plant.validate(), "plant"));
        out.extend(component(self.actuator.validate(), "actuator"));
        out.extend(component(self.estimator.validate(), "estimator"));
        out.extend(component(self.controller.validate(), "controller"));
        let cpus = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
        for role in NODE_ROLES {
            if let Some(cpu) = self.nodes.get(role).cpu.filter(|c| *c >= cpus) {
                out.push(ValueError::new(
                    format!("nodes.{role}.cpu"),
                    format!(
                        "CPU {cpu} does not exist on this machine (CPUs 0..{})",
                        cpus - 1
                    ),
                ));
            }
        }
        if let Err(e) = self.topology() {
            out.push(ValueError::new("scheduler", e.to_string()));
        }
        out
    }

    /// The rate groups and links of this scenario.
    pub fn topology(&self) -> Result<Topology, aeroloop_runtime::topology::TopologyError> {
        let mut dividers = [1u32; NODE_ROLES.len()];
        for role in NODE_ROLES {
            dividers[role as usize] = self.nodes.get(role).rate_divider;
        }
        Topology::new(
            self.scheduler.base_rate_hz,
            dividers,
            standard_links(),
            self.run.duration_s,
        )
    }

    /// What a node process of run `run` needs; `cpu` overrides the scenario's pinning.
    pub fn node_context(
        &self,
        run: &RunId,
        role: NodeRole,
        cpu: Option<usize>,
    ) -> anyhow::Result<NodeContext> {
        Ok(NodeContext {
            run: run.clone(),
            topology: self.topology()?,
            watchdog: Duration::from_millis(self.scheduler.watchdog_ms),
            faults: self.fault.clone(),
            cpu: cpu.or(self.nodes.get(role).cpu),
        })
    }
}

/// Loads and validates the scenario at `path`.
pub fn load(path: &Path) -> Result<Loaded<Scenario>, ScenarioLoadError> {
    loader::load(path, Scenario::validate)
}
