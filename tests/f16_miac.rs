//! Study 004's model identification adaptive control on the nonlinear Stevens & Lewis F-16
//! (deploy/f16-miac-gpc.toml): the estimator identifies elevator → α online from off-trim values,
//! the MIAC controller redesigns its GPC from θ̂, and an aft CG shift at 20 s moves the airframe.
//!
//! Known answers, computed here independently of the identifier and the design: the short-period
//! approximation of the F-16 at both CG positions, from the (α, q) block of the linearisation
//! `aeroloop trim --json` prints at the scenario's own trim request — natural frequency
//! `ω = √det A_sp` and static gain `α/δe = −(A_sp⁻¹ B_sp)_α`. From a published θ̂ the same two
//! numbers are `ω = √|ln z₁ · ln z₂| / T` (`z₁,₂` the roots of `A(z)`, a continuous pair's
//! product) and `(b1 + b2) / (1 + a1 + a2)`. The nonlinear, 13-state aircraft is not its
//! 2nd-order approximation (the phugoid and the speed drift of the run are in the data), so the
//! comparisons carry stated tolerances; the test checks that θ̂ moves in the direction and by
//! about the ratio the linearisations give.
mod common;

use aeroloop_runtime::log::LogReader;
use aeroloop_schemas::record::Record;
use common::*;
use std::path::Path;

const SCENARIO: &str = "deploy/f16-miac-gpc.toml";

/// Short-period approximation at one CG: (ω rad/s, static α/δe gain rad/deg, trim α rad).
fn short_period(vt: f64, altitude: f64, xcg: f64) -> (f64, f64, f64) {
    let out = aeroloop()
        .args(["trim", "--json", "--speed", &vt.to_string()])
        .args([
            "--altitude",
            &altitude.to_string(),
            "--xcg",
            &xcg.to_string(),
        ])
        .output()
        .expect("aeroloop trim");
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("trim JSON");
    let index = |names: &serde_json::Value, name: &str| {
        names
            .as_array()
            .expect("names")
            .iter()
            .position(|n| n == name)
            .unwrap_or_else(|| panic!("{name} not in {names}"))
    };
    let (a, b) = (&v["longitudinal_a"], &v["longitudinal_b"]);
    let (ia, iq) = (index(&a["rows"], "alpha_rad"), index(&a["rows"], "q_rad_s"));
    let ie = index(&b["columns"], "elevator_deg");
    let at = |m: &serde_json::Value, r: usize, c: usize| m["data"][r][c].as_f64().expect("number");
    let (a11, a12, a21, a22) = (at(a, ia, ia), at(a, ia, iq), at(a, iq, ia), at(a, iq, iq));
    let (b1, b2) = (at(b, ia, ie), at(b, iq, ie));
    let det = a11 * a22 - a12 * a21;
    assert!(
        det > 0.0 && a11 + a22 < 0.0,
        "short period unstable at xcg {xcg}"
    );
    let gain = -(a22 * b1 - a12 * b2) / det;
    let alpha = v["state"]
        .as_array()
        .expect("state")
        .iter()
        .find(|s| s[0] == "alpha_rad")
        .and_then(|s| s[1].as_f64())
        .expect("trim alpha");
    (det.sqrt(), gain, alpha)
}

/// (ω rad/s, static gain) of an identified `[a1, a2, b1, b2]` at period `t`.
fn identified(p: &[f64], t: f64) -> (f64, f64) {
    assert_eq!(p.len(), 4, "four parameters published");
    let (a1, a2) = (p[0], p[1]);
    let disc = a1 * a1 - 4.0 * a2;
    // ln z₁ · ln z₂: a complex pair gives |ln z|² = ln²|z| + arg²z, a real pair the product.
    let product = if disc < 0.0 {
        let (re, im) = (-a1 / 2.0, (-disc).sqrt() / 2.0);
        let (m, arg) = ((re * re + im * im).sqrt(), im.atan2(re));
        m.ln().powi(2) + arg * arg
    } else {
        let (z1, z2) = ((-a1 + disc.sqrt()) / 2.0, (-a1 - disc.sqrt()) / 2.0);
        (z1.abs().ln() * z2.abs().ln()).abs()
    };
    (product.sqrt() / t, (p[2] + p[3]) / (1.0 + a1 + a2))
}

/// One estimate: (t, θ̂, Vt ft/s, α rad).
type EstimateRow = (f64, Vec<f64>, f64, f64);

/// Per estimate an [`EstimateRow`]; per telemetry: (t, e, redesign counter).
type Series = (Vec<EstimateRow>, Vec<(f64, f64, f64)>);

