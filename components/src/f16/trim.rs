//! Trim: steady wings-level flight, coordinated turns and pull-ups (Stevens & Lewis, 2nd ed.,
//! §3.6).
//!
//! The trim variables are `z = [throttle, elevator (deg), α (rad), aileron (deg), rudder (deg),
//! β (rad)]`; the remaining states follow from the book's constraints: θ from the rate-of-climb
//! constraint (exact for any φ, β), φ from the turn-coordination
//! constraint, body rates from the turn or pull-up rate, power at its equilibrium
//! `TGEAR(throttle)`. The six equations are `[V̇t/Vt, α̇, β̇, ṗ, q̇, ṙ] = 0` — the book's cost
//! function's terms, kept as a vector.
//!
//! Why a hand-written Levenberg–Marquardt on that square 6×6 system rather than the book's
//! Nelder–Mead simplex on a scalar cost: the acceptance test asks for state derivatives below
//! 1e-8, which LM reaches in a handful of quadratically convergent iterations (residual ~1e-13),
//! whereas a simplex stalls around the square root of machine precision on the cost. Rust's
//! optimisation crates were considered: `argmin` is maintained but brings a framework (traits,
//! observers, its own math backends) for what is 60 lines on top of `nalgebra`, which the crate
//! already uses; the smaller `levenberg-marquardt` crate is tied to specific nalgebra versions.
//!
//! Impossible trims: the solver works on a generous box (throttle up to 3, surfaces ±60°) so that
//! it can find the equilibrium even when that needs more than the aircraft has; a converged
//! solution outside the real limits (throttle 0..1, surface limits, the tables' α and β ranges)
//! is then refused as [`TrimError::Infeasible`], naming the variable and how far it would have
//! to go. A request without any equilibrium is [`TrimError::NotConverged`].
use super::engine::throttle_gearing;
use super::envelope;
use super::model::{
    AILERON, ALPHA, ALTITUDE, BETA, ELEVATOR, F16, N_CONTROLS, N_STATES, P, PHI, POWER, Q, R,
    RUDDER, THETA, THROTTLE, VT,
};
use super::{Manoeuvre, TrimError, TrimRequest, TrimSolverConfig};
use crate::config::InvalidConfig;
use nalgebra::{SMatrix, SVector};

type Vec6 = SVector<f64, 6>;
type Mat6 = SMatrix<f64, 6, 6>;

/// A converged, feasible trim: an equilibrium of the model inside its limits.
#[derive(Debug, Clone, PartialEq)]
pub struct Trim {
    /// The request it answers.
    pub request: TrimRequest,
    /// The CG position of the model it was computed on.
    pub xcg: f64,
    /// The trimmed state (north, east, ψ = 0).
    pub state: [f64; N_STATES],
    /// The trimmed controls `[throttle, elevator, aileron, rudder]`.
    pub control: [f64; N_CONTROLS],
    /// Scaled residual at the trim: `max |[V̇t/Vt, α̇, β̇, ṗ, q̇, ṙ]|` (1/s, rad/s, rad/s²).
    pub residual: f64,
    /// Solver iterations used.
    pub iterations: usize,
}

/// Trims `model` for `request` (book §3.6).
///
/// # Errors
/// [`TrimError::OutOfEnvelope`] for a request outside [`envelope`], [`TrimError::Solver`] for bad
/// settings, [`TrimError::NotConverged`] when no equilibrium is found and
/// [`TrimError::Infeasible`] when the equilibrium needs a control or angle beyond its limits.
pub fn trim(
    model: &F16,
    request: &TrimRequest,
    solver: &TrimSolverConfig,
) -> Result<Trim, TrimError> {
    let errors = request.validate();
    if !errors.is_empty() {
        return Err(TrimError::OutOfEnvelope(InvalidConfig { errors }));
    }
    let errors = solver.validate();
    if !errors.is_empty() {
        return Err(TrimError::Solver(InvalidConfig { errors }));
    }
    let problem = Problem { model, request };
    let (z, residual, iterations) = problem.solve(solver)?;
    check_limits(model, &z)?;
    let (state, control) = problem.assemble(&z);
    Ok(Trim {
        request: *request,
        xcg: model.xcg(),
        state,
        control,
        residual,
        iterations,
    })
}

/// Lower and upper bounds of `z` while solving (wider than the real limits on purpose).
const SOLVER_BOX: [(f64, f64); 6] = [
    (-1.0, 3.0),
    (-60.0, 60.0),
    (-0.5, 1.2),
    (-60.0, 60.0),
    (-60.0, 60.0),
    (-0.5, 0.5),
];

/// Central-difference steps of `z` for the Jacobian.
const JAC_STEP: [f64; 6] = [1e-6, 1e-5, 1e-7, 1e-5, 1e-5, 1e-7];

struct Problem<'a> {
    model: &'a F16,
    request: &'a TrimRequest,
}

