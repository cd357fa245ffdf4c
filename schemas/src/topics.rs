//! The table of data topics: written once, here, and followed by everything that keeps one thing
//! per topic — a step's [`Inputs`] and [`Outputs`], a consumer's inbox, a shell's ports, the
//! logger's subscribers, a frame's records.
//!
//! A **data topic** is a topic with one producing node, which links carry to consumers: sensors,
//! estimate, actuator command, surface positions, controller telemetry. (Ticks, heartbeats and
//! events are the runtime's own traffic and are handled as such.) Adding a data topic is one row
//! of the table below plus its sample type; every container and every loop over the topics
//! follows.
//!
//! Design decision: a generic container [`PerTopic<S>`] whose slot type is chosen by `S` (a
//! [`Slot`], e.g. "the latest sample" or "a history of samples"), walked by visitors that are
//! generic over the sample type ([`Visit`], [`VisitMut`], [`Fill`]). The alternative, a macro
//! that every module invokes to write its own struct and loops, was rejected: each module would
//! then hold macro code instead of plain, type-checked Rust.
//!
//! ```
//! use aeroloop_schemas::{DataSample, Inputs, Latest, Sample, Sensors, Topic, Visit};
//! // Which data topics hold a sample?
//! struct Present(Vec<Topic>);
//! impl Visit<Latest> for Present {
//!     type Error = core::convert::Infallible;
//!     fn visit<T: DataSample>(&mut self, slot: &Option<T>) -> Result<(), Self::Error> {
//!         if slot.is_some() {
//!             self.0.push(T::TOPIC);
//!         }
//!         Ok(())
//!     }
//! }
//! let mut inputs = Inputs::default();
//! *inputs.get_mut::<Sensors>() = Some(Sensors::default());
//! let mut present = Present(Vec::new());
//! let _ = inputs.visit(&mut present);
//! assert_eq!(present.0, vec![Topic::Sensors]);
//! ```
use crate::events::EventQueue;
use crate::samples::{ActuatorCommand, ControllerTelemetry, Estimate, SurfacePositions};
use crate::{Channels, Sample, Sensors, Validate};

/// What a sample type must be to cross a process boundary: `ZeroCopySend` when the `zero-copy`
/// feature is on (the runtime's build), nothing more otherwise (the components' build).
#[cfg(feature = "zero-copy")]
pub trait Wire: iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend {}
#[cfg(feature = "zero-copy")]
impl<T: iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend> Wire for T {}
/// What a sample type must be to cross a process boundary: `ZeroCopySend` when the `zero-copy`
/// feature is on (the runtime's build), nothing more otherwise (the components' build).
#[cfg(not(feature = "zero-copy"))]
pub trait Wire {}
#[cfg(not(feature = "zero-copy"))]
impl<T> Wire for T {}

/// What one topic's slot holds in a [`PerTopic`] container: `Of<T>` for the topic's sample `T`.
pub trait Slot {
    /// The slot of sample type `T`.
    type Of<T: DataSample>;
}

/// Slots holding the latest sample of each topic, if any (a step's inputs and outputs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Latest;

impl Slot for Latest {
    type Of<T: DataSample> = Option<T>;
}

/// The sample type of a data topic: one row of the table.
pub trait DataSample: Sample + Validate + Wire + Channels + 'static {
    /// This topic's slot in `c`.
    fn slot<S: Slot>(c: &PerTopic<S>) -> &S::Of<Self>;
    /// This topic's slot in `c`, mutable.
    fn slot_mut<S: Slot>(c: &mut PerTopic<S>) -> &mut S::Of<Self>;
    /// This topic's output of a step.
    fn output(o: &Outputs) -> &Option<Self>;
    /// This topic's output of a step, mutable.
    fn output_mut(o: &mut Outputs) -> &mut Option<Self>;
}

/// Something done with each topic's slot, in table order; the first error stops the walk.
pub trait Visit<S: Slot> {
    /// Why a visit failed (`Infallible` for visits that cannot).
    type Error;
    /// Visits the slot of sample type `T`.
    fn visit<T: DataSample>(&mut self, slot: &S::Of<T>) -> Result<(), Self::Error>;
}

