//! The redesign supervisor: redesigns on schedule and on parameter movement, keeps the last good
//! design (and says why) when the estimate is ill-conditioned, and closes the loop with RLS.
use aeroloop_components::ident::{ArxConfig, ArxRegressor, Prbs, PrbsConfig, Rls, RlsConfig};
use aeroloop_components::redesign::{
    ArxModel, DesignError, DiophantineError, GpcConfig, GpcController, PoleSpec, RedesignStatus,
    RedesignSupervisor, Refusal, RstConfig, RstController, SupervisorConfig, Trigger,
};

fn rst_config() -> RstConfig {
    RstConfig {
        sample_period_s: 0.05,
        closed_loop_poles: vec![PoleSpec::Continuous {
            omega_rad_s: 4.0,
            zeta: 0.8,
        }],
        tracking_poles: vec![],
        integrator: true,
    }
}

fn model(a1: f64) -> ArxModel {
    ArxModel::from_coefficients(&[a1, 0.15], &[1.0, -0.45], 0).unwrap()
}

fn supervisor(every: u64, stable: bool) -> RedesignSupervisor {
    let cfg = SupervisorConfig {
        every_frames: every,
        relative_change: 0.05,
        require_stable_model: stable,
    };
    RedesignSupervisor::new(&cfg, &model(-0.9)).unwrap()
}

#[test]
fn redesigns_on_schedule() {
    let mut rst = RstController::new(&rst_config(), &model(-0.9)).unwrap();
    let mut sup = supervisor(10, false);
    let mut at = Vec::new();
    for frame in 1..=35 {
        // Small movements, under the threshold.
        let m = model(-0.9 + 1e-4 * f64::from(frame % 3));
        match sup.step(&m, false, &mut rst).status {
            RedesignStatus::Held => {}
            RedesignStatus::Redesigned(Trigger::Schedule) => at.push(frame),
            other => panic!("frame {frame}: {other:?}"),
        }
    }
    assert_eq!(at, [10, 20, 30]);
    assert_eq!(sup.redesigns(), 3);
}

#[test]
fn redesigns_when_the_estimate_moves() {
    let mut rst = RstController::new(&rst_config(), &model(-0.9)).unwrap();
    let mut sup = supervisor(0, false);
    let before = *rst.design();
    let small = sup.step(&model(-0.91), false, &mut rst);
    assert_eq!(small.status, RedesignStatus::Held);
    let moved = model(-1.0);
    let step = sup.step(&moved, false, &mut rst);
    println!(
        "relative change {:.4}: {:?}",
        step.relative_change, step.status
    );
    assert_eq!(step.status, RedesignStatus::Redesigned(Trigger::Moved));
    assert_ne!(*rst.design(), before);
    assert_eq!(*sup.last_good(), moved);
    assert_eq!(
        sup.step(&moved, false, &mut rst).status,
        RedesignStatus::Held
    );
}

#[test]
fn an_ill_conditioned_estimate_keeps_the_last_good_design_and_says_why() {
    let mut rst = RstController::new(&rst_config(), &model(-0.9)).unwrap();
    let mut sup = supervisor(5, true);
    let good = *rst.design();
    // A = (1 − 0.5 q⁻¹)(1 − 0.3 q⁻¹) and B = q⁻¹ (1 − 0.5 q⁻¹): singular Sylvester matrix.
    let common = ArxModel::from_coefficients(&[-0.8, 0.15], &[1.0, -0.5], 0).unwrap();
    let nan = ArxModel::from_coefficients(&[f64::NAN, 0.15], &[1.0, -0.45], 0).unwrap();
    let unstable = ArxModel::from_coefficients(&[-2.5, 1.2], &[1.0, -0.45], 0).unwrap();
    let reason = |s: RedesignStatus| match s {
        RedesignStatus::KeptLastGood { reason, .. } => reason,
        other => panic!("{other:?}"),
    };
    let r = reason(sup.step(&common, false, &mut rst).status);
    println!("common factor: {r}");
    assert!(matches!(
        r,
        Refusal::Design(DesignError::Diophantine(DiophantineError::Singular { .. }))
    ));
    assert_eq!(
        reason(sup.step(&nan, false, &mut rst).status),
        Refusal::NonFinite
    );
    assert_eq!(
        reason(sup.step(&unstable, false, &mut rst).status),
        Refusal::UnstableModel
    );
    assert_eq!(
        reason(sup.step(&model(-1.0), true, &mut rst).status),
        Refusal::IllConditionedEstimate
    );
    assert_eq!(*rst.design(), good, "the last good design stays");
    assert_eq!(*sup.last_good(), model(-0.9));
    assert_eq!(sup.refusals(), 4);
    // The controller still runs on the last good design, and a good estimate is taken again.
    assert!(rst.step(1.0, 0.0).u.is_finite());
    assert_eq!(
        sup.step(&model(-1.0), false, &mut rst).status,
        RedesignStatus::Redesigned(Trigger::Moved)
    );
    // GPC keeps its gain the same way.
    let mut gpc = GpcController::new(&GpcConfig::default(), &model(-0.9)).unwrap();
    let k = gpc.gain().to_vec();
    let mut sup = supervisor(5, false);
    assert_eq!(
        reason(sup.step(&nan, false, &mut gpc).status),
        Refusal::NonFinite
    );
    let other = ArxModel::from_coefficients(&[-0.9], &[1.0], 0).unwrap();
    assert!(matches!(
        reason(sup.step(&other, false, &mut gpc).status),
        Refusal::Design(DesignError::StructureChanged { na: 1, nb: 1 })
    ));
    assert_eq!(gpc.gain(), &k[..]);
}

