//! The fixed-layout samples of a run. Every sample starts with a [`Header`], has fixed capacity
//! (arrays plus a length) and holds no pointers.
use crate::{Header, NodeRole, Topic, MAX_LINKS, MAX_STATES, MAX_SURFACES, NODE_ROLES};
#[cfg(feature = "zero-copy")]
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use serde::{Deserialize, Serialize};

/// What every sample type shares: its topic, schema version and header.
pub trait Sample:
    Copy + Default + core::fmt::Debug + Serialize + for<'de> Deserialize<'de>
{
    /// The topic this type is published on.
    const TOPIC: Topic;
    /// The schema version of this layout.
    const VERSION: u16;
    /// The header.
    fn header(&self) -> &Header;
    /// The header, for the shell that stamps it.
    fn header_mut(&mut self) -> &mut Header;
    /// Takes what the sample carries that was measured, not simulated (a heartbeat's execution
    /// time and hop latencies), leaving zeros: the log keeps it apart from the content, like
    /// `publish_ns`. All zero for samples that carry none.
    fn take_measured(&mut self) -> Measured;

    /// An all-zero sample whose header names this type's schema and the given source.
    #[must_use]
    fn blank(source: NodeRole) -> Self {
        let mut s = Self::default();
        let h = s.header_mut();
        h.schema_id = Self::TOPIC as u16;
        h.schema_version = Self::VERSION;
        h.source = source as u16;
        s
    }
}

macro_rules! sample {
    ($ty:ty, $topic:expr, $version:expr) => {
        sample!($ty, $topic, $version, |_s| Measured::default());
    };
    ($ty:ty, $topic:expr, $version:expr, |$s:ident| $exec:expr) => {
        impl Sample for $ty {
            const TOPIC: Topic = $topic;
            const VERSION: u16 = $version;
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
            fn take_measured(&mut self) -> Measured {
                let $s = self;
                $exec
            }
        }
    };
}

/// Returned when a slice does not fit a sample's fixed capacity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("{len} values do not fit the capacity of {capacity}")]
pub struct CapacityError {
    /// Values offered.
    pub len: usize,
    /// Capacity of the array.
    pub capacity: usize,
}

fn copy_in<const N: usize>(dst: &mut [f64; N], src: &[f64]) -> Result<u32, CapacityError> {
    if src.len() > N {
        return Err(CapacityError {
            len: src.len(),
            capacity: N,
        });
    }
    dst[..src.len()].copy_from_slice(src);
    dst[src.len()..].fill(0.0);
    // N is at most a few dozen, so the length always fits.
    Ok(src.len() as u32)
}

/// "No sample released on this link this tick": the consumer holds its last valid input.
pub const NO_RELEASE: u64 = u64::MAX;

/// How a link came to release its frame this tick ([`LinkRelease::status`]): the codes of the
/// runtime's link model (`time::network::LinkStatus`).
pub mod link_status {
    /// A frame newer than the one released before (or the first).
    pub const NEW: u16 = 0;
    /// Nothing new arrived: the frame released before stays (none yet at the start).
    pub const HELD: u16 = 1;
    /// A frame due now was lost on the network: the frame released before stays.
    pub const LOST: u16 = 2;
    /// A frame older than the one released before arrived after it and is released.
    pub const REORDERED: u16 = 3;
    /// A frame the consumer was given already arrived again and is released.
    pub const DUPLICATE: u16 = 4;
    /// The largest status code.
    pub const MAX: u16 = DUPLICATE;

    /// The status's name, as the log's tools print it (`"?"` for an unknown code).
    #[must_use]
    pub fn name(code: u16) -> &'static str {
        match code {
            NEW => "new",
            HELD => "held",
            LOST => "lost",
            REORDERED => "reordered",
            DUPLICATE => "duplicate",
            _ => "?",
        }
    }
}

/// [`LinkRelease::link_flags`]: the link has a network model (`[[link]]`); without it the link
/// releases the newest frame its producer has made (by `k − lag`), with no delay.
pub const LINK_MODELLED: u16 = 1 << 0;

/// One entry of a tick's link table: on link (`topic` → `consumer`), the consumer sees this tick the
/// upstream sample produced in frame `frame` (or [`NO_RELEASE`]), and how the network came to
/// release it.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct LinkRelease {
    /// The upstream topic ([`Topic`] as a number).
    pub topic: u16,
    /// The consuming node ([`NodeRole`] as a number).
    pub consumer: u16,
    /// How the frame came to be released ([`link_status`]).
    pub status: u16,
    /// [`LINK_MODELLED`] or 0.
    pub link_flags: u16,
    /// The frame of the upstream sample released to the consumer this tick.
    pub frame: u64,
    /// The network delay `frame` arrived with, base ticks from the tick it was sent (its making,
    /// plus the link's lag) to the tick it was first released; 0 on a link without a model and
    /// while nothing is released.
    pub delay_ticks: u64,
}

