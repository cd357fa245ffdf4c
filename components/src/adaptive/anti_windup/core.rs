//! The anti-windup MRAC core (call contract on [`AntiWindupMrac`]).
use super::config::{AntiWindupConfig, Parts};
use crate::adaptive::common::{Bound, Gain, Safeguard};
use crate::adaptive::reference::LinearReferenceModel;
use crate::config::{Checks, InvalidConfig};
use crate::math::{check_len, solve_lyapunov_p, LengthMismatch};
use nalgebra::{DMatrix, DVector};

/// Why an [`AntiWindupMrac`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum AntiWindupError {
    /// The config is invalid (every problem, with its key).
    #[error(transparent)]
    Config(#[from] InvalidConfig),
    /// The Lyapunov equation for `P` could not be solved.
    #[error("Lyapunov equation for P: {0}")]
    Lyapunov(String),
}

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AntiWindupStatus {
    /// `K` and `λ̂` were adapted this step.
    pub active: bool,
    /// Event: the divergence trip fired on this step (raised once).
    pub diverged: bool,
    /// The trip is latched.
    pub tripped: bool,
    /// The command was limited (`Δu ≠ 0`).
    pub saturated: bool,
    /// Event: an integral state was reset this step.
    pub reset: bool,
    /// `‖K‖_F` after the step.
    pub gain_norm: f64,
    /// `‖Δu‖` of this step's command.
    pub delta_u_norm: f64,
}

#[derive(Debug, Clone, PartialEq)]
struct Integral {
    h: DMatrix<f64>,
    limit: DVector<f64>,
    reset: bool,
    reset_u0: f64,
    xc: DVector<f64>,
    xc_dot: DVector<f64>,
    xc_dot_prev: DVector<f64>,
    has_prev: bool,
}

/// The anti-windup MRAC law of Karason & Annaswamy (module docs).
///
/// Call contract:
/// - [`AntiWindupMrac::new`]`(config, period_s)` validates (including the forward-Euler checks),
///   solves `A_mᵀ P + P A_m = −Q`, discretises the reference model and preallocates every buffer;
///   `K = K₀`, `λ̂ = λ̂₀`, `e_Δ = 0`, `x_c = 0`, the last command `0` (the rate limit starts from it).
/// - [`AntiWindupMrac::step`]`(t, x_p, r)` for `[t, t + T]`: computes `u = Kᵀ ω` with the values at
///   `t`, limits it ([`AntiWindupMrac::command`] is `sat(u)`, what to send), then advances
///   `x_m`, `e_Δ`, `K`, `λ̂` and `x_c` to `t + T` (forward Euler; exact ZOH for `x_m`). Successive
///   calls are one period apart. No allocation, no I/O.
/// - [`AntiWindupMrac::reset`] returns to the initial state and clears the trip.
#[derive(Debug, Clone, PartialEq)]
pub struct AntiWindupMrac {
    reference: LinearReferenceModel,
    a_m: DMatrix<f64>,
    b: DMatrix<f64>,
    p: DMatrix<f64>,
    pb: DMatrix<f64>,
    sign: DVector<f64>,
    lambda_lo: f64,
    lambda_hi: f64,
    lambda0: DVector<f64>,
    lambda_hat: DVector<f64>,
    gamma: Gain,
    gamma_lambda: Gain,
    u_min: DVector<f64>,
    u_max: DVector<f64>,
    rate_max: Option<DVector<f64>>,
    anti_windup: bool,
    k0: DMatrix<f64>,
    k: DMatrix<f64>,
    bound: Bound,
    safeguard: Safeguard,
    period_s: f64,
    integral: Option<Integral>,
    n_p: usize,
    e_delta: DVector<f64>,
    u_prev: DVector<f64>,
    u_prev_inf: f64,
    // Work buffers, sized in `new`.
    x: DVector<f64>,
    x_m: DVector<f64>,
    e: DVector<f64>,
    e_u: DVector<f64>,
    omega: DVector<f64>,
    omega_bar: DVector<f64>,
    u: DVector<f64>,
    u_lin: DVector<f64>,
    u_sent: DVector<f64>,
    deficit: DVector<f64>,
    s: DVector<f64>,
    gs: DVector<f64>,
    lam_dot: DVector<f64>,
    gw: DVector<f64>,
    e_dot: DVector<f64>,
    k_dot: DMatrix<f64>,
}