#[test]
fn config_is_validated() {
    let bad = SupervisorConfig {
        every_frames: 0,
        relative_change: f64::INFINITY,
        require_stable_model: false,
    };
    assert_eq!(bad.validate()[0].key, "every_frames");
    assert_eq!(
        SupervisorConfig {
            relative_change: 0.0,
            ..SupervisorConfig::default()
        }
        .validate()[0]
            .key,
        "relative_change"
    );
    assert!(toml::from_str::<SupervisorConfig>("every = 3").is_err());
}

#[test]
fn identify_then_redesign_closes_the_loop() {
    // True plant y(t+1) = 1.5 y(t) − 0.7 y(t−1) + u(t) + 0.5 u(t−1); the controller starts
    // from a wrong initial model and is redesigned from RLS's estimate (PRBS dither until
    // t = 1500).
    let (a_true, b_true) = ([-1.5, 0.7], [1.0, 0.5]);
    let initial = ArxModel::from_coefficients(&[-1.0, 0.2], &[0.5, 0.1], 0).unwrap();
    let mut rst = RstController::new(&rst_config(), &initial).unwrap();
    let mut sup = RedesignSupervisor::new(&SupervisorConfig::default(), &initial).unwrap();
    let mut reg = ArxRegressor::<4>::new(&ArxConfig {
        na: 2,
        nb: 2,
        delay: 0,
    })
    .unwrap();
    let mut rls = Rls::<4>::new(&RlsConfig::default()).unwrap();
    let mut prbs = Prbs::new(&PrbsConfig {
        order: 9,
        seed: 1,
        amplitude: 0.05,
        clock_period: 1,
    })
    .unwrap();
    let (mut y, mut y1, mut u1) = (0.0, 0.0, 0.0);
    let mut err = 0.0;
    for t in 0..2000 {
        let r = if (t / 250) % 2 == 0 { 1.0 } else { -1.0 };
        let theta = rls.theta();
        let (a, b) = reg.split(theta);
        let m = ArxModel::from_coefficients(a, b, 0).unwrap();
        let _ = sup.step(&m, false, &mut rst);
        let dither = if t < 1500 { prbs.next_sample() } else { 0.0 };
        let u = rst.step(r, y).u + dither;
        reg.push(y, u);
        let phi = reg.regressor();
        // Plant.
        let y_next = -a_true[0] * y - a_true[1] * y1 + b_true[0] * u + b_true[1] * u1;
        (y1, y, u1) = (y, y_next, u);
        let _ = rls.step(&phi, y);
        if t >= 1900 {
            err = f64::max(err, (y - r).abs());
        }
    }
    let theta = rls.theta();
    println!(
        "θ̂ = {:?}, {} redesigns, |y − r| ≤ {err:.2e} over the last 100 samples",
        theta.as_slice(),
        sup.redesigns()
    );
    assert!((theta[0] + 1.5).abs() < 1e-2 && (theta[2] - 1.0).abs() < 1e-2);
    assert!(sup.redesigns() > 0);
    assert!(err < 1e-3);
}
