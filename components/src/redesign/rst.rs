//! R-S-T pole placement (study 004 eq. 24; Landau & Zito, *Digital Control Systems*, ch. 3).
use super::{
    poles_polynomial, shift_in, solve_diophantine, validate_poles, ArxModel, BuildError,
    DesignError, PoleSpec, Poly, Redesign, POLY_CAPACITY,
};
use crate::config::{into_result, Checks, ConfigError};
use serde::{Deserialize, Serialize};

fn yes() -> bool {
    true
}

/// Config of an [`RstController`].
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct RstConfig {
    /// Sample period `T_s`, s (> 0): maps continuous pole specs to `z = e^{s T_s}`.
    pub sample_period_s: f64,
    /// The closed-loop (regulation) poles, `P(q⁻¹) = ∏ (1 − zᵢ q⁻¹)`; fewer poles than
    /// `deg A + deg B + d (+ 1 with the integrator)` leave the rest at `z = 0`.
    pub closed_loop_poles: Vec<PoleSpec>,
    /// The tracking reference model's poles `A_m`; `B_m = A_m(1)` (unit static gain, no zeros).
    /// Empty: `y* = r`.
    #[serde(default)]
    pub tracking_poles: Vec<PoleSpec>,
    /// Put the integrator `H_S = 1 − q⁻¹` in `S` (zero steady-state error against constant
    /// disturbances and model error); default true.
    #[serde(default = "yes")]
    pub integrator: bool,
}

impl RstConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("sample_period_s", self.sample_period_s);
        let mut e = c.finish();
        validate_poles("closed_loop_poles", &self.closed_loop_poles, &mut e);
        validate_poles("tracking_poles", &self.tracking_poles, &mut e);
        e
    }
}

/// The polynomials of one R-S-T design: `S(q⁻¹) u(t) + R(q⁻¹) y(t) = T(q⁻¹) y*(t)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RstDesign {
    /// `S = H_S S'` (monic; contains `1 − q⁻¹` with the integrator).
    pub s: Poly,
    /// `R`.
    pub r: Poly,
    /// `T = P / B(1)`.
    pub t: Poly,
}

/// Designs `R`, `S`, `T` for `model` placing the closed-loop poles `P` (pure, no allocation).
///
/// Solves `(A H_S) S' + (q⁻ᵈ B) R = P` with [`solve_diophantine`] (`H_S = 1 − q⁻¹` when
/// `integrator`, else 1), so `deg S = deg B + d − 1 (+1)`, `deg R = deg A − 1 (+1)`, and
/// `deg P ≤ deg A + deg B + d − 1 (+1)`; then `S = H_S S'` and `T = P / B(1)` (Landau), which
/// makes the transfer `y*/ → y` equal to `q⁻ᵈ B / B(1)`: unit static gain, poles cancelled by
/// `T`, tracking set by the reference model alone.
pub fn design_rst(model: &ArxModel, p: &Poly, integrator: bool) -> Result<RstDesign, DesignError> {
    if !model.is_finite() {
        return Err(DesignError::NonFinite);
    }
    let hs = if integrator {
        Poly::delta()
    } else {
        Poly::one()
    };
    let a = model.a().mul(&hs)?;
    let (s1, r) = solve_diophantine(&a, model.b(), p)?;
    let s = s1.mul(&hs)?;
    let b1 = model.b().eval(1.0);
    let scale = model
        .b()
        .coefficients()
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()));
    if b1.is_nan() || b1.abs() <= 1e-9 * scale || s.coefficient(0) == 0.0 {
        return Err(DesignError::ZeroStaticGain { b1 });
    }
    Ok(RstDesign {
        s,
        r,
        t: p.scale(1.0 / b1),
    })
}

/// What one [`RstController::step`] produced.
#[derive(Debug, Clone, Copy, PartialEq)]
#[must_use]
pub struct RstOutput {
    /// The control `u(t)`.
    pub u: f64,
    /// The reference-model output `y*(t) = (B_m/A_m) r(t)`.
    pub y_star: f64,
    /// `r` or `y` was non-finite: nothing was updated and `u` is the previous control.
    pub rejected: bool,
}

