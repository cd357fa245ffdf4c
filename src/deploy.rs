//! `aeroloop deploy systemd`: the unit that starts a scenario's process group at boot on a flight
//! computer, with the profile it needs.
//!
//! Why these settings: `Restart=on-failure` restarts the whole group when a node fails (the
//! launcher exits 1); `RemoveIPC=no` because iceoryx2 keeps a run's state in `/dev/shm` and
//! systemd would otherwise remove it under a running group; `LimitMEMLOCK=infinity` and
//! `LimitRTPRIO` let the nodes lock their memory and take their SCHED_FIFO priorities without
//! running as root; `CPUAffinity` keeps the group on the cores its nodes are pinned to; every run
//! writes its log under the unit's `StateDirectory` (`runs/<name>-<run id>.alog`), so a restart
//! never overwrites the log of the run that failed.
use crate::scenario::Scenario;
use aeroloop_runtime::scenario::{Loaded, RunMode};
use aeroloop_schemas::NODE_ROLES;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// What the unit runs.
#[derive(Debug, Clone)]
pub struct UnitOptions {
    /// The aeroloop binary the unit starts (absolute).
    pub binary: PathBuf,
    /// The scenario file (absolute).
    pub scenario: PathBuf,
    /// Real time whatever `[run] mode` says.
    pub realtime: bool,
}

/// The unit's file name for a run called `name`: `aeroloop-<name>.service`, every character a
/// unit name cannot hold replaced by `-`.
#[must_use]
pub fn unit_name(name: &str) -> String {
    let clean: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-') {
                c
            } else {
                '-'
            }
        })
        .collect();
    format!("aeroloop-{clean}.service")
}

/// Quotes an argument for a systemd command line.
fn quote(p: &Path) -> String {
    let s = p.display().to_string();
    if s.chars()
        .any(|c| c.is_whitespace() || c == '"' || c == '\\')
    {
        format!("\"{}\"", s.replace('\\', "\\\\").replace('"', "\\\""))
    } else {
        s
    }
}

/// The unit's text.
#[must_use]
pub fn unit(loaded: &Loaded<Scenario>, opts: &UnitOptions) -> String {
    let s = &loaded.value;
    let mode = s.mode(opts.realtime);
    let name = unit_name(&s.run.name);
    let dir = name.trim_end_matches(".service");
    let mut cpus: Vec<usize> = NODE_ROLES
        .iter()
        .filter_map(|r| s.nodes.get(*r).cpu)
        .collect();
    cpus.sort_unstable();
    cpus.dedup();
    let rtprio = NODE_ROLES
        .iter()
        .filter_map(|r| s.nodes.get(*r).priority)
        .max();
    let mut u = String::new();
    // Writing to a String cannot fail; the results are ignored on purpose.
    let _ = writeln!(u, "# Written by `aeroloop deploy systemd`. Install:");
    let _ = writeln!(u, "#   sudo cp {name} /etc/systemd/system/");
    let _ = writeln!(
        u,
        "#   sudo systemctl daemon-reload && sudo systemctl enable --now {name}"
    );
    let _ = writeln!(u, "[Unit]");
    let _ = writeln!(
        u,
        "Description=aeroloop process group: {} ({}, {})",
        s.run.name,
        opts.scenario.display(),
        mode.name()
    );
    let _ = writeln!(u, "After=local-fs.target");
    let _ = writeln!(u, "StartLimitIntervalSec=60");
    let _ = writeln!(u, "StartLimitBurst=5");
    let _ = writeln!(u);
    let _ = writeln!(u, "[Service]");
    let _ = writeln!(u, "Type=simple");
    let realtime = if mode == RunMode::Realtime && !matches!(s.run.mode, RunMode::Realtime) {
        " --realtime"
    } else {
        ""
    };
    let _ = writeln!(
        u,
        "ExecStart={} run {}{realtime}",
        quote(&opts.binary),
        quote(&opts.scenario)
    );
    let _ = writeln!(u, "StateDirectory={dir}");
    let _ = writeln!(u, "WorkingDirectory=/var/lib/{dir}");
    let _ = writeln!(u, "Restart=on-failure");
    let _ = writeln!(u, "RestartSec=2");
    let _ = writeln!(
        u,
        "# iceoryx2 keeps the run's state in /dev/shm: systemd must not remove it."
    );
    let _ = writeln!(u, "RemoveIPC=no");
    let _ = writeln!(u, "LimitMEMLOCK=infinity");
    let _ = writeln!(u, "LimitRTPRIO={}", rtprio.unwrap_or(0));
    if !cpus.is_empty() {
        let list: Vec<String> = cpus.iter().map(ToString::to_string).collect();
        let _ = writeln!(u, "CPUAffinity={}", list.join(" "));
    }
    let _ = writeln!(u, "KillMode=control-group");
    let _ = writeln!(u, "TimeoutStopSec=10");
    let _ = writeln!(u);
    let _ = writeln!(u, "[Install]");
    let _ = writeln!(u, "WantedBy=multi-user.target");
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_names_hold_only_what_systemd_allows() {
        assert_eq!(unit_name("scalar-ocm"), "aeroloop-scalar-ocm.service");
        assert_eq!(unit_name("my run/2"), "aeroloop-my-run-2.service");
    }

    #[test]
    fn paths_with_spaces_are_quoted() {
        assert_eq!(quote(Path::new("/opt/a b/x")), "\"/opt/a b/x\"");
        assert_eq!(quote(Path::new("/opt/ab")), "/opt/ab");
    }
}
