//! The L1 controller core (call contract on [`L1Controller`]; the equations and the
//! discretisation are the parent module's).
use super::config::{L1Config, L1Design};
use crate::adaptive::common::{scale_onto_ball, AdaptiveStatus, Safeguard};
use crate::config::{into_result, ConfigError, InvalidConfig};
use crate::math::{check_len, zoh, IntervalProjection, LengthMismatch, Projection};
use nalgebra::DMatrix;

/// What one [`L1Controller::step`] produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct L1Output {
    /// The adaptation status (`weight_norm`: the norm of every estimate, `ω̂ − ω̂(0)` included).
    pub status: AdaptiveStatus,
    /// Every command entry is finite.
    pub command_finite: bool,
}

/// Study 002's L1 controller as a step core (module docs).
///
/// Call contract:
/// - [`L1Controller::new`]`(config, period_s)` validates ([`L1Config::validate`]), computes the
///   design, the ZOH matrices (predictor per sub-step; reference model, controller states and
///   filter per frame) and preallocates every buffer.
/// - [`L1Controller::step`]`(t, x_p, z_c)` at `t_k` (successive calls one period apart): the
///   first call sets `x̂ = x_m = x`; computes `u = u_L + u_ad` at `t_k` ([`L1Controller::command`])
///   then advances the filter, predictor, laws, reference model and controller states to
///   `t_k + T`. No allocation.
/// - [`L1Controller::reset`]: back to the initial estimates, controller states zero, untripped,
///   next step initialises again.
#[derive(Debug, Clone, PartialEq)]
pub struct L1Controller {
    design: L1Design,
    n: usize,
    m: usize,
    q: usize,
    np: usize,
    gamma: f64,
    h: f64,
    substeps: usize,
    safeguard: Safeguard,
    proj_omega: IntervalProjection,
    proj_theta: IntervalProjection,
    proj_sigma: IntervalProjection,
    proj_kx: Projection,
    proj_kz: Projection,
    // Discrete matrices.
    pb1: DMatrix<f64>,
    pred_ad: DMatrix<f64>,
    pred_b1: DMatrix<f64>,
    pred_bz: DMatrix<f64>,
    ref_ad: DMatrix<f64>,
    ref_bz: DMatrix<f64>,
    ctl_ad: DMatrix<f64>,
    ctl_b: DMatrix<f64>,
    fil_ad: DMatrix<f64>,
    fil_bd: Vec<f64>,
    fil_c: Vec<f64>,
    // State.
    started: bool,
    /// Adaptation ran in the previous frame (its `x̂` is a prediction, not a stale copy).
    was_active: bool,
    omega0: Vec<f64>,
    omega_hat: Vec<f64>,
    theta: Vec<f64>,
    sigma: Vec<f64>,
    kx: DMatrix<f64>,
    kz: DMatrix<f64>,
    xi: Vec<f64>,
    x_c: Vec<f64>,
    x_hat: Vec<f64>,
    x_m: Vec<f64>,
    // Reported at t_k.
    x: Vec<f64>,
    x_hat_at: Vec<f64>,
    x_m_at: Vec<f64>,
    u: Vec<f64>,
    u_l: Vec<f64>,
    u_ad: Vec<f64>,
    // Work buffers.
    xt: Vec<f64>,
    s: Vec<f64>,
    r_hat: Vec<f64>,
    tmp: Vec<f64>,
    tmp_d: Vec<f64>,
    col_n: Vec<f64>,
    col_q: Vec<f64>,
    ctl_in: Vec<f64>,
}

/// `out = β out + M v` (shapes fixed at construction).
fn mat_vec(out: &mut [f64], m: &DMatrix<f64>, v: &[f64], beta: f64) {
    for (i, o) in out.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (j, vj) in v.iter().enumerate() {
            acc += m[(i, j)] * vj;
        }
        *o = beta * *o + acc;
    }
}