impl LinkRelease {
    /// Whether the link has a network model.
    #[must_use]
    pub fn modelled(&self) -> bool {
        self.link_flags & LINK_MODELLED != 0
    }

    /// The released frame, `None` for [`NO_RELEASE`].
    #[must_use]
    pub fn released(&self) -> Option<u64> {
        (self.frame != NO_RELEASE).then_some(self.frame)
    }
}

/// Tick flag: this is the last tick of the run; nodes finish after it.
pub const TICK_END: u32 = 1 << 0;

/// The codes of [`Tick::corrupt`]: how a node's published samples are damaged (the runtime's
/// `Corruption` names them).
pub mod corruption {
    /// No damage.
    pub const NONE: u8 = 0;
    /// The first channel's value is NaN.
    pub const NAN: u8 = 1;
    /// The first channel's value is +∞.
    pub const INFINITY: u8 = 2;
    /// The count of used entries is past the capacity.
    pub const OUT_OF_RANGE: u8 = 3;
    /// The sequence number is the previous sample's again.
    pub const STALE_SEQ: u8 = 4;
    /// The header names a schema that does not exist.
    pub const WRONG_SCHEMA: u8 = 5;
    /// The header's frame is 1000 frames ahead.
    pub const WRONG_FRAME: u8 = 6;
    /// The largest code.
    pub const MAX: u8 = WRONG_FRAME;
}

/// The codes of [`PartFault::kind`]: a fault an operator injected into one sensor of the plant
/// or one surface of the actuator (`aeroloop inject RUN sensor:NAME stuck`), as the scenario's
/// own sensor faults and surface failures would make it.
pub mod part_fault {
    /// No fault (an empty slot).
    pub const NONE: u16 = 0;
    /// The sensor repeats the measurement it made at the first frame the fault is in force.
    pub const STUCK: u16 = 1;
    /// `value` is added to the sensor's measurements (its own units).
    pub const BIAS: u16 = 2;
    /// The sensor's noise σ is multiplied by `value` (≥ 0).
    pub const NOISE: u16 = 3;
    /// The surface stops responding and holds the position it had when the fault began.
    pub const JAM: u16 = 4;
    /// The plant sees `value · position` of the surface (`value` in [0, 1]).
    pub const LOSS: u16 = 5;
    /// The surface drives to a position limit at its rate limit: the maximum for `value` > 0,
    /// the minimum otherwise.
    pub const HARD_OVER: u16 = 6;
    /// The largest code.
    pub const MAX: u16 = HARD_OVER;
    /// Whether a code is a sensor's fault (the plant's) rather than a surface's (the actuator's).
    #[must_use]
    pub fn is_sensor(kind: u16) -> bool {
        matches!(kind, STUCK | BIAS | NOISE)
    }

    /// The codes and their words, as `aeroloop inject` takes them.
    pub const NAMES: [(u16, &str); 6] = [
        (STUCK, "stuck"),
        (BIAS, "bias"),
        (NOISE, "noise"),
        (JAM, "jam"),
        (LOSS, "loss"),
        (HARD_OVER, "hard_over"),
    ];

    /// The word of a code (`none` for 0 or one that is not a code).
    #[must_use]
    pub fn name(kind: u16) -> &'static str {
        NAMES
            .iter()
            .find(|(k, _)| *k == kind)
            .map_or("none", |(_, n)| n)
    }

    /// The code of a word.
    #[must_use]
    pub fn from_name(word: &str) -> Option<u16> {
        NAMES.iter().find(|(_, n)| *n == word).map(|(k, _)| *k)
    }
}

/// The most sensor and surface faults injected from outside in force at once ([`Tick::part_faults`]).
pub const MAX_PART_FAULTS: usize = 8;

/// A fault injected from outside into one sensor or surface, carried by every tick of the frames
/// it lasts ([`Tick::part_faults`]): the node that owns the part (the plant its sensors, the
/// actuator its surfaces) applies it from the first such frame and lifts it after the last.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct PartFault {
    /// See [`part_fault`]; 0 for an empty slot.
    pub kind: u16,
    /// The sensor's index in `[sensors] sensors`, or the surface's in `[actuator] surfaces`.
    pub index: u16,
    /// Padding, always 0.
    pub _pad: u32,
    /// The fault's parameter (see [`part_fault`]); 0 where it takes none.
    pub value: f64,
}

