//! What every adaptive core of this folder shares: matrices as configs write them, the checks
//! their configs repeat, the forward-Euler stability map, and the safeguards of an adaptive law —
//! the adaptive gain `Γ`, the bound on the weights, the divergence trip and the on/off window.
//!
//! Why one file: the MRAC family ([`super::AdaptiveLaw`]), the anti-windup law
//! ([`super::anti_windup::AntiWindupMrac`]) and the L1 controller ([`super::l1::L1Controller`])
//! each carried their own copy of these; a change of a safeguard is now one edit, and a new law
//! starts from the same pieces. Only logic that is the same to the number lives here: where two
//! cores differ in a way that changes results (the norm a column clip measures, the messages of
//! their gain checks), the difference is a parameter or stays in the core.
use crate::config::{Checks, ConfigError, InvalidConfig};
use crate::math::{LengthMismatch, Projection};
use nalgebra::{Cholesky, DMatrix, DVector};
use serde::{Deserialize, Serialize};

// ---- Matrices as configs write them -------------------------------------------------------

/// A matrix as it is written in a config: a list of rows (`[[1.0, 0.0], [0.0, 1.0]]` in TOML).
pub type Rows = Vec<Vec<f64>>;

/// The matrix of `rows`, or why it is not one: empty, ragged, or with a non-finite entry.
pub(crate) fn to_matrix(rows: &[Vec<f64>]) -> Result<DMatrix<f64>, String> {
    let n = rows.len();
    let m = rows.first().map_or(0, Vec::len);
    if n == 0 || m == 0 {
        return Err("must be a non-empty list of non-empty rows".into());
    }
    for (i, row) in rows.iter().enumerate() {
        if row.len() != m {
            return Err(format!(
                "row {i} has {} entries but row 0 has {m} (rows must be equally long)",
                row.len()
            ));
        }
        if let Some(j) = row.iter().position(|v| !v.is_finite()) {
            return Err(format!("entry [{i}][{j}] must be finite, got {}", row[j]));
        }
    }
    Ok(DMatrix::from_fn(n, m, |i, j| rows[i][j]))
}

/// The square matrix at `key`, recording a problem (and returning `None`) when it is not a
/// finite matrix or not square.
pub(crate) fn checked_square(c: &mut Checks, key: &str, rows: &[Vec<f64>]) -> Option<DMatrix<f64>> {
    checked_matrix(c, key, rows, (None, None), "square").filter(|a| {
        if !a.is_square() {
            c.fail(
                key,
                &format!("must be square, got {}×{}", a.nrows(), a.ncols()),
            );
        }
        a.is_square()
    })
}

/// The matrix at `key`, recording a problem (and returning `None`) when it is not a finite
/// rectangular matrix or not of the `rows × cols` shape given (`None` = any).
pub(crate) fn checked_matrix(
    c: &mut Checks,
    key: &str,
    rows: &[Vec<f64>],
    shape: (Option<usize>, Option<usize>),
    what: &str,
) -> Option<DMatrix<f64>> {
    let m = match to_matrix(rows) {
        Ok(m) => m,
        Err(reason) => {
            c.fail(key, &reason);
            return None;
        }
    };
    let (r, cl) = m.shape();
    let bad_rows = shape.0.is_some_and(|e| e != r);
    let bad_cols = shape.1.is_some_and(|e| e != cl);
    if bad_rows || bad_cols {
        let show = |d: Option<usize>, got: usize| d.unwrap_or(got).to_string();
        c.fail(
            key,
            &format!(
                "must be {}×{} ({what}), got {r}×{cl}",
                show(shape.0, r),
                show(shape.1, cl)
            ),
        );
        return None;
    }
    Some(m)
}

/// `true` when `m` is square, symmetric (to 1e-10 of its largest entry) and its Cholesky
/// factorisation succeeds.
pub(crate) fn symmetric_positive_definite(m: &DMatrix<f64>) -> bool {
    let scale = m.amax().max(f64::MIN_POSITIVE);
    m.is_square()
        && (m - m.transpose()).amax() <= 1e-10 * scale
        && Cholesky::new(m.clone()).is_some()
}

/// Records a problem at `key` unless `m` is symmetric positive definite
/// ([`symmetric_positive_definite`]); returns whether it is.
pub(crate) fn check_positive_definite(c: &mut Checks, key: &str, m: &DMatrix<f64>) -> bool {
    let ok = symmetric_positive_definite(m);
    if !ok {
        c.fail(
            key,
            "must be symmetric positive definite (its Cholesky factorisation fails)",
        );
    }
    ok
}

// ---- Checks the configs repeat ------------------------------------------------------------

