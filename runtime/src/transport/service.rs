//! The iceoryx2 service variant every aeroloop port uses, and the queue depths of its subscribers.
//!
//! Why a variant of our own: iceoryx2's `ipc::Service` wakes listeners through a Unix datagram
//! socket; the semaphore-based counting event costs a third less per wake-up on one core (see
//! `IOX2_NOTES.md`) and needs no file descriptor, which a single doorbell per node does not miss.
use aeroloop_schemas::{Topic, MAX_EVENTS_PER_STEP};
/// iceoryx2's inter-process service with the semaphore-based counting event as its event
/// mechanism (everything else as `iceoryx2::service::ipc::Service`).
#[derive(Debug, Clone)]
pub struct FastIpc {}

mod fast_ipc {
    use super::FastIpc;
    use core::fmt::Debug;
    use iceoryx2::service::internal::ServiceInternal;
    use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
    use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
    use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
    use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
    use iceoryx2_cal::*;

    impl iceoryx2::service::Service for FastIpc {
        type StaticStorage = static_storage::recommended::Ipc;
        type ConfigSerializer = serialize::recommended::Recommended;
        type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::PersistentIpc<T>;
        type Bag = bag::recommended::Recommended;
        type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<T>;
        type ServiceNameHasher = hash::recommended::Recommended;
        type SharedMemory = shared_memory::recommended::Ipc<PoolAllocator>;
        type ResizableSharedMemory = resizable_shared_memory::recommended::Ipc<PoolAllocator>;
        type Connection = zero_copy_connection::recommended::Ipc;
        type Event = event::SemaphoreShmCountingBitSet;
        type Monitoring = monitoring::recommended::Ipc;
        type Reactor = reactor::recommended::Ipc;
        type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
            arc_sync_policy::single_threaded::SingleThreaded<T>;
        type BlackboardMgmt<KeyType: Send + Sync + Debug + ZeroCopySend + 'static> =
            dynamic_storage::recommended::Ipc<KeyType>;
        type BlackboardPayload = shared_memory::recommended::Ipc<BumpAllocator>;
        type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
    }

    impl ServiceInternal<FastIpc> for FastIpc {}
}

/// The service variant every aeroloop port uses.
pub type Svc = FastIpc;

/// How many samples each subscriber of a run holds, per kind of topic. Every process of a run
/// must open its services with the same depths (iceoryx2 refuses a subscriber deeper than its
/// service), so they derive from one scenario setting, the logger's window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QueueDepth {
    samples: usize,
    events: usize,
}

impl Default for QueueDepth {
    /// The depths of a process that does not log (16 frames of slack).
    fn default() -> Self {
        QueueDepth::for_log_window(14)
    }
}

impl QueueDepth {
    /// Depths that let the logger lag `window` frames behind the loop without losing a sample: a
    /// node publishes at most one sample per topic and [`MAX_EVENTS_PER_STEP`] events per frame,
    /// and two frames of slack cover the frame being made and the one being read.
    #[must_use]
    pub fn for_log_window(window: u32) -> Self {
        let frames = window as usize + 2;
        QueueDepth {
            samples: frames,
            events: frames * MAX_EVENTS_PER_STEP,
        }
    }

    /// Depths for the logger's window of `window` frames and consumers sent up to `burst`
    /// samples of a topic between two of their steps: the larger of the two, plus the same two
    /// frames of slack ([`QueueDepth::for_log_window`] when the window is the larger).
    #[must_use]
    pub fn for_frames(window: u32, burst: usize) -> Self {
        let w = (window as usize).max(burst);
        QueueDepth::for_log_window(u32::try_from(w).unwrap_or(u32::MAX))
    }

    /// The depth of `topic`'s subscribers.
    #[must_use]
    pub fn of(&self, topic: Topic) -> usize {
        match topic {
            Topic::Event => self.events,
            _ => self.samples,
        }
    }
}
