//! Controllers redesigned from an identified model (issue 4, part 3; study 004 §IV): R-S-T pole
//! placement and generalised predictive control, and the supervisor that decides when to
//! redesign.
//!
//! Why: in model identification adaptive control the identifier ([`crate::ident`]) delivers
//! `θ̂ = [a…, b…]` of `A(q⁻¹) y = q⁻ᵈ B(q⁻¹) u` (Landau's convention, `A = 1 + a1 q⁻¹ + …`,
//! `B = b1 q⁻¹ + …`) and the controller must be recomputed from it online, without a designer.
//! What it holds:
//! - [`poly`]: fixed-degree polynomials in `q⁻¹` ([`Poly`]) and the Diophantine equation
//!   `A S + B R = P` through the Sylvester matrix ([`solve_diophantine`]);
//! - [`RstController`]: study 004 eq. 24, `S u(t) + R y(t) = T y*(t)`, `y* = (B_m/A_m) r`, with
//!   `A S + q⁻ᵈ B R = P` (regulation: the closed-loop poles) and `T = P / B(1)` (tracking: the
//!   reference model), so that `y = q⁻ᵈ B/B(1) · B_m/A_m · r` — the reference model times the
//!   plant's own zeros and delay, which cannot be cancelled in general, at unit static gain;
//! - [`GpcController`]: study 004 eqs. 25–27, the CARIMA predictor `A y = q⁻ᵈ B u + e/Δ` and the
//!   receding-horizon move `Δu = first row of (HᵀH + λI)⁻¹ Hᵀ (r − f)`, `f` the free response;
//!   input and rate limits by clipping the applied move;
//! - [`RedesignSupervisor`]: redesign every `k` frames or when `θ̂` has moved by more than a
//!   relative threshold; keep the last good design when the estimate is non-finite, flagged
//!   ill-conditioned by the identifier, unstable (when required) or the design fails, and say
//!   why ([`RedesignStatus`]).
//!
//! Allocation: construction sizes every buffer; a redesign ([`Redesign::redesign`]) and the
//! per-sample `step` allocate nothing (polynomials are `Copy` arrays, the Sylvester system is a
//! stack matrix, GPC's normal equations live in buffers sized by the horizons).
//!
//! Design decision: the controllers own their design and their signal histories, and a redesign
//! swaps only the design (so the histories stay continuous across redesigns), committing it only
//! when every check passed — a failed redesign leaves the controller exactly as it was. The
//! alternative, a design value returned to the caller and installed by it, was rejected: the
//! "last good design" rule would then be every caller's to get right.
//!
//! ```
//! use aeroloop_components::redesign::{ArxModel, PoleSpec, RstConfig, RstController};
//! // y(t+1) = 0.9 y(t) + 0.1 u(t): θ = [a1, b1] = [−0.9, 0.1].
//! let model = ArxModel::from_coefficients(&[-0.9], &[0.1], 0)?;
//! let config = RstConfig {
//!     sample_period_s: 0.02,
//!     closed_loop_poles: vec![PoleSpec::Continuous { omega_rad_s: 5.0, zeta: 0.8 }],
//!     tracking_poles: vec![],
//!     integrator: true,
//! };
//! let mut rst = RstController::new(&config, &model)?;
//! let mut y = 0.0;
//! for _ in 0..500 {
//!     let u = rst.step(1.0, y).u;
//!     y = 0.9 * y + 0.1 * u;
//! }
//! assert!((y - 1.0).abs() < 1e-9);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod poly;

mod gpc;
mod rst;
mod supervisor;

pub use gpc::{GpcConfig, GpcController, GpcOutput, GPC_MAX_NY};
pub use poly::{
    solve_diophantine, DiophantineError, Poly, PolyError, POLY_CAPACITY, POLY_MAX_DEGREE,
    SYLVESTER_MAX_CONDITION,
};
pub use rst::{design_rst, RstConfig, RstController, RstDesign, RstOutput};
pub use supervisor::{
    RedesignStatus, RedesignSupervisor, Refusal, SupervisorConfig, SupervisorStep, Trigger,
};

use crate::config::{ConfigError, InvalidConfig};
use nalgebra::Complex;
use serde::{Deserialize, Serialize};

