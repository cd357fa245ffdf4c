//! The projection operator of the L1 / robust adaptive control literature.
//!
//! Pomet & Praly, "Adaptive nonlinear regulation: estimation from the Lyapunov equation", IEEE
//! TAC 37(6), 1992; in the form of Lavretsky & Wise, *Robust and Adaptive Control* (Springer
//! 2013, §11.4) and Hovakimyan & Cao, *L1 Adaptive Control Theory* (SIAM 2010, App. B), used by
//! study 002's laws `θ̂̇ = Γ Proj(θ̂, y)`. With the convex function
//!
//! ```text
//! f(θ) = ((ε + 1) ‖θ‖² − θ_max²) / (ε θ_max²),      ∇f(θ) = 2 (ε + 1) θ / (ε θ_max²)
//! Proj(θ, y) = y − (∇f ∇fᵀ / ‖∇f‖²) y f(θ)   if f(θ) > 0 and yᵀ∇f > 0,
//!            = y                               otherwise,
//! ```
//!
//! `f ≤ 0` on the ball `‖θ‖ ≤ θ_max / √(1+ε)` (where `y` passes untouched) and `f = 1` on the
//! sphere `‖θ‖ = θ_max`. In the band between, the outward component of `y` is scaled by `1 − f`,
//! so along `θ̇ = Γ Proj(θ, y)` (scalar `Γ > 0`) `ḟ = ∇fᵀ Γ Proj ≤ 0` wherever `f ≥ 1`: θ never
//! leaves `‖θ‖ ≤ θ_max` (in continuous time; an explicit discretisation can overshoot by
//! `O(Γ dt)` per step, which the `1 − f` factor then pulls back). The operator is locally
//! Lipschitz, unlike a hard clip, which keeps the adaptive ODE well-posed. Since `∇f ∥ θ`, the
//! correction simplifies to `θ (θᵀy) f / ‖θ‖²`, computed without the gradient's scale.
//!
//! [`IntervalProjection`] is the scalar version on `[lower, upper]` (e.g. `ω̂ ∈ [ω_l, ω_u]` of
//! study 002): the same `f` about the centre `c = (lower + upper)/2` with half-width
//! `h = (upper − lower)/2`, so `f = 1` at the ends and `f = 0` at `c ± h/√(1+ε)`.
use super::{check_len, LengthMismatch, ProjectionError};
use nalgebra::SVector;

fn check_epsilon(value: f64) -> Result<(), ProjectionError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ProjectionError::InvalidEpsilon { value })
    }
}

/// The vector projection operator for the ball `‖θ‖ ≤ θ_max`, with boundary-layer tolerance `ε`.
///
/// Call contract: [`Projection::new`] validates `θ_max > 0`, `ε > 0`; the `project*` methods are
/// pure, do not allocate, and return `Proj(θ, y)` of the module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    theta_max: f64,
    epsilon: f64,
}

impl Projection {
    /// The operator for `‖θ‖ ≤ theta_max`; `epsilon` sets the band
    /// `θ_max/√(1+ε) < ‖θ‖ ≤ θ_max` where `y` is bent (e.g. 0.1).
    ///
    /// # Errors
    /// [`ProjectionError::InvalidBound`], [`ProjectionError::InvalidEpsilon`].
    pub fn new(theta_max: f64, epsilon: f64) -> Result<Self, ProjectionError> {
        if !(theta_max.is_finite() && theta_max > 0.0) {
            return Err(ProjectionError::InvalidBound { value: theta_max });
        }
        check_epsilon(epsilon)?;
        Ok(Projection { theta_max, epsilon })
    }

    /// The bound `θ_max`.
    #[must_use]
    pub fn theta_max(&self) -> f64 {
        self.theta_max
    }

    /// The tolerance `ε`.
    #[must_use]
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// `f(θ) = ((ε+1)‖θ‖² − θ_max²)/(ε θ_max²)`: ≤ 0 inside the inner ball, 1 on `‖θ‖ = θ_max`.
    #[must_use]
    pub fn convex_function(&self, theta: &[f64]) -> f64 {
        let norm2: f64 = theta.iter().map(|t| t * t).sum();
        self.f_of_norm2(norm2)
    }

