//! Numerical linearisation about a trim (Stevens & Lewis, 2nd ed., §3.7) and the classical modes.
//!
//! Why central differences rather than analytic Jacobians: the model is table-driven and
//! piecewise linear in α, β, δe, Mach and altitude, so an analytic Jacobian would be a second
//! transcription of every table rule to keep in step with the first. Central differences have
//! error O(h²) and, at a trim away from table breakpoints, agree across step sizes to many digits
//! (tested). At a breakpoint they return the mean of the two one-sided slopes.
use super::model::{
    AILERON, ALPHA, BETA, ELEVATOR, F16, N_CONTROLS, N_STATES, P, PHI, Q, R, RUDDER, THETA,
    THROTTLE, VT,
};
use super::LinearisationConfig;
use crate::config::{into_result, InvalidConfig};
use nalgebra::{Complex, DMatrix};

/// States of the longitudinal subset: `[Vt, α, θ, q]`.
pub const LONGITUDINAL_STATES: [usize; 4] = [VT, ALPHA, THETA, Q];
/// Controls of the longitudinal subset: `[throttle, elevator]` (throttle acts through the power
/// state, which the subset leaves out, so its column is zero).
pub const LONGITUDINAL_CONTROLS: [usize; 2] = [THROTTLE, ELEVATOR];
/// States of the lateral-directional subset: `[β, φ, p, r]`.
pub const LATERAL_STATES: [usize; 4] = [BETA, PHI, P, R];
/// Controls of the lateral-directional subset: `[aileron, rudder]`.
pub const LATERAL_CONTROLS: [usize; 2] = [AILERON, RUDDER];

/// `ẋ ≈ f(x₀, u₀) + A (x − x₀) + B (u − u₀)` about `(x₀, u₀)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Linearisation {
    /// The operating state.
    pub x0: [f64; N_STATES],
    /// The operating controls.
    pub u0: [f64; N_CONTROLS],
    /// `∂f/∂x`, 13 × 13.
    pub a: DMatrix<f64>,
    /// `∂f/∂u`, 13 × 4 (per unit throttle, per degree of surface).
    pub b: DMatrix<f64>,
}

