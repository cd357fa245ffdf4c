//! The names of a run's signals, read off its scenario for the log's header.
//!
//! The log then explains itself: `log export`, `log plot` and the topic tools call every array
//! entry what the scenario calls it (see `aeroloop_runtime::log` `signals`). The names are the
//! ones the scenario's author already uses — the plant's outputs (the F-16's `phi_rad`,
//! `q_rad_s`, a linear plant's `outputs`), the `[sensors]` set's names, the surface set's
//! virtual controls and surfaces — and the controller's tracked channels
//! are the measurements it indexes (`rate_indices`, `state_indices`, `output`).
use crate::scenario::{ActuatorConfig, ControllerConfig, PlantConfig, Scenario};
use aeroloop_components::linear::LinearPlant;
use aeroloop_schemas::record::{unit_of, Signal, SignalNames};

impl Scenario {
    /// The names of every signal this scenario's blocks publish.
    #[must_use]
    pub fn signal_names(&self) -> SignalNames {
        let outputs: Vec<Signal> = match &self.plant {
            PlantConfig::Scalar(_) => vec![Signal::with_unit("x", "")],
            PlantConfig::Linear(p) => LinearPlant::new(p)
                .map(|lp| lp.output_names().iter().map(|n| Signal::named(n)).collect())
                .unwrap_or_default(),
            PlantConfig::F16(p) => p.output_names().iter().map(|n| Signal::named(n)).collect(),
        };
        // A sensor is called by its own name, in the unit of the output it measures.
        let sensors: Vec<Signal> = match &self.sensors {
            Some(set) => set
                .sensors
                .iter()
                .map(|s| Signal::with_unit(&s.name, unit_of(&s.source)))
                .collect(),
            None => outputs,
        };
        let pick = |indices: &[usize]| -> Vec<Signal> {
            indices
                .iter()
                .map(|i| sensors.get(*i).cloned().unwrap_or_default())
                .collect()
        };
        let (tracked, references) = match &self.controller {
            ControllerConfig::Scalar(_) => (pick(&[0]), pick(&[0])),
            // One reference per rate axis: the pilot's rate command.
            ControllerConfig::InnerLoop(c) => (pick(&c.rate_indices), pick(&c.rate_indices)),
            ControllerConfig::StateLoop(c) => (pick(&c.state_indices), Vec::new()),
            ControllerConfig::L1(c) => (pick(&c.state_indices), Vec::new()),
            ControllerConfig::AntiWindup(c) => (pick(&c.state_indices), Vec::new()),
            ControllerConfig::Miac(c) => (pick(&[c.output]), pick(&[c.output])),
        };
        let mut parameters = Vec::new();
        if self.estimator.epsilon.is_some() {
            parameters.push(Signal::with_unit("epsilon", ""));
        }
        // An identified channel's θ̂ = [a1 … a_na, b1 … b_nb] of its output (study 004 eq. 2).
        for ch in &self.estimator.ident {
            let y = sensors
                .get(ch.output)
                .map_or_else(|| format!("y{}", ch.output), |s| s.name.clone());
            parameters.extend((1..=ch.na).map(|j| Signal::with_unit(&format!("{y}_a{j}"), "")));
            parameters.extend((1..=ch.nb).map(|j| Signal::with_unit(&format!("{y}_b{j}"), "")));
        }
        let (commands, surfaces) = match &self.actuator {
            ActuatorConfig::FirstOrder(_) => (
                vec![Signal::with_unit("u_c", "")],
                vec![Signal::with_unit("u", "")],
            ),
            // Surface positions and limits are in degrees (`min_deg`, `rate_limit_deg_s`).
            ActuatorConfig::SurfaceSet(set) => (
                set.virtual_controls
                    .iter()
                    .map(|n| Signal::with_unit(n, unit_of(n)))
                    .collect(),
                set.surfaces
                    .iter()
                    .map(|s| Signal::with_unit(&s.name, "deg"))
                    .collect(),
            ),
        };
        SignalNames {
            // An estimate of deviations from trim says so: d_alpha_rad is α − α_trim.
            estimate: if self.estimator.subtract_trim {
                sensors
                    .iter()
                    .map(|s| Signal::with_unit(&format!("d_{}", s.name), &s.unit))
                    .collect()
            } else {
                sensors.clone()
            },
            sensors,
            parameters,
            commands,
            surfaces,
            tracked,
            references,
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::scenario::load;
    use std::path::Path;

    fn names_of(file: &str) -> aeroloop_schemas::record::SignalNames {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("deploy")
            .join(file);
        load(&path).expect("loads").value.signal_names()
    }

    #[test]
    fn the_f16_flights_signals_are_the_models_outputs_and_the_surface_sets_names() {
        let n = names_of("f16-ocm-stab-jam.toml");
        let sensors: Vec<&str> = n.sensors.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(sensors[3], "phi_rad");
        assert_eq!(n.sensors[7].unit, "rad/s");
        assert_eq!(n.sensors.len(), 13);
        let tracked: Vec<&str> = n.tracked.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(tracked, ["p_rad_s", "q_rad_s", "r_rad_s"]);
        let surfaces: Vec<(&str, &str)> = n
            .surfaces
            .iter()
            .map(|s| (s.name.as_str(), s.unit.as_str()))
            .collect();
        assert_eq!(
            surfaces,
            [
                ("elevator_left", "deg"),
                ("elevator_right", "deg"),
                ("aileron", "deg"),
                ("rudder", "deg")
            ]
        );
        let commands: Vec<&str> = n.commands.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(commands, ["elevator", "aileron", "rudder"]);
    }

    #[test]
    fn the_scalar_benchmark_names_its_one_state_and_its_estimated_epsilon() {
        let n = names_of("scalar-ocm-epsilon.toml");
        assert_eq!(n.sensors[0].name, "x");
        assert_eq!(n.tracked[0].name, "x");
        assert_eq!(n.parameters[0].name, "epsilon");
        assert_eq!(n.commands[0].name, "u_c");
    }

    #[test]
    fn identified_channels_name_their_coefficients_by_their_output() {
        let n = names_of("linear-miac-rst.toml");
        assert!(!n.parameters.is_empty());
        assert!(n.parameters[0].name.ends_with("_a1"), "{:?}", n.parameters);
        assert!(n.parameters.iter().any(|p| p.name.ends_with("_b1")));
    }
}