/// Something done to each topic's slot, in table order; the first error stops the walk.
pub trait VisitMut<S: Slot> {
    /// Why a visit failed (`Infallible` for visits that cannot).
    type Error;
    /// Visits the slot of sample type `T`.
    fn visit<T: DataSample>(&mut self, slot: &mut S::Of<T>) -> Result<(), Self::Error>;
}

/// Makes each topic's slot, in table order; the first error stops the making.
pub trait Fill<S: Slot> {
    /// Why a slot could not be made.
    type Error;
    /// Makes the slot of sample type `T`.
    fn fill<T: DataSample>(&mut self) -> Result<S::Of<T>, Self::Error>;
}

/// Takes samples of any data topic (an inbox, a frame's log).
pub trait SampleSink {
    /// Takes `sample`.
    fn put<T: DataSample>(&mut self, sample: T);
}

/// Hands every output present to `sink`, in table order.
struct Emit<'a, K>(&'a mut K);

impl<K: SampleSink> Visit<Latest> for Emit<'_, K> {
    type Error = core::convert::Infallible;
    fn visit<T: DataSample>(&mut self, slot: &Option<T>) -> Result<(), Self::Error> {
        if let Some(s) = slot {
            self.0.put(*s);
        }
        Ok(())
    }
}

impl Outputs {
    /// Hands every data output present to `sink`, in table order.
    pub fn emit<K: SampleSink>(&self, sink: &mut K) {
        let Ok(()) = self.visit(&mut Emit(sink));
    }
}

/// The released inputs of one step: for every data topic, the sample its link released (already
/// validated), or the last valid one held; `None` until a first valid sample.
pub type Inputs = PerTopic<Latest>;

