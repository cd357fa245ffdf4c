//! The L1 controller's configuration, its validation and the design derived from it (`A_m`,
//! `B_m`, `P`, the realisation of `D(s)`), with the forward-Euler stability check of the laws.
//! See the parent module for the equations and the discretisation.
use crate::adaptive::common::{
    check_window, checked_matrix, symmetric_positive_definite, DivergenceConfig, Rows,
};
use crate::config::{Checks, ConfigError};
use crate::math::{lqr, solve_lyapunov_p, spectral_abscissa, spectral_radius, zoh};
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// The baseline `u_L = K_x x + K_z z_c`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum L1BaselineConfig {
    /// Given gains.
    Gains {
        /// `K_x`, `m × n` (inputs × states).
        k_x: Rows,
        /// `K_z`, `m × q`; empty means zero.
        #[serde(default)]
        k_z: Rows,
    },
    /// `K_x = −K` with `K` the LQR gain of `(A, B1, Q, R)`.
    Lqr {
        /// State weight `Q` (`n × n`, symmetric positive semi-definite).
        q: Rows,
        /// Input weight `R` (`m × m`, symmetric positive definite).
        r: Rows,
        /// `K_z`, `m × q`; empty means zero.
        #[serde(default)]
        k_z: Rows,
    },
}

/// `D(s)` of the control law `u_ad = −k D(s) r̂`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum L1FilterConfig {
    /// `D = 1/s`: `C(s) = ω k / (s + ω k)` (Eqs. (21)–(22)).
    FirstOrder,
    /// `D(s) = num(s) / den(s)`, coefficients from the highest power down; strictly proper, with
    /// a pole at 0 (`den` ends in 0, so `C(0) = 1`) and `num(0) ≠ 0`.
    TransferFunction {
        /// Numerator coefficients, highest power first.
        num: Vec<f64>,
        /// Denominator coefficients, highest power first.
        den: Vec<f64>,
    },
}

/// The projection sets of Eq. (28).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct L1BoundsConfig {
    /// `|θ̂_i| ≤ theta` (> 0).
    pub theta: f64,
    /// `|σ̂_i| ≤ sigma` (> 0).
    pub sigma: f64,
    /// `‖k̂_x,i‖ ≤ k_x` (> 0).
    pub k_x: f64,
    /// `‖k̂_z,i‖ ≤ k_z` (> 0).
    pub k_z: f64,
    /// The projection's boundary-layer tolerance ε (> 0; default 0.1).
    #[serde(default = "default_epsilon")]
    pub epsilon: f64,
}

fn default_epsilon() -> f64 {
    0.1
}
fn default_one() -> usize {
    1
}
fn default_regressor_bound() -> f64 {
    1.0
}

/// Study 002's L1 adaptive controller (module docs).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct L1Config {
    /// `A`, `n × n`, of the extended state `x = [x_p; x_c]`.
    pub a: Rows,
    /// `B1`, `n × m` (rows of controller states zero).
    pub b1: Rows,
    /// `B2`, `n × q`: how the command `z_c` enters.
    pub b2: Rows,
    /// `n_p`: the first `n_p` states are measured (given to [`super::L1Controller::step`]); the rest are
    /// the baseline's own states, integrated here. Default: all `n`.
    #[serde(default)]
    pub measured_states: Option<usize>,
    /// The baseline.
    pub baseline: L1BaselineConfig,
    /// `Q` of `P A_m + A_mᵀ P = −Q` (`n × n`, symmetric positive definite).
    pub lyapunov_q: Rows,
    /// The adaptation gain Γ (> 0; `Γ = Γ_c I`).
    pub gamma: f64,
    /// `ω_l` (> 0).
    pub omega_lower: f64,
    /// `ω_u` (> `ω_l`).
    pub omega_upper: f64,
    /// `ω̂(0)`, one per input, within `[ω_l, ω_u]`; empty means 1 (no failure).
    #[serde(default)]
    pub omega0: Vec<f64>,
    /// The projection sets.
    pub bounds: L1BoundsConfig,
    /// The feedback gain `k_i` per input (> 0).
    pub k: Vec<f64>,
    /// `D(s)`.
    pub filter: L1FilterConfig,
    /// Predictor/law sub-steps per controller frame (≥ 1; default 1).
    #[serde(default = "default_one")]
    pub substeps: usize,
    /// `ρ`, the regressor size assumed by the Euler-stability check (> 0; default 1).
    #[serde(default = "default_regressor_bound")]
    pub regressor_bound: f64,
    /// The divergence trip (`max_weight_norm` on the norm of all estimates, `ω̂ − ω̂(0)` included).
    pub divergence: DivergenceConfig,
    /// Adaptation starts at this scenario time, s (default 0).
    #[serde(default)]
    pub enable_at_s: f64,
    /// Adaptation stops at this scenario time, s (> `enable_at_s`; default never).
    #[serde(default)]
    pub disable_at_s: Option<f64>,
    /// `L_g`, a (global) Lipschitz bound of the unknown nonlinearity `K0(t, x)` alone, in the
    /// ∞-norm of `x` (Remark 2). When given, validation requires the L1-gain condition
    /// `‖G‖_L1 (L_g + L_x) < 1`, where `L_x = max(|ω_l − 1|, |ω_u − 1|) ‖K_x‖_L1` (Eq. (23)) is
    /// computed here from the design: the failure-induced `k_x = (ω − I) K_x` (Eq. (17)) is part
    /// of the uncertainty the filter must cancel. `‖G‖_L1` is the worst over a grid of `ω`
    /// ([`L1Design::l1_condition`], to [`CHECK_TOLERANCE`]); key `lipschitz`.
    #[serde(default)]
    pub lipschitz: Option<f64>,
}

