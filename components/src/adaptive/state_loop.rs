//! A full-state loop: a fixed state-feedback baseline — LQR with integral action (study 002's
//! baseline) or a given gain (study 000 Eq. (36)) — whose own nominal closed loop is the reference
//! model, plus the optional adaptive augmentation of [`super::law`].
//!
//! Why the closed loop is the reference model: the adaptive laws are designed on
//! `ė = A_m e + B (Θ − Θ*)ᵀ Φ`, which holds exactly when `x_m` follows the nominal closed loop
//! the baseline was designed for (the model-matching conditions, study 000 Eqs. (38)–(39)):
//! - state feedback `u = −K x + K_r r`: `A_m = A − B K`, `B_m = B K_r`, `e = x_m − x`;
//! - LQR with integral action on `ξ̇ = r − C x`: the augmented state `[x; ξ]`,
//!   `A_m = A_aug − B_aug K`, `B_m = [0; I]`, `e = x_m − [x; ξ]` with `B = B_aug = [B; 0]`;
//! - study 001's slow-actuator model matching ([`SlowActuatorConfig`]): `A_m`, `B_m` as given,
//!   the law on `B` or on the slow-time `B₁ = A⁻¹ B ε Λ`.
//!
//! Deriving `A_m` from the baseline, rather than configuring it beside the gains, makes the two
//! impossible to disagree. With this, a scenario picks a baseline and a law independently
//! (`[controller] kind = "state_loop"`), which is what issue 3 asks of the baselines that are not
//! study 000's PI + dynamic inversion ([`super::InnerLoopController`] hosts that one).
//!
//! Step order (one controller period `T`, the same as the inner loop's): reference sample at
//! `t_k`; error `e_k`; basis `Φ_k` (with the previous command); `u_ad = Θ_kᵀ Φ_k` and the weight
//! update by forward Euler (checked by [`super::AdaptiveLawConfig::validate_discretisation`]);
//! baseline command with `u_ad` subtracted; the baseline's integrator advances.
use super::baseline::{LqrIntegral, LqrIntegralConfig, StateFeedback, StateFeedbackConfig};
use super::basis::{Basis, BasisInputs, BasisTerm, PlantDimensions};
use super::common::{checked_matrix, checked_square, positive_entries, AdaptiveStatus, Rows};
use super::inner_loop::AugmentationConfig;
use super::law::{AdaptiveLaw, AdaptiveLawError, ErrorDynamics, ErrorPropagation};
use super::reference::{LinearReferenceConfig, LinearReferenceModel};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, spectral_abscissa, LengthMismatch};
use nalgebra::{DMatrix, DVector, DVectorView};
use serde::{Deserialize, Serialize};

/// Fixed state feedback with the design plant it was designed on.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StateFeedbackDesignConfig {
    /// Design plant `A` (`n × n`).
    pub a: Rows,
    /// Design plant `B` (`n × m`).
    pub b: Rows,
    /// The gain `K` (`m × n`): `A − B K` must be Hurwitz.
    pub k: Rows,
    /// The reference gain `K_r` (`m × p`, `p` reference inputs).
    pub k_r: Rows,
}

/// Which input matrix the adaptive law of the slow-actuator loop is designed on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SlowActuatorLawInput {
    /// The plant's `B` (the standard form; what the study-001 deploy scenarios use).
    B,
    /// The slow-time input matrix `B₁ = A⁻¹ B ε Λ` (study 001's singular-perturbation form; with
    /// the configured ε — not available with an estimated ε).
    B1,
}

