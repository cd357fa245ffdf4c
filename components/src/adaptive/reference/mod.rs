//! Reference models and reference inputs: what a controller should make the plant do.
//!
//! Why one room: every adaptive controller of the crate tracks a reference model, and each model
//! is discretised exactly for its input (held over a frame, or a known sine), so the tracking
//! error measures the loop and never the integrator of the model. The models:
//!
//! - [`SecondOrderReferenceModel`]: study 000's handling-qualities model, Eqs. (20)–(22), one
//!   second-order system per axis, `(s² + 2ζω s + ω²) y_m = g δ` (bank, pitch, sideslip from
//!   lateral stick, longitudinal stick, pedal). The inner loop tracks rates, so the model
//!   delivers the angle `y_m`, the rate `x_m = ẏ_m` (Eq. (23): `p_m = φ̇_m`, `q_m = θ̇_m`) and the
//!   acceleration `ẋ_m = ÿ_m` that the PI/DI baseline feeds forward (Eq. (24)). Study 000's yaw
//!   axis has `r_m = −β̇_m`; put that sign into the axis gain `g`.
//! - [`LinearReferenceModel`]: a general `ẋ_m = A_m x_m + B_m r` (study 000 Eq. (3)); its
//!   validation refuses a non-Hurwitz `A_m`.
//! - [`ReferenceConfig`]: study 001's sine reference `r = A sin(ωt)`, and (inside the crate) the
//!   first-order model `ẋ_m = a_m x_m + b_m r` the scalar controller
//!   ([`crate::adaptive::scalar`]) propagates by its closed form (`sine`).
//!
//! Why exact discretisation: the pilot input is held over a control frame, so the zero-order-hold
//! model ([`crate::math::zoh`], computed once in `new`) *is* the continuous model at the sample
//! instants; the tracking error then measures the loop, not an integrator of the model.
//!
//! Call contract of the second-order and linear models: `new(config, period_s)` validates and discretises for that
//! period and starts at the initial state; `step(input)` returns the sample at the current
//! instant `t_k` (state, and its derivative with `input` applied) and leaves the state at
//! `t_{k+1} = t_k + period_s` (input held); `reset()` returns to the initial state. `step` does
//! not allocate; it fails only on an input of the wrong length (nothing changes then).
mod linear;
mod second_order;
mod sine;

pub use linear::{LinearReferenceConfig, LinearReferenceModel, LinearReferenceSample};
pub use second_order::{
    SecondOrderAxis, SecondOrderAxisConfig, SecondOrderReferenceConfig, SecondOrderReferenceModel,
    SecondOrderSample,
};
pub use sine::ReferenceConfig;
pub(crate) use sine::SineReferenceModel;
