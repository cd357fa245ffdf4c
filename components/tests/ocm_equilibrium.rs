//! The optimal control modification's equilibrium against its closed form (issue 14, part 3).
//!
//! One rate axis `ṗ = u + f` with a constant disturbance `f = 0.4`, study 000's PI + dynamic
//! inversion baseline (`K_p = 2ζω = 2.83`, `K_i = ω² = 4`), the adaptive law on the bias alone
//! (`Φ = [1]`). At rest `Θ̇ = 0` forces `BᵀPe = νWᵀu_ad`, and with `ė = 0` this gives
//! `u_ad = f / (1 + ν)`: OCM cancels only `1/(1+ν)` of the disturbance and the baseline's
//! integrator holds the rest — the reason the F-16's bank offset stays at `ν/(1+ν)` of the
//! baseline's (study 000's [B] claim). MRAC (`ν = 0`) cancels it all. Whatever `Γ`.
use aeroloop_components::adaptive::{
    AdaptiveLawConfig, AugmentationConfig, BasisConfig, BasisTerm, DivergenceConfig, GainConfig,
    InnerLoopConfig, InnerLoopController, InnerLoopInputs, LawConfig, PiDynamicInversionConfig,
    SecondOrderAxisConfig, SecondOrderReferenceConfig, WeightBoundConfig,
};

fn config(law: LawConfig, gamma: f64) -> InnerLoopConfig {
    let reference = SecondOrderReferenceConfig {
        axes: vec![SecondOrderAxisConfig {
            omega_rad_s: 2.0,
            zeta: std::f64::consts::FRAC_1_SQRT_2,
            gain: 1.0,
        }],
    };
    InnerLoopConfig {
        slow_surface: None,
        period_s: 0.01,
        baseline: PiDynamicInversionConfig {
            k_p: reference.k_p(),
            k_i: reference.k_i(),
            a11: vec![vec![0.0]],
            a12: None,
            b1: vec![vec![1.0]],
            surface_weights: None,
        },
        reference,
        augmentation: Some(AugmentationConfig {
            law: AdaptiveLawConfig {
                law,
                gamma: GainConfig::Scalar(gamma),
                q: vec![vec![2.0, 0.0], vec![0.0, 2.0]],
                bound: WeightBoundConfig::Projection {
                    theta_max: 20.0,
                    epsilon: 0.1,
                },
                divergence: DivergenceConfig {
                    max_weight_norm: 19.0,
                    max_u_ad: 1000.0,
                },
                enable_at_s: 0.0,
                disable_at_s: None,
                theta0: None,
                regressor_norm: None,
            },
            basis: BasisConfig {
                terms: vec![BasisTerm::Bias],
                dynamic_pressure_ref: None,
            },
        }),
    }
}

/// Flies the axis at rest (no pilot input) against `f` for `seconds`; returns the final `u_ad`.
fn settle(law: LawConfig, gamma: f64, f: f64, seconds: f64) -> f64 {
    let c = config(law, gamma);
    let mut ctl = InnerLoopController::new(&c).expect("a valid loop");
    let dt = c.period_s;
    let mut p = 0.0;
    for k in 0..(seconds / dt) as usize {
        let out = ctl
            .step(
                k as f64 * dt,
                &InnerLoopInputs {
                    delta: &[0.0],
                    x: &[p],
                    z: &[],
                    dynamic_pressure: 0.0,
                    alpha: 0.0,
                    beta: 0.0,
                },
            )
            .expect("lengths");
        assert!(out.command_finite);
        // ṗ = u + f with u held over the frame: exact for the pure integrator.
        p += dt * (ctl.command()[0] + f);
    }
    ctl.u_ad()[0]
}

#[test]
fn at_rest_ocm_cancels_one_over_one_plus_nu_of_a_constant_disturbance() {
    let f = 0.4;
    for (law, nu) in [
        (LawConfig::Mrac, 0.0),
        (LawConfig::Ocm { nu: 0.25 }, 0.25),
        (LawConfig::Ocm { nu: 1.0 }, 1.0),
    ] {
        let want = f / (1.0 + nu);
        // 0.4, 0.32, 0.2 — and the same at two adaptation gains.
        for gamma in [5.0, 50.0] {
            let u_ad = settle(law, gamma, f, 200.0);
            eprintln!("ν = {nu}, Γ = {gamma}: u_ad = {u_ad:.6} (f/(1+ν) = {want})");
            assert!(
                (u_ad - want).abs() < 0.01 * want,
                "ν = {nu}, Γ = {gamma}: u_ad = {u_ad} against f/(1+ν) = {want}",
            );
        }
    }
}