/// The absolute tolerance of the L1 norm evaluated when a config gives `lipschitz`.
pub const CHECK_TOLERANCE: f64 = 1e-4;

/// What the controller node's telemetry `x_m` and `e = x_m − x` carry (here, not in the node
/// module, so that tests outside the crate can name it).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum L1TelemetryKind {
    /// The reference model `ẋ_m = A_m x_m + B_m z_c` (the nominal design, study 002 Eq. (57)):
    /// `e` is the tracking error the run summary reports.
    #[default]
    Reference,
    /// The state predictor `x̂` (Eq. (27)): `e = x̂ − x` is the prediction error `x̃`.
    Predictor,
}

/// A strictly proper `D(s)` in controllable canonical form, `η̇ = A η + B v`, `y = C η`.
#[derive(Debug, Clone, PartialEq)]
pub struct FilterRealisation {
    /// `A` (`d × d`, companion form).
    pub a: DMatrix<f64>,
    /// `B` (`d × 1`, `e_d`).
    pub b: DMatrix<f64>,
    /// `C` (`1 × d`).
    pub c: DMatrix<f64>,
}

impl FilterRealisation {
    /// The order `d`.
    #[must_use]
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// `C(s) = g D / (1 + g D)` for the loop gain `g = ω k`: `(A − g B C, B, g C)`.
    #[must_use]
    pub fn closed_loop(&self, gain: f64) -> FilterRealisation {
        FilterRealisation {
            a: &self.a - (&self.b * &self.c) * gain,
            b: self.b.clone(),
            c: &self.c * gain,
        }
    }

    /// `(Den, N)` of `D(s) = N(s)/Den(s)`, lowest power first, `Den` monic (read back from the
    /// companion form).
    #[must_use]
    pub fn polynomials(&self) -> (Vec<f64>, Vec<f64>) {
        let d = self.order();
        let mut den: Vec<f64> = (0..d).map(|j| -self.a[(d - 1, j)]).collect();
        den.push(1.0);
        let num = (0..d).map(|j| self.c[(0, j)]).collect();
        (den, num)
    }

