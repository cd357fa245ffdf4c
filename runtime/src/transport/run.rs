//! A run's identity on the machine: its id, the iceoryx2 configuration that isolates it (file
//! prefix and root directory), and the removal of whatever a run leaves behind.
use super::error::TransportError;
use super::service::Svc;
use iceoryx2::config::Config;
use iceoryx2::node::{Node, NodeState};
use iceoryx2::prelude::{CallbackProgression, FileName, Path, SemanticString};
use std::path::PathBuf;

/// A run id: names the run's services and files. Lowercase letters, digits and '-', 1..=24 bytes.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

/// A run id that breaks the rules.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("run id {0:?} is invalid: use 1 to 24 of a-z, 0-9 and '-'")]
pub struct RunIdError(pub String);

impl RunId {
    /// Checks and wraps a run id.
    pub fn new(id: &str) -> Result<Self, RunIdError> {
        let ok = !id.is_empty()
            && id.len() <= 24
            && id
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-');
        if ok {
            Ok(RunId(id.to_string()))
        } else {
            Err(RunIdError(id.to_string()))
        }
    }

    /// A fresh run id from the process id and the wall clock.
    #[must_use]
    pub fn generate() -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(0);
        let mixed = (nanos as u64) ^ (u64::from(std::process::id()) << 40);
        RunId(format!("r{:x}", mixed & 0xffff_ffff_ffff))
    }

    /// The id as text.
    #[must_use]
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this run (every shared-memory file of the run starts with it).
    #[must_use]
    pub fn file_prefix(&self) -> String {
        format!("al_{}_", self.0)
    }

    /// The iceoryx2 root directory of this run (node and service descriptions, sockets).
    #[must_use]
    pub fn root_dir(&self) -> PathBuf {
        PathBuf::from(format!("/tmp/iceoryx2/aeroloop/{}/", self.0))
    }
}

impl core::fmt::Display for RunId {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

/// The iceoryx2 configuration of one run: its own prefix and root directory.
pub fn run_config(run: &RunId) -> Result<Config, TransportError> {
    let err = |what: &'static str| {
        move |source| TransportError::Config {
            run: run.to_string(),
            what,
            source,
        }
    };
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(run.file_prefix().as_bytes()).map_err(err("prefix"))?;
    let root = run.root_dir();
    let root = Path::new(root.to_string_lossy().as_bytes()).map_err(err("root path"))?;
    cfg.global.set_root_path(&root);
    Ok(cfg)
}

/// What [`cleanup_run`] removed.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead iceoryx2 nodes whose resources were removed.
    pub dead_nodes: usize,
    /// Files removed from `/dev/shm`.
    pub shm_files: usize,
    /// Whether the run's root directory was removed.
    pub root_dir_removed: bool,
}

/// Removes every iceoryx2 resource of `run`: dead nodes' stale resources first (the iceoryx2 way),
/// then whatever is left under the run's prefix in `/dev/shm` and the run's root directory. Call it
/// only when no process of the run is alive.
pub fn cleanup_run(run: &RunId) -> CleanupReport {
    let mut report = CleanupReport {
        dead_nodes: remove_dead_nodes(run),
        ..CleanupReport::default()
    };
    let prefix = run.file_prefix();
    report.shm_files = remove_prefixed("/dev/shm", &prefix);
    report.root_dir_removed = std::fs::remove_dir_all(run.root_dir()).is_ok();
    report
}

/// Removes the stale resources of `run`'s dead iceoryx2 nodes (a killed process's ports, which
/// keep their slots taken: a restarted publisher could not be made) while the rest of the run
/// goes on; returns how many dead nodes were cleaned. iceoryx2 does this by itself only when a
/// node is made or dropped, never on send or receive, so the launcher calls it after reaping a
/// node (before its successor is started) and periodically.
pub fn remove_dead_nodes(run: &RunId) -> usize {
    let Ok(cfg) = run_config(run) else {
        return 0;
    };
    let mut removed = 0;
    let _ = Node::<Svc>::list(&cfg, |state| {
        if let NodeState::Dead(dead) = state {
            if dead.try_remove_stale_resources().is_ok() {
                removed += 1;
            }
        }
        CallbackProgression::Continue
    });
    removed
}

fn remove_prefixed(dir: &str, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
        .filter(|e| std::fs::remove_file(e.path()).is_ok())
        .count()
}

/// Resources of `run` still present: `/dev/shm` files with its prefix and its root directory.
#[must_use]
pub fn leftovers(run: &RunId) -> Vec<PathBuf> {
    let prefix = run.file_prefix();
    let mut found: Vec<PathBuf> = std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&prefix))
        .map(|e| e.path())
        .collect();
    if run.root_dir().exists() {
        found.push(run.root_dir());
    }
    found
}