/// The table. Each row: the field name the topic has in every container, its sample type, and a
/// line of doc. Rows are in canonical order (the order of [`crate::Topic`]), which is the order
/// in which a frame's records are written.
macro_rules! data_topics {
    ($( $(#[$doc:meta])* $field:ident : $ty:ident ),* $(,)?) => {
        /// One slot per data topic, of the kind `S` says.
        pub struct PerTopic<S: Slot> {
            $( $(#[$doc])* pub $field: S::Of<$ty>, )*
        }

        $(
            impl DataSample for $ty {
                fn slot<S: Slot>(c: &PerTopic<S>) -> &S::Of<Self> {
                    &c.$field
                }
                fn slot_mut<S: Slot>(c: &mut PerTopic<S>) -> &mut S::Of<Self> {
                    &mut c.$field
                }
                fn output(o: &Outputs) -> &Option<Self> {
                    &o.$field
                }
                fn output_mut(o: &mut Outputs) -> &mut Option<Self> {
                    &mut o.$field
                }
            }
        )*

        impl<S: Slot> PerTopic<S> {
            /// A container whose slots `f` makes, in table order.
            pub fn try_fill<F: Fill<S>>(f: &mut F) -> Result<Self, F::Error> {
                Ok(PerTopic { $( $field: f.fill::<$ty>()?, )* })
            }

            /// Visits every slot in table order.
            pub fn visit<V: Visit<S>>(&self, v: &mut V) -> Result<(), V::Error> {
                $( v.visit::<$ty>(&self.$field)?; )*
                Ok(())
            }

            /// Visits every slot in table order, mutably.
            pub fn visit_mut<V: VisitMut<S>>(&mut self, v: &mut V) -> Result<(), V::Error> {
                $( v.visit::<$ty>(&mut self.$field)?; )*
                Ok(())
            }
        }

        impl<S: Slot> Default for PerTopic<S>
        where
            $( S::Of<$ty>: Default, )*
        {
            fn default() -> Self {
                PerTopic { $( $field: Default::default(), )* }
            }
        }

        impl<S: Slot> Clone for PerTopic<S>
        where
            $( S::Of<$ty>: Clone, )*
        {
            fn clone(&self) -> Self {
                PerTopic { $( $field: self.$field.clone(), )* }
            }
        }

        impl<S: Slot> Copy for PerTopic<S> where $( S::Of<$ty>: Copy, )* {}

        impl<S: Slot> PartialEq for PerTopic<S>
        where
            $( S::Of<$ty>: PartialEq, )*
        {
            fn eq(&self, other: &Self) -> bool {
                true $( && self.$field == other.$field )*
            }
        }

        impl<S: Slot> core::fmt::Debug for PerTopic<S>
        where
            $( S::Of<$ty>: core::fmt::Debug, )*
        {
            fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.debug_struct("PerTopic")
                    $( .field(stringify!($field), &self.$field) )*
                    .finish()
            }
        }

        /// The outputs of one step. The core fills the payload of the samples it produces (the
        /// shell stamps their headers: source, frame, sequence number, times, validity).
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct Outputs {
            $( $(#[$doc])* pub $field: Option<$ty>, )*
            /// Events raised during the step.
            pub events: EventQueue,
        }

        impl Outputs {
            /// Clears every output before a step.
            pub fn clear(&mut self) {
                $( self.$field = None; )*
                self.events.clear();
            }

            /// Visits every data output in table order.
            pub fn visit<V: Visit<Latest>>(&self, v: &mut V) -> Result<(), V::Error> {
                $( v.visit::<$ty>(&self.$field)?; )*
                Ok(())
            }

            /// Visits every data output in table order, mutably.
            pub fn visit_mut<V: VisitMut<Latest>>(&mut self, v: &mut V) -> Result<(), V::Error> {
                $( v.visit::<$ty>(&mut self.$field)?; )*
                Ok(())
            }
        }
    };
}

data_topics! {
    /// Sensors: the plant's measured outputs.
    sensors: Sensors,
    /// The estimator's state estimate.
    estimate: Estimate,
    /// The controller's actuator command.
    command: ActuatorCommand,
    /// The actuator's surface positions.
    surfaces: SurfacePositions,
    /// The controller's telemetry.
    telemetry: ControllerTelemetry,
}

impl<S: Slot> PerTopic<S> {
    /// The slot of sample type `T`.
    #[must_use]
    pub fn get<T: DataSample>(&self) -> &S::Of<T> {
        T::slot(self)
    }

    /// The slot of sample type `T`, mutable.
    pub fn get_mut<T: DataSample>(&mut self) -> &mut S::Of<T> {
        T::slot_mut(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{NodeRole, Topic};
    use core::convert::Infallible;

    /// Records the topics visited, in order.
    struct Order(Vec<Topic>);
    impl Visit<Latest> for Order {
        type Error = Infallible;
        fn visit<T: DataSample>(&mut self, _: &Option<T>) -> Result<(), Infallible> {
            self.0.push(T::TOPIC);
            Ok(())
        }
    }

    #[test]
    fn the_table_is_in_canonical_order_and_each_type_finds_its_own_slot() {
        let mut order = Order(Vec::new());
        let _ = Inputs::default().visit(&mut order);
        let data: Vec<Topic> = Topic::ALL
            .into_iter()
            .filter(|t| t.producer().is_some() && *t != Topic::Tick)
            .collect();
        assert_eq!(order.0, data, "one row per data topic, in Topic order");
        let mut o = Outputs::default();
        let _ = o.visit(&mut order);
        assert_eq!(order.0[data.len()..], data[..]);

        let mut inputs = Inputs::default();
        *inputs.get_mut::<SurfacePositions>() = Some(SurfacePositions::blank(NodeRole::Actuator));
        assert!(inputs.surfaces.is_some() && inputs.command.is_none());
        *ActuatorCommand::output_mut(&mut o) = Some(ActuatorCommand::blank(NodeRole::Controller));
        assert!(o.command.is_some() && ActuatorCommand::output(&o).is_some());
        o.clear();
        assert_eq!(o, Outputs::default());
    }

    /// Stops at the estimate.
    struct UpToEstimate(usize);
    impl VisitMut<Latest> for UpToEstimate {
        type Error = Topic;
        fn visit<T: DataSample>(&mut self, _: &mut Option<T>) -> Result<(), Topic> {
            self.0 += 1;
            if T::TOPIC == Topic::Estimate {
                Err(T::TOPIC)
            } else {
                Ok(())
            }
        }
    }

    #[test]
    fn the_first_error_stops_a_walk() {
        let mut v = UpToEstimate(0);
        assert_eq!(Inputs::default().visit_mut(&mut v), Err(Topic::Estimate));
        assert_eq!(v.0, 2);
    }
}
