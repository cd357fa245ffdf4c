//! Typed, validated configs of actuator models, surfaces, failures and surface sets.
//!
//! Why one validator for the whole set: a failure names its surface by string, and only the set
//! knows which names exist, so [`SurfaceSetConfig::validate`] checks every surface, the two
//! matrices and every failure against the surface it names, and reports all problems at once with
//! their keys (`surfaces[1].rate_limit_deg_s`, `failures[0].surface`, ...). The checks that need the
//! frame period (the delay buffer) are in [`SurfaceSetConfig::validate_for_period`].
use super::{MAX_DELAY_SAMPLES, MAX_FAILURES_PER_SURFACE};
use crate::config::{Checks, ConfigError};
use aeroloop_schemas::MAX_SURFACES;
use serde::{Deserialize, Serialize};

/// One second-order section `ω_n² / (s² + 2ζω_n s + ω_n²)` (unit DC gain).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SecondOrderSection {
    /// Natural frequency `ω_n`, rad/s (> 0).
    pub omega_n_rad_s: f64,
    /// Damping ratio `ζ` (> 0).
    pub zeta: f64,
}

impl SecondOrderSection {
    fn check(&self, c: &mut Checks, prefix: &str) {
        c.positive(&format!("{prefix}omega_n_rad_s"), self.omega_n_rad_s);
        c.positive(&format!("{prefix}zeta"), self.zeta);
    }
}

/// The linear dynamics of one actuator, from command to surface position (unit DC gain), with an
/// optional pure transport delay on the command.
///
/// In TOML: `model = { kind = "second_order", omega_n_rad_s = 40.0, zeta = 0.7 }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ActuatorModelConfig {
    /// First-order lag `u̇ = λ (u_c − u)`.
    FirstOrder {
        /// Bandwidth `λ`, 1/s (> 0).
        lambda_per_s: f64,
        /// Transport delay on the command, s (≥ 0).
        #[serde(default)]
        delay_s: f64,
    },
    /// Second order `ü = ω_n² (u_c − u) − 2ζω_n u̇`.
    SecondOrder {
        /// Natural frequency `ω_n`, rad/s (> 0).
        omega_n_rad_s: f64,
        /// Damping ratio `ζ` (> 0).
        zeta: f64,
        /// Transport delay on the command, s (≥ 0).
        #[serde(default)]
        delay_s: f64,
    },
    /// Study 000's "high-fidelity fourth-order model with time delay": two second-order sections
    /// in series after a pure delay, `e^{−ds} · H₁(s) · H₂(s)`.
    FourthOrder {
        /// The first section (driven by the delayed command).
        section1: SecondOrderSection,
        /// The second section (driven by the first; its output is the surface position).
        section2: SecondOrderSection,
        /// Transport delay on the command, s (≥ 0).
        #[serde(default)]
        delay_s: f64,
    },
}

impl ActuatorModelConfig {
    /// The transport delay, s.
    #[must_use]
    pub fn delay_s(&self) -> f64 {
        match *self {
            ActuatorModelConfig::FirstOrder { delay_s, .. }
            | ActuatorModelConfig::SecondOrder { delay_s, .. }
            | ActuatorModelConfig::FourthOrder { delay_s, .. } => delay_s,
        }
    }

    /// Every problem of this model (keys relative to the model).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        match self {
            ActuatorModelConfig::FirstOrder { lambda_per_s, .. } => {
                c.positive("lambda_per_s", *lambda_per_s);
            }
            ActuatorModelConfig::SecondOrder {
                omega_n_rad_s,
                zeta,
                ..
            } => SecondOrderSection {
                omega_n_rad_s: *omega_n_rad_s,
                zeta: *zeta,
            }
            .check(&mut c, ""),
            ActuatorModelConfig::FourthOrder {
                section1, section2, ..
            } => {
                section1.check(&mut c, "section1.");
                section2.check(&mut c, "section2.");
            }
        }
        c.non_negative("delay_s", self.delay_s());
        c.finish()
    }

    /// Every period-dependent problem: the delay must fit the ring buffer at frame period `dt`.
    #[must_use]
    pub fn validate_for_period(&self, dt: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let d = self.delay_s();
        if d.is_finite() && d >= 0.0 && dt.is_finite() && dt > 0.0 {
            let (whole, _) = delay_split(d, dt);
            if whole + 2 > MAX_DELAY_SAMPLES {
                c.fail(
                    "delay_s",
                    &format!(
                        "a delay of {d} s is {} frames at dt = {dt} s; the buffer holds {} commands, \
                         so the maximum delay is {} s",
                        d / dt,
                        MAX_DELAY_SAMPLES,
                        max_delay_s(dt)
                    ),
                );
            }
        }
        c.finish()
    }
}

