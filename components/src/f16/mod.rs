//! The Stevens & Lewis F-16: nonlinear six-degree-of-freedom model, trim and linearisation.
//!
//! Why: the studies fly adaptive laws on "real aircraft dynamics", and the de-facto reference for
//! that is the F-16 model of Stevens & Lewis, *Aircraft Control and Simulation*, 2nd ed. (2003):
//! chapter 2 (the flat-Earth 6-DOF equations), chapter 3 (trim and linearisation, §3.6–3.7) and
//! Appendix A (the FORTRAN model and the NASA TP-1538 wind-tunnel tables). Its published trims
//! (Table 3.6-3) and modes are the acceptance tests of this module.
//!
//! - [`tables`]: the tables, parsed from the embedded TOML into fixed arrays, with the book's
//!   interpolation (linear, end intervals extrapolated, `CL`/`CN` odd in β);
//! - [`atmosphere`]: the book's `ADC` standard atmosphere;
//! - [`engine`]: throttle gearing, power lag, thrust;
//! - [`model`]: [`F16`], `ẋ = f(x, u)` over 13 states and 4 controls, and an RK4 step;
//! - [`trim`](mod@trim): wings-level, coordinated-turn and pull-up trims ([`trim()`]);
//! - [`linearise`](mod@linearise): central-difference A, B and the longitudinal/lateral subsets and modes.
//!
//! Design decision: the step path ([`F16::derivatives`], [`F16::rk4_step`]) works on fixed
//! arrays `[f64; 13]`/`[f64; 4]` and never allocates; `nalgebra::DMatrix` appears only at
//! configuration time (trim, linearisation). The alternative, `DVector` states throughout, was
//! rejected: a 1 kHz plant would allocate on every derivative evaluation.
//!
//! ```
//! use aeroloop_components::f16::{trim, F16, F16Config, TrimRequest, TrimSolverConfig};
//! let model = F16::new(&F16Config { xcg: 0.35 })?;
//! let t = trim(&model, &TrimRequest::wings_level(502.0, 0.0), &TrimSolverConfig::default())?;
//! assert!((t.control[0] - 0.1385).abs() < 5e-4); // Stevens & Lewis Table 3.6-3 throttle
//! let x1 = model.rk4_step(0.01, &t.state, &t.control);
//! assert!((x1[0] - 502.0).abs() < 1e-9); // an equilibrium stays put
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
use crate::config::{Checks, ConfigError, InvalidConfig};
use serde::{Deserialize, Serialize};

pub mod atmosphere;
pub mod engine;
pub mod linearise;
pub mod model;
pub mod tables;
pub mod trim;

pub use atmosphere::{air_data, AirData};
pub use linearise::{
    linearise, FlightModes, Linearisation, ModesError, RealMode, SecondOrderMode, LATERAL_CONTROLS,
    LATERAL_STATES, LONGITUDINAL_CONTROLS, LONGITUDINAL_STATES,
};
pub use model::{F16Outputs, CONTROL_NAMES, F16, N_CONTROLS, N_STATES, STATE_NAMES};
pub use tables::{F16Constants, F16Data, TableError};
pub use trim::{trim, Trim};

/// Building the model failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum F16Error {
    /// The table file is malformed.
    #[error(transparent)]
    Tables(#[from] TableError),
    /// The model config is invalid.
    #[error(transparent)]
    Config(#[from] InvalidConfig),
}

/// The model's parameters.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct F16Config {
    /// Centre-of-gravity position, fraction of the mean aerodynamic chord (the book's nominal is
    /// 0.35; aft shifts, e.g. 0.40, reduce the static margin). Must lie on the chord: 0..1.
    pub xcg: f64,
}

impl Default for F16Config {
    fn default() -> Self {
        F16Config { xcg: 0.35 }
    }
}

impl F16Config {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.finite_and(
            "xcg",
            self.xcg,
            (0.0..=1.0).contains(&self.xcg),
            "must lie on the chord (0..1, fraction of MAC)",
        );
        c.finish()
    }
}

/// Damage the model can express (study 001's wing loss, as far as the book's six-degree-of-freedom
/// equations reach): constant rolling- and yawing-moment coefficient increments (the lift and
/// drag asymmetry of a lost wing section), the mass remaining and the roll inertia remaining.
/// Not expressible: a lateral CG shift and the products of inertia other than `Jxz` (the book's
/// equations carry `Jxz` alone), a change of the lift curve (the tables are the whole aircraft's).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct F16Damage {
    /// `ΔC_l`, added to the rolling-moment coefficient (positive: right wing down).
    #[serde(default)]
    pub rolling_moment: f64,
    /// `ΔC_n`, added to the yawing-moment coefficient (positive: nose right).
    #[serde(default)]
    pub yawing_moment: f64,
    /// The mass remaining, fraction of the book's (0.5..=1).
    #[serde(default = "one")]
    pub mass_factor: f64,
    /// The roll inertia `Jxx` remaining, fraction of the book's (0.5..=1).
    #[serde(default = "one")]
    pub roll_inertia_factor: f64,
}

