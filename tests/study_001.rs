//! Study 001 (OCM with singular perturbation for slow actuators) reproduced on the real process
//! group, and the determinism of lockstep runs.
//!
//! Every run here is the full 100 s deploy scenario as a user runs it: six processes over iceoryx2.
//! The runs are made once per test binary (they take seconds each) and shared by the tests.
mod common;

use aeroloop_runtime::log::{export_csv, ExportOptions, LogReader, Summary};
use aeroloop_schemas::record::Record;
use common::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

struct Runs {
    ocm: PathBuf,
    ocm_again: PathBuf,
    ocm_in_process: PathBuf,
    mrac: PathBuf,
    unmodified: PathBuf,
    dir: PathBuf,
}

/// Runs a deploy scenario multi-process; asserts success and that nothing of the run is left.
fn lockstep(scenario: &str, dir: &Path, log_name: &str, extra: &[&str]) -> PathBuf {
    let guard = RunGuard::new("s001");
    let log = dir.join(log_name);
    let out = run(
        &root().join("deploy").join(scenario),
        &guard.run,
        &log,
        extra,
    );
    assert!(out.status.success(), "{scenario}: {}", text(&out));
    assert_clean(&guard.run);
    log
}

fn runs() -> &'static Runs {
    static RUNS: OnceLock<Runs> = OnceLock::new();
    RUNS.get_or_init(|| {
        let dir = scratch("study-001");
        Runs {
            ocm: lockstep("scalar-ocm.toml", &dir, "ocm.alog", &[]),
            ocm_again: lockstep("scalar-ocm.toml", &dir, "ocm-again.alog", &[]),
            ocm_in_process: lockstep(
                "scalar-ocm.toml",
                &dir,
                "ocm-in-process.alog",
                &["--in-process"],
            ),
            mrac: lockstep("scalar-mrac.toml", &dir, "mrac.alog", &[]),
            unmodified: lockstep("scalar-unmodified.toml", &dir, "unmodified.alog", &[]),
            dir: dir.until_exit(),
        }
    })
}

/// RMS and max tracking error and max |u_c| of a summary (present in every controller run).
fn figures(s: &Summary) -> (f64, f64, f64) {
    let t = &s.tracking;
    match (t.rms_e, t.max_abs_e, t.max_abs_u_c) {
        (Some(rms), Some(max), Some(u)) => (rms, max, u),
        other => panic!("a controller run has tracking figures, got {other:?}"),
    }
}

fn summary(log: &Path) -> Summary {
    let s = Summary::from_path(log).expect("log reads");
    assert!(s.tail.is_clean(), "{}: {:?}", log.display(), s.tail);
    assert_eq!(
        s.ticks,
        100_001,
        "{}: every tick of 100 s at 1 kHz is logged",
        log.display()
    );
    s
}

/// The peak |u_c| over the first `until_s` seconds and the total variation over the run, computed
/// from the log's command records (independently of the summary).
fn control_effort(log: &Path, until_s: f64) -> (f64, f64) {
    let mut reader = LogReader::open(log).expect("log opens");
    let (mut peak, mut tv, mut last) = (0.0f64, 0.0f64, None::<f64>);
    for entry in reader.records() {
        if let Record::ActuatorCommand(c) = entry.expect("record").record {
            let u = c.u_c[0];
            if (c.header.sample_time_ns as f64) * 1e-9 <= until_s {
                peak = peak.max(u.abs());
            }
            if let Some(l) = last {
                tv += (u - l).abs();
            }
            last = Some(u);
        }
    }
    (peak, tv)
}

#[test]
fn slow_actuator_command_tracks_the_reference_model() {
    let s = summary(&runs().ocm);
    let (rms, max, u) = figures(&s);
    eprintln!("scalar-ocm: RMS e {rms:.4}, max |e| {max:.4}, max |u_c| {u:.3}");
    // r = sin t through a_m = -5 gives x_m of amplitude ~0.2 (RMS ~0.14); tracking within 0.04 RMS
    // means the plant follows the model to better than a third of its own size (measured: ~0.03).
    assert!(rms < 0.04, "RMS tracking error {rms}");
    assert!(max < 0.15, "max tracking error {max}");
    assert_eq!(
        s.tracking.telemetry_samples, 10_001,
        "controller at 100 Hz for 100 s"
    );
}

