//! The adaptive inner-loop library (issue 3, parts 2–7): reference models, baselines, basis
//! functions and the adaptive laws of studies 000, 001 and 003, each a pure step core.
//!
//! Why this module exists: every study flies the same structure — a reference model that says
//! how the aircraft should respond, a fixed baseline that makes the nominal plant do it, and an
//! adaptive augmentation `u_ad = Θᵀ Φ` that cancels the matched uncertainty the baseline does not
//! know about (study 000 Fig. 1, Eqs. (1)–(3), (18)–(24); study 001 Eqs. (83)–(89)). The pieces
//! are written once here and composed by config, so a scenario can fly "baseline alone" and
//! "baseline + law X" on the same plant and compare.
//!
//! What it holds:
//! - [`reference`](mod@reference): the per-axis second-order handling-qualities model of study
//!   000 (Eqs. (20)–(23), [`SecondOrderReferenceModel`]) and a general `ẋ_m = A_m x_m + B_m r`
//!   ([`LinearReferenceModel`]), both discretised exactly (zero-order hold) at the controller rate,
//!   and study 001's sine reference ([`ReferenceConfig`](reference::ReferenceConfig));
//! - [`baseline`]: PI + dynamic inversion with pseudo-inverse allocation (study 000 Eq. (24),
//!   [`PiDynamicInversion`]), LQR with integral action ([`LqrIntegral`]), fixed state feedback
//!   ([`StateFeedback`]);
//! - [`basis`]: the basis vector `Φ` by name — study 000 Eq. (19) and the sigma-pi set of study
//!   001 Eqs. (86)–(88) ([`Basis`]);
//! - [`law`]: MRAC, σ-modification, e-modification and the optimal control modification (study
//!   000 Table 1 and Eq. (10); study 003's Lyapunov function), with the safeguards every law
//!   carries: projection or a norm clip on the weights, disable-on-divergence, and an on/off
//!   window in scenario time ([`AdaptiveLaw`]);
//! - [`inner_loop`]: study 000's architecture assembled (second-order reference + PI/DI +
//!   optional augmentation) as one core ([`InnerLoopController`]);
//! - [`state_loop`]: the full-state loop whose reference model is its baseline's nominal closed
//!   loop, including study 001's slow-actuator matching in vector form ([`StateLoopController`]);
//! - [`scalar`]: study 001's scalar controller — slow-actuator or unmodified command, MRAC or
//!   OCM — in closed form for one state ([`scalar::ScalarController`]);
//! - [`l1`]: study 002's L1 adaptive controller with its L1-gain condition
//!   ([`l1::L1Controller`]);
//! - [`anti_windup`]: study 003's anti-windup MRAC of Karason & Annaswamy
//!   ([`anti_windup::AntiWindupMrac`]).
//!
//! Conventions (all cores): the tracking error is `e = x_m − x`; the adaptive term is
//! **subtracted** from what the baseline demands (`v − u_ad` for dynamic inversion,
//! `u_bl − u_ad` for the others), so the error dynamics are `ė = A_m e + B (Θ − Θ*)ᵀ Φ` for a
//! matched uncertainty `Θ*ᵀ Φ`.
//!
//! **A correction to study 000's Eq. (30).** With `A_m = [[0, I], [−K_i, −K_p]]`, `B = [0; I]`
//! and `Q = 2I` (Eqs. (26)–(28)), the OCM term evaluates to `Bᵀ P A_m⁻¹ B = −K_i⁻²`, not the
//! printed `−K_i⁻¹` (which holds for `Q₁₁ = 2 K_i`, `Q₂₂ = 2I`). So the laws never hard-code it:
//! [`AdaptiveLaw::new`] computes `P` with [`crate::math::solve_lyapunov_p`] and
//! `W = Bᵀ P A_m⁻¹ B` from it, for whatever `A_m`, `B`, `Q` the configuration gives; the test
//! `ocm_term_matches_the_corrected_eq_30` (`tests/adaptive_laws.rs`) checks both cases.
//!
//! Discretisation (stated once, tested in `tests/adaptive_laws.rs`): reference models and the
//! LQR plant model are exact under a zero-order hold; the PI and LQR integrators and the weights
//! are **forward Euler** at the controller period, `Θ_{k+1} = Θ_k + T Θ̇(Θ_k, e_k, Φ_k)`, with
//! the projection (or the norm clip) applied at every step; the command at `t_k` uses `Θ_k`.
//!
//! Design decision: sizes are run-time (`DMatrix`/`DVector`, sized in `new`) and every `step`
//! works in place on preallocated buffers (`gemv`, `copy_from`, loops), so no step allocates
//! (`tests/adaptive_no_alloc.rs` counts). The alternative, const-generic sizes
//! (`SMatrix<f64, N, K>`), was rejected: the basis length is chosen by name in a scenario file,
//! so the sizes are not known at compile time, and every composition would be generic over five
//! dimensions.
//!
//! ```
//! use aeroloop_components::adaptive::{ErrorDynamics, AdaptiveLaw, AdaptiveLawConfig,
//!     LawConfig, GainConfig, WeightBoundConfig, DivergenceConfig};
//! use nalgebra::DMatrix;
//! // Scalar plant, a_m = −5, b = 1, Q = 1, OCM with ν = 0.5 and Γ = 100 on Φ = [x].
//! let config = AdaptiveLawConfig {
//!     law: LawConfig::Ocm { nu: 0.5 },
//!     gamma: GainConfig::Scalar(100.0),
//!     q: vec![vec![1.0]],
//!     bound: WeightBoundConfig::Projection { theta_max: 10.0, epsilon: 0.1 },
//!     divergence: DivergenceConfig { max_weight_norm: 100.0, max_u_ad: 1e3 },
//!     enable_at_s: 0.0,
//!     disable_at_s: None,
//!     theta0: None,
//!     regressor_norm: None,
//! };
//! let model = ErrorDynamics::new(DMatrix::from_element(1, 1, -5.0), DMatrix::from_element(1, 1, 1.0));
//! let mut law = AdaptiveLaw::new(&config, &model, 1, 0.01)?;
//! // W = Bᵀ P A_m⁻¹ B = p b² / a_m with p = 1/10.
//! assert!((law.ocm_term()[(0, 0)] - (0.1 / -5.0)).abs() < 1e-12);
//! let status = law.step(0.0, &[0.2], &[1.0])?;
//! assert!(status.active && !status.diverged);
//! assert_eq!(law.u_ad(), &[0.0]); // Θ₀ = 0: the first command carries no adaptation
//! assert!(law.weights()[(0, 0)] < 0.0); // Θ̇ = −Γ Φ e p b < 0
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod anti_windup;
pub mod baseline;
pub mod basis;
pub mod inner_loop;
pub mod l1;
pub mod law;
pub mod reference;
pub mod scalar;
pub mod state_loop;