/// Study 001's slow-actuator (singular-perturbation) model matching for a plant with as many
/// inputs as states, `ẋ = A x + B (u + Θ*ᵀ Φ)`, actuators `u̇ = ε Λ (u − u_c)`.
///
/// With the actuators slow, the plant is quasi-steady, `x ≈ −A⁻¹ B u`, so in slow time
/// `ẋ = A⁻¹ B εΛ B⁻¹ A x + A⁻¹ B εΛ u_c`; matching `ẋ_m = A_m x_m + B_m r` gives
/// `u_c = (εΛ)⁻¹ B⁻¹ A (A_m x + B_m r) − B⁻¹ A x − u_ad` — the vector form of study 001's scalar
/// command `u_c = (a/b)(a_m/(ελ) − 1) x + (a b_m/(b ε λ)) r − Θᵀ Φ`. Only `(εΛ)⁻¹` moves with
/// ε, so an online estimate ε̂ per input changes the command without any matrix work per step.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SlowActuatorConfig {
    /// Nominal plant `A` (`n × n`).
    pub a: Rows,
    /// Nominal plant `B` (`n × n`, invertible).
    pub b: Rows,
    /// Reference model `A_m` (`n × n`, Hurwitz).
    pub a_m: Rows,
    /// Reference model `B_m` (`n × p`).
    pub b_m: Rows,
    /// The actuators' slowness `ε` as the controller assumes it (one per input, > 0): the value
    /// until an estimate arrives, when the node takes ε̂ from its estimator.
    pub epsilon: Vec<f64>,
    /// The actuators' eigenvalues `λ` (one per input, < 0), `Λ = diag(λ)`.
    pub lambda: Vec<f64>,
    /// The input matrix the law is designed on; required, so a scenario always says which.
    pub law_input_gain: SlowActuatorLawInput,
}

/// The baseline, by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StateBaselineConfig {
    /// LQR with integral action on `y = C x` (the gain designed at construction).
    LqrIntegral(LqrIntegralConfig),
    /// A given state-feedback gain.
    StateFeedback(StateFeedbackDesignConfig),
    /// Study 001's slow-actuator model matching.
    SlowActuator(SlowActuatorConfig),
}

/// A full-state loop: baseline and optional augmentation.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct StateLoopConfig {
    /// The baseline.
    pub baseline: StateBaselineConfig,
    /// The adaptive augmentation; absent: the baseline alone.
    #[serde(default)]
    pub augmentation: Option<AugmentationConfig>,
}

/// The designed baseline and its nominal closed loop.
struct Design {
    baseline: Baseline,
    /// `(A_m, B_m)` of the reference model.
    reference: (DMatrix<f64>, DMatrix<f64>),
    /// `B` of the error dynamics (the law's).
    b: DMatrix<f64>,
    /// Where the weight error enters when it is not through `b` (the slow-actuator loop's law on
    /// `B`, flown through `B₁` in slow time): the forward-Euler check's plant input.
    plant_b: Option<DMatrix<f64>>,
    /// Plant states `n`, references `p`, inputs `m`.
    n: usize,
    p: usize,
    m: usize,
}

#[derive(Debug, Clone, PartialEq)]
enum Baseline {
    Lqr(LqrIntegral),
    Feedback(StateFeedback),
    Slow(SlowActuator),
}

/// The slow-actuator command's parts (see [`SlowActuatorConfig`]), with work buffers.
#[derive(Debug, Clone, PartialEq)]
struct SlowActuator {
    /// `K = B⁻¹ A`.
    k: DMatrix<f64>,
    a_m: DMatrix<f64>,
    b_m: DMatrix<f64>,
    lambda: Vec<f64>,
    epsilon: Vec<f64>,
    /// The configured ε, restored by a reset.
    epsilon0: Vec<f64>,
    v: DVector<f64>,
    kv: DVector<f64>,
    kx: DVector<f64>,
}

impl SlowActuator {
    fn step(&mut self, x: &[f64], r: &[f64], u_ad: &[f64], u: &mut [f64]) {
        let xv = DVectorView::from_slice(x, x.len());
        let rv = DVectorView::from_slice(r, r.len());
        self.v.gemv(1.0, &self.a_m, &xv, 0.0);
        self.v.gemv(1.0, &self.b_m, &rv, 1.0);
        self.kv.gemv(1.0, &self.k, &self.v, 0.0);
        self.kx.gemv(1.0, &self.k, &xv, 0.0);
        for (i, ui) in u.iter_mut().enumerate() {
            *ui = self.kv[i] / (self.epsilon[i] * self.lambda[i]) - self.kx[i] - u_ad[i];
        }
    }
}

