//! The live view: a running group served to Foxglove over its WebSocket protocol
//! (`foxglove.websocket.v1`), `aeroloop live RUN` or `aeroloop run SCENARIO --live [ADDR]`.
//!
//! A process of its own, beside the group (never in it): it reads every topic of the run through
//! read-only observers (`process::observer`) — which the run's publishers overwrite when it
//! falls behind, so it can never slow or block the loop — and sends each sample, as the MCAP
//! export's JSON message, to every viewer subscribed to its channel. A viewer that does not keep
//! up has its messages dropped, not queued without end: each connection's send buffer is
//! bounded, a message that does not fit is dropped and counted, and the count is sent to the
//! viewer as a status message and printed when the view ends.
//!
//! Written on `tungstenite` (the WebSocket framing and handshake) rather than the `foxglove`
//! SDK: the protocol's part used here is four JSON messages and one binary frame, and the SDK
//! would bring an async runtime into a binary that has none.
use aeroloop_runtime::log::{topic_json_schema, value_columns, Widths};
use aeroloop_runtime::process::observer::{
    topics_of, AnySubscriber, ObserveError, Observer, SampleText, TopicSource,
};
use aeroloop_runtime::process::signals;
use aeroloop_schemas::record::SignalNames;
use aeroloop_schemas::{Topic, MAX_PARAMS, MAX_STATES, MAX_SURFACES};
use serde_json::json;
use std::collections::BTreeMap;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::time::{Duration, Instant};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::protocol::WebSocketConfig;
use tungstenite::{Message, WebSocket};

/// The subprotocol Foxglove asks for.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Foxglove's default address.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";
/// The longest a viewer's handshake may keep the view waiting, per read.
const HANDSHAKE: Duration = Duration::from_millis(250);
/// Bytes a viewer's connection may hold unsent before its messages are dropped.
const SEND_BUFFER: usize = 1 << 20;

/// Why the live view stopped.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The run could not be observed.
    #[error(transparent)]
    Observe(#[from] ObserveError),
    /// The signal handlers could not be installed.
    #[error("installing the signal handlers: {0}")]
    Signals(std::io::Error),
    /// The address could not be listened on.
    #[error("cannot listen on {addr}: {source}")]
    Listen {
        /// The address.
        addr: String,
        /// Why.
        source: std::io::Error,
    },
}

/// A channel: one topic (and source) of the run.
struct Channel {
    id: u32,
    topic: TopicSource,
    subscriber: AnySubscriber,
}

/// One viewer.
struct Viewer {
    ws: WebSocket<TcpStream>,
    /// channel id → the viewer's subscription id.
    subscriptions: BTreeMap<u32, u32>,
    dropped: u64,
    dropped_told: u64,
}

/// Widths that hold every entry the run names (for the advertised schemas; a message may carry
/// more fields, which viewers show as well).
fn widths_named(topic: Topic, names: &SignalNames) -> Widths {
    match topic {
        Topic::Sensors => Widths {
            len: names.sensors.len().min(MAX_STATES),
            r_len: 0,
        },
        Topic::Estimate => Widths {
            len: names.estimate.len().min(MAX_STATES),
            r_len: names.parameters.len().min(MAX_PARAMS),
        },
        Topic::ActuatorCommand => Widths {
            len: names.commands.len().min(MAX_SURFACES),
            r_len: 0,
        },
        Topic::SurfacePositions => Widths {
            len: names.surfaces.len().min(MAX_SURFACES),
            r_len: 0,
        },
        Topic::ControllerTelemetry => Widths {
            len: names.tracked.len().min(MAX_STATES),
            r_len: names.references.len().min(MAX_SURFACES),
        },
        _ => Widths::default(),
    }
}

fn channel_name(t: &TopicSource) -> String {
    format!("/{}/{}", t.topic.name(), t.source.name())
}

fn advertise(channels: &[Channel], names: &SignalNames) -> String {
    let list: Vec<serde_json::Value> = channels
        .iter()
        .map(|c| {
            let columns = value_columns(c.topic.topic, widths_named(c.topic.topic, names), names);
            json!({
                "id": c.id,
                "topic": channel_name(&c.topic),
                "encoding": "json",
                "schemaName": format!("aeroloop.{}", c.topic.topic.name()),
                "schema": topic_json_schema(c.topic.topic, &columns).to_string(),
                "schemaEncoding": "jsonschema",
            })
        })
        .collect();
    json!({"op": "advertise", "channels": list}).to_string()
}