/// The largest transport delay, s, that the ring buffer holds at frame period `dt`:
/// `(MAX_DELAY_SAMPLES − 2) · dt` (a delay of `m + f` frames, `0 ≤ f < 1`, needs the current
/// command and `m + 1` past ones).
#[must_use]
pub fn max_delay_s(dt: f64) -> f64 {
    (MAX_DELAY_SAMPLES - 2) as f64 * dt
}

/// `d / dt` as whole frames `m` and a fraction `f ∈ [0, 1)`, snapping ratios within 1e-9 of an
/// integer (so `0.01 / 0.001` is 10 frames, not 9.999…).
pub(crate) fn delay_split(d: f64, dt: f64) -> (usize, f64) {
    let ratio = d / dt;
    let nearest = ratio.round();
    if (ratio - nearest).abs() < 1e-9 * nearest.max(1.0) {
        (nearest as usize, 0.0)
    } else {
        let whole = ratio.floor();
        (whole as usize, ratio - whole)
    }
}

/// One surface: its dynamics, its limits and its initial position.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceConfig {
    /// A unique name, e.g. `"elevator_left"`; failures refer to it.
    pub name: String,
    /// Command-to-position dynamics.
    pub model: ActuatorModelConfig,
    /// Lower position limit, deg.
    pub min_deg: f64,
    /// Upper position limit, deg (> `min_deg`).
    pub max_deg: f64,
    /// Rate limit, deg/s (> 0): `|Δu| ≤ rate_limit_deg_s · dt` per frame.
    pub rate_limit_deg_s: f64,
    /// Initial position (at rest), deg, within the limits.
    #[serde(default)]
    pub initial_deg: f64,
}

impl SurfaceConfig {
    /// Every problem of this surface (keys relative to the surface).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if self.name.trim().is_empty() {
            c.fail("name", "must not be empty");
        }
        c.nested("model", self.model.validate());
        let lo_ok = c.finite("min_deg", self.min_deg);
        let hi_ok = c.finite("max_deg", self.max_deg);
        let limits_ok = lo_ok && hi_ok && self.max_deg > self.min_deg;
        if lo_ok && hi_ok && !limits_ok {
            c.fail(
                "max_deg",
                &format!("must be > min_deg = {}, got {}", self.min_deg, self.max_deg),
            );
        }
        c.positive("rate_limit_deg_s", self.rate_limit_deg_s);
        // Checked against the limits only when they are valid (one error per cause).
        if c.finite("initial_deg", self.initial_deg)
            && limits_ok
            && !self.within_limits(self.initial_deg)
        {
            c.fail(
                "initial_deg",
                &format!(
                    "must lie within [{}, {}], got {}",
                    self.min_deg, self.max_deg, self.initial_deg
                ),
            );
        }
        c.finish()
    }

    fn within_limits(&self, v: f64) -> bool {
        v >= self.min_deg && v <= self.max_deg
    }
}

/// Which position limit a hard-over drives to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HardOverDirection {
    /// To `max_deg`.
    Max,
    /// To `min_deg`.
    Min,
}

/// What goes wrong with a surface.
///
/// In TOML: `mode = { kind = "jam", angle_deg = 2.5 }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FailureMode {
    /// The surface stops responding to commands. Without `angle_deg` it holds the position it had
    /// at the failure time exactly; with `angle_deg` it moves to that angle at (at most) the rate
    /// limit — a surface never jumps — and then holds it exactly.
    Jam {
        /// The angle it jams at, deg (within the limits); absent: where it is.
        #[serde(default)]
        angle_deg: Option<f64>,
    },
    /// The plant sees `factor · position` (the surface itself moves normally). The factor scales
    /// the *deflection* the effective map receives, hence the moment only where the aerodynamics
    /// are linear in the deflection.
    LossOfEffectiveness {
        /// Remaining effectiveness, in [0, 1].
        factor: f64,
    },
    /// Study 001's slow actuator: every bandwidth of the model (λ, or each ω_n) is multiplied by
    /// `epsilon`; the delay is unchanged.
    SlowDown {
        /// Bandwidth factor ε, in (0, 1].
        epsilon: f64,
    },
    /// A runaway: the surface drives to a position limit at exactly the rate limit.
    HardOver {
        /// Which limit.
        toward: HardOverDirection,
    },
    /// The surface is disconnected and floats to `angle_deg` (e.g. 0° at zero hinge moment) with
    /// its own first-order lag `u̇ = λ_f (angle − u)`, within the position and rate limits.
    Float {
        /// The float angle, deg (within the limits).
        #[serde(default)]
        angle_deg: f64,
        /// The float lag `λ_f`, 1/s (> 0).
        lambda_per_s: f64,
    },
}

impl FailureMode {
    /// Whether this mode changes how the surface moves (all but loss of effectiveness).
    #[must_use]
    pub fn is_motion(&self) -> bool {
        !matches!(self, FailureMode::LossOfEffectiveness { .. })
    }
}