impl Problem<'_> {
    /// State and controls for trim variables `z`, from the book's constraints.
    fn assemble(&self, z: &Vec6) -> ([f64; N_STATES], [f64; N_CONTROLS]) {
        let rq = self.request;
        let g = self.model.data().constants.g_ft_s2;
        let (thtl, el, alpha, ail, rdr, beta) = (z[0], z[1], z[2], z[3], z[4], z[5]);
        let vt = rq.vt_ft_s;
        let gamma = rq.flight_path_deg.to_radians();
        let (turn_rate, pitch_rate) = match rq.manoeuvre {
            Manoeuvre::WingsLevel => (0.0, 0.0),
            Manoeuvre::CoordinatedTurn { turn_rate_rad_s } => (turn_rate_rad_s, 0.0),
            Manoeuvre::PullUp { pitch_rate_rad_s } => (0.0, pitch_rate_rad_s),
        };
        let phi = if turn_rate == 0.0 {
            0.0
        } else {
            coordinated_bank(turn_rate * vt / g, alpha, beta, gamma)
        };
        let theta = climb_pitch(alpha, beta, phi, gamma);
        let (p, q, r) = if turn_rate == 0.0 {
            (0.0, pitch_rate, 0.0)
        } else {
            (
                -turn_rate * theta.sin(),
                turn_rate * phi.sin() * theta.cos(),
                turn_rate * phi.cos() * theta.cos(),
            )
        };
        let mut x = [0.0; N_STATES];
        x[VT] = vt;
        x[ALPHA] = alpha;
        x[BETA] = beta;
        x[PHI] = phi;
        x[THETA] = theta;
        x[P] = p;
        x[Q] = q;
        x[R] = r;
        x[ALTITUDE] = rq.altitude_ft;
        x[POWER] = throttle_gearing(thtl);
        let mut u = [0.0; N_CONTROLS];
        u[THROTTLE] = thtl;
        u[ELEVATOR] = el;
        u[AILERON] = ail;
        u[RUDDER] = rdr;
        (x, u)
    }

    /// The scaled trim equations `[V̇t/Vt, α̇, β̇, ṗ, q̇, ṙ]` at `z`.
    fn residual(&self, z: &Vec6) -> Vec6 {
        let (x, u) = self.assemble(z);
        let xd = self.model.derivatives(&x, &u);
        Vec6::new(xd[VT] / x[VT], xd[ALPHA], xd[BETA], xd[P], xd[Q], xd[R])
    }

    fn jacobian(&self, z: &Vec6) -> Mat6 {
        let mut j = Mat6::zeros();
        for k in 0..6 {
            let mut zp = *z;
            let mut zm = *z;
            zp[k] += JAC_STEP[k];
            zm[k] -= JAC_STEP[k];
            let col = (self.residual(&zp) - self.residual(&zm)) / (2.0 * JAC_STEP[k]);
            j.set_column(k, &col);
        }
        j
    }

    /// A first guess: α from the lift the load factor needs, a cruise throttle.
    fn initial_guess(&self) -> Vec6 {
        let rq = self.request;
        let c = &self.model.data().constants;
        let qbar = super::air_data(rq.vt_ft_s, rq.altitude_ft).qbar_psf;
        let load = match rq.manoeuvre {
            Manoeuvre::WingsLevel => 1.0,
            Manoeuvre::CoordinatedTurn { turn_rate_rad_s } => {
                (1.0 + (turn_rate_rad_s * rq.vt_ft_s / c.g_ft_s2).powi(2)).sqrt()
            }
            Manoeuvre::PullUp { pitch_rate_rad_s } => {
                1.0 + pitch_rate_rad_s * rq.vt_ft_s / c.g_ft_s2
            }
        };
        let cl_needed = load * c.weight_lbf / (qbar * c.wing_area_ft2);
        // CZ(α) ≈ −0.1 − 3.6 α near the origin (table `cz`).
        let alpha = ((cl_needed - 0.1) / 3.6).clamp(-0.15, 0.7);
        Vec6::new(0.3, 0.0, alpha, 0.0, 0.0, 0.0)
    }

    /// Levenberg–Marquardt: returns `(z, residual, iterations)` or `NotConverged`.
    fn solve(&self, cfg: &TrimSolverConfig) -> Result<(Vec6, f64, usize), TrimError> {
        let cost = |e: &Vec6| {
            let c = e.norm_squared();
            if c.is_finite() {
                c
            } else {
                f64::INFINITY
            }
        };
        let mut z = self.initial_guess();
        let mut e = self.residual(&z);
        let mut c = cost(&e);
        let mut mu = 1e-3;
        for it in 0..cfg.max_iterations {
            let r = e.amax();
            if r <= cfg.tolerance {
                return Ok((z, r, it));
            }
            let j = self.jacobian(&z);
            let jtj = j.transpose() * j;
            let g = j.transpose() * e;
            let mut improved = false;
            while mu < 1e12 {
                let mut a = jtj;
                for k in 0..6 {
                    a[(k, k)] += mu * jtj[(k, k)].max(1e-12);
                }
                let Some(step) = a.lu().solve(&(-g)) else {
                    mu *= 10.0;
                    continue;
                };
                let mut trial = z + step;
                for (k, (lo, hi)) in SOLVER_BOX.iter().enumerate() {
                    trial[k] = trial[k].clamp(*lo, *hi);
                }
                let et = self.residual(&trial);
                let ct = cost(&et);
                if ct < c {
                    z = trial;
                    e = et;
                    c = ct;
                    mu = (mu / 10.0).max(1e-15);
                    improved = true;
                    break;
                }
                mu *= 10.0;
            }
            if !improved {
                return Err(TrimError::NotConverged {
                    iterations: it + 1,
                    residual: e.amax(),
                    tolerance: cfg.tolerance,
                });
            }
        }
        let r = e.amax();
        if r <= cfg.tolerance {
            return Ok((z, r, cfg.max_iterations));
        }
        Err(TrimError::NotConverged {
            iterations: cfg.max_iterations,
            residual: r,
            tolerance: cfg.tolerance,
        })
    }
}