/// Completes a viewer's handshake, choosing Foxglove's subprotocol when it asks for it.
fn handshake(stream: TcpStream) -> Option<WebSocket<TcpStream>> {
    // The handshake is short: done blocking, with a timeout, then the socket goes non-blocking.
    // While it lasts the view serves no one (at most HANDSHAKE per read; what the run published
    // meanwhile waits in the observers' queues, or is overwritten there and so not sent).
    stream.set_nonblocking(false).ok()?;
    stream.set_read_timeout(Some(HANDSHAKE)).ok()?;
    stream.set_write_timeout(Some(HANDSHAKE)).ok()?;
    let choose = |req: &Request, mut resp: Response| -> Result<Response, ErrorResponse> {
        let asks = req
            .headers()
            .get_all("Sec-WebSocket-Protocol")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .any(|v| v.split(',').any(|p| p.trim() == SUBPROTOCOL));
        if asks {
            if let Ok(v) = SUBPROTOCOL.parse() {
                resp.headers_mut().insert("Sec-WebSocket-Protocol", v);
            }
        }
        Ok(resp)
    };
    let config = WebSocketConfig::default()
        .write_buffer_size(0)
        .max_write_buffer_size(SEND_BUFFER);
    let ws = tungstenite::accept_hdr_with_config(stream, choose, Some(config)).ok()?;
    ws.get_ref().set_nonblocking(true).ok()?;
    Some(ws)
}

/// Handles what a viewer sent (subscribe, unsubscribe); `false` when it is gone.
fn read_requests(v: &mut Viewer, channels: &[Channel]) -> bool {
    loop {
        match v.ws.read() {
            Ok(Message::Text(text)) => {
                let Ok(req) = serde_json::from_str::<serde_json::Value>(text.as_str()) else {
                    continue;
                };
                match req["op"].as_str() {
                    Some("subscribe") => {
                        for s in req["subscriptions"].as_array().into_iter().flatten() {
                            let (Some(id), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64())
                            else {
                                continue;
                            };
                            if let (Ok(id), Ok(ch)) = (u32::try_from(id), u32::try_from(ch)) {
                                if channels.iter().any(|c| c.id == ch) {
                                    v.subscriptions.insert(ch, id);
                                }
                            }
                        }
                    }
                    Some("unsubscribe") => {
                        let gone: Vec<u64> = req["subscriptionIds"]
                            .as_array()
                            .into_iter()
                            .flatten()
                            .filter_map(serde_json::Value::as_u64)
                            .collect();
                        v.subscriptions
                            .retain(|_, id| !gone.contains(&u64::from(*id)));
                    }
                    _ => {}
                }
            }
            Ok(Message::Close(_)) => return false,
            Ok(_) => {}
            Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {
                return true
            }
            Err(_) => return false,
        }
    }
}

/// Sends `msg`; a message that does not fit the viewer's send buffer is dropped and counted.
/// `false` when the viewer is gone.
fn send(v: &mut Viewer, msg: Message) -> bool {
    match v.ws.write(msg) {
        Ok(()) => true,
        Err(tungstenite::Error::WriteBufferFull(_)) => {
            v.dropped += 1;
            true
        }
        Err(tungstenite::Error::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => true,
        Err(_) => false,
    }
}

/// What the live view did.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct LiveStats {
    /// Viewers that connected.
    pub viewers: u64,
    /// Messages sent.
    pub sent: u64,
    /// Messages dropped because a viewer was slow.
    pub dropped: u64,
}