/// The scheduler's base frame: which nodes run and, per link, which upstream sample each
/// consumer sees.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct Tick {
    /// Common header; `frame` is the tick number.
    pub header: Header,
    /// Base tick period in nanoseconds.
    pub dt_ns: u64,
    /// Bit per [`NodeRole`] ([`NodeRole::bit`]): the nodes scheduled this tick.
    pub run_mask: u32,
    /// Tick flags ([`TICK_END`]).
    pub tick_flags: u32,
    /// Entries used in `links`.
    pub link_count: u32,
    /// Corruption an operator injected into a node's outputs this tick (`aeroloop inject RUN
    /// NODE corrupt:HOW:DURATION`): four bits per [`NodeRole`] at bit `4 · role`, 0 for none,
    /// else a [`corruption`] code ([`Tick::corruption`]). The shell damages what it publishes.
    pub corrupt: u32,
    /// Real time: CLOCK_MONOTONIC when the tick was due (`t0 + frame·dt`), ns; 0 in lockstep,
    /// where there are no deadlines.
    pub due_ns: u64,
    /// Real time: ticks the scheduler has never released so far, to catch up after waking a
    /// whole frame late (`catch_up = "skip_to_latest"`); 0 in lockstep.
    pub skipped: u64,
    /// Per role (by role id): extra compute an operator injected into each of the node's steps
    /// this tick, µs (`aeroloop inject RUN NODE slow:COMPUTE[:DURATION]`); 0 for none.
    pub slow_us: [u32; NODE_ROLES.len()],
    /// Bit per [`NodeRole`]: the scheduler degraded the node to its backup law (it was late,
    /// `[nodes.<role>] on_late = "backup_law"`); the node flies it from the first tick that
    /// says so.
    pub backup_law: u32,
    /// Padding, always 0.
    pub _pad: u32,
    /// The sensor and surface faults injected from outside in force this tick, in the order
    /// they were injected; empty slots (`kind` 0) after the used ones.
    pub part_faults: [PartFault; MAX_PART_FAULTS],
    /// Per role (by role id): the frame from which the scheduler moved the node to its slower
    /// rate group (it was late, `[nodes.<role>] on_late = "slower_rate"`), 0 while it has not;
    /// every process takes it up from the first tick that says so, so that all agree on who
    /// runs when from that frame on.
    #[serde(with = "crate::trimmed")]
    pub slowed_from: [u64; NODE_ROLES.len()],
    /// The link table.
    #[serde(with = "crate::trimmed")]
    pub links: [LinkRelease; MAX_LINKS],
}
sample!(Tick, Topic::Tick, 6);

impl Tick {
    /// Whether `role` runs this tick.
    #[must_use]
    pub fn runs(&self, role: NodeRole) -> bool {
        self.run_mask & role.bit() != 0
    }

    /// The used part of the link table.
    #[must_use]
    pub fn links(&self) -> &[LinkRelease] {
        let n = (self.link_count as usize).min(MAX_LINKS);
        &self.links[..n]
    }

    /// The frame released to `consumer` on `topic` this tick, if that link exists and released one.
    #[must_use]
    pub fn release(&self, topic: Topic, consumer: NodeRole) -> Option<u64> {
        self.link(topic, consumer).and_then(LinkRelease::released)
    }

    /// The link table's entry of (`topic` → `consumer`), if the link exists.
    #[must_use]
    pub fn link(&self, topic: Topic, consumer: NodeRole) -> Option<&LinkRelease> {
        self.links()
            .iter()
            .find(|l| l.topic == topic as u16 && l.consumer == consumer as u16)
    }

    /// Whether this is the run's last tick.
    #[must_use]
    pub fn is_end(&self) -> bool {
        self.tick_flags & TICK_END != 0
    }

    /// The [`corruption`] code injected into `role`'s outputs this tick (0: none).
    #[must_use]
    pub fn corruption(&self, role: NodeRole) -> u8 {
        ((self.corrupt >> (4 * role as u32)) & 0xf) as u8
    }

    /// The sensor and surface faults in force this tick (the used slots).
    #[must_use]
    pub fn part_faults(&self) -> &[PartFault] {
        let n = self
            .part_faults
            .iter()
            .position(|f| f.kind == part_fault::NONE)
            .unwrap_or(MAX_PART_FAULTS);
        &self.part_faults[..n]
    }

    /// Sets the [`corruption`] code of `role`'s outputs this tick (only the low four bits count).
    pub fn set_corruption(&mut self, role: NodeRole, code: u8) {
        let shift = 4 * role as u32;
        self.corrupt = (self.corrupt & !(0xf << shift)) | (u32::from(code & 0xf) << shift);
    }
}

/// The plant's measured outputs.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct Sensors {
    /// Common header.
    pub header: Header,
    /// Entries used in `y`.
    pub len: u32,
    /// Padding, always 0.
    pub _pad: u32,
    /// Measurements.
    #[serde(with = "crate::trimmed")]
    pub y: [f64; MAX_STATES],
}
sample!(Sensors, Topic::Sensors, 1);

impl Sensors {
    /// Sets the measurements.
    pub fn set(&mut self, y: &[f64]) -> Result<(), CapacityError> {
        self.len = copy_in(&mut self.y, y)?;
        Ok(())
    }
    /// The used measurements.
    #[must_use]
    pub fn values(&self) -> &[f64] {
        &self.y[..(self.len as usize).min(MAX_STATES)]
    }
}