fn series(log: &Path) -> Series {
    let mut reader = LogReader::open(log).expect("log");
    let (mut est, mut tel) = (Vec::new(), Vec::new());
    for e in reader.records() {
        match e.expect("record").record {
            Record::Estimate(s) => est.push((
                s.header.sample_time_ns as f64 * 1e-9,
                s.parameters().to_vec(),
                s.values()[0],
                s.values()[1],
            )),
            Record::ControllerTelemetry(t) => {
                tel.push((t.header.sample_time_ns as f64 * 1e-9, t.e[0], t.u_ad_norm))
            }
            _ => {}
        }
    }
    (est, tel)
}

/// Over the estimates of `[from, to)`: the largest `‖θ̂(t) − θ̂(end)‖ / ‖θ̂(end)‖`, the mean ω and
/// gain, and their spreads (max − min) / |mean|.
struct Window {
    theta_change: f64,
    omega: f64,
    omega_spread: f64,
    gain: f64,
    gain_spread: f64,
}

fn window(s: &Series, from: f64, to: f64, period: f64) -> Window {
    let rows: Vec<&Vec<f64>> =
        s.0.iter()
            .filter(|(t, ..)| *t >= from && *t < to)
            .map(|(_, p, ..)| p)
            .collect();
    assert!(rows.len() > 10, "estimates in [{from}, {to})");
    let end = rows[rows.len() - 1];
    let norm = |v: &mut dyn Iterator<Item = f64>| v.map(|x| x * x).sum::<f64>().sqrt();
    let end_norm = norm(&mut end.iter().copied());
    let theta_change = rows
        .iter()
        .map(|p| norm(&mut p.iter().zip(end).map(|(a, b)| a - b)) / end_norm)
        .fold(0.0, f64::max);
    let models: Vec<(f64, f64)> = rows.iter().map(|p| identified(p, period)).collect();
    let stats = |v: Vec<f64>| {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let (lo, hi) = v
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(*x), h.max(*x))
            });
        (mean, (hi - lo) / mean.abs())
    };
    let (omega, omega_spread) = stats(models.iter().map(|m| m.0).collect());
    let (gain, gain_spread) = stats(models.iter().map(|m| m.1).collect());
    Window {
        theta_change,
        omega,
        omega_spread,
        gain,
        gain_spread,
    }
}

