//! `aeroloop margin` against loops whose time-delay margin is known in closed form (a first-order
//! and a second-order loop, deploy/margin/), within the delay quantum; the random-jitter margin
//! against Cervin's jitter bound, computed here; each margin confirmed by a real process group
//! whose records equal the in-process trial's; bad input refused by name.
mod common;

use common::*;
use std::f64::consts::PI;
use std::path::Path;

/// The phase margin divided by the crossover frequency of `l(jω)` (the loop's delay margin),
/// found here by bisection on |l(jω)| = 1 — an independent computation of what the simulation
/// searches for.
fn delay_margin(l: impl Fn(f64) -> (f64, f64)) -> f64 {
    let mag = |w: f64| {
        let (re, im) = l(w);
        re.hypot(im)
    };
    let (mut lo, mut hi) = (1e-3, 1e3);
    assert!(mag(lo) > 1.0 && mag(hi) < 1.0, "one crossover in range");
    for _ in 0..200 {
        let mid = (lo * hi).sqrt();
        if mag(mid) > 1.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let (re, im) = l(lo);
    let phase_margin = PI + im.atan2(re);
    phase_margin / lo
}

/// Complex product and quotient on (re, im) pairs.
fn mul(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0 * b.0 - a.1 * b.1, a.0 * b.1 + a.1 * b.0)
}
fn div(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    let d = b.0 * b.0 + b.1 * b.1;
    ((a.0 * b.0 + a.1 * b.1) / d, (a.1 * b.0 - a.0 * b.1) / d)
}

/// The run's own delay in the loop: the plant steps each frame with the previous frame's surface
/// positions, held over the frame (1.5 ticks on average), and the actuator's first-order lag
/// λ/(s + λ) (modelled in the loop transfer function, not here).
const SAMPLING_DELAY_TICKS: f64 = 1.5;
const LAMBDA: f64 = 1000.0;
const TICK: f64 = 1e-3;

/// `l(jω)` of plant·controller, with the actuator lag and the run's sampling delay.
fn with_run(l: impl Fn(f64) -> (f64, f64)) -> impl Fn(f64) -> (f64, f64) {
    move |w| {
        let act = div((LAMBDA, 0.0), (LAMBDA, w));
        let d = -w * SAMPLING_DELAY_TICKS * TICK;
        mul(mul(l(w), act), (d.cos(), d.sin()))
    }
}

fn margin_json(scenario: &Path, dir: &Path, tag: &str, extra: &[&str]) -> serde_json::Value {
    let json = dir.join(format!("{tag}.json"));
    let run = run_id(tag);
    let out = aeroloop()
        .arg("margin")
        .arg(scenario)
        .args(["--growth", "1.0", "--window", "10", "--max-delay", "1.0"])
        .arg("--out")
        .arg(dir.join(tag))
        .arg("--json")
        .arg(&json)
        .arg("--run-id")
        .arg(run.as_str())
        .args(extra)
        .output()
        .expect("aeroloop margin");
    assert!(out.status.success(), "{}", text(&out));
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).expect("json")).expect("parses");
    for row in report["rows"].as_array().expect("rows") {
        let c = &row["confirmation"];
        assert_eq!(
            c["verdict"]["stable"], true,
            "confirmed stable as a group: {row}"
        );
        assert_eq!(c["identical_to_in_process"], true, "{row}");
        let id = aeroloop_runtime::transport::RunId::new(c["run_id"].as_str().expect("id"))
            .expect("a run id");
        assert_clean(&id);
    }
    report
}

fn row<'a>(report: &'a serde_json::Value, kind: &str) -> &'a serde_json::Value {
    report["rows"]
        .as_array()
        .expect("rows")
        .iter()
        .find(|r| r["kind"] == kind)
        .unwrap_or_else(|| panic!("a {kind} row in {report}"))
}

