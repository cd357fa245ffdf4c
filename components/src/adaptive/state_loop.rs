//! A full-state loop: a fixed state-feedback baseline — LQR with integral action (study 002's
//! baseline) or a given gain (study 000 Eq. (36)) — whose own nominal closed loop is the reference
//! model, plus the optional adaptive augmentation of [`super::law`].
//!
//! Why the closed loop is the reference model: the adaptive laws are designed on
//! `ė = A_m e + B (Θ − Θ*)ᵀ Φ`, which holds exactly when `x_m` follows the nominal closed loop
//! the baseline was designed for (the model-matching conditions, study 000 Eqs. (38)–(39)):
//! - state feedback `u = −K x + K_r r`: `A_m = A − B K`, `B_m = B K_r`, `e = x_m − x`;
//! - LQR with integral action on `ξ̇ = r − C x`: the augmented state `[x; ξ]`,
//!   `A_m = A_aug − B_aug K`, `B_m = [0; I]`, `e = x_m − [x; ξ]` with `B = B_aug = [B; 0]`.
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
use super::basis::{Basis, BasisInputs, PlantDimensions};
use super::inner_loop::AugmentationConfig;
use super::law::{AdaptiveLaw, AdaptiveLawError, AdaptiveStatus, ErrorDynamics};
use super::reference::{LinearReferenceConfig, LinearReferenceModel};
use super::{checked_matrix, Rows};
use crate::config::{into_result, Checks, ConfigError, InvalidConfig};
use crate::math::{check_len, spectral_abscissa, LengthMismatch};
use nalgebra::DMatrix;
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

/// The baseline, by `kind`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StateBaselineConfig {
    /// LQR with integral action on `y = C x` (the gain designed at construction).
    LqrIntegral(LqrIntegralConfig),
    /// A given state-feedback gain.
    StateFeedback(StateFeedbackDesignConfig),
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
    /// `B` of the error dynamics.
    b: DMatrix<f64>,
    /// Plant states `n`, references `p`, inputs `m`.
    n: usize,
    p: usize,
    m: usize,
}

#[derive(Debug, Clone, PartialEq)]
enum Baseline {
    Lqr(LqrIntegral),
    Feedback(StateFeedback),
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
        let a = checked_matrix(c, "a", &self.a, (None, None), "square");
        let a = a.filter(|a| {
            if !a.is_square() {
                c.fail(
                    "a",
                    &format!("must be square, got {}×{}", a.nrows(), a.ncols()),
                );
            }
            a.is_square()
        });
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
            StateBaselineConfig::StateFeedback(config) => {
                config.design(&mut sub).map(|(f, a_m, b_m, b)| Design {
                    n: a_m.nrows(),
                    p: b_m.ncols(),
                    m: b.ncols(),
                    baseline: Baseline::Feedback(f),
                    reference: (a_m, b_m),
                    b,
                })
            }
        };
        c.nested("baseline", sub.finish());
        let design = design?;
        if let Some(aug) = &self.augmentation {
            let dims = design.dimensions();
            let basis_errors = aug.basis.validate_for(dims);
            if basis_errors.is_empty() {
                let n_basis = aug.basis.len_for(dims);
                let law_errors = aug.law.validate_for(n_basis, design.error_len(), design.m);
                if law_errors.is_empty() && period_s > 0.0 {
                    c.nested(
                        "augmentation.law",
                        aug.law
                            .validate_discretisation(&design.error_dynamics(), period_s),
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
        ErrorDynamics::new(self.reference.0.clone(), self.b.clone())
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
        }
        self.u_prev.copy_from_slice(&self.u);
        Ok(StateLoopOutput {
            adaptation,
            command_finite: self.u.iter().all(|v| v.is_finite()),
        })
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
        self.augmentation.as_ref().map(|a| &a.law)
    }

    /// Back to the state after `new`.
    pub fn reset(&mut self) {
        self.reference.reset();
        if let Baseline::Lqr(lqr) = &mut self.baseline {
            lqr.reset();
        }
        if let Some(aug) = &mut self.augmentation {
            aug.law.reset();
        }
        self.u.fill(0.0);
        self.u_prev.fill(0.0);
    }
}
