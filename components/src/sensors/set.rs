//! The sensor set's step core.
use super::config::{SensorFaultKind, SensorSetConfig};
use super::delay::DelayLine;
use super::noise::{GaussianNoise, SplitMix64};
use crate::config::{into_result, InvalidConfig};
use crate::math::{check_len, LengthMismatch};

/// A resolved fault.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    Stuck { t: f64 },
    BiasJump { t: f64, bias: f64 },
    NoiseBurst { t: f64, t_end: f64, factor: f64 },
}

/// A fault given to one sensor from outside while the set runs (an operator's injection,
/// [`SensorSet::set_injected`]): the scenario's own kinds, begun and lifted at the caller's word
/// rather than at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InjectedSensorFault {
    /// The sensor repeats the measurement of its first sample under the fault.
    Stuck,
    /// This is added to every measurement (on top of the sensor's own bias and its faults').
    Bias(f64),
    /// The noise σ is multiplied by this (≥ 0).
    Noise(f64),
}

/// One channel's state.
#[derive(Debug, Clone, PartialEq)]
struct Channel {
    source: usize,
    sigma: f64,
    bias: f64,
    quantum: f64,
    delay: DelayLine,
    noise: GaussianNoise,
    faults: Vec<Fault>,
    stuck: Option<f64>,
    /// The fault injected from outside in force, and the value an injected `Stuck` holds.
    injected: Option<InjectedSensorFault>,
    injected_held: Option<f64>,
}

impl Channel {
    fn step(&mut self, t: f64, v: f64) -> f64 {
        let v = self.delay.push(v);
        // Drawn every sample, used or not: the stream stays aligned with the sample index.
        let n = self.noise.next();
        let (mut bias, mut factor, mut sticks) = (self.bias, 1.0, false);
        for f in &self.faults {
            match *f {
                Fault::Stuck { t: t0 } if t >= t0 => sticks = true,
                Fault::BiasJump { t: t0, bias: b } if t >= t0 => bias += b,
                Fault::NoiseBurst {
                    t: t0,
                    t_end,
                    factor: k,
                } if t >= t0 && t <= t_end => factor *= k,
                _ => {}
            }
        }
        let mut sticks_injected = false;
        match self.injected {
            Some(InjectedSensorFault::Stuck) => sticks_injected = true,
            Some(InjectedSensorFault::Bias(b)) => bias += b,
            Some(InjectedSensorFault::Noise(k)) => factor *= k,
            None => {}
        }
        if let Some(held) = self.stuck {
            return held;
        }
        if let (true, Some(held)) = (sticks_injected, self.injected_held) {
            return held;
        }
        let m = quantise(v + bias + self.sigma * factor * n, self.quantum);
        if sticks {
            self.stuck = Some(m);
        }
        if sticks_injected {
            self.injected_held = Some(m);
        }
        m
    }

    fn reset(&mut self) {
        self.delay.reset();
        self.noise.reset();
        self.stuck = None;
        self.injected = None;
        self.injected_held = None;
    }
}

/// `v` rounded to the nearest multiple of `q` (ties away from zero); `v` itself when `q = 0`.
#[must_use]
pub fn quantise(v: f64, q: f64) -> f64 {
    if q > 0.0 {
        (v / q).round() * q
    } else {
        v
    }
}