    /// Every loop gain `g > 0` at which `C = gD/(1 + gD)` has a pole on the imaginary axis, as
    /// `(g, w)` with the pole at `s = ±jw`, sorted by `g`. Allocates (validation only).
    ///
    /// Why exact rather than sampled: the poles are the roots of `Den(s) + g N(s)`, which move
    /// continuously with `g` and never escape to infinity (`N` has the lower degree), so `C` is
    /// stable on a whole interval of gains iff it is stable at one gain of it and no root crosses
    /// the axis inside it. A crossing at `s = jw` needs `g = −Den(jw)/N(jw)` real, i.e.
    /// `Im(Den(jw) · conj N(jw)) = 0`: an odd polynomial `w J(w²)`. `w = 0` gives `g = 0`
    /// (`Den(0) = 0`, `N(0) ≠ 0`); the other crossings are the positive real roots `v = w²` of `J`.
    /// Near-real roots count as real (a tangency splits into a close complex pair), so the list
    /// errs towards refusing.
    ///
    /// # Errors
    /// When `J` is too long for the root finder, or `D(jw)` is real for every `w` (then `D` is even
    /// and the poles of `C` are symmetric about the axis: `C` is never asymptotically stable).
    pub fn imaginary_axis_gains(&self) -> Result<Vec<(f64, f64)>, String> {
        use nalgebra::Complex;
        let (den, num) = self.polynomials();
        // P(jw) = re(w) + j im(w), both polynomials in w (lowest power first).
        let split = |p: &[f64]| {
            let mut re = vec![0.0; p.len()];
            let mut im = vec![0.0; p.len()];
            for (k, &c) in p.iter().enumerate() {
                let sign = if (k / 2) % 2 == 0 { 1.0 } else { -1.0 };
                if k % 2 == 0 {
                    re[k] = sign * c;
                } else {
                    im[k] = sign * c;
                }
            }
            (re, im)
        };
        let mul = |a: &[f64], b: &[f64]| {
            let mut out = vec![0.0; a.len() + b.len() - 1];
            for (i, x) in a.iter().enumerate() {
                for (j, y) in b.iter().enumerate() {
                    out[i + j] += x * y;
                }
            }
            out
        };
        let (den_re, den_im) = split(&den);
        let (num_re, num_im) = split(&num);
        // Im(Den conj N) = den_im num_re − den_re num_im.
        let a = mul(&den_im, &num_re);
        let b = mul(&den_re, &num_im);
        let imag: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
        // Odd in w: J_k = imag_{2k+1}, highest power first, leading zeros trimmed.
        let scale = imag.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if scale == 0.0 {
            return Err("D(jw) is real for every w: the poles of C(s) are symmetric about the imaginary axis, never all in the left half-plane".into());
        }
        let mut j: Vec<f64> = imag.iter().skip(1).step_by(2).rev().copied().collect();
        while j.first().is_some_and(|v| v.abs() <= 1e-13 * scale) {
            j.remove(0);
        }
        if j.len() < 2 {
            return Ok(Vec::new());
        }
        let roots = crate::redesign::Poly::new(&j)
            .and_then(|p| p.roots())
            .map_err(|e| format!("crossing polynomial: {e}"))?;
        let eval = |p: &[f64], s: Complex<f64>| {
            p.iter()
                .rev()
                .fold(Complex::new(0.0, 0.0), |acc, &c| acc * s + c)
        };
        let mut out = Vec::new();
        for v in roots {
            if v.re <= 0.0 || v.im.abs() > 1e-6 * v.norm().max(1.0) {
                continue;
            }
            let w = v.re.sqrt();
            let s = Complex::new(0.0, w);
            let n = eval(&num, s);
            if n.norm() <= 1e-12 * num.iter().fold(0.0f64, |m, c| m.max(c.abs())) {
                // N(jw) = 0: no finite gain puts a root there.
                continue;
            }
            let g = -(eval(&den, s) / n).re;
            if g.is_finite() && g > 0.0 {
                out.push((g, w));
            }
        }
        out.sort_by(|x, y| x.0.total_cmp(&y.0));
        Ok(out)
    }
}

/// The realisation of `num/den`, or why it is not an admissible `D(s)`: `(key, reason)`.
pub fn realise_filter(num: &[f64], den: &[f64]) -> Result<FilterRealisation, (String, String)> {
    let fail = |k: &str, r: &str| Err((k.to_string(), r.to_string()));
    if num.iter().chain(den).any(|v| !v.is_finite()) {
        return fail("filter", "coefficients must be finite");
    }
    let num: Vec<f64> = num.iter().copied().skip_while(|v| *v == 0.0).collect();
    let den: Vec<f64> = den.iter().copied().skip_while(|v| *v == 0.0).collect();
    if den.len() < 2 {
        return fail(
            "filter.den",
            "must have degree ≥ 1 (a nonzero leading coefficient)",
        );
    }
    let d = den.len() - 1;
    if num.is_empty() {
        return fail("filter.num", "must not be zero");
    }
    if num.len() > d {
        return fail(
            "filter.num",
            &format!(
                "D(s) must be strictly proper: numerator degree {} ≥ denominator degree {d}",
                num.len() - 1
            ),
        );
    }
    let scale = den.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if den[d].abs() > 1e-12 * scale {
        return fail(
            "filter.den",
            "must end in 0: D(s) needs a pole at s = 0 so that C(0) = 1",
        );
    }
    if num[num.len() - 1] == 0.0 {
        return fail(
            "filter.num",
            "num(0) must be nonzero: otherwise C(0) = 0, not 1",
        );
    }
    let lead = den[0];
    let mut a = DMatrix::zeros(d, d);
    for i in 0..d - 1 {
        a[(i, i + 1)] = 1.0;
    }
    // den = lead (s^d + c_1 s^{d−1} + … + c_d): last row −[c_d, …, c_1].
    for j in 0..d {
        a[(d - 1, j)] = -den[d - j] / lead;
    }
    let mut b = DMatrix::zeros(d, 1);
    b[(d - 1, 0)] = 1.0;
    let mut c = DMatrix::zeros(1, d);
    // num padded to d coefficients, highest first: C_j weighs s^j.
    let pad = d - num.len();
    for (i, v) in num.iter().enumerate() {
        let power = d - 1 - (pad + i);
        c[(0, power)] = v / lead;
    }
    Ok(FilterRealisation { a, b, c })
}