/// The ZOH matrices of one controller (see [`L1Controller`]'s call contract).
struct Discrete {
    /// Predictor over one sub-step, inputs `[B1 B_m]`.
    pred: crate::math::ZohModel,
    /// Reference model over one frame.
    reference: crate::math::ZohModel,
    /// The baseline's own states over one frame: `ẋ_c = A_cc x_c + [A_cp B2_c] [x_p; z_c]`.
    ctl_ad: DMatrix<f64>,
    ctl_b: DMatrix<f64>,
    /// `D(s)` over one frame.
    filter: crate::math::ZohModel,
}

/// Discretises `design` at frame `period_s` and sub-step `h`; a failure names the part of the
/// config its matrix comes from (`baseline` for `A_m`, `a` for the controller states, `filter`).
fn discretise(design: &L1Design, period_s: f64, h: f64) -> Result<Discrete, InvalidConfig> {
    let zoh_err = |key: &'static str| {
        move |e: crate::math::DiscretiseError| bad_config(key, format!("ZOH: {e}"))
    };
    let (n, m) = design.b1.shape();
    let q = design.b2.ncols();
    let np = design.measured_states;
    let nc = n - np;
    let mut pb = DMatrix::zeros(n, m + q);
    pb.view_mut((0, 0), (n, m)).copy_from(&design.b1);
    pb.view_mut((0, m), (n, q)).copy_from(&design.b_m);
    let pred = zoh(&design.a_m, &pb, h).map_err(zoh_err("baseline"))?;
    let reference = zoh(&design.a_m, &design.b_m, period_s).map_err(zoh_err("baseline"))?;
    let (ctl_ad, ctl_b) = if nc > 0 {
        let acc = design.a.view((np, np), (nc, nc)).into_owned();
        let mut bc = DMatrix::zeros(nc, np + q);
        bc.view_mut((0, 0), (nc, np))
            .copy_from(&design.a.view((np, 0), (nc, np)));
        bc.view_mut((0, np), (nc, q))
            .copy_from(&design.b2.view((np, 0), (nc, q)));
        let d = zoh(&acc, &bc, period_s).map_err(zoh_err("a"))?;
        (d.ad, d.bd)
    } else {
        (DMatrix::zeros(0, 0), DMatrix::zeros(0, np + q))
    };
    let filter = zoh(&design.filter.a, &design.filter.b, period_s).map_err(zoh_err("filter"))?;
    Ok(Discrete {
        pred,
        reference,
        ctl_ad,
        ctl_b,
        filter,
    })
}

fn bad_config(key: &str, reason: String) -> InvalidConfig {
    InvalidConfig {
        errors: vec![ConfigError::new(key, reason)],
    }
}

impl L1Controller {
    /// The controller for `period_s`, or every problem of `config`.
    ///
    /// # Errors
    /// [`InvalidConfig`] with every problem's key.
    pub fn new(config: &L1Config, period_s: f64) -> Result<Self, InvalidConfig> {
        into_result(config.validate(period_s))?;
        let design = config.design().map_err(|errors| InvalidConfig { errors })?;
        let (n, m) = design.b1.shape();
        let q = design.b2.ncols();
        let np = design.measured_states;
        let nc = n - np;
        let h = period_s / config.substeps as f64;
        let dm = discretise(&design, period_s, h)?;
        let d = design.filter.order();
        let b = config.bounds;
        let proj_err = |e: crate::math::ProjectionError| bad_config("bounds", e.to_string());
        let omega0 = if config.omega0.is_empty() {
            vec![1.0; m]
        } else {
            config.omega0.clone()
        };
        Ok(L1Controller {
            n,
            m,
            q,
            np,
            gamma: config.gamma,
            h,
            substeps: config.substeps,
            safeguard: Safeguard::new(
                config.enable_at_s,
                config.disable_at_s,
                config.divergence.max_weight_norm,
                config.divergence.max_u_ad,
            ),
            proj_omega: IntervalProjection::new(config.omega_lower, config.omega_upper, b.epsilon)
                .map_err(proj_err)?,
            proj_theta: IntervalProjection::new(-b.theta, b.theta, b.epsilon).map_err(proj_err)?,
            proj_sigma: IntervalProjection::new(-b.sigma, b.sigma, b.epsilon).map_err(proj_err)?,
            proj_kx: Projection::new(b.k_x, b.epsilon).map_err(proj_err)?,
            proj_kz: Projection::new(b.k_z, b.epsilon).map_err(proj_err)?,
            pb1: &design.p * &design.b1,
            pred_ad: dm.pred.ad,
            pred_b1: dm.pred.bd.columns(0, m).into_owned(),
            pred_bz: dm.pred.bd.columns(m, q).into_owned(),
            ref_ad: dm.reference.ad,
            ref_bz: dm.reference.bd,
            ctl_ad: dm.ctl_ad,
            ctl_b: dm.ctl_b,
            fil_ad: dm.filter.ad,
            fil_bd: dm.filter.bd.column(0).iter().copied().collect(),
            fil_c: design.filter.c.row(0).iter().copied().collect(),
            started: false,
            was_active: false,
            omega_hat: omega0.clone(),
            omega0,
            theta: vec![0.0; m],
            sigma: vec![0.0; m],
            kx: DMatrix::zeros(n, m),
            kz: DMatrix::zeros(q, m),
            xi: vec![0.0; m * d],
            x_c: vec![0.0; nc],
            x_hat: vec![0.0; n],
            x_m: vec![0.0; n],
            x: vec![0.0; n],
            x_hat_at: vec![0.0; n],
            x_m_at: vec![0.0; n],
            u: vec![0.0; m],
            u_l: vec![0.0; m],
            u_ad: vec![0.0; m],
            xt: vec![0.0; n],
            s: vec![0.0; m],
            r_hat: vec![0.0; m],
            tmp: vec![0.0; n],
            tmp_d: vec![0.0; d],
            col_n: vec![0.0; n],
            col_q: vec![0.0; q],
            ctl_in: vec![0.0; np + q],
            design,
        })
    }