/// Records a problem for each entry of `v` that is not finite and > 0 (`key[i]`), and one for a
/// length other than `len`.
pub(crate) fn positive_entries(c: &mut Checks, key: &str, v: &[f64], len: Option<usize>) {
    if let Some(len) = len {
        if v.len() != len {
            c.fail(key, &format!("must have {len} entries, got {}", v.len()));
            return;
        }
    }
    if v.is_empty() {
        c.fail(key, "must not be empty");
    }
    for (i, &x) in v.iter().enumerate() {
        c.positive(&format!("{key}[{i}]"), x);
    }
}

/// The controller period must be finite and > 0.
pub(crate) fn check_period(c: &mut Checks, key: &str, period_s: f64) {
    c.positive(key, period_s);
}

/// The on/off window in scenario time: `enable_at_s` finite, `disable_at_s` (when given) later.
pub(crate) fn check_window(c: &mut Checks, enable_at_s: f64, disable_at_s: Option<f64>) {
    c.finite("enable_at_s", enable_at_s);
    if let Some(off) = disable_at_s {
        c.finite_and(
            "disable_at_s",
            off,
            off > enable_at_s,
            "must be later than enable_at_s",
        );
    }
}

// ---- Forward Euler ------------------------------------------------------------------------

/// The one-period map `I + T M` of forward Euler on `ẋ = M x` at step `dt`: the sampled system
/// is stable only when its spectral radius ([`crate::math::spectral_radius`]) is below 1.
pub(crate) fn forward_euler_map(m: &DMatrix<f64>, dt: f64) -> DMatrix<f64> {
    DMatrix::identity(m.nrows(), m.nrows()) + m * dt
}

// ---- The safeguards of an adaptive law ----------------------------------------------------

/// The adaptive gain `Γ`: `gamma = 100.0`, `gamma = [1.0, 2.0]` (diagonal) or
/// `gamma = [[1.0, 0.1], [0.1, 1.0]]` (full, symmetric positive definite).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum GainConfig {
    /// `Γ = γ I`, `γ > 0`.
    Scalar(f64),
    /// `Γ = diag(γ)`, every `γ_i > 0`, one per basis function.
    Diagonal(Vec<f64>),
    /// A full `N × N` symmetric positive-definite `Γ` (Cholesky must succeed).
    Matrix(Rows),
}

impl GainConfig {
    /// Whether `Γ` is a multiple of the identity (a scalar, equal diagonal entries, or a matrix
    /// `γ I`): the only `Γ` the projection operator keeps the Lyapunov inequality with.
    #[must_use]
    pub fn is_uniform(&self) -> bool {
        match self {
            GainConfig::Scalar(_) => true,
            GainConfig::Diagonal(d) => d.windows(2).all(|w| w[0] == w[1]),
            GainConfig::Matrix(rows) => {
                let g = rows.first().and_then(|r| r.first()).copied();
                rows.iter().enumerate().all(|(i, r)| {
                    r.iter()
                        .enumerate()
                        .all(|(j, v)| if i == j { Some(*v) == g } else { *v == 0.0 })
                })
            }
        }
    }
}

/// The refusal of a non-uniform `Γ` with the projection bound (issue 14): `Θ̇ = Γ Proj(θ, −Y)`
/// applied as `Proj(θ, −Γ Y)` keeps the bound but not `V̇ ≤ 0`, which needs the projection in
/// `Γ`'s own metric. Recorded under `key`.
pub(crate) fn check_gain_with_bound(
    c: &mut crate::config::Checks,
    key: &str,
    gamma: &GainConfig,
    bound: &WeightBoundConfig,
) {
    if matches!(bound, WeightBoundConfig::Projection { .. }) && !gamma.is_uniform() {
        c.fail(
            key,
            "a non-scalar Γ with bound = projection: the projection applied to Γ's update keeps the bound but not the Lyapunov inequality (which needs the projection in Γ's metric); use a scalar Γ, or bound = { kind = \"norm_clip\", … }",
        );
    }
}

/// The bound on the weights (one is required: every law carries one).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WeightBoundConfig {
    /// The projection operator on each column: `‖θ_j‖ ≤ theta_max`, bent within the band
    /// `theta_max/√(1+ε) < ‖θ_j‖` (see [`crate::math::Projection`]).
    Projection {
        /// `θ_max` (> 0).
        theta_max: f64,
        /// `ε` (> 0, e.g. 0.1).
        epsilon: f64,
    },
    /// A hard clip of each column's norm to `max_norm` after every step.
    NormClip {
        /// The largest `‖θ_j‖` (> 0).
        max_norm: f64,
    },
}

impl WeightBoundConfig {
    /// Records the problems of the bound's parameters (`bound.*`).
    pub(crate) fn check(&self, c: &mut Checks) {
        match *self {
            WeightBoundConfig::Projection { theta_max, epsilon } => {
                c.positive("bound.theta_max", theta_max);
                c.positive("bound.epsilon", epsilon);
            }
            WeightBoundConfig::NormClip { max_norm } => c.positive("bound.max_norm", max_norm),
        }
    }