#[test]
fn the_first_order_loop_margin_matches_its_closed_form() {
    let dir = scratch("margin-first");
    let report = margin_json(
        &root().join("deploy/margin/first-order.toml"),
        &dir,
        "first",
        &["--break", "single"],
    );
    // ẋ = a x − K x(t − τ), a = 1, K = 2: τ* = arccos(a/K)/√(K² − a²).
    let (a, k) = (1.0_f64, 2.0_f64);
    let closed_form = (a / k).acos() / (k * k - a * a).sqrt();
    assert!((closed_form - 0.6046).abs() < 1e-4, "{closed_form}");
    // The same loop in the frequency domain, L(s) = K/(s − a), with the run's own delays.
    let plain = delay_margin(|w| div((k, 0.0), (-a, w)));
    assert!(
        (plain - closed_form).abs() < 1e-9,
        "{plain} vs {closed_form}"
    );
    let expected = delay_margin(with_run(|w| div((k, 0.0), (-a, w))));
    let d = row(&report, "delay");
    let margin = d["margin_s"].as_f64().expect("margin");
    let unstable = d["first_unstable_s"].as_f64().expect("found unstable");
    eprintln!(
        "first order: τ* {closed_form:.5} s, expected added {expected:.5} s, found {margin:.4} s"
    );
    assert!((unstable - margin - TICK).abs() < 1e-9, "adjacent ticks");
    assert!(
        (margin - expected).abs() <= TICK,
        "the margin {margin} s is the expected {expected:.5} s within the delay quantum"
    );
}

#[test]
fn the_second_order_loop_margin_matches_its_closed_form_and_jitter_meets_cervins_bound() {
    let dir = scratch("margin-second");
    let report = margin_json(
        &root().join("deploy/margin/second-order.toml"),
        &dir,
        "second",
        &["--break", "single", "--jitter", "0"],
    );
    // ẍ = −k_p x − k_d ẋ delayed: ω_c² = (k_d² + √(k_d⁴ + 4k_p²))/2, τ* = atan(k_d ω_c/k_p)/ω_c.
    let (kp, kd) = (4.0_f64, 2.0_f64);
    let wc = ((kd * kd + (kd.powi(4) + 4.0 * kp * kp).sqrt()) / 2.0).sqrt();
    let closed_form = (kd * wc / kp).atan() / wc;
    assert!((closed_form - 0.3556).abs() < 1e-4, "{closed_form}");
    // L(s) = (k_d s + k_p)/s², s² = −ω².
    let l = move |w: f64| div((kp, kd * w), (-w * w, 0.0));
    assert!((delay_margin(l) - closed_form).abs() < 1e-9);
    let expected = delay_margin(with_run(l));
    let d = row(&report, "delay");
    let margin = d["margin_s"].as_f64().expect("margin");
    let unstable = d["first_unstable_s"].as_f64().expect("found unstable");
    eprintln!(
        "second order: τ* {closed_form:.5} s, expected added {expected:.5} s, found {margin:.4} s"
    );
    assert!((unstable - margin - TICK).abs() < 1e-9, "adjacent ticks");
    assert!(
        (margin - expected).abs() <= TICK,
        "the margin {margin} s is the expected {expected:.5} s within the delay quantum"
    );

    // Cervin's jitter margin: with T = L/(1 + L), any delay varying in [0, J] keeps the loop
    // stable if |T(jω)| < 1/(J ω) for all ω — a guarantee, so a random delay on [0, J] with J
    // under the bound must be stable, and the margin found is at least the bound.
    let bound = (1..200_000)
        .map(|i| {
            let w = f64::from(i) * 1e-4;
            let t = div(l(w), (1.0 + l(w).0, l(w).1));
            1.0 / (w * t.0.hypot(t.1))
        })
        .fold(f64::INFINITY, f64::min);
    let j = row(&report, "jitter");
    let jitter = j["margin_s"].as_f64().expect("jitter margin");
    eprintln!(
        "second order: Cervin's jitter bound {bound:.4} s, random-jitter margin {jitter:.4} s"
    );
    assert!(jitter >= bound - TICK, "{jitter} vs the bound {bound}");
    assert!(
        j["first_unstable_s"].is_number(),
        "the jitter search found instability: {j}"
    );
}

