//! Sensor models in the plant node, on the process group: seeded noise is deterministic for a seed
//! (and the same in-process), differs for another seed, and a scheduled stuck-sensor fault holds the
//! measurement from its time on while the loop keeps flying.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use common::*;
use std::path::Path;

const SENSORS: &str = r#"
[sensors]
seed = 7
sensors = [
  { name = "p_gyro", source = "p", noise_std = 0.002 },
  { name = "q_gyro", source = "q", noise_std = 0.002, quantum = 0.0005 },
  { name = "r_gyro", source = "r", noise_std = 0.002 },
]
faults = [{ sensor = "q_gyro", kind = "stuck", t = 20.0 }]
"#;

fn scenario(seed: u64) -> String {
    let base =
        std::fs::read_to_string(root().join("deploy/linear-3axis-ocm.toml")).expect("scenario");
    format!(
        "{base}\n{}",
        SENSORS.replace("seed = 7", &format!("seed = {seed}"))
    )
}

/// (t, measurements) of every sensors sample.
fn measurements(log: &Path) -> Vec<(f64, Vec<f64>)> {
    let mut reader = LogReader::open(log).expect("log");
    reader
        .records()
        .filter_map(|e| match e.expect("record").record {
            Record::Sensors(s) => {
                Some((s.header.sample_time_ns as f64 * 1e-9, s.values().to_vec()))
            }
            _ => None,
        })
        .collect()
}

#[test]
fn seeded_sensor_noise_and_a_stuck_gyro_in_the_loop() {
    let dir = scratch("sensors-in-loop");
    let a = run_ok(&dir, "seed7", &scenario(7), &[]);
    let m = measurements(&a);
    assert_eq!(m.len(), 40_001);
    assert!(m.iter().all(|(_, v)| v.len() == 3), "three gyros");

    // q_gyro is quantised to 0.0005 and stuck from 20 s: one value ever after, varying before.
    let after: Vec<f64> = m
        .iter()
        .filter(|(t, _)| *t > 20.001)
        .map(|(_, v)| v[1])
        .collect();
    assert!(
        after.windows(2).all(|w| w[0].to_bits() == w[1].to_bits()),
        "q_gyro holds after the fault"
    );
    let before: Vec<f64> = m
        .iter()
        .filter(|(t, _)| *t > 10.0 && *t < 19.9)
        .map(|(_, v)| v[1])
        .collect();
    assert!(
        before.windows(2).any(|w| w[0] != w[1]),
        "q_gyro moves before the fault"
    );
    assert!(
        before
            .iter()
            .all(|q| ((q / 0.0005).round() * 0.0005 - q).abs() < 1e-12),
        "quantised"
    );
    // p_gyro keeps measuring (noise σ = 0.002 on a slowly varying rate).
    let p_after: Vec<f64> = m
        .iter()
        .filter(|(t, _)| *t > 20.001)
        .map(|(_, v)| v[0])
        .collect();
    assert!(p_after.windows(2).filter(|w| w[0] != w[1]).count() > p_after.len() / 2);

    // The same seed in-process gives the same records; another seed other noise.
    let ip = run_ok(&dir, "seed7-in-process", &scenario(7), &["--in-process"]);
    assert!(
        record_bytes(&a) == record_bytes(&ip),
        "seeded noise must be deterministic across modes"
    );
    let b = run_ok(&dir, "seed8", &scenario(8), &[]);
    let mb = measurements(&b);
    let differing = m
        .iter()
        .zip(&mb)
        .filter(|((_, x), (_, y))| x[0] != y[0])
        .count();
    assert!(
        differing > 30_000,
        "another seed, other noise ({differing} of 40001 differ)"
    );
}

#[test]
fn a_sensor_on_a_missing_output_is_refused() {
    let dir = scratch("sensors-bad");
    let text = scenario(7).replace("source = \"q\"", "source = \"alpha\"");
    let path = write(&dir, "bad.toml", &text);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("sensors.sensors[1].source") && err.contains("alpha"),
        "{err}"
    );
}
