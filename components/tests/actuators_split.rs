//! The F-16 with a split elevator: study 000's `[B]` failure (left stabilator jammed at +2.5°
//! from trim at 13 s) and the asymmetric (rolling) effect it has.
use aeroloop_components::actuators::{
    f16_split_elevator, ActuatorModelConfig, FailureConfig, FailureMode, SurfaceSet,
    SurfaceSetOutput, F16_ASYMMETRIC_TAIL_AILERON_EQUIVALENT as K_ASYM,
};
use aeroloop_components::f16::{model::P, trim, F16Config, TrimRequest, TrimSolverConfig, F16};

const DT: f64 = 0.01;
const TRIM_ELEVATOR: f64 = -2.0;
const JAM_AT: f64 = 13.0;

/// Runs the set for `seconds` with the virtual elevator `elevator(t)` (aileron and rudder 0);
/// asserts the documented effective map on every frame; returns the outputs.
fn check(
    set: &mut SurfaceSet,
    seconds: f64,
    elevator: impl Fn(f64) -> f64,
) -> Vec<(f64, SurfaceSetOutput)> {
    let n = (seconds / DT).round() as usize;
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * DT;
        let o = set.step(t, DT, &[elevator(t), 0.0, 0.0]).expect("step");
        let s = o.surfaces();
        let (left, right, aileron, rudder) =
            (s[0].position, s[1].position, s[2].position, s[3].position);
        let e = o.effective();
        assert!(
            (e[0] - (left + right) / 2.0).abs() < 1e-12,
            "symmetric part is the mean"
        );
        assert!((e[1] - (aileron + K_ASYM * (left - right) / 2.0)).abs() < 1e-12);
        assert!((e[2] - rudder).abs() < 1e-12);
        out.push((t + DT, o));
    }
    out
}

fn b_failure_set() -> SurfaceSet {
    let mut config = f16_split_elevator(ActuatorModelConfig::FirstOrder {
        lambda_per_s: 20.2,
        delay_s: 0.0,
    });
    for s in &mut config.surfaces {
        s.initial_deg = if s.name.starts_with("elevator") {
            TRIM_ELEVATOR
        } else {
            0.0
        };
    }
    config.failures.push(FailureConfig {
        surface: "elevator_left".into(),
        at_s: JAM_AT,
        mode: FailureMode::Jam {
            angle_deg: Some(TRIM_ELEVATOR + 2.5),
        },
    });
    SurfaceSet::new(&config, DT).expect("valid set")
}

#[test]
fn jammed_left_half_rolls_and_the_mean_is_the_elevator() {
    let mut set = b_failure_set();
    // Healthy until 13 s at trim; afterwards the controller moves the virtual elevator to
    // trim − 2.5° so that the right half cancels the jammed left half in pitch.
    let run = check(&mut set, 20.0, |t| {
        if t < JAM_AT {
            TRIM_ELEVATOR
        } else {
            TRIM_ELEVATOR - 2.5
        }
    });
    for (t, o) in &run {
        if *t <= JAM_AT + 1e-9 {
            assert_eq!(o.effective()[1], 0.0, "no roll while healthy, t = {t}");
            assert!((o.effective()[0] - TRIM_ELEVATOR).abs() < 1e-12);
        }
    }
    let (_, last) = run.last().expect("ran");
    let s = last.surfaces();
    assert_eq!(
        s[0].position,
        TRIM_ELEVATOR + 2.5,
        "left half jammed at trim + 2.5°"
    );
    assert!((s[1].position - (TRIM_ELEVATOR - 2.5)).abs() < 1e-9);
    let asym = (s[0].position - s[1].position) / 2.0;
    println!(
        "[B] at 20 s: δL = {:.4}°, δR = {:.4}°, effective elevator {:.4}° (trim {TRIM_ELEVATOR}), \
         asymmetric part {asym:.4}°, equivalent aileron {:.4}°",
        s[0].position,
        s[1].position,
        last.effective()[0],
        last.effective()[1]
    );
    assert!((last.effective()[0] - TRIM_ELEVATOR).abs() < 1e-9);
    assert!((asym - 2.5).abs() < 1e-9);
    assert!((last.effective()[1] - K_ASYM * 2.5).abs() < 1e-9);
}

#[test]
fn the_asymmetric_part_rolls_the_f16_right_wing_down() {
    let model = F16::new(&F16Config { xcg: 0.35 }).expect("model");
    let tr = trim(
        &model,
        &TrimRequest::wings_level(502.0, 0.0),
        &TrimSolverConfig::default(),
    )
    .expect("trim");
    let trim_el = tr.control[1];
    // Left half at trim + 2.5°, right half at trim − 2.5°: pitch unchanged, roll from the
    // asymmetry only.
    let (left, right) = (trim_el + 2.5, trim_el - 2.5);
    let mut u = tr.control;
    u[1] = (left + right) / 2.0;
    u[2] = tr.control[2] + K_ASYM * (left - right) / 2.0;
    let jammed = model.derivatives(&tr.state, &u);
    let healthy = model.derivatives(&tr.state, &tr.control);
    println!(
        "trim δe = {trim_el:.4}°: ṗ healthy {:.2e}, ṗ with the split {:.4} rad/s² (equivalent \
         aileron {:.3}°)",
        healthy[P],
        jammed[P],
        u[2] - tr.control[2]
    );
    assert!(healthy[P].abs() < 1e-6);
    assert!(
        jammed[P] > 0.01,
        "left trailing edge down more: right wing down (ṗ > 0)"
    );
}