impl SlowActuatorConfig {
    /// `(baseline, A_m, B_m, B of the law)`, or `None` with the problems recorded.
    #[allow(clippy::type_complexity)] // reason: a private tuple of the designed parts
    fn design(
        &self,
        c: &mut Checks,
    ) -> Option<(
        SlowActuator,
        DMatrix<f64>,
        DMatrix<f64>,
        DMatrix<f64>,
        Option<DMatrix<f64>>,
    )> {
        let a = checked_square(c, "a", &self.a);
        let n = a.as_ref().map(DMatrix::nrows);
        let b = checked_matrix(
            c,
            "b",
            &self.b,
            (n, n),
            "square like a (one input per state)",
        );
        let reference = LinearReferenceConfig {
            a_m: self.a_m.clone(),
            b_m: self.b_m.clone(),
            x_m0: None,
        };
        let reference_errors = reference.validate();
        let reference_ok = reference_errors.is_empty();
        c.nested("", reference_errors);
        // Shapes against the plant only once the model itself is valid (no error twice).
        let (a_m, b_m) = if reference_ok {
            (
                checked_matrix(c, "a_m", &self.a_m, (n, n), "states × states"),
                checked_matrix(c, "b_m", &self.b_m, (n, None), "states × references"),
            )
        } else {
            (None, None)
        };
        let m = n.unwrap_or(0);
        positive_entries(c, "epsilon", &self.epsilon, n);
        if n.is_some() && self.lambda.len() != m {
            c.fail(
                "lambda",
                &format!("must have {m} entries, got {}", self.lambda.len()),
            );
        }
        for (i, l) in self.lambda.iter().enumerate() {
            c.finite_and(
                &format!("lambda[{i}]"),
                *l,
                *l < 0.0,
                "must be < 0 (u̇ = ελ(u − u_c) is stable only for ελ < 0)",
            );
        }
        // The quasi-steady plant x ≈ −A⁻¹ B u the matching rests on exists only for a stable A.
        let a = a.filter(|a| {
            let abscissa = spectral_abscissa(a);
            if abscissa >= 0.0 {
                c.fail(
                    "a",
                    &format!(
                        "must be Hurwitz for the slow-actuator command (it assumes the plant settles, x ≈ −A⁻¹ B u); the largest real part is {abscissa}"
                    ),
                );
            }
            abscissa < 0.0
        });
        // B is inverted: refuse one that is numerically singular, not only exactly.
        let b = b.filter(|b| {
            let sv = b.singular_values();
            let (lo, hi) = (sv.min(), sv.max());
            let ok = hi > 0.0 && lo > 1e-10 * hi;
            if !ok {
                c.fail(
                    "b",
                    &format!(
                        "must be well conditioned (the command inverts it); its singular values span {lo:e}..{hi:e}"
                    ),
                );
            }
            ok
        });
        let (a, b, a_m, b_m) = (a?, b?, a_m?, b_m?);
        // B is factored once: for K = B⁻¹ A here and B⁻¹ B₁ below.
        let b_lu = b.clone().lu();
        let Some(k) = b_lu.solve(&a) else {
            c.fail(
                "b",
                "must be invertible (the command inverts the plant's input matrix)",
            );
            return None;
        };
        if self.epsilon.len() != m || self.lambda.len() != m {
            return None;
        }
        // The slow-time input B₁ = A⁻¹ B ε Λ (A is Hurwitz here, so invertible).
        let Some(mut b1) = a.clone().lu().solve(&b) else {
            c.fail(
                "a",
                "must be invertible for the slow-actuator command (B₁ = A⁻¹ B ε Λ)",
            );
            return None;
        };
        for (j, mut col) in b1.column_iter_mut().enumerate() {
            col *= self.epsilon[j] * self.lambda[j];
        }
        let (law_b, plant_b) = match self.law_input_gain {
            SlowActuatorLawInput::B1 => (b1.clone(), None),
            SlowActuatorLawInput::B => {
                // In slow time the weight error enters through B₁ = B M, M = B⁻¹ B₁, while the
                // law updates on B: V = eᵀ P e + tr(Θ̃ M Θ̃ᵀ)/γ cancels the cross terms of V̇ only
                // when M is symmetric positive definite — always for one input (ελ/a > 0), not
                // in general (issue 14: A = [[−0.5, 2], [−2, −0.5]], B = I is refused here).
                let m_b = b_lu.solve(&b1)?;
                let asym = (&m_b - m_b.transpose()).norm();
                let sym = (&m_b + m_b.transpose()) * 0.5;
                let lowest = sym.symmetric_eigenvalues().min();
                if asym > 1e-9 * m_b.norm().max(f64::MIN_POSITIVE) || lowest <= 0.0 {
                    c.fail(
                        "law_input_gain",
                        &format!(
                            "\"b\" is a Lyapunov design only when B⁻¹ B₁ = B⁻¹ A⁻¹ B ε Λ is symmetric positive definite (always for one input); here its asymmetry is {asym:.3e} and its symmetric part's smallest eigenvalue {lowest:.3e}: design the law on the slow-time input, law_input_gain = \"b1\""
                        ),
                    );
                    return None;
                }
                (b.clone(), Some(b1))
            }
        };
        Some((
            SlowActuator {
                k,
                a_m: a_m.clone(),
                b_m: b_m.clone(),
                lambda: self.lambda.clone(),
                epsilon: self.epsilon.clone(),
                epsilon0: self.epsilon.clone(),
                v: DVector::zeros(m),
                kv: DVector::zeros(m),
                kx: DVector::zeros(m),
            },
            a_m,
            b_m,
            law_b,
            plant_b,
        ))
    }
}