    /// The design (matrices, filter, `P`).
    #[must_use]
    pub fn design(&self) -> &L1Design {
        &self.design
    }

    /// `(n, m, q, n_p)`: states, inputs, commands, measured states.
    #[must_use]
    pub fn dimensions(&self) -> (usize, usize, usize, usize) {
        (self.n, self.m, self.q, self.np)
    }

    /// The command `u = u_L + u_ad` of the last step.
    #[must_use]
    pub fn command(&self) -> &[f64] {
        &self.u
    }

    /// The baseline part `u_L` of the last step.
    #[must_use]
    pub fn u_l(&self) -> &[f64] {
        &self.u_l
    }

    /// The adaptive part `u_ad` of the last step.
    #[must_use]
    pub fn u_ad(&self) -> &[f64] {
        &self.u_ad
    }

    /// The extended state `x(t_k) = [x_p; x_c]` of the last step.
    #[must_use]
    pub fn state(&self) -> &[f64] {
        &self.x
    }

    /// The predictor `x̂(t_k)` of the last step.
    #[must_use]
    pub fn predictor(&self) -> &[f64] {
        &self.x_hat_at
    }

    /// The reference model `x_m(t_k)` (`ẋ_m = A_m x_m + B_m z_c`, Eq. (57)) of the last step.
    #[must_use]
    pub fn reference(&self) -> &[f64] {
        &self.x_m_at
    }

    /// `ω̂`.
    #[must_use]
    pub fn omega_hat(&self) -> &[f64] {
        &self.omega_hat
    }

    /// `θ̂`.
    #[must_use]
    pub fn theta_hat(&self) -> &[f64] {
        &self.theta
    }

    /// `σ̂`.
    #[must_use]
    pub fn sigma_hat(&self) -> &[f64] {
        &self.sigma
    }

    /// `k̂_x` (`n × m`).
    #[must_use]
    pub fn kx_hat(&self) -> &DMatrix<f64> {
        &self.kx
    }

    /// `k̂_z` (`q × m`).
    #[must_use]
    pub fn kz_hat(&self) -> &DMatrix<f64> {
        &self.kz
    }

    /// Whether the divergence trip has fired.
    #[must_use]
    pub fn is_tripped(&self) -> bool {
        self.safeguard.is_tripped()
    }

