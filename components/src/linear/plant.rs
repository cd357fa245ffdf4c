//! The linear plant's step core: RK4 over fixed-capacity, zero-padded matrices.
use super::config::{resolved_names, BasisIndex, LinearPlantConfig, Rows, MAX_BASIS};
use crate::config::{into_result, InvalidConfig};
use crate::math::{check_len, LengthMismatch};
use aeroloop_schemas::{MAX_STATES, MAX_SURFACES};
use nalgebra::{DMatrix, SMatrix, SVector};

type StateVec = SVector<f64, MAX_STATES>;
type InputVec = SVector<f64, MAX_SURFACES>;
type BasisVec = SVector<f64, MAX_BASIS>;
type MatA = SMatrix<f64, MAX_STATES, MAX_STATES>;
type MatB = SMatrix<f64, MAX_STATES, MAX_SURFACES>;

/// The matrices in force from `t_from` on.
#[derive(Debug, Clone, PartialEq)]
struct Phase {
    t_from: f64,
    a: MatA,
    b: MatB,
}

/// A linear plant `ẋ = A(t) x + B(t) (u + Θ*ᵀ Φ(x)) + B_u Θ_uᵀ Φ(x)`, `y = C x + D u`, with
/// `A(t)`, `B(t)` piecewise constant as scheduled by [`LinearPlantConfig::changes`] (the
/// plant of study 001, `ẋ = A x + B [u + Θ*ᵀ Φ(x)]`, with study 000's "[A]"/"[B]" matrix failures).
///
/// Call contract:
/// - [`LinearPlant::new`] validates the config (every problem, keyed) and starts at `x0`.
///   All storage is fixed-capacity (`MAX_STATES`/`MAX_SURFACES`, zero-padded) and the schedule
///   of matrices is built here, so no later call allocates.
/// - [`LinearPlant::step`]`(t, dt, u)` integrates over `[t, t + dt]` with `u` held (zero-order
///   hold) by classical RK4 and returns `x(t + dt)`. A scheduled change at `t_c` is in force for
///   every time `≥ t_c`: a step that straddles `t_c` is split there (RK4 on `[t, t_c]` with the old
///   matrices, then on `[t_c, t + dt]` with the new), so a change acts at its time, not at the next
///   frame. Any `dt ≥ 0` works; time is a value, the caller keeps it consistent from call to
///   call. No allocation, no clock.
/// - [`LinearPlant::output`]`(u)` is `y = C x + D u` at the current state.
/// - [`LinearPlant::reset`] returns to `x0`; the schedule is a function of `t`, so nothing else
///   needs resetting.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearPlant {
    n: usize,
    m: usize,
    p: usize,
    phases: Vec<Phase>,
    c: MatA,
    d: MatB,
    basis: [BasisIndex; MAX_BASIS],
    n_basis: usize,
    /// `Θ*ᵀ`, `m × len(Φ)`.
    theta_t: SMatrix<f64, MAX_SURFACES, MAX_BASIS>,
    /// `B_u Θ_uᵀ`, `n × len(Φ)`.
    unmatched: SMatrix<f64, MAX_STATES, MAX_BASIS>,
    x0: StateVec,
    x: StateVec,
    state_names: Vec<String>,
    input_names: Vec<String>,
    output_names: Vec<String>,
    basis_names: Vec<String>,
}

/// Copies `rows` into the top-left corner of a zero matrix (the config is validated).
fn fill<const R: usize, const C: usize>(rows: &Rows) -> SMatrix<f64, R, C> {
    let mut m = SMatrix::<f64, R, C>::zeros();
    for (i, row) in rows.iter().enumerate().take(R) {
        for (j, v) in row.iter().enumerate().take(C) {
            m[(i, j)] = *v;
        }
    }
    m
}