fn rows_of(m: &DMatrix<f64>) -> Rows {
    (0..m.nrows())
        .map(|i| m.row(i).iter().copied().collect())
        .collect()
}

impl StateFeedbackDesignConfig {
    /// `(baseline, A − B K, B K_r, B)`, or `None` with the problems recorded.
    #[allow(clippy::type_complexity)] // reason: a private tuple of the designed parts
    fn design(
        &self,
        c: &mut Checks,
    ) -> Option<(StateFeedback, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>)> {
        let a = checked_square(c, "a", &self.a);
        let n = a.as_ref().map(DMatrix::nrows);
        let b = checked_matrix(c, "b", &self.b, (n, None), "states × inputs");
        let m = b.as_ref().map(DMatrix::ncols);
        let k = checked_matrix(c, "k", &self.k, (m, n), "inputs × states");
        let k_r = checked_matrix(c, "k_r", &self.k_r, (m, None), "inputs × references");
        let (a, b, k, k_r) = (a?, b?, k?, k_r?);
        let a_m = &a - &b * &k;
        let abscissa = spectral_abscissa(&a_m);
        if abscissa >= 0.0 {
            c.fail(
                "k",
                &format!(
                    "does not stabilise the design plant: A − B K has an eigenvalue with real part {abscissa}"
                ),
            );
            return None;
        }
        let feedback = StateFeedback::new(&StateFeedbackConfig {
            k: self.k.clone(),
            k_r: self.k_r.clone(),
        });
        match feedback {
            Ok(f) => {
                let b_m = &b * &k_r;
                Some((f, a_m, b_m, b))
            }
            Err(e) => {
                c.nested("", e.errors);
                None
            }
        }
    }
}