impl AntiWindupMrac {
    /// The law at its initial state, or why it cannot be built.
    ///
    /// # Errors
    /// [`AntiWindupError`]: an invalid config (with keys) or a failed Lyapunov solve.
    pub fn new(config: &AntiWindupConfig, period_s: f64) -> Result<Self, AntiWindupError> {
        let mut c = Checks::default();
        let parts = config.check(&mut c, period_s);
        let errors = c.finish();
        let Some(Parts { a_m, b, q, h, n_r }) = parts.filter(|_| errors.is_empty()) else {
            return Err(InvalidConfig { errors }.into());
        };
        let p = solve_lyapunov_p(&a_m, &q).map_err(|e| AntiWindupError::Lyapunov(e.to_string()))?;
        let reference = LinearReferenceModel::new(&config.reference, period_s).map_err(|e| {
            AntiWindupError::Config(InvalidConfig {
                errors: e
                    .errors
                    .into_iter()
                    .map(|e| e.within("reference"))
                    .collect(),
            })
        })?;
        let (n, m) = b.shape();
        let big_n = n + n_r;
        let sign = DVector::from_column_slice(&config.lambda_sign);
        let lambda0 = config.lambda0.as_ref().map_or_else(
            || &sign * 1f64.clamp(config.lambda_bounds.min, config.lambda_bounds.max),
            |l| DVector::from_column_slice(l),
        );
        let k0 = config.k0.as_ref().map_or_else(
            || DMatrix::zeros(big_n, m),
            |rows| DMatrix::from_fn(big_n, m, |i, j| rows[i][j]),
        );
        let bound = Bound::new(config.bound)?;
        let integral = match (&config.integral, h) {
            (Some(ic), Some(h)) => {
                let n_c = h.nrows();
                Some(Integral {
                    h,
                    limit: DVector::from_column_slice(&ic.limit),
                    reset: ic.reset,
                    reset_u0: ic.reset_u0,
                    xc: DVector::zeros(n_c),
                    xc_dot: DVector::zeros(n_c),
                    xc_dot_prev: DVector::zeros(n_c),
                    has_prev: false,
                })
            }
            _ => None,
        };
        let n_p = n - integral.as_ref().map_or(0, |i| i.xc.len());
        Ok(AntiWindupMrac {
            reference,
            pb: &p * &b,
            p,
            a_m,
            b,
            sign,
            lambda_lo: config.lambda_bounds.min,
            lambda_hi: config.lambda_bounds.max,
            lambda_hat: lambda0.clone(),
            lambda0,
            gamma: Gain::new(&config.gamma, big_n),
            gamma_lambda: Gain::new(&config.gamma_lambda, m),
            u_min: DVector::from_column_slice(&config.u_min),
            u_max: DVector::from_column_slice(&config.u_max),
            rate_max: config.rate_max.as_deref().map(DVector::from_column_slice),
            anti_windup: config.anti_windup,
            k: k0.clone(),
            k0,
            bound,
            safeguard: Safeguard::new(
                config.enable_at_s,
                config.disable_at_s,
                config.divergence.max_gain_norm,
                config.divergence.max_command,
            ),
            period_s,
            integral,
            n_p,
            e_delta: DVector::zeros(n),
            u_prev: DVector::zeros(m),
            u_prev_inf: 0.0,
            x: DVector::zeros(n),
            x_m: DVector::zeros(n),
            e: DVector::zeros(n),
            e_u: DVector::zeros(n),
            omega: DVector::zeros(big_n),
            omega_bar: DVector::zeros(big_n),
            u: DVector::zeros(m),
            u_lin: DVector::zeros(m),
            u_sent: DVector::zeros(m),
            deficit: DVector::zeros(m),
            s: DVector::zeros(m),
            gs: DVector::zeros(m),
            lam_dot: DVector::zeros(m),
            gw: DVector::zeros(big_n),
            e_dot: DVector::zeros(n),
            k_dot: DMatrix::zeros(big_n, m),
        })
    }

    /// Measured plant states `n_p` (the length of `x_p` in [`AntiWindupMrac::step`]).
    #[must_use]
    pub fn plant_states(&self) -> usize {
        self.n_p
    }

    /// References `n_r`.
    #[must_use]
    pub fn references(&self) -> usize {
        self.reference.inputs()
    }

    /// Inputs `m`.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }

    /// The reference model.
    #[must_use]
    pub fn reference(&self) -> &LinearReferenceModel {
        &self.reference
    }

    /// `(A_m, B)` of the error dynamics the law is built on.
    #[must_use]
    pub fn error_dynamics(&self) -> (&DMatrix<f64>, &DMatrix<f64>) {
        (&self.a_m, &self.b)
    }

    /// `P`, the solution of `P A_m + A_mᵀ P = −Q`.
    #[must_use]
    pub fn p(&self) -> &DMatrix<f64> {
        &self.p
    }

    /// The gains `K` (`N × m`: rows of `K_x`, then of `K_r`).
    #[must_use]
    pub fn gains(&self) -> &DMatrix<f64> {
        &self.k
    }

