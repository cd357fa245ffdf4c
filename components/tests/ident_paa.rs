//! The parameter adaptation algorithms on a known ARX plant (issue 4, "tests that must exist").
//!
//! Plant: `y(t+1) = 1.5 y(t) − 0.7 y(t−1) + 1.0 u(t) + 0.5 u(t−1)`, poles `0.75 ± 0.37j`
//! (|z| = 0.84), i.e. `A = 1 − 1.5 q⁻¹ + 0.7 q⁻²`, `B = q⁻¹ + 0.5 q⁻²`, and in Landau's convention
//! `θ = [a1, a2, b1, b2] = [−1.5, 0.7, 1.0, 0.5]`. Inputs: seeded uniform white noise of unit
//! variance, or a PRBS (order 9, amplitude 1, clock period 1). Measurement noise: Gaussian, added
//! to the measured output (so it enters the regressor: ARX least squares is biased by it, by an
//! amount the tolerances below account for).
use aeroloop_components::ident::{
    AdaptationStep, ArmaxConfig, ArmaxForm, ArmaxRegressor, ArxConfig, ArxRegressor, Forgetting,
    NormalisedGradient, NormalisedGradientConfig, Prbs, PrbsConfig, Rls, RlsConfig, Status,
};
use nalgebra::SVector;

const THETA: [f64; 4] = [-1.5, 0.7, 1.0, 0.5];

