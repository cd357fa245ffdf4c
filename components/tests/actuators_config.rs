//! Bad configs are refused with the key named; unknown keys are refused at parse time.
use aeroloop_components::actuators::{
    f16_split_elevator, max_delay_s, study_000_fourth_order, ActuatorModelConfig,
    ActuatorStepError, FailureConfig, FailureMode, SecondOrderSection, Surface, SurfaceSet,
    SurfaceSetConfig, MAX_DELAY_SAMPLES,
};

fn f16() -> SurfaceSetConfig {
    f16_split_elevator(study_000_fourth_order())
}

/// The keys of `errors`, and every message printed.
fn check(errors: Vec<aeroloop_components::ConfigError>) -> Vec<String> {
    for e in &errors {
        println!("{}", e.clone().within("actuators"));
    }
    errors.into_iter().map(|e| e.key).collect()
}

#[test]
fn a_failure_on_a_missing_surface_is_refused_naming_it() {
    let mut c = f16();
    c.failures.push(FailureConfig {
        surface: "elevator_lft".into(),
        at_s: 13.0,
        mode: FailureMode::Jam {
            angle_deg: Some(2.5),
        },
    });
    let errors = c.validate();
    assert_eq!(check(errors.clone()), ["failures[0].surface"]);
    assert!(errors[0].reason.contains("`elevator_lft`"));
    assert!(errors[0].reason.contains("elevator_left"));
    let err = SurfaceSet::new(&c, 0.01).expect_err("refused");
    assert!(err.to_string().contains("failures[0].surface"));
}

#[test]
fn every_bad_key_is_named_at_once() {
    let mut c = f16();
    c.surfaces[1].rate_limit_deg_s = -60.0;
    c.surfaces[0].model = ActuatorModelConfig::SecondOrder {
        omega_n_rad_s: 40.0,
        zeta: 0.0,
        delay_s: 0.0,
    };
    c.surfaces[2].model = ActuatorModelConfig::FourthOrder {
        section1: SecondOrderSection {
            omega_n_rad_s: 40.0,
            zeta: 0.7,
        },
        section2: SecondOrderSection {
            omega_n_rad_s: 80.0,
            zeta: -0.1,
        },
        delay_s: -0.01,
    };
    c.surfaces[3].max_deg = -40.0;
    c.surfaces[3].name = "aileron".into();
    c.allocation[2] = vec![0.0, 1.0];
    c.failures = vec![
        FailureConfig {
            surface: "rudder_x".into(),
            at_s: -1.0,
            mode: FailureMode::SlowDown { epsilon: 0.0 },
        },
        FailureConfig {
            surface: "elevator_left".into(),
            at_s: 1.0,
            mode: FailureMode::Jam {
                angle_deg: Some(30.0),
            },
        },
        FailureConfig {
            surface: "elevator_right".into(),
            at_s: 1.0,
            mode: FailureMode::LossOfEffectiveness { factor: 1.5 },
        },
    ];
    let keys = check(c.validate());
    assert_eq!(
        keys,
        [
            "surfaces[0].model.zeta",
            "surfaces[1].rate_limit_deg_s",
            "surfaces[2].model.section2.zeta",
            "surfaces[2].model.delay_s",
            "surfaces[3].max_deg",
            "surfaces[3].name",
            "allocation[2]",
            "failures[0].at_s",
            "failures[0].surface",
            "failures[0].mode.epsilon",
            "failures[1].mode.angle_deg",
            "failures[2].mode.factor",
        ]
    );
    let e = c.validate()[1].clone().within("actuators");
    assert_eq!(e.key, "actuators.surfaces[1].rate_limit_deg_s");
}

#[test]
fn a_delay_beyond_the_buffer_is_refused_for_the_period() {
    let mut c = f16();
    let dt = 0.001;
    println!(
        "buffer {MAX_DELAY_SAMPLES} commands: max delay {} s at 1 kHz",
        max_delay_s(dt)
    );
    c.surfaces[0].model = ActuatorModelConfig::FirstOrder {
        lambda_per_s: 20.0,
        delay_s: max_delay_s(dt),
    };
    assert!(SurfaceSet::new(&c, dt).is_ok(), "the maximum fits");
    c.surfaces[0].model = ActuatorModelConfig::FirstOrder {
        lambda_per_s: 20.0,
        delay_s: 0.2,
    };
    assert!(c.validate().is_empty(), "fine without a period");
    assert_eq!(
        check(c.validate_for_period(dt)),
        ["surfaces[0].model.delay_s"]
    );
    assert!(SurfaceSet::new(&c, 0.01).is_ok(), "0.2 s fits at 100 Hz");
    let err = SurfaceSet::new(&c, dt).expect_err("refused");
    assert!(err.to_string().contains("surfaces[0].model.delay_s"));
    assert_eq!(check(c.validate_for_period(0.0)), ["dt"]);
}