    /// `λ̂`.
    #[must_use]
    pub fn lambda_hat(&self) -> &[f64] {
        self.lambda_hat.as_slice()
    }

    /// The command to send, `sat(u)`, of the last step.
    #[must_use]
    pub fn command(&self) -> &[f64] {
        self.u_sent.as_slice()
    }

    /// The unsaturated command `u` of the last step.
    #[must_use]
    pub fn unsaturated(&self) -> &[f64] {
        self.u.as_slice()
    }

    /// `x = [x_p; x_c]` at the last step's `t`.
    #[must_use]
    pub fn state(&self) -> &[f64] {
        self.x.as_slice()
    }

    /// `x_m` at the last step's `t`.
    #[must_use]
    pub fn reference_state(&self) -> &[f64] {
        self.x_m.as_slice()
    }

    /// `e = x − x_m` at the last step's `t` (the slides' sign).
    #[must_use]
    pub fn error(&self) -> &[f64] {
        self.e.as_slice()
    }

    /// `e_u = e − e_Δ` at the last step's `t` (what the law adapted on).
    #[must_use]
    pub fn error_u(&self) -> &[f64] {
        self.e_u.as_slice()
    }

    /// `e_Δ`, now (after the last step: at `t + T`).
    #[must_use]
    pub fn e_delta(&self) -> &[f64] {
        self.e_delta.as_slice()
    }

    /// The integral states `x_c`, now (empty without the augmentation).
    #[must_use]
    pub fn integral_state(&self) -> &[f64] {
        self.integral.as_ref().map_or(&[], |i| i.xc.as_slice())
    }

    /// Whether the divergence trip has fired.
    #[must_use]
    pub fn is_tripped(&self) -> bool {
        self.safeguard.is_tripped()
    }

    /// Adaptation off for good (the trip latched, the gains back at their initial values): the
    /// fixed-gain loop — the backup law of a restarted controller.
    pub fn switch_off(&mut self) {
        self.trip();
    }

    /// Back to the initial state, trip cleared.
    pub fn reset(&mut self) {
        self.reference.reset();
        self.k.copy_from(&self.k0);
        self.lambda_hat.copy_from(&self.lambda0);
        self.e_delta.fill(0.0);
        self.u_prev.fill(0.0);
        self.u_prev_inf = 0.0;
        self.safeguard.clear();
        if let Some(i) = self.integral.as_mut() {
            i.xc.fill(0.0);
            i.has_prev = false;
        }
    }

