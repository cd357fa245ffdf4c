//! The scalar controller's config: command law, adaptive law, the law's input gain, where ε
//! comes from; validated once, every problem named by key.
use crate::adaptive::reference::ReferenceConfig;
use crate::config::{Checks, ConfigError};
use serde::{Deserialize, Serialize};

/// Which command law the controller uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandForm {
    /// The singular-perturbation (slow-actuator) command, model matching in slow time:
    /// `u_c = (a/b)(a_m/(ελ) − 1) x + (a b_m/(b ε λ)) r − Θᵀ Φ`, `Φ = [x, r]`.
    SlowActuator,
    /// The standard (fast-actuator) model-matching command:
    /// `u_c = ((a_m − a)/b) x + (b_m/b) r − Θ x`, `Φ = [x]`.
    Unmodified,
}

/// Which adaptive law updates the weights (`e = x_m − x`, `p = −1/(2 a_m)`, `g` per [`LawGain`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AdaptiveLaw {
    /// Model-reference adaptive control: `Θ̇ = −Γ Φ e p g`.
    Mrac,
    /// Optimal control modification: `Θ̇ = −Γ Φ (e p g − ν Φᵀ Θ p g² / a_m)`.
    Ocm,
}

/// The input gain `g` the adaptive law uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
pub enum LawGain {
    /// `g = b₁ = ε λ b / a`: the singular-perturbation form of study 001 (the slow-time input
    /// gain). It scales the effective adaptive gain by about ε relative to `b`.
    #[serde(rename = "b1")]
    B1,
    /// `g = b`: the plant's own input gain (the standard form).
    #[serde(rename = "b")]
    B,
}

/// Parameters of the scalar adaptive controller of study 001.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ScalarControllerConfig {
    /// Nominal plant state coefficient `a` (nonzero for the slow-actuator form and for `b1`).
    pub a: f64,
    /// Nominal plant input coefficient `b` (nonzero).
    pub b: f64,
    /// Reference-model pole `a_m` (< 0).
    pub a_m: f64,
    /// Reference-model input gain `b_m`.
    pub b_m: f64,
    /// The actuator's time-scale separation `ε` as the controller assumes it (> 0).
    pub epsilon: f64,
    /// The actuator's eigenvalue `λ` as the controller assumes it (< 0).
    pub lambda: f64,
    /// Initial reference-model state.
    #[serde(default)]
    pub x_m0: f64,
    /// The reference input.
    #[serde(default)]
    pub reference: ReferenceConfig,
    /// The command law.
    pub command: CommandForm,
    /// The adaptive law.
    pub law: AdaptiveLaw,
    /// Adaptive gain `Γ` (> 0).
    pub gamma: f64,
    /// OCM modification weight `ν` (≥ 0); required by `law = "ocm"`, rejected otherwise.
    #[serde(default)]
    pub nu: Option<f64>,
    /// The input gain of the adaptive law; required, so a scenario always says which form it uses.
    pub law_input_gain: LawGain,
    /// Where the actuator slowness ε comes from: this config's `epsilon` (default), or the
    /// estimator's online estimate ε̂ (`params[0]` of its estimate) once it publishes one, with
    /// `epsilon` as the value until then (study 001's flight application).
    #[serde(default)]
    pub epsilon_source: EpsilonSource,
}

/// Where the controller takes the actuator slowness ε from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EpsilonSource {
    /// The configured `epsilon`, fixed.
    #[default]
    Config,
    /// The estimator's ε̂ when it publishes one.
    Estimator,
}

impl ScalarControllerConfig {
    /// Every problem of this config (empty when valid).
    #[must_use]
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut c = Checks::default();
        let needs_a =
            self.command == CommandForm::SlowActuator || self.law_input_gain == LawGain::B1;
        if needs_a {
            c.finite_and(
                "a",
                self.a,
                self.a != 0.0,
                "must be nonzero for command = \"slow_actuator\" or law_input_gain = \"b1\"",
            );
        } else {
            c.finite("a", self.a);
        }
        c.nonzero("b", self.b);
        c.finite_and(
            "a_m",
            self.a_m,
            self.a_m < 0.0,
            "must be < 0 (the reference model must be stable)",
        );
        c.finite("b_m", self.b_m);
        c.positive("epsilon", self.epsilon);
        c.finite_and(
            "lambda",
            self.lambda,
            self.lambda < 0.0,
            "must be < 0 (u̇ = ελ(u − u_c) is stable only for ελ < 0)",
        );
        c.finite("x_m0", self.x_m0);
        c.nested("reference", self.reference.validate());
        c.positive("gamma", self.gamma);
        match (self.law, self.nu) {
            (AdaptiveLaw::Ocm, Some(nu)) => c.non_negative("nu", nu),
            (AdaptiveLaw::Ocm, None) => c.fail("nu", "is required by law = \"ocm\""),
            (AdaptiveLaw::Mrac, Some(_)) => c.fail("nu", "is only used by law = \"ocm\""),
            (AdaptiveLaw::Mrac, None) => {}
        }
        c.finish()
    }
}
