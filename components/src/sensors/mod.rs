//! Sensor models and sensor faults (issue 5, part 3).
//!
//! Why: an adaptive law that only ever sees the true state has not been tested. The studies fly
//! with sensor noise (study 001's GTM runs) and judge robustness against measurement delay; a
//! sensor that sticks, jumps or grows noisy mid-flight is the measurement-side counterpart of
//! the actuator and plant failures. [`SensorSet`] sits between the plant's outputs and the
//! published `Sensors` sample and applies, per channel:
//!
//! - a delay of `d` samples ([`DelayLine`], ring buffer sized at construction);
//! - a constant bias, additive white Gaussian noise of standard deviation `σ` (seeded,
//!   reproducible bit for bit: [`noise`]), and quantisation to a step (round to nearest);
//! - faults scheduled by time: `stuck` (holds the measurement of the fault time), `bias_jump`
//!   (adds a bias from `t` on), `noise_burst` (`σ × factor` in `[t, t_end]`).
//!
//! Design decision: delay first, then corruption and faults at the sample's own time — the delay
//! models the latency of the physical signal path, and a fault scheduled at `t` changes the
//! measurement published at `t`. The alternative, delaying the corrupted measurement, was
//! rejected: a scheduled fault would show `d` samples late and the scenario's fault times would
//! no longer be the times at which the loop sees the fault. Sensors sample once per call (the
//! delay counts calls), so a sensor set belongs to one node at one rate.
//!
//! ```
//! use aeroloop_components::sensors::{SensorSet, SensorSetConfig};
//! let config: SensorSetConfig = toml::from_str(r#"
//!     seed = 7
//!     sensors = [{ name = "q_gyro", source = "q", bias = 0.5, quantum = 0.25, delay_samples = 1 }]
//!     faults = [{ sensor = "q_gyro", kind = "stuck", t = 2.0 }]
//! "#)?;
//! let mut set = SensorSet::new(&config, &["q"])?;
//! let mut m = [0.0];
//! for (k, y) in [1.0, 2.0, 3.0, 4.0].into_iter().enumerate() {
//!     set.step(k as f64, &[y], &mut m)?;
//! }
//! assert_eq!(m[0], 2.5); // stuck at t = 2 on y(1) + 0.5: one sample of delay
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod config;
pub mod delay;
pub mod noise;
pub mod set;

pub use config::{
    SensorConfig, SensorFaultConfig, SensorFaultKind, SensorSetConfig, MAX_DELAY_SAMPLES,
};
pub use delay::DelayLine;
pub use noise::{GaussianNoise, SplitMix64, Xoshiro256StarStar};
pub use set::{quantise, InjectedSensorFault, SensorSet};