    fn f_of_norm2(&self, norm2: f64) -> f64 {
        let m2 = self.theta_max * self.theta_max;
        ((self.epsilon + 1.0) * norm2 - m2) / (self.epsilon * m2)
    }

    /// Replaces `y` by `Proj(θ, y)`. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when `y` is not as long as `theta` (`y` is left untouched).
    pub fn project_in_place(&self, theta: &[f64], y: &mut [f64]) -> Result<(), LengthMismatch> {
        check_len("y", theta.len(), y.len())?;
        let norm2: f64 = theta.iter().map(|t| t * t).sum();
        let f = self.f_of_norm2(norm2);
        // yᵀ∇f > 0 ⇔ θᵀy > 0 (∇f is a positive multiple of θ).
        let theta_y: f64 = theta.iter().zip(y.iter()).map(|(t, v)| t * v).sum();
        if f > 0.0 && theta_y > 0.0 {
            // f > 0 implies ‖θ‖ > θ_max/√(1+ε) > 0: the division is safe.
            let scale = theta_y * f / norm2;
            for (v, t) in y.iter_mut().zip(theta) {
                *v -= scale * t;
            }
        }
        Ok(())
    }

    /// `Proj(θ, y)` for fixed-size vectors. No allocation.
    #[must_use]
    pub fn project<const N: usize>(
        &self,
        theta: &SVector<f64, N>,
        y: &SVector<f64, N>,
    ) -> SVector<f64, N> {
        let mut out = *y;
        // Same length by construction: the error cannot occur.
        if self
            .project_in_place(theta.as_slice(), out.as_mut_slice())
            .is_err()
        {
            return *y;
        }
        out
    }
}

/// The scalar projection operator for the interval `lower ≤ θ ≤ upper`.
///
/// Call contract: [`IntervalProjection::new`] validates the interval and `ε`;
/// [`IntervalProjection::project`] is pure and returns the scalar `Proj(θ, y)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntervalProjection {
    lower: f64,
    upper: f64,
    centre: f64,
    half_width: f64,
    epsilon: f64,
}

impl IntervalProjection {
    /// The operator for `[lower, upper]` (finite, `lower < upper`) with tolerance `ε > 0`:
    /// `y` passes untouched within `centre ± half_width/√(1+ε)`.
    ///
    /// # Errors
    /// [`ProjectionError::InvalidInterval`], [`ProjectionError::InvalidEpsilon`].
    pub fn new(lower: f64, upper: f64, epsilon: f64) -> Result<Self, ProjectionError> {
        if !(lower.is_finite() && upper.is_finite() && lower < upper) {
            return Err(ProjectionError::InvalidInterval { lower, upper });
        }
        check_epsilon(epsilon)?;
        Ok(IntervalProjection {
            lower,
            upper,
            centre: 0.5 * (lower + upper),
            half_width: 0.5 * (upper - lower),
            epsilon,
        })
    }

    /// The interval `(lower, upper)`.
    #[must_use]
    pub fn bounds(&self) -> (f64, f64) {
        (self.lower, self.upper)
    }

    /// `f(θ) = ((ε+1)(θ−c)² − h²)/(ε h²)`: 1 at the ends of the interval.
    #[must_use]
    pub fn convex_function(&self, theta: f64) -> f64 {
        let d = theta - self.centre;
        let h2 = self.half_width * self.half_width;
        ((self.epsilon + 1.0) * d * d - h2) / (self.epsilon * h2)
    }

    /// `Proj(θ, y) = y (1 − f(θ))` when `f(θ) > 0` and `y` points outward, else `y`.
    #[must_use]
    pub fn project(&self, theta: f64, y: f64) -> f64 {
        let f = self.convex_function(theta);
        if f > 0.0 && y * (theta - self.centre) > 0.0 {
            y * (1.0 - f)
        } else {
            y
        }
    }
}