/// splitmix64: a small seeded generator for the tests.
struct Rng(u64);
impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform on (0, 1).
    fn uniform(&mut self) -> f64 {
        ((self.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    /// Uniform with zero mean and unit variance.
    fn white(&mut self) -> f64 {
        (self.uniform() - 0.5) * 12f64.sqrt()
    }
    /// Standard Gaussian (Box–Muller).
    fn gauss(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

#[derive(Debug, Clone, Copy)]
enum Algo {
    Gradient,
    Rls,
    Exponential,
    Directional(f64),
}

enum Identifier {
    Gradient(NormalisedGradient<4>),
    Rls(Rls<4>),
}

impl Identifier {
    fn new(algo: Algo) -> Self {
        let rls = |forgetting| {
            Identifier::Rls(
                Rls::new(&RlsConfig {
                    forgetting,
                    ..RlsConfig::default()
                })
                .unwrap(),
            )
        };
        match algo {
            Algo::Gradient => Identifier::Gradient(
                NormalisedGradient::new(&NormalisedGradientConfig {
                    gain: 0.01,
                    ..Default::default()
                })
                .unwrap(),
            ),
            Algo::Rls => rls(Forgetting::None),
            Algo::Exponential => rls(Forgetting::Exponential {
                lambda1: 0.98,
                lambda2: 1.0,
            }),
            Algo::Directional(mu) => rls(Forgetting::Directional {
                mu,
                threshold: 0.001,
            }),
        }
    }
    fn step(&mut self, phi: &SVector<f64, 4>, y: f64) -> AdaptationStep {
        match self {
            Identifier::Gradient(g) => g.step(phi, y),
            Identifier::Rls(r) => r.step(phi, y),
        }
    }
    fn theta(&self) -> SVector<f64, 4> {
        match self {
            Identifier::Gradient(g) => *g.theta(),
            Identifier::Rls(r) => *r.theta(),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Input {
    White,
    Prbs,
}

/// The plant with parameters `theta` (Landau convention), driven and measured.
struct Plant {
    y: [f64; 2],
    u: f64,
}
impl Plant {
    fn new() -> Self {
        Plant {
            y: [0.0; 2],
            u: 0.0,
        }
    }
    /// y(t+1) from y(t), y(t−1), u(t), u(t−1).
    fn step(&mut self, theta: &[f64; 4], u: f64) -> f64 {
        let y = -theta[0] * self.y[0] - theta[1] * self.y[1] + theta[2] * u + theta[3] * self.u;
        self.y = [y, self.y[0]];
        self.u = u;
        y
    }
}

/// Max-abs parameter error after each sample of a run.
struct Run {
    errors: Vec<f64>,
    last: AdaptationStep,
}
impl Run {
    /// First sample after which the error stays below `tol` (None: never).
    fn settles_below(&self, tol: f64) -> Option<usize> {
        match self.errors.iter().rposition(|e| *e >= tol) {
            None => Some(0),
            Some(k) if k + 1 < self.errors.len() => Some(k + 1),
            Some(_) => None,
        }
    }
}

/// Identifies the plant with `algo` for `samples` samples; the plant's parameters are
/// `theta_of(t)`.
fn run(
    algo: Algo,
    input: Input,
    noise: f64,
    samples: usize,
    theta_of: impl Fn(usize) -> [f64; 4],
) -> Run {
    let mut rng = Rng(7);
    let mut prbs = Prbs::new(&PrbsConfig {
        order: 9,
        seed: 0x1f,
        amplitude: 1.0,
        clock_period: 1,
    })
    .unwrap();
    let mut id = Identifier::new(algo);
    let mut reg = ArxRegressor::<4>::new(&ArxConfig {
        na: 2,
        nb: 2,
        delay: 0,
    })
    .unwrap();
    let mut plant = Plant::new();
    let mut errors = Vec::with_capacity(samples);
    let mut last = None;
    let mut y_meas = 0.0;
    for t in 0..samples {
        let u = match input {
            Input::White => rng.white(),
            Input::Prbs => prbs.next_sample(),
        };
        reg.push(y_meas, u);
        let phi = reg.regressor();
        let theta = theta_of(t);
        y_meas = plant.step(&theta, u) + noise * rng.gauss();
        let s = id.step(&phi, y_meas);
        let est = id.theta();
        errors.push(
            (0..4)
                .map(|i| (est[i] - theta[i]).abs())
                .fold(0.0, f64::max),
        );
        last = Some(s);
    }
    Run {
        errors,
        last: last.unwrap(),
    }
}

/// Runs `algo` on the constant plant for 5000 samples and returns
/// (samples until the error stays below `tol`, max error over samples 4000..5000).
fn check(algo: Algo, input: Input, noise: f64, tol: f64) -> (Option<usize>, f64) {
    let r = run(algo, input, noise, 5000, |_| THETA);
    let late = r.errors[4000..].iter().copied().fold(0.0, f64::max);
    println!(
        "{algo:?} {input:?} σ={noise}: below {tol} after {:?} samples, max error 4000..5000 {late:.2e}, condition {:.1}",
        r.settles_below(tol),
        r.last.condition
    );
    assert_eq!(r.last.status, Status::Updated);
    assert!(
        !r.last.ill_conditioned,
        "well excited: condition {}",
        r.last.condition
    );
    (r.settles_below(tol), late)
}

/// Constant plant, 5000 samples: every algorithm, both inputs, with and without noise (σ = 0.1
/// on an output of standard deviation 4.3 under the white input, i.e. 2.3 %).
///
/// Measured (white / PRBS): samples until the max-abs parameter error stays below `tol`, and the
/// max error over samples 4000..5000:
/// | algorithm | σ | tol | settle | late error |
/// |---|---|---|---|---|
/// | gradient γ = 0.01 | 0 | 1e-3 | 1029 / 958 | 6.8e-10 / 3.4e-10 |
/// | gradient γ = 0.01 | 0.1 | 0.05 | 426 / 1066 | 3.7e-2 / 3.5e-2 |
/// | RLS | 0 | 1e-3 | 9 / 7 | 2.5e-7 / 2.5e-7 (the prior `θ = 0, F = 1000 I`) |
/// | RLS | 0.1 | 0.05 | 9 / 24 | 1.2e-2 / 1.1e-2 (output-noise bias) |
/// | forgetting λ1 = 0.98 | 0 | 1e-3 | 8 / 7 | 2.2e-16 / 7.8e-16 |
/// | forgetting λ1 = 0.98 | 0.1 | 0.15 | 9 / 15 | 6.9e-2 / 5.7e-2 (memory 50 samples) |
/// | directional μ = 0.99 | 0 | 1e-3 | 9 / 7 | 1.0e-7 / 8.4e-8 |
/// | directional μ = 0.99 | 0.1 | 0.05 | 9 / 24 | 1.3e-2 / 1.3e-2 |
///
/// Asserted with about 2× margin on samples and errors.
#[test]
fn every_algorithm_recovers_the_arx_parameters() {
    // (algorithm, σ, tol, max samples to settle, max late error)
    let cases = [
        (Algo::Gradient, 0.0, 1e-3, 2000, 1e-6),
        (Algo::Gradient, 0.1, 0.05, 2500, 0.08),
        (Algo::Rls, 0.0, 1e-3, 20, 1e-6),
        (Algo::Rls, 0.1, 0.05, 60, 0.025),
        (Algo::Exponential, 0.0, 1e-3, 20, 1e-12),
        (Algo::Exponential, 0.1, 0.15, 300, 0.15),
        (Algo::Directional(0.99), 0.0, 1e-3, 20, 1e-6),
        (Algo::Directional(0.99), 0.1, 0.05, 60, 0.03),
    ];
    for (algo, noise, tol, max_samples, max_late) in cases {
        for input in [Input::White, Input::Prbs] {
            let (settle, late) = check(algo, input, noise, tol);
            let settle = settle.unwrap_or(usize::MAX);
            assert!(
                settle <= max_samples,
                "{algo:?} {input:?} σ={noise}: settled after {settle} samples"
            );
            assert!(
                late < max_late,
                "{algo:?} {input:?} σ={noise}: late error {late}"
            );
        }
    }
}

/// The plant of the rank-deficient test: `b2 = 0`.
const THETA_RD: [f64; 4] = [-1.5, 0.7, 1.0, 0.0];

const THETA_AFTER: [f64; 4] = [-1.2, 0.5, 2.0, 0.0];

/// The plant jumps from `θ = [−1.5, 0.7, 1, 0.5]` to `[−1.2, 0.5, 2, 0]` at sample 2000 (white
/// input). Measured max-abs error after the jump (noise-free / σ = 0.1):
/// - forgetting λ1 = 0.98: below 0.05 after 148 / — samples (noise jitter ~0.06), below 0.15
///   after 96 / 108;
/// - directional μ = 0.9: below 0.15 after 303 / 559;
/// - directional μ = 0.99 (study 004's tuning): 0.256 / 0.258 after 2000 samples — it forgets
///   only along the excited directions, each at a rate proportional to its excitation, so the
///   weakly excited directions of this strongly correlated regressor keep a memory of thousands of
///   samples;
/// - no forgetting: 0.488 / 0.489 after 2000 samples, and falling only as 1/t.
#[test]
fn with_forgetting_the_estimate_follows_a_parameter_jump() {
    let after_jump = |algo, noise| {
        let r = run(algo, Input::White, noise, 4000, |t| {
            if t < 2000 {
                THETA
            } else {
                THETA_AFTER
            }
        });
        Run {
            errors: r.errors[2000..].to_vec(),
            last: r.last,
        }
    };
    for noise in [0.0, 0.1] {
        let exp = after_jump(Algo::Exponential, noise);
        assert!(
            exp.settles_below(0.15).is_some_and(|k| k <= 250),
            "σ={noise}"
        );
        let df = after_jump(Algo::Directional(0.9), noise);
        assert!(
            df.settles_below(0.15).is_some_and(|k| k <= 1000),
            "σ={noise}"
        );
        let df99 = after_jump(Algo::Directional(0.99), noise);
        let rls = after_jump(Algo::Rls, noise);
        assert!(
            rls.errors[1999] > 0.4,
            "RLS does not follow: {}",
            rls.errors[1999]
        );
        assert!(rls.settles_below(0.15).is_none());
        assert!(df99.errors[1999] < 0.35 && df99.errors[1999] < 0.7 * rls.errors[1999]);
    }
    let exp = after_jump(Algo::Exponential, 0.0);
    assert!(exp.settles_below(0.05).is_some_and(|k| k <= 300));
}

/// Excites for 2000 samples, then feeds `φ = 0` or a constant `φ` for 10 000 samples.
/// Returns (trace at the switch, max trace after it, any step bounded, final trace).
fn windup(forgetting: Forgetting, constant: bool) -> (f64, f64, bool, f64) {
    let mut rls = Rls::<4>::new(&RlsConfig {
        forgetting,
        ..RlsConfig::default()
    })
    .unwrap();
    let mut rng = Rng(3);
    for _ in 0..2000 {
        let phi = SVector::<f64, 4>::from_fn(|_, _| rng.white());
        let y = phi.dot(&SVector::from(THETA));
        let _ = rls.step(&phi, y);
    }
    let at_switch = rls.covariance_trace();
    let phi = if constant {
        SVector::<f64, 4>::new(-1.0, -1.0, 1.0, 1.0)
    } else {
        SVector::zeros()
    };
    let y = phi.dot(&SVector::from(THETA));
    let (mut max, mut bounded) = (0.0f64, false);
    for _ in 0..10_000 {
        let s = rls.step(&phi, y);
        bounded |= s.covariance_bounded;
        max = max.max(rls.covariance_trace());
        assert!(rls.covariance().iter().all(|v| v.is_finite()));
    }
    (at_switch, max, bounded, rls.covariance_trace())
}

/// No excitation for 10 000 samples after 2000 excited ones. Measured: trace at the switch
/// 8.1e-2 (exponential, λ1 = 0.98) and 1.0e-2 (directional); exponential forgetting then grows `F` by
/// `1/λ1` per sample (along every direction for `φ = 0`, along the three directions orthogonal to
/// `φ` for a constant `φ`) until the trace bound `4 · 1e4` clips it; directional forgetting
/// leaves `F` where it was (`φ = 0`: dead zone, no change at all; constant `φ`: only the
/// information along `φ` is renewed and forgotten, the trace stays at its switch value: max 1.012e-2, end 1.004e-2; exponential: 4.0e4, the
/// bound, in both cases).
#[test]
fn directional_forgetting_does_not_wind_up() {
    let cap = 4.0 * RlsConfig::default().max_trace_per_parameter;
    for constant in [false, true] {
        let (switch, max, bounded, end) = windup(Forgetting::default(), constant);
        println!(
            "directional, constant φ {constant}: trace {switch:.3e} → max {max:.3e}, end {end:.3e}"
        );
        assert!(
            !bounded && max <= 1.01 * switch,
            "directional wound up: {max}"
        );
        let (switch, max, bounded, end) = windup(
            Forgetting::Exponential {
                lambda1: 0.98,
                lambda2: 1.0,
            },
            constant,
        );
        println!(
            "exponential, constant φ {constant}: trace {switch:.3e} → max {max:.3e}, end {end:.3e}"
        );
        assert!(
            bounded && max > 0.99 * cap && max <= cap * (1.0 + 1e-12),
            "{max}"
        );
        assert!(max > 1e5 * switch);
    }
}

/// Non-finite and overflowing samples are refused and change nothing, for every algorithm; a NaN
/// in the data stream only spoils the regressors that contain it.
#[test]
fn bad_samples_are_refused_without_touching_the_state() {
    for algo in [
        Algo::Gradient,
        Algo::Rls,
        Algo::Exponential,
        Algo::Directional(0.99),
    ] {
        let mut id = Identifier::new(algo);
        let phi = SVector::<f64, 4>::new(0.3, -0.2, 1.0, 0.5);
        let _ = id.step(&phi, 1.0);
        let before = id.theta();
        let nan = SVector::<f64, 4>::new(0.3, f64::NAN, 1.0, 0.5);
        let inf = SVector::<f64, 4>::new(0.3, 0.0, f64::INFINITY, 0.5);
        let huge = SVector::<f64, 4>::repeat(1e160); // ‖φ‖ finite, φᵀFφ overflows
        for (phi, y, status) in [
            (nan, 1.0, Status::RejectedNonFinite),
            (inf, 1.0, Status::RejectedNonFinite),
            (phi, f64::NAN, Status::RejectedNonFinite),
            (phi, f64::NEG_INFINITY, Status::RejectedNonFinite),
            (huge, 1.0, Status::RejectedOverflow),
        ] {
            let s = id.step(&phi, y);
            assert_eq!(s.status, status, "{algo:?} {phi:?} {y}: {s:?}");
            assert_eq!(id.theta(), before, "{algo:?}");
        }
        if let Identifier::Rls(r) = &id {
            let mut fresh = Rls::<4>::new(r.config()).unwrap();
            let _ = fresh.step(&phi, 1.0);
            assert_eq!(r, &fresh, "{algo:?}: F changed by refused samples");
        }
    }
    // A NaN measurement in the stream: rejected while it sits in the regressor, then recovery.
    let mut rls = Rls::<4>::new(&RlsConfig::default()).unwrap();
    let mut reg = ArxRegressor::<4>::new(&ArxConfig {
        na: 2,
        nb: 2,
        delay: 0,
    })
    .unwrap();
    let (mut rng, mut plant, mut y_meas) = (Rng(11), Plant::new(), 0.0);
    let mut rejected = 0;
    for t in 0..500 {
        let u = rng.white();
        reg.push(y_meas, u);
        let phi = reg.regressor();
        y_meas = plant.step(&THETA, u);
        if t == 200 {
            y_meas = f64::NAN;
        }
        let s = rls.step(&phi, y_meas);
        rejected += usize::from(s.status == Status::RejectedNonFinite);
    }
    // y(201) itself, then φ(201) and φ(202) contain it (na = 2): three samples refused.
    assert_eq!(rejected, 3);
    let err = (rls.theta() - SVector::from(THETA)).abs().max();
    assert!(err < 1e-5, "recovered: {err}"); // measured 2.1e-6 (the prior F(0) = 1000 I)
}

/// A rank-deficient regressor `φ = [−y(t), −y(t−1), u(t), u(t)]` (a repeated entry: the direction
/// `[0, 0, 1, −1]` is never excited) for 5000 samples, on the plant with `b2 = 0` (so that the
/// structure still contains it: `θ = [−1.5, 0.7, b, 1 − b]` for any `b`). Every algorithm: no panic, finite `F`
/// within its trace bound, the condition flagged (and for good from sample 5–6 on). Measured
/// condition estimates at the end (exact `λmax/λmin` in brackets): RLS 2.1e7 (7.8e7),
/// exponential 8.3e8 (3.1e9; the unexcited direction grows to the trace bound, 4e4), directional
/// 8.5e5 (2.3e6; trace stays 1e3, the unexcited direction keeps `p0`), gradient ∞ (its monitor's
/// last pivot vanishes).
#[test]
fn a_rank_deficient_regressor_is_flagged_and_stays_bounded() {
    for algo in [
        Algo::Gradient,
        Algo::Rls,
        Algo::Exponential,
        Algo::Directional(0.99),
    ] {
        let mut id = Identifier::new(algo);
        let (mut rng, mut plant) = (Rng(5), Plant::new());
        let (mut y, mut y_prev) = (0.0, 0.0);
        let mut last = None;
        let mut flagged_from = None;
        for t in 0..5000 {
            let u = rng.white();
            let phi = SVector::<f64, 4>::new(-y, -y_prev, u, u);
            y_prev = y;
            y = plant.step(&THETA_RD, u);
            let s = id.step(&phi, y);
            assert_eq!(s.status, Status::Updated);
            if s.ill_conditioned && flagged_from.is_none() {
                flagged_from = Some(t);
            }
            if !s.ill_conditioned {
                flagged_from = None;
            }
            last = Some(s);
        }
        let last = last.unwrap();
        print!(
            "{algo:?}: condition {:.2e}, flagged from sample {flagged_from:?}",
            last.condition
        );
        assert!(last.ill_conditioned, "{algo:?} not flagged");
        assert!(id.theta().iter().all(|v| v.is_finite()));
        // What is identifiable is still right for RLS: a1, a2 and b1 + b2.
        if let Identifier::Rls(r) = &id {
            let th = id.theta();
            let identifiable = [th[0], th[1], th[2] + th[3]];
            for (e, t) in identifiable.iter().zip([-1.5, 0.7, 1.0]) {
                assert!((e - t).abs() < 1e-3, "{algo:?} {th:?}");
            }
            let f = r.covariance();
            println!(
                ", exact {:.2e}, trace {:.3e}",
                r.condition_number(),
                r.covariance_trace()
            );
            assert!(f.iter().all(|v| v.is_finite()));
            assert!((f - f.transpose()).abs().max() <= 1e-12 * f.abs().max());
            assert!(
                r.covariance_trace() <= 4.0 * r.config().max_trace_per_parameter * (1.0 + 1e-12)
            );
            assert!(f.symmetric_eigenvalues().min() > 0.0, "positive definite");
        } else {
            println!();
        }
    }
}

/// Output-error noise (σ = 1 on an output of standard deviation 4.3): ARX least squares is
/// biased, the extended output error structure (Landau's XOLOE, study 004) and extended least
/// squares are not. RLS with directional forgetting, white input, 20 000 samples; max-abs error
/// on `[a1, a2, b1, b2]`. Measured: ARX 0.476, extended output error 0.017, ELS 0.011; both
/// extended forms find the noise model `C ≈ A` (`c = [−1.44, 0.64]` and `[−1.46, 0.66]` against
/// `A`'s `[−1.5, 0.7]`), as they should for output noise.
#[test]
fn extended_output_error_removes_the_output_noise_bias() {
    let a_b_error = |form: Option<ArmaxForm>| {
        let mut rng = Rng(21);
        let mut plant = Plant::new();
        let mut y_meas = 0.0;
        let mut residual = 0.0;
        let (mut arx_rls, mut arx) = (
            Rls::<4>::new(&RlsConfig::default()).unwrap(),
            ArxRegressor::<4>::new(&ArxConfig {
                na: 2,
                nb: 2,
                delay: 0,
            })
            .unwrap(),
        );
        let mut armax_rls = Rls::<6>::new(&RlsConfig::default()).unwrap();
        let mut armax = ArmaxRegressor::<6>::new(&ArmaxConfig {
            na: 2,
            nb: 2,
            nc: 2,
            delay: 0,
            form: form.unwrap_or_default(),
        })
        .unwrap();
        for _ in 0..20_000 {
            let u = rng.white();
            arx.push(y_meas, u);
            armax.push(y_meas, u, residual);
            let (phi4, phi6) = (arx.regressor(), armax.regressor());
            y_meas = plant.step(&THETA, u) + rng.gauss();
            let _ = arx_rls.step(&phi4, y_meas);
            residual = armax_rls.step(&phi6, y_meas).posterior_error;
        }
        match form {
            None => (arx_rls.theta() - SVector::from(THETA)).abs().max(),
            Some(_) => {
                let th = armax_rls.theta();
                let ab = (0..4).map(|i| (th[i] - THETA[i]).abs()).fold(0.0, f64::max);
                let c1 = armax.c_coefficient(th, 1).unwrap();
                let c2 = armax.c_coefficient(th, 2).unwrap();
                println!("{form:?}: c = [{c1:.3}, {c2:.3}] (A: [−1.5, 0.7])");
                assert!((c1 - THETA[0]).abs() < 0.1 && (c2 - THETA[1]).abs() < 0.1);
                ab
            }
        }
    };
    let arx = a_b_error(None);
    let xoe = a_b_error(Some(ArmaxForm::ExtendedOutputError));
    let els = a_b_error(Some(ArmaxForm::ExtendedLeastSquares));
    println!("ARX {arx:.3}, XOE {xoe:.3}, ELS {els:.3}");
    assert!(arx > 0.3, "ARX is biased by output noise: {arx}");
    assert!(xoe < 0.04 && els < 0.03, "XOE {xoe}, ELS {els}");
}
