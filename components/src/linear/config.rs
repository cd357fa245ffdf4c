//! The linear plant's config and its validation.
//!
//! Why a separate file: validation is most of the code of a matrix plant (every shape against
//! every other), and the scenario author reads its messages; keeping it apart keeps the step core
//! in [`super::plant`] short enough to check by eye.
use crate::config::{Checks, ConfigError};
use aeroloop_schemas::{MAX_STATES, MAX_SURFACES};
use serde::{Deserialize, Serialize};

/// Capacity of the basis `Φ(x)`: every state plus the bias.
pub const MAX_BASIS: usize = MAX_STATES + 1;

/// The name of the constant basis term `1` in [`LinearPlantConfig::basis`]. No state may take it.
pub const BIAS: &str = "bias";

/// A matrix written as a list of rows (TOML `[[1.0, 0.0], [0.0, 1.0]]`).
pub type Rows = Vec<Vec<f64>>;

/// Parameters of the linear plant
/// `ẋ = A x + B (u + Θ*ᵀ Φ(x)) + B_u Θ_uᵀ Φ(x)`, `y = C x + D u`.
///
/// Sizes: `n` states (the rows of `a`, 1..=[`MAX_STATES`]), `m` inputs (the length of `b[0]`,
/// 1..=[`MAX_SURFACES`]), `p` outputs (the rows of `c`, 1..=[`MAX_STATES`]); every other
/// matrix must fit them. Naming: `states`, `inputs` and `outputs` name the entries of `x`, `u`
/// and `y` in order; each list is optional (empty gives `state0, state1, …`, `input0, …`,
/// `output0, …`) and, when given, has exactly one unique, non-empty name per entry.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct LinearPlantConfig {
    /// `A`, `n × n`.
    pub a: Rows,
    /// `B`, `n × m`.
    pub b: Rows,
    /// `C`, `p × n`.
    pub c: Rows,
    /// `D`, `p × m`; empty means zero.
    #[serde(default)]
    pub d: Rows,
    /// Names of the states (empty: `state0…`).
    #[serde(default)]
    pub states: Vec<String>,
    /// Names of the inputs (empty: `input0…`).
    #[serde(default)]
    pub inputs: Vec<String>,
    /// Names of the outputs (empty: `output0…`).
    #[serde(default)]
    pub outputs: Vec<String>,
    /// Initial state, `n` entries; empty means zero.
    #[serde(default)]
    pub x0: Vec<f64>,
    /// The basis `Φ(x)`, by name: each entry is a state name or [`BIAS`] (the constant 1).
    /// `None` means every state in order, then the bias: `Φ = [x; 1]`.
    #[serde(default)]
    pub basis: Option<Vec<String>>,
    /// The matched uncertainty `Θ*`, `len(Φ) × m` (row `i` weighs basis term `i`); empty means
    /// none.
    #[serde(default)]
    pub theta_star: Rows,
    /// The unmatched uncertainty, if any.
    #[serde(default)]
    pub unmatched: Option<UnmatchedConfig>,
    /// Changes of `A` and `B` scheduled by time (study 000's "[A] matrix" and "[B] matrix"
    /// failures), applied in time order (ties in list order).
    #[serde(default)]
    pub changes: Vec<PlantChangeConfig>,
}

/// The unmatched term `B_u Θ_uᵀ Φ(x)`: it enters through `B_u`, outside the span of `B`, so no
/// input can cancel it exactly.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct UnmatchedConfig {
    /// `B_u`, `n × k`, `1 ≤ k ≤ MAX_STATES`.
    pub b_u: Rows,
    /// `Θ_u`, `len(Φ) × k`.
    pub theta_u: Rows,
}

/// A change of the plant at time `t`: from every `t' ≥ t` on,
/// `A ← A + ΔA` and `B ← B · diag(k) + ΔB`, applied to the matrices in force just before it.
///
/// `b_scale` (`k`, one factor per input) models a loss of effectiveness (`k_j = 0.5`) or a dead
/// surface (`k_j = 0`); `delta_b` models any other change of `B`; `delta_a` models an aerodynamic
/// change such as a CG shift. Because the matched term enters as `B (u + Θ*ᵀΦ)`, a change of `B`
/// scales the matched uncertainty with the input, as it would on the aircraft.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PlantChangeConfig {
    /// When the change takes effect, s.
    pub t: f64,
    /// `ΔA`, `n × n`; empty means none.
    #[serde(default)]
    pub delta_a: Rows,
    /// `k`, `m` factors scaling the columns of `B`; empty means none (all 1).
    #[serde(default)]
    pub b_scale: Vec<f64>,
    /// `ΔB`, `n × m`; empty means none.
    #[serde(default)]
    pub delta_b: Rows,
}

