//! Study 000's two failure flights on the nonlinear F-16, on the process group: after the aft CG
//! shift ([A]) and after the jammed left stabilator ([B]) the OCM-augmented inner loop keeps the
//! rate tracking error bounded and smaller than the baseline alone (the same scenario without
//! `augmentation`), the aircraft stays within α and Vt bounds, and multi-process records equal
//! in-process ones byte for byte. Bad scenarios are refused by `aeroloop check`.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use common::*;
use std::path::Path;

/// What a flight did, from its log: RMS of the rate errors (telemetry `e`, rad/s) before and
/// after the failure time, and the excursions of the plant's states (sensors, exact here).
#[derive(Debug)]
struct Flight {
    /// RMS pitch-rate error before / after the failure.
    q_before: f64,
    q_after: f64,
    /// RMS roll-rate error after the failure.
    p_after: f64,
    /// RMS over all three axes after the failure.
    all_after: f64,
    /// Largest |α − α_trim| before / after the failure, deg.
    dalpha_before_deg: f64,
    dalpha_after_deg: f64,
    /// α range over the flight, deg.
    alpha_min_deg: f64,
    alpha_max_deg: f64,
    /// Vt range over the flight, ft/s.
    vt_min: f64,
    vt_max: f64,
    /// Largest |φ| after the failure, deg.
    phi_after_deg: f64,
    /// Largest |β| over the flight, deg.
    beta_max_deg: f64,
    /// Whether every telemetry sample had adaptation on.
    adapting: bool,
    /// Whether any telemetry sample had adaptation on.
    ever_adapting: bool,
    /// Frames in which the plant's state would have gone non-finite (nothing published).
    non_finite_frames: u64,
    /// The first surface's position in the last surface sample, deg from trim.
    last_surface0: f64,
}

fn fly(log: &Path, t_fail: f64) -> Flight {
    let mut reader = LogReader::open(log).expect("log");
    let mut f = Flight {
        q_before: 0.0,
        q_after: 0.0,
        p_after: 0.0,
        all_after: 0.0,
        dalpha_before_deg: 0.0,
        dalpha_after_deg: 0.0,
        alpha_min_deg: f64::INFINITY,
        alpha_max_deg: f64::NEG_INFINITY,
        vt_min: f64::INFINITY,
        vt_max: f64::NEG_INFINITY,
        phi_after_deg: 0.0,
        beta_max_deg: 0.0,
        adapting: true,
        ever_adapting: false,
        non_finite_frames: 0,
        last_surface0: f64::NAN,
    };
    let (mut nb, mut na) = (0usize, 0usize);
    let mut alpha_trim = None;
    for e in reader.records() {
        match e.expect("record").record {
            Record::ControllerTelemetry(t) => {
                let ts = t.header.sample_time_ns as f64 * 1e-9;
                let (p, q, r) = (t.e[0], t.e[1], t.e[2]);
                if ts < t_fail {
                    f.q_before += q * q;
                    nb += 1;
                } else {
                    f.q_after += q * q;
                    f.p_after += p * p;
                    f.all_after += p * p + q * q + r * r;
                    na += 1;
                }
                f.adapting &= t.adaptation_on == 1;
                f.ever_adapting |= t.adaptation_on == 1;
            }
            Record::Sensors(s) => {
                let ts = s.header.sample_time_ns as f64 * 1e-9;
                let y = s.values();
                if y.is_empty() {
                    // A frame the plant published nothing in: its state would have gone
                    // non-finite (a departure beyond any physical state; event output_non_finite).
                    f.non_finite_frames += 1;
                    continue;
                }
                assert_eq!(y.len(), 13, "the F-16 publishes its 13 states");
                let (vt, alpha, beta, phi) = (
                    y[0],
                    y[1].to_degrees(),
                    y[2].to_degrees(),
                    y[3].to_degrees(),
                );
                let a0 = *alpha_trim.get_or_insert(alpha);
                if ts < t_fail {
                    f.dalpha_before_deg = f.dalpha_before_deg.max((alpha - a0).abs());
                } else {
                    f.dalpha_after_deg = f.dalpha_after_deg.max((alpha - a0).abs());
                    f.phi_after_deg = f.phi_after_deg.max(phi.abs());
                }
                f.alpha_min_deg = f.alpha_min_deg.min(alpha);
                f.alpha_max_deg = f.alpha_max_deg.max(alpha);
                f.vt_min = f.vt_min.min(vt);
                f.vt_max = f.vt_max.max(vt);
                f.beta_max_deg = f.beta_max_deg.max(beta.abs());
            }
            Record::SurfacePositions(s) => {
                if let Some(u) = s.values().first() {
                    f.last_surface0 = *u;
                }
            }
            _ => {}
        }
    }
    assert!(nb > 0 && na > 0, "telemetry before and after {t_fail} s");
    f.q_before = (f.q_before / nb as f64).sqrt();
    f.q_after = (f.q_after / na as f64).sqrt();
    f.p_after = (f.p_after / na as f64).sqrt();
    f.all_after = (f.all_after / (3 * na) as f64).sqrt();
    f
}