/// A set of sensors mapping the plant's outputs `y` to the published measurements.
///
/// Per sensor `i` with source output `s`, delay `d`, bias `b`, noise `σ` and quantum `q`, the
/// measurement at sample `k` (time `t_k`) is
///
/// `m_k = Q_q( y_s[k − d] + b + Σ b_jump(t_k) + σ · Π factor(t_k) · n_k )`,
///
/// and, once a `stuck` fault is in force, the value `m` of the first sample at or after its time,
/// forever. So the delay acts on the physical signal (transport latency) and the corruption and
/// faults act at the sample's own time: a fault at `t` changes the measurement published at `t`.
/// Noise: sensor `i`'s deviates `n_k` are the stream of [`GaussianNoise`] seeded with the `i`-th
/// output of `SplitMix64(seed)`; one deviate is drawn per sample whether or not it is used, so
/// the noise at sample `k` depends only on the seed, `i` and `k`.
///
/// Call contract:
/// - [`SensorSet::new`]`(config, outputs)` validates the config against the plant's output
///   names and allocates everything (delay rings, fault lists) once.
/// - [`SensorSet::step`]`(t, y, m)` is one sample: `y` holds the plant outputs at time `t`
///   (`outputs.len()` entries), `m` receives one measurement per sensor in config order. Call it
///   once per sample period with increasing `t`; the delay counts calls. No allocation, no clock.
/// - [`SensorSet::reset`] rewinds noise, empties delays and clears stuck values.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSet {
    channels: Vec<Channel>,
    names: Vec<String>,
    n_outputs: usize,
}

impl SensorSet {
    /// A sensor set over a plant whose outputs are named `outputs`, or every problem of
    /// `config` (including sources that name no output).
    pub fn new<S: AsRef<str>>(
        config: &SensorSetConfig,
        outputs: &[S],
    ) -> Result<Self, InvalidConfig> {
        into_result(config.validate_for(outputs))?;
        let mut seeds = SplitMix64::new(config.seed);
        let channels = config
            .sensors
            .iter()
            .map(|s| {
                let faults = config
                    .faults
                    .iter()
                    .filter(|f| f.sensor == s.name)
                    .map(|f| match f.kind {
                        SensorFaultKind::Stuck => Fault::Stuck { t: f.t },
                        SensorFaultKind::BiasJump => Fault::BiasJump {
                            t: f.t,
                            bias: f.bias.unwrap_or(0.0),
                        },
                        SensorFaultKind::NoiseBurst => Fault::NoiseBurst {
                            t: f.t,
                            t_end: f.t_end.unwrap_or(f.t),
                            factor: f.factor.unwrap_or(1.0),
                        },
                    })
                    .collect();
                Channel {
                    source: outputs
                        .iter()
                        .position(|o| o.as_ref() == s.source)
                        .unwrap_or(0),
                    sigma: s.noise_std,
                    bias: s.bias,
                    quantum: s.quantum,
                    delay: DelayLine::new(s.delay_samples as usize),
                    noise: GaussianNoise::new(seeds.next_u64()),
                    faults,
                    stuck: None,
                    injected: None,
                    injected_held: None,
                }
            })
            .collect();
        Ok(SensorSet {
            channels,
            names: config.sensors.iter().map(|s| s.name.clone()).collect(),
            n_outputs: outputs.len(),
        })
    }

    /// The sensors' names, in measurement order.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The number of sensors (entries of each measurement vector).
    #[must_use]
    pub fn len(&self) -> usize {
        self.channels.len()
    }

    /// Whether the set has no sensors (never, for a validated config).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.channels.is_empty()
    }

    /// One sample at time `t`: plant outputs `y` in, measurements `m` out.
    pub fn step(&mut self, t: f64, y: &[f64], m: &mut [f64]) -> Result<(), LengthMismatch> {
        check_len("y", self.n_outputs, y.len())?;
        check_len("measurements", self.channels.len(), m.len())?;
        for (ch, out) in self.channels.iter_mut().zip(m.iter_mut()) {
            *out = ch.step(t, y[ch.source]);
        }
        Ok(())
    }

    /// Puts sensor `i` under `fault` from its next sample on (`None`: lifts the one it is under;
    /// the same fault again changes nothing — a stuck sensor keeps its value). Returns whether
    /// there is a sensor `i`. No allocation.
    pub fn set_injected(&mut self, i: usize, fault: Option<InjectedSensorFault>) -> bool {
        let Some(ch) = self.channels.get_mut(i) else {
            return false;
        };
        if ch.injected != fault {
            ch.injected = fault;
            ch.injected_held = None;
        }
        true
    }

    /// Rewinds the noise, empties the delays and clears stuck values (and lifts injected faults).
    pub fn reset(&mut self) {
        self.channels.iter_mut().for_each(Channel::reset);
    }
}
