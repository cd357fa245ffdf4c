//! What the machine is: CPU model, online cores, this process's affinity set, kernel and load.
//!
//! Every result is printed and stored with it, because latency figures mean nothing without the
//! machine (these VMs' speed varies about 2.5× between days, and a loaded machine doubles a tail).
//! Read by hand from `/proc` and `uname(2)`: no well-kept crate gives exactly these few fields
//! without pulling in a system-information library many times the size of this file.
use serde::Serialize;

/// The machine a bench ran on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Machine {
    /// The CPU model (`model name` of `/proc/cpuinfo`), or "unknown".
    pub cpu_model: String,
    /// Cores online.
    pub online_cores: usize,
    /// The cores this process may run on (its affinity set), ascending.
    pub affinity: Vec<usize>,
    /// The kernel release (`uname -r`).
    pub kernel: String,
    /// The 1-, 5- and 15-minute load averages when the bench started.
    pub load_start: [f64; 3],
    /// The same when it ended (equal to `load_start` until [`Machine::finish`]).
    pub load_end: [f64; 3],
    /// The 1-minute load average after each round ([`Machine::note_load`]).
    pub load_after_rounds: Vec<f64>,
}

impl Machine {
    /// Reads the machine now.
    #[must_use]
    pub fn read() -> Self {
        let load = load_average();
        Machine {
            cpu_model: cpu_model(),
            online_cores: online_cores(),
            affinity: affinity(),
            kernel: kernel_release(),
            load_start: load,
            load_end: load,
            load_after_rounds: Vec::new(),
        }
    }

    /// Notes the 1-minute load average now (after a round).
    pub fn note_load(&mut self) {
        self.load_after_rounds.push(load_average()[0]);
    }

    /// Notes the load average at the end of the bench.
    pub fn finish(&mut self) {
        self.load_end = load_average();
    }

    /// One line for a terminal.
    #[must_use]
    pub fn line(&self) -> String {
        let l = |a: [f64; 3]| format!("{:.2} {:.2} {:.2}", a[0], a[1], a[2]);
        let rounds: Vec<String> = self
            .load_after_rounds
            .iter()
            .map(|v| format!("{v:.2}"))
            .collect();
        format!(
            "{} · {} cores online, affinity {:?} · Linux {} · load {} at start, {} at end, \
             1-min load after each round [{}]",
            self.cpu_model,
            self.online_cores,
            self.affinity,
            self.kernel,
            l(self.load_start),
            l(self.load_end),
            rounds.join(" ")
        )
    }
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".to_string())
}

fn online_cores() -> usize {
    // SAFETY: sysconf reads a system constant and touches no memory of ours.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(0)
}

/// The affinity set, as core_affinity reads it (`sched_getaffinity`).
fn affinity() -> Vec<usize> {
    let mut ids: Vec<usize> = core_affinity::get_core_ids()
        .unwrap_or_default()
        .into_iter()
        .map(|c| c.id)
        .collect();
    ids.sort_unstable();
    ids
}

fn kernel_release() -> String {
    // SAFETY: utsname is plain old data; uname fills it and we read it only on success.
    let mut u: libc::utsname = unsafe { std::mem::zeroed() };
    if unsafe { libc::uname(&mut u) } != 0 {
        return "unknown".to_string();
    }
    let bytes: Vec<u8> = u
        .release
        .iter()
        .take_while(|&&c| c != 0)
        .map(|&c| c as u8)
        .collect();
    String::from_utf8_lossy(&bytes).into_owned()
}

fn load_average() -> [f64; 3] {
    let mut l = [0.0f64; 3];
    // SAFETY: getloadavg writes at most 3 doubles into the array we pass.
    let n = unsafe { libc::getloadavg(l.as_mut_ptr(), 3) };
    if n < 3 {
        return [f64::NAN; 3];
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_machine_is_described() {
        let m = Machine::read();
        assert!(m.online_cores >= 1);
        assert!(!m.affinity.is_empty());
        assert!(!m.kernel.is_empty() && m.kernel != "unknown");
        assert!(m.line().contains(&m.kernel));
    }
}