/// The estimator's state estimate.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct Estimate {
    /// Common header.
    pub header: Header,
    /// Entries used in `x`.
    pub len: u32,
    /// Entries used in `params` and `param_variance`.
    pub param_len: u32,
    /// Estimated state.
    #[serde(with = "crate::trimmed")]
    pub x: [f64; MAX_STATES],
    /// Identified parameters. With the study-001 actuator estimator, `params[0]` is ε̂.
    #[serde(with = "crate::trimmed")]
    pub params: [f64; MAX_PARAMS],
    /// The identifier's covariance diagonal (or gain) per parameter, ≥ 0.
    #[serde(with = "crate::trimmed")]
    pub param_variance: [f64; MAX_PARAMS],
    /// The identifier's excitation measure of its last update (≥ 0).
    pub excitation: f64,
    /// Identifier condition bits, see [`estimate_flags`].
    pub estimate_flags: u32,
    /// Padding, always 0.
    pub _pad: u32,
}
sample!(Estimate, Topic::Estimate, 2);

/// Condition bits of [`Estimate::estimate_flags`].
pub mod estimate_flags {
    /// The last sample did not excite the identifier (below its threshold): no update.
    pub const UNEXCITED: u32 = 1 << 0;
    /// The last sample was refused (non-finite input): the estimate was held.
    pub const REJECTED: u32 = 1 << 1;
    /// The estimate sits on one of its configured bounds.
    pub const BOUNDED: u32 = 1 << 2;
    /// The identifier's covariance condition estimate exceeds its limit: some parameter
    /// direction is not excited (a rank-deficient regressor over the data seen); the estimate
    /// must not be used for a redesign.
    pub const ILL_CONDITIONED: u32 = 1 << 3;
    /// The identified model `A(q⁻¹)` has a root on or outside the unit circle.
    pub const UNSTABLE_MODEL: u32 = 1 << 4;
}

/// Capacity of an estimate's parameter arrays.
pub const MAX_PARAMS: usize = 8;

impl Estimate {
    /// Sets the identified parameters and their variances (equal lengths).
    pub fn set_params(&mut self, params: &[f64], variance: &[f64]) -> Result<(), CapacityError> {
        if variance.len() != params.len() {
            return Err(CapacityError {
                len: variance.len(),
                capacity: params.len(),
            });
        }
        self.param_len = copy_in(&mut self.params, params)?;
        copy_in(&mut self.param_variance, variance)?;
        Ok(())
    }

    /// The identified parameters.
    #[must_use]
    pub fn parameters(&self) -> &[f64] {
        &self.params[..(self.param_len as usize).min(MAX_PARAMS)]
    }

    /// Sets the state estimate.
    pub fn set(&mut self, x: &[f64]) -> Result<(), CapacityError> {
        self.len = copy_in(&mut self.x, x)?;
        Ok(())
    }
    /// The used state entries.
    #[must_use]
    pub fn values(&self) -> &[f64] {
        &self.x[..(self.len as usize).min(MAX_STATES)]
    }
}

/// The controller's command to the actuators.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct ActuatorCommand {
    /// Common header.
    pub header: Header,
    /// Entries used in `u_c`.
    pub len: u32,
    /// Padding, always 0.
    pub _pad: u32,
    /// Commanded surface positions.
    #[serde(with = "crate::trimmed")]
    pub u_c: [f64; MAX_SURFACES],
}
sample!(ActuatorCommand, Topic::ActuatorCommand, 1);

impl ActuatorCommand {
    /// Sets the commands.
    pub fn set(&mut self, u_c: &[f64]) -> Result<(), CapacityError> {
        self.len = copy_in(&mut self.u_c, u_c)?;
        Ok(())
    }
    /// The used commands.
    #[must_use]
    pub fn values(&self) -> &[f64] {
        &self.u_c[..(self.len as usize).min(MAX_SURFACES)]
    }
}

/// The actuators' surface positions, with rates, saturation flags and the deflections the plant
/// sees.
///
/// Why two deflections: `u` and `rate` are what a position sensor on the actuator measures (what
/// the estimator's actuator identification and the anti-windup laws need); `effective` is what
/// the airframe feels — `effectiveness · position`, lower than `u` after a loss-of-effectiveness
/// failure (a damaged surface that moves but produces less force). Plants read `effective`; the
/// two are equal for a healthy surface.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct SurfacePositions {
    /// Common header.
    pub header: Header,
    /// Entries used in `u`, `rate` and `effective`.
    pub len: u32,
    /// Bit i set: surface i is at a position or rate limit (for anti-windup laws).
    pub saturated: u32,
    /// Surface positions.
    #[serde(with = "crate::trimmed")]
    pub u: [f64; MAX_SURFACES],
    /// Surface rates.
    #[serde(with = "crate::trimmed")]
    pub rate: [f64; MAX_SURFACES],
    /// The deflections the plant sees (`effectiveness · position`).
    #[serde(with = "crate::trimmed")]
    pub effective: [f64; MAX_SURFACES],
}
sample!(SurfacePositions, Topic::SurfacePositions, 2);