/// Where every run's iceoryx2 root directory lives ([`RunId::root_dir`]).
const ROOTS: &str = "/tmp/iceoryx2/aeroloop";

/// Every run with resources on this machine: a root directory under `/tmp/iceoryx2/aeroloop/`
/// or a `/dev/shm` file with a run's prefix (`al_<run>_`), each run once, sorted.
#[must_use]
pub fn runs_present() -> Vec<RunId> {
    let mut found: Vec<RunId> = Vec::new();
    let names = |dir: &str| -> Vec<String> {
        std::fs::read_dir(dir)
            .into_iter()
            .flatten()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect()
    };
    for name in names(ROOTS) {
        if let Ok(run) = RunId::new(&name) {
            found.push(run);
        }
    }
    for name in names("/dev/shm") {
        // A run id has no '_': the prefix `al_<run>_` ends at the first one after `al_`.
        if let Some(run) = name
            .strip_prefix("al_")
            .and_then(|rest| rest.split_once('_'))
            .and_then(|(id, _)| RunId::new(id).ok())
        {
            found.push(run);
        }
    }
    found.sort_by(|a, b| a.0.cmp(&b.0));
    found.dedup();
    found
}

/// Whether any iceoryx2 node of `run` is alive, or cannot be told dead (its state is
/// inaccessible or undefined): only a run whose every node is dead may be cleaned.
#[must_use]
pub fn has_live_node(run: &RunId) -> bool {
    let Ok(cfg) = run_config(run) else {
        return false;
    };
    let mut live = false;
    let _ = Node::<Svc>::list(&cfg, |state| {
        if !matches!(state, NodeState::Dead(_)) {
            live = true;
        }
        CallbackProgression::Continue
    });
    live
}

/// One service of a run, as iceoryx2 lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceListing {
    /// Its name, `aeroloop/<run>/<topic>[/<source>]`.
    pub name: String,
    /// `publish_subscribe`, `event` or `request_response`.
    pub pattern: &'static str,
    /// The nodes attached to it (alive or not yet cleaned up).
    pub nodes: usize,
    /// A publish-subscribe service's subscriber queue depth (0 for the others).
    pub depth: usize,
}

/// Every service of `run`, sorted by name.
pub fn services_of(run: &RunId) -> Result<Vec<ServiceListing>, TransportError> {
    use iceoryx2::service::static_config::messaging_pattern::MessagingPattern;
    use iceoryx2::service::Service as _;
    let cfg = run_config(run)?;
    let mut out = Vec::new();
    Svc::list(&cfg, |s| {
        let pattern = match s.static_details.messaging_pattern() {
            MessagingPattern::PublishSubscribe(_) => "publish_subscribe",
            MessagingPattern::Event(_) => "event",
            MessagingPattern::RequestResponse(_) => "request_response",
            _ => "other",
        };
        let depth = match s.static_details.messaging_pattern() {
            MessagingPattern::PublishSubscribe(p) => p.subscriber_max_buffer_size(),
            _ => 0,
        };
        out.push(ServiceListing {
            name: s.static_details.name().to_string(),
            pattern,
            nodes: s.dynamic_details.as_ref().map_or(0, |d| d.nodes.len()),
            depth,
        });
        CallbackProgression::Continue
    })
    .map_err(|e| TransportError::List {
        run: run.to_string(),
        reason: format!("{e:?}"),
    })?;
    out.sort_by(|a, b| a.name.cmp(&b.name));
    Ok(out)
}

/// How long ago the newest of `run`'s resources was modified (`None`: nothing found, or no
/// time readable).
#[must_use]
pub fn newest_change_age(run: &RunId) -> Option<std::time::Duration> {
    let mut paths = leftovers(run);
    if let Ok(entries) = std::fs::read_dir(run.root_dir()) {
        paths.extend(entries.flatten().map(|e| e.path()));
    }
    paths
        .iter()
        .filter_map(|p| std::fs::metadata(p).and_then(|m| m.modified()).ok())
        .filter_map(|t| t.elapsed().ok())
        .min()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids_are_checked() {
        assert!(RunId::new("t-42").is_ok());
        assert!(RunId::new("").is_err());
        assert!(RunId::new("Has Space").is_err());
        assert!(RunId::new(&"x".repeat(25)).is_err());
        assert!(RunId::new(RunId::generate().as_str()).is_ok());
    }
}
