//! The sensor set's config and its validation.
use crate::config::{Checks, ConfigError};
use aeroloop_schemas::MAX_STATES;
use serde::{Deserialize, Serialize};

/// The longest per-sensor delay accepted, in samples (the ring buffer is sized at construction;
/// 10 000 samples is 10 s at 1 kHz, far beyond any sensor latency the studies model).
pub const MAX_DELAY_SAMPLES: u32 = 10_000;

/// A set of sensors: which plant outputs are measured, how each is corrupted, and the faults
/// scheduled on them. The measurements are published in the order of `sensors`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSetConfig {
    /// Seed of the noise. Sensor `i` draws from its own stream, the `i`-th seeded from this one
    /// (see [`super::SensorSet`]), so adding a sensor at the end leaves the others' noise alone.
    #[serde(default)]
    pub seed: u64,
    /// The sensors, 1..=`MAX_STATES` of them.
    pub sensors: Vec<SensorConfig>,
    /// Faults scheduled by time.
    #[serde(default)]
    pub faults: Vec<SensorFaultConfig>,
}

/// One measured channel: `m = Q(y_src[k − d] + bias + σ n_k)`, where `Q` rounds to the nearest
/// multiple of `quantum` and `n_k` is a unit normal deviate.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// The sensor's name (unique in the set; faults refer to it).
    pub name: String,
    /// The plant output it measures, by the plant's output name.
    pub source: String,
    /// Standard deviation `σ` of the additive white Gaussian noise (≥ 0; 0 = none).
    #[serde(default)]
    pub noise_std: f64,
    /// Constant bias added to every sample.
    #[serde(default)]
    pub bias: f64,
    /// Quantisation step (≥ 0; 0 = none): outputs are rounded to the nearest multiple.
    #[serde(default)]
    pub quantum: f64,
    /// Delay `d` in samples (`0..=MAX_DELAY_SAMPLES`): the sensor reads the source as it was
    /// `d` calls earlier.
    #[serde(default)]
    pub delay_samples: u32,
}

/// Which fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorFaultKind {
    /// From `t` on the sensor repeats the measurement it produced at the first sample at or
    /// after `t`.
    Stuck,
    /// From `t` on `bias` is added (on top of the sensor's own bias).
    BiasJump,
    /// In `[t, t_end]` the noise `σ` is multiplied by `factor`.
    NoiseBurst,
}

/// A fault on one sensor, scheduled by time. TOML:
/// `{ sensor = "q", kind = "bias_jump", t = 13.0, bias = 0.02 }`,
/// `{ sensor = "q", kind = "noise_burst", t = 5.0, t_end = 6.0, factor = 10.0 }`,
/// `{ sensor = "q", kind = "stuck", t = 13.0 }`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFaultConfig {
    /// The sensor's name.
    pub sensor: String,
    /// Which fault.
    pub kind: SensorFaultKind,
    /// When it begins, s (inclusive: in force at every sample time `≥ t`).
    pub t: f64,
    /// `bias_jump` only: the added bias.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bias: Option<f64>,
    /// `noise_burst` only: when it ends, s (inclusive), `≥ t`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub t_end: Option<f64>,
    /// `noise_burst` only: the factor on `σ`, ≥ 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub factor: Option<f64>,
}

impl SensorSetConfig {
    /// Every problem of this config on its own (empty when valid). Sources are checked against a
    /// plant by [`SensorSetConfig::validate_for`].
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if self.sensors.is_empty() {
            c.fail("sensors", "must list at least one sensor");
        } else if self.sensors.len() > MAX_STATES {
            c.fail(
                "sensors",
                &format!(
                    "has {} sensors, more than the capacity of {MAX_STATES} \
                     (aeroloop_schemas::MAX_STATES)",
                    self.sensors.len()
                ),
            );
        }
        for (i, s) in self.sensors.iter().enumerate() {
            let key = format!("sensors[{i}]");
            if s.name.is_empty() {
                c.fail(&format!("{key}.name"), "must not be empty");
            } else if self.sensors[..i].iter().any(|o| o.name == s.name) {
                c.fail(
                    &format!("{key}.name"),
                    &format!("`{}` appears twice", s.name),
                );
            }
            if s.source.is_empty() {
                c.fail(&format!("{key}.source"), "must not be empty");
            }
            c.non_negative(&format!("{key}.noise_std"), s.noise_std);
            c.finite(&format!("{key}.bias"), s.bias);
            c.non_negative(&format!("{key}.quantum"), s.quantum);
            if s.delay_samples > MAX_DELAY_SAMPLES {
                c.fail(
                    &format!("{key}.delay_samples"),
                    &format!("must be <= {MAX_DELAY_SAMPLES}, got {}", s.delay_samples),
                );
            }
        }
        for (i, f) in self.faults.iter().enumerate() {
            self.validate_fault(&mut c, &format!("faults[{i}]"), f);
        }
        c.finish()
    }

    fn validate_fault(&self, c: &mut Checks, key: &str, f: &SensorFaultConfig) {
        if !self.sensors.iter().any(|s| s.name == f.sensor) {
            let names: Vec<&str> = self.sensors.iter().map(|s| s.name.as_str()).collect();
            c.fail(
                &format!("{key}.sensor"),
                &format!(
                    "no sensor named `{}` (sensors: {})",
                    f.sensor,
                    names.join(", ")
                ),
            );
        }
        c.finite(&format!("{key}.t"), f.t);
        let wants = |field: &str| -> bool {
            matches!(
                (f.kind, field),
                (SensorFaultKind::BiasJump, "bias")
                    | (SensorFaultKind::NoiseBurst, "t_end" | "factor")
            )
        };
        for (field, value) in [("bias", f.bias), ("t_end", f.t_end), ("factor", f.factor)] {
            let field_key = format!("{key}.{field}");
            match (wants(field), value) {
                (true, None) => c.fail(
                    &field_key,
                    &format!("is required by a `{}` fault", kind_name(f.kind)),
                ),
                (false, Some(_)) => c.fail(
                    &field_key,
                    &format!("does not apply to a `{}` fault", kind_name(f.kind)),
                ),
                (true, Some(v)) => match field {
                    "bias" => {
                        c.finite(&field_key, v);
                    }
                    "t_end" => {
                        c.finite_and(&field_key, v, v >= f.t || !f.t.is_finite(), "must be >= t")
                    }
                    _ => c.non_negative(&field_key, v),
                },
                (false, None) => {}
            }
        }
    }

    /// [`SensorSetConfig::validate`] plus: every sensor's `source` names one of `outputs` (the
    /// plant's output names, e.g. [`crate::linear::LinearPlant::output_names`]).
    #[must_use]
    pub fn validate_for<S: AsRef<str>>(&self, outputs: &[S]) -> Vec<ConfigError> {
        let mut errors = self.validate();
        for (i, s) in self.sensors.iter().enumerate() {
            if !s.source.is_empty() && !outputs.iter().any(|o| o.as_ref() == s.source) {
                let names: Vec<&str> = outputs.iter().map(AsRef::as_ref).collect();
                errors.push(ConfigError::new(
                    format!("sensors[{i}].source"),
                    format!(
                        "no plant output named `{}` (outputs: {})",
                        s.source,
                        names.join(", ")
                    ),
                ));
            }
        }
        errors
    }
}

fn kind_name(kind: SensorFaultKind) -> &'static str {
    match kind {
        SensorFaultKind::Stuck => "stuck",
        SensorFaultKind::BiasJump => "bias_jump",
        SensorFaultKind::NoiseBurst => "noise_burst",
    }
}