/// Names given, or `prefix0, prefix1, …` when none are.
pub(crate) fn resolved_names(given: &[String], prefix: &str, len: usize) -> Vec<String> {
    if given.is_empty() {
        (0..len).map(|i| format!("{prefix}{i}")).collect()
    } else {
        given.to_vec()
    }
}

/// Basis entries: `Some(i)` for state `i`, `None` for the bias.
pub(crate) type BasisIndex = Option<usize>;

impl LinearPlantConfig {
    /// The number of states (rows of `a`).
    #[must_use]
    pub fn n_states(&self) -> usize {
        self.a.len()
    }

    /// The number of inputs (length of `b[0]`).
    #[must_use]
    pub fn n_inputs(&self) -> usize {
        self.b.first().map_or(0, Vec::len)
    }

    /// The number of outputs (rows of `c`).
    #[must_use]
    pub fn n_outputs(&self) -> usize {
        self.c.len()
    }

    /// The state names, defaults filled in.
    #[must_use]
    pub fn state_names(&self) -> Vec<String> {
        resolved_names(&self.states, "state", self.n_states())
    }

    /// The basis names, the default (`[every state, "bias"]`) filled in.
    #[must_use]
    pub fn basis_names(&self) -> Vec<String> {
        match &self.basis {
            Some(names) => names.clone(),
            None => {
                let mut names = self.state_names();
                names.push(BIAS.to_owned());
                names
            }
        }
    }

    /// The basis as indices (`None` = bias); unknown names are skipped (validation reports them).
    pub(crate) fn basis_indices(&self) -> Vec<BasisIndex> {
        let states = self.state_names();
        self.basis_names()
            .iter()
            .filter_map(|name| {
                if name == BIAS {
                    Some(None)
                } else {
                    states.iter().position(|s| s == name).map(Some)
                }
            })
            .collect()
    }