/// Linearises `model` about `(x0, u0)` by central differences with step
/// `config.step · max(|v|, 1)` for each variable `v`.
///
/// # Errors
/// [`InvalidConfig`] when the step is not in (0, 0.1].
pub fn linearise(
    model: &F16,
    x0: &[f64; N_STATES],
    u0: &[f64; N_CONTROLS],
    config: &LinearisationConfig,
) -> Result<Linearisation, InvalidConfig> {
    into_result(config.validate())?;
    let mut a = DMatrix::zeros(N_STATES, N_STATES);
    let mut b = DMatrix::zeros(N_STATES, N_CONTROLS);
    for j in 0..N_STATES {
        let h = config.step * x0[j].abs().max(1.0);
        let (mut xp, mut xm) = (*x0, *x0);
        xp[j] += h;
        xm[j] -= h;
        let (fp, fm) = (model.derivatives(&xp, u0), model.derivatives(&xm, u0));
        for i in 0..N_STATES {
            a[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    for j in 0..N_CONTROLS {
        let h = config.step * u0[j].abs().max(1.0);
        let (mut up, mut um) = (*u0, *u0);
        up[j] += h;
        um[j] -= h;
        let (fp, fm) = (model.derivatives(x0, &up), model.derivatives(x0, &um));
        for i in 0..N_STATES {
            b[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    Ok(Linearisation {
        x0: *x0,
        u0: *u0,
        a,
        b,
    })
}

/// A real (first-order) mode: eigenvalue λ, time constant `−1/λ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RealMode {
    /// The eigenvalue, 1/s.
    pub eigenvalue: f64,
}

impl RealMode {
    /// Time constant `−1/λ`, s (negative for an unstable mode).
    #[must_use]
    pub fn time_constant_s(&self) -> f64 {
        -1.0 / self.eigenvalue
    }
}

/// A second-order mode from an eigenvalue pair `s² + 2ζωₙ s + ωₙ² = (s − λ₁)(s − λ₂)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SecondOrderMode {
    /// The two eigenvalues (a complex-conjugate pair, or two real roots if the mode has split).
    pub eigenvalues: [Complex<f64>; 2],
}

impl SecondOrderMode {
    /// Natural frequency `ωₙ = √(λ₁λ₂)`, rad/s (`√|λ₁λ₂|` when the roots are real of opposite signs).
    #[must_use]
    pub fn natural_frequency_rad_s(&self) -> f64 {
        (self.eigenvalues[0] * self.eigenvalues[1]).re.abs().sqrt()
    }

    /// Damping ratio `ζ = −(λ₁ + λ₂)/(2ωₙ)`; `−∞` when the roots are real of opposite signs
    /// (a divergence: no second-order equivalent).
    #[must_use]
    pub fn damping_ratio(&self) -> f64 {
        if (self.eigenvalues[0] * self.eigenvalues[1]).re <= 0.0 {
            return f64::NEG_INFINITY;
        }
        -(self.eigenvalues[0] + self.eigenvalues[1]).re / (2.0 * self.natural_frequency_rad_s())
    }

    /// The largest real part (positive: unstable).
    #[must_use]
    pub fn max_real_part(&self) -> f64 {
        self.eigenvalues[0].re.max(self.eigenvalues[1].re)
    }
}

/// The classical modes of the aircraft about a trim.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightModes {
    /// Short period (see [`Linearisation::modes`] for how the longitudinal roots are named).
    pub short_period: SecondOrderMode,
    /// Phugoid (or, at a statically unstable CG, the coupled "third oscillatory mode").
    pub phugoid: SecondOrderMode,
    /// Roll subsidence: the faster real eigenvalue of the lateral subset.
    pub roll: RealMode,
    /// Spiral: the slower real eigenvalue of the lateral subset.
    pub spiral: RealMode,
    /// Dutch roll: the complex pair of the lateral subset.
    pub dutch_roll: SecondOrderMode,
}

/// The lateral eigenvalues are not one complex pair and two real roots, so the modes cannot be
/// named (e.g. roll and spiral have coupled into a lateral phugoid).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("lateral eigenvalues {eigenvalues:?} are not one complex pair and two real roots")]
pub struct ModesError {
    /// The lateral eigenvalues.
    pub eigenvalues: Vec<Complex<f64>>,
}

impl Linearisation {
    /// `(A, B)` restricted to the given states and controls (rows and columns picked by index).
    #[must_use]
    pub fn subset(&self, states: &[usize], controls: &[usize]) -> (DMatrix<f64>, DMatrix<f64>) {
        let a = DMatrix::from_fn(states.len(), states.len(), |i, j| {
            self.a[(states[i], states[j])]
        });
        let b = DMatrix::from_fn(states.len(), controls.len(), |i, j| {
            self.b[(states[i], controls[j])]
        });
        (a, b)
    }

    /// Longitudinal `(A, B)` over [`LONGITUDINAL_STATES`] and [`LONGITUDINAL_CONTROLS`].
    #[must_use]
    pub fn longitudinal(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        self.subset(&LONGITUDINAL_STATES, &LONGITUDINAL_CONTROLS)
    }

    /// Lateral-directional `(A, B)` over [`LATERAL_STATES`] and [`LATERAL_CONTROLS`].
    #[must_use]
    pub fn lateral(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        self.subset(&LATERAL_STATES, &LATERAL_CONTROLS)
    }

    /// The short-period, phugoid, roll, spiral and Dutch-roll modes from the eigenvalues of the
    /// longitudinal and lateral subsets.
    ///
    /// # Errors
    /// [`ModesError`] when the lateral roots cannot be named.
    pub fn modes(&self) -> Result<FlightModes, ModesError> {
        let (short_period, phugoid) = longitudinal_modes(eigenvalues(&self.longitudinal().0));
        let lat = eigenvalues(&self.lateral().0);
        let scale = lat.iter().map(|l| l.norm()).fold(0.0, f64::max).max(1e-300);
        let (mut pair, mut real): (Vec<Complex<f64>>, Vec<Complex<f64>>) =
            lat.iter().partition(|l| l.im.abs() > 1e-9 * scale);
        if pair.len() != 2 || real.len() != 2 {
            return Err(ModesError { eigenvalues: lat });
        }
        pair.sort_by(|x, y| x.im.total_cmp(&y.im));
        real.sort_by(|x, y| y.re.abs().total_cmp(&x.re.abs()));
        Ok(FlightModes {
            short_period,
            phugoid,
            roll: RealMode {
                eigenvalue: real[0].re,
            },
            spiral: RealMode {
                eigenvalue: real[1].re,
            },
            dutch_roll: SecondOrderMode {
                eigenvalues: [pair[0], pair[1]],
            },
        })
    }
}

fn eigenvalues(a: &DMatrix<f64>) -> Vec<Complex<f64>> {
    a.complex_eigenvalues().iter().copied().collect()
}

/// Names the four longitudinal roots. Two complex pairs: the faster is the short period. One
/// pair and two real roots: the real roots are the short period split by static instability (aft
/// CG: one fast stable root, one unstable) and the pair is the phugoid — at the book's nominal
/// xcg = 0.35 that pair is the "third oscillatory mode" formed by the coupling of phugoid and
/// short period. Four real roots: the two fastest are the short period.
fn longitudinal_modes(mut lon: Vec<Complex<f64>>) -> (SecondOrderMode, SecondOrderMode) {
    let scale = lon.iter().map(|l| l.norm()).fold(0.0, f64::max).max(1e-300);
    let complex = lon.iter().filter(|l| l.im.abs() > 1e-9 * scale).count();
    if complex == 2 {
        lon.sort_by(|x, y| {
            let (cx, cy) = (x.im.abs() > 1e-9 * scale, y.im.abs() > 1e-9 * scale);
            cx.cmp(&cy).then(y.norm().total_cmp(&x.norm()))
        });
    } else {
        lon.sort_by(|x, y| y.norm().total_cmp(&x.norm()));
    }
    (
        SecondOrderMode {
            eigenvalues: [lon[0], lon[1]],
        },
        SecondOrderMode {
            eigenvalues: [lon[2], lon[3]],
        },
    )
}