/// The deploy scenario's text and the same without the adaptive augmentation (the baseline
/// alone): every `[controller.inner_loop.augmentation.*]` table is the end of the file.
fn with_and_without(name: &str) -> (String, String) {
    let text = std::fs::read_to_string(root().join("deploy").join(name)).expect("scenario");
    let cut = text
        .find("[controller.inner_loop.augmentation.law]")
        .expect("the scenario has an augmentation");
    let tail = &text[cut..];
    assert!(
        !tail.contains("\n[run]") && !tail.contains("[plant]"),
        "the augmentation is no longer the file's last section"
    );
    let baseline = text[..cut].to_string();
    (text, baseline)
}

/// Flies `name` with and without augmentation on the process group and in-process, checks the
/// records agree, and returns (OCM, baseline).
fn flights(name: &str, tag: &str) -> (Flight, Flight) {
    let dir = scratch(tag);
    let (ocm_text, base_text) = with_and_without(name);
    assert!(ocm_text.contains("at_s = 13.0") || ocm_text.contains("t = 13.0"));
    let ocm = run_ok(&dir, "ocm", &ocm_text, &[]);
    let base = run_ok(&dir, "baseline", &base_text, &[]);
    let in_process = run_ok(&dir, "ocm-in-process", &ocm_text, &["--in-process"]);
    assert!(
        record_bytes(&ocm) == record_bytes(&in_process),
        "{name}: multi-process and in-process records differ"
    );
    let (o, b) = (fly(&ocm, 13.0), fly(&base, 13.0));
    eprintln!("{name}\n  OCM      {o:?}\n  baseline {b:?}");
    assert!(
        o.adapting,
        "the OCM run adapts throughout (never switched off)"
    );
    assert!(!b.ever_adapting, "the baseline run has no augmentation");
    (o, b)
}

/// The OCM aircraft does not depart: α stays in the linear range around its 3.66° trim, Vt
/// within 100 ft/s of 528 ft/s, sideslip small.
fn assert_no_departure(name: &str, f: &Flight) {
    assert!(
        f.alpha_min_deg > -2.0 && f.alpha_max_deg < 10.0,
        "{name}: α {}..{}°",
        f.alpha_min_deg,
        f.alpha_max_deg
    );
    assert!(
        f.vt_min > 428.0 && f.vt_max < 628.0,
        "{name}: Vt {}..{} ft/s",
        f.vt_min,
        f.vt_max
    );
    assert!(f.beta_max_deg < 2.0, "{name}: |β| {}°", f.beta_max_deg);
    assert_eq!(f.non_finite_frames, 0, "{name}: the state stays finite");
}

#[test]
fn ocm_holds_the_pitch_rate_through_the_aft_cg_shift() {
    let (o, b) = flights("f16-ocm-aft-cg.toml", "f16-aft-cg");
    // Healthy, both track the reference model closely (measured: OCM 0.0036, baseline 0.0049).
    assert!(o.q_before < 0.01 && b.q_before < 0.01, "{o:?} {b:?}");
    // After the shift the baseline alone stays stable but tracks about three times worse (the
    // paper's "stable, low damping": with A₁₂ inverted on the deviations from trim it no longer
    // departs, as it did without); OCM follows the commanded pitch rate (measured RMS 0.0141 vs
    // 0.0419, |Δα| 3.0° vs 4.4°).
    assert!(o.q_after < 0.03, "OCM after: {}", o.q_after);
    assert!(
        b.q_after > 2.0 * o.q_after,
        "after: OCM {} vs baseline {}",
        o.q_after,
        b.q_after
    );
    assert!(o.dalpha_after_deg < 5.0, "OCM |Δα| {}", o.dalpha_after_deg);
    assert!(
        b.dalpha_after_deg > 1.2 * o.dalpha_after_deg,
        "|Δα| OCM {} vs baseline {}",
        o.dalpha_after_deg,
        b.dalpha_after_deg
    );
    assert_no_departure("aft CG, OCM", &o);
    assert_eq!(
        b.non_finite_frames, 0,
        "the baseline alone stays finite too"
    );
}

#[test]
fn ocm_flies_the_jammed_left_stabilator() {
    let (o, b) = flights("f16-ocm-stab-jam.toml", "f16-stab-jam");
    // The left half is jammed exactly at +2.5° from trim in both runs.
    assert_eq!(o.last_surface0, 2.5);
    assert_eq!(b.last_surface0, 2.5);
    assert!(o.q_before < 0.01 && b.q_before < 0.01, "{o:?} {b:?}");
    // The jam rolls the aircraft through the split-tail asymmetry; the baseline's integrators
    // hold it, OCM better (measured RMS after: q 0.0138 vs 0.0232, p 0.0185 vs 0.0343).
    assert!(o.all_after < 0.02, "OCM after: {}", o.all_after);
    assert!(
        o.all_after < 0.75 * b.all_after,
        "after: OCM {} vs baseline {}",
        o.all_after,
        b.all_after
    );
    assert!(o.q_after < 0.75 * b.q_after && o.p_after < 0.75 * b.p_after);
    assert!(
        o.phi_after_deg < b.phi_after_deg,
        "|φ| OCM {} vs baseline {}",
        o.phi_after_deg,
        b.phi_after_deg
    );
    assert_no_departure("stabilator jam, OCM", &o);
}

