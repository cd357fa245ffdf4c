//! The scalar adaptive controller core (call contract on [`ScalarController`]).
use super::config::{AdaptiveLaw, CommandForm, LawGain, ScalarControllerConfig};
use crate::adaptive::reference::{ReferenceConfig, SineReferenceModel};
use crate::config::{into_result, InvalidConfig};

/// What the controller computes in one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerOutput {
    /// The actuator command `u_c`.
    pub u_c: f64,
    /// Reference-model state `x_m(t)`.
    pub x_m: f64,
    /// Tracking error `e = x_m(t) − x`.
    pub e: f64,
    /// Reference input `r(t)`.
    pub r: f64,
    /// Euclidean norm of the weights `‖Θ‖` used for this command.
    pub theta_norm: f64,
    /// Size of the adaptive part of the command, `|Θᵀ Φ|`.
    pub u_ad_norm: f64,
}

/// Largest basis: `Φ = [x, r]`.
const MAX_BASIS: usize = 2;

/// The scalar adaptive controller of study 001 (paper's scalar example: command laws as in
/// [`CommandForm`], adaptive laws as in [`AdaptiveLaw`], `p = −1/(2 a_m)` from `Q = 1`).
///
/// Call contract:
/// - [`ScalarController::new`] validates the config; `Θ = 0`, `x_m = x_m0` at the time of the
///   first call.
/// - [`ScalarController::step`]`(t, dt, x)` computes `e = x_m(t) − x`, `r(t)` and the command
///   from the current `Θ`, then advances `Θ` (forward Euler) and `x_m` (exact) over `[t, t + dt]`.
///   Successive calls must be contiguous: the next call's `t` is this call's `t + dt`.
/// - The same step split in two, for callers that learn `dt` only when the next frame arrives:
///   [`ScalarController::command`]`(t, x)` (compute, remember `e`, `Φ`, `t`) and
///   [`ScalarController::advance`]`(dt)` (advance from the remembered `t`). `step` is exactly
///   `command` followed by `advance`.
/// - [`ScalarController::reset`] returns to `Θ = 0`, `x_m = x_m0`.
///
/// No allocation, no clock. A non-finite `x` gives a non-finite command; the caller must not
/// forward it (the controller node withholds it and raises an event).
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarController {
    /// The config the gains are computed from (again, when ε changes).
    design: ScalarControllerConfig,
    /// The ε the gains were last computed with.
    epsilon: f64,
    k_x: f64,
    k_r: f64,
    /// Number of basis entries used (1 or 2).
    n: usize,
    reference: ReferenceConfig,
    model: SineReferenceModel,
    x_m0: f64,
    /// `Γ p g` and `Γ ν p g² / a_m` (0 for MRAC): `Θ̇ = −Φ (c_e e − c_θ Φᵀ Θ)`.
    c_e: f64,
    c_theta: f64,
    theta: [f64; MAX_BASIS],
    /// Whether `Θ` adapts (false: the nominal gains alone, `Θ = 0` — the backup law).
    adapting: bool,
    /// Remembered by `command` for `advance`: `Φ`, `e`, `t`.
    phi: [f64; MAX_BASIS],
    e: f64,
    t: f64,
}

impl ScalarController {
    /// A controller at `Θ = 0`, `x_m = x_m0`, or every problem of `config`.
    pub fn new(config: &ScalarControllerConfig) -> Result<Self, InvalidConfig> {
        into_result(config.validate())?;
        let n = match config.command {
            CommandForm::SlowActuator => 2,
            CommandForm::Unmodified => 1,
        };
        let mut c = ScalarController {
            design: config.clone(),
            epsilon: config.epsilon,
            k_x: 0.0,
            k_r: 0.0,
            n,
            reference: config.reference.clone(),
            model: SineReferenceModel::new(config.a_m, config.b_m, &config.reference, config.x_m0),
            x_m0: config.x_m0,
            c_e: 0.0,
            c_theta: 0.0,
            theta: [0.0; MAX_BASIS],
            adapting: true,
            phi: [0.0; MAX_BASIS],
            e: 0.0,
            t: 0.0,
        };
        c.compute_gains();
        Ok(c)
    }

    /// The command and law gains for the current ε (the slow-actuator command and the `b₁` law
    /// form depend on it; the unmodified command with `g = b` does not).
    fn compute_gains(&mut self) {
        let d = &self.design;
        let (a, b, a_m, b_m) = (d.a, d.b, d.a_m, d.b_m);
        let el = self.epsilon * d.lambda;
        (self.k_x, self.k_r) = match d.command {
            CommandForm::SlowActuator => ((a / b) * (a_m / el - 1.0), a * b_m / (b * el)),
            CommandForm::Unmodified => ((a_m - a) / b, b_m / b),
        };
        let g = match d.law_input_gain {
            LawGain::B1 => el * b / a,
            LawGain::B => b,
        };
        let p = -1.0 / (2.0 * a_m);
        self.c_e = d.gamma * p * g;
        self.c_theta = match d.law {
            AdaptiveLaw::Mrac => 0.0,
            AdaptiveLaw::Ocm => d.gamma * d.nu.unwrap_or(0.0) * p * g * g / a_m,
        };
    }