#[test]
fn a_single_surface_refuses_foreign_failures_and_too_many() {
    let c = f16();
    let foreign = FailureConfig {
        surface: "rudder".into(),
        at_s: 1.0,
        mode: FailureMode::Jam { angle_deg: None },
    };
    let err = Surface::new(&c.surfaces[0], &[foreign], 0.01).expect_err("refused");
    assert_eq!(err.errors[0].key, "failures[0].surface");
    let mut c = f16();
    for i in 0..5 {
        c.failures.push(FailureConfig {
            surface: "aileron".into(),
            at_s: i as f64,
            mode: FailureMode::LossOfEffectiveness { factor: 0.5 },
        });
    }
    assert_eq!(check(c.validate()), ["failures[4].surface"]);
}

const STUDY_000_B: &str = r#"
virtual_controls = ["elevator", "aileron", "rudder"]
effective_controls = ["elevator_deg", "aileron_deg", "rudder_deg"]
allocation = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
effect = [[0.5, 0.5, 0.0, 0.0], [-0.175, 0.175, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]]

[[surfaces]]
name = "elevator_left"
model = { kind = "fourth_order", section1 = { omega_n_rad_s = 40.0, zeta = 0.7 }, section2 = { omega_n_rad_s = 80.0, zeta = 0.7 }, delay_s = 0.01 }
min_deg = -25.0
max_deg = 25.0
rate_limit_deg_s = 60.0

[[surfaces]]
name = "elevator_right"
model = { kind = "fourth_order", section1 = { omega_n_rad_s = 40.0, zeta = 0.7 }, section2 = { omega_n_rad_s = 80.0, zeta = 0.7 }, delay_s = 0.01 }
min_deg = -25.0
max_deg = 25.0
rate_limit_deg_s = 60.0

[[surfaces]]
name = "aileron"
model = { kind = "first_order", lambda_per_s = 20.2 }
min_deg = -21.5
max_deg = 21.5
rate_limit_deg_s = 80.0

[[surfaces]]
name = "rudder"
model = { kind = "second_order", omega_n_rad_s = 30.0, zeta = 0.7 }
min_deg = -30.0
max_deg = 30.0
rate_limit_deg_s = 120.0

[[failures]]
surface = "elevator_left"
at_s = 13.0
mode = { kind = "jam", angle_deg = 0.5 }

[[failures]]
surface = "rudder"
at_s = 20.0
mode = { kind = "float", lambda_per_s = 5.0 }
"#;

#[test]
fn a_toml_scenario_parses_and_unknown_keys_are_refused() {
    let c: SurfaceSetConfig = toml::from_str(STUDY_000_B).expect("parses");
    assert!(c.validate().is_empty());
    assert_eq!(c.surfaces[0].model, study_000_fourth_order());
    assert_eq!(
        c.failures[1].mode,
        FailureMode::Float {
            angle_deg: 0.0,
            lambda_per_s: 5.0
        }
    );
    assert!(SurfaceSet::new(&c, 0.01).is_ok());
    for (from, to) in [
        (
            "rate_limit_deg_s = 80.0",
            "rate_limit_deg_s = 80.0\nrate_deg_s = 1.0",
        ),
        ("zeta = 0.7 }\nmin", "zeta = 0.7, wn = 3.0 }\nmin"),
        ("angle_deg = 0.5 }", "angle_deg = 0.5, stuck = true }"),
        ("kind = \"jam\"", "kind = \"jammed\""),
        ("[[failures]]", "extra = 1\n[[failures]]"),
    ] {
        assert!(STUDY_000_B.contains(from), "{from}");
        let bad = STUDY_000_B.replacen(from, to, 1);
        let err = toml::from_str::<SurfaceSetConfig>(&bad).expect_err("refused");
        println!("refused: {}", err.message());
    }
}

#[test]
fn bad_frames_are_refused_and_change_nothing() {
    let mut set = SurfaceSet::new(&f16(), 0.01).expect("valid");
    let before = set.clone();
    assert_eq!(
        set.step(0.0, 0.02, &[1.0, 0.0, 0.0]),
        Err(ActuatorStepError::PeriodMismatch {
            expected: 0.01,
            got: 0.02
        })
    );
    assert_eq!(
        set.step(0.0, 0.01, &[1.0, 0.0]),
        Err(ActuatorStepError::LengthMismatch {
            expected: 3,
            got: 2
        })
    );
    assert!(matches!(
        set.step_surfaces(0.0, 0.01, &[0.0, f64::NAN, 0.0, 0.0]),
        Err(ActuatorStepError::NonFiniteCommand { surface: 1, .. })
    ));
    assert!(matches!(
        set.step(f64::INFINITY, 0.01, &[0.0, 0.0, 0.0]),
        Err(ActuatorStepError::NonFiniteTime { .. })
    ));
    assert_eq!(set, before);
}
