//! One step of a 3-axis inner loop (PI + dynamic inversion + OCM, 31 basis functions) allocates
//! nothing: a counting global allocator (per thread) proves it, for a scalar and a full `Γ`.
//! Construction may allocate; only steps are counted. The time per step is measured by
//! `cargo bench --bench step_cores`.
use aeroloop_components::adaptive::{
    AdaptiveLawConfig, AugmentationConfig, BasisConfig, BasisTerm, DivergenceConfig, GainConfig,
    InnerLoopConfig, InnerLoopController, InnerLoopInputs, LawConfig, PiDynamicInversionConfig,
    SecondOrderAxisConfig, SecondOrderReferenceConfig, SlowSurfaceConfig, WeightBoundConfig,
};
use std::hint::black_box;

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

/// Study 000's F-18 layout: x = [p q r], z = [Δφ Δα Δβ ΔV Δh Δθ], u = [δa δe δr]; the basis of
/// Eq. (19) plus the sigma-pi state products of study 001 Eq. (86):
/// 3 + 9 + 6 + 3 + 1 + 9 = 31 functions, Θ is 31 × 3.
fn config(gamma: GainConfig) -> InnerLoopConfig {
    let reference = SecondOrderReferenceConfig {
        axes: [2.0, 1.5, 1.0]
            .iter()
            .map(|&w| SecondOrderAxisConfig {
                omega_rad_s: w,
                zeta: std::f64::consts::FRAC_1_SQRT_2,
                gain: 1.0,
            })
            .collect(),
    };
    let mut q = vec![vec![0.0; 6]; 6];
    for (i, row) in q.iter_mut().enumerate() {
        row[i] = 2.0;
    }
    InnerLoopConfig {
        slow_surface: None,
        period_s: 0.01,
        baseline: PiDynamicInversionConfig {
            k_p: reference.k_p(),
            k_i: reference.k_i(),
            a11: vec![
                vec![-2.0, 0.1, 0.3],
                vec![0.05, -1.2, 0.0],
                vec![-0.2, 0.0, -0.6],
            ],
            a12: Some(vec![
                vec![0.0, 0.0, -4.0, 0.01, 0.0, 0.0],
                vec![0.0, -3.0, 0.0, 0.02, 0.0, 0.0],
                vec![0.0, 0.0, 2.0, 0.0, 0.0, 0.0],
            ]),
            b1: vec![
                vec![8.0, 0.5, 0.3],
                vec![-0.4, -6.0, 0.0],
                vec![0.2, 0.1, -3.0],
            ],
            surface_weights: None,
        },
        reference,
        augmentation: Some(AugmentationConfig {
            law: AdaptiveLawConfig {
                law: LawConfig::Ocm { nu: 1.0 },
                // The projection with the scalar Γ; a full Γ only with the clip (the projection
                // refuses a non-scalar Γ).
                bound: if gamma.is_uniform() {
                    WeightBoundConfig::Projection {
                        theta_max: 10.0,
                        epsilon: 0.1,
                    }
                } else {
                    WeightBoundConfig::NormClip { max_norm: 10.0 }
                },
                gamma,
                q,
                divergence: DivergenceConfig {
                    max_weight_norm: 9.0,
                    max_u_ad: 1e3,
                },
                enable_at_s: 0.0,
                disable_at_s: None,
                theta0: None,
                regressor_norm: None,
            },
            basis: BasisConfig {
                terms: vec![
                    BasisTerm::State,
                    BasisTerm::RateProducts,
                    BasisTerm::OtherStates,
                    BasisTerm::Commands,
                    BasisTerm::Bias,
                    BasisTerm::SigmaPiState,
                ],
                dynamic_pressure_ref: Some(1e4),
            },
        }),
    }
}

fn full_gamma(n: usize) -> GainConfig {
    // Symmetric, diagonally dominant: positive definite.
    GainConfig::Matrix(
        (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| {
                        if i == j {
                            10.0
                        } else {
                            0.1 / (1.0 + (i + j) as f64)
                        }
                    })
                    .collect()
            })
            .collect(),
    )
}

/// Steps `n` times with varying signals; returns the last command's sum (kept alive).
fn run(ctl: &mut InnerLoopController, start: usize, n: usize) -> f64 {
    let mut acc = 0.0;
    for k in start..start + n {
        let t = k as f64 * 0.01;
        let s = (0.7 * t).sin();
        let delta = [0.2 * s, -0.1 * s, 0.05];
        let x = [0.01 * s, 0.02 * (1.3 * t).cos(), -0.01 * s];
        let z = [0.01, 0.05 + 0.01 * s, 0.0, 1.0, 0.0, 0.02];
        let out = ctl
            .step(
                t,
                &InnerLoopInputs {
                    delta: &delta,
                    x: &x,
                    z: &z,
                    dynamic_pressure: 9000.0 + 100.0 * s,
                    alpha: 0.05 + 0.01 * s,
                    beta: 0.01 * s,
                },
            )
            .expect("lengths");
        acc += black_box(out.command_finite as u8 as f64) + ctl.command().iter().sum::<f64>();
    }
    acc
}

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

#[test]
fn an_inner_loop_step_with_31_basis_functions_does_not_allocate() {
    for (name, gamma) in [
        ("scalar Γ", GainConfig::Scalar(50.0)),
        ("full 31×31 Γ", full_gamma(31)),
    ] {
        let mut ctl = InnerLoopController::new(&config(gamma)).expect("valid");
        assert_eq!(ctl.basis_len(), 31);
        let _ = run(&mut ctl, 0, 10); // warm up
        let n = allocations_in(|| {
            let _ = black_box(run(&mut ctl, 10, 1000));
        });
        assert_eq!(n, 0, "{name}: {n} allocations in 1000 steps");
        let weights = ctl.law().expect("augmented").weights().norm();
        assert!(weights > 0.0 && weights.is_finite());
    }
}

#[test]
fn an_inner_loop_step_with_a_slow_surface_does_not_allocate() {
    let mut c = config(GainConfig::Scalar(50.0));
    c.slow_surface = Some(SlowSurfaceConfig {
        surface: 1,
        epsilon: 0.01,
        lambda_per_s: 50.0,
        engage_at_s: 0.05,
        engage_below_epsilon: None,
    });
    let mut ctl = InnerLoopController::new(&c).expect("valid");
    let _ = run(&mut ctl, 0, 10); // warm up, past the engagement
    let n = allocations_in(|| {
        let _ = black_box(run(&mut ctl, 10, 1000));
    });
    assert_eq!(n, 0, "{n} allocations in 1000 steps");
    assert!(ctl.slow_surface().is_some_and(|s| s.engaged(0.1)));
}