/// A failure of one surface, scheduled by time.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FailureConfig {
    /// The surface's name (a [`SurfaceConfig::name`]).
    pub surface: String,
    /// Onset time, s (≥ 0): in effect for every frame starting at `t ≥ at_s` (within 1e-9 s).
    pub at_s: f64,
    /// What happens.
    pub mode: FailureMode,
}

impl FailureConfig {
    /// Every problem of this failure against the surfaces `surfaces` (keys relative to it).
    #[must_use]
    pub fn validate(&self, surfaces: &[SurfaceConfig]) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.non_negative("at_s", self.at_s);
        let target = surfaces.iter().find(|s| s.name == self.surface);
        if target.is_none() {
            let names: Vec<&str> = surfaces.iter().map(|s| s.name.as_str()).collect();
            c.fail(
                "surface",
                &format!(
                    "no surface named `{}` (surfaces: {})",
                    self.surface,
                    names.join(", ")
                ),
            );
        }
        let within = |c: &mut Checks, key: &str, v: f64| {
            if c.finite(key, v) {
                if let Some(s) = target {
                    if !s.within_limits(v) {
                        c.fail(
                            key,
                            &format!(
                                "must lie within the limits [{}, {}] of `{}`, got {v}",
                                s.min_deg, s.max_deg, s.name
                            ),
                        );
                    }
                }
            }
        };
        match self.mode {
            FailureMode::Jam { angle_deg } => {
                if let Some(a) = angle_deg {
                    within(&mut c, "mode.angle_deg", a);
                }
            }
            FailureMode::LossOfEffectiveness { factor } => c.finite_and(
                "mode.factor",
                factor,
                (0.0..=1.0).contains(&factor),
                "must lie in [0, 1]",
            ),
            FailureMode::SlowDown { epsilon } => c.finite_and(
                "mode.epsilon",
                epsilon,
                epsilon > 0.0 && epsilon <= 1.0,
                "must lie in (0, 1]",
            ),
            FailureMode::HardOver { .. } => {}
            FailureMode::Float {
                angle_deg,
                lambda_per_s,
            } => {
                within(&mut c, "mode.angle_deg", angle_deg);
                c.positive("mode.lambda_per_s", lambda_per_s);
            }
        }
        c.finish()
    }
}

/// A set of named surfaces, the allocation from virtual controls to surface commands and the map
/// from surface positions to the plant's effective controls.
///
/// - `allocation` has one row per surface and one column per virtual control:
///   `u_c[i] = Σ_j allocation[i][j] · v[j]`.
/// - `effect` has one row per effective control and one column per surface:
///   `δ_eff[k] = Σ_i effect[k][i] · k_i · u[i]`, `k_i` the surface's effectiveness (1 unless a
///   loss-of-effectiveness failure is in effect).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceSetConfig {
    /// Names of the virtual controls the controller commands (e.g. `["elevator", "aileron",
    /// "rudder"]`), at most `MAX_SURFACES`.
    pub virtual_controls: Vec<String>,
    /// Names of the plant's effective controls, at most `MAX_SURFACES`.
    pub effective_controls: Vec<String>,
    /// The surfaces, 1 to `MAX_SURFACES`, names unique.
    pub surfaces: Vec<SurfaceConfig>,
    /// Allocation matrix, `surfaces × virtual_controls` (rows per surface).
    pub allocation: Vec<Vec<f64>>,
    /// Effect matrix, `effective_controls × surfaces` (rows per effective control).
    pub effect: Vec<Vec<f64>>,
    /// Scheduled failures, at most `MAX_FAILURES_PER_SURFACE` per surface.
    #[serde(default)]
    pub failures: Vec<FailureConfig>,
    /// What to do when the command goes stale (default: hold it for ever).
    #[serde(default)]
    pub command_timeout: Option<CommandTimeoutConfig>,
}