fn one() -> f64 {
    1.0
}

impl Default for F16Damage {
    fn default() -> Self {
        F16Damage {
            rolling_moment: 0.0,
            yawing_moment: 0.0,
            mass_factor: 1.0,
            roll_inertia_factor: 1.0,
        }
    }
}

impl F16Damage {
    /// Every problem of this damage (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        // A coefficient beyond 0.1 is more than the aileron's whole authority (|C_lδa| ≈ 0.05 at 20°).
        for (key, v) in [
            ("rolling_moment", self.rolling_moment),
            ("yawing_moment", self.yawing_moment),
        ] {
            c.finite_and(
                key,
                v,
                v.abs() <= 0.1,
                "must lie within ±0.1 (a coefficient)",
            );
        }
        for (key, v) in [
            ("mass_factor", self.mass_factor),
            ("roll_inertia_factor", self.roll_inertia_factor),
        ] {
            c.finite_and(
                key,
                v,
                (0.5..=1.0).contains(&v),
                "must lie in 0.5..=1 (the fraction remaining)",
            );
        }
        c.finish()
    }
}

/// The trim envelope: requests outside it are refused before solving.
///
/// Chosen from the table ranges: the thrust tables cover 0–50,000 ft and Mach 0–1 (beyond them
/// the thrust would be extrapolated, not data); speeds below 100 ft/s cannot be trimmed inside the
/// α range of the tables (the book's slowest level trim, Table 3.6-2, is 130 ft/s at α ≈ 45.6°);
/// flight-path angles beyond ±30° and rates beyond 1 rad/s are far outside the published cases.
/// A request inside the envelope can still be impossible (e.g. more thrust than the engine has);
/// that is found by the solver and reported as [`TrimError::Infeasible`].
pub mod envelope {
    /// Lowest true airspeed, ft/s.
    pub const VT_MIN_FT_S: f64 = 100.0;
    /// Highest true airspeed, ft/s.
    pub const VT_MAX_FT_S: f64 = 1200.0;
    /// Highest Mach number (end of the thrust tables).
    pub const MACH_MAX: f64 = 1.0;
    /// Lowest altitude, ft.
    pub const ALTITUDE_MIN_FT: f64 = 0.0;
    /// Highest altitude, ft (end of the thrust tables).
    pub const ALTITUDE_MAX_FT: f64 = 50_000.0;
    /// Largest |flight-path angle|, deg.
    pub const FLIGHT_PATH_MAX_DEG: f64 = 30.0;
    /// Largest |turn rate| or |pitch rate|, rad/s.
    pub const RATE_MAX_RAD_S: f64 = 1.0;
    /// Angle-of-attack range of the aerodynamic tables, deg (a trim outside is refused).
    pub const ALPHA_RANGE_DEG: (f64, f64) = (-10.0, 45.0);
    /// |β| range of the aerodynamic tables, deg.
    pub const BETA_MAX_DEG: f64 = 30.0;
}

/// The steady manoeuvre to trim for.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Manoeuvre {
    /// Wings-level flight (straight, climbing or descending at the flight-path angle).
    #[default]
    WingsLevel,
    /// Coordinated turn (no lateral acceleration) at a turn rate ψ̇, rad/s (positive: right).
    CoordinatedTurn {
        /// Turn rate ψ̇, rad/s.
        turn_rate_rad_s: f64,
    },
    /// Steady pull-up (the instant of a loop) at pitch rate q, rad/s, wings level.
    PullUp {
        /// Pitch rate q, rad/s.
        pitch_rate_rad_s: f64,
    },
}

/// What to trim for: speed, altitude, flight-path angle and manoeuvre.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrimRequest {
    /// True airspeed, ft/s.
    pub vt_ft_s: f64,
    /// Altitude, ft.
    pub altitude_ft: f64,
    /// Flight-path angle γ, deg (positive: climbing).
    #[serde(default)]
    pub flight_path_deg: f64,
    /// Manoeuvre.
    #[serde(default)]
    pub manoeuvre: Manoeuvre,
}

impl TrimRequest {
    /// Level, wings-level flight at `vt_ft_s` and `altitude_ft`.
    #[must_use]
    pub fn wings_level(vt_ft_s: f64, altitude_ft: f64) -> Self {
        TrimRequest {
            vt_ft_s,
            altitude_ft,
            flight_path_deg: 0.0,
            manoeuvre: Manoeuvre::WingsLevel,
        }
    }

    /// The same request at flight-path angle `gamma_deg`.
    #[must_use]
    pub fn flight_path(mut self, gamma_deg: f64) -> Self {
        self.flight_path_deg = gamma_deg;
        self
    }

    /// The same request with manoeuvre `m`.
    #[must_use]
    pub fn manoeuvre(mut self, m: Manoeuvre) -> Self {
        self.manoeuvre = m;
        self
    }

