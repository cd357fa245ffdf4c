//! Linear state-space plants with uncertainty and scheduled changes (issue 5, part 1), and study
//! 001's scalar plant ([`ScalarPlant`], the first-order case with a sine disturbance).
//!
//! Why: the adaptive laws of studies 000–002 are designed and first judged on linear models —
//! `ẋ = A x + B (u + Θ*ᵀ Φ(x))` is the plant their proofs assume — and study 000's two failure
//! classes are changes of exactly those matrices: an "[A] matrix" failure (an aft CG shift, a
//! `C_mα` change) and a "[B] matrix" failure (a jammed or weakened surface). [`LinearPlant`]
//! flies any such model from a scenario:
//!
//! `ẋ = A(t) x + B(t) (u + Θ*ᵀ Φ(x)) + B_u Θ_uᵀ Φ(x)`, `y = C x + D u`,
//!
//! - sizes up to the wire capacity: `n ≤ MAX_STATES` states, `m ≤ MAX_SURFACES` inputs,
//!   `p ≤ MAX_STATES` outputs, each named (`states`, `inputs`, `outputs`; defaults
//!   `state0…`, `input0…`, `output0…`); sensors refer to outputs by these names;
//! - `Φ(x)` chosen by name: a list of state names and `"bias"` (the constant 1), by default
//!   every state then the bias, `Φ = [x; 1]`;
//! - matched uncertainty `Θ*` (`len(Φ) × m`) and an optional unmatched term `B_u Θ_u` ;
//! - changes at given times: `A ← A + ΔA`, `B ← B · diag(k) + ΔB`, cumulative, in force for all
//!   `t ≥ t_c` (a step straddling `t_c` is split there). `diag(k)` is the natural form of a
//!   loss of effectiveness (`k = 0.5`) or a dead surface (`k = 0`), `ΔB` of anything else; both
//!   are offered because a jammed surface is not a column scaling alone (its held deflection is
//!   an input offset, which belongs to the actuator models of issue 5 part 4).
//!
//! Design decision: the step path works on `nalgebra` fixed-capacity matrices
//! (`SMatrix<f64, MAX_STATES, MAX_STATES>` …), zero-padded beyond the configured size. Padding is
//! exact — the padded rows and columns of `A`, `B`, `C`, `D`, `Θ` are zero, so padded states stay
//! zero and contribute nothing — and it makes every step `Copy` arithmetic with no heap and no
//! in-place-operation discipline. Rejected: `DMatrix`/`DVector` with preallocated buffers and
//! `gemv` (correct, but every intermediate of RK4 needs its own named buffer, and one forgotten
//! `&a * &x` allocates per step); and const-generic plant sizes (the scenario picks the size at
//! run time). The price — a 16 × 16 product even for a 2-state plant, a few thousand flops per
//! step — is negligible at the loop's 1 kHz.
//!
//! ```
//! use aeroloop_components::linear::{LinearPlant, LinearPlantConfig};
//! let config: LinearPlantConfig = toml::from_str(r#"
//!     a = [[-1.0]]
//!     b = [[1.0]]
//!     c = [[1.0]]
//!     states = ["q"]
//!     theta_star = [[0.5], [0.0]] # Φ = [q, 1]: Θ*ᵀΦ = 0.5 q
//!     changes = [{ t = 1.0, b_scale = [0.5] }] # half the effectiveness from t = 1 s
//! "#)?;
//! assert!(config.validate().is_empty());
//! let mut plant = LinearPlant::new(&config)?;
//! let x = plant.step(0.0, 0.01, &[1.0])?[0]; // ẋ = −q + (1 + 0.5 q)
//! assert!((x - 0.01).abs() < 1e-3);
//! assert_eq!(plant.b_at(1.0)[(0, 0)], 0.5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod config;
pub mod plant;
mod scalar;

pub use config::{LinearPlantConfig, PlantChangeConfig, Rows, UnmatchedConfig, BIAS, MAX_BASIS};
pub use plant::LinearPlant;
pub use scalar::{ScalarPlant, ScalarPlantConfig};