impl L1Design {
    /// `max(|ω_l − 1|, |ω_u − 1|)`, the largest `|ω_i − 1|` a failure can bring.
    fn omega_spread(&self) -> f64 {
        let (lo, hi) = self.omega_bounds;
        (lo - 1.0).abs().max((hi - 1.0).abs())
    }

    /// `L_x = max(|ω_l − 1|, |ω_u − 1|) ‖K_x‖_L1` (Eq. (23)): the Lipschitz bound of the
    /// failure-induced `k_xᵀ x = (ω − I) K_x x` (Eq. (17)); `‖K_x‖_L1` is the largest absolute row
    /// sum of our `m × n` `K_x` (the paper's `K_x` is its transpose, summed over a column).
    #[must_use]
    pub fn l_x(&self) -> f64 {
        self.omega_spread() * max_row_sum(&self.k_x)
    }

    /// `L_z = max(|ω_l − 1|, |ω_u − 1|) ‖K_z‖_L1` (Eq. (23)). It enters Eq. (26) only multiplied
    /// by `‖z_c‖∞`, and drops out of the limit `ρ_r → ∞` of Remark 2: reported, not required.
    #[must_use]
    pub fn l_z(&self) -> f64 {
        self.omega_spread() * max_row_sum(&self.k_z)
    }
}