    /// The norm of every estimate, `ω̂ − ω̂(0)` included.
    #[must_use]
    pub fn estimate_norm(&self) -> f64 {
        let w: f64 = self
            .omega_hat
            .iter()
            .zip(&self.omega0)
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        let t: f64 = self.theta.iter().chain(&self.sigma).map(|v| v * v).sum();
        (w + t + self.kx.norm_squared() + self.kz.norm_squared()).sqrt()
    }

    /// Adaptation off for good (the trip latched): the estimates stay at their initial values
    /// and `u_ad = 0` — the backup law of a restarted controller.
    pub fn switch_off(&mut self) {
        self.safeguard.trip();
        self.u_ad.fill(0.0);
    }

    /// Back to the initial estimates (module docs).
    pub fn reset(&mut self) {
        self.started = false;
        self.was_active = false;
        self.safeguard.clear();
        self.omega_hat.copy_from_slice(&self.omega0);
        self.theta.fill(0.0);
        self.sigma.fill(0.0);
        self.kx.fill(0.0);
        self.kz.fill(0.0);
        self.xi.fill(0.0);
        self.x_c.fill(0.0);
        self.u.fill(0.0);
        self.u_ad.fill(0.0);
        self.u_l.fill(0.0);
    }

    fn status(&self, active: bool, diverged: bool) -> AdaptiveStatus {
        self.safeguard
            .status(active, diverged, self.estimate_norm())
    }

    /// One frame at scenario time `t` with the measured states `x_p` (`n_p`) and the command
    /// `z_c` (`q`): see the type's call contract. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `x_p` or `z_c` has the wrong length (nothing changes).
    pub fn step(&mut self, t: f64, x_p: &[f64], z_c: &[f64]) -> Result<L1Output, LengthMismatch> {
        check_len("x_p", self.np, x_p.len())?;
        check_len("z_c", self.q, z_c.len())?;
        let (n, m, np) = (self.n, self.m, self.np);
        self.x[..np].copy_from_slice(x_p);
        self.x[np..].copy_from_slice(&self.x_c);
        if !self.started {
            self.started = true;
            self.x_hat.copy_from_slice(&self.x);
            self.x_m.copy_from_slice(&self.x);
        }
        let active = self.safeguard.active(t);
        if !active || !self.was_active {
            // Off, or switching on now: the predictor starts at this frame's measurement (x̃ = 0).
            self.x_hat.copy_from_slice(&self.x);
        }
        if !active {
            // Off: the filter at rest.
            self.xi.fill(0.0);
        }
        self.x_hat_at.copy_from_slice(&self.x_hat);
        self.x_m_at.copy_from_slice(&self.x_m);
        // u_L = K_x x + K_z z_c.
        mat_vec(&mut self.u_l, &self.design.k_x, &self.x, 0.0);
        mat_vec(&mut self.u_l, &self.design.k_z, z_c, 1.0);
        // u_ad = −k C_D ξ (the filter is strictly proper: no algebraic loop through ω̂ u_ad).
        let d = self.fil_c.len();
        let mut diverged = false;
        for i in 0..m {
            let y: f64 = self.xi[i * d..(i + 1) * d]
                .iter()
                .zip(&self.fil_c)
                .map(|(a, b)| a * b)
                .sum();
            self.u_ad[i] = if active { -self.design.k[i] * y } else { 0.0 };
        }
        if active && self.safeguard.signal_diverged(&self.u_ad) {
            self.safeguard.trip();
            diverged = true;
            self.u_ad.fill(0.0);
        }
        for i in 0..m {
            self.u[i] = self.u_l[i] + self.u_ad[i];
        }
        let command_finite = self.u.iter().all(|v| v.is_finite());
        let active = active && !diverged;
        if active {
            let x_inf = self.x.iter().fold(0.0f64, |a, v| a.max(v.abs()));
            // The filter sees r̂_k of the estimates at t_k, held over the frame.
            self.regressor_sum(x_inf, z_c);
            for i in 0..m {
                let xi = &mut self.xi[i * d..(i + 1) * d];
                mat_vec(&mut self.tmp_d, &self.fil_ad, xi, 0.0);
                for (j, v) in xi.iter_mut().enumerate() {
                    *v = self.tmp_d[j] + self.fil_bd[j] * self.r_hat[i];
                }
            }
            for _ in 0..self.substeps {
                self.predictor_and_laws(x_inf, z_c);
            }
            if self.safeguard.norm_diverged(self.estimate_norm()) {
                self.safeguard.trip();
                diverged = true;
            }
        }
        // Reference model and the baseline's own states over [t_k, t_k + T].
        mat_vec(&mut self.tmp, &self.ref_ad, &self.x_m, 0.0);
        mat_vec(&mut self.tmp, &self.ref_bz, z_c, 1.0);
        self.x_m.copy_from_slice(&self.tmp);
        if n > np {
            self.ctl_in[..np].copy_from_slice(x_p);
            self.ctl_in[np..].copy_from_slice(z_c);
            let nc = n - np;
            mat_vec(&mut self.tmp[..nc], &self.ctl_ad, &self.x_c, 0.0);
            mat_vec(&mut self.tmp[..nc], &self.ctl_b, &self.ctl_in, 1.0);
            self.x_c.copy_from_slice(&self.tmp[..nc]);
        }
        self.was_active = active && !diverged;
        Ok(L1Output {
            status: self.status(active && !diverged, diverged),
            command_finite,
        })
    }

