//! The per-sample path of identification allocates nothing: RLS with directional forgetting for
//! 8 parameters (the benchmark size) with its ARX regressor, and the other cores,
//! measured by a counting global allocator (per thread, so the harness does not disturb it).
use aeroloop_components::ident::{
    ArmaxConfig, ArmaxForm, ArmaxRegressor, ArxConfig, ArxRegressor, EpsilonEstimator,
    EpsilonEstimatorConfig, Forgetting, NormalisedGradient, NormalisedGradientConfig, OffTrim,
    OffTrimConfig, Prbs, PrbsConfig, Rls, RlsConfig,
};
use nalgebra::SVector;

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

#[test]
fn directional_forgetting_rls_for_8_parameters_does_not_allocate_per_sample() {
    let mut rls = Rls::<8>::new(&RlsConfig {
        forgetting: Forgetting::Directional {
            mu: 0.99,
            threshold: 0.001,
        },
        ..RlsConfig::default()
    })
    .unwrap();
    let mut reg = ArxRegressor::<8>::new(&ArxConfig {
        na: 4,
        nb: 4,
        delay: 1,
    })
    .unwrap();
    let mut prbs = Prbs::new(&PrbsConfig {
        order: 9,
        seed: 3,
        amplitude: 1.0,
        clock_period: 2,
    })
    .unwrap();
    let mut trim_y = OffTrim::new(&OffTrimConfig {
        trim: 5.0,
        time_constant_s: Some(10.0),
    })
    .unwrap();
    let mut y = 5.0;
    let mut updated = 0;
    let n = allocations_in(|| {
        for k in 0..2000 {
            let u = prbs.next_sample();
            let dy = trim_y.step(0.01, y);
            reg.push(dy, u);
            let phi = reg.regressor();
            y = 5.0 + 0.8 * dy + 0.5 * u;
            // A NaN now and then exercises the refusal path too.
            let y_meas = if k % 500 == 499 { f64::NAN } else { y };
            let s = rls.step(&phi, y_meas - trim_y.trim());
            updated += usize::from(s.status == aeroloop_components::ident::Status::Updated);
            std::hint::black_box((&s, rls.covariance_diagonal(), rls.covariance_trace()));
        }
    });
    assert_eq!(n, 0, "RLS with directional forgetting allocated");
    assert!(updated > 1900);
}

#[test]
fn the_other_identification_cores_do_not_allocate_per_sample() {
    let mut ng = NormalisedGradient::<6>::new(&NormalisedGradientConfig::default()).unwrap();
    let mut exp = Rls::<6>::new(&RlsConfig {
        forgetting: Forgetting::Exponential {
            lambda1: 0.98,
            lambda2: 1.0,
        },
        ..RlsConfig::default()
    })
    .unwrap();
    let mut armax = ArmaxRegressor::<6>::new(&ArmaxConfig {
        na: 2,
        nb: 2,
        nc: 2,
        delay: 0,
        form: ArmaxForm::ExtendedOutputError,
    })
    .unwrap();
    let mut eps = EpsilonEstimator::new(&EpsilonEstimatorConfig {
        lambda: -1.0,
        initial_epsilon: 1.0,
        initial_gain: 10.0,
        forgetting_rate: 0.5,
        max_gain: 1e3,
        min_epsilon: 1e-4,
        max_epsilon: 100.0,
        min_excitation: 1e-8,
    })
    .unwrap();
    let mut residual = 0.0;
    let n = allocations_in(|| {
        for k in 0..1000 {
            let t = k as f64 * 0.01;
            let u = t.sin();
            armax.push(u.cos(), u, residual);
            let phi: SVector<f64, 6> = armax.regressor();
            let a = ng.step(&phi, u);
            residual = exp.step(&phi, u).posterior_error;
            let e = eps.step(0.01, 0.1 * u, u, 0.05);
            std::hint::black_box((&a, &e));
        }
    });
    assert_eq!(n, 0);
}