impl SurfacePositions {
    /// Sets positions and rates (equal lengths) of healthy surfaces: the effective deflections
    /// equal the positions.
    pub fn set(&mut self, u: &[f64], rate: &[f64]) -> Result<(), CapacityError> {
        self.set_with_effective(u, rate, u)
    }

    /// Sets positions, rates and the deflections the plant sees (equal lengths).
    pub fn set_with_effective(
        &mut self,
        u: &[f64],
        rate: &[f64],
        effective: &[f64],
    ) -> Result<(), CapacityError> {
        for other in [rate.len(), effective.len()] {
            if other != u.len() {
                return Err(CapacityError {
                    len: other,
                    capacity: u.len(),
                });
            }
        }
        self.len = copy_in(&mut self.u, u)?;
        copy_in(&mut self.rate, rate)?;
        copy_in(&mut self.effective, effective)?;
        Ok(())
    }

    /// The used positions.
    #[must_use]
    pub fn values(&self) -> &[f64] {
        &self.u[..(self.len as usize).min(MAX_SURFACES)]
    }

    /// The used deflections the plant sees.
    #[must_use]
    pub fn effective_values(&self) -> &[f64] {
        &self.effective[..(self.len as usize).min(MAX_SURFACES)]
    }
}

/// What the controller knows that the log needs: reference, reference-model state, tracking error,
/// adaptive weights' size.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct ControllerTelemetry {
    /// Common header.
    pub header: Header,
    /// Entries used in `x_m` and `e`.
    pub len: u32,
    /// Entries used in `r`.
    pub r_len: u32,
    /// Reference-model state.
    #[serde(with = "crate::trimmed")]
    pub x_m: [f64; MAX_STATES],
    /// Tracking error `e = x_m − x`.
    #[serde(with = "crate::trimmed")]
    pub e: [f64; MAX_STATES],
    /// Reference input.
    #[serde(with = "crate::trimmed")]
    pub r: [f64; MAX_SURFACES],
    /// Frobenius norm of the adaptive weights.
    pub theta_norm: f64,
    /// Size of the adaptive part of the command, ‖u_ad‖.
    pub u_ad_norm: f64,
    /// 1 while adaptation is on.
    pub adaptation_on: u32,
    /// Padding, always 0.
    pub _pad: u32,
}
sample!(ControllerTelemetry, Topic::ControllerTelemetry, 1);

/// Health states a heartbeat reports.
pub mod health {
    /// Starting up; not yet stepping.
    pub const STARTING: u16 = 0;
    /// Stepping normally.
    pub const RUNNING: u16 = 1;
    /// Finished the run cleanly.
    pub const FINISHED: u16 = 2;
    /// Failed; the node is about to exit.
    pub const FAILED: u16 = 3;
    /// Largest valid state.
    pub const MAX: u16 = FAILED;
}

/// A node's heartbeat, doubling as its "done with frame k" report to the scheduler.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct Heartbeat {
    /// Common header (`source` is the reporting node).
    pub header: Header,
    /// Health state, see [`health`].
    pub state: u16,
    /// How many times the sending node's process has been restarted (0: its first start): a
    /// restarted node is told from the one it replaced by this, not by its state.
    pub incarnation: u16,
    /// Padding, always 0.
    pub _pad: [u16; 2],
    /// The last frame this node completed.
    pub frame_done: u64,
    /// Steps taken so far.
    pub steps: u64,
    /// Input samples rejected by validation so far.
    pub rejected_inputs: u64,
    /// Frames in which an input was held (no valid released sample) so far.
    pub held_inputs: u64,
    /// Real time: frames whose step ended after its deadline, or that started after it, so far.
    pub overruns: u64,
    /// Real time: frames this node was scheduled in and never stepped (it went on to a newer
    /// tick), so far.
    pub frames_skipped: u64,
    /// Real time: frames stepped at the deadline without an input that had not arrived (held),
    /// so far.
    pub late_inputs: u64,
    /// How long the node's last step took, ns (CLOCK_MONOTONIC; 0 when not measured). Kept apart
    /// from the content in the log ([`Sample::take_measured`]).
    pub exec_ns: u64,
    /// Per link into this node, the hop latency of the sample it stepped with this frame: the
    /// node's own receive stamp minus the producer's publish stamp, ns (CLOCK_MONOTONIC), at
    /// [`Heartbeat::hop_slot`] of the topic (the tick included); 0 when nothing new was received
    /// or nothing was stamped (in-process). Kept apart from the content in the log.
    #[serde(with = "crate::trimmed")]
    pub hop_ns: [u64; HOP_TOPICS],
}
sample!(Heartbeat, Topic::Heartbeat, 4, |hb| Measured {
    exec_ns: core::mem::take(&mut hb.exec_ns),
    hop_ns: core::mem::take(&mut hb.hop_ns),
});