    /// The bound on each column's norm (`θ_max` or `max_norm`).
    #[must_use]
    pub fn column_norm(&self) -> f64 {
        match *self {
            WeightBoundConfig::Projection { theta_max, .. } => theta_max,
            WeightBoundConfig::NormClip { max_norm } => max_norm,
        }
    }

    /// The largest `‖Θ‖_F` the bound lets `columns` columns reach: `√columns ·` the column bound
    /// (the projection can overshoot it by `O(Γ T)` per step before it pulls back).
    #[must_use]
    pub fn largest_frobenius_norm(&self, columns: usize) -> f64 {
        (columns as f64).sqrt() * self.column_norm()
    }
}

/// When adaptation is declared divergent and tripped off.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DivergenceConfig {
    /// Trip when `‖Θ‖_F` exceeds this (> 0).
    pub max_weight_norm: f64,
    /// Trip when any `|u_ad_i|` exceeds this (> 0).
    pub max_u_ad: f64,
}

impl DivergenceConfig {
    /// Records the problems of the limits (`divergence.*`).
    pub(crate) fn check(&self, c: &mut Checks) {
        c.positive("divergence.max_weight_norm", self.max_weight_norm);
        c.positive("divergence.max_u_ad", self.max_u_ad);
    }
}

/// What one step of an adaptive law did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdaptiveStatus {
    /// Adaptation ran this step (inside the time window, not tripped): `u_ad = Θᵀ Φ`.
    pub active: bool,
    /// Event: the divergence trip fired on this step (raised once; `u_ad = 0` from this step).
    pub diverged: bool,
    /// The trip is latched (this step or an earlier one).
    pub tripped: bool,
    /// `‖Θ‖_F` after the step.
    pub weight_norm: f64,
}

/// `Γ` of a valid [`GainConfig`], applied without allocation.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Gain {
    Scalar(f64),
    Diagonal(DVector<f64>),
    Full(DMatrix<f64>),
}

impl Gain {
    /// `Γ` of a validated config with `len` basis entries (a full matrix is `len × len`).
    pub(crate) fn new(g: &GainConfig, len: usize) -> Self {
        match g {
            GainConfig::Scalar(v) => Gain::Scalar(*v),
            GainConfig::Diagonal(d) => Gain::Diagonal(DVector::from_column_slice(d)),
            GainConfig::Matrix(rows) => Gain::Full(DMatrix::from_fn(len, len, |i, j| rows[i][j])),
        }
    }

    /// `out = Γ y` for a vector.
    pub(crate) fn mul_vector(&self, y: &DVector<f64>, out: &mut DVector<f64>) {
        match self {
            Gain::Scalar(g) => {
                out.copy_from(y);
                out.scale_mut(*g);
            }
            Gain::Diagonal(d) => out.zip_zip_apply(y, d, |o, yi, di| *o = di * yi),
            Gain::Full(m) => out.gemv(1.0, m, y, 0.0),
        }
    }

    /// `out = −Γ Y`, column by column (gemv: no packing buffer).
    pub(crate) fn mul_columns_negated(&self, y: &DMatrix<f64>, out: &mut DMatrix<f64>) {
        let (n, k) = y.shape();
        match self {
            Gain::Scalar(g) => {
                out.copy_from(y);
                out.scale_mut(-g);
            }
            Gain::Diagonal(d) => {
                for j in 0..k {
                    for i in 0..n {
                        out[(i, j)] = -d[i] * y[(i, j)];
                    }
                }
            }
            Gain::Full(gm) => {
                for j in 0..k {
                    out.column_mut(j).gemv(-1.0, gm, &y.column(j), 0.0);
                }
            }
        }
    }
}

/// The bound of a valid [`WeightBoundConfig`], applied at every step to each column of the
/// weights.
#[derive(Debug, Clone, PartialEq)]
pub(crate) enum Bound {
    Projection(Projection),
    NormClip(f64),
}

impl Bound {
    /// The bound of `config`; a projection that cannot be built is a problem at `bound`.
    pub(crate) fn new(config: WeightBoundConfig) -> Result<Self, InvalidConfig> {
        Ok(match config {
            WeightBoundConfig::Projection { theta_max, epsilon } => {
                Bound::Projection(Projection::new(theta_max, epsilon).map_err(|e| {
                    InvalidConfig {
                        errors: vec![ConfigError::new("bound", e.to_string())],
                    }
                })?)
            }
            WeightBoundConfig::NormClip { max_norm } => Bound::NormClip(max_norm),
        })
    }