fn max_row_sum(m: &DMatrix<f64>) -> f64 {
    (0..m.nrows())
        .map(|r| m.row(r).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// The design derived from a valid [`L1Config`]: the matrices every evaluation needs.
#[derive(Debug, Clone, PartialEq)]
pub struct L1Design {
    /// `A`.
    pub a: DMatrix<f64>,
    /// `B1`.
    pub b1: DMatrix<f64>,
    /// `B2`.
    pub b2: DMatrix<f64>,
    /// `K_x` (`m × n`).
    pub k_x: DMatrix<f64>,
    /// `K_z` (`m × q`).
    pub k_z: DMatrix<f64>,
    /// `A_m = A + B1 K_x`.
    pub a_m: DMatrix<f64>,
    /// `B_m = B2 + B1 K_z`.
    pub b_m: DMatrix<f64>,
    /// `P` of `P A_m + A_mᵀ P = −Q`.
    pub p: DMatrix<f64>,
    /// `D(s)`.
    pub filter: FilterRealisation,
    /// `k` per input.
    pub k: Vec<f64>,
    /// `[ω_l, ω_u]`.
    pub omega_bounds: (f64, f64),
    /// `n_p`.
    pub measured_states: usize,
}

/// Points of `[ω_l, ω_u]` (both ends included, evenly spaced) at which the L1 gain is
/// evaluated. A grid, not a bound: `‖G‖_L1` between two points is not checked. (The filter's
/// stability is exact: [`FilterRealisation::imaginary_axis_gains`].)
pub const OMEGA_GRID: usize = 17;

pub(super) fn omega_grid(lo: f64, hi: f64) -> impl Iterator<Item = f64> {
    (0..OMEGA_GRID).map(move |i| lo + (hi - lo) * i as f64 / (OMEGA_GRID - 1) as f64)
}

/// The plant matrices of a config, as far as they are valid (step [`L1Config::plant`]).
struct Plant {
    a: Option<DMatrix<f64>>,
    b1: Option<DMatrix<f64>>,
    b2: Option<DMatrix<f64>>,
    /// States `n` (rows of `a`).
    n: Option<usize>,
    /// Inputs `m` (columns of `b1`).
    m: Option<usize>,
    /// Commands `q` (columns of `b2`).
    q: Option<usize>,
    /// Measured states `n_p`.
    np: Option<usize>,
}

/// The reference model of a valid config and its Lyapunov matrix (step
/// [`L1Config::reference`]).
struct Reference {
    a_m: DMatrix<f64>,
    b_m: DMatrix<f64>,
    p: DMatrix<f64>,
}

impl L1Config {
    /// The design, or every problem found (keys relative to this config). Does not depend on the
    /// controller period (see [`L1Config::validate`]).
    ///
    /// The steps, in order (each records its problems; the later ones check only what the
    /// earlier ones left valid): `plant` (`A`, `B1`, `B2`, the measured states),
    /// `baseline` (`K_x`, `K_z`), `laws` (`Q`, Γ, the `ω` range,
    /// `k`, the projection sets, sub-steps, divergence, window), `filter`
    /// (`D(s)` and the stability of `C(s)` over the `ω` range), then
    /// `reference` (`A_m`, `B_m`, `P`) once all of them passed.
    pub fn design(&self) -> Result<L1Design, Vec<ConfigError>> {
        let mut c = Checks::default();
        let plant = self.plant(&mut c);
        let (k_x, k_z) = self.baseline(&mut c, &plant);
        let (lq, omega_ok) = self.laws(&mut c, plant.n, plant.m);
        let filter = self.filter(&mut c, omega_ok);
        let errors = c.finish();
        if !errors.is_empty() {
            return Err(errors);
        }
        let Plant { a, b1, b2, np, .. } = plant;
        let (Some(a), Some(b1), Some(b2), Some(k_x), Some(k_z), Some(q), Some(filter), Some(np)) =
            (a, b1, b2, k_x, k_z, lq, filter, np)
        else {
            return Err(vec![ConfigError::new("a", "incomplete design")]);
        };
        let Reference { a_m, b_m, p } = Self::reference(&a, &b1, &b2, &k_x, &k_z, &q)?;
        Ok(L1Design {
            a,
            b1,
            b2,
            k_x,
            k_z,
            a_m,
            b_m,
            p,
            filter,
            k: self.k.clone(),
            omega_bounds: (self.omega_lower, self.omega_upper),
            measured_states: np,
        })
    }

    /// Step 1: `A` (square, at most [`crate::math::LYAPUNOV_MAX_DIM`] states), `B1`, `B2`, and
    /// the measured states (the rows of `B1` below them zero).
    fn plant(&self, c: &mut Checks) -> Plant {
        let a = checked_matrix(c, "a", &self.a, (None, None), "states × states");
        let n = a.as_ref().map(DMatrix::nrows);
        if let Some(a) = &a {
            if !a.is_square() {
                c.fail(
                    "a",
                    &format!("must be square, got {}×{}", a.nrows(), a.ncols()),
                );
            } else if a.nrows() > crate::math::LYAPUNOV_MAX_DIM {
                c.fail(
                    "a",
                    &format!("at most {} states", crate::math::LYAPUNOV_MAX_DIM),
                );
            }
        }
        let b1 = checked_matrix(c, "b1", &self.b1, (n, None), "states × inputs");
        let m = b1.as_ref().map(DMatrix::ncols);
        let b2 = checked_matrix(c, "b2", &self.b2, (n, None), "states × commands");
        let q_dim = b2.as_ref().map(DMatrix::ncols);
        let np = self.measured_states.or(n);
        if let (Some(np), Some(n)) = (np, n) {
            if np == 0 || np > n {
                c.fail(
                    "measured_states",
                    &format!("must lie in 1..={n} (the states of a), got {np}"),
                );
            } else if let Some(b1) = &b1 {
                if (np..n).any(|i| b1.row(i).iter().any(|v| *v != 0.0)) {
                    c.fail(
                        "b1",
                        "rows of the controller states (after measured_states) must be zero",
                    );
                }
            }
        }
        Plant {
            a,
            b1,
            b2,
            n,
            m,
            q: q_dim,
            np,
        }
    }

    /// Step 2: the baseline `u_L = K_x x + K_z z_c` — given gains, or `K_x = −K_lqr` of
    /// `(A, B1, Q, R)`; an empty `k_z` is zero.
    fn baseline(
        &self,
        c: &mut Checks,
        plant: &Plant,
    ) -> (Option<DMatrix<f64>>, Option<DMatrix<f64>>) {
        let Plant {
            a,
            b1,
            n,
            m,
            q: q_dim,
            ..
        } = plant;
        let (n, m, q_dim) = (*n, *m, *q_dim);
        let kz_rows = match &self.baseline {
            L1BaselineConfig::Gains { k_z, .. } | L1BaselineConfig::Lqr { k_z, .. } => k_z,
        };
        let k_z = if kz_rows.is_empty() {
            m.zip(q_dim).map(|(m, q)| DMatrix::zeros(m, q))
        } else {
            checked_matrix(c, "baseline.k_z", kz_rows, (m, q_dim), "inputs × commands")
        };
        let k_x = match &self.baseline {
            L1BaselineConfig::Gains { k_x, .. } => {
                checked_matrix(c, "baseline.k_x", k_x, (m, n), "inputs × states")
            }
            L1BaselineConfig::Lqr { q, r, .. } => {
                let qm = checked_matrix(c, "baseline.q", q, (n, n), "states × states");
                let rm = checked_matrix(c, "baseline.r", r, (m, m), "inputs × inputs");
                match (&a, &b1, qm, rm) {
                    (Some(a), Some(b1), Some(qm), Some(rm)) if a.is_square() => {
                        match lqr(a, b1, &qm, &rm) {
                            Ok(k) => Some(-k),
                            Err(e) => {
                                c.fail("baseline", &format!("LQR: {e}"));
                                None
                            }
                        }
                    }
                    _ => None,
                }
            }
        };
        (k_x, k_z)
    }

    /// Step 3: what the adaptive laws need — `Q` of the Lyapunov equation (returned when
    /// valid), Γ, the range `[ω_l, ω_u]` (whether it is valid is returned too), `ω̂(0)`, `k`, the
    /// projection sets, the sub-steps, the regressor bound, the divergence trip and the window.
    fn laws(
        &self,
        c: &mut Checks,
        n: Option<usize>,
        m: Option<usize>,
    ) -> (Option<DMatrix<f64>>, bool) {
        let lq = checked_matrix(c, "lyapunov_q", &self.lyapunov_q, (n, n), "states × states");
        if lq.as_ref().is_some_and(|q| !symmetric_positive_definite(q)) {
            c.fail("lyapunov_q", "must be symmetric positive definite");
        }
        c.positive("gamma", self.gamma);
        let lo_ok = c.finite("omega_lower", self.omega_lower);
        let hi_ok = c.finite("omega_upper", self.omega_upper);
        let omega_ok =
            lo_ok && hi_ok && self.omega_lower > 0.0 && self.omega_upper > self.omega_lower;
        if lo_ok && hi_ok && !omega_ok {
            let key = if self.omega_lower <= 0.0 {
                "omega_lower"
            } else {
                "omega_upper"
            };
            c.fail(
                key,
                &format!(
                    "need 0 < omega_lower < omega_upper, got [{}, {}]",
                    self.omega_lower, self.omega_upper
                ),
            );
        }
        if let Some(m) = m {
            if !self.omega0.is_empty() && self.omega0.len() != m {
                c.fail(
                    "omega0",
                    &format!(
                        "must have one entry per input ({m}), got {}",
                        self.omega0.len()
                    ),
                );
            }
            if self.k.len() != m {
                c.fail(
                    "k",
                    &format!("must have one entry per input ({m}), got {}", self.k.len()),
                );
            }
        }
        if omega_ok {
            let w0 = if self.omega0.is_empty() {
                vec![1.0]
            } else {
                self.omega0.clone()
            };
            for (i, w) in w0.iter().enumerate() {
                if !(w.is_finite() && *w >= self.omega_lower && *w <= self.omega_upper) {
                    c.fail(
                        &format!("omega0[{i}]"),
                        &format!(
                            "{w} (1 when omega0 is empty) must lie within [omega_lower, omega_upper] = [{}, {}]",
                            self.omega_lower, self.omega_upper
                        ),
                    );
                }
            }
        }
        for (i, &k) in self.k.iter().enumerate() {
            c.positive(&format!("k[{i}]"), k);
        }
        let b = &self.bounds;
        c.positive("bounds.theta", b.theta);
        c.positive("bounds.sigma", b.sigma);
        c.positive("bounds.k_x", b.k_x);
        c.positive("bounds.k_z", b.k_z);
        c.positive("bounds.epsilon", b.epsilon);
        if self.substeps == 0 {
            c.fail("substeps", "must be ≥ 1");
        }
        c.positive("regressor_bound", self.regressor_bound);
        self.divergence.check(c);
        check_window(c, self.enable_at_s, self.disable_at_s);
        (lq, omega_ok)
    }

    /// Step 4: the realisation of `D(s)`, and the stability of every `C_i(s)` over
    /// `[ω_l k_i, ω_u k_i]` (checked only when the `ω` range is valid).
    fn filter(&self, c: &mut Checks, omega_ok: bool) -> Option<FilterRealisation> {
        let filter = match &self.filter {
            L1FilterConfig::FirstOrder => realise_filter(&[1.0], &[1.0, 0.0]).ok(),
            L1FilterConfig::TransferFunction { num, den } => match realise_filter(num, den) {
                Ok(f) => Some(f),
                Err((key, reason)) => {
                    c.fail(&key, &reason);
                    None
                }
            },
        };
        // C_i(s) must be stable for every ω in [ω_l, ω_u] (Eq. (20): "strictly proper stable"):
        // exactly, at ω_l k_i and by the imaginary-axis crossings in between
        // ([`FilterRealisation::imaginary_axis_gains`]).
        if let Some(f) = &filter {
            if omega_ok {
                let crossings = f.imaginary_axis_gains();
                'axes: for (i, &k) in self.k.iter().enumerate() {
                    if !(k.is_finite() && k > 0.0) {
                        continue;
                    }
                    let (g_lo, g_hi) = (self.omega_lower * k, self.omega_upper * k);
                    for (w, g) in [(self.omega_lower, g_lo), (self.omega_upper, g_hi)] {
                        let abscissa = spectral_abscissa(&f.closed_loop(g).a);
                        if abscissa.is_nan() || abscissa >= 0.0 {
                            c.fail(
                                "filter",
                                &format!(
                                    "C(s) = ωkD/(1 + ωkD) is unstable for ω = {w}, k[{i}] = {k} (pole real part {abscissa:.4})"
                                ),
                            );
                            break 'axes;
                        }
                    }
                    match &crossings {
                        Ok(list) => {
                            if let Some((g, w)) =
                                list.iter().find(|(g, _)| *g >= g_lo && *g <= g_hi)
                            {
                                c.fail(
                                    "filter",
                                    &format!(
                                        "C(s) = ωkD/(1 + ωkD) has poles at ±{w:.4}j for ω = {:.4} (ωk = {g:.4}), k[{i}] = {k}: it is unstable inside [omega_lower, omega_upper]",
                                        g / k
                                    ),
                                );
                                break 'axes;
                            }
                        }
                        Err(e) => {
                            c.fail("filter", e);
                            break 'axes;
                        }
                    }
                }
            }
        }
        filter
    }

    /// Step 5, on a valid config: the reference model `(A_m, B_m)` with `A_m = A + B1 K_x`
    /// (Hurwitz) and `B_m = B2 + B1 K_z`, and `P` of `P A_m + A_mᵀ P = −Q`.
    fn reference(
        a: &DMatrix<f64>,
        b1: &DMatrix<f64>,
        b2: &DMatrix<f64>,
        k_x: &DMatrix<f64>,
        k_z: &DMatrix<f64>,
        q: &DMatrix<f64>,
    ) -> Result<Reference, Vec<ConfigError>> {
        let mut c = Checks::default();
        let a_m = a + b1 * k_x;
        let abscissa = spectral_abscissa(&a_m);
        if abscissa >= 0.0 {
            c.fail(
                "baseline",
                &format!(
                    "A_m = A + B1 K_x must be Hurwitz (largest eigenvalue real part {abscissa:.6})"
                ),
            );
            return Err(c.finish());
        }
        let p = match solve_lyapunov_p(&a_m, q) {
            Ok(p) => p,
            Err(e) => {
                c.fail("lyapunov_q", &format!("P A_m + A_mᵀ P = −Q: {e}"));
                return Err(c.finish());
            }
        };
        let b_m = b2 + b1 * k_z;
        Ok(Reference { a_m, b_m, p })
    }

    /// Every problem of this config for a controller running every `period_s` seconds (empty
    /// when valid): [`L1Config::design`]'s, the period, and the forward-Euler stability of the law
    /// (module docs; key `gamma`).
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        c.positive("period_s", period_s);
        let design = match self.design() {
            Ok(d) => d,
            Err(mut e) => {
                let mut errors = c.finish();
                errors.append(&mut e);
                return errors;
            }
        };
        if period_s.is_finite() && period_s > 0.0 {
            let h = period_s / self.substeps as f64;
            let gain = self.gamma * self.regressor_bound * self.regressor_bound;
            match euler_spectral_radius(&design, gain, h) {
                Some(rho) if rho < 1.0 => {}
                Some(rho) => c.fail(
                    "gamma",
                    &format!(
                        "forward-Euler law unstable at h = T/substeps = {h} s: spectral radius {rho:.6} ≥ 1 (lower gamma, regressor_bound, or raise substeps)"
                    ),
                ),
                None => c.fail("gamma", "forward-Euler stability could not be evaluated"),
            }
        }
        if let Some(bound) = self.estimate_norm_bound() {
            let max = self.divergence.max_weight_norm;
            if max.is_finite() && max >= bound {
                c.fail(
                    "divergence.max_weight_norm",
                    &format!(
                        "{max} can never trip: projection and clipping keep the estimate norm ≤ {bound:.4} (from bounds, omega_lower/omega_upper and omega0); choose a value below it"
                    ),
                );
            }
        }
        if let Some(l) = self.lipschitz {
            if c.finite("lipschitz", l) && l < 0.0 {
                c.fail("lipschitz", &format!("must be >= 0, got {l}"));
            } else if l.is_finite() {
                match design.l1_condition(l, CHECK_TOLERANCE) {
                    Ok(cond) if cond.holds => {}
                    Ok(cond) => c.fail(
                        "lipschitz",
                        &format!(
                            "the L1-gain condition fails: ‖G‖_L1 (L_g + L_x) = {:.4} · ({l} + {:.4}) = {:.4} ≥ 1, with ‖G‖_L1 the worst over {OMEGA_GRID} points of [omega_lower, omega_upper] and L_x = max(|ω_l − 1|, |ω_u − 1|) ‖K_x‖_L1 (Eq. (23)) (raise k or the filter's bandwidth, or narrow the ω range)",
                            cond.g_norm, cond.l_x, cond.product
                        ),
                    ),
                    Err(e) => c.fail("lipschitz", &format!("‖G‖_L1: {e}")),
                }
            }
        }
        c.finish()
    }

    /// The largest norm the estimates can reach (the quantity the divergence trip watches,
    /// `ω̂ − ω̂(0)` included): every estimate at the edge of its projection set, which the clip
    /// after each Euler step enforces. `None` when the shapes are not known (an invalid `b1`).
    #[must_use]
    pub fn estimate_norm_bound(&self) -> Option<f64> {
        let m = self.b1.first()?.len();
        let q = self.b2.first().map_or(0, Vec::len);
        let (lo, hi) = (self.omega_lower, self.omega_upper);
        let omega: f64 = (0..m)
            .map(|i| {
                let w0 = self.omega0.get(i).copied().unwrap_or(1.0);
                let d = (w0 - lo).abs().max((hi - w0).abs());
                d * d
            })
            .sum();
        let b = &self.bounds;
        let kz = if q > 0 { b.k_z * b.k_z } else { 0.0 };
        let per_input = b.theta * b.theta + b.sigma * b.sigma + b.k_x * b.k_x + kz;
        let total = (omega + m as f64 * per_input).sqrt();
        total.is_finite().then_some(total)
    }
}

/// Spectral radius of the sampled predictor/law loop with a frozen unit regressor and gain
/// `gain = Γ ρ²` at step `h` (module docs), `None` if the eigenvalues cannot be computed.
#[must_use]
pub fn euler_spectral_radius(design: &L1Design, gain: f64, h: f64) -> Option<f64> {
    let (n, m) = design.b1.shape();
    let d = zoh(&design.a_m, &design.b1, h).ok()?;
    let mut mm = DMatrix::zeros(n + m, n + m);
    // ς_{j+1} = ς_j + L x̃_j with L = −h Γρ² B1ᵀ P; x̃_{j+1} = A_d x̃_j + B_d ς_{j+1}.
    let pb = &design.p * &design.b1;
    let l = pb.transpose() * (-h * gain);
    mm.view_mut((0, 0), (n, n)).copy_from(&(&d.ad + &d.bd * &l));
    mm.view_mut((0, n), (n, m)).copy_from(&d.bd);
    mm.view_mut((n, 0), (m, n)).copy_from(&l);
    for i in 0..m {
        mm[(n + i, n + i)] = 1.0;
    }
    spectral_radius(&mm)
}
