//! Per-surface actuator models, exact limits, scheduled failures and surface sets (issue 5,
//! part 4).
//!
//! Why: the studies' failures are actuator failures — study 000's `[B]` case jams the left
//! stabilator at +2.5° from trim, study 001 slows the elevator down by ε — and anti-windup laws
//! need to know when a surface saturates. So every surface is a pure step core with its own
//! dynamics, exact position and rate limits with flags, and a failure schedule, and a
//! [`SurfaceSet`] sits between the controller's virtual controls and the plant's effective
//! controls.
//!
//! - [`config`](mod@config): [`ActuatorModelConfig`] (first-order `u̇ = λ(u_c − u)`, second-order
//!   `(ω_n, ζ)`, the fourth-order-with-delay of study 000), [`SurfaceConfig`], [`FailureConfig`],
//!   [`SurfaceSetConfig`] — serde with `deny_unknown_fields`, `validate()` naming every bad key.
//! - [`FirstOrderActuator`]: study 001's `u̇ = ελ(u − u_c)`, exact under ZOH, no limits.
//! - [`Surface`]: one surface (model → limiter → failures), [`SurfaceOutput`] with the flags.
//! - [`SurfaceSet`]: allocation `u_c = M_a v`, surfaces, effective map `δ_eff = M_e diag(k) u`.
//! - [`f16_split_elevator`]: the F-16 with its elevator split into left and right halves.
//!
//! Integration: every model is linear with the command held over the frame, so it is integrated
//! **exactly under ZOH** (discrete matrices precomputed at construction with
//! [`crate::math::zoh`], one set per bandwidth a slow-down failure needs). The transport delay is
//! a fixed ring buffer of [`MAX_DELAY_SAMPLES`] commands: a delay of `m + f` frames
//! (`0 ≤ f < 1`) is exact too (the delayed command switches at `f·dt` inside the frame, integrated
//! as two sub-intervals), and the maximum is `(MAX_DELAY_SAMPLES − 2)·dt` ([`max_delay_s`]: 0.126 s
//! at 1 kHz, 1.26 s at 100 Hz); a longer delay is refused at validation
//! (`surfaces[i].model.delay_s`).
//!
//! Loss of effectiveness applies to the **position** the plant sees (`δ_eff = k·u`), not to a
//! moment: the plant's tables then produce whatever force and moment that deflection gives, so
//! `k` scales the moment exactly where the aerodynamics are linear in the deflection.
//!
//! # Asymmetric moment of a split elevator
//! The F-16's horizontal tails are two all-moving stabilators; Stevens & Lewis model one
//! elevator. With halves `δ_L`, `δ_R` (positive trailing edge down), each half gives half the
//! tail lift per degree, `½ C_Lh,δ q̄ S δ_i`, at a spanwise arm `∓y_h`. Summing:
//! - pitch: the tail lift is `C_Lh,δ q̄ S (δ_L + δ_R)/2`, so the **effective elevator is the mean**
//!   `δ_e = (δ_L + δ_R)/2` (exact where the tables are linear in δe; the S&L tables are mildly
//!   nonlinear, so the mean is a first-order approximation);
//! - roll: `C_l = C_Lh,δ (y_h / b) Δδ_asym`, `Δδ_asym = (δ_L − δ_R)/2` (more lift on the left
//!   rolls right wing down, positive). Expressed as an **equivalent aileron deflection**
//!   `Δδ_a = k_asym Δδ_asym` with `k_asym = C_Lh,δ (y_h/b) / C_lδa`.
//!
//! Numbers ([`F16_ASYMMETRIC_TAIL_AILERON_EQUIVALENT`]): `C_mδe ≈ −0.0097 /deg` (S&L `CM` table,
//! α = 0–5°, slope over δe = ±12°), tail arm `l_t ≈ 16 ft` and half-tail lift centroid
//! `y_h ≈ 4 ft` (F-16 geometry, assumed), `c̄ = 11.32 ft`, `b = 30 ft`: `C_Lh,δ = −C_mδe c̄/l_t ≈
//! 0.0069 /deg`, `C_l/Δδ_asym ≈ 0.00092 /deg`; `C_lδa = dlda/20 ≈ −0.0026 /deg` (S&L `dlda`,
//! α = 5°, β = 0), hence `k_asym ≈ −0.35` (negative: S&L's positive aileron rolls left). Not
//! modelled: the yawing moment and side force of a differential tail, and the drag asymmetry.
//!
//! Design decision: failures act inside the surface core, between model and limiter, and are
//! scheduled by time in the config. The alternative — a separate "failure injector" that rewrites
//! commands — was rejected: a jam or a float is not a command (the surface stops following any
//! command) and a slow-down changes the dynamics, not the input.
//!
//! ```
//! use aeroloop_components::actuators::{f16_split_elevator, ActuatorModelConfig, SurfaceSet};
//! let model = ActuatorModelConfig::FirstOrder { lambda_per_s: 20.2, delay_s: 0.0 };
//! let config = f16_split_elevator(model);
//! assert!(config.validate().is_empty());
//! let mut set = SurfaceSet::new(&config, 0.01)?;
//! // Virtual [elevator, aileron, rudder] = [2, 0, 0]: both halves go to 2°, no roll.
//! let mut out = set.step(0.0, 0.01, &[2.0, 0.0, 0.0])?;
//! for k in 1..300 {
//!     out = set.step(k as f64 * 0.01, 0.01, &[2.0, 0.0, 0.0])?;
//! }
//! assert!((out.effective()[0] - 2.0).abs() < 1e-9 && out.effective()[1].abs() < 1e-12);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
pub mod config;
mod first_order;
mod model;
mod set;
mod surface;