    /// Uses `epsilon` (an online estimate ε̂) from now on; a value that is not finite and
    /// positive is ignored and `false` returned. Weights and reference model are kept.
    pub fn set_epsilon(&mut self, epsilon: f64) -> bool {
        if !(epsilon.is_finite() && epsilon > 0.0) {
            return false;
        }
        if epsilon != self.epsilon {
            self.epsilon = epsilon;
            self.compute_gains();
        }
        true
    }

    /// The ε the gains currently use.
    #[must_use]
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// The nominal gains `(k_x, k_r)` of `u = k_x x + k_r r`, for the ε in force.
    #[must_use]
    pub fn gains(&self) -> (f64, f64) {
        (self.k_x, self.k_r)
    }

    /// The law's coefficients `(c_e, c_θ)` = `(Γ p g, Γ ν p g² / a_m)`: `Θ̇ = −Φ (c_e e − c_θ Φᵀ Θ)`.
    #[must_use]
    pub fn law_coefficients(&self) -> (f64, f64) {
        (self.c_e, self.c_theta)
    }

    /// The weights `Θ` (length 1 for the unmodified command, 2 for the slow-actuator one).
    #[must_use]
    pub fn weights(&self) -> &[f64] {
        &self.theta[..self.n]
    }

    /// Adaptation off for good: `Θ = 0` from now on, the nominal command alone (the backup law
    /// of a restarted controller).
    pub fn switch_off_adaptation(&mut self) {
        self.adapting = false;
        self.theta = [0.0; MAX_BASIS];
    }

    /// What the controller has learned, for a successor's warm start: `Θ`, then 1 while it
    /// adapts (0 on the backup law). Returns the entries written, `None` when `out` is too
    /// short. The reference model is not part of it (a successor starts it as any start does).
    pub fn save_state(&self, out: &mut [f64]) -> Option<usize> {
        let n = self.n;
        let slot = out.get_mut(..=n)?;
        slot[..n].copy_from_slice(&self.theta[..n]);
        slot[n] = if self.adapting { 1.0 } else { 0.0 };
        Some(n + 1)
    }

    /// Takes up what [`ScalarController::save_state`] wrote: whether it did. Refused, nothing
    /// changed, when the length is not this controller's, a weight is not finite, or the flag
    /// is neither 0 nor 1.
    pub fn warm_start(&mut self, state: &[f64]) -> bool {
        let Some((&flag, weights)) = state.split_last() else {
            return false;
        };
        if weights.len() != self.n
            || !(flag == 0.0 || flag == 1.0)
            || weights.iter().any(|w| !w.is_finite())
        {
            return false;
        }
        if flag == 1.0 {
            self.adapting = true;
            self.theta[..self.n].copy_from_slice(weights);
        } else {
            self.switch_off_adaptation();
        }
        true
    }

    /// Whether `Θ` adapts.
    #[must_use]
    pub fn is_adapting(&self) -> bool {
        self.adapting
    }

    /// Back to `Θ = 0`, `x_m = x_m0`.
    pub fn reset(&mut self) {
        self.theta = [0.0; MAX_BASIS];
        self.model.set_state(self.x_m0);
    }

    /// Computes the command at `t` for the measured state `x`, then advances over `[t, t + dt]`.
    #[must_use]
    pub fn step(&mut self, t: f64, dt: f64, x: f64) -> ControllerOutput {
        let out = self.command(t, x);
        self.advance(dt);
        out
    }

    /// Computes the command at `t` for the measured state `x` from the current `Θ`, `x_m`, and
    /// remembers `e`, `Φ`, `t` for the next [`ScalarController::advance`].
    #[must_use]
    pub fn command(&mut self, t: f64, x: f64) -> ControllerOutput {
        let r = self.reference.at(t);
        let x_m = self.model.state();
        let e = x_m - x;
        self.phi = [x, r];
        self.e = e;
        self.t = t;
        let u_ad = self.phi_dot_theta();
        let theta_norm = self.weights().iter().map(|w| w * w).sum::<f64>().sqrt();
        ControllerOutput {
            u_c: self.k_x * x + self.k_r * r - u_ad,
            x_m,
            e,
            r,
            theta_norm,
            u_ad_norm: u_ad.abs(),
        }
    }

    /// Advances `Θ` (forward Euler with the remembered `e`, `Φ`) and `x_m` (exact) from the time
    /// of the last [`ScalarController::command`] over `dt`. Called again without a new command,
    /// it goes on from where it stopped with `e` and `Φ` held.
    pub fn advance(&mut self, dt: f64) {
        if self.adapting {
            let s = self.c_e * self.e - self.c_theta * self.phi_dot_theta();
            for i in 0..self.n {
                self.theta[i] -= dt * self.phi[i] * s;
            }
        }
        self.model.advance(self.t, dt);
        self.t += dt;
    }

    fn phi_dot_theta(&self) -> f64 {
        (0..self.n).map(|i| self.phi[i] * self.theta[i]).sum()
    }
}