/// Serves run `run` on `addr` until the run ends or the process is told to stop. With `wait`,
/// waits that long for the run to come alive first (the view started beside its run).
pub fn serve(
    run: &str,
    addr: &str,
    wait: Duration,
    on_listen: impl FnOnce(SocketAddr),
) -> Result<LiveStats, LiveError> {
    signals::install().map_err(LiveError::Signals)?;
    let listener = TcpListener::bind(addr).map_err(|source| LiveError::Listen {
        addr: addr.to_string(),
        source,
    })?;
    let listen_error = |source| LiveError::Listen {
        addr: addr.to_string(),
        source,
    };
    listener.set_nonblocking(true).map_err(listen_error)?;
    let bound = listener.local_addr().map_err(listen_error)?;
    // The run's services exist once its nodes are up: until then, try again.
    let since = Instant::now();
    // The group's topics are all there once it ticks (the scheduler ticks after every node
    // joined): wait for a tick, then list them.
    let ticking = |o: &Observer| -> Result<bool, ObserveError> {
        let tick = TopicSource {
            topic: Topic::Tick,
            source: aeroloop_schemas::NodeRole::Scheduler,
        };
        let sub = AnySubscriber::observe(&o.transport, tick)?;
        let asked = Instant::now();
        while asked.elapsed() < Duration::from_millis(200) {
            if sub.receive().ok().flatten().is_some() {
                return Ok(true);
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        Ok(false)
    };
    let (observer, topics) = loop {
        if signals::termination_requested() {
            return Ok(LiveStats::default());
        }
        let attempt = Observer::attach(run).and_then(|o| Ok((ticking(&o)?, o)));
        match attempt {
            Ok((true, o)) => {
                let t = topics_of(&o.run)?;
                break (o, t);
            }
            Ok((false, o)) if since.elapsed() >= wait => {
                let t = topics_of(&o.run)?;
                break (o, t);
            }
            Err(e) if since.elapsed() >= wait => return Err(e.into()),
            _ => std::thread::sleep(Duration::from_millis(20)),
        }
    };
    on_listen(bound);
    let mut channels = Vec::new();
    for (i, (ts, _)) in topics.into_iter().enumerate() {
        channels.push(Channel {
            id: i as u32 + 1,
            topic: ts,
            subscriber: AnySubscriber::observe(&observer.transport, ts)?,
        });
    }
    let info = json!({
        "op": "serverInfo",
        "name": format!("aeroloop run {}", observer.run),
        "capabilities": [],
        "supportedEncodings": [],
        "metadata": {"run_id": observer.run.to_string()},
        "sessionId": format!("{}-{}", observer.run, std::process::id()),
    })
    .to_string();
    let advertised = advertise(&channels, &observer.names);
    let mut viewers: Vec<Viewer> = Vec::new();
    let mut stats = LiveStats::default();
    let mut text = SampleText::default();
    let mut looked = Instant::now();
    let mut told = Instant::now();
    while !signals::termination_requested() {
        let mut busy = false;
        while let Ok((stream, _)) = listener.accept() {
            if let Some(ws) = handshake(stream) {
                let mut v = Viewer {
                    ws,
                    subscriptions: BTreeMap::new(),
                    dropped: 0,
                    dropped_told: 0,
                };
                if send(&mut v, Message::text(info.clone()))
                    && send(&mut v, Message::text(advertised.clone()))
                {
                    let _ = v.ws.flush();
                    viewers.push(v);
                    stats.viewers += 1;
                }
            }
        }
        viewers.retain_mut(|v| {
            let stays = read_requests(v, &channels);
            if !stays {
                stats.dropped += v.dropped;
            }
            stays
        });
        for c in &channels {
            loop {
                let record = match c.subscriber.receive() {
                    Ok(Some(r)) => r,
                    Ok(None) => break,
                    Err(_) => break,
                };
                busy = true;
                if !viewers.iter().any(|v| v.subscriptions.contains_key(&c.id)) {
                    continue;
                }
                let payload = text.json(&record, &observer.names).to_string();
                let stamp = record
                    .header()
                    .map_or(0, |h| u64::try_from(h.sample_time_ns).unwrap_or(0));
                for v in viewers.iter_mut() {
                    let Some(sub) = v.subscriptions.get(&c.id).copied() else {
                        continue;
                    };
                    let mut frame = Vec::with_capacity(13 + payload.len());
                    frame.push(0x01);
                    frame.extend_from_slice(&sub.to_le_bytes());
                    frame.extend_from_slice(&stamp.to_le_bytes());
                    frame.extend_from_slice(payload.as_bytes());
                    let before = v.dropped;
                    if send(v, Message::binary(frame)) && v.dropped == before {
                        stats.sent += 1;
                    }
                }
            }
        }
        for v in viewers.iter_mut() {
            let _ = v.ws.flush();
        }
        if told.elapsed() > Duration::from_secs(1) {
            for v in viewers.iter_mut() {
                if v.dropped > v.dropped_told {
                    let status = json!({
                        "op": "status",
                        "level": 1,
                        "message": format!("aeroloop: {} messages dropped so far: this viewer is slower than the run", v.dropped),
                    });
                    v.dropped_told = v.dropped;
                    let _ = send(v, Message::text(status.to_string()));
                }
            }
            told = Instant::now();
        }
        if looked.elapsed() > Duration::from_millis(250) {
            if !observer.alive() {
                break;
            }
            looked = Instant::now();
        }
        if !busy {
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    stats.dropped += viewers.iter().map(|v| v.dropped).sum::<u64>();
    for v in viewers.iter_mut() {
        let _ = v.ws.close(None);
        let _ = v.ws.flush();
    }
    Ok(stats)
}