pub use config::{
    max_delay_s, ActuatorModelConfig, CommandTimeoutConfig, FailureConfig, FailureMode,
    HardOverDirection, SecondOrderSection, SurfaceConfig, SurfaceSetConfig,
};
pub use first_order::{ActuatorState, FirstOrderActuator, FirstOrderActuatorConfig};
pub use set::{SurfaceSet, SurfaceSetOutput};
pub use surface::{ActiveFailure, InjectedSurfaceFault, Surface, SurfaceOutput};

/// Capacity of each surface's delay ring buffer, in commands; the maximum delay is
/// `(MAX_DELAY_SAMPLES − 2)·dt` ([`max_delay_s`]).
pub const MAX_DELAY_SAMPLES: usize = 128;

/// Most failures one surface can have scheduled.
pub const MAX_FAILURES_PER_SURFACE: usize = 4;

/// A failure with onset `at_s` acts in frames starting at `t ≥ at_s − TIME_TOLERANCE_S`, so
/// onsets on frame boundaries computed as `k·dt` are not missed by rounding.
pub const TIME_TOLERANCE_S: f64 = 1e-9;

/// Relative tolerance between a step's `dt` and the construction period.
pub const PERIOD_TOLERANCE: f64 = 1e-9;

/// Equivalent aileron deflection per degree of asymmetric stabilator `(δ_L − δ_R)/2` on the
/// Stevens & Lewis F-16 (derivation in the module docs): `δ_a,eq = −0.35 · (δ_L − δ_R)/2`.
pub const F16_ASYMMETRIC_TAIL_AILERON_EQUIVALENT: f64 = -0.35;

/// A step of a surface or a set was refused; the state is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ActuatorStepError {
    /// `dt` is not the period the discrete matrices (and the delay line) were built for.
    #[error("dt = {got} s, but the actuators were built for dt = {expected} s")]
    PeriodMismatch {
        /// The construction period, s.
        expected: f64,
        /// The `dt` given, s.
        got: f64,
    },
    /// The frame start time is NaN or infinite.
    #[error("t = {t} is not finite")]
    NonFiniteTime {
        /// The time given.
        t: f64,
    },
    /// A command is NaN or infinite.
    #[error("command {value} for surface {surface} is not finite")]
    NonFiniteCommand {
        /// The surface's index (0 for a single [`Surface`]).
        surface: usize,
        /// The value.
        value: f64,
    },
    /// A command slice has the wrong length.
    #[error("expected {expected} commands, got {got}")]
    LengthMismatch {
        /// Virtual controls (for [`SurfaceSet::step`]) or surfaces.
        expected: usize,
        /// The length given.
        got: usize,
    },
}

