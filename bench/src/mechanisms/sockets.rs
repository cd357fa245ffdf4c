//! Sockets, the baseline every shared-memory figure is read against: a Unix-domain datagram
//! socket per participant, a Unix-domain stream connection per hop, and UDP over loopback.
//!
//! Unix sockets use Linux's abstract namespace (`aeroloop-bench/<run>/<i>`): no file to remove,
//! and a name per measurement, so concurrent benches share nothing. UDP binds an ephemeral
//! loopback port, which the engine tells the previous participant. Socket buffers keep the
//! kernel's defaults; a size a datagram cannot carry is found by [`probe_datagram_limit`] and
//! reported as not applicable, with the kernel's reason.
//!
//! Datagram sockets are not connected: each send goes `send_to` the next participant's address.
//! A ring's sockets cannot all be connected — a connected datagram socket takes datagrams only
//! from its own peer, so the origin, connected to participant 1, would refuse the last one's.
use super::{read_seq, write_payload, Link, LinkError, Mechanism, Pending, RingSpec};
use std::io::{Read, Write};
use std::net::UdpSocket;
use std::os::linux::net::SocketAddrExt;
use std::os::unix::net::{SocketAddr, UnixDatagram, UnixListener, UnixStream};

fn abstract_addr(run: &str, index: usize) -> Result<SocketAddr, LinkError> {
    let name = format!("aeroloop-bench/{run}/{index}");
    SocketAddr::from_abstract_name(name.as_bytes())
        .map_err(LinkError::io(format!("address {name}")))
}

/// Why `mechanism` cannot carry one `size`-byte message, or `None` when it can: a datagram the
/// kernel refuses (EMSGSIZE) on a socket with default buffers. Stream sockets and the rest carry
/// any size.
#[must_use]
pub(crate) fn probe_datagram_limit(mechanism: Mechanism, size: usize) -> Option<String> {
    let buf = vec![0u8; size];
    let sent = match mechanism {
        Mechanism::UnixDgram => UnixDatagram::pair().and_then(|(a, _b)| {
            a.set_nonblocking(true)?;
            a.send(&buf)
        }),
        Mechanism::Udp => UdpSocket::bind("127.0.0.1:0").and_then(|s| {
            s.set_nonblocking(true)?;
            let me = s.local_addr()?;
            s.send_to(&buf, me)
        }),
        _ => return None,
    };
    match sent {
        Ok(_) => None,
        Err(e) => Some(format!(
            "the kernel refuses a {size}-byte {} datagram ({e}; default socket buffers){}",
            if mechanism == Mechanism::Udp {
                "UDP"
            } else {
                "Unix"
            },
            if mechanism == Mechanism::UnixDgram {
                "; see unix-stream"
            } else {
                ""
            }
        )),
    }
}

/// Unix datagram: bound to the participant's name, sending to the next one's.
struct Dgram {
    socket: UnixDatagram,
    buf: Vec<u8>,
    next: SocketAddr,
}

pub(super) fn prepare_unix_dgram(spec: &RingSpec) -> Result<Box<dyn Pending>, LinkError> {
    let socket = UnixDatagram::bind_addr(&abstract_addr(&spec.run, spec.index)?)
        .map_err(LinkError::io("bind"))?;
    Ok(Box::new(Dgram {
        socket,
        buf: vec![0; spec.payload.size()],
        next: abstract_addr(&spec.run, (spec.index + 1) % spec.participants)?,
    }))
}

impl Pending for Dgram {
    fn address(&self) -> String {
        "-".into()
    }

    fn connect(self: Box<Self>, _next: &str) -> Result<Box<dyn Link>, LinkError> {
        Ok(self)
    }
}

impl Link for Dgram {
    fn send(&mut self, seq: u64) -> Result<(), LinkError> {
        write_payload(&mut self.buf, seq);
        let n = self
            .socket
            .send_to_addr(&self.buf, &self.next)
            .map_err(LinkError::io("send"))?;
        check_len(n, self.buf.len())
    }

    fn recv(&mut self) -> Result<u64, LinkError> {
        let n = self.socket.recv(&mut self.buf);
        received(n, &self.buf)
    }
}

