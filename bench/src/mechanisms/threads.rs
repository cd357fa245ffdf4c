//! crossbeam channels between threads of one process: the floor of what a hand-off costs without
//! a process boundary. One bounded channel per hop; the one payload buffer travels the ring (a
//! move, no copy) and each participant rewrites it before passing it on, like every other row.
use super::{pin, read_seq, write_payload, Link, LinkError, Pending, RingSpec};
use crossbeam::channel::{bounded, Receiver, Sender};
use std::thread::JoinHandle;

/// A participant's two channel ends: from the previous participant, to the next.
type Ends = (Receiver<Vec<u8>>, Sender<Vec<u8>>);

/// The ring's channels, before the relay threads start.
struct Ring {
    to_next: Sender<Vec<u8>>,
    from_last: Receiver<Vec<u8>>,
    /// Each relay's core (`None`: not pinned) and ends.
    relays: Vec<(Option<usize>, Ends)>,
    size: usize,
}

/// The origin's ends; the relays run in their own threads.
struct Origin {
    to_next: Option<Sender<Vec<u8>>>,
    from_last: Receiver<Vec<u8>>,
    buf: Option<Vec<u8>>,
    relays: Vec<JoinHandle<()>>,
}

/// Makes the ring's channels (this process runs every participant).
pub(super) fn prepare(spec: &RingSpec) -> Result<Box<dyn Pending>, LinkError> {
    let k = spec.participants;
    let (senders, receivers): (Vec<_>, Vec<_>) = (0..k).map(|_| bounded(1)).unzip();
    let mut senders = senders.into_iter().map(Some).collect::<Vec<_>>();
    let mut receivers = receivers.into_iter().map(Some).collect::<Vec<_>>();
    let mut take = |h: usize| -> Result<Ends, LinkError> {
        // Participant h reads hop h − 1 and writes hop h.
        let rx = receivers[(h + k - 1) % k].take().ok_or(LinkError::Closed)?;
        let tx = senders[h].take().ok_or(LinkError::Closed)?;
        Ok((rx, tx))
    };
    let (from_last, to_next) = take(0)?;
    let mut relays = Vec::new();
    for h in 1..k {
        let core = if spec.cores.is_empty() {
            None
        } else {
            Some(*spec.cores.get(h).ok_or(LinkError::Pin(usize::MAX))?)
        };
        relays.push((core, take(h)?));
    }
    Ok(Box::new(Ring {
        to_next,
        from_last,
        relays,
        size: spec.payload.size(),
    }))
}

impl Pending for Ring {
    fn address(&self) -> String {
        "-".into()
    }

    fn connect(self: Box<Self>, _next: &str) -> Result<Box<dyn Link>, LinkError> {
        let mut handles = Vec::new();
        let (pinned_tx, pinned_rx) = bounded::<Result<(), LinkError>>(self.relays.len());
        for (index, (core, (rx, tx))) in self.relays.into_iter().enumerate() {
            let pinned = pinned_tx.clone();
            let handle = std::thread::Builder::new()
                .name(format!("relay-{}", index + 1))
                .spawn(move || {
                    let ok = core.map_or(Ok(()), pin);
                    let go = ok.is_ok();
                    let _ = pinned.send(ok);
                    if go {
                        relay(&rx, &tx);
                    }
                })
                .map_err(LinkError::io("spawn a relay thread"))?;
            handles.push(handle);
        }
        for _ in 0..handles.len() {
            pinned_rx.recv().map_err(|_| LinkError::Closed)??;
        }
        Ok(Box::new(Origin {
            to_next: Some(self.to_next),
            from_last: self.from_last,
            buf: Some(vec![0; self.size]),
            relays: handles,
        }))
    }
}

/// A relay thread: pass every token on, rewritten, until the ring closes.
fn relay(rx: &Receiver<Vec<u8>>, tx: &Sender<Vec<u8>>) {
    while let Ok(mut buf) = rx.recv() {
        let Ok(seq) = read_seq(&buf) else { return };
        write_payload(&mut buf, seq);
        if tx.send(buf).is_err() {
            return;
        }
    }
}

impl Link for Origin {
    fn send(&mut self, seq: u64) -> Result<(), LinkError> {
        let mut buf = self.buf.take().ok_or(LinkError::Closed)?;
        write_payload(&mut buf, seq);
        self.to_next
            .as_ref()
            .ok_or(LinkError::Closed)?
            .send(buf)
            .map_err(|_| LinkError::Closed)
    }

    fn recv(&mut self) -> Result<u64, LinkError> {
        let buf = self.from_last.recv().map_err(|_| LinkError::Closed)?;
        let seq = read_seq(&buf)?;
        self.buf = Some(buf);
        Ok(seq)
    }
}

impl Drop for Origin {
    fn drop(&mut self) {
        // Closing the first hop ends the relays one after the other.
        self.to_next = None;
        for h in self.relays.drain(..) {
            let _ = h.join();
        }
    }
}
