//! The studies as reports (`aeroloop study`): every study of `deploy/studies/` flown in full, its
//! variants as real process groups, and its report checked — every claim judged as its manifest
//! expects (the margins are the claims' own ratios and bounds: e.g. a larger Γ tracks better while
//! the weights stay under the projection's bound, a small ν is less damped, bank and sideslip
//! return to wings level only with adaptation at a small ν), the figures real PNGs, and the data a
//! figure plots equal to the log's own CSV export. Bad manifests are refused by key.
mod common;

use aeroloop_runtime::transport::RunId;
use common::*;
use std::collections::BTreeMap;
use std::path::Path;

fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The rows of a CSV file: header and cells.
fn csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines
        .next()
        .expect("a header")
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// A variant's metric as report.json gives it.
fn reported(report: &serde_json::Value, variant: &str, name: &str) -> f64 {
    report["variants"]
        .as_array()
        .and_then(|vs| vs.iter().find(|v| v["name"] == variant))
        .and_then(|v| v["metrics"][name].as_f64())
        .unwrap_or_else(|| panic!("{variant}.{name}"))
}

#[test]
fn every_study_reports_its_claims_as_expected_with_figures_from_the_logs() {
    let dir = scratch("studies");
    let out = dir.join("reports");
    let child = aeroloop()
        .args(["study", "--all", "--jobs", "2", "--dir"])
        .arg(root().join("deploy/studies"))
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("aeroloop study starts");
    let pid = child.id();
    let done = child.wait_with_output().expect("aeroloop study ends");
    let said = text(&done);
    eprintln!("{said}");
    assert!(done.status.success(), "{said}");

    let studies = ["000", "001", "002", "003", "004"];
    for id in studies {
        let folder = out.join(format!("study-{id}"));
        let report = json(&folder.join("report.json"));
        assert_eq!(report["id"], id);
        let variants = report["variants"].as_array().expect("variants");
        assert!(
            variants.len() >= 4,
            "study {id}: {} variants",
            variants.len()
        );
        for (i, v) in variants.iter().enumerate() {
            assert!(v["failed"].is_null(), "study {id}: {v}");
            // Every variant's group ended and left nothing behind (run ids s<id>-<pid>-<i>).
            let run = RunId::new(&format!("s{id}-{}-{i}", pid % 1_000_000)).expect("run id");
            assert_clean(&run);
            assert!(folder.join(v["log"].as_str().expect("log")).is_file());
            let copy = folder
                .join("scenarios")
                .join(format!("{}.toml", v["name"].as_str().expect("name")));
            assert!(copy.is_file(), "{}", copy.display());
        }
        let claims = report["claims"].as_array().expect("claims");
        assert!(claims.len() >= 3, "study {id}: {} claims", claims.len());
        for c in claims {
            let expected = if c["expected"] == true {
                "confirmed"
            } else {
                "not_confirmed"
            };
            assert_eq!(
                c["verdict"], expected,
                "study {id}: {} — {}",
                c["says"], c["evidence"]
            );
        }
        let figures = report["figures"].as_array().expect("figures");
        assert!(!figures.is_empty(), "study {id} has figures");
        for f in figures {
            assert!(f["failed"].is_null(), "study {id}: {f}");
            let png = std::fs::read(folder.join(f["png"].as_str().expect("png"))).expect("png");
            assert!(
                png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000,
                "study {id}: {} is not a drawn PNG ({} bytes)",
                f["png"],
                png.len()
            );
        }
        let md = std::fs::read_to_string(folder.join("report.md")).expect("report.md");
        assert!(
            md.contains("## Claims") && md.contains("## Metrics"),
            "{id}"
        );
        assert!(
            md.contains("aeroloop study"),
            "{id}: the command that made it"
        );
        for f in figures {
            assert!(md.contains(f["png"].as_str().expect("png")), "{id}: {f}");
        }
    }

    // Claims the issue names, read back with their numbers: study 000's larger Γ tracks better
    // with the weights bounded, the bank comes back only with adaptation at a small ν.
    let s000 = json(&out.join("study-000/report.json"));
    let metric = |variant: &str, name: &str| reported(&s000, variant, name);
    assert!(metric("gamma-50", "q_err_l2_sweep") < metric("gamma-0.5", "q_err_l2_sweep"));
    assert!(metric("gamma-50", "theta_peak") < 34.7);
    assert!(metric("b-baseline", "phi_end") > 1.0 && metric("b-ocm-nu0.1", "phi_end") < 1.0);
    // Study 002's margin table: every search found its margins and the report shows them.
    let s002 = json(&out.join("study-002/report.json"));
    let margins = s002["margins"].as_array().expect("margins");
    assert_eq!(margins.len(), 4, "{s002}");
    for m in margins {
        assert!(m["failed"].is_null(), "{m}");
        assert_eq!(m["result"]["rows"].as_array().map(Vec::len), Some(6), "{m}");
    }
    let md = std::fs::read_to_string(out.join("study-002/report.md")).expect("report.md");
    assert!(md.contains("## Delay margins") && md.contains("| c1-1e5 |"));
    // Study 004's roll channel identifies the damage: the aileron gain falls to the 0.4 the
    // damage leaves (the ratio of two metrics, which no claim judges).
    let s004 = json(&out.join("study-004/report.json"));
    let kept = reported(&s004, "f16-roll-rst", "roll_b1_after")
        / reported(&s004, "f16-roll-rst", "roll_b1_before");
    assert!((0.35..0.45).contains(&kept), "{kept}");

    // The figure's data are the log's: study 003's anti-windup state against the CSV export.
    let folder = out.join("study-003");
    let exported = dir.join("csv-003");
    let o = aeroloop()
        .args(["log", "export"])
        .arg(folder.join("logs/anti-windup.alog"))
        .arg("--csv")
        .arg(&exported)
        .output()
        .expect("log export runs");
    assert!(o.status.success(), "{}", text(&o));
    let (h, rows) = csv(&exported.join("sensors.csv"));
    let (t, x) = (column(&h, "sample_time_s"), column(&h, "x"));
    let from_log: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r[t].parse().expect("t"), r[x].parse().expect("x")))
        .collect();
    let (fh, frows) = csv(&folder.join("figures/anti-windup.csv"));
    let (panel, variant, ft, fv) = (
        column(&fh, "panel"),
        column(&fh, "variant"),
        column(&fh, "t_s"),
        column(&fh, "value"),
    );
    let plotted: Vec<(f64, f64)> = frows
        .iter()
        .filter(|r| r[panel] == "state x" && r[variant] == "anti-windup")
        .map(|r| (r[ft].parse().expect("t"), r[fv].parse().expect("v")))
        .collect();
    assert_eq!(plotted.len(), from_log.len(), "every sample plotted once");
    assert!(plotted.len() > 10_000);
    for (a, b) in plotted.iter().zip(&from_log) {
        assert!((a.0 - b.0).abs() < 1e-9 && a.1 == b.1, "{a:?} vs {b:?}");
    }

    // The metrics table has every variant's row.
    let (mh, mrows) = csv(&out.join("study-001/metrics.csv"));
    let by_name: BTreeMap<&str, &Vec<String>> = mrows.iter().map(|r| (r[0].as_str(), r)).collect();
    let e_rms = column(&mh, "e_rms");
    let ocm: f64 = by_name["ocm"][e_rms].parse().expect("a number");
    let unmodified: f64 = by_name["unmodified"][e_rms].parse().expect("a number");
    assert!(unmodified > 3.0 * ocm, "{unmodified} vs {ocm}");
}