/// The topics a node consumes over links, whose hops a heartbeat reports: the tick and the data
/// topics (topic ids 1 to 6).
pub const HOP_TOPICS: usize = 6;

impl Heartbeat {
    /// The index of `topic` in [`Heartbeat::hop_ns`], if a node consumes it over a link.
    #[must_use]
    pub fn hop_slot(topic: Topic) -> Option<usize> {
        let i = (topic as usize).checked_sub(1)?;
        (i < HOP_TOPICS).then_some(i)
    }

    /// The topic of slot `i` of [`Heartbeat::hop_ns`].
    #[must_use]
    pub fn hop_topic(i: usize) -> Option<Topic> {
        Topic::ALL.get(i).copied().filter(|_| i < HOP_TOPICS)
    }
}

/// What a sample carries that was measured on the machine, not simulated: kept apart from the
/// deterministic content in the log.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Measured {
    /// A heartbeat's last step's execution time, ns.
    pub exec_ns: u64,
    /// A heartbeat's hop latencies, ns ([`Heartbeat::hop_ns`]).
    pub hop_ns: [u64; HOP_TOPICS],
}

/// Event severities.
pub mod severity {
    /// Informational.
    pub const INFO: u16 = 0;
    /// Something degraded but the node goes on.
    pub const WARNING: u16 = 1;
    /// The node cannot go on.
    pub const ERROR: u16 = 2;
}

/// Event codes.
pub mod event_code {
    /// An input sample failed validation and was rejected; `value` is the offending topic id.
    pub const INPUT_REJECTED: u32 = 1;
    /// A released input was missing; the last valid one was held; `value` is the topic id.
    pub const INPUT_HELD: u32 = 2;
    /// Adaptation was switched off (divergence or schedule); `value` is the weight norm.
    pub const ADAPTATION_OFF: u32 = 3;
    /// Adaptation was switched on.
    pub const ADAPTATION_ON: u32 = 4;
    /// A core produced a non-finite output; the last valid output was republished.
    pub const OUTPUT_NON_FINITE: u32 = 5;
    /// An identification channel became ill-conditioned; `value` is the condition estimate.
    pub const MODEL_ILL_CONDITIONED: u32 = 6;
    /// An identification channel's model became unstable; `value` is the channel index.
    pub const MODEL_UNSTABLE: u32 = 7;
    /// A redesign from the identified model was refused and the last good design kept; `value`
    /// is the relative change of the refused estimate from the design's model.
    pub const REDESIGN_REFUSED: u32 = 8;
    /// A released input can no longer arrive — a newer frame of its topic is in, and it is not
    /// (evicted from the consumer's history, or dropped by a full queue); the last valid one was
    /// held; `value` is the topic id.
    pub const INPUT_LOST: u32 = 9;
    /// Real time: a step ended after its deadline, or a frame started after it; `value` is how
    /// late, seconds. Raised for a node's first overruns only; the heartbeat counts them all.
    pub const OVERRUN: u32 = 10;
    /// The logger could not write samples of a topic: they arrived for a frame already written or
    /// beyond its window (real time, a logger that fell behind); `value` is how many, the text
    /// names the topic. Samples its queues dropped show as gaps in the topic's sequence numbers.
    pub const LOG_SAMPLES_LOST: u32 = 11;
    /// A node's rate group changed (`[nodes.<role>] rate_schedule`) and its core, designed for
    /// one period, was switched cold to the one built for the new period; `value` is the new
    /// period, seconds.
    pub const RATE_CHANGED: u32 = 12;
    /// More events were raised in one step than a step may publish
    /// ([`crate::MAX_EVENTS_PER_STEP`]): the last one published says so; `value` is how many
    /// were not published (this notice took the place of one of them).
    pub const EVENTS_DROPPED: u32 = 13;
    /// A fault response: the actuator's newest command is older than its `command_timeout` (the
    /// controller lost, stopped, cut off or sending only invalid commands): it moved to the safe
    /// command; `value` is the newest command's age, seconds.
    pub const SAFE_STATE: u32 = 14;
    /// The actuator left its safe state: a fresh command arrived; `value` is how long the safe
    /// state lasted, seconds.
    pub const COMMAND_RESTORED: u32 = 15;
    /// Real time, from the scheduler: a node has missed `liveness_warn_frames` of its frames in a
    /// row; `value` is how many, the text names the node.
    pub const NODE_LATE: u32 = 16;
    /// Real time, from the scheduler: a node that was late reports its frames again; `value` is
    /// how many it missed.
    pub const NODE_BACK: u32 = 17;
    /// Real time, from the scheduler: a node missed `liveness_fatal_frames` of its frames in a
    /// row and is declared failed (stopped, the group with it); `value` is how many, the text
    /// names the node.
    pub const NODE_DECLARED_FAILED: u32 = 18;
    /// An input the node steps with is older than its `input_timeout_s` (its producer lost or
    /// stopped): the node flies on with the last one; `value` is its age, seconds, the text
    /// names the topic.
    pub const INPUT_STALE: u32 = 19;
    /// A stale input is fresh again; `value` is how long it was stale, seconds.
    pub const INPUT_FRESH: u32 = 20;
    /// A fault response, from the restarted node at its first step: the launcher started it
    /// again after it failed (`[nodes.<role>] on_failure = "restart"`); it rejoined at this
    /// frame, cold (its core built afresh); `value` is the restart count, the text says how.
    pub const NODE_RESTARTED: u32 = 21;
    /// A fault response, from a restarted controller at its first step: it flies its backup
    /// law — the fixed baseline, adaptation off (`[nodes.controller] backup_law`).
    pub const BACKUP_LAW: u32 = 22;
    /// From the scheduler: an operator injected a fault from outside (`aeroloop inject`),
    /// recorded at the frame about to be released; the text says what (`kill controller`,
    /// `cut actuator_command:actuator`), `value` for how long, seconds (0: no duration).
    pub const FAULT_INJECTED: u32 = 23;
    /// Real time, from the logger: frames before this one could not be written to the log (the
    /// disk full, a write error) and are not in it; `value` is how many. The loop flew on.
    pub const LOG_FRAMES_NOT_WRITTEN: u32 = 24;
    /// A fault response, from the scheduler: a late node is degraded before it is declared
    /// failed — from the next tick it flies its backup law (`[nodes.<role>] on_late =
    /// "backup_law"`); `value` is the frames it had missed, the text names it.
    pub const NODE_DEGRADED: u32 = 25;
    /// A fault response, from the controller: its estimate is stale (older than its
    /// `input_timeout_s`: the estimator lost, stopped or cut off) and the raw measurements stand
    /// in for it (`[nodes.controller] on_estimate_lost = "raw_measurements"`); `value` is the
    /// estimate's age, s. Said again with `value` 0 when a fresh estimate is back.
    pub const RAW_MEASUREMENTS: u32 = 26;
    /// From the plant or the actuator: a sensor or surface fault injected from outside
    /// ([`Tick::part_faults`]) took effect at this step — the text names the part and the fault,
    /// `value` is its parameter — or, with the text `… ended`, was lifted.
    pub const PART_FAULT: u32 = 27;
    /// From the scheduler: a node's process is gone — iceoryx2 told the scheduler's doorbell
    /// that one of its ringers died (its notifier-dead event, once the launcher removed the dead
    /// node's ports), and no process of this role is alive. `value` is the incarnation that died
    /// (0: the first start), the text names the node. Said once per incarnation, before the
    /// liveness thresholds would; what follows (a restart, the group stopped) is the launcher's.
    pub const NODE_GONE: u32 = 28;
    /// From the logger, the log's last record: the launcher stopped the group, and why — the
    /// node it blamed and how it ended (`plant failed (killed by signal 9)`), the scheduler it
    /// declared failed, or an interrupt. `value` is the blamed node's role id (−1: none).
    pub const GROUP_STOPPED: u32 = 29;
}