    /// `r̂ = ω̂ u_ad + θ̂ ‖x‖∞ + σ̂ + k̂_xᵀ x + k̂_zᵀ z_c` into `r_hat`.
    fn regressor_sum(&mut self, x_inf: f64, z_c: &[f64]) {
        for i in 0..self.m {
            let kx: f64 = self
                .kx
                .column(i)
                .iter()
                .zip(&self.x)
                .map(|(a, b)| a * b)
                .sum();
            let kz: f64 = self.kz.column(i).iter().zip(z_c).map(|(a, b)| a * b).sum();
            self.r_hat[i] =
                self.omega_hat[i] * self.u_ad[i] + self.theta[i] * x_inf + self.sigma[i] + kx + kz;
        }
    }

    /// One sub-step `h`: the laws by forward Euler with projection (rates at `x̃_j`), then the
    /// predictor exactly (ZOH) with the updated estimates.
    fn predictor_and_laws(&mut self, x_inf: f64, z_c: &[f64]) {
        let (n, q, h, g) = (self.n, self.q, self.h, self.gamma);
        for i in 0..n {
            self.xt[i] = self.x_hat[i] - self.x[i];
        }
        // s = B1ᵀ P x̃ = (P B1)ᵀ x̃.
        for (i, s) in self.s.iter_mut().enumerate() {
            *s = self
                .pb1
                .column(i)
                .iter()
                .zip(&self.xt)
                .map(|(a, b)| a * b)
                .sum();
        }
        // Laws, Euler with the rates at x̃(t_j).
        for i in 0..self.m {
            let s = self.s[i];
            let (lo, hi) = self.proj_omega.bounds();
            let w = self.omega_hat[i]
                + h * g
                    * self
                        .proj_omega
                        .project(self.omega_hat[i], -s * self.u_ad[i]);
            self.omega_hat[i] = w.clamp(lo, hi);
            let (lo, hi) = self.proj_theta.bounds();
            let th = self.theta[i] + h * g * self.proj_theta.project(self.theta[i], -s * x_inf);
            self.theta[i] = th.clamp(lo, hi);
            let (lo, hi) = self.proj_sigma.bounds();
            let sg = self.sigma[i] + h * g * self.proj_sigma.project(self.sigma[i], -s);
            self.sigma[i] = sg.clamp(lo, hi);
            for j in 0..n {
                self.col_n[j] = -s * self.x[j];
            }
            let col = &mut self.kx.as_mut_slice()[i * n..(i + 1) * n];
            // Same lengths by construction: the projection cannot fail.
            let _ = self.proj_kx.project_in_place(col, &mut self.col_n);
            for (c, y) in col.iter_mut().zip(&self.col_n) {
                *c += h * g * y;
            }
            clip(col, self.proj_kx.theta_max());
            if q > 0 {
                for (c, z) in self.col_q.iter_mut().zip(z_c) {
                    *c = -s * z;
                }
                let col = &mut self.kz.as_mut_slice()[i * q..(i + 1) * q];
                let _ = self.proj_kz.project_in_place(col, &mut self.col_q);
                for (c, y) in col.iter_mut().zip(&self.col_q) {
                    *c += h * g * y;
                }
                clip(col, self.proj_kz.theta_max());
            }
        }
        // Predictor x̂ ← A_d x̂ + B_d1 r̂ + B_dz z_c with the estimates just updated (the
        // semi-implicit order: see the module docs).
        self.regressor_sum(x_inf, z_c);
        mat_vec(&mut self.tmp, &self.pred_ad, &self.x_hat, 0.0);
        mat_vec(&mut self.tmp, &self.pred_b1, &self.r_hat, 1.0);
        mat_vec(&mut self.tmp, &self.pred_bz, z_c, 1.0);
        self.x_hat.copy_from_slice(&self.tmp);
    }
}

