//! The channels of a sample: the per-element part a link's network model may delay one element
//! at a time — one surface's command, one measurement — while the rest of the sample arrives
//! undelayed. This is how a delay is inserted into one loop of a multi-axis plant (study 002's
//! margins with "loops broken one, two or all at a time"), though a sample crosses the process
//! boundary whole.
use crate::samples::{ActuatorCommand, ControllerTelemetry, Estimate, Sensors, SurfacePositions};
use crate::{MAX_STATES, MAX_SURFACES};

/// The per-channel part of a data sample.
pub trait Channels {
    /// How many channels the sample type can carry (0: none — the sample is one piece).
    const CHANNELS: usize;
    /// Replaces the channels whose bit is set in `mask` (bit i: channel i) with `from`'s; the
    /// header and everything that is not per channel stay.
    fn splice_channels(&mut self, from: &Self, mask: u64);
    /// Channel `i`'s value, if the sample type has channels and `i` is within its capacity (fault
    /// injection writes a non-finite value here).
    fn channel_mut(&mut self, i: usize) -> Option<&mut f64>;
    /// Sets the sample's count of used entries as is, unchecked (fault injection writes one past
    /// the capacity here, which validation refuses).
    fn set_count_unchecked(&mut self, n: u32);
}

fn splice<T: Copy>(to: &mut [T], from: &[T], mask: u64) {
    for (i, (t, f)) in to.iter_mut().zip(from).enumerate().take(64) {
        if mask & (1 << i) != 0 {
            *t = *f;
        }
    }
}

impl Channels for Sensors {
    const CHANNELS: usize = MAX_STATES;
    fn splice_channels(&mut self, from: &Self, mask: u64) {
        splice(&mut self.y, &from.y, mask);
    }
    fn channel_mut(&mut self, i: usize) -> Option<&mut f64> {
        self.y.get_mut(i)
    }
    fn set_count_unchecked(&mut self, n: u32) {
        self.len = n;
    }
}

impl Channels for Estimate {
    const CHANNELS: usize = MAX_STATES;
    /// The state estimate's entries; the identified parameters are one piece and stay.
    fn splice_channels(&mut self, from: &Self, mask: u64) {
        splice(&mut self.x, &from.x, mask);
    }
    fn channel_mut(&mut self, i: usize) -> Option<&mut f64> {
        self.x.get_mut(i)
    }
    fn set_count_unchecked(&mut self, n: u32) {
        self.len = n;
    }
}

impl Channels for ActuatorCommand {
    const CHANNELS: usize = MAX_SURFACES;
    fn splice_channels(&mut self, from: &Self, mask: u64) {
        splice(&mut self.u_c, &from.u_c, mask);
    }
    fn channel_mut(&mut self, i: usize) -> Option<&mut f64> {
        self.u_c.get_mut(i)
    }
    fn set_count_unchecked(&mut self, n: u32) {
        self.len = n;
    }
}

impl Channels for SurfacePositions {
    const CHANNELS: usize = MAX_SURFACES;
    /// A surface's position, rate, effective deflection and saturation bit.
    fn splice_channels(&mut self, from: &Self, mask: u64) {
        splice(&mut self.u, &from.u, mask);
        splice(&mut self.rate, &from.rate, mask);
        splice(&mut self.effective, &from.effective, mask);
        let bits = u32::try_from(mask & u64::from(u32::MAX)).unwrap_or(u32::MAX);
        self.saturated = (self.saturated & !bits) | (from.saturated & bits);
    }
    fn channel_mut(&mut self, i: usize) -> Option<&mut f64> {
        self.u.get_mut(i)
    }
    fn set_count_unchecked(&mut self, n: u32) {
        self.len = n;
    }
}

impl Channels for ControllerTelemetry {
    const CHANNELS: usize = 0;
    fn splice_channels(&mut self, _from: &Self, _mask: u64) {}
    fn channel_mut(&mut self, _i: usize) -> Option<&mut f64> {
        None
    }
    fn set_count_unchecked(&mut self, n: u32) {
        self.len = n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_masked_channels_are_taken() {
        let mut now = ActuatorCommand::default();
        now.set(&[1.0, 2.0, 3.0]).expect("fits");
        now.header.frame = 10;
        let mut old = ActuatorCommand::default();
        old.set(&[-1.0, -2.0, -3.0]).expect("fits");
        old.header.frame = 7;
        now.splice_channels(&old, 0b010);
        assert_eq!(now.values(), &[1.0, -2.0, 3.0]);
        assert_eq!(now.header.frame, 10, "the header stays");
    }

    #[test]
    fn a_surface_channel_moves_position_rate_effective_and_saturation_together() {
        let mut now = SurfacePositions::default();
        now.set(&[1.0, 2.0], &[10.0, 20.0]).expect("fits");
        now.effective[..2].copy_from_slice(&[1.0, 2.0]);
        now.saturated = 0b01;
        let mut old = SurfacePositions::default();
        old.set(&[-1.0, -2.0], &[-10.0, -20.0]).expect("fits");
        old.effective[..2].copy_from_slice(&[-1.0, -2.0]);
        old.saturated = 0b10;
        now.splice_channels(&old, 0b10);
        assert_eq!(&now.u[..2], &[1.0, -2.0]);
        assert_eq!(&now.rate[..2], &[10.0, -20.0]);
        assert_eq!(&now.effective[..2], &[1.0, -2.0]);
        assert_eq!(now.saturated, 0b11);
    }
}