/// Writes a study folder `<dir>/<id>/study.toml` with `text`.
fn manifest(dir: &Path, id: &str, text: &str) {
    std::fs::create_dir_all(dir.join(id)).expect("folder");
    std::fs::write(dir.join(id).join("study.toml"), text).expect("manifest");
}

#[test]
fn bad_study_manifests_are_refused_by_key() {
    let dir = scratch("studies-bad");
    let scenario = root().join("deploy/scalar-ocm.toml");
    let head = format!(
        "id = \"7\"\ntitle = \"t\"\npaper = \"p\"\n[[variant]]\nname = \"a\"\nscenario = \"{}\"\nreproduces = \"r\"\n",
        scenario.display()
    );
    let metric = "[[metric]]\nname = \"m\"\nlabel = \"l\"\nsignals = [\"controller_telemetry.e_x\"]\nkind = \"rms\"\n";
    let cases: Vec<(String, &str)> = vec![
        (
            format!("{head}{metric}[[claim]]\nsays = \"s\"\npaper = \"p\"\nmetric = \"m\"\nascending = [\"a\", \"b\"]\n"),
            "claim[0].ascending[1]: no variant \"b\"",
        ),
        (
            format!("{head}{metric}[[claim]]\nsays = \"s\"\npaper = \"p\"\nmetric = \"n\"\nbelow = 1.0\nvariants = [\"a\"]\n"),
            "claim[0].metric: no metric \"n\"",
        ),
        (
            format!("{head}{metric}[[claim]]\nsays = \"s\"\npaper = \"p\"\nmetric = \"m\"\nbelow = 1.0\nabove = 0.0\nvariants = [\"a\"]\n"),
            "claim[0]: give exactly one of",
        ),
        (
            format!("{head}{metric}[[claim]]\nsays = \"s\"\npaper = \"p\"\nmetric = \"m\"\nbelow = 1.0\nvariants = [\"a\"]\nexpected = false\n"),
            "claim[0].note",
        ),
        (
            format!("{head}[[metric]]\nname = \"m\"\nlabel = \"l\"\nsignals = [\"e_x\"]\nkind = \"rms\"\n"),
            "metric[0].signals[0]",
        ),
        (
            format!("{head}[[metric]]\nname = \"m\"\nlabel = \"l\"\nsignals = [\"sensors.x\"]\nkind = \"median\"\n"),
            "kind",
        ),
        (
            format!("{head}[[figure]]\nname = \"f\"\ntitle = \"t\"\npaper = \"p\"\nvariants = [\"a\"]\n[[figure.panel]]\ntitle = \"x\"\nsignal = \"sensors.x\"\ny_range = [1.0, -1.0]\n"),
            "figure[0].panel[0].y_range: [1, -1] is not a finite range",
        ),
        (
            format!("{head}[[margin]]\nname = \"m1\"\nscenario = \"{}\"\nreproduces = \"r\"\nargs = [\"--json\", \"x.json\"]\n", scenario.display()),
            "margin[0].args[0]: --json: the study sets --json itself",
        ),
        (
            format!("{head}[[margin]]\nname = \"a\"\nscenario = \"{}\"\nreproduces = \"r\"\n", scenario.display()),
            "margin[0].name: \"a\" is named twice",
        ),
        (
            format!("{head}[[margin]]\nname = \"m1\"\nscenario = \"{}\"\nreproduces = \"r\"\n[[claim]]\nsays = \"s\"\npaper = \"p\"\nmetric = \"delay_margin_single\"\nbelow = 1.0\nvariants = [\"a\"]\n", scenario.display()),
            "claim[0].variants[0]: no margin \"a\" (margins: m1)",
        ),
        (
            head.replace("name = \"a\"", "name = \"A b\""),
            "variant[0].name",
        ),
        (
            head.replace(&scenario.display().to_string(), "/nonexistent.toml"),
            "variant[0].scenario",
        ),
    ];
    for (i, (body, expect)) in cases.iter().enumerate() {
        let studies = dir.join(format!("case{i}"));
        manifest(&studies, "7", body);
        let o = aeroloop()
            .args(["study", "7", "--dir"])
            .arg(&studies)
            .arg("--out")
            .arg(dir.join(format!("out{i}")))
            .output()
            .expect("runs");
        let said = text(&o);
        assert_eq!(o.status.code(), Some(2), "case {i}: {said}");
        assert!(said.contains(expect), "case {i}: {expect:?} not in {said}");
        assert!(
            !dir.join(format!("out{i}/logs")).exists(),
            "case {i}: nothing flown"
        );
    }
    // A variant whose change names a table the scenario does not have: refused by variant and key.
    let studies = dir.join("case-set");
    manifest(
        &studies,
        "7",
        &format!("{head}set = {{ \"controler.gamma\" = 1.0 }}\n"),
    );
    let o = aeroloop()
        .args(["study", "7", "--dir"])
        .arg(&studies)
        .arg("--out")
        .arg(dir.join("out-set"))
        .output()
        .expect("runs");
    let said = text(&o);
    assert_eq!(o.status.code(), Some(2), "{said}");
    assert!(
        said.contains("variant \"a\"") && said.contains("[controler]"),
        "{said}"
    );
    // An unknown study is named with the ones there are.
    let o = aeroloop()
        .args(["study", "999", "--dir"])
        .arg(root().join("deploy/studies"))
        .output()
        .expect("runs");
    let said = text(&o);
    assert_eq!(o.status.code(), Some(2), "{said}");
    assert!(
        said.contains("no study \"999\"") && said.contains("000"),
        "{said}"
    );
    // A report folder that holds something else is not overwritten.
    let busy = dir.join("busy");
    std::fs::create_dir_all(&busy).expect("folder");
    std::fs::write(busy.join("notes.txt"), "mine").expect("file");
    let studies = dir.join("case-ok");
    manifest(&studies, "7", &head);
    let o = aeroloop()
        .args(["study", "7", "--dir"])
        .arg(&studies)
        .arg("--out")
        .arg(&busy)
        .output()
        .expect("runs");
    let said = text(&o);
    assert_ne!(o.status.code(), Some(0), "{said}");
    assert!(said.contains("not a study's report folder"), "{said}");
    assert_eq!(
        std::fs::read_to_string(busy.join("notes.txt")).expect("kept"),
        "mine"
    );
}