/// Capacity of an event's text (room for an injected fault's request, `hard_over=max
/// surface:elevator_right`, and a node's reason).
pub const EVENT_TEXT_LEN: usize = 64;

/// A discrete event: a rejected input, a mode change, a fault.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct Event {
    /// Common header.
    pub header: Header,
    /// See [`severity`].
    pub severity: u16,
    /// Padding, always 0.
    pub _pad: u16,
    /// See [`event_code`].
    pub code: u32,
    /// A value whose meaning depends on `code`.
    pub value: f64,
    /// Short text, UTF-8, NUL padded.
    #[serde(with = "crate::trimmed")]
    pub text: [u8; EVENT_TEXT_LEN],
}
sample!(Event, Topic::Event, 2);

// By hand: the standard library derives `Default` for arrays of at most 32 elements.
impl Default for Event {
    fn default() -> Self {
        Event {
            header: Header::default(),
            severity: 0,
            _pad: 0,
            code: 0,
            value: 0.0,
            text: [0; EVENT_TEXT_LEN],
        }
    }
}

impl Event {
    /// Makes an event; `text` is cut to [`EVENT_TEXT_LEN`] bytes at a character boundary.
    #[must_use]
    pub fn new(severity: u16, code: u32, value: f64, text: &str) -> Self {
        let mut e = Event {
            severity,
            code,
            value,
            ..Default::default()
        };
        let mut end = text.len().min(EVENT_TEXT_LEN);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        e.text[..end].copy_from_slice(&text.as_bytes()[..end]);
        e
    }

    /// The text, up to the first NUL.
    #[must_use]
    pub fn text(&self) -> &str {
        let end = self
            .text
            .iter()
            .position(|b| *b == 0)
            .unwrap_or(EVENT_TEXT_LEN);
        core::str::from_utf8(&self.text[..end]).unwrap_or("<invalid utf-8>")
    }
}

