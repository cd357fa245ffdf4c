//! Sensor models and faults: noise statistics and reproducibility, bias, quantisation, delay,
//! and each fault at its time and not before.
use aeroloop_components::sensors::{
    SensorConfig, SensorFaultConfig, SensorFaultKind, SensorSet, SensorSetConfig,
};

/// Sample period of the tests, exactly representable so fault times fall on samples.
const DT: f64 = 1.0 / 128.0;

fn sensor(name: &str, source: &str) -> SensorConfig {
    SensorConfig {
        name: name.into(),
        source: source.into(),
        noise_std: 0.0,
        bias: 0.0,
        quantum: 0.0,
        delay_samples: 0,
    }
}

fn fault(sensor: &str, kind: SensorFaultKind, t: f64) -> SensorFaultConfig {
    SensorFaultConfig {
        sensor: sensor.into(),
        kind,
        t,
        bias: None,
        t_end: None,
        factor: None,
    }
}

/// Runs one sensor `s` (source `y`) over `signal(t)` for `n` samples; returns the measurements.
fn check(
    s: SensorConfig,
    faults: Vec<SensorFaultConfig>,
    seed: u64,
    n: usize,
    signal: impl Fn(f64) -> f64,
) -> Vec<f64> {
    let config = SensorSetConfig {
        seed,
        sensors: vec![s],
        faults,
    };
    let mut set = SensorSet::new(&config, &["y"]).expect("valid");
    let mut m = [0.0];
    (0..n)
        .map(|k| {
            let t = k as f64 * DT;
            set.step(t, &[signal(t)], &mut m).expect("sizes fit");
            m[0]
        })
        .collect()
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

#[test]
fn noise_has_the_configured_mean_and_deviation() {
    let n = 100_000;
    let s = SensorConfig {
        noise_std: 0.2,
        bias: 0.05,
        ..sensor("s", "y")
    };
    let m = check(s, vec![], 42, n, |_| 1.0);
    let (mean, std) = mean_std(&m);
    // Standard errors: σ/√N = 6.3e-4 for the mean, σ/√(2N) = 4.5e-4 for σ; allow ~5 of them.
    println!("N = {n}: mean {mean:.5} (want 1.05), σ {std:.5} (want 0.2)");
    assert!((mean - 1.05).abs() < 3e-3, "mean {mean}");
    assert!((std - 0.2).abs() < 2.5e-3, "std {std}");
    // Gaussian tails: about 4.55% beyond 2σ.
    let beyond = m.iter().filter(|x| (*x - 1.05).abs() > 0.4).count() as f64 / n as f64;
    println!("fraction beyond 2σ: {beyond:.4} (want 0.0455)");
    assert!((beyond - 0.0455).abs() < 3e-3);
}

#[test]
fn the_same_seed_gives_the_same_sequence_and_another_seed_another() {
    let s = || SensorConfig {
        noise_std: 1.0,
        ..sensor("s", "y")
    };
    let a = check(s(), vec![], 7, 1000, |_| 0.0);
    let b = check(s(), vec![], 7, 1000, |_| 0.0);
    let c = check(s(), vec![], 8, 1000, |_| 0.0);
    assert_eq!(a, b);
    assert!(a.iter().zip(&c).all(|(x, y)| x != y));
    // Two sensors in one set draw from different streams.
    let config = SensorSetConfig {
        seed: 7,
        sensors: vec![
            s(),
            SensorConfig {
                name: "t".into(),
                ..s()
            },
        ],
        faults: vec![],
    };
    let mut set = SensorSet::new(&config, &["y"]).expect("valid");
    let mut m = [0.0; 2];
    set.step(0.0, &[0.0], &mut m).expect("sizes fit");
    assert_eq!(m[0], a[0]);
    assert_ne!(m[0], m[1]);
    // Reset rewinds.
    for k in 1..10 {
        set.step(k as f64 * DT, &[0.0], &mut m).expect("sizes fit");
    }
    set.reset();
    set.step(0.0, &[0.0], &mut m).expect("sizes fit");
    assert_eq!(m[0], a[0]);
}

#[test]
fn bias_is_added() {
    let s = SensorConfig {
        bias: -0.3,
        ..sensor("s", "y")
    };
    let m = check(s, vec![], 0, 100, |t| t.sin());
    for (k, v) in m.iter().enumerate() {
        assert_eq!(*v, (k as f64 * DT).sin() - 0.3);
    }
}

#[test]
fn quantisation_gives_multiples_of_the_step_within_half_a_step() {
    let q = 0.01;
    let s = SensorConfig {
        quantum: q,
        noise_std: 0.05,
        ..sensor("s", "y")
    };
    let unquantised = check(
        SensorConfig {
            quantum: 0.0,
            ..s.clone()
        },
        vec![],
        3,
        5000,
        |t| (3.0 * t).sin(),
    );
    let m = check(s, vec![], 3, 5000, |t| (3.0 * t).sin());
    let mut worst: f64 = 0.0;
    for (v, raw) in m.iter().zip(&unquantised) {
        let k = v / q;
        assert!((k - k.round()).abs() < 1e-9, "{v} is not a multiple of {q}");
        worst = worst.max((v - raw).abs());
    }
    println!(
        "quantisation {q}: worst error {worst:.6} (bound {})",
        q / 2.0
    );
    assert!(worst <= q / 2.0 + 1e-12);
    assert!(
        worst > 0.45 * q,
        "the error should come close to the bound over 5000 samples"
    );
}

#[test]
fn delay_returns_the_input_d_samples_earlier() {
    for d in [0usize, 1, 5, 37] {
        let s = SensorConfig {
            delay_samples: d as u32,
            ..sensor("s", "y")
        };
        let m = check(s, vec![], 0, 200, |t| t * t + 1.0);
        for (k, v) in m.iter().enumerate() {
            let src = k.saturating_sub(d) as f64 * DT;
            assert_eq!(*v, src * src + 1.0, "d = {d}, k = {k}");
        }
    }
}

#[test]
fn a_stuck_sensor_holds_the_value_of_the_fault_time() {
    let t_f = 0.5; // sample 64
    let m = check(
        sensor("s", "y"),
        vec![fault("s", SensorFaultKind::Stuck, t_f)],
        0,
        128,
        |t| 2.0 * t,
    );
    for (k, v) in m.iter().enumerate() {
        let t = k as f64 * DT;
        let want = if t < t_f { 2.0 * t } else { 2.0 * t_f };
        assert_eq!(*v, want, "k = {k}");
    }
    // With noise, the held value is the noisy sample of the fault time.
    let noisy = SensorConfig {
        noise_std: 0.1,
        ..sensor("s", "y")
    };
    let free = check(noisy.clone(), vec![], 5, 128, |_| 0.0);
    let stuck = check(
        noisy,
        vec![fault("s", SensorFaultKind::Stuck, t_f)],
        5,
        128,
        |_| 0.0,
    );
    assert_eq!(stuck[..=64], free[..=64]);
    assert!(stuck[64..].iter().all(|v| *v == free[64]));
}

#[test]
fn a_bias_jump_acts_from_its_time_on() {
    let f = SensorFaultConfig {
        bias: Some(0.25),
        ..fault("s", SensorFaultKind::BiasJump, 0.25)
    };
    let s = SensorConfig {
        bias: 0.1,
        ..sensor("s", "y")
    };
    let m = check(s, vec![f], 0, 100, |_| 1.0);
    for (k, v) in m.iter().enumerate() {
        let want = if k < 32 { 1.1 } else { 1.35 };
        assert!((v - want).abs() < 1e-15, "k = {k}: {v} vs {want}");
    }
}

#[test]
fn a_noise_burst_multiplies_sigma_inside_its_window_only() {
    let f = SensorFaultConfig {
        t_end: Some(0.75),
        factor: Some(10.0),
        ..fault("s", SensorFaultKind::NoiseBurst, 0.25)
    };
    let s = SensorConfig {
        noise_std: 0.01,
        ..sensor("s", "y")
    };
    let free = check(s.clone(), vec![], 9, 128, |_| 0.0);
    let burst = check(s, vec![f], 9, 128, |_| 0.0);
    for k in 0..128 {
        let inside = (32..=96).contains(&k);
        let want = if inside { 10.0 * free[k] } else { free[k] };
        assert!(
            (burst[k] - want).abs() < 1e-15,
            "k = {k}: {} vs {want}",
            burst[k]
        );
    }
}

#[test]
fn a_set_maps_named_outputs_to_measurements_in_order() {
    let config = SensorSetConfig {
        seed: 0,
        sensors: vec![
            SensorConfig {
                bias: 1.0,
                ..sensor("r_gyro", "r")
            },
            sensor("p_gyro", "p"),
        ],
        faults: vec![],
    };
    let mut set = SensorSet::new(&config, &["p", "q", "r"]).expect("valid");
    assert_eq!(set.names(), ["r_gyro", "p_gyro"]);
    let mut m = [0.0; 2];
    set.step(0.0, &[10.0, 20.0, 30.0], &mut m)
        .expect("sizes fit");
    assert_eq!(m, [31.0, 10.0]);
    let err = set
        .step(0.0, &[10.0, 20.0], &mut m)
        .expect_err("two outputs for three");
    assert_eq!((err.what, err.expected, err.found), ("y", 3, 2));
}

/// A sensor under faults injected from outside (`set_injected`) over samples `from..until`, and
/// its clean twin; returns both measurement series.
fn injected(
    s: SensorConfig,
    fault: aeroloop_components::sensors::InjectedSensorFault,
    from: usize,
    until: usize,
    n: usize,
    signal: impl Fn(f64) -> f64,
) -> (Vec<f64>, Vec<f64>) {
    let config = SensorSetConfig {
        seed: 9,
        sensors: vec![s],
        faults: vec![],
    };
    let mut set = SensorSet::new(&config, &["y"]).expect("valid");
    let mut twin = set.clone();
    let (mut m, mut c) = ([0.0], [0.0]);
    let mut out = (Vec::new(), Vec::new());
    for k in 0..n {
        if k == from {
            assert!(set.set_injected(0, Some(fault)));
        }
        if k == until {
            assert!(set.set_injected(0, None));
        }
        // The same fault again changes nothing (a stuck sensor keeps its value).
        if k > from && k < until {
            assert!(set.set_injected(0, Some(fault)));
        }
        let t = k as f64 * DT;
        set.step(t, &[signal(t)], &mut m).expect("sizes fit");
        twin.step(t, &[signal(t)], &mut c).expect("sizes fit");
        out.0.push(m[0]);
        out.1.push(c[0]);
    }
    out
}

#[test]
fn faults_injected_from_outside_act_exactly_while_they_are_in_force() {
    use aeroloop_components::sensors::InjectedSensorFault;
    let noisy = SensorConfig {
        noise_std: 0.1,
        ..sensor("q", "y")
    };
    let ramp = |t: f64| 2.0 * t;
    // Bias: exactly the clean measurement plus the bias in samples 100..200, equal outside
    // (the noise stream is drawn every sample, so it stays aligned).
    let (m, c) = injected(
        noisy.clone(),
        InjectedSensorFault::Bias(0.5),
        100,
        200,
        300,
        ramp,
    );
    for k in 0..300 {
        let want = if (100..200).contains(&k) {
            c[k] + 0.5
        } else {
            c[k]
        };
        assert!(
            (m[k] - want).abs() < 1e-12,
            "sample {k}: {} against {want}",
            m[k]
        );
    }
    // Noise: the clean measurement's deviation from the signal times the factor.
    let (m, c) = injected(
        noisy.clone(),
        InjectedSensorFault::Noise(10.0),
        100,
        200,
        300,
        ramp,
    );
    for k in 0..300 {
        let t = k as f64 * DT;
        let factor = if (100..200).contains(&k) { 10.0 } else { 1.0 };
        let want = ramp(t) + factor * (c[k] - ramp(t));
        assert!(
            (m[k] - want).abs() < 1e-9,
            "sample {k}: {} against {want}",
            m[k]
        );
    }
    // Stuck: the measurement of sample 100 until 200, then the clean one again.
    let (m, c) = injected(noisy, InjectedSensorFault::Stuck, 100, 200, 300, ramp);
    for k in 0..300 {
        let want = if (100..200).contains(&k) {
            c[100]
        } else {
            c[k]
        };
        assert_eq!(m[k], want, "sample {k}");
    }
    // A sensor that is not there is said to be not there.
    let config = SensorSetConfig {
        seed: 0,
        sensors: vec![sensor("q", "y")],
        faults: vec![],
    };
    let mut set = SensorSet::new(&config, &["y"]).expect("valid");
    assert!(!set.set_injected(1, Some(InjectedSensorFault::Stuck)));
}