/// An identified SISO model `A(q⁻¹) y(t) = q⁻ᵈ B(q⁻¹) u(t)` (`Copy`, no heap).
///
/// `A = 1 + a1 q⁻¹ + … + a_na q⁻ⁿᵃ`; the stored input polynomial is `q⁻ᵈ B =
/// b1 q^{−(d+1)} + … + b_nb q^{−(d+nb)}` (the delay folded in, leading zeros kept).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArxModel {
    a: Poly,
    b: Poly,
    delay: usize,
}

impl ArxModel {
    /// The model of `θ = [a1 … a_na, b1 … b_nb]` with delay `d`, as
    /// [`ArxRegressor::split`](crate::ident::ArxRegressor::split) returns it.
    pub fn from_coefficients(a: &[f64], b: &[f64], delay: usize) -> Result<Self, PolyError> {
        let mut ac = [0.0; POLY_CAPACITY];
        let mut bc = [0.0; POLY_CAPACITY];
        if a.len() > POLY_MAX_DEGREE {
            return Err(PolyError::DegreeOverflow { degree: a.len() });
        }
        if b.len() + delay > POLY_MAX_DEGREE {
            return Err(PolyError::DegreeOverflow {
                degree: b.len() + delay,
            });
        }
        ac[0] = 1.0;
        ac[1..=a.len()].copy_from_slice(a);
        bc[1 + delay..1 + delay + b.len()].copy_from_slice(b);
        Ok(ArxModel {
            a: Poly::new(&ac[..=a.len()])?,
            b: Poly::new(&bc[..1 + delay + b.len()])?,
            delay,
        })
    }

    /// `A(q⁻¹)` (monic).
    #[must_use]
    pub fn a(&self) -> &Poly {
        &self.a
    }

    /// `q⁻ᵈ B(q⁻¹)` (the delay folded in).
    #[must_use]
    pub fn b(&self) -> &Poly {
        &self.b
    }

    /// The delay `d`.
    #[must_use]
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// Every coefficient is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        self.a.is_finite() && self.b.is_finite()
    }

    /// The parameters `[a1 …, b1 …]` as one iterator (what the supervisor's relative change
    /// measures).
    pub fn parameters(&self) -> impl Iterator<Item = f64> + '_ {
        self.a.coefficients()[1..]
            .iter()
            .chain(&self.b.coefficients()[1 + self.delay..])
            .copied()
    }
}

/// One closed-loop or reference-model pole specification.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PoleSpec {
    /// A continuous second-order pair `s² + 2ζω s + ω²` mapped to `z = e^{s T_s}`: for `ζ < 1`,
    /// `1 − 2 e^{−ζωT} cos(ωT√(1−ζ²)) q⁻¹ + e^{−2ζωT} q⁻²`; for `ζ ≥ 1`, two real poles
    /// `e^{−ω(ζ ∓ √(ζ²−1)) T}`.
    Continuous {
        /// Natural frequency ω, rad/s (> 0).
        omega_rad_s: f64,
        /// Damping ratio ζ (> 0).
        zeta: f64,
    },
    /// A discrete real pole `z` (`|z| < 1`), e.g. an auxiliary pole for robustness.
    DiscreteReal {
        /// The pole.
        z: f64,
    },
    /// A discrete conjugate pair `re ± j im` (modulus < 1).
    DiscretePair {
        /// Real part.
        re: f64,
        /// Imaginary part (the sign does not matter).
        im: f64,
    },
}

impl PoleSpec {
    /// Number of poles (1 or 2).
    #[must_use]
    pub fn count(&self) -> usize {
        match self {
            PoleSpec::DiscreteReal { .. } => 1,
            _ => 2,
        }
    }