impl StateLoopConfig {
    /// The spectral radius of the Γ·T check validation makes
    /// ([`AdaptiveLawConfig::euler_spectral_radius`] on the designed loop's error dynamics, exact
    /// error propagation, at `‖Φ‖` = `regressor_norm` or its default), and that norm: what
    /// `aeroloop design` shows. `None` without an augmentation or a valid design.
    #[must_use]
    pub fn euler_check(&self, period_s: f64) -> Option<(f64, f64)> {
        let aug = self.augmentation.as_ref()?;
        let mut c = Checks::default();
        let design = self.design(&mut c, period_s)?;
        let phi = aug
            .law
            .regressor_norm
            .unwrap_or(crate::adaptive::EULER_CHECK_REGRESSOR_NORM);
        let rho = aug.law.euler_spectral_radius(
            &design.error_dynamics(),
            period_s,
            phi,
            ErrorPropagation::Exact,
        )?;
        Some((rho, phi))
    }

    /// Every problem of this config for a controller period of `period_s` (empty when valid),
    /// keys dotted from this table: the baseline's (`baseline.q`, `baseline.k`...), a
    /// non-stabilising gain, the basis, `Γ`, `Q`, `Θ₀` fitting the loop, and a `Γ` forward Euler
    /// cannot integrate at `period_s` (`augmentation.law.gamma`).
    #[must_use]
    pub fn validate(&self, period_s: f64) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let _ = self.design(&mut c, period_s);
        c.finish()
    }

    fn design(&self, c: &mut Checks, period_s: f64) -> Option<Design> {
        c.positive("period_s", period_s);
        let mut sub = Checks::default();
        let design = match &self.baseline {
            StateBaselineConfig::LqrIntegral(config) => {
                let errors = config.validate();
                if errors.is_empty() && period_s > 0.0 {
                    match LqrIntegral::new(config, period_s) {
                        Ok(lqr) => {
                            let a_m = lqr.closed_loop();
                            let b = lqr.augmented_input().clone();
                            let (na, m) = b.shape();
                            let p = config.c.len();
                            let n = na - p;
                            let mut b_m = DMatrix::zeros(na, p);
                            for i in 0..p {
                                b_m[(n + i, i)] = 1.0;
                            }
                            Some(Design {
                                baseline: Baseline::Lqr(lqr),
                                reference: (a_m, b_m),
                                b,
                                plant_b: None,
                                n,
                                p,
                                m,
                            })
                        }
                        Err(e) => {
                            sub.nested("", e.errors);
                            None
                        }
                    }
                } else {
                    sub.nested("", errors);
                    None
                }
            }
            StateBaselineConfig::SlowActuator(config) => {
                config
                    .design(&mut sub)
                    .map(|(slow, a_m, b_m, b, plant_b)| Design {
                        n: a_m.nrows(),
                        p: b_m.ncols(),
                        m: b.ncols(),
                        baseline: Baseline::Slow(slow),
                        reference: (a_m, b_m),
                        b,
                        plant_b,
                    })
            }
            StateBaselineConfig::StateFeedback(config) => {
                config.design(&mut sub).map(|(f, a_m, b_m, b)| Design {
                    n: a_m.nrows(),
                    p: b_m.ncols(),
                    m: b.ncols(),
                    baseline: Baseline::Feedback(f),
                    reference: (a_m, b_m),
                    b,
                    plant_b: None,
                })
            }
        };
        c.nested("baseline", sub.finish());
        let design = design?;
        if let Some(aug) = &self.augmentation {
            let dims = design.dimensions();
            let mut basis_errors = aug.basis.validate_for(dims);
            for (i, term) in aug.basis.terms.iter().enumerate() {
                if matches!(
                    term,
                    BasisTerm::SigmaPiState | BasisTerm::SigmaPiAero | BasisTerm::SigmaPiCommands
                ) {
                    basis_errors.push(ConfigError::new(
                        format!("terms[{i}]"),
                        "needs air data (q̄, α, β), which the state loop does not read: use the inner loop's air_data",
                    ));
                }
            }
            if basis_errors.is_empty() {
                let n_basis = aug.basis.len_for(dims);
                let law_errors = aug.law.validate_for(n_basis, design.error_len(), design.m);
                if law_errors.is_empty() && period_s > 0.0 {
                    c.nested(
                        "augmentation.law",
                        aug.law.validate_discretisation(
                            &design.error_dynamics(),
                            period_s,
                            ErrorPropagation::Exact,
                        ),
                    );
                }
                c.nested("augmentation.law", law_errors);
            } else {
                c.nested("augmentation.law", aug.law.validate());
            }
            c.nested("augmentation.basis", basis_errors);
        }
        Some(design)
    }
}