#[test]
fn a_shortened_study_flies_every_variant_for_that_long_and_says_so() {
    let dir = scratch("studies-short");
    let scenario = root().join("deploy/scalar-ocm.toml");
    // One variant sets its own (longer) duration: --duration still shortens it.
    let body = format!(
        "id = \"8\"\ntitle = \"t\"\npaper = \"p\"\n\
         [[variant]]\nname = \"a\"\nscenario = \"{s}\"\nreproduces = \"r\"\n\
         [[variant]]\nname = \"b\"\nscenario = \"{s}\"\nreproduces = \"r\"\nset = {{ \"run.duration_s\" = 200.0 }}\n\
         [[metric]]\nname = \"m\"\nlabel = \"l\"\nsignals = [\"sensors.x\"]\nkind = \"rms\"\n",
        s = scenario.display()
    );
    manifest(&dir, "8", &body);
    let out = dir.join("out");
    let fly = |duration: &str| {
        let o = aeroloop()
            .args(["study", "8", "--duration", duration, "--dir"])
            .arg(&*dir)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("runs");
        assert!(o.status.success(), "{}", text(&o));
    };
    fly("1.5");
    let report = json(&out.join("report.json"));
    assert_eq!(report["shortened_to_s"], 1.5);
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(md.contains("**Shortened**"), "{md}");
    for v in ["a", "b"] {
        let s = aeroloop_runtime::log::Summary::from_path(&out.join(format!("logs/{v}.alog")))
            .expect("summary");
        // 1.5 s at 1 kHz: 1501 ticks.
        assert_eq!(s.ticks, 1501, "{v}");
        let copy = std::fs::read_to_string(out.join(format!("scenarios/{v}.toml"))).expect("copy");
        assert!(copy.contains("duration_s = 1.5"), "{v}: {copy}");
    }
    // Flown again into the same folder, the earlier report's files are replaced, not refused.
    fly("1.0");
    assert_eq!(json(&out.join("report.json"))["shortened_to_s"], 1.0);
}

