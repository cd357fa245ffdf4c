//! Study 004's model identification adaptive control on the process group: the estimator node
//! identifies the linear short-period stand-in online and the MIAC controller node redesigns
//! R-S-T or GPC from the published θ̂ (deploy/linear-miac-rst.toml, deploy/linear-miac-gpc.toml).
//!
//! Known answers: the true discrete-time ARX coefficients are computed here, independently of the
//! code under test, from the scenario's continuous model `(A, B, C = [1 0])` and its scheduled
//! change, by a series matrix exponential of `[A B; 0 0] T` (zero-order hold at the loop's
//! period): `A(q⁻¹) = 1 − tr Φ q⁻¹ + det Φ q⁻²`, `B(q⁻¹) = Γ₁ q⁻¹ + (Φ₁₂Γ₂ − Φ₂₂Γ₁) q⁻²`.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use common::*;
use std::path::Path;

/// `exp(M)` by its Taylor series (the argument here has norm ≈ 0.1: 40 terms are exact to
/// round-off).
fn expm(m: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = m.len();
    let mut sum: Vec<Vec<f64>> = (0..n)
        .map(|i| (0..n).map(|j| f64::from(u8::from(i == j))).collect())
        .collect();
    let mut term = sum.clone();
    for k in 1..40 {
        term = (0..n)
            .map(|i| {
                (0..n)
                    .map(|j| (0..n).map(|l| term[i][l] * m[l][j]).sum::<f64>() / k as f64)
                    .collect()
            })
            .collect();
        for i in 0..n {
            for j in 0..n {
                sum[i][j] += term[i][j];
            }
        }
    }
    sum
}

/// `[a1, a2, b1, b2]` of the ZOH model of `ẋ = A x + B u`, `y = x₀`, at period `t`.
fn arx_of(a: [[f64; 2]; 2], b: [f64; 2], t: f64) -> [f64; 4] {
    let aug = vec![
        vec![a[0][0] * t, a[0][1] * t, b[0] * t],
        vec![a[1][0] * t, a[1][1] * t, b[1] * t],
        vec![0.0, 0.0, 0.0],
    ];
    let e = expm(&aug);
    let (phi, gam) = ([[e[0][0], e[0][1]], [e[1][0], e[1][1]]], [e[0][2], e[1][2]]);
    [
        -(phi[0][0] + phi[1][1]),
        phi[0][0] * phi[1][1] - phi[0][1] * phi[1][0],
        gam[0],
        phi[0][1] * gam[1] - phi[1][1] * gam[0],
    ]
}

/// The scenario's plant before and after its change, and the change time, read from its text.
fn true_models(text: &str) -> ([f64; 4], [f64; 4], f64, f64) {
    let v: toml::Value = toml::from_str(text).expect("scenario parses");
    let num = |x: &toml::Value| x.as_float().expect("a number");
    let rows = |x: &toml::Value| -> Vec<Vec<f64>> {
        x.as_array()
            .expect("rows")
            .iter()
            .map(|r| r.as_array().expect("row").iter().map(num).collect())
            .collect()
    };
    let plant = &v["plant"];
    let (a, b) = (rows(&plant["a"]), rows(&plant["b"]));
    assert_eq!(rows(&plant["c"]), [vec![1.0, 0.0], vec![0.0, 1.0]]);
    let change = &plant["changes"][0];
    let (da, k) = (rows(&change["delta_a"]), num(&change["b_scale"][0]));
    let period = 1.0 / num(&v["scheduler"]["base_rate_hz"]);
    let a0 = [[a[0][0], a[0][1]], [a[1][0], a[1][1]]];
    let a1 = [
        [a[0][0] + da[0][0], a[0][1] + da[0][1]],
        [a[1][0] + da[1][0], a[1][1] + da[1][1]],
    ];
    (
        arx_of(a0, [b[0][0], b[1][0]], period),
        arx_of(a1, [k * b[0][0], k * b[1][0]], period),
        num(&change["t"]),
        period,
    )
}

/// Largest per-parameter relative error `|θ̂ᵢ − θᵢ| / |θᵢ|`.
fn rel_err(est: &[f64], truth: &[f64; 4]) -> f64 {
    assert_eq!(est.len(), 4, "four parameters published");
    est.iter()
        .zip(truth)
        .map(|(e, t)| (e - t).abs() / t.abs())
        .fold(0.0, f64::max)
}

/// Per estimate: (t, θ̂, flags); per telemetry: (t, e, redesign counter).
type Series = (Vec<(f64, Vec<f64>, u32)>, Vec<(f64, f64, f64)>);

fn series(log: &Path) -> Series {
    let mut reader = LogReader::open(log).expect("log");
    let (mut est, mut tel) = (Vec::new(), Vec::new());
    for e in reader.records() {
        match e.expect("record").record {
            Record::Estimate(s) => est.push((
                s.header.sample_time_ns as f64 * 1e-9,
                s.parameters().to_vec(),
                s.estimate_flags,
            )),
            Record::ControllerTelemetry(t) => {
                tel.push((t.header.sample_time_ns as f64 * 1e-9, t.e[0], t.u_ad_norm))
            }
            _ => {}
        }
    }
    (est, tel)
}

/// The earliest time after which every estimate of `[from, to)` is within `tol` of `truth`.
fn settled(est: &Series, from: f64, to: f64, truth: &[f64; 4], tol: f64) -> Option<f64> {
    let rows: Vec<_> = est
        .0
        .iter()
        .filter(|(t, _, _)| *t >= from && *t < to)
        .collect();
    let last_bad = rows.iter().rev().find(|(_, p, _)| rel_err(p, truth) >= tol);
    match last_bad {
        None => Some(from),
        Some((t, _, _)) if *t < to - 1.0 => Some(*t),
        Some(_) => None,
    }
}

