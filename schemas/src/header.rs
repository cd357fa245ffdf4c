//! The common header every sample starts with.
#[cfg(feature = "zero-copy")]
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// Validity flag bits of [`Header::flags`].
pub mod flags {
    /// The sample's content is valid (set by the producer after a successful step).
    pub const VALID: u16 = 1 << 0;
    /// The producer had to hold at least one of its inputs this frame (no valid new sample).
    pub const INPUT_HELD: u16 = 1 << 1;
    /// The producer flags its output as degraded (e.g. adaptation switched off).
    pub const DEGRADED: u16 = 1 << 2;
    /// The producer stepped in this frame but had no output for the topic (e.g. it withheld a
    /// non-finite command): the sample carries no content and is never valid; consumers hold their
    /// last valid input.
    pub const NO_OUTPUT: u16 = 1 << 3;
    /// Real time: the producer could not step this frame before its deadline and published its
    /// last output again, stamped for this frame (`[nodes.<role>] overrun = "republish"`).
    pub const REPUBLISHED: u16 = 1 << 4;
}

/// The header that starts every sample.
///
/// `sample_time_ns` is simulated (or, in real time, frame) time and is deterministic;
/// `publish_ns` is the machine's clock (CLOCK_MONOTONIC) at publication and is not: the log keeps
/// it apart from the sample's content.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct Header {
    /// Schema id of the sample type ([`crate::Topic`] as a number).
    pub schema_id: u16,
    /// Version of that schema; bumped whenever the layout changes.
    pub schema_version: u16,
    /// The node that produced the sample ([`crate::NodeRole`] as a number).
    pub source: u16,
    /// Validity flags, see [`flags`].
    pub flags: u16,
    /// The scheduler frame (tick number) in which the sample was produced.
    pub frame: u64,
    /// Per-publisher sequence number, starting at 0, without gaps.
    pub seq: u64,
    /// Simulated time of the frame in nanoseconds.
    pub sample_time_ns: i64,
    /// CLOCK_MONOTONIC at publication, ns (0 when not stamped): the same clock in every process
    /// of the machine, so a consumer's receive time minus it is the hop's latency.
    pub publish_ns: u64,
}

impl Header {
    /// Whether the producer marked the sample valid.
    #[must_use]
    pub fn is_valid(&self) -> bool {
        self.flags & flags::VALID != 0
    }
}