/// Refuses a converged equilibrium outside the aircraft's limits or the tables' range.
fn check_limits(model: &F16, z: &Vec6) -> Result<(), TrimError> {
    let c = &model.data().constants;
    let (alo, ahi) = envelope::ALPHA_RANGE_DEG;
    let (el, ail, rdr) = (
        c.elevator_limit_deg,
        c.aileron_limit_deg,
        c.rudder_limit_deg,
    );
    let surface = "beyond the surface's deflection limit";
    let checks: [(&'static str, f64, f64, f64, &'static str, &'static str); 6] = [
        (
            "throttle",
            z[0],
            0.0,
            1.0,
            "less than idle thrust is needed (descent too steep for the drag)",
            "more than maximum thrust is needed",
        ),
        ("elevator_deg", z[1], -el, el, surface, surface),
        (
            "alpha_deg",
            z[2].to_degrees(),
            alo,
            ahi,
            "below the α range of the aerodynamic tables",
            "above the α range of the aerodynamic tables (not enough lift)",
        ),
        ("aileron_deg", z[3], -ail, ail, surface, surface),
        ("rudder_deg", z[4], -rdr, rdr, surface, surface),
        (
            "beta_deg",
            z[5].to_degrees(),
            -envelope::BETA_MAX_DEG,
            envelope::BETA_MAX_DEG,
            "outside the β range of the aerodynamic tables",
            "outside the β range of the aerodynamic tables",
        ),
    ];
    for (variable, value, min, max, below, above) in checks {
        if !(min..=max).contains(&value) {
            return Err(TrimError::Infeasible {
                variable,
                value,
                min,
                max,
                reason: if value > max { above } else { below },
            });
        }
    }
    Ok(())
}

/// Bank angle of a coordinated turn (book §3.6, turn-coordination constraint), with
/// `g_turn = ψ̇ Vt / g`.
#[must_use]
fn coordinated_bank(g_turn: f64, alpha: f64, beta: f64, gamma: f64) -> f64 {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let ta = sa / ca;
    let a = 1.0 - g_turn * ta * sb;
    let b = gamma.sin() / cb;
    let c = 1.0 + g_turn * g_turn * cb * cb;
    let num = g_turn
        * (cb / ca)
        * ((a - b * b) + b * ta * (c * (1.0 - b * b) + g_turn * g_turn * sb * sb).sqrt());
    let den = a * a - b * b * (1.0 + c * ta * ta);
    (num / den).atan()
}

/// Pitch attitude from the rate-of-climb constraint (book §3.6): `sin γ = a sin θ − b cos θ` with
/// `a = cos α cos β`, `b = sin φ sin β + cos φ sin α cos β`.
#[must_use]
fn climb_pitch(alpha: f64, beta: f64, phi: f64, gamma: f64) -> f64 {
    let a = alpha.cos() * beta.cos();
    let b = phi.sin() * beta.sin() + phi.cos() * alpha.sin() * beta.cos();
    let sg = gamma.sin();
    ((a * b + sg * (a * a - sg * sg + b * b).sqrt()) / (a * a - sg * sg)).atan()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constraints_reduce_to_the_simple_cases() {
        // Wings level, no sideslip: θ = α + γ.
        let th = climb_pitch(0.05, 0.0, 0.0, 0.1);
        assert!((th - 0.15).abs() < 1e-12);
        // Level turn, small α, β = 0: tan φ ≈ ψ̇ Vt / g.
        let phi = coordinated_bank(1.0, 0.0, 0.0, 0.0);
        assert!((phi - std::f64::consts::FRAC_PI_4).abs() < 1e-12);
    }
}