impl LinearPlant {
    /// A plant at `x0`, or every problem of `config`.
    pub fn new(config: &LinearPlantConfig) -> Result<Self, InvalidConfig> {
        into_result(config.validate())?;
        let (n, m, p) = (config.n_states(), config.n_inputs(), config.n_outputs());
        let mut a: MatA = fill(&config.a);
        let mut b: MatB = fill(&config.b);
        let mut phases = vec![Phase {
            t_from: f64::NEG_INFINITY,
            a,
            b,
        }];
        let mut order: Vec<usize> = (0..config.changes.len()).collect();
        order.sort_by(|&i, &j| config.changes[i].t.total_cmp(&config.changes[j].t));
        for ch in order.into_iter().map(|i| &config.changes[i]) {
            a += fill::<MAX_STATES, MAX_STATES>(&ch.delta_a);
            for (j, k) in ch.b_scale.iter().enumerate() {
                b.column_mut(j).scale_mut(*k);
            }
            b += fill::<MAX_STATES, MAX_SURFACES>(&ch.delta_b);
            phases.push(Phase { t_from: ch.t, a, b });
        }
        let indices = config.basis_indices();
        let mut basis = [None; MAX_BASIS];
        for (slot, index) in basis.iter_mut().zip(&indices) {
            *slot = *index;
        }
        let theta_star: SMatrix<f64, MAX_BASIS, MAX_SURFACES> = fill(&config.theta_star);
        let unmatched = match &config.unmatched {
            Some(u) => {
                let b_u: SMatrix<f64, MAX_STATES, MAX_STATES> = fill(&u.b_u);
                let theta_u: SMatrix<f64, MAX_BASIS, MAX_STATES> = fill(&u.theta_u);
                b_u * theta_u.transpose()
            }
            None => SMatrix::zeros(),
        };
        let mut x0 = StateVec::zeros();
        for (i, v) in config.x0.iter().enumerate() {
            x0[i] = *v;
        }
        Ok(LinearPlant {
            n,
            m,
            p,
            phases,
            c: fill(&config.c),
            d: fill(&config.d),
            basis,
            n_basis: indices.len(),
            theta_t: theta_star.transpose(),
            unmatched,
            x0,
            x: x0,
            state_names: config.state_names(),
            input_names: resolved_names(&config.inputs, "input", m),
            output_names: resolved_names(&config.outputs, "output", p),
            basis_names: config.basis_names(),
        })
    }

    /// Number of states `n`.
    #[must_use]
    pub fn n_states(&self) -> usize {
        self.n
    }

    /// Number of inputs `m`.
    #[must_use]
    pub fn n_inputs(&self) -> usize {
        self.m
    }

    /// Number of outputs `p`.
    #[must_use]
    pub fn n_outputs(&self) -> usize {
        self.p
    }

    /// The names of the states, in order.
    #[must_use]
    pub fn state_names(&self) -> &[String] {
        &self.state_names
    }

    /// The names of the inputs, in order.
    #[must_use]
    pub fn input_names(&self) -> &[String] {
        &self.input_names
    }

    /// The names of the outputs, in order (what a sensor's `source` refers to).
    #[must_use]
    pub fn output_names(&self) -> &[String] {
        &self.output_names
    }

    /// The names of the basis terms of `Φ(x)`, in order.
    #[must_use]
    pub fn basis_names(&self) -> &[String] {
        &self.basis_names
    }

    /// The current state, `n` entries.
    #[must_use]
    pub fn state(&self) -> &[f64] {
        &self.x.as_slice()[..self.n]
    }

    /// Sets the state (e.g. to start a test from a given point).
    pub fn set_state(&mut self, x: &[f64]) -> Result<(), LengthMismatch> {
        check_len("x", self.n, x.len())?;
        self.x.as_mut_slice()[..self.n].copy_from_slice(x);
        Ok(())
    }

    /// Back to `x0`.
    pub fn reset(&mut self) {
        self.x = self.x0;
    }

    /// `A` in force at time `t` (configuration-time helper: allocates).
    #[must_use]
    pub fn a_at(&self, t: f64) -> DMatrix<f64> {
        let a = &self.phase_at(t).a;
        DMatrix::from_fn(self.n, self.n, |i, j| a[(i, j)])
    }

    /// `B` in force at time `t` (configuration-time helper: allocates).
    #[must_use]
    pub fn b_at(&self, t: f64) -> DMatrix<f64> {
        let b = &self.phase_at(t).b;
        DMatrix::from_fn(self.n, self.m, |i, j| b[(i, j)])
    }

