//! Serde form of fixed-capacity arrays for the log: the array without its trailing blank entries.
//!
//! A sample's arrays are sized for the largest plant (16 states, 8 surfaces, 24 links) while the
//! scalar benchmark uses one entry of each; written whole, a 100 s run logs 80+ MB of zeros.
//! Trimming is lossless: an entry is blank only when its bits are all zero (so `-0.0` and NaN are
//! kept) and decoding pads with blanks again. Written by hand: serde's own array support writes
//! every element, and `serde_with`/`serde-big-array` do not drop a tail.
use serde::de::{Error, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// An array element that can be recognised as blank (the value `Default` gives, bit for bit).
pub trait Blank: Copy + Default {
    /// Whether this entry is blank.
    fn is_blank(&self) -> bool;
}

impl Blank for f64 {
    fn is_blank(&self) -> bool {
        self.to_bits() == 0
    }
}

impl Blank for u64 {
    fn is_blank(&self) -> bool {
        *self == 0
    }
}

impl Blank for u8 {
    fn is_blank(&self) -> bool {
        *self == 0
    }
}

impl Blank for crate::LinkRelease {
    fn is_blank(&self) -> bool {
        *self == crate::LinkRelease::default()
    }
}

/// Serializes `a` up to its last non-blank entry.
pub fn serialize<S: Serializer, T: Blank + Serialize, const N: usize>(
    a: &[T; N],
    s: S,
) -> Result<S::Ok, S::Error> {
    let used = a.iter().rposition(|x| !x.is_blank()).map_or(0, |i| i + 1);
    s.collect_seq(&a[..used])
}

struct Trimmed<T, const N: usize>(core::marker::PhantomData<T>);

impl<'de, T: Blank + Deserialize<'de>, const N: usize> Visitor<'de> for Trimmed<T, N> {
    type Value = [T; N];

    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "a sequence of at most {N} entries")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; N], A::Error> {
        let mut out = [T::default(); N];
        let mut i = 0;
        while let Some(v) = seq.next_element::<T>()? {
            if i == N {
                return Err(A::Error::invalid_length(N + 1, &self));
            }
            out[i] = v;
            i += 1;
        }
        Ok(out)
    }
}

/// Deserializes what [`serialize`] wrote, padding with blanks.
pub fn deserialize<'de, D: Deserializer<'de>, T: Blank + Deserialize<'de>, const N: usize>(
    d: D,
) -> Result<[T; N], D::Error> {
    d.deserialize_seq(Trimmed::<T, N>(core::marker::PhantomData))
}

#[cfg(test)]
mod tests {
    use crate::{NodeRole, Sample, Sensors};

    #[test]
    fn trailing_blanks_are_dropped_and_restored_losslessly() {
        let mut s = Sensors::blank(NodeRole::Plant);
        s.set(&[1.5, 0.0, -0.0]).unwrap();
        let full = core::mem::size_of::<Sensors>();
        let bytes = postcard::to_allocvec(&s).unwrap();
        assert!(
            bytes.len() < full / 3,
            "{} bytes for a {full}-byte sample",
            bytes.len()
        );
        let back: Sensors = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back, s);
        assert_eq!(
            back.y[2].to_bits(),
            (-0.0f64).to_bits(),
            "-0.0 keeps its sign"
        );
        s.y[15] = f64::NAN;
        let back: Sensors = postcard::from_bytes(&postcard::to_allocvec(&s).unwrap()).unwrap();
        assert!(back.y[15].is_nan());
    }

    #[test]
    fn more_entries_than_the_capacity_are_refused() {
        // A sequence of 17 f64 where the type holds 16: build it by hand in postcard's format.
        let mut s = Sensors::blank(NodeRole::Plant);
        s.y = [1.0; 16];
        let bytes = postcard::to_allocvec(&s).unwrap();
        let n16 = 16u8; // varint length prefix of the y sequence
        let at = bytes.iter().position(|b| *b == n16).unwrap();
        let mut longer = bytes[..at].to_vec();
        longer.push(17);
        longer.extend_from_slice(&bytes[at + 1..]);
        longer.extend_from_slice(&1.0f64.to_le_bytes());
        assert!(postcard::from_bytes::<Sensors>(&longer).is_err());
    }
}