#[test]
fn a_margin_in_a_study_reports_the_closed_form_delay_margin_and_judges_claims_on_it() {
    // deploy/margin/first-order.toml: ẋ = x + u(t − τ), u = −2x, stable for τ below
    // τ* = arccos(a/K)/√(K² − a²) with a = 1, K = 2; the run itself delays by about 2.5 ms, so the
    // margin added is τ* less that (tests/margin.rs checks the search itself).
    let dir = scratch("studies-margin");
    let scenario = root().join("deploy/margin/first-order.toml");
    let studies = dir.join("studies");
    manifest(
        &studies,
        "8",
        &format!(
            "id = \"8\"\ntitle = \"t\"\npaper = \"p\"\n\
             [[variant]]\nname = \"loop\"\nscenario = \"{s}\"\nreproduces = \"r\"\n\
             [[margin]]\nname = \"k2\"\nscenario = \"{s}\"\nreproduces = \"the closed form\"\n\
             paper = \"0.6046 s\"\nargs = [\"--break\", \"single\", \"--max-delay\", \"0.8\"]\n\
             [[margin]]\nname = \"k3\"\nscenario = \"{s}\"\nreproduces = \"a stiffer gain\"\n\
             set = {{ \"controller.baseline.k\" = [[3.0]] }}\nargs = [\"--break\", \"single\", \"--max-delay\", \"0.8\"]\n\
             [[claim]]\nsays = \"within 5 ms below the closed form\"\npaper = \"p\"\n\
             metric = \"delay_margin_single\"\nabove = 0.5996\nvariants = [\"k2\"]\n\
             [[claim]]\nsays = \"a stiffer gain has less margin\"\npaper = \"p\"\n\
             metric = \"delay_margin_single\"\nascending = [\"k3\", \"k2\"]\n",
            s = scenario.display()
        ),
    );
    let out = dir.join("out");
    let o = aeroloop()
        .args(["study", "8", "--jobs", "2", "--dir"])
        .arg(&studies)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    let said = text(&o);
    assert!(o.status.success(), "{said}");
    let report = json(&out.join("report.json"));
    let margin_of = |name: &str| -> f64 {
        let m = report["margins"]
            .as_array()
            .and_then(|ms| ms.iter().find(|m| m["name"] == name))
            .unwrap_or_else(|| panic!("margin {name}: {report}"));
        assert!(m["failed"].is_null(), "{m}");
        m["result"]["rows"][0]["margin_s"]
            .as_f64()
            .unwrap_or_else(|| panic!("{m}"))
    };
    let closed_form = |k: f64| (1.0 / k).acos() / (k * k - 1.0).sqrt();
    for (name, k) in [("k2", 2.0), ("k3", 3.0)] {
        let found = margin_of(name);
        let tau = closed_form(k);
        assert!(
            found < tau && found > tau - 0.005,
            "{name}: {found} s against τ* = {tau} s"
        );
    }
    for c in report["claims"].as_array().expect("claims") {
        assert_eq!(c["verdict"], "confirmed", "{c}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(
        md.contains("## Delay margins") && md.contains("| k2 |"),
        "{md}"
    );
    assert!(
        out.join("margins/k2.json").is_file() && out.join("scenarios/margin-k3.toml").is_file()
    );
}
