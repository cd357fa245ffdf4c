//! The basis vector `Φ` of `u_ad = Θᵀ Φ`, configured by name.
//!
//! Terms (each appends a fixed number of entries, in the order listed in the config):
//!
//! | name | entries | source |
//! |---|---|---|
//! | `state` | `x` (`n`) | study 000 Eq. (19) |
//! | `rate_products` | `x_i x` for each rate `x_i` (`n²`: `p x, q x, r x`) | Eq. (19) |
//! | `other_states` | `z` (`n_z`) | Eq. (19) |
//! | `commands` | the surface commands `u` of the previous step (`m`) | Eq. (19) |
//! | `references` | the reference inputs `r` (pilot `δ`) | issue 3 |
//! | `bias` | `1` | Eq. (19) |
//! | `sigma_pi_state` | `q̄ [x, α x, β x]` (`3n`) | study 001 Eq. (86) |
//! | `sigma_pi_aero` | `q̄ [1, α, β, α², β², αβ]` (6) | Eq. (87) |
//! | `sigma_pi_commands` | `q̄ [u, α u, β u]` (`3m`) | Eq. (88) |
//!
//! `q̄` is the dynamic pressure divided by `dynamic_pressure_ref` (default 1), so the sigma-pi
//! entries keep a size comparable to the others (a raw `q̄` in Pa is ~10⁴). Eq. (87) is partly
//! unreadable in the OCR copy (it also lists what may be `θ` and `φ`); the six products of `α`
//! and `β` are the part that reads unambiguously. `commands` uses the previous step's `u`
//! because this step's depends on `u_ad`, i.e. on `Φ` itself.
//!
//! Why a fixed capacity: the length follows from the term list and the plant's dimensions, so
//! [`Basis::new`] computes it once, refuses a term the plant cannot feed (e.g. `other_states`
//! without `z`, key `terms[i]`) and a total above [`MAX_BASIS_LEN`], and
//! [`Basis::evaluate`] writes into the caller's preallocated slice.
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, LengthMismatch};
use serde::{Deserialize, Serialize};

/// The longest basis accepted (the weight matrix is `len × inputs`; `Γ` may be `len × len`).
pub const MAX_BASIS_LEN: usize = 512;

/// One group of basis entries (see the module docs for what each appends).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BasisTerm {
    /// The state `x` (the rates).
    State,
    /// The products of each rate with the state, `x_i x`.
    RateProducts,
    /// The other states `z`.
    OtherStates,
    /// The previous step's surface commands `u`.
    Commands,
    /// The reference inputs `r`.
    References,
    /// A constant 1.
    Bias,
    /// `q̄ [x, α x, β x]` (study 001 Eq. (86)).
    SigmaPiState,
    /// `q̄ [1, α, β, α², β², αβ]` (study 001 Eq. (87)).
    SigmaPiAero,
    /// `q̄ [u, α u, β u]` (study 001 Eq. (88)).
    SigmaPiCommands,
}

/// The sizes of the signals a basis can use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlantDimensions {
    /// Length of the state (rates) `x`.
    pub states: usize,
    /// Length of the other states `z`.
    pub other_states: usize,
    /// Length of the surface commands `u`.
    pub commands: usize,
    /// Length of the reference inputs `r`.
    pub references: usize,
}

impl BasisTerm {
    /// The number of entries this term appends, and the signal it needs (its name) when that
    /// signal is empty for `dims`.
    fn len(self, dims: PlantDimensions) -> (usize, Option<&'static str>) {
        let need = |len: usize, what| (len, (len == 0).then_some(what));
        match self {
            BasisTerm::State => need(dims.states, "the state x"),
            BasisTerm::RateProducts => need(dims.states * dims.states, "the state x"),
            BasisTerm::OtherStates => need(dims.other_states, "other states z"),
            BasisTerm::Commands => need(dims.commands, "surface commands u"),
            BasisTerm::References => need(dims.references, "reference inputs r"),
            BasisTerm::Bias => (1, None),
            BasisTerm::SigmaPiState => need(3 * dims.states, "the state x"),
            BasisTerm::SigmaPiAero => (6, None),
            BasisTerm::SigmaPiCommands => need(3 * dims.commands, "surface commands u"),
        }
    }
}

/// The basis by name (a `[...basis]` table: `terms = ["state", "rate_products", "bias"]`).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BasisConfig {
    /// The terms, in order; each at most once.
    pub terms: Vec<BasisTerm>,
    /// The dynamic pressure the sigma-pi terms divide by (> 0; default 1).
    #[serde(default)]
    pub dynamic_pressure_ref: Option<f64>,
}