impl SurfaceSetConfig {
    /// Every problem of this set, keys relative to the set (`surfaces[1].rate_limit_deg_s`,
    /// `allocation[0][2]`, `failures[0].surface`); the scenario loader prefixes its table
    /// (`actuators.`) with [`ConfigError::within`].
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        names(
            &mut c,
            "virtual_controls",
            &self.virtual_controls,
            MAX_SURFACES,
        );
        names(
            &mut c,
            "effective_controls",
            &self.effective_controls,
            MAX_SURFACES,
        );
        let n = self.surfaces.len();
        if n == 0 || n > MAX_SURFACES {
            c.fail(
                "surfaces",
                &format!("must hold 1 to {MAX_SURFACES} surfaces, got {n}"),
            );
        }
        for (i, s) in self.surfaces.iter().enumerate() {
            c.nested(&format!("surfaces[{i}]"), s.validate());
            if self.surfaces[..i].iter().any(|p| p.name == s.name) {
                c.fail(
                    &format!("surfaces[{i}].name"),
                    &format!("`{}` is used by an earlier surface", s.name),
                );
            }
        }
        matrix(
            &mut c,
            "allocation",
            &self.allocation,
            n,
            self.virtual_controls.len(),
            "surfaces",
            "virtual_controls",
        );
        matrix(
            &mut c,
            "effect",
            &self.effect,
            self.effective_controls.len(),
            n,
            "effective_controls",
            "surfaces",
        );
        if let Some(t) = &self.command_timeout {
            c.nested("", t.validate(self.virtual_controls.len()));
        }
        for (i, f) in self.failures.iter().enumerate() {
            c.nested(&format!("failures[{i}]"), f.validate(&self.surfaces));
            let same = self.failures[..=i]
                .iter()
                .filter(|g| g.surface == f.surface)
                .count();
            if same == MAX_FAILURES_PER_SURFACE + 1 {
                c.fail(
                    &format!("failures[{i}].surface"),
                    &format!(
                        "`{}` already has {MAX_FAILURES_PER_SURFACE} failures, the maximum",
                        f.surface
                    ),
                );
            }
        }
        c.finish()
    }

    /// [`validate`](Self::validate) plus the checks that need the frame period `dt` (s): `dt`
    /// itself (key `dt`) and every surface's delay against the ring buffer
    /// (`surfaces[i].model.delay_s`).
    #[must_use]
    pub fn validate_for_period(&self, dt: f64) -> Vec<ConfigError> {
        let mut errors = self.validate();
        let mut c = Checks::default();
        c.positive("dt", dt);
        for (i, s) in self.surfaces.iter().enumerate() {
            c.nested(
                &format!("surfaces[{i}].model"),
                s.model.validate_for_period(dt),
            );
        }
        errors.extend(c.finish());
        errors
    }
}

fn names(c: &mut Checks, key: &str, names: &[String], max: usize) {
    if names.len() > max {
        c.fail(
            key,
            &format!("must hold at most {max} names, got {}", names.len()),
        );
    }
    for (i, name) in names.iter().enumerate() {
        if name.trim().is_empty() {
            c.fail(&format!("{key}[{i}]"), "must not be empty");
        } else if names[..i].contains(name) {
            c.fail(
                &format!("{key}[{i}]"),
                &format!("`{name}` appears more than once"),
            );
        }
    }
}

fn matrix(
    c: &mut Checks,
    key: &str,
    m: &[Vec<f64>],
    rows: usize,
    cols: usize,
    row_name: &str,
    col_name: &str,
) {
    if m.len() != rows {
        c.fail(
            key,
            &format!(
                "must have one row per entry of `{row_name}` ({rows}), got {}",
                m.len()
            ),
        );
    }
    for (i, row) in m.iter().enumerate() {
        if row.len() != cols {
            c.fail(
                &format!("{key}[{i}]"),
                &format!(
                    "must have one entry per entry of `{col_name}` ({cols}), got {}",
                    row.len()
                ),
            );
        }
        for (j, v) in row.iter().enumerate() {
            c.finite(&format!("{key}[{i}][{j}]"), *v);
        }
    }
}

/// What the actuator does when its command goes stale (`command_timeout = { timeout_s, safe_command }`
/// in `[actuator]`): it holds the last valid command — as every consumer holds a missing or
/// rejected input — and, once the newest command it has is older than `timeout_s` (the
/// controller lost, stopped, cut off, or sending only commands that fail validation), moves to
/// `safe_command` (the trim) until a fresh command arrives. Each switch is an event.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CommandTimeoutConfig {
    /// Age of the newest command past which the safe state is commanded, s (> 0; longer than
    /// the controller's period plus the link's delay, or the safe state comes in normal flight).
    pub timeout_s: f64,
    /// The command of the safe state, one value per command entry (per virtual control of a
    /// surface set, the one surface of a first-order actuator); default: the command held
    /// before a first command arrives (`u0`, or zeros for a surface set).
    #[serde(default)]
    pub safe_command: Option<Vec<f64>>,
}

impl CommandTimeoutConfig {
    /// Every problem of this config for a command of `entries` values, keys under
    /// `command_timeout.`.
    #[must_use]
    pub fn validate(&self, entries: usize) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("command_timeout.timeout_s", self.timeout_s);
        if let Some(safe) = &self.safe_command {
            if safe.len() != entries {
                c.fail(
                    "command_timeout.safe_command",
                    &format!(
                        "must hold one value per command entry ({entries}), got {}",
                        safe.len()
                    ),
                );
            }
            for (i, v) in safe.iter().enumerate() {
                c.finite(&format!("command_timeout.safe_command[{i}]"), *v);
            }
        }
        c.finish()
    }
}
