//! Faults injected into a running group from outside (`aeroloop inject RUN NODE FAULT`): a signal
//! to one of its processes, found by the run id on its command line — what an operator or a test
//! harness does to a flight computer's process group, and what the group must survive or report.
//!
//! Why signals and not a message: a message would need the target to be well enough to read it;
//! SIGKILL and SIGSTOP reach a process whatever it is doing, which is the point of the faults
//! they stand for (a crash, a hang). What the group does about them is the group's business.
//!
//! Every injection is first told to the scheduler over the run's command channel
//! ([`crate::transport::CommandClient`]), which records it in the log (`fault_injected`) at the
//! frame it is about to release and answers with it; a link cut (`TOPIC:CONSUMER cut:DURATION`)
//! is done by the scheduler itself — the ticks say the link lost its frames — so it needs the
//! answer. A signal goes out even when no answer comes (the scheduler may be the one stopped).
use super::sweep::processes_of;
use crate::transport::{RunId, TransportBuilder};
use aeroloop_schemas::{event_code, severity, Event, NodeRole, Topic};
use std::time::Duration;

/// How long an injection waits for the scheduler to record it.
pub const RECORD_PATIENCE: Duration = Duration::from_millis(500);

/// A fault an operator can inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Injection {
    /// SIGKILL: the process dies at once, without a word.
    Kill,
    /// SIGTERM: the process is asked to stop.
    Term,
    /// SIGSTOP — the process hangs — then, after the duration if one is given, SIGCONT.
    Stop(Option<Duration>),
    /// SIGCONT: a stopped process goes on.
    Cont,
    /// A link (`TOPIC:CONSUMER`) releases nothing for the duration: the consumer holds.
    Cut(Duration),
}

impl std::fmt::Display for Injection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Injection::Kill => f.write_str("kill"),
            Injection::Term => f.write_str("term"),
            Injection::Stop(None) => f.write_str("stop"),
            Injection::Stop(Some(d)) => write!(f, "stop:{}ms", d.as_millis()),
            Injection::Cont => f.write_str("cont"),
            Injection::Cut(d) => write!(f, "cut:{}ms", d.as_millis()),
        }
    }
}

/// Why a fault's text is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InjectionParseError {
    /// Not a fault this command knows.
    #[error("unknown fault `{0}`: expected kill, term, stop, stop:DURATION (e.g. stop:300ms, stop:1.5s), cont, or for a link cut:DURATION")]
    Unknown(String),
    /// `stop:` with a duration that is not one.
    #[error("fault `{text}`: `{duration}` is not a duration (a number followed by ms or s, > 0, under a day)")]
    Duration {
        /// The whole fault.
        text: String,
        /// The duration part.
        duration: String,
    },
}

impl std::str::FromStr for Injection {
    type Err = InjectionParseError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "kill" => return Ok(Injection::Kill),
            "term" => return Ok(Injection::Term),
            "stop" => return Ok(Injection::Stop(None)),
            "cont" => return Ok(Injection::Cont),
            _ => {}
        }
        let (d, make): (&str, fn(Duration) -> Injection) =
            if let Some(d) = text.strip_prefix("stop:") {
                (d, |d| Injection::Stop(Some(d)))
            } else if let Some(d) = text.strip_prefix("cut:") {
                (d, Injection::Cut)
            } else {
                return Err(InjectionParseError::Unknown(text.to_string()));
            };
        let bad = || InjectionParseError::Duration {
            text: text.to_string(),
            duration: d.to_string(),
        };
        let (number, scale) = if let Some(ms) = d.strip_suffix("ms") {
            (ms, 1e-3)
        } else if let Some(s) = d.strip_suffix('s') {
            (s, 1.0)
        } else {
            return Err(bad());
        };
        let seconds = number.trim().parse::<f64>().map_err(|_| bad())? * scale;
        if !(seconds.is_finite() && seconds > 0.0 && seconds < 86_400.0) {
            return Err(bad());
        }
        Ok(make(Duration::from_secs_f64(seconds)))
    }
}

/// Whom a fault is injected into: a node of the group, its launcher, or a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// `aeroloop node <role> ...`.
    Node(NodeRole),
    /// `aeroloop run ...`, the launcher.
    Launcher,
    /// A link, `TOPIC:CONSUMER` (a topic as one consumer sees it).
    Link(Topic, NodeRole),
}