impl Design {
    fn dimensions(&self) -> PlantDimensions {
        PlantDimensions {
            states: self.n,
            other_states: 0,
            commands: self.m,
            references: self.p,
        }
    }

    fn error_len(&self) -> usize {
        self.reference.0.nrows()
    }

    fn error_dynamics(&self) -> ErrorDynamics {
        let d = ErrorDynamics::new(self.reference.0.clone(), self.b.clone());
        match &self.plant_b {
            Some(pb) => d.with_plant_input(pb.clone()),
            None => d,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Augmentation {
    law: AdaptiveLaw,
    basis: Basis,
    phi: Vec<f64>,
}

/// What one step produced (the commands are read with [`StateLoopController::command`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateLoopOutput {
    /// The augmentation's status; `None` without augmentation.
    pub adaptation: Option<AdaptiveStatus>,
    /// Whether every command is finite.
    pub command_finite: bool,
}

/// The full-state loop.
///
/// Call contract:
/// - [`StateLoopController::new`]`(config, T)` validates everything
///   ([`StateLoopConfig::validate`]), designs the baseline, builds the reference model from its
///   closed loop (exact ZOH at `T`) and the law on the matching error dynamics, and preallocates;
///   the model and the integrator are at rest, `Θ = Θ₀`.
/// - [`StateLoopController::step`]`(t, x, r)` for `[t, t + T]` (see the module docs for the
///   order). No allocation, no clock.
/// - [`StateLoopController::reset`] returns to the state after `new`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateLoopController {
    baseline: Baseline,
    reference: LinearReferenceModel,
    augmentation: Option<Augmentation>,
    n: usize,
    p: usize,
    x_m: Vec<f64>,
    e: Vec<f64>,
    zero_u_ad: Vec<f64>,
    u: Vec<f64>,
    u_prev: Vec<f64>,
}

impl StateLoopController {
    /// The loop for a controller period of `period_s`, or every problem of `config`.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key.
    pub fn new(config: &StateLoopConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let mut c = Checks::default();
        let design = config.design(&mut c, period_s);
        into_result(c.finish())?;
        let Some(design) = design else {
            return Err(InvalidConfig {
                errors: vec![ConfigError::new("baseline", "cannot be designed")],
            });
        };
        let (a_m, b_m) = &design.reference;
        let reference = LinearReferenceModel::new(
            &LinearReferenceConfig {
                a_m: rows_of(a_m),
                b_m: rows_of(b_m),
                x_m0: None,
            },
            period_s,
        )
        .map_err(|e| InvalidConfig {
            errors: e.errors.into_iter().map(|x| x.within("baseline")).collect(),
        })?;
        // LQR with integral action: the model is the exact sampled nominal loop (ξ by forward
        // Euler, u held), not the hold of the continuous one, so e = 0 on the nominal plant.
        let reference = match &design.baseline {
            Baseline::Lqr(lqr) => lqr
                .sampled_closed_loop()
                .and_then(|(ad, bd)| reference.with_sampled_map(ad, bd))
                .ok_or_else(|| InvalidConfig {
                    errors: vec![ConfigError::new(
                        "baseline",
                        "the sampled nominal loop cannot be formed (the plant does not discretise)",
                    )],
                })?,
            _ => reference,
        };
        let augmentation = match &config.augmentation {
            None => None,
            Some(aug) => {
                let basis =
                    Basis::new(&aug.basis, design.dimensions()).map_err(|e| InvalidConfig {
                        errors: e
                            .errors
                            .into_iter()
                            .map(|x| x.within("augmentation.basis"))
                            .collect(),
                    })?;
                let law =
                    AdaptiveLaw::new(&aug.law, &design.error_dynamics(), basis.len(), period_s)
                        .map_err(|e| match e {
                            AdaptiveLawError::Config(c) => InvalidConfig {
                                errors: c
                                    .errors
                                    .into_iter()
                                    .map(|x| x.within("augmentation.law"))
                                    .collect(),
                            },
                            other => InvalidConfig {
                                errors: vec![ConfigError::new(
                                    "augmentation.law",
                                    other.to_string(),
                                )],
                            },
                        })?;
                Some(Augmentation {
                    phi: vec![0.0; basis.len()],
                    law,
                    basis,
                })
            }
        };
        let ne = design.error_len();
        Ok(StateLoopController {
            baseline: design.baseline,
            reference,
            augmentation,
            n: design.n,
            p: design.p,
            x_m: vec![0.0; ne],
            e: vec![0.0; ne],
            zero_u_ad: vec![0.0; design.m],
            u: vec![0.0; design.m],
            u_prev: vec![0.0; design.m],
        })
    }