    /// One step at scenario time `t` with the measured plant state `x_p` (`plant_states()`) and
    /// the reference `r` (`references()`): see the type's call contract. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `x_p` or `r` has the wrong length (nothing changes).
    pub fn step(
        &mut self,
        t: f64,
        x_p: &[f64],
        r: &[f64],
    ) -> Result<AntiWindupStatus, LengthMismatch> {
        let n = self.x.len();
        let n_p = self.n_p;
        let n_r = self.reference.inputs();
        check_len("x_p", n_p, x_p.len())?;
        check_len("r", n_r, r.len())?;
        let dt = self.period_s;
        // x = [x_p; x_c], with the integrator's reset decided first (it changes x at t).
        let mut did_reset = false;
        if let Some(ig) = self.integral.as_mut() {
            for (i, (dot, ri)) in ig.xc_dot.iter_mut().zip(r).enumerate() {
                let hx: f64 = x_p.iter().enumerate().map(|(j, x)| ig.h[(i, j)] * x).sum();
                *dot = hx - ri;
            }
            if ig.reset && ig.has_prev && self.u_prev_inf >= ig.reset_u0 {
                for i in 0..ig.xc.len() {
                    let extremum = ig.xc_dot[i] * ig.xc_dot_prev[i] <= 0.0;
                    let over = ig.xc[i].abs() > ig.limit[i];
                    if extremum && over {
                        let jump = ig.xc[i].clamp(-ig.limit[i], ig.limit[i]) - ig.xc[i];
                        ig.xc[i] += jump;
                        // e jumps by the same amount: keep e_u continuous (module docs).
                        if self.anti_windup {
                            self.e_delta[n_p + i] += jump;
                        }
                        did_reset = true;
                    }
                }
            }
        }
        self.x.rows_mut(0, n_p).copy_from_slice(x_p);
        if let Some(ig) = self.integral.as_ref() {
            self.x.rows_mut(n_p, n - n_p).copy_from(&ig.xc);
        }
        let sample = self.reference.step(r)?;
        self.x_m.copy_from_slice(sample.state);
        self.e.copy_from(&self.x);
        self.e -= &self.x_m;
        // ω = [x; r] adapts K; ω̄ = [x_p; sat(x_c); r] forms the command.
        self.omega.rows_mut(0, n).copy_from(&self.x);
        self.omega.rows_mut(n, n_r).copy_from_slice(r);
        self.omega_bar.copy_from(&self.omega);
        if let Some(ig) = self.integral.as_ref() {
            for i in 0..ig.xc.len() {
                self.omega_bar[n_p + i] = ig.xc[i].clamp(-ig.limit[i], ig.limit[i]);
            }
        }
        self.u.gemv_tr(1.0, &self.k, &self.omega_bar, 0.0);
        let mut diverged = false;
        if !self.safeguard.is_tripped() && self.safeguard.signal_diverged(&self.u) {
            self.trip();
            diverged = true;
            self.u.gemv_tr(1.0, &self.k, &self.omega_bar, 0.0);
        }
        self.u_lin.gemv_tr(1.0, &self.k, &self.omega, 0.0);
        // The controller's actuator model: slew limit from the last command, then magnitude.
        for i in 0..self.u.len() {
            let mut v = self.u[i];
            if let Some(rate) = self.rate_max.as_ref() {
                let step = rate[i] * dt;
                v = v.clamp(self.u_prev[i] - step, self.u_prev[i] + step);
            }
            self.u_sent[i] = v.clamp(self.u_min[i], self.u_max[i]);
        }
        // The deficit the plant sees relative to K ᵀω: Δu + K_cᵀ Δc (slide 31).
        self.deficit.copy_from(&self.u_sent);
        self.deficit -= &self.u_lin;
        let delta_u_norm = self.u_sent.metric_distance(&self.u);
        self.e_u.copy_from(&self.e);
        if self.anti_windup {
            self.e_u -= &self.e_delta;
        }
        let active = self.safeguard.active(t);
        if active {
            // s = Bᵀ P e_u.
            self.s.gemv_tr(1.0, &self.pb, &self.e_u, 0.0);
            // K̇ = −Γ ω (diag(sign λ) s)ᵀ.
            self.gs.copy_from(&self.s);
            self.gs.component_mul_assign(&self.sign);
            self.gamma.mul_vector(&self.omega, &mut self.gw);
            for j in 0..self.k_dot.ncols() {
                for i in 0..self.k_dot.nrows() {
                    self.k_dot[(i, j)] = -self.gw[i] * self.gs[j];
                }
            }
            if self.anti_windup {
                // λ̂̇ = Γ_λ diag(Δu) Bᵀ P e_u (Δu: the whole deficit).
                self.gs.copy_from(&self.s);
                self.gs.component_mul_assign(&self.deficit);
                self.gamma_lambda.mul_vector(&self.gs, &mut self.lam_dot);
            }
        }
        // e_Δ with λ̂_k (before λ̂ moves): ė_Δ = A_m e_Δ + B diag(λ̂) Δu.
        if self.anti_windup {
            self.gs.copy_from(&self.lambda_hat);
            self.gs.component_mul_assign(&self.deficit);
            self.e_dot.gemv(1.0, &self.a_m, &self.e_delta, 0.0);
            self.e_dot.gemv(1.0, &self.b, &self.gs, 1.0);
            self.e_delta.axpy(dt, &self.e_dot, 1.0);
        }
        if active {
            self.bound.advance(&mut self.k, &mut self.k_dot, dt)?;
            if self.anti_windup {
                self.lambda_hat.axpy(dt, &self.lam_dot, 1.0);
                for i in 0..self.lambda_hat.len() {
                    let mag =
                        (self.lambda_hat[i] * self.sign[i]).clamp(self.lambda_lo, self.lambda_hi);
                    self.lambda_hat[i] = if self.lambda_hat[i].is_finite() {
                        mag * self.sign[i]
                    } else {
                        f64::NAN
                    };
                }
            }
            if self.safeguard.norm_diverged(self.k.norm())
                || self.lambda_hat.iter().any(|v| !v.is_finite())
            {
                self.trip();
                diverged = true;
            }
        }
        if let Some(ig) = self.integral.as_mut() {
            ig.xc.axpy(dt, &ig.xc_dot, 1.0);
            ig.xc_dot_prev.copy_from(&ig.xc_dot);
            ig.has_prev = true;
        }
        self.u_prev.copy_from(&self.u_sent);
        self.u_prev_inf = self.u.amax();
        Ok(AntiWindupStatus {
            active: active && !diverged,
            diverged,
            tripped: self.safeguard.is_tripped(),
            saturated: delta_u_norm > 0.0,
            reset: did_reset,
            gain_norm: self.k.norm(),
            delta_u_norm,
        })
    }

    fn trip(&mut self) {
        self.safeguard.trip();
        self.k.copy_from(&self.k0);
        self.lambda_hat.copy_from(&self.lambda0);
    }
}