    /// The discrete poles at sample period `ts` (the second is unused when [`Self::count`] is 1).
    #[must_use]
    pub fn discrete_poles(&self, ts: f64) -> [Complex<f64>; 2] {
        match *self {
            PoleSpec::Continuous { omega_rad_s, zeta } => {
                let w = omega_rad_s;
                if zeta < 1.0 {
                    let s = Complex::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt());
                    let z = (s * ts).exp();
                    [z, z.conj()]
                } else {
                    let root = (zeta * zeta - 1.0).sqrt();
                    [
                        Complex::new((-w * (zeta - root) * ts).exp(), 0.0),
                        Complex::new((-w * (zeta + root) * ts).exp(), 0.0),
                    ]
                }
            }
            PoleSpec::DiscreteReal { z } => [Complex::new(z, 0.0), Complex::new(0.0, 0.0)],
            PoleSpec::DiscretePair { re, im } => [Complex::new(re, im), Complex::new(re, -im)],
        }
    }

    /// Problems of this spec, keys relative to it.
    fn validate(&self) -> Vec<ConfigError> {
        let mut c = crate::config::Checks::default();
        match *self {
            PoleSpec::Continuous { omega_rad_s, zeta } => {
                c.positive("omega_rad_s", omega_rad_s);
                c.positive("zeta", zeta);
            }
            PoleSpec::DiscreteReal { z } => {
                c.finite_and("z", z, z.abs() < 1.0, "must be inside the unit circle");
            }
            PoleSpec::DiscretePair { re, im } => {
                c.finite("re", re);
                c.finite_and(
                    "im",
                    im,
                    re.hypot(im) < 1.0,
                    "re ± j im must be inside the unit circle",
                );
            }
        }
        c.finish()
    }
}

/// The monic polynomial `∏ (1 − zᵢ q⁻¹)` of these specs at sample period `ts` (`1` when empty).
pub fn poles_polynomial(specs: &[PoleSpec], ts: f64) -> Result<Poly, PolyError> {
    let mut p = Poly::one();
    for spec in specs {
        let z = spec.discrete_poles(ts);
        p = p.mul(&Poly::from_roots(&z[..spec.count()])?)?;
    }
    Ok(p)
}

/// Validation of a list of pole specs under `key` (`key[i].field`), and of their total count.
fn validate_poles(key: &str, specs: &[PoleSpec], errors: &mut Vec<ConfigError>) {
    for (i, s) in specs.iter().enumerate() {
        errors.extend(
            s.validate()
                .into_iter()
                .map(|e| e.within(&format!("{key}[{i}]"))),
        );
    }
    let n: usize = specs.iter().map(PoleSpec::count).sum();
    if n > POLY_MAX_DEGREE {
        errors.push(ConfigError::new(
            key,
            format!("{n} poles exceed the maximum degree {POLY_MAX_DEGREE}"),
        ));
    }
}

/// Why a design could not be computed from a model (the previous design, if any, stays).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A model coefficient is non-finite.
    #[error("the model has a non-finite coefficient")]
    NonFinite,
    /// The Diophantine equation has no (well-conditioned) solution.
    #[error(transparent)]
    Diophantine(#[from] DiophantineError),
    /// A polynomial exceeded the maximum degree.
    #[error(transparent)]
    Poly(#[from] PolyError),
    /// `B(1) ≈ 0`: the model has no static gain, so `T = P / B(1)` (or any steady-state
    /// tracking) is impossible.
    #[error("the model's static gain B(1) = {b1:e} is zero")]
    ZeroStaticGain {
        /// `B(1)`.
        b1: f64,
    },
    /// GPC: `HᵀH + λI` is not numerically positive definite (λ = 0 and the horizons see no
    /// input effect, e.g. `n_y ≤ d`).
    #[error("GPC: HᵀH + λI is singular")]
    GpcSingular,
    /// The model's orders differ from the ones the controller was built for (its buffers are
    /// sized for those).
    #[error("the model's structure (deg A = {na}, deg q⁻ᵈB = {nb}) differs from the controller's")]
    StructureChanged {
        /// `deg A` of the offered model.
        na: usize,
        /// `deg q⁻ᵈ B` of the offered model.
        nb: usize,
    },
}

/// Why a redesigning controller could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum BuildError {
    /// The config failed validation (every problem listed).
    #[error(transparent)]
    InvalidConfig(#[from] InvalidConfig),
    /// The initial model gives no design.
    #[error("initial design: {0}")]
    Design(#[from] DesignError),
}

/// A controller that can be redesigned from a model; what [`RedesignSupervisor`] drives.
pub trait Redesign {
    /// Recomputes the design from `model`. On error the controller is left exactly as it was
    /// (the last good design stays). Must not allocate.
    fn redesign(&mut self, model: &ArxModel) -> Result<(), DesignError>;
}

/// Shifts `v` one place towards the end and puts `x` first (no allocation).
fn shift_in(v: &mut [f64], x: f64) {
    if let Some(last) = v.len().checked_sub(1) {
        v.copy_within(0..last, 1);
        v[0] = x;
    }
}
