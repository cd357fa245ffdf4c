//! `aeroloop deploy systemd` writes a unit that starts the group with its profile, and systemd's
//! own checker accepts it (when `systemd-analyze` is on the machine; skipped with a message
//! otherwise).
mod common;

use common::*;

#[test]
fn the_unit_starts_the_group_with_its_profile_and_systemd_accepts_it() {
    let dir = scratch("deploy");
    let flight = deploy_with_duration("scalar-ocm.toml", 100.0).replace(
        "[nodes.controller]\n",
        "[nodes.controller]\ncpu = 0\npriority = 40\n",
    );
    assert!(
        flight.contains("priority = 40"),
        "scalar-ocm has a [nodes.controller] table"
    );
    let scenario = write(&dir, "flight.toml", &flight);
    let out = aeroloop()
        .args(["deploy", "systemd"])
        .arg(&scenario)
        .arg("--out")
        .arg(dir.join("units"))
        .arg("--realtime")
        .output()
        .expect("deploy runs");
    assert!(out.status.success(), "{}", text(&out));
    let path = dir.join("units").join("aeroloop-scalar-ocm.service");
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        path.display().to_string()
    );
    let unit = std::fs::read_to_string(&path).expect("unit written");
    let scenario = std::fs::canonicalize(&scenario).expect("scenario");
    let binary = std::fs::canonicalize(env!("CARGO_BIN_EXE_aeroloop")).expect("binary");
    for line in [
        format!(
            "ExecStart={} run {} --realtime",
            binary.display(),
            scenario.display()
        ),
        "Restart=on-failure".to_string(),
        "RemoveIPC=no".to_string(),
        "LimitMEMLOCK=infinity".to_string(),
        "LimitRTPRIO=40".to_string(),
        "CPUAffinity=0".to_string(),
        "StateDirectory=aeroloop-scalar-ocm".to_string(),
        "WantedBy=multi-user.target".to_string(),
    ] {
        assert!(
            unit.lines().any(|l| l == line),
            "the unit has `{line}`:\n{unit}"
        );
    }
    match std::process::Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .output()
    {
        Ok(v) => assert!(
            v.status.success(),
            "systemd-analyze verify refuses the unit: {}",
            text(&v)
        ),
        Err(e) => eprintln!("skipped: systemd-analyze is not available here ({e})"),
    }
    // A scenario that does not load is bad input, and nothing is written.
    let bad = write(&dir, "bad.toml", "[run]\nname = \"x\"\n");
    let out = aeroloop()
        .args(["deploy", "systemd"])
        .arg(&bad)
        .arg("--out")
        .arg(dir.join("bad-units"))
        .output()
        .expect("deploy runs");
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(!dir.join("bad-units").exists());
}