#[test]
fn unmodified_command_does_not_track() {
    let (ocm, _, _) = figures(&summary(&runs().ocm));
    let (unmod, _, _) = figures(&summary(&runs().unmodified));
    let ratio = unmod / ocm;
    eprintln!("RMS e: unmodified {unmod:.4}, slow-actuator {ocm:.4}, ratio {ratio:.1}");
    assert!(
        ratio > 3.0,
        "the unmodified command should track several times worse (ratio {ratio})"
    );
}

#[test]
fn mrac_has_a_larger_initial_control_transient_than_ocm() {
    let (ocm_peak, ocm_tv) = control_effort(&runs().ocm, 10.0);
    let (mrac_peak, mrac_tv) = control_effort(&runs().mrac, 10.0);
    let mrac = summary(&runs().mrac);
    eprintln!(
        "max |u_c| in 0-10 s: MRAC {mrac_peak:.3}, OCM {ocm_peak:.3} (ratio {:.2}); total variation: MRAC {mrac_tv:.1}, OCM {ocm_tv:.1} (ratio {:.2})",
        mrac_peak / ocm_peak,
        mrac_tv / ocm_tv
    );
    // The summary's own figures agree with the independent count.
    assert!((mrac.tracking.control_tv - mrac_tv).abs() < 1e-6 * mrac_tv);
    assert!(
        mrac_peak > 1.7 * ocm_peak,
        "MRAC peak {mrac_peak} vs OCM {ocm_peak}"
    );
    assert!(
        mrac_tv > 2.0 * ocm_tv,
        "MRAC total variation {mrac_tv} vs OCM {ocm_tv}"
    );
}

#[test]
fn two_lockstep_runs_are_byte_identical_but_for_wall_clock() {
    let r = runs();
    let (a, b) = (record_bytes(&r.ocm), record_bytes(&r.ocm_again));
    assert!(
        a.len() > 1_000_000,
        "a 100 s run logs megabytes ({} bytes)",
        a.len()
    );
    assert!(
        a == b,
        "deterministic records differ between two lockstep runs"
    );
    // The wall-clock records themselves do differ: the comparison above is not vacuous.
    let walls = |p: &Path| {
        let mut rd = LogReader::open(p).expect("open");
        let mut v = Vec::new();
        while let Some(e) = rd.next_raw().expect("raw") {
            if e.raw.is_wall_clock() {
                v.extend_from_slice(e.framed);
            }
        }
        v
    };
    assert_ne!(walls(&r.ocm), walls(&r.ocm_again));

    let (ca, cb) = (r.dir.join("csv-a"), r.dir.join("csv-b"));
    let ea = export_csv(&r.ocm, &ca, ExportOptions::default()).expect("export a");
    let eb = export_csv(&r.ocm_again, &cb, ExportOptions::default()).expect("export b");
    assert_eq!(ea.files.len(), eb.files.len());
    assert!(ea.files.len() >= 7, "every topic with samples is exported");
    for (fa, fb) in ea.files.iter().zip(&eb.files) {
        let (ta, tb) = (
            std::fs::read(&fa.path).expect("csv a"),
            std::fs::read(&fb.path).expect("csv b"),
        );
        assert!(ta == tb, "{} differs between the runs", fa.path.display());
    }
}

#[test]
fn multi_process_and_in_process_give_identical_records() {
    let r = runs();
    let (mp, ip) = (record_bytes(&r.ocm), record_bytes(&r.ocm_in_process));
    assert_eq!(mp.len(), ip.len(), "same number of record bytes");
    assert!(mp == ip, "multi-process and in-process records differ");
    let h = LogReader::open(&r.ocm_in_process)
        .expect("ip")
        .header()
        .clone();
    assert_eq!(h.provenance.mode, "in-process");
}