/// The Stevens & Lewis F-16 with its elevator split into two stabilator halves, every surface
/// driven by `model`:
///
/// - surfaces `elevator_left`, `elevator_right` (±25°, 60 °/s), `aileron` (±21.5°, 80 °/s),
///   `rudder` (±30°, 120 °/s) — the deflection limits and rate limits of NASA TP-1538 (Nguyen
///   et al., 1979), as the table file's `[constants]` also gives them (a test keeps the two
///   equal);
/// - virtual controls `[elevator, aileron, rudder]`; both halves are commanded with the virtual
///   elevator (the aileron surface stands for S&L's differential aileron);
/// - effective controls `[elevator_deg, aileron_deg, rudder_deg]` (the F-16's controls 1–3;
///   throttle is not a surface): `δ_e = (δ_L + δ_R)/2`,
///   `δ_a = δ_aileron + k_asym (δ_L − δ_R)/2` with `k_asym` =
///   [`F16_ASYMMETRIC_TAIL_AILERON_EQUIVALENT`], `δ_r = δ_rudder`.
///
/// Add `failures` to fly study 000's `[B]` case, e.g. `elevator_left` jammed at trim + 2.5° from
/// 13 s ([`FailureMode::Jam`] with `angle_deg = trim + 2.5`).
#[must_use]
pub fn f16_split_elevator(model: ActuatorModelConfig) -> SurfaceSetConfig {
    let surface = |name: &str, limit: f64, rate: f64| SurfaceConfig {
        name: name.to_owned(),
        model,
        min_deg: -limit,
        max_deg: limit,
        rate_limit_deg_s: rate,
        initial_deg: 0.0,
    };
    let k = F16_ASYMMETRIC_TAIL_AILERON_EQUIVALENT;
    SurfaceSetConfig {
        virtual_controls: vec!["elevator".into(), "aileron".into(), "rudder".into()],
        effective_controls: vec![
            "elevator_deg".into(),
            "aileron_deg".into(),
            "rudder_deg".into(),
        ],
        surfaces: vec![
            surface("elevator_left", 25.0, 60.0),
            surface("elevator_right", 25.0, 60.0),
            surface("aileron", 21.5, 80.0),
            surface("rudder", 30.0, 120.0),
        ],
        allocation: vec![
            vec![1.0, 0.0, 0.0],
            vec![1.0, 0.0, 0.0],
            vec![0.0, 1.0, 0.0],
            vec![0.0, 0.0, 1.0],
        ],
        effect: vec![
            vec![0.5, 0.5, 0.0, 0.0],
            vec![0.5 * k, -0.5 * k, 1.0, 0.0],
            vec![0.0, 0.0, 0.0, 1.0],
        ],
        failures: Vec::new(),
        command_timeout: None,
    }
}

/// A fourth-order actuator with a one-frame delay at 100 Hz, in the form of study 000 (two
/// second-order sections in series plus a transport delay). The study gives no parameters; these
/// are assumed, typical of a fighter stabilator servo: `ω₁ = 40 rad/s, ζ₁ = 0.7`,
/// `ω₂ = 80 rad/s, ζ₂ = 0.7`, `d = 0.01 s`.
#[must_use]
pub fn study_000_fourth_order() -> ActuatorModelConfig {
    ActuatorModelConfig::FourthOrder {
        section1: SecondOrderSection {
            omega_n_rad_s: 40.0,
            zeta: 0.7,
        },
        section2: SecondOrderSection {
            omega_n_rad_s: 80.0,
            zeta: 0.7,
        },
        delay_s: 0.01,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_split_elevators_limits_and_rates_are_tp_1538s_as_the_table_file_gives_them() {
        let model = ActuatorModelConfig::FirstOrder {
            lambda_per_s: 20.2,
            delay_s: 0.0,
        };
        let set = f16_split_elevator(model);
        let c = crate::f16::F16Data::embedded().expect("tables").constants;
        let want = [
            (
                "elevator_left",
                c.elevator_limit_deg,
                c.elevator_rate_limit_deg_s,
            ),
            (
                "elevator_right",
                c.elevator_limit_deg,
                c.elevator_rate_limit_deg_s,
            ),
            ("aileron", c.aileron_limit_deg, c.aileron_rate_limit_deg_s),
            ("rudder", c.rudder_limit_deg, c.rudder_rate_limit_deg_s),
        ];
        for (s, (name, limit, rate)) in set.surfaces.iter().zip(want) {
            assert_eq!(
                (s.name.as_str(), s.min_deg, s.max_deg, s.rate_limit_deg_s),
                (name, -limit, limit, rate)
            );
        }
        assert_eq!(c.actuator_lambda_rad_s, 20.2);
    }
}