    /// The number of plant states `n` the loop measures.
    #[must_use]
    pub fn states(&self) -> usize {
        self.n
    }

    /// The number of reference inputs `p`.
    #[must_use]
    pub fn references(&self) -> usize {
        self.p
    }

    /// The number of commands `m`.
    #[must_use]
    pub fn inputs(&self) -> usize {
        self.u.len()
    }

    /// One step (see the call contract). No allocation.
    ///
    /// # Errors
    /// [`LengthMismatch`] on a signal of the wrong length, checked before anything changes.
    pub fn step(
        &mut self,
        t: f64,
        x: &[f64],
        r: &[f64],
    ) -> Result<StateLoopOutput, LengthMismatch> {
        check_len("x", self.n, x.len())?;
        check_len("r", self.p, r.len())?;
        let sample = self.reference.step(r)?;
        self.x_m.copy_from_slice(sample.state);
        // The plant side of the error: x, then (LQR) the integrator state ξ at t_k.
        for (e, (xm, xi)) in self.e.iter_mut().zip(self.x_m.iter().zip(x)) {
            *e = xm - xi;
        }
        if let Baseline::Lqr(lqr) = &self.baseline {
            for (e, (xm, xi)) in self.e[self.n..]
                .iter_mut()
                .zip(self.x_m[self.n..].iter().zip(lqr.integral()))
            {
                *e = xm - xi;
            }
        }
        let mut adaptation = None;
        if let Some(aug) = &mut self.augmentation {
            let inputs = BasisInputs {
                x,
                z: &[],
                u: &self.u_prev,
                r,
                dynamic_pressure: 1.0,
                alpha: 0.0,
                beta: 0.0,
            };
            aug.basis.evaluate(&inputs, &mut aug.phi)?;
            adaptation = Some(aug.law.step(t, &self.e, &aug.phi)?);
        }
        let u_ad = match &self.augmentation {
            Some(aug) => aug.law.u_ad(),
            None => &self.zero_u_ad,
        };
        match &mut self.baseline {
            Baseline::Lqr(lqr) => lqr.step(x, r, u_ad, &mut self.u)?,
            Baseline::Feedback(f) => f.step(x, r, u_ad, &mut self.u)?,
            Baseline::Slow(slow) => slow.step(x, r, u_ad, &mut self.u),
        }
        self.u_prev.copy_from_slice(&self.u);
        Ok(StateLoopOutput {
            adaptation,
            command_finite: self.u.iter().all(|v| v.is_finite()),
        })
    }

    /// Sets the slowness the slow-actuator command assumes for input `input` (an online
    /// estimate ε̂); ignored by the other baselines, for an input that does not exist, and for a
    /// value that is not finite and > 0 (the last good one stays). Returns whether it was taken.
    pub fn set_epsilon(&mut self, input: usize, epsilon: f64) -> bool {
        match &mut self.baseline {
            Baseline::Slow(slow) if epsilon.is_finite() && epsilon > 0.0 => {
                match slow.epsilon.get_mut(input) {
                    Some(e) => {
                        *e = epsilon;
                        true
                    }
                    None => false,
                }
            }
            _ => false,
        }
    }