    /// One forward-Euler step `θ ← θ + dt θ̇` of the weights `theta` (`N × k`, a column per
    /// input) with the bound: the projection bends each column of `theta_dot` first, and each
    /// column is pulled back onto the ball after the step — for the projection because a step
    /// of size `Γ·dt·‖y‖` larger than its band can overshoot `θ_max` (inside the ball this
    /// changes nothing), for the norm clip because that is the bound.
    ///
    /// # Errors
    /// [`LengthMismatch`] when the two matrices differ in shape (not by construction).
    pub(crate) fn advance(
        &self,
        theta: &mut DMatrix<f64>,
        theta_dot: &mut DMatrix<f64>,
        dt: f64,
    ) -> Result<(), LengthMismatch> {
        match self {
            Bound::Projection(proj) => {
                let n = theta.nrows();
                let t = theta.as_slice();
                let dot = theta_dot.as_mut_slice();
                for j in 0..theta.ncols() {
                    let cols = j * n..(j + 1) * n;
                    proj.project_in_place(&t[cols.clone()], &mut dot[cols])?;
                }
                add_scaled(theta, dt, theta_dot);
                clip_columns(theta, proj.theta_max());
            }
            Bound::NormClip(max) => {
                add_scaled(theta, dt, theta_dot);
                clip_columns(theta, *max);
            }
        }
        Ok(())
    }
}

/// `y += a x` in place (same shapes by construction).
pub(crate) fn add_scaled(y: &mut DMatrix<f64>, a: f64, x: &DMatrix<f64>) {
    for (yi, xi) in y.iter_mut().zip(x.iter()) {
        *yi += a * xi;
    }
}

/// Scales the entries `v` of a vector whose norm is `norm` back onto the ball of radius `max`
/// when it lies outside. The caller measures the norm, so each core keeps its own summation
/// order (nalgebra's blocked one for matrix columns, a plain sum for slices).
pub(crate) fn scale_onto_ball<'a>(v: impl IntoIterator<Item = &'a mut f64>, norm: f64, max: f64) {
    if norm > max {
        let s = max / norm;
        for x in v {
            *x *= s;
        }
    }
}

/// Scales every column of `theta` whose norm exceeds `max` back onto the ball of radius `max`.
pub(crate) fn clip_columns(theta: &mut DMatrix<f64>, max: f64) {
    for mut col in theta.column_iter_mut() {
        let norm = col.norm();
        scale_onto_ball(col.iter_mut(), norm, max);
    }
}

/// The on/off window in scenario time and the divergence trip of an adaptive law: adaptation
/// runs for `enable_at_s ≤ t < disable_at_s` until a trip, which latches until
/// [`Safeguard::clear`].
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Safeguard {
    enable_at_s: f64,
    disable_at_s: f64,
    /// The largest norm of the estimates.
    max_norm: f64,
    /// The largest magnitude of a command entry.
    max_signal: f64,
    tripped: bool,
}

impl Safeguard {
    /// The window `[enable_at_s, disable_at_s)` (open-ended without `disable_at_s`) and the
    /// limits, untripped.
    pub(crate) fn new(
        enable_at_s: f64,
        disable_at_s: Option<f64>,
        max_norm: f64,
        max_signal: f64,
    ) -> Self {
        Safeguard {
            enable_at_s,
            disable_at_s: disable_at_s.unwrap_or(f64::INFINITY),
            max_norm,
            max_signal,
            tripped: false,
        }
    }

    /// Whether `t` lies inside the window.
    pub(crate) fn in_window(&self, t: f64) -> bool {
        t >= self.enable_at_s && t < self.disable_at_s
    }

    /// Whether adaptation may run at `t`: inside the window and not tripped.
    pub(crate) fn active(&self, t: f64) -> bool {
        self.in_window(t) && !self.tripped
    }

    /// Whether the trip has fired.
    pub(crate) fn is_tripped(&self) -> bool {
        self.tripped
    }

    /// Latches the trip.
    pub(crate) fn trip(&mut self) {
        self.tripped = true;
    }

    /// Clears the trip.
    pub(crate) fn clear(&mut self) {
        self.tripped = false;
    }

    /// Whether a command entry is non-finite or over its limit.
    pub(crate) fn signal_diverged<'a>(&self, v: impl IntoIterator<Item = &'a f64>) -> bool {
        v.into_iter()
            .any(|v| !v.is_finite() || v.abs() > self.max_signal)
    }

    /// Whether the estimates' norm is non-finite or over its limit.
    pub(crate) fn norm_diverged(&self, norm: f64) -> bool {
        !norm.is_finite() || norm > self.max_norm
    }

    /// The status of a step: `active`, `diverged` (the trip fired on it), the latch, and
    /// `weight_norm`.
    pub(crate) fn status(&self, active: bool, diverged: bool, weight_norm: f64) -> AdaptiveStatus {
        AdaptiveStatus {
            active,
            diverged,
            tripped: self.tripped,
            weight_norm,
        }
    }
}