    /// Every problem of this request, the envelope ([`envelope`]) included (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        use envelope as e;
        let mut c = Checks::default();
        let vt_ok = (e::VT_MIN_FT_S..=e::VT_MAX_FT_S).contains(&self.vt_ft_s);
        let vt_reason = format!(
            "outside the trim envelope {}..{} ft/s",
            e::VT_MIN_FT_S,
            e::VT_MAX_FT_S
        );
        c.finite_and("vt_ft_s", self.vt_ft_s, vt_ok, &vt_reason);
        let h_ok = (e::ALTITUDE_MIN_FT..=e::ALTITUDE_MAX_FT).contains(&self.altitude_ft);
        let h_reason = format!(
            "outside the trim envelope {}..{} ft (range of the thrust tables)",
            e::ALTITUDE_MIN_FT,
            e::ALTITUDE_MAX_FT
        );
        c.finite_and("altitude_ft", self.altitude_ft, h_ok, &h_reason);
        if vt_ok && h_ok {
            let mach = air_data(self.vt_ft_s, self.altitude_ft).mach;
            if mach > e::MACH_MAX {
                c.fail(
                    "vt_ft_s",
                    &format!(
                        "Mach {mach:.3} at this altitude exceeds {} (end of the thrust tables), got {}",
                        e::MACH_MAX,
                        self.vt_ft_s
                    ),
                );
            }
        }
        let g_ok = self.flight_path_deg.abs() <= e::FLIGHT_PATH_MAX_DEG;
        let g_reason = format!("|γ| must be <= {} deg", e::FLIGHT_PATH_MAX_DEG);
        c.finite_and("flight_path_deg", self.flight_path_deg, g_ok, &g_reason);
        let rate_reason = format!("|rate| must be <= {} rad/s", e::RATE_MAX_RAD_S);
        match self.manoeuvre {
            Manoeuvre::WingsLevel => {}
            Manoeuvre::CoordinatedTurn { turn_rate_rad_s: w } => c.finite_and(
                "manoeuvre.turn_rate_rad_s",
                w,
                w.abs() <= e::RATE_MAX_RAD_S,
                &rate_reason,
            ),
            Manoeuvre::PullUp {
                pitch_rate_rad_s: q,
            } => c.finite_and(
                "manoeuvre.pitch_rate_rad_s",
                q,
                q.abs() <= e::RATE_MAX_RAD_S,
                &rate_reason,
            ),
        }
        c.finish()
    }
}

/// Settings of the trim solver.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrimSolverConfig {
    /// Convergence threshold on the scaled residual ([`Trim::residual`]), max-norm.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Maximum Levenberg–Marquardt iterations.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
}

fn default_tolerance() -> f64 {
    1e-10
}

fn default_max_iterations() -> usize {
    200
}

impl Default for TrimSolverConfig {
    fn default() -> Self {
        TrimSolverConfig {
            tolerance: default_tolerance(),
            max_iterations: default_max_iterations(),
        }
    }
}

impl TrimSolverConfig {
    /// Every problem of these settings (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("tolerance", self.tolerance);
        if self.max_iterations == 0 {
            c.fail("max_iterations", "must be >= 1, got 0");
        }
        c.finish()
    }
}

/// Settings of the numerical linearisation.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinearisationConfig {
    /// Relative central-difference step: variable `i` is perturbed by `step · max(|x_i|, 1)`.
    pub step: f64,
}

impl Default for LinearisationConfig {
    fn default() -> Self {
        LinearisationConfig { step: 1e-5 }
    }
}

impl LinearisationConfig {
    /// Every problem of these settings (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.finite_and(
            "step",
            self.step,
            self.step > 0.0 && self.step <= 0.1,
            "must be in (0, 0.1]",
        );
        c.finish()
    }
}

/// A trim could not be produced. No [`Trim`] is returned in any of these cases.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrimError {
    /// The request lies outside the envelope ([`envelope`]) or is malformed.
    #[error("trim request refused: {0}")]
    OutOfEnvelope(InvalidConfig),
    /// The solver settings are invalid.
    #[error("trim solver settings: {0}")]
    Solver(InvalidConfig),
    /// No equilibrium was found: the residual stayed above the tolerance.
    #[error(
        "trim did not converge after {iterations} iterations: scaled residual {residual:.3e} > \
         {tolerance:.1e} (no equilibrium near the request; e.g. more lift than the wing can give)"
    )]
    NotConverged {
        /// Iterations made.
        iterations: usize,
        /// Best scaled residual reached.
        residual: f64,
        /// The tolerance asked for.
        tolerance: f64,
    },
    /// An equilibrium exists only with a control or angle outside its limits: an impossible trim.
    #[error("impossible trim: it needs {variable} = {value:.4}, outside {min}..{max} ({reason})")]
    Infeasible {
        /// The trim variable outside its range (`throttle`, `elevator_deg`, `alpha_deg`, ...).
        variable: &'static str,
        /// The value the equilibrium needs.
        value: f64,
        /// Lower limit.
        min: f64,
        /// Upper limit.
        max: f64,
        /// What the violation means.
        reason: &'static str,
    },
}