    /// The slowness the slow-actuator command uses for `input` (`None` for other baselines).
    #[must_use]
    pub fn epsilon(&self, input: usize) -> Option<f64> {
        match &self.baseline {
            Baseline::Slow(slow) => slow.epsilon.get(input).copied(),
            _ => None,
        }
    }

    /// The commands of the last step.
    #[must_use]
    pub fn command(&self) -> &[f64] {
        &self.u
    }

    /// The reference state `x_m` of the last step (`[x_m; ξ_m]` for LQR with integral action).
    #[must_use]
    pub fn reference_state(&self) -> &[f64] {
        &self.x_m
    }

    /// The error `e = x_m − x` (with `ξ_m − ξ` appended for LQR) of the last step.
    #[must_use]
    pub fn error(&self) -> &[f64] {
        &self.e
    }

    /// `u_ad` of the last step (zeros without augmentation).
    #[must_use]
    pub fn u_ad(&self) -> &[f64] {
        match &self.augmentation {
            Some(aug) => aug.law.u_ad(),
            None => &self.zero_u_ad,
        }
    }

    /// The adaptive law, when configured.
    #[must_use]
    pub fn law(&self) -> Option<&AdaptiveLaw> {
        self.law_ref()
    }

    /// The reference model (for the LQR baseline, its nominal closed loop).
    #[must_use]
    pub fn reference(&self) -> &LinearReferenceModel {
        &self.reference
    }

    /// The baseline's gain and its kind: the LQR's `K = [K_x K_ξ]`, the fixed `K`, or the
    /// slow-actuator form's `K = B⁻¹ A`.
    #[must_use]
    pub fn baseline_gain(&self) -> (&'static str, &DMatrix<f64>) {
        match &self.baseline {
            Baseline::Lqr(l) => ("lqr_integral", l.gain()),
            Baseline::Feedback(f) => ("state_feedback", f.gain()),
            Baseline::Slow(s) => ("slow_actuator", &s.k),
        }
    }

    fn law_ref(&self) -> Option<&AdaptiveLaw> {
        self.augmentation.as_ref().map(|a| &a.law)
    }

    /// What the adaptive law has learned ([`AdaptiveLaw::save`]); `None` without an
    /// augmentation (nothing is learned) or when `out` is too short. The reference model and
    /// the baseline's integrators are not part of it: a successor starts them as any start does,
    /// from the measurements it then has, which a state saved frames before would contradict.
    pub fn save_state(&self, out: &mut [f64]) -> Option<usize> {
        self.augmentation.as_ref()?.law.save(out)
    }

    /// Takes up what [`Self::save_state`] wrote ([`AdaptiveLaw::restore`]); whether it did.
    pub fn warm_start(&mut self, state: &[f64]) -> bool {
        self.augmentation
            .as_mut()
            .is_some_and(|aug| aug.law.restore(state))
    }

    /// Adaptation off for good: the baseline alone flies (the backup law of a restarted
    /// controller); without an augmentation it already does.
    pub fn switch_off_adaptation(&mut self) {
        if let Some(aug) = &mut self.augmentation {
            aug.law.switch_off();
        }
    }

    /// Back to the state after `new`.
    pub fn reset(&mut self) {
        self.reference.reset();
        match &mut self.baseline {
            Baseline::Lqr(lqr) => lqr.reset(),
            Baseline::Slow(slow) => slow.epsilon.copy_from_slice(&slow.epsilon0),
            Baseline::Feedback(_) => {}
        }
        if let Some(aug) = &mut self.augmentation {
            aug.law.reset();
        }
        self.u.fill(0.0);
        self.u_prev.fill(0.0);
    }
}
