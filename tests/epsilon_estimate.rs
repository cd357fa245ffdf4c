//! Study 001's flight-application estimator on the process group: the actuator slowness ε is
//! identified online by the estimator node (least squares, eqs. 96-97) from the previous tick's
//! command and surface, and the slow-actuator controller takes ε̂ in place of its wrong guess.
mod common;

use aeroloop_runtime::log::{LogReader, Summary};
use aeroloop_schemas::record::Record;
use common::*;
use std::path::Path;

/// (sample time, ε̂) of every estimate in the log.
fn epsilon_hat(log: &Path) -> Vec<(f64, f64)> {
    let mut reader = LogReader::open(log).expect("log");
    let mut out = Vec::new();
    for e in reader.records() {
        if let Record::Estimate(est) = e.expect("record").record {
            if let Some(&eps) = est.parameters().first() {
                out.push((est.header.sample_time_ns as f64 * 1e-9, eps));
            }
        }
    }
    out
}

fn rms_e(log: &Path) -> f64 {
    let s = Summary::from_path(log).expect("summary");
    assert!(s.tail.is_clean());
    s.tracking.rms_e.expect("tracking figures")
}

#[test]
fn the_estimator_identifies_epsilon_and_the_controller_recovers_tracking() {
    let dir = scratch("epsilon");
    let text =
        std::fs::read_to_string(root().join("deploy/scalar-ocm-epsilon.toml")).expect("scenario");
    // The truth is the actuator's ε; the controller and the estimator start from 0.3.
    let truth = 0.1;
    assert!(
        text.contains("epsilon = 0.1             # the truth"),
        "the scenario's true ε changed"
    );
    assert!(
        text.contains("initial_epsilon = 0.3") && text.contains("epsilon_source = \"estimator\"")
    );

    let estimating = run_ok(&dir, "estimating", &text, &[]);
    let history = epsilon_hat(&estimating);
    assert_eq!(history.len(), 10_001, "an estimate every 10 ms for 100 s");
    assert!(
        (history[0].1 - 0.3).abs() < 1e-12,
        "starts from the initial guess"
    );
    let at = |t: f64| {
        history
            .iter()
            .find(|(ts, _)| *ts >= t)
            .map(|(_, e)| *e)
            .expect("estimate at t")
    };
    let (e1, e_end) = (at(1.0), history[history.len() - 1].1);
    eprintln!(
        "ε̂: {:.5} at 0.5 s, {e1:.5} at 1 s, {:.6} at 10 s, {e_end:.6} at 100 s (truth {truth})",
        at(0.5),
        at(10.0)
    );
    assert!(
        (e1 - truth).abs() < 0.02 * truth,
        "within 2 % after 1 s: {e1}"
    );
    assert!(
        (e_end - truth).abs() < 1e-3 * truth,
        "within 0.1 % at the end: {e_end}"
    );

    // The same run with the controller stuck on its wrong guess tracks markedly worse.
    let fixed = run_ok(
        &dir,
        "fixed-guess",
        &text.replace(
            "epsilon_source = \"estimator\"",
            "epsilon_source = \"config\"",
        ),
        &[],
    );
    let (with_estimate, with_guess) = (rms_e(&estimating), rms_e(&fixed));
    eprintln!("RMS e: {with_estimate:.4} with ε̂, {with_guess:.4} with the fixed guess ε = 0.3");
    assert!(with_estimate < 0.04, "tracking with ε̂: {with_estimate}");
    assert!(
        with_guess > 2.0 * with_estimate,
        "the wrong guess must track worse: {with_guess} vs {with_estimate}"
    );

    // The new links (the estimator's view of the previous tick) keep both modes identical.
    let in_process = run_ok(&dir, "in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&estimating) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}
