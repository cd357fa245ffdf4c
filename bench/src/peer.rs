//! The peer: one participant of a ring, in a process of its own, started by the engine as
//! `<program> bench-peer --run-id <run> <spec as JSON>`.
//!
//! It talks to the engine in lines — written by hand, since it is four words over a pipe:
//! the peer prints `ready <address>` once its ports exist, the engine answers `go <address of the
//! next participant>` once every participant is ready, and the peer prints `rtt <ns> <ns> …`
//! (the origin) or `done` (a relay) at the end, or `error <message>` when something failed. It
//! keeps its ports until the engine closes its stdin, so no port goes away while a token it sent
//! is still on its way.
use crate::mechanisms::{self, pin_participant, LinkError, RingSpec};
use std::io::{BufRead, Write};

/// The subcommand (first argument) that makes a bench binary a peer.
pub const PEER_SUBCOMMAND: &str = "bench-peer";

/// What a peer could not do.
#[derive(Debug, thiserror::Error)]
pub enum PeerError {
    /// The arguments are not `--run-id <run> <spec>`.
    #[error("bench-peer arguments: {0} (expected --run-id RUN SPEC)")]
    Args(String),
    /// The spec is not a ring spec.
    #[error("bench-peer spec")]
    Spec(#[source] serde_json::Error),
    /// The mechanism failed.
    #[error("participant {index}'s ring")]
    Link {
        /// The participant.
        index: usize,
        /// The mechanism's error.
        #[source]
        source: LinkError,
    },
    /// The engine said something unexpected, or hung up.
    #[error("the engine said {0:?}, expected `go ADDRESS`")]
    Protocol(String),
    /// stdin or stdout failed.
    #[error("talking to the engine")]
    Io(#[source] std::io::Error),
}

/// For a bench binary that is its own peer ([`crate::PeerProgram::this_binary`]): when this
/// process was started as a peer (`<binary> bench-peer …`), runs the participant and returns the
/// exit code; `None` when it was started as the bench itself.
#[must_use]
pub fn run_as_peer_if_asked() -> Option<std::process::ExitCode> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) != Some(PEER_SUBCOMMAND) {
        return None;
    }
    Some(match peer_main(&args[1..]) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::FAILURE
        }
    })
}

/// Runs one participant as `args` (the arguments after the subcommand) say.
pub fn peer_main(args: &[String]) -> Result<(), PeerError> {
    let (run, spec) = match args {
        [flag, run, spec] if flag == "--run-id" => (run, spec),
        _ => return Err(PeerError::Args(format!("{args:?}"))),
    };
    let spec: RingSpec = serde_json::from_str(spec).map_err(PeerError::Spec)?;
    if &spec.run != run {
        return Err(PeerError::Args(format!(
            "--run-id {run} but the spec's run is {}",
            spec.run
        )));
    }
    let result = participate(&spec);
    if let Err(e) = &result {
        let mut msg = e.to_string();
        let mut cause = std::error::Error::source(e);
        while let Some(c) = cause {
            msg.push_str(&format!(": {c}"));
            cause = c.source();
        }
        let _ = say(&format!("error {}", msg.replace('\n', " ")));
    }
    result
}

fn say(line: &str) -> Result<(), PeerError> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{line}")
        .and_then(|()| out.flush())
        .map_err(PeerError::Io)
}

fn participate(spec: &RingSpec) -> Result<(), PeerError> {
    let index = spec.index;
    let link_err = |source| PeerError::Link { index, source };
    aeroloop_runtime::transport::quiet_iceoryx2();
    pin_participant(spec, index).map_err(link_err)?;
    let pending = mechanisms::prepare(spec).map_err(link_err)?;
    say(&format!("ready {}", pending.address()))?;

    let mut line = String::new();
    std::io::stdin()
        .lock()
        .read_line(&mut line)
        .map_err(PeerError::Io)?;
    let next = line
        .trim_end()
        .strip_prefix("go ")
        .ok_or_else(|| PeerError::Protocol(line.trim_end().to_string()))?;
    let mut link = pending.connect(next).map_err(link_err)?;

    if index == 0 {
        let rtts = mechanisms::run_origin(link.as_mut(), spec.round_trips).map_err(link_err)?;
        let mut text = String::with_capacity(rtts.len() * 8 + 4);
        text.push_str("rtt");
        for r in rtts {
            text.push(' ');
            text.push_str(&r.to_string());
        }
        say(&text)?;
    } else {
        mechanisms::run_relay(link.as_mut(), spec.round_trips).map_err(link_err)?;
        say("done")?;
    }
    // Until the engine hangs up (EOF) or says anything more.
    line.clear();
    let _ = std::io::stdin().lock().read_line(&mut line);
    drop(link);
    Ok(())
}