impl std::str::FromStr for Target {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        if text == "launcher" {
            return Ok(Target::Launcher);
        }
        if let Some((topic, consumer)) = text.split_once(':') {
            let t = Topic::ALL.into_iter().find(|t| t.name() == topic);
            let c = NodeRole::from_name(consumer);
            return match (t, c) {
                (Some(t), Some(c)) => Ok(Target::Link(t, c)),
                (None, _) => Err(format!("link `{text}`: unknown topic `{topic}`")),
                (_, None) => Err(format!("link `{text}`: unknown consumer `{consumer}`")),
            };
        }
        NodeRole::from_name(text).map(Target::Node).ok_or_else(|| {
            format!(
                "unknown node `{text}`: expected launcher, {}",
                aeroloop_schemas::NODE_ROLES
                    .iter()
                    .map(|r| r.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
    }
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Node(r) => write!(f, "{r}"),
            Target::Launcher => f.write_str("launcher"),
            Target::Link(t, c) => write!(f, "{}:{}", t.name(), c.name()),
        }
    }
}

/// Why a fault could not be injected.
#[derive(Debug, thiserror::Error)]
pub enum InjectError {
    /// No process carries the run id.
    #[error("no process of run `{0}` is alive on this machine")]
    NoSuchRun(RunId),
    /// The run has no live process for the target.
    #[error("run `{run}` has no live {target} process")]
    NoSuchTarget {
        /// The run.
        run: RunId,
        /// Whom.
        target: Target,
    },
    /// A link can only be cut, and only a link can be.
    #[error("`{fault}` cannot be injected into {target}: a link (TOPIC:CONSUMER) takes cut:DURATION, a process a signal")]
    Mismatch {
        /// Whom.
        target: Target,
        /// The fault.
        fault: Injection,
    },
    /// The scheduler did not take the cut: no answer, or it refused (the text says why).
    #[error("the link cut {target} was not done in run `{run}`: {why}")]
    NotCut {
        /// The run.
        run: RunId,
        /// The link.
        target: Target,
        /// Why.
        why: String,
    },
    /// kill(2) failed.
    #[error("signal {signal} to {target} (pid {pid}) of run `{run}`: {source}")]
    Signal {
        /// The run.
        run: RunId,
        /// Whom.
        target: Target,
        /// Its pid.
        pid: u32,
        /// The signal's name.
        signal: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
}

/// The process of `target` in `run`, if alive: the first live process carrying the run id whose
/// command line is `aeroloop node <role> ...` (or, for the launcher, `aeroloop run ...`).
#[must_use]
pub fn process_of(run: &RunId, target: Target) -> Option<u32> {
    processes_for(run, target).into_iter().next()
}

/// Every live process of `target` in `run` (a restarted node's successor may be starting while
/// the process it replaces is not reaped yet).
#[must_use]
pub fn processes_for(run: &RunId, target: Target) -> Vec<u32> {
    processes_of(run)
        .into_iter()
        .filter(|pid| {
            let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else {
                return false;
            };
            let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
            match target {
                Target::Node(role) => args
                    .windows(2)
                    .any(|w| w[0] == b"node" && w[1] == role.name().as_bytes()),
                Target::Launcher => args.get(1).is_some_and(|a| *a == b"run"),
                // A link is no process: its cut is the scheduler's.
                Target::Link(..) => false,
            }
        })
        .collect()
}

/// What was done, when (CLOCK_MONOTONIC, the clock of the log's stamps).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Injected {
    /// The process signalled (`None`: a link cut, done by the scheduler).
    pub pid: Option<u32>,
    /// The frame the scheduler recorded it at (`fault_injected`), or why it was not recorded.
    pub recorded: Result<u64, String>,
    /// When the (first) signal was sent, ns.
    pub sent_ns: u64,
    /// For a timed stop: when SIGCONT was sent, ns.
    pub continued_ns: Option<u64>,
}

fn signal(run: &RunId, target: Target, pid: u32, sig: libc::c_int) -> Result<u64, InjectError> {
    let name = match sig {
        libc::SIGKILL => "SIGKILL",
        libc::SIGTERM => "SIGTERM",
        libc::SIGSTOP => "SIGSTOP",
        _ => "SIGCONT",
    };
    let at = super::clock::monotonic_ns();
    // SAFETY: kill(2) with a pid read from /proc for this run's own process; no memory is shared.
    if unsafe { libc::kill(pid as libc::pid_t, sig) } != 0 {
        return Err(InjectError::Signal {
            run: run.clone(),
            target,
            pid,
            signal: name,
            source: std::io::Error::last_os_error(),
        });
    }
    Ok(at)
}

/// Tells the scheduler of `run` what is injected (`text`, for `seconds`), for the log: the frame
/// it recorded it at, or why not.
fn record(run: &RunId, text: &str, seconds: f64) -> Result<u64, String> {
    crate::transport::quiet_iceoryx2();
    let transport = TransportBuilder::new(run.clone(), "inject")
        .create()
        .map_err(|e| format!("{e}"))?;
    let client = transport.command_client().map_err(|e| format!("{e}"))?;
    let request = Event::new(severity::WARNING, event_code::FAULT_INJECTED, seconds, text);
    let answer = client
        .request(&request, RECORD_PATIENCE)
        .map_err(|e| format!("{e}"))?;
    if answer.value == 1.0 {
        Ok(answer.header.frame)
    } else {
        Err(format!("the scheduler refused it: {}", answer.text()))
    }
}

/// Injects `fault` into `target` of `run`, told to the scheduler first (recorded in the log); a
/// timed stop returns after the SIGCONT.
pub fn inject(run: &RunId, target: Target, fault: Injection) -> Result<Injected, InjectError> {
    let text = format!("{fault} {target}");
    if let (Target::Link(..), Injection::Cut(d)) = (target, fault) {
        if processes_of(run).is_empty() {
            return Err(InjectError::NoSuchRun(run.clone()));
        }
        let text = format!("cut {target}");
        let sent_ns = super::clock::monotonic_ns();
        let frame = record(run, &text, d.as_secs_f64()).map_err(|why| InjectError::NotCut {
            run: run.clone(),
            target,
            why,
        })?;
        return Ok(Injected {
            pid: None,
            recorded: Ok(frame),
            sent_ns,
            continued_ns: None,
        });
    }
    let sig = match fault {
        Injection::Kill => libc::SIGKILL,
        Injection::Term => libc::SIGTERM,
        Injection::Stop(_) => libc::SIGSTOP,
        Injection::Cont => libc::SIGCONT,
        Injection::Cut(_) => return Err(InjectError::Mismatch { target, fault }),
    };
    if matches!(target, Target::Link(..)) {
        return Err(InjectError::Mismatch { target, fault });
    }
    let pid = match process_of(run, target) {
        Some(pid) => pid,
        None if processes_of(run).is_empty() => return Err(InjectError::NoSuchRun(run.clone())),
        None => {
            return Err(InjectError::NoSuchTarget {
                run: run.clone(),
                target,
            })
        }
    };
    let seconds = match fault {
        Injection::Stop(Some(d)) => d.as_secs_f64(),
        _ => 0.0,
    };
    // Recorded first: the scheduler may be the process stopped or killed.
    let recorded = record(run, &text, seconds);
    let sent_ns = signal(run, target, pid, sig)?;
    let continued_ns = match fault {
        Injection::Stop(Some(d)) => {
            std::thread::sleep(d);
            Some(signal(run, target, pid, libc::SIGCONT)?)
        }
        _ => None,
    };
    Ok(Injected {
        pid: Some(pid),
        recorded,
        sent_ns,
        continued_ns,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_and_bad_ones_are_named() {
        assert_eq!("kill".parse(), Ok(Injection::Kill));
        assert_eq!("stop".parse(), Ok(Injection::Stop(None)));
        assert_eq!(
            "stop:300ms".parse(),
            Ok(Injection::Stop(Some(Duration::from_millis(300))))
        );
        assert_eq!(
            "stop:1.5s".parse(),
            Ok(Injection::Stop(Some(Duration::from_millis(1500))))
        );
        for bad in ["stop:", "stop:-1s", "stop:abc", "stop:5", "stop:0ms"] {
            let e = bad.parse::<Injection>().unwrap_err();
            assert!(
                matches!(e, InjectionParseError::Duration { .. }),
                "{bad}: {e}"
            );
        }
        let e = "explode".parse::<Injection>().unwrap_err();
        assert!(e.to_string().contains("unknown fault `explode`"), "{e}");
        assert_eq!("launcher".parse(), Ok(Target::Launcher));
        assert_eq!("controller".parse(), Ok(Target::Node(NodeRole::Controller)));
        assert!("pilot"
            .parse::<Target>()
            .unwrap_err()
            .contains("unknown node `pilot`"));
        // A link, as `aeroloop margin --link` names it, and its cut.
        assert_eq!(
            "actuator_command:actuator".parse(),
            Ok(Target::Link(Topic::ActuatorCommand, NodeRole::Actuator))
        );
        assert_eq!(
            "cut:200ms".parse(),
            Ok(Injection::Cut(Duration::from_millis(200)))
        );
        assert!(matches!(
            "cut:-2s".parse::<Injection>(),
            Err(InjectionParseError::Duration { .. })
        ));
        // What the scheduler records and parses back: the fault, then whom.
        let t = Target::Link(Topic::Sensors, NodeRole::Estimator);
        assert_eq!(t.to_string(), "sensors:estimator");
        assert_eq!(
            format!(
                "{} {}",
                Injection::Stop(Some(Duration::from_millis(300))),
                Target::Node(NodeRole::Controller)
            ),
            "stop:300ms controller"
        );
    }
}