/// R-S-T pole-placement controller redesignable from an identified model.
///
/// Call contract: [`RstController::new`] validates the config, builds `P` and `A_m` at the
/// sample period and designs from the initial model (refusing one that gives no design). Each
/// [`RstController::step`]`(r(t), y(t))` returns `u(t)` from
/// `u(t) = [T y*(t) − R y(t) − (S − s0) u(t)] / s0` (study 004 eq. 24) with
/// `y*(t) = B_m r(t) − (A_m − 1) y*(t)`; the caller applies `u(t)` and calls again at `t + 1`.
/// A non-finite sample is refused (the previous `u` is returned, nothing changes).
/// [`Redesign::redesign`] swaps the polynomials and keeps the signal histories; it fails without
/// any change. [`RstController::reset`] zeroes the histories. Nothing allocates after `new`.
#[derive(Debug, Clone, PartialEq)]
pub struct RstController {
    design: RstDesign,
    p: Poly,
    am: Poly,
    bm: f64,
    integrator: bool,
    na: usize,
    nb: usize,
    /// `u(t−1), u(t−2), …`.
    u: [f64; POLY_CAPACITY],
    /// `y(t), y(t−1), …`.
    y: [f64; POLY_CAPACITY],
    /// `y*(t), y*(t−1), …`.
    y_star: [f64; POLY_CAPACITY],
}

impl RstController {
    /// A controller designed from `model`, or why not.
    pub fn new(config: &RstConfig, model: &ArxModel) -> Result<Self, BuildError> {
        into_result(config.validate())?;
        let ts = config.sample_period_s;
        let p = poles_polynomial(&config.closed_loop_poles, ts).map_err(DesignError::from)?;
        let am = poles_polynomial(&config.tracking_poles, ts).map_err(DesignError::from)?;
        let design = design_rst(model, &p, config.integrator)?;
        Ok(RstController {
            design,
            p,
            bm: am.eval(1.0),
            am,
            integrator: config.integrator,
            na: model.a().degree(),
            nb: model.b().degree(),
            u: [0.0; POLY_CAPACITY],
            y: [0.0; POLY_CAPACITY],
            y_star: [0.0; POLY_CAPACITY],
        })
    }

    /// One sample: `u(t)` from `r(t)` and `y(t)`.
    pub fn step(&mut self, r: f64, y: f64) -> RstOutput {
        if !(r.is_finite() && y.is_finite()) {
            return RstOutput {
                u: self.u[0],
                y_star: self.y_star[0],
                rejected: true,
            };
        }
        let am = self.am.coefficients();
        let y_star = self.bm * r
            - am[1..]
                .iter()
                .zip(&self.y_star)
                .map(|(a, v)| a * v)
                .sum::<f64>();
        shift_in(&mut self.y_star, y_star);
        shift_in(&mut self.y, y);
        let d = &self.design;
        let dot = |p: &[f64], v: &[f64]| p.iter().zip(v).map(|(a, b)| a * b).sum::<f64>();
        let s = d.s.coefficients();
        let u = (dot(d.t.coefficients(), &self.y_star)
            - dot(d.r.coefficients(), &self.y)
            - dot(&s[1..], &self.u))
            / s[0];
        shift_in(&mut self.u, u);
        RstOutput {
            u,
            y_star,
            rejected: false,
        }
    }

    /// Zero signal histories (the design stays).
    pub fn reset(&mut self) {
        self.u = [0.0; POLY_CAPACITY];
        self.y = [0.0; POLY_CAPACITY];
        self.y_star = [0.0; POLY_CAPACITY];
    }

    /// The current design.
    #[must_use]
    pub fn design(&self) -> &RstDesign {
        &self.design
    }

    /// The requested closed-loop polynomial `P`.
    #[must_use]
    pub fn closed_loop_polynomial(&self) -> &Poly {
        &self.p
    }

    /// The reference model `(A_m, B_m)` (`B_m` a constant, `= A_m(1)`).
    #[must_use]
    pub fn reference_model(&self) -> (&Poly, f64) {
        (&self.am, self.bm)
    }
}

impl Redesign for RstController {
    fn redesign(&mut self, model: &ArxModel) -> Result<(), DesignError> {
        let (na, nb) = (model.a().degree(), model.b().degree());
        if (na, nb) != (self.na, self.nb) {
            return Err(DesignError::StructureChanged { na, nb });
        }
        self.design = design_rst(model, &self.p, self.integrator)?;
        Ok(())
    }
}