pub use baseline::{
    LqrIntegral, LqrIntegralConfig, PiDynamicInversion, PiDynamicInversionConfig, StateFeedback,
    StateFeedbackConfig,
};
pub use basis::{Basis, BasisConfig, BasisInputs, BasisTerm, PlantDimensions, MAX_BASIS_LEN};
pub use inner_loop::{
    AugmentationConfig, InnerLoopConfig, InnerLoopController, InnerLoopInputs, InnerLoopOutput,
};
pub use law::{
    AdaptiveLaw, AdaptiveLawConfig, AdaptiveLawError, AdaptiveStatus, DivergenceConfig,
    ErrorDynamics, ErrorPropagation, GainConfig, LawConfig, WeightBoundConfig,
    EULER_CHECK_REGRESSOR_NORM,
};
pub use reference::{
    LinearReferenceConfig, LinearReferenceModel, LinearReferenceSample, SecondOrderAxisConfig,
    SecondOrderReferenceConfig, SecondOrderReferenceModel, SecondOrderSample,
};
pub use state_loop::{
    SlowActuatorConfig, SlowActuatorLawInput, StateBaselineConfig, StateFeedbackDesignConfig,
    StateLoopConfig, StateLoopController, StateLoopOutput,
};

use crate::config::Checks;
use nalgebra::DMatrix;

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
