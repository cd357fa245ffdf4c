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
//! frame it is about to release and answers with it. A link cut (`TOPIC:CONSUMER cut:DURATION`),
//! a corruption of a node's outputs (`NODE corrupt:HOW[:DURATION]`) and a slowed node (`NODE
//! slow:COMPUTE[:DURATION]`) and a failed sensor or surface (`sensor:NAME stuck`, `surface:NAME
//! jam`, ...) are done by the scheduler itself — its ticks say the link lost its frames, tell the
//! node's shell to damage what it publishes or to spin before each step, or tell the plant or the
//! actuator which of its parts failed how — so they need the answer. A signal goes out even when no answer comes (the
//! scheduler may be the one stopped). The faults' words are [`crate::scenario::Injection`]'s.
use super::common::processes_of;
pub use super::common::{oldest_alive, process_of, processes_for};
pub use crate::scenario::{Injection, InjectionParseError, Target};
use crate::time::STEP_ROLES;
use crate::transport::{RunId, TransportBuilder};
use aeroloop_schemas::{event_code, severity, Event, EVENT_TEXT_LEN};
use std::time::Duration;

/// How long an injection waits for the scheduler to record it.
pub const RECORD_PATIENCE: Duration = Duration::from_millis(500);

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
    /// A link can only be cut, and only a link can be; only a step node (plant, estimator,
    /// controller, actuator) can have its outputs corrupted or its steps slowed.
    #[error("`{fault}` cannot be injected into {target}: a link (TOPIC:CONSUMER) takes cut:DURATION, a process a signal, corrupt:HOW or slow:COMPUTE a step node (plant, estimator, controller, actuator), a sensor (sensor:NAME) stuck, bias=VALUE or noise=FACTOR, and a surface (surface:NAME) jam, loss=FACTOR or hard_over=max|min")]
    Mismatch {
        /// Whom.
        target: Target,
        /// The fault.
        fault: Injection,
    },
    /// The request, as the scheduler records it, would not fit an event's text: it would be
    /// recorded cut, and read back as another.
    #[error("the request `{request}` is {} bytes, more than the {EVENT_TEXT_LEN} the log records of it: write the value with fewer digits or name the part more briefly", request.len())]
    RequestTooLong {
        /// The request.
        request: String,
    },
    /// The scheduler did not take a fault only it can do (a link cut, a corruption): no
    /// answer, or it refused (the text says why).
    #[error("`{fault}` into {target} was not done in run `{run}`: {why}")]
    NotDone {
        /// The run.
        run: RunId,
        /// Whom.
        target: Target,
        /// The fault.
        fault: Injection,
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

/// Tells the scheduler of `run` what is injected ([`Injection::request`]), for the log: the
/// frame it recorded it at, or why not.
fn record(run: &RunId, fault: Injection, target: Target) -> Result<u64, String> {
    crate::transport::quiet_iceoryx2();
    let transport = TransportBuilder::new(run.clone(), "inject")
        .create()
        .map_err(|e| format!("{e}"))?;
    let client = transport.command_client().map_err(|e| format!("{e}"))?;
    let (text, seconds) = fault.request(target);
    let request = Event::new(
        severity::WARNING,
        event_code::FAULT_INJECTED,
        seconds,
        &text,
    );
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
    let by_scheduler = match (target, fault) {
        (Target::Link(..), Injection::Cut(_)) => true,
        // The step nodes' shells take the orders of the ticks (the logger's and scheduler's
        // would not).
        (Target::Node(role), Injection::Corrupt(..) | Injection::Slow(..))
            if STEP_ROLES.contains(&role) =>
        {
            true
        }
        // A sensor's fault into a sensor, a surface's into a surface.
        (Target::Sensor(_), Injection::Part(p, _)) if p.is_sensor() => true,
        (Target::Surface(_), Injection::Part(p, _)) if !p.is_sensor() => true,
        (Target::Link(..) | Target::Sensor(_) | Target::Surface(_), _)
        | (
            _,
            Injection::Cut(_) | Injection::Corrupt(..) | Injection::Slow(..) | Injection::Part(..),
        ) => return Err(InjectError::Mismatch { target, fault }),
        _ => false,
    };
    let (request, _) = fault.request(target);
    if request.len() > EVENT_TEXT_LEN {
        return Err(InjectError::RequestTooLong { request });
    }
    if by_scheduler {
        // Done by the scheduler's ticks: without its answer nothing was done.
        if processes_of(run).is_empty() {
            return Err(InjectError::NoSuchRun(run.clone()));
        }
        let sent_ns = super::clock::monotonic_ns();
        let frame = record(run, fault, target).map_err(|why| InjectError::NotDone {
            run: run.clone(),
            target,
            fault,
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
        Injection::Cut(_) | Injection::Corrupt(..) | Injection::Slow(..) | Injection::Part(..) => {
            return Err(InjectError::Mismatch { target, fault })
        }
    };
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
    // Recorded first: the scheduler may be the process stopped or killed.
    let recorded = record(run, fault, target);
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
    fn a_request_the_log_could_not_record_whole_is_refused_before_the_run_is_asked() {
        // The longest sensor name (40 bytes) with a bias of many digits: 78 bytes of request.
        let target: Target = format!("sensor:{}", "s".repeat(40))
            .parse()
            .expect("a sensor");
        let fault: Injection = "bias=-0.000012345678901234567".parse().expect("a bias");
        let (request, _) = fault.request(target);
        assert!(request.len() > EVENT_TEXT_LEN, "{request}");
        // No such run: the length is refused first, naming the request.
        let run = RunId::new("rnone").expect("a run id");
        match inject(&run, target, fault) {
            Err(e @ InjectError::RequestTooLong { .. }) => {
                let said = e.to_string();
                assert!(
                    said.contains(&request) && said.contains("more than the 64"),
                    "{said}"
                );
            }
            other => panic!("{other:?}"),
        }
        // The same fault into a short name fits, and goes on to look for the run.
        let short: Target = "sensor:q".parse().expect("a sensor");
        assert!(matches!(
            inject(&run, short, fault),
            Err(InjectError::NoSuchRun(_))
        ));
    }
}