impl BasisConfig {
    /// Every problem of this config for a plant of dimensions `dims` (empty when valid): an
    /// empty list, a term listed twice, a term the plant has no signal for (key `terms[i]`), a
    /// total above [`MAX_BASIS_LEN`], a bad `dynamic_pressure_ref`.
    #[must_use]
    pub fn validate_for(&self, dims: PlantDimensions) -> Vec<ConfigError> {
        let mut c = Checks::default();
        if self.terms.is_empty() {
            c.fail("terms", "must list at least one term");
        }
        let mut total = 0usize;
        for (i, term) in self.terms.iter().enumerate() {
            let key = format!("terms[{i}]");
            if self.terms[..i].contains(term) {
                c.fail(&key, "is listed twice");
            }
            let (len, missing) = term.len(dims);
            if let Some(what) = missing {
                c.fail(
                    &key,
                    &format!("{term:?} needs {what}, but the plant has none (dimension 0)"),
                );
            }
            total += len;
        }
        if total > MAX_BASIS_LEN {
            c.fail(
                "terms",
                &format!("give {total} basis functions for this plant; at most {MAX_BASIS_LEN}"),
            );
        }
        if let Some(q) = self.dynamic_pressure_ref {
            c.positive("dynamic_pressure_ref", q);
        }
        c.finish()
    }

    /// The number of basis functions for `dims`.
    #[must_use]
    pub fn len_for(&self, dims: PlantDimensions) -> usize {
        self.terms.iter().map(|t| t.len(dims).0).sum()
    }
}

/// The signals a basis is evaluated on, at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BasisInputs<'a> {
    /// The state (rates) `x`.
    pub x: &'a [f64],
    /// The other states `z`.
    pub z: &'a [f64],
    /// The surface commands `u` (of the previous step).
    pub u: &'a [f64],
    /// The reference inputs `r`.
    pub r: &'a [f64],
    /// The dynamic pressure `q̄` (same unit as `dynamic_pressure_ref`).
    pub dynamic_pressure: f64,
    /// Angle of attack `α`, rad.
    pub alpha: f64,
    /// Sideslip `β`, rad.
    pub beta: f64,
}

/// An evaluator of the configured basis.
///
/// Call contract: [`Basis::new`] validates the config against the plant's dimensions and fixes
/// the length; [`Basis::evaluate`] writes `Φ` (that length) into the caller's slice, in the order
/// of the terms. No allocation, no state.
#[derive(Debug, Clone, PartialEq)]
pub struct Basis {
    terms: Vec<BasisTerm>,
    dims: PlantDimensions,
    len: usize,
    q_ref: f64,
}

impl Basis {
    /// The evaluator, or every problem of `config` for `dims`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key.
    pub fn new(config: &BasisConfig, dims: PlantDimensions) -> Result<Self, InvalidConfig> {
        into_result(config.validate_for(dims))?;
        Ok(Basis {
            terms: config.terms.clone(),
            dims,
            len: config.len_for(dims),
            q_ref: config.dynamic_pressure_ref.unwrap_or(1.0),
        })
    }

    /// The number of basis functions.
    #[must_use]
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false (a valid basis has at least one entry).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The dimensions it was built for.
    #[must_use]
    pub fn dimensions(&self) -> PlantDimensions {
        self.dims
    }

    /// Writes `Φ(inputs)` into `phi`. No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] when a signal or `phi` has the wrong length (`phi` may be partly
    /// written only if lengths agree; they are checked first).
    pub fn evaluate(
        &self,
        inputs: &BasisInputs<'_>,
        phi: &mut [f64],
    ) -> Result<(), LengthMismatch> {
        check_len("x", self.dims.states, inputs.x.len())?;
        check_len("z", self.dims.other_states, inputs.z.len())?;
        check_len("u", self.dims.commands, inputs.u.len())?;
        check_len("r", self.dims.references, inputs.r.len())?;
        check_len("phi", self.len, phi.len())?;
        let q = inputs.dynamic_pressure / self.q_ref;
        let (a, b) = (inputs.alpha, inputs.beta);
        let mut w = Writer { out: phi, at: 0 };
        for term in &self.terms {
            match term {
                BasisTerm::State => w.scaled(inputs.x, 1.0),
                BasisTerm::RateProducts => {
                    for &xi in inputs.x {
                        w.scaled(inputs.x, xi);
                    }
                }
                BasisTerm::OtherStates => w.scaled(inputs.z, 1.0),
                BasisTerm::Commands => w.scaled(inputs.u, 1.0),
                BasisTerm::References => w.scaled(inputs.r, 1.0),
                BasisTerm::Bias => w.one(1.0),
                BasisTerm::SigmaPiState => {
                    w.scaled(inputs.x, q);
                    w.scaled(inputs.x, q * a);
                    w.scaled(inputs.x, q * b);
                }
                BasisTerm::SigmaPiAero => {
                    for v in [1.0, a, b, a * a, b * b, a * b] {
                        w.one(q * v);
                    }
                }
                BasisTerm::SigmaPiCommands => {
                    w.scaled(inputs.u, q);
                    w.scaled(inputs.u, q * a);
                    w.scaled(inputs.u, q * b);
                }
            }
        }
        Ok(())
    }
}

/// Appends into a slice whose length was checked against the basis length.
struct Writer<'a> {
    out: &'a mut [f64],
    at: usize,
}

impl Writer<'_> {
    fn scaled(&mut self, v: &[f64], s: f64) {
        let end = self.at + v.len();
        for (o, x) in self.out[self.at..end].iter_mut().zip(v) {
            *o = s * x;
        }
        self.at = end;
    }

    fn one(&mut self, v: f64) {
        self.out[self.at] = v;
        self.at += 1;
    }
}
