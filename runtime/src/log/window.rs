//! The logger's window: the frames it has received samples of but not yet written, each collected
//! in its own [`FrameLog`] by the frame stamped in the sample's header.
//!
//! Why by the sample's own frame: outside the barrier the logger reads its queues while the loop
//! runs ahead, so a drain brings samples of several frames at once; filed by arrival they would land
//! in the wrong frame. Filed by their header's frame, every frame is written whole and in canonical
//! order whatever the timing — which keeps lockstep runs byte-identical. A sample of a frame already
//! written, or too far ahead for the window, is counted as lost for its topic, never filed silently
//! into another frame. Pure: no clock, no I/O.
use super::frame::{FrameLog, Logged};
use aeroloop_schemas::record::RecordEncoder;
use aeroloop_schemas::{DataSample, SampleSink, Topic};

/// The frames the logger holds, `width` of them from [`FrameWindow::next`] on.
#[derive(Debug)]
pub struct FrameWindow {
    frames: Vec<FrameLog>,
    next: u64,
    lost: [u64; Topic::ALL.len() + 1],
}

impl FrameWindow {
    /// A window of `width` frames (at least one) starting at frame 0.
    #[must_use]
    pub fn new(width: usize) -> Self {
        FrameWindow {
            frames: (0..width.max(1)).map(|_| FrameLog::new()).collect(),
            next: 0,
            lost: [0; Topic::ALL.len() + 1],
        }
    }

    /// The first frame not yet written.
    #[must_use]
    pub fn next(&self) -> u64 {
        self.next
    }

    fn slot(&mut self, frame: u64, topic: Topic) -> Option<&mut FrameLog> {
        let width = self.frames.len() as u64;
        if frame >= self.next && frame - self.next < width {
            Some(&mut self.frames[(frame % width) as usize])
        } else {
            self.lost[topic as usize] += 1;
            None
        }
    }

    /// Files a data sample under its frame (or counts it lost).
    pub fn push<T: DataSample>(&mut self, sample: T, receive_ns: u64) {
        if let Some(log) = self.slot(sample.header().frame, T::TOPIC) {
            log.push(sample, receive_ns);
        }
    }

    /// Files a tick, heartbeat or event under its frame (or counts it lost).
    pub fn push_own<T: Logged>(&mut self, sample: T, receive_ns: u64) {
        if let Some(log) = self.slot(sample.header().frame, T::TOPIC) {
            log.push_own(sample, receive_ns);
        }
    }

    /// What has been collected for the next frame to write.
    #[must_use]
    pub fn next_frame(&self) -> &FrameLog {
        let width = self.frames.len() as u64;
        &self.frames[(self.next % width) as usize]
    }

    /// Encodes the next frame (every sample collected for it, in canonical order), empties its
    /// slot and moves the window on by one frame.
    pub fn encode_next(&mut self, enc: &mut RecordEncoder) {
        let width = self.frames.len() as u64;
        self.frames[(self.next % width) as usize].encode(enc);
        self.next += 1;
    }

    /// How many frames the window holds.
    #[must_use]
    pub fn width(&self) -> u64 {
        self.frames.len() as u64
    }

    /// Moves the window on to `frame` without writing the frames before it (frames that were
    /// never ticked: the scheduler skipped them). Anything filed for them is counted lost.
    pub fn skip_to(&mut self, frame: u64) {
        let width = self.frames.len() as u64;
        // Every slot at most once, however far the jump.
        for f in self.next..frame.min(self.next.saturating_add(width)) {
            for (topic, n) in self.frames[(f % width) as usize].discard() {
                self.lost[topic as usize] += n;
            }
        }
        self.next = self.next.max(frame);
    }

    /// Samples of `topic` counted lost.
    #[must_use]
    pub fn lost_of(&self, topic: Topic) -> u64 {
        self.lost[topic as usize]
    }

    /// Samples counted lost, per topic (topics with none left out).
    pub fn lost(&self) -> impl Iterator<Item = (Topic, u64)> + '_ {
        Topic::ALL
            .into_iter()
            .map(|t| (t, self.lost[t as usize]))
            .filter(|(_, n)| *n > 0)
    }

    /// A sink that files data samples as received at wall time `receive_ns`.
    pub fn received_at(&mut self, receive_ns: u64) -> WindowAt<'_> {
        WindowAt {
            window: self,
            receive_ns,
        }
    }
}

