//! `[[link]]`: the network of each link, described by [`LinkSpec`] (the time room's own type: the
//! link models read it as it is), checked here with the scenario's keys.
//!
//! A link's problems are reported under `link[i]`: its values alone, then, when the run's
//! topology could be formed, the link against it — a topic and consumer the topology links, no
//! delay longer than the run, bus schedules on the base tick, and the empirical files (read now,
//! relative to the scenario's folder, their errors naming file and line).
use super::ValueError;
use crate::time::network::{check_links, LinkConfigError, LinkContext, LinkSpec};
use crate::time::Topology;
use std::path::Path;

fn located(e: LinkConfigError) -> ValueError {
    ValueError::new(e.key, e.reason)
}

/// Every problem of the `[[link]]` array at key `prefix` (e.g. `"link"`). `topology` is the run's
/// (`None` when the scenario's rates or length are invalid: those are reported by their own
/// sections, and only the links' values are checked); `duration_s` the run's length;
/// `base_dir` the folder relative empirical files are read from.
#[must_use]
pub fn validate_links(
    links: &[LinkSpec],
    prefix: &str,
    topology: Option<&Topology>,
    duration_s: f64,
    base_dir: &Path,
) -> Vec<ValueError> {
    let mut out = Vec::new();
    if let Some(topo) = topology {
        let existing: Vec<_> = topo.links().iter().map(|l| (l.topic, l.consumer)).collect();
        out.extend(
            check_links(links, &existing, prefix)
                .into_iter()
                .map(located),
        );
    }
    for (i, spec) in links.iter().enumerate() {
        let errors = match topology {
            Some(topo) => {
                let ctx = LinkContext {
                    base_dt_ns: topo.base_dt_ns(),
                    duration_s,
                    base_dir,
                };
                spec.plan(&ctx).err().unwrap_or_default()
            }
            None => spec.validate(),
        };
        let within = format!("{prefix}[{i}]");
        out.extend(errors.into_iter().map(|e| located(e.within(&within))));
    }
    out
}
