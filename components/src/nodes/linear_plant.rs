//! The linear state-space plant ([`crate::linear::LinearPlant`]) as the plant node.
//!
//! Which sample entries mean what is fixed by the config (the plant's output names, which
//! `[sensors]` refer to), not by the runtime.
use super::common::{node_event, publish_measured, set_sensor_faults, PartFaults};
use crate::config::{ConfigError, InvalidConfig};
use crate::linear::{LinearPlant, LinearPlantConfig};
use crate::sensors::{SensorSet, SensorSetConfig};
use aeroloop_schemas::{
    event_code, severity, FrameTime, Inputs, NodeRole, Outputs, PartFault, StepCore, MAX_STATES,
    MAX_SURFACES,
};

/// The linear plant as a node: surface positions in (one per plant input, in order), outputs
/// `y = C x + D u` out as sensors.
///
/// Contract: before the first surface sample the inputs are zero. The first step outputs `y(x0)`;
/// every later step integrates `[t − dt, t]` with the surfaces held, then outputs `y(t)`. A surface
/// sample of the wrong length is not used (an event is raised; the last inputs are held).
#[derive(Debug, Clone)]
pub struct LinearPlantNode {
    core: LinearPlant,
    u: [f64; MAX_SURFACES],
    started: bool,
    sensors: Option<SensorSet>,
    /// The sensor faults injected from outside.
    part_faults: PartFaults,
}

impl LinearPlantNode {
    /// A plant node, or every problem of `config` (including more outputs than a sensor sample
    /// holds).
    pub fn new(config: &LinearPlantConfig) -> Result<Self, InvalidConfig> {
        let core = LinearPlant::new(config)?;
        if core.n_outputs() > MAX_STATES || core.n_inputs() > MAX_SURFACES {
            return Err(InvalidConfig {
                errors: vec![ConfigError::new(
                    "c",
                    format!(
                        "{} outputs and {} inputs exceed the samples' {MAX_STATES} and {MAX_SURFACES}",
                        core.n_outputs(),
                        core.n_inputs()
                    ),
                )],
            });
        }
        Ok(LinearPlantNode {
            core,
            u: [0.0; MAX_SURFACES],
            started: false,
            sensors: None,
            part_faults: PartFaults::new(true),
        })
    }

    /// Measures the outputs through `config`'s sensors (noise, bias, quantisation, delay, faults)
    /// instead of publishing them exactly; every problem of `config` against the plant's output
    /// names otherwise.
    pub fn with_sensors(mut self, config: &SensorSetConfig) -> Result<Self, InvalidConfig> {
        self.sensors = Some(SensorSet::new(config, self.core.output_names())?);
        Ok(self)
    }
}

impl StepCore for LinearPlantNode {
    fn role(&self) -> NodeRole {
        NodeRole::Plant
    }

    fn set_part_faults(&mut self, faults: &[PartFault]) {
        set_sensor_faults(&mut self.part_faults, &mut self.sensors, faults);
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        let m = self.core.n_inputs();
        if let Some(s) = inputs.surfaces.as_ref() {
            if s.effective_values().len() == m {
                self.u[..m].copy_from_slice(s.effective_values());
            } else {
                outputs.events.push(node_event(
                    NodeRole::Plant,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    s.effective_values().len() as f64,
                    "surfaces: wrong length",
                ));
            }
        }
        if self.started {
            if self
                .core
                .step(time.t - time.dt, time.dt, &self.u[..m])
                .is_err()
            {
                return;
            }
        } else {
            self.started = true;
        }
        let mut y = [0.0; MAX_STATES];
        let p = self.core.n_outputs();
        if self.core.output(&self.u[..m], &mut y[..p]).is_err() {
            return;
        }
        publish_measured(
            &mut self.sensors,
            &mut self.part_faults,
            time.t,
            &y[..p],
            outputs,
        );
    }
}