/// Files data samples into a [`FrameWindow`] with one receive time ([`FrameWindow::received_at`]).
#[derive(Debug)]
pub struct WindowAt<'a> {
    window: &'a mut FrameWindow,
    receive_ns: u64,
}

impl SampleSink for WindowAt<'_> {
    fn put<T: DataSample>(&mut self, sample: T) {
        self.window.push(sample, self.receive_ns);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroloop_schemas::record::{decode_record, split_record, Record};
    use aeroloop_schemas::{NodeRole, Sample, Sensors, Tick};

    fn sensors(frame: u64) -> Sensors {
        let mut s = Sensors::blank(NodeRole::Plant);
        s.header.frame = frame;
        s.header.seq = frame;
        s
    }

    fn tick(frame: u64) -> Tick {
        let mut t = Tick::blank(NodeRole::Scheduler);
        t.header.frame = frame;
        t
    }

    /// The frames of the records encoded, in order.
    fn frames(enc: &RecordEncoder) -> Vec<(char, u64)> {
        let mut rest = enc.bytes();
        let mut out = Vec::new();
        while !rest.is_empty() {
            let r = split_record(rest).expect("record");
            if !r.is_wall_clock() {
                match decode_record(&r).expect("decodes") {
                    Record::Tick(t) => out.push(('t', t.header.frame)),
                    Record::Sensors(s) => out.push(('s', s.header.frame)),
                    other => panic!("unexpected {other:?}"),
                }
            }
            rest = &rest[r.framed_len..];
        }
        out
    }

    #[test]
    fn samples_are_filed_by_their_own_frame_whatever_the_arrival_order() {
        let mut w = FrameWindow::new(3);
        // Frame 2's sample arrives first, then frame 0's, then the ticks in reverse.
        w.push(sensors(2), 0);
        w.push(sensors(0), 0);
        for k in [2, 1, 0] {
            w.push_own(tick(k), 0);
        }
        w.push(sensors(1), 0);
        let mut enc = RecordEncoder::default();
        for _ in 0..3 {
            w.encode_next(&mut enc);
        }
        assert_eq!(
            frames(&enc),
            vec![('t', 0), ('s', 0), ('t', 1), ('s', 1), ('t', 2), ('s', 2)]
        );
        assert_eq!(w.next(), 3);
        assert_eq!(w.lost().count(), 0);
    }

    #[test]
    fn skipping_frames_writes_nothing_for_them_and_counts_what_was_filed() {
        let mut w = FrameWindow::new(4);
        w.push(sensors(1), 0);
        w.skip_to(2);
        assert_eq!(w.next(), 2);
        w.push_own(tick(2), 0);
        let mut enc = RecordEncoder::default();
        w.encode_next(&mut enc);
        assert_eq!(frames(&enc), vec![('t', 2)]);
        assert_eq!(w.lost().collect::<Vec<_>>(), vec![(Topic::Sensors, 1)]);
    }

    #[test]
    fn samples_outside_the_window_are_counted_lost_not_misfiled() {
        let mut w = FrameWindow::new(2);
        w.push(sensors(2), 0); // too far ahead: frames 0 and 1 are in the window
        let mut enc = RecordEncoder::default();
        w.encode_next(&mut enc);
        w.push(sensors(0), 0); // frame 0 is written already
        w.push_own(tick(1), 0);
        w.encode_next(&mut enc);
        assert_eq!(frames(&enc), vec![('t', 1)]);
        assert_eq!(w.lost().collect::<Vec<_>>(), vec![(Topic::Sensors, 2)]);
    }

    #[test]
    fn a_jump_far_past_the_window_visits_each_slot_once() {
        let mut w = FrameWindow::new(2);
        w.push(sensors(1), 0);
        w.skip_to(u64::MAX / 2);
        assert_eq!(w.next(), u64::MAX / 2);
        assert_eq!(w.lost().collect::<Vec<_>>(), vec![(Topic::Sensors, 1)]);
    }
}
