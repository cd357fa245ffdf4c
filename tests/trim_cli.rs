//! `aeroloop trim`: the published F-16 trim, and refusals of bad and impossible requests.
mod common;

use common::*;

fn trim(args: &[&str]) -> std::process::Output {
    aeroloop()
        .arg("trim")
        .args(args)
        .output()
        .expect("aeroloop trim runs")
}

#[test]
fn reproduces_the_book_trim_and_reports_its_linearisation() {
    // Stevens & Lewis Table 3.6-3: Vt = 502 ft/s, h = 0, xcg = 0.35, level flight.
    let out = trim(&["--speed", "502", "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let value = |list: &str, name: &str| {
        v[list]
            .as_array()
            .and_then(|a| a.iter().find(|e| e[0] == name))
            .and_then(|e| e[1].as_f64())
            .expect(name)
    };
    let (throttle, elevator, alpha) = (
        value("control", "throttle"),
        value("control", "elevator_deg"),
        value("state", "alpha_rad"),
    );
    eprintln!("trim: throttle {throttle:.5}, elevator {elevator:.5} deg, alpha {alpha:.6} rad");
    assert!((throttle - 0.1385).abs() < 5e-4, "throttle {throttle}");
    assert!((elevator + 0.7588).abs() < 2e-3, "elevator {elevator}");
    assert!((alpha - 0.03691).abs() < 1e-4, "alpha {alpha}");
    assert!(v["residual"].as_f64().expect("residual") < 1e-8);
    assert_eq!(v["a"]["data"].as_array().map(Vec::len), Some(13));
    assert_eq!(v["longitudinal_a"]["rows"][0], "vt_ft_s");
    // The aft-CG short period of this trim is a real pair with one unstable root.
    let sp = v["modes"]
        .as_array()
        .and_then(|m| m.iter().find(|x| x["name"] == "short_period"))
        .expect("short period");
    assert!(sp["eigenvalues"]
        .as_array()
        .expect("eig")
        .iter()
        .any(|e| e[0].as_f64().unwrap_or(0.0) > 0.0));

    let table = trim(&["--speed", "502", "--xcg", "0.30"]);
    assert!(table.status.success());
    let t = String::from_utf8_lossy(&table.stdout);
    assert!(
        t.contains("longitudinal A") && t.contains("short_period") && t.contains("ζ"),
        "{t}"
    );
}

#[test]
fn refuses_requests_outside_the_envelope_with_exit_code_2() {
    let out = trim(&["--speed", "2000"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--speed"),
        "{}",
        text(&out)
    );
    let out = trim(&["--speed", "502", "--xcg", "1.5"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(String::from_utf8_lossy(&out.stderr).contains("xcg"));
}

#[test]
fn reports_an_impossible_trim_as_such() {
    // A 20° climb at 40,000 ft needs more than maximum thrust.
    let out = trim(&["--speed", "500", "--altitude", "40000", "--gamma", "20"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("impossible trim") && err.contains("throttle"),
        "{err}"
    );
    assert!(out.stdout.is_empty(), "no trim is printed");
}