#[test]
fn loops_broken_one_at_a_time_have_their_own_margins_and_together_the_smaller() {
    let dir = scratch("margin-channels");
    let report = margin_json(
        &root().join("deploy/margin/two-loops.toml"),
        &dir,
        "channels",
        &["--channels", "0,1"],
    );
    let a = 1.0_f64;
    let expected = |k: f64| {
        let closed_form = (a / k).acos() / (k * k - a * a).sqrt();
        (
            closed_form,
            delay_margin(with_run(move |w| div((k, 0.0), (-a, w)))),
        )
    };
    let rows = report["rows"].as_array().expect("rows");
    let found = |loops: &[&str]| -> f64 {
        let row = rows
            .iter()
            .find(|r| {
                let l: Vec<&str> = r["loops"]
                    .as_array()
                    .expect("loops")
                    .iter()
                    .filter_map(serde_json::Value::as_str)
                    .collect();
                l == loops
            })
            .unwrap_or_else(|| panic!("a row for {loops:?}: {report}"));
        row["margin_s"].as_f64().expect("margin")
    };
    for (channel, k) in [(0, 2.0), (1, 4.0)] {
        let (closed_form, expected) = expected(k);
        let margin = found(&[&format!("actuator_command:actuator[{channel}]")]);
        eprintln!("loop {channel} (k = {k}): τ* {closed_form:.5} s, expected added {expected:.5} s, found {margin:.4} s");
        assert!(
            (margin - expected).abs() <= TICK,
            "loop {channel}: {margin} s vs the expected {expected:.5} s within the delay quantum"
        );
    }
    let both = found(&[
        "actuator_command:actuator[0]",
        "actuator_command:actuator[1]",
    ]);
    assert!(
        (both - found(&["actuator_command:actuator[1]"])).abs() < 1e-9,
        "both delayed: the smaller margin"
    );

    // A channel the scenario's sample does not have is refused at check, by key.
    let base = std::fs::read_to_string(root().join("deploy/margin/two-loops.toml")).expect("deploy")
        + "\n[[link]]\ntopic = \"actuator_command\"\nconsumer = \"actuator\"\nknown_delay_s = 0.01\nchannels = [1, 2]\n";
    let path = write(&dir, "bad-channel.toml", &base);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("link[0].channels[1]") && err.contains("channel 2 does not exist"),
        "{err}"
    );
    let twice = base.replace("channels = [1, 2]", "channels = [1, 1]");
    let path = write(&dir, "twice.toml", &twice);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("channels[1]"),
        "{}",
        text(&out)
    );
    let whole = base.replace(
        "topic = \"actuator_command\"\nconsumer = \"actuator\"",
        "topic = \"controller_telemetry\"\nconsumer = \"actuator\"",
    );
    let path = write(&dir, "telemetry.toml", &whole);
    let out = aeroloop().arg("check").arg(&path).output().expect("check");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

#[test]
fn bad_margin_input_is_refused_by_name() {
    let scenario = root().join("deploy/margin/first-order.toml");
    let dir = scratch("margin-bad");
    let folder = dir.join("out");
    let refused = |args: &[&str], needle: &str| {
        let out = aeroloop()
            .arg("margin")
            .arg(&scenario)
            .args(args)
            .arg("--out")
            .arg(&folder)
            .output()
            .expect("runs");
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", text(&out));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
        // Refused input leaves no folder behind.
        assert!(!folder.exists(), "{args:?}: {} left", folder.display());
    };
    refused(&["--link", "sensors:actuator"], "does not consume");
    refused(&["--link", "actuator_command"], "TOPIC:CONSUMER");
    refused(&["--signal", "sensor[0]"], "unknown signal");
    refused(&["--max-delay", "50"], "--max-delay");
    refused(&["--window", "30"], "--window");
    refused(&["--break", "triples"], "--break");
    refused(&["--jobs", "0"], "--jobs");
    refused(
        &[
            "--link",
            "actuator_command:actuator",
            "--link",
            "surface_positions:plant",
            "--channels",
            "0",
        ],
        "exactly one",
    );
}