    /// The basis `Φ(x)` into `phi` (`len(Φ)` entries).
    pub fn basis(&self, x: &[f64], phi: &mut [f64]) -> Result<(), LengthMismatch> {
        check_len("x", self.n, x.len())?;
        check_len("phi", self.n_basis, phi.len())?;
        let phi_v = self.phi(&pad(x));
        phi.copy_from_slice(&phi_v.as_slice()[..self.n_basis]);
        Ok(())
    }

    /// `ẋ` at state `x`, input `u` and time `t` (the right-hand side RK4 integrates).
    pub fn derivative(
        &self,
        x: &[f64],
        u: &[f64],
        t: f64,
        xdot: &mut [f64],
    ) -> Result<(), LengthMismatch> {
        check_len("x", self.n, x.len())?;
        check_len("u", self.m, u.len())?;
        check_len("xdot", self.n, xdot.len())?;
        let f = self.f(self.phase_at(t), &pad(x), &pad(u));
        xdot.copy_from_slice(&f.as_slice()[..self.n]);
        Ok(())
    }

    /// Integrates over `[t, t + dt]` with `u` held and returns `x(t + dt)`.
    pub fn step(&mut self, t: f64, dt: f64, u: &[f64]) -> Result<&[f64], LengthMismatch> {
        check_len("u", self.m, u.len())?;
        let u: InputVec = pad(u);
        let t_end = t + dt;
        let mut t0 = t;
        let mut k = self.phase_index(t);
        // Split at every change strictly inside (t, t + dt).
        while k + 1 < self.phases.len() && self.phases[k + 1].t_from < t_end {
            let t_c = self.phases[k + 1].t_from;
            self.x = self.rk4(&self.phases[k], &self.x, &u, t_c - t0);
            t0 = t_c;
            k += 1;
        }
        self.x = self.rk4(&self.phases[k], &self.x, &u, t_end - t0);
        Ok(self.state())
    }

    /// `y = C x + D u` at the current state, into `y` (`p` entries).
    pub fn output(&self, u: &[f64], y: &mut [f64]) -> Result<(), LengthMismatch> {
        check_len("u", self.m, u.len())?;
        check_len("y", self.p, y.len())?;
        let out = self.c * self.x + self.d * pad::<MAX_SURFACES>(u);
        y.copy_from_slice(&out.as_slice()[..self.p]);
        Ok(())
    }

    fn phase_index(&self, t: f64) -> usize {
        // Phases are sorted by `t_from`; the first has −∞.
        self.phases
            .partition_point(|ph| ph.t_from <= t)
            .saturating_sub(1)
    }

    fn phase_at(&self, t: f64) -> &Phase {
        &self.phases[self.phase_index(t)]
    }

    fn phi(&self, x: &StateVec) -> BasisVec {
        let mut phi = BasisVec::zeros();
        for (slot, index) in phi.iter_mut().zip(&self.basis[..self.n_basis]) {
            *slot = index.map_or(1.0, |i| x[i]);
        }
        phi
    }

    fn f(&self, ph: &Phase, x: &StateVec, u: &InputVec) -> StateVec {
        let phi = self.phi(x);
        ph.a * x + ph.b * (u + self.theta_t * phi) + self.unmatched * phi
    }

    fn rk4(&self, ph: &Phase, x: &StateVec, u: &InputVec, h: f64) -> StateVec {
        if h == 0.0 {
            return *x;
        }
        let k1 = self.f(ph, x, u);
        let k2 = self.f(ph, &(x + k1 * (0.5 * h)), u);
        let k3 = self.f(ph, &(x + k2 * (0.5 * h)), u);
        let k4 = self.f(ph, &(x + k3 * h), u);
        x + (k1 + (k2 + k3) * 2.0 + k4) * (h / 6.0)
    }
}

/// `v` zero-padded to capacity `N` (callers have checked `v.len() ≤ N`).
fn pad<const N: usize>(v: &[f64]) -> SVector<f64, N> {
    let mut out = SVector::<f64, N>::zeros();
    for (o, x) in out.iter_mut().zip(v) {
        *o = *x;
    }
    out
}