    /// Every problem of this config (empty when valid). Keys are relative to the plant table:
    /// `b[2]`, `changes[0].delta_a`, `theta_star[1][0]`.
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let (n, m, p) = (self.n_states(), self.n_inputs(), self.n_outputs());
        size(
            &mut c,
            "a",
            n,
            MAX_STATES,
            "rows (states)",
            "aeroloop_schemas::MAX_STATES",
        );
        matrix(&mut c, "a", &self.a, n, n, "A must be square");
        if n > 0 {
            if self.b.len() != n {
                c.fail(
                    "b",
                    &format!(
                        "has {} rows, expected {n} (one per state, as many as A)",
                        self.b.len()
                    ),
                );
            }
            size(
                &mut c,
                "b[0]",
                m,
                MAX_SURFACES,
                "entries (inputs)",
                "aeroloop_schemas::MAX_SURFACES",
            );
            rows(&mut c, "b", &self.b, m, "one per input, as many as b[0]");
        }
        size(
            &mut c,
            "c",
            p,
            MAX_STATES,
            "rows (outputs)",
            "aeroloop_schemas::MAX_STATES",
        );
        rows(&mut c, "c", &self.c, n, "one per state, the columns of A");
        if !self.d.is_empty() {
            matrix(
                &mut c,
                "d",
                &self.d,
                p,
                m,
                "D is outputs × inputs: one per input, the columns of B",
            );
        }
        names(&mut c, "states", &self.states, n, "state");
        names(&mut c, "inputs", &self.inputs, m, "input");
        names(&mut c, "outputs", &self.outputs, p, "output");
        if self.states.iter().any(|s| s == BIAS) {
            c.fail(
                "states",
                &format!("`{BIAS}` is reserved for the constant basis term"),
            );
        }
        if !self.x0.is_empty() {
            if self.x0.len() != n {
                c.fail(
                    "x0",
                    &format!(
                        "has {} entries, expected {n} (one per state)",
                        self.x0.len()
                    ),
                );
            }
            for (i, v) in self.x0.iter().enumerate() {
                c.finite(&format!("x0[{i}]"), *v);
            }
        }
        let n_basis = self.basis_names().len();
        self.validate_basis(&mut c);
        if !self.theta_star.is_empty() {
            matrix(
                &mut c,
                "theta_star",
                &self.theta_star,
                n_basis,
                m,
                "Θ* is basis × inputs: one per input, the columns of B",
            );
        }
        if let Some(u) = &self.unmatched {
            let k = u.b_u.first().map_or(0, Vec::len);
            if u.b_u.len() != n {
                c.fail(
                    "unmatched.b_u",
                    &format!("has {} rows, expected {n} (one per state)", u.b_u.len()),
                );
            }
            size(
                &mut c,
                "unmatched.b_u[0]",
                k,
                MAX_STATES,
                "entries",
                "aeroloop_schemas::MAX_STATES",
            );
            rows(&mut c, "unmatched.b_u", &u.b_u, k, "as many as b_u[0]");
            matrix(
                &mut c,
                "unmatched.theta_u",
                &u.theta_u,
                n_basis,
                k,
                "Θ_u is basis × k: as many as the columns of b_u",
            );
        }
        for (i, ch) in self.changes.iter().enumerate() {
            let key = format!("changes[{i}]");
            c.finite(&format!("{key}.t"), ch.t);
            if ch.delta_a.is_empty() && ch.b_scale.is_empty() && ch.delta_b.is_empty() {
                c.fail(&key, "changes nothing: give delta_a, b_scale or delta_b");
            }
            if !ch.delta_a.is_empty() {
                matrix(
                    &mut c,
                    &format!("{key}.delta_a"),
                    &ch.delta_a,
                    n,
                    n,
                    "ΔA has the shape of A",
                );
            }
            if !ch.b_scale.is_empty() {
                if ch.b_scale.len() != m {
                    c.fail(
                        &format!("{key}.b_scale"),
                        &format!(
                            "has {} entries, expected {m} (one factor per input)",
                            ch.b_scale.len()
                        ),
                    );
                }
                for (j, v) in ch.b_scale.iter().enumerate() {
                    c.finite(&format!("{key}.b_scale[{j}]"), *v);
                }
            }
            if !ch.delta_b.is_empty() {
                matrix(
                    &mut c,
                    &format!("{key}.delta_b"),
                    &ch.delta_b,
                    n,
                    m,
                    "ΔB has the shape of B",
                );
            }
        }
        c.finish()
    }

    fn validate_basis(&self, c: &mut Checks) {
        let Some(basis) = &self.basis else { return };
        if basis.len() > MAX_BASIS {
            c.fail(
                "basis",
                &format!(
                    "has {} terms, more than the capacity of {MAX_BASIS}",
                    basis.len()
                ),
            );
        }
        let states = self.state_names();
        for (i, name) in basis.iter().enumerate() {
            let key = format!("basis[{i}]");
            if basis[..i].contains(name) {
                c.fail(&key, &format!("`{name}` appears twice"));
            } else if name != BIAS && !states.contains(name) {
                c.fail(
                    &key,
                    &format!(
                        "`{name}` is neither a state ({}) nor `{BIAS}`",
                        states.join(", ")
                    ),
                );
            }
        }
    }
}

/// `len` must be in `1..=max`.
fn size(c: &mut Checks, key: &str, len: usize, max: usize, what: &str, capacity: &str) {
    if len == 0 {
        c.fail(key, &format!("must have at least one of its {what}"));
    } else if len > max {
        c.fail(
            key,
            &format!("has {len} {what}, more than the capacity of {max} ({capacity})"),
        );
    }
}

/// Every row of `m` has `cols` finite entries; one error per row.
fn rows(c: &mut Checks, key: &str, m: &[Vec<f64>], cols: usize, why: &str) {
    for (i, row) in m.iter().enumerate() {
        let row_key = format!("{key}[{i}]");
        if row.len() != cols {
            c.fail(
                &row_key,
                &format!("has {} entries, expected {cols} ({why})", row.len()),
            );
        } else if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            c.finite(&format!("{row_key}[{j}]"), row[j]);
        }
    }
}

/// `m` is `rows × cols` with finite entries.
fn matrix(c: &mut Checks, key: &str, m: &[Vec<f64>], n_rows: usize, cols: usize, why: &str) {
    if m.len() != n_rows {
        c.fail(
            key,
            &format!("has {} rows, expected {n_rows} ({why})", m.len()),
        );
    }
    rows(c, key, m, cols, why);
}

/// A names list: empty, or `len` unique non-empty names.
fn names(c: &mut Checks, key: &str, given: &[String], len: usize, what: &str) {
    if given.is_empty() {
        return;
    }
    if given.len() != len {
        c.fail(
            key,
            &format!("has {} names, expected {len} (one per {what})", given.len()),
        );
    }
    for (i, name) in given.iter().enumerate() {
        if name.is_empty() {
            c.fail(&format!("{key}[{i}]"), "must not be empty");
        } else if given[..i].contains(name) {
            c.fail(&format!("{key}[{i}]"), &format!("`{name}` appears twice"));
        }
    }
}