/// Scales `v` back onto the ball of radius `max` when it is outside (the norm a plain sum of
/// squares, as this core has always measured it).
fn clip(v: &mut [f64], max: f64) {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    scale_onto_ball(v.iter_mut(), norm, max);
}

#[cfg(test)]
mod tests {
    use super::super::{realise_filter, L1BaselineConfig, L1BoundsConfig, L1FilterConfig};
    use super::*;

    #[test]
    fn first_order_filter_realises_one_over_s() {
        let f = realise_filter(&[1.0], &[1.0, 0.0]).expect("valid");
        assert_eq!(f.a[(0, 0)], 0.0);
        assert_eq!((f.b[(0, 0)], f.c[(0, 0)]), (1.0, 1.0));
        // C = 20/(s + 20): pole −20, gain 20.
        let cl = f.closed_loop(20.0);
        assert_eq!(cl.a[(0, 0)], -20.0);
        assert_eq!(cl.c[(0, 0)], 20.0);
    }

    /// A design with two measured states and one controller state (an integrator).
    fn design() -> L1Design {
        let config = L1Config {
            a: vec![
                vec![-1.0, 0.0, 0.0],
                vec![0.0, -2.0, 0.0],
                vec![-1.0, 0.0, 0.0],
            ],
            b1: vec![vec![1.0], vec![1.0], vec![0.0]],
            b2: vec![vec![0.0], vec![0.0], vec![1.0]],
            measured_states: Some(2),
            baseline: L1BaselineConfig::Gains {
                k_x: vec![vec![0.0, 0.0, 1.0]],
                k_z: vec![],
            },
            lyapunov_q: vec![
                vec![1.0, 0.0, 0.0],
                vec![0.0, 1.0, 0.0],
                vec![0.0, 0.0, 1.0],
            ],
            gamma: 10.0,
            omega_lower: 0.5,
            omega_upper: 1.5,
            omega0: vec![],
            bounds: L1BoundsConfig {
                theta: 1.0,
                sigma: 1.0,
                k_x: 1.0,
                k_z: 1.0,
                epsilon: 0.1,
            },
            k: vec![10.0],
            filter: L1FilterConfig::FirstOrder,
            substeps: 1,
            regressor_bound: 1.0,
            divergence: crate::adaptive::DivergenceConfig {
                max_weight_norm: 1.0,
                max_u_ad: 10.0,
            },
            enable_at_s: 0.0,
            disable_at_s: None,
            lipschitz: None,
        };
        config.design().expect("valid")
    }

    #[test]
    fn each_discretisation_failure_names_its_own_key() {
        let keys = |d: &L1Design| match discretise(d, 0.01, 0.01) {
            Ok(_) => vec![],
            Err(e) => e.errors.into_iter().map(|e| e.key).collect::<Vec<_>>(),
        };
        let ok = design();
        assert!(keys(&ok).is_empty());
        let mut d = ok.clone();
        d.filter.a[(0, 0)] = f64::NAN;
        assert_eq!(keys(&d), ["filter"]);
        let mut d = ok.clone();
        d.a_m[(0, 0)] = f64::INFINITY;
        assert_eq!(keys(&d), ["baseline"]);
        let mut d = ok.clone();
        // The integrator's own row of A (a controller state).
        d.a[(2, 2)] = f64::NAN;
        assert_eq!(keys(&d), ["a"]);
    }
}