#[test]
fn miac_identifies_the_f16_follows_the_cg_shift_and_tracks() {
    let dir = scratch("f16-miac");
    let text = std::fs::read_to_string(root().join(SCENARIO)).expect("scenario");
    let v: toml::Value = toml::from_str(&text).expect("scenario parses");
    let num = |x: &toml::Value| x.as_float().expect("a number");
    let plant = &v["plant"];
    let (vt, h) = (
        num(&plant["trim"]["vt_ft_s"]),
        num(&plant["trim"]["altitude_ft"]),
    );
    let (xcg0, xcg1) = (num(&plant["xcg"]), num(&plant["changes"][0]["xcg"]));
    let t_change = num(&plant["changes"][0]["t"]);
    let divider = v["nodes"]["estimator"]["rate_divider"]
        .as_integer()
        .expect("divider");
    assert_eq!(
        v["nodes"]["controller"]["rate_divider"].as_integer(),
        Some(divider),
        "estimator and controller at one rate"
    );
    let period = divider as f64 / num(&v["scheduler"]["base_rate_hz"]);
    let end = num(&v["run"]["duration_s"]);
    assert!(end <= 40.0 && t_change + 15.0 < end);

    let (w0, g0, alpha_trim) = short_period(vt, h, xcg0);
    let (w1, g1, _) = short_period(vt, h, xcg1);
    // Physics: the aft CG erodes the pitch stiffness M_α — a slower short period and a larger
    // α per degree of elevator.
    assert!(
        w1 < 0.5 * w0 && g1.abs() > 3.0 * g0.abs(),
        "{w0} {w1} {g0} {g1}"
    );

    let fixed_text = text.replace("adapt_after_s = 2.0", "adapt_after_s = 1000.0");
    assert_ne!(fixed_text, text);
    let log = run_ok(&dir, "miac", &text, &[]);
    let fixed = run_ok(&dir, "fixed", &fixed_text, &["--in-process"]);
    let s = series(&log);
    let fs = series(&fixed);

    // θ̂ settles over the last 3 s before the change and the last 3 s of the run.
    let before = window(&s, t_change - 3.0, t_change, period);
    let after = window(&s, end - 3.0, end + 0.01, period);
    let at_change =
        s.0.iter()
            .find(|(t, ..)| *t >= t_change)
            .map(|(_, p, ..)| identified(p, period))
            .expect("an estimate at the change");
    let (ra, rf) = (
        rms(&s.1, t_change + 2.0, end + 0.01),
        rms(&fs.1, t_change + 2.0, end + 0.01),
    );
    let (rb, rfb) = (rms(&s.1, 2.0, t_change), rms(&fs.1, 2.0, t_change));
    let range = |s: &Series, f: fn(&EstimateRow) -> f64| {
        s.0.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                (l.min(x), h.max(x))
            })
    };
    let (alpha_lo, alpha_hi) = range(&s, |r| r.3);
    let (vt_lo, vt_hi) = range(&s, |r| r.2);
    let (fixed_alpha_lo, fixed_alpha_hi) = range(&fs, |r| r.3);
    let redesigns = s.1.last().map_or(0.0, |x| x.2);
    let deg = 180.0 / std::f64::consts::PI;
    eprintln!(
        "f16 MIAC: linearisation ω {w0:.3} → {w1:.3} rad/s, gain {g0:.5} → {g1:.5} rad/deg; \
         identified before ω {:.3} (spread {:.3}), gain {:.5} (spread {:.3}), θ̂ change {:.2e}; \
         after ω {:.3} (spread {:.3}), gain {:.5} (spread {:.3}), θ̂ change {:.2e}; model at the \
         change ω {:.3} gain {:.5}; {redesigns} redesigns; RMS e before/after MIAC {rb:.5}/{ra:.5}, \
         fixed {rfb:.5}/{rf:.5} rad; MIAC α {:.2}…{:.2}°, Vt {vt_lo:.1}…{vt_hi:.1} ft/s; fixed α \
         {:.2}…{:.2}°",
        before.omega,
        before.omega_spread,
        before.gain,
        before.gain_spread,
        before.theta_change,
        after.omega,
        after.omega_spread,
        after.gain,
        after.gain_spread,
        after.theta_change,
        at_change.0,
        at_change.1,
        alpha_lo * deg,
        alpha_hi * deg,
        fixed_alpha_lo * deg,
        fixed_alpha_hi * deg,
    );

    // Settled: θ̂ moves by < 1 % of its norm, the physical ω and gain by < 10 % before the
    // change; after it, with the weaker stiffness and the speed drift, by < 20 % and < 40 %.
    assert!(before.theta_change < 1e-2 && after.theta_change < 1e-2);
    assert!(before.omega_spread < 0.1 && before.gain_spread < 0.1);
    assert!(after.omega_spread < 0.2 && after.gain_spread < 0.4);
    // Before the change θ̂ is the short period: ω and gain within 5 % of the linearisation.
    assert!(
        (before.omega / w0 - 1.0).abs() < 0.05,
        "ω {} vs {w0}",
        before.omega
    );
    assert!(
        (before.gain / g0 - 1.0).abs() < 0.05,
        "gain {} vs {g0}",
        before.gain
    );
    // After it θ̂ has moved to a new model, the way the linearisations say, by their ratio
    // within 35 %: ω down, |gain| up.
    let (omega_ratio, gain_ratio) = (after.omega / before.omega, after.gain / before.gain);
    assert!(
        (omega_ratio / (w1 / w0) - 1.0).abs() < 0.35,
        "ω ratio {omega_ratio} vs {}",
        w1 / w0
    );
    assert!(
        (gain_ratio / (g1 / g0) - 1.0).abs() < 0.35,
        "gain ratio {gain_ratio} vs {}",
        g1 / g0
    );
    assert!(omega_ratio < 0.6 && gain_ratio > 3.0);
    assert!(redesigns >= 40.0, "redesigned on schedule: {redesigns}");
    assert_eq!(fs.1.last().map(|x| x.2), Some(0.0), "fixed never redesigns");

    // Tracking: MIAC keeps its pre-change error after the shift; the fixed design of the forward
    // CG does far worse there.
    assert!(ra < 1.2 * rb, "MIAC RMS after {ra} vs before {rb}");
    assert!(2.0 * ra < rf, "MIAC {ra} vs fixed {rf} after the change");
    // No departure: α within 4° of trim, Vt within 10 % of the trim speed.
    assert!((alpha_lo - alpha_trim).abs() < 4.0 / deg && (alpha_hi - alpha_trim).abs() < 4.0 / deg);
    assert!(vt_lo > 0.9 * vt && vt_hi < 1.1 * vt);
    // The command keeps GPC's rate limit with the dither on (a ±0.3° PRBS flip on top of a full
    // 1° move must not make 1.6°), and that limit is inside the elevator servo's rate limit.
    let du_max = num(&v["controller"]["design"]["du_max"]);
    let servo = num(&v["actuator"]["surfaces"][0]["rate_limit_deg_s"]);
    let (rate, fixed_rate) = (max_rate(&commands(&log)), max_rate(&commands(&fixed)));
    eprintln!(
        "f16 MIAC: largest command change {rate:.4}° per frame (fixed design {fixed_rate:.4}°), \
         du_max {du_max}° = {:.0} deg/s, servo {servo} deg/s",
        du_max / period
    );
    assert!(du_max / period < servo, "du_max is inside the servo's rate");
    assert!(rate <= du_max + 1e-9 && fixed_rate <= du_max + 1e-9);

    // Multi-process and in-process give the same records.
    let in_process = run_ok(&dir, "miac-in-process", &text, &["--in-process"]);
    assert!(
        record_bytes(&log) == record_bytes(&in_process),
        "multi-process and in-process records differ"
    );
}