/// One design: identification, re-identification after the change, tracking against the fixed
/// design, determinism. Returns (RMS before, RMS after) for the report.
fn check_design(name: &str, rms_after_max: f64) {
    let dir = scratch(&format!("miac-{name}"));
    let text = std::fs::read_to_string(root().join(format!("deploy/linear-miac-{name}.toml")))
        .expect("scenario");
    let (before, after, t_change, period) = true_models(&text);
    assert_eq!(t_change, 20.0, "the change time moved");
    assert_eq!(period, 0.02);
    assert!(
        rel_err(&before, &after) > 0.4,
        "the change must move the model"
    );
    let fixed_text = text.replace("adapt_after_s = 2.0", "adapt_after_s = 1000.0");
    assert_ne!(fixed_text, text);

    let log = run_ok(&dir, name, &text, &[]);
    let fixed = run_ok(&dir, &format!("{name}-fixed"), &fixed_text, &[]);
    let s = series(&log);

    // θ̂ converges to the true coefficients, and again after the change.
    let t1 = settled(&s, 0.0, t_change, &before, 1e-3).expect("converges before the change");
    let t2 = settled(&s, t_change, 40.1, &after, 1e-3).expect("re-converges after the change");
    let worst_before =
        s.0.iter()
            .filter(|(t, _, _)| (5.0..t_change).contains(t))
            .map(|(_, p, _)| rel_err(p, &before))
            .fold(0.0, f64::max);
    let worst_after =
        s.0.iter()
            .filter(|(t, _, _)| (32.0..=40.0).contains(t))
            .map(|(_, p, _)| rel_err(p, &after))
            .fold(0.0, f64::max);
    let at_change =
        s.0.iter()
            .find(|(t, _, _)| *t >= t_change)
            .map(|(_, p, _)| rel_err(p, &after))
            .expect("an estimate at the change");

    let redesigns = s.1.last().map_or(0.0, |(_, _, n)| *n);
    let fixed_s = series(&fixed);
    let (rb, ra) = (rms(&s.1, 2.0, t_change), rms(&s.1, t_change, 40.1));
    let (fb, fa) = (
        rms(&fixed_s.1, 2.0, t_change),
        rms(&fixed_s.1, t_change, 40.1),
    );
    eprintln!(
        "{name}: θ̂ within 0.1 % from {t1:.2} s (true θ {before:?}), again from {t2:.2} s after \
         the change at 20 s (true θ {after:?}); worst relative error 5–20 s {worst_before:.2e}, \
         32–40 s {worst_after:.2e}, against the new model at the change {at_change:.2}; \
         {redesigns} redesigns; RMS e before/after: MIAC {rb:.4}/{ra:.4}, fixed design \
         {fb:.4}/{fa:.4}"
    );
    assert!(t1 < 5.0, "identified within 5 s: {t1}");
    assert!(t2 < 32.0, "re-identified within 12 s of the change: {t2}");
    assert!(worst_before < 1e-3 && worst_after < 1e-3);
    assert!(at_change > 0.4, "θ̂ had to move: {at_change}");
    assert!(redesigns >= 40.0, "redesigned on schedule: {redesigns}");
    assert_eq!(
        fixed_s.1.last().map(|x| x.2),
        Some(0.0),
        "fixed never redesigns"
    );
    // Tracking: MIAC keeps the promised response after the change at least as well as the
    // design of the nominal model.
    assert!(ra < rms_after_max, "{name} RMS after the change: {ra}");
    assert!(ra < fa, "{name}: MIAC {ra} vs fixed {fa} after the change");
    // GPC: the applied command, dither included, keeps the configured rate limit.
    let v: toml::Value = toml::from_str(&text).expect("scenario parses");
    if let Some(du_max) = v["controller"]["design"].get("du_max") {
        let du_max = du_max.as_float().expect("du_max");
        let rate = max_rate(&commands(&log));
        eprintln!("{name}: largest command change {rate:.4} per frame (du_max {du_max})");
        assert!(
            rate <= du_max + 1e-9,
            "{name}: |Δu| {rate} > du_max {du_max}"
        );
    }

    // Multi-process and in-process give the same records.
    let in_process = run_ok(
        &dir,
        &format!("{name}-in-process"),
        &text,
        &["--in-process"],
    );
    assert!(
        record_bytes(&log) == record_bytes(&in_process),
        "{name}: multi-process and in-process records differ"
    );
}

#[test]
fn rst_identifies_redesigns_and_tracks_through_the_change() {
    check_design("rst", 0.1);
}

#[test]
fn gpc_identifies_redesigns_and_tracks_through_the_change() {
    check_design("gpc", 1.5);
}

#[test]
fn a_broken_miac_scenario_is_refused_with_the_key_named() {
    let dir = scratch("miac-bad");
    let text = std::fs::read_to_string(root().join("deploy/linear-miac-gpc.toml"))
        .expect("scenario")
        .replace("lambda = 0.1,", "lambda = -1.0,")
        .replace("lambda1 = 0.98", "lambda1 = 1.5")
        .replace(
            "nb = 2\ndelay = 0\nactuator_lambda_per_s",
            "nb = 9\ndelay = 0\nactuator_lambda_per_s",
        );
    let path = write(&dir, "bad.toml", &text);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", common::text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    for key in [
        "controller.design.lambda",
        "controller.param_offset",
        "estimator.ident[0].rls.forgetting.lambda1",
    ] {
        assert!(err.contains(key), "{key} not named in: {err}");
    }
}