/// An event's text written in place, cut at [`EVENT_TEXT_LEN`] bytes at a character boundary:
/// formatting (`write!`) without allocating, which a step may not. (By hand: no small crate is
/// worth it for a 64-byte buffer.)
#[derive(Debug, Clone, Copy)]
pub struct EventText {
    bytes: [u8; EVENT_TEXT_LEN],
    len: usize,
}

impl Default for EventText {
    fn default() -> Self {
        EventText {
            bytes: [0; EVENT_TEXT_LEN],
            len: 0,
        }
    }
}

impl EventText {
    /// The text written so far.
    #[must_use]
    pub fn as_str(&self) -> &str {
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl core::fmt::Write for EventText {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let mut end = s.len().min(EVENT_TEXT_LEN - self.len);
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        self.bytes[self.len..self.len + end].copy_from_slice(&s.as_bytes()[..end]);
        self.len += end;
        Ok(())
    }
}

/// The most values a core's warm state ([`CoreState`]) holds.
pub const MAX_CORE_STATE: usize = 512;

/// What a step core has learned, as of the frame in its header: published after each step by a
/// node that is restarted on failure, kept by the launcher, and handed to its successor, which
/// warm-starts from it ([`crate::StepCore::save_state`], [`crate::StepCore::warm_start`]). The
/// layout of `values` is the core's own; the successor is built from the same scenario (checked
/// by its hash at join), so it reads what its predecessor wrote.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "zero-copy", derive(iceoryx2_bb_derive_macros::ZeroCopySend))]
pub struct CoreState {
    /// Common header (`frame`: the step after which the state was saved).
    pub header: Header,
    /// Entries used in `values`.
    pub len: u32,
    /// Padding, always 0.
    pub _pad: u32,
    /// The state, in the core's layout.
    #[serde(with = "crate::trimmed")]
    pub values: [f64; MAX_CORE_STATE],
}
sample!(CoreState, Topic::CoreState, 1);

// By hand: the standard library derives `Default` for arrays of at most 32 elements.
impl Default for CoreState {
    fn default() -> Self {
        CoreState {
            header: Header::default(),
            len: 0,
            _pad: 0,
            values: [0.0; MAX_CORE_STATE],
        }
    }
}

impl CoreState {
    /// The entries used (all of `values` when `len` claims more than it holds).
    #[must_use]
    pub fn values(&self) -> &[f64] {
        &self.values[..(self.len as usize).min(MAX_CORE_STATE)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_text_formats_in_place_and_cuts_at_a_character_boundary() {
        use core::fmt::Write;
        let mut t = EventText::default();
        write!(t, "restarted: warm (frame {}), rejoined", 2013).unwrap();
        assert_eq!(t.as_str(), "restarted: warm (frame 2013), rejoined");
        let mut long = EventText::default();
        write!(long, "{}é", "x".repeat(EVENT_TEXT_LEN - 1)).unwrap();
        // `é` is two bytes: one would not fit, so neither is written.
        assert_eq!(long.as_str().len(), EVENT_TEXT_LEN - 1);
    }

    #[test]
    fn set_checks_capacity_and_clears_the_tail() {
        let mut s = Sensors::default();
        s.set(&[1.0, 2.0, 3.0]).unwrap();
        s.set(&[4.0]).unwrap();
        assert_eq!(s.values(), &[4.0]);
        assert_eq!(s.y[1], 0.0);
        let too_many = [0.0; MAX_STATES + 1];
        assert_eq!(
            s.set(&too_many),
            Err(CapacityError {
                len: MAX_STATES + 1,
                capacity: MAX_STATES
            })
        );
        let mut p = SurfacePositions::default();
        assert!(p.set(&[1.0, 2.0], &[0.0]).is_err());
    }

    #[test]
    fn tick_release_finds_the_link() {
        let mut t = Tick::default();
        t.links[0] = LinkRelease {
            topic: Topic::Sensors as u16,
            consumer: NodeRole::Estimator as u16,
            frame: 7,
            ..LinkRelease::default()
        };
        t.links[1] = LinkRelease {
            topic: Topic::Estimate as u16,
            consumer: NodeRole::Controller as u16,
            frame: NO_RELEASE,
            ..LinkRelease::default()
        };
        t.link_count = 2;
        assert_eq!(t.release(Topic::Sensors, NodeRole::Estimator), Some(7));
        assert_eq!(t.release(Topic::Estimate, NodeRole::Controller), None);
        assert_eq!(t.release(Topic::Sensors, NodeRole::Logger), None);
    }

    #[test]
    fn event_text_is_cut_at_a_char_boundary() {
        let e = Event::new(0, 1, 0.0, &"é".repeat(33)); // 66 bytes
        assert_eq!(e.text().chars().count(), 32);
        assert_eq!(e.text().len(), EVENT_TEXT_LEN);
        assert_eq!(Event::new(0, 1, 0.0, "hi").text(), "hi");
    }
}