/// The sequence number of a datagram of `n` bytes received into `buf`.
fn received(n: std::io::Result<usize>, buf: &[u8]) -> Result<u64, LinkError> {
    check_len(n.map_err(LinkError::io("recv"))?, buf.len())?;
    read_seq(buf)
}

fn check_len(got: usize, expected: usize) -> Result<(), LinkError> {
    if got == expected {
        Ok(())
    } else {
        Err(LinkError::Size { expected, got })
    }
}

/// Unix stream: a listener per participant; connect to the next one, accept the previous one.
struct PendingStream {
    listener: UnixListener,
    buf: Vec<u8>,
    run: String,
    next: usize,
}

struct Stream {
    to_next: UnixStream,
    from_prev: UnixStream,
    buf: Vec<u8>,
}

pub(super) fn prepare_unix_stream(spec: &RingSpec) -> Result<Box<dyn Pending>, LinkError> {
    let listener = UnixListener::bind_addr(&abstract_addr(&spec.run, spec.index)?)
        .map_err(LinkError::io("bind"))?;
    Ok(Box::new(PendingStream {
        listener,
        buf: vec![0; spec.payload.size()],
        run: spec.run.clone(),
        next: (spec.index + 1) % spec.participants,
    }))
}

impl Pending for PendingStream {
    fn address(&self) -> String {
        "-".into()
    }

    fn connect(self: Box<Self>, _next: &str) -> Result<Box<dyn Link>, LinkError> {
        // Every participant listens before any connects (they were all ready), and a connect to a
        // listening socket completes from its backlog, so connecting first cannot deadlock.
        let to_next = UnixStream::connect_addr(&abstract_addr(&self.run, self.next)?)
            .map_err(LinkError::io("connect"))?;
        let (from_prev, _) = self.listener.accept().map_err(LinkError::io("accept"))?;
        Ok(Box::new(Stream {
            to_next,
            from_prev,
            buf: self.buf,
        }))
    }
}

impl Link for Stream {
    fn send(&mut self, seq: u64) -> Result<(), LinkError> {
        write_payload(&mut self.buf, seq);
        self.to_next
            .write_all(&self.buf)
            .map_err(LinkError::io("write"))
    }

    fn recv(&mut self) -> Result<u64, LinkError> {
        self.from_prev
            .read_exact(&mut self.buf)
            .map_err(LinkError::io("read"))?;
        read_seq(&self.buf)
    }
}

/// UDP over loopback: an ephemeral port per participant, sending to the next one's.
struct Udp {
    socket: UdpSocket,
    buf: Vec<u8>,
    next: Option<std::net::SocketAddr>,
}

pub(super) fn prepare_udp(spec: &RingSpec) -> Result<Box<dyn Pending>, LinkError> {
    let socket = UdpSocket::bind("127.0.0.1:0").map_err(LinkError::io("bind"))?;
    Ok(Box::new(Udp {
        socket,
        buf: vec![0; spec.payload.size()],
        next: None,
    }))
}

impl Pending for Udp {
    fn address(&self) -> String {
        self.socket
            .local_addr()
            .map_or_else(|_| "-".into(), |a| a.to_string())
    }

    fn connect(mut self: Box<Self>, next: &str) -> Result<Box<dyn Link>, LinkError> {
        let addr = next.parse().map_err(|_| LinkError::Io {
            what: format!("the next participant's address {next:?}"),
            source: std::io::Error::from(std::io::ErrorKind::InvalidInput),
        })?;
        self.next = Some(addr);
        Ok(self)
    }
}

impl Link for Udp {
    fn send(&mut self, seq: u64) -> Result<(), LinkError> {
        write_payload(&mut self.buf, seq);
        let next = self.next.ok_or(LinkError::Closed)?;
        let n = self
            .socket
            .send_to(&self.buf, next)
            .map_err(LinkError::io("send"))?;
        check_len(n, self.buf.len())
    }

    fn recv(&mut self) -> Result<u64, LinkError> {
        let n = self.socket.recv(&mut self.buf);
        received(n, &self.buf)
    }
}