/// `aeroloop check` on `text`: exit code 2 and the stderr naming `key`.
fn refused(dir: &Path, name: &str, text: &str, key: &str) {
    let path = write(dir, name, text);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(key), "{key} not named: {err}");
}

#[test]
fn bad_f16_scenarios_are_refused_by_check() {
    let dir = scratch("f16-bad");
    let aft = std::fs::read_to_string(root().join("deploy/f16-ocm-aft-cg.toml")).expect("aft");
    let jam = std::fs::read_to_string(root().join("deploy/f16-ocm-stab-jam.toml")).expect("jam");
    let trim = "trim = { vt_ft_s = 528.1, altitude_ft = 15000.0, flight_path_deg = 0.0 }";
    assert!(aft.contains(trim) && jam.contains(trim));
    // Out of the envelope: above the thrust tables.
    refused(
        &dir,
        "high.toml",
        &aft.replace(trim, "trim = { vt_ft_s = 528.1, altitude_ft = 60000.0 }"),
        "plant.trim.altitude_ft",
    );
    // Inside the envelope but impossible: a 20° climb at 40,000 ft needs more than full thrust.
    refused(
        &dir,
        "climb.toml",
        &aft.replace(
            trim,
            "trim = { vt_ft_s = 600.0, altitude_ft = 40000.0, flight_path_deg = 20.0 }",
        ),
        "plant.trim: impossible trim",
    );
    // A failure on a surface the set does not have.
    let failure = "surface = \"elevator_left\", at_s = 13.0";
    assert!(jam.contains(failure));
    refused(
        &dir,
        "nosurface.toml",
        &jam.replace(failure, "surface = \"elevator_centre\", at_s = 13.0"),
        "actuator.failures[0].surface",
    );
    // A CG change off the chord.
    refused(
        &dir,
        "xcg.toml",
        &aft.replace("xcg = 0.40 }", "xcg = 1.40 }"),
        "plant.changes[0].xcg",
    );
    // The trim subtracted while the controller would fall back on raw (absolute) measurements.
    refused(
        &dir,
        "raw.toml",
        &aft.replace(
            "[nodes.controller]\n",
            "[nodes.controller]\non_estimate_lost = \"raw_measurements\"\n",
        ),
        "nodes.controller.on_estimate_lost",
    );
    // A trim to subtract from a plant that has none.
    let scalar = std::fs::read_to_string(root().join("deploy/scalar-ocm.toml")).expect("scalar");
    refused(
        &dir,
        "scalar-trim.toml",
        &format!("{scalar}\n[estimator]\nsubtract_trim = true\n"),
        "estimator.subtract_trim",
    );
}

#[test]
fn the_estimate_is_the_deviation_from_the_plants_trim() {
    // The inner loop inverts A₁₂ z on z = [Δα, Δβ] (Eq. (24)): the estimator subtracts the trim the
    // plant solved, so at the start (at trim) the estimate is zero where the sensors read the trim.
    let dir = scratch("f16-deviation");
    let log = run_ok(
        &dir,
        "jam",
        &std::fs::read_to_string(root().join("deploy/f16-ocm-stab-jam.toml"))
            .expect("scenario")
            .replace("duration_s = 40.0", "duration_s = 0.5"),
        &["--in-process"],
    );
    let mut reader = LogReader::open(&log).expect("log");
    let (mut sensors, mut estimate) = (None, None);
    for entry in reader.records() {
        match entry.expect("record").record {
            Record::Sensors(s) if sensors.is_none() => sensors = Some(s.values().to_vec()),
            Record::Estimate(e) if estimate.is_none() => estimate = Some(e.values().to_vec()),
            _ => {}
        }
    }
    let (y, x) = (sensors.expect("sensors"), estimate.expect("an estimate"));
    // vt, α and altitude at trim (528.1 ft/s, α_trim 3.66°, 15,000 ft); their deviations zero.
    assert!(
        (y[0] - 528.1).abs() < 1e-6 && (y[1].to_degrees() - 3.66).abs() < 0.01,
        "{y:?}"
    );
    assert!((y[11] - 15_000.0).abs() < 1e-6, "{y:?}");
    for i in [0, 1, 2, 11] {
        assert!(
            x[i].abs() < 1e-6,
            "estimate[{i}] = {} (sensors {})",
            x[i],
            y[i]
        );
    }
}
