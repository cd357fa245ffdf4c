//! What a node process allocates once it is flying, and how much memory it holds.
//!
//! The step cores are kept allocation-free by a unit test; this module checks the rest of each
//! process — shell, transport, logger, scheduler — the same way, on the real process group. The
//! binary installs [`CountingAllocator`] as its global allocator; every node process marks the
//! frames it passes ([`observe_frame`]), and the allocations between the start and the end of a
//! **steady-state window** (the middle half of the run's frames: start-up and teardown are left
//! out) are what it reports at exit ([`ProcessMemory`]), written to the file the launcher names in
//! [`REPORT_ENV`]. The launcher adds the peak resident set size and the context switches it reads
//! from the kernel when it reaps the process (`wait4`).
//!
//! Counting is two relaxed atomic additions per allocation: cheap enough to stay on in every
//! build, so the figure is that of the binary that flies.
use serde::{Deserialize, Serialize};
use std::alloc::{GlobalAlloc, Layout, System};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The environment variable naming the file a node process writes its [`ProcessMemory`] to.
pub const REPORT_ENV: &str = "AEROLOOP_PROCESS_REPORT";

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
static BYTES: AtomicU64 = AtomicU64::new(0);
static COUNTING: AtomicBool = AtomicBool::new(false);
static WINDOW_FROM: AtomicU64 = AtomicU64::new(u64::MAX);
static WINDOW_TO: AtomicU64 = AtomicU64::new(u64::MAX);
// Allocation counts when the window opened and closed, plus one (0: not reached yet).
static AT_FROM: AtomicU64 = AtomicU64::new(0);
static AT_TO: AtomicU64 = AtomicU64::new(0);
static BYTES_AT_FROM: AtomicU64 = AtomicU64::new(0);
static BYTES_AT_TO: AtomicU64 = AtomicU64::new(0);

/// The system allocator, counting every allocation and reallocation (not frees). Install it
/// with `#[global_allocator]` in the binary. Written here because the allocator must be ours to
/// read its counters from the node shells; it adds nothing but the counts.
#[derive(Debug, Default, Clone, Copy)]
pub struct CountingAllocator;

impl CountingAllocator {
    fn count(size: usize) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        BYTES.fetch_add(size as u64, Ordering::Relaxed);
        if !COUNTING.load(Ordering::Relaxed) {
            COUNTING.store(true, Ordering::Relaxed);
        }
    }
}

// SAFETY: every call is forwarded unchanged to the system allocator; the counters are atomics
// touched without allocating.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        Self::count(layout.size());
        // SAFETY: the caller's contract for `alloc` is passed on as is.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        Self::count(layout.size());
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from this allocator, i.e. from `System`, with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        Self::count(new_size);
        // SAFETY: as for `dealloc`; `new_size` is the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Allocations and bytes allocated by this process so far (zeros when the counting allocator is
/// not installed).
#[must_use]
pub fn allocated() -> (u64, u64) {
    (
        ALLOCATIONS.load(Ordering::Relaxed),
        BYTES.load(Ordering::Relaxed),
    )
}

/// The steady-state window of a run whose last frame is `last_frame`: the middle half.
#[must_use]
pub fn steady_window(last_frame: u64) -> (u64, u64) {
    (last_frame / 4, last_frame - last_frame / 4)
}

/// Sets the frames between which this process counts its steady-state allocations.
pub fn set_window(from: u64, to: u64) {
    WINDOW_FROM.store(from, Ordering::Relaxed);
    WINDOW_TO.store(to.max(from), Ordering::Relaxed);
}

/// Marks that this process has reached frame `k` (the scheduler: issued it; a node: stepped or
/// reached it; the logger: written it). Opens and closes the window; two loads otherwise.
pub fn observe_frame(k: u64) {
    if k >= WINDOW_FROM.load(Ordering::Relaxed) && AT_FROM.load(Ordering::Relaxed) == 0 {
        let (n, b) = allocated();
        BYTES_AT_FROM.store(b, Ordering::Relaxed);
        AT_FROM.store(n + 1, Ordering::Relaxed);
    }
    if k >= WINDOW_TO.load(Ordering::Relaxed) && AT_TO.load(Ordering::Relaxed) == 0 {
        let (n, b) = allocated();
        BYTES_AT_TO.store(b, Ordering::Relaxed);
        AT_TO.store(n + 1, Ordering::Relaxed);
    }
}

/// What one node process allocated in its steady-state window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessMemory {
    /// Whether the counting allocator was installed (otherwise every count is 0 and means nothing).
    pub counting: bool,
    /// The window's first and last frame.
    pub window: (u64, u64),
    /// Whether the process got through the whole window.
    pub window_complete: bool,
    /// Allocations (and reallocations) inside the window.
    pub allocations: u64,
    /// Bytes they asked for.
    pub bytes: u64,
    /// Allocations over the whole life of the process.
    pub allocations_total: u64,
}

impl ProcessMemory {
    /// This process's figures now.
    #[must_use]
    pub fn now() -> Self {
        let (from, to) = (
            AT_FROM.load(Ordering::Relaxed),
            AT_TO.load(Ordering::Relaxed),
        );
        let complete = from > 0 && to > 0;
        ProcessMemory {
            counting: COUNTING.load(Ordering::Relaxed),
            window: (
                WINDOW_FROM.load(Ordering::Relaxed),
                WINDOW_TO.load(Ordering::Relaxed),
            ),
            window_complete: complete,
            allocations: if complete { to - from } else { 0 },
            bytes: if complete {
                BYTES_AT_TO
                    .load(Ordering::Relaxed)
                    .saturating_sub(BYTES_AT_FROM.load(Ordering::Relaxed))
            } else {
                0
            },
            allocations_total: allocated().0,
        }
    }

    /// Writes this report to the file named by [`REPORT_ENV`], if the launcher named one.
    pub fn write_if_asked(&self) -> Result<(), MemoryReportError> {
        let Some(path) = std::env::var_os(REPORT_ENV) else {
            return Ok(());
        };
        let path = Path::new(&path);
        let text = serde_json::to_string(self).map_err(|e| MemoryReportError::Write {
            path: path.display().to_string(),
            source: std::io::Error::other(e),
        })?;
        std::fs::write(path, text).map_err(|source| MemoryReportError::Write {
            path: path.display().to_string(),
            source,
        })
    }

    /// Reads a report a node process wrote.
    pub fn read(path: &Path) -> Result<Self, MemoryReportError> {
        let text = std::fs::read_to_string(path).map_err(|source| MemoryReportError::Read {
            path: path.display().to_string(),
            source,
        })?;
        serde_json::from_str(&text).map_err(|e| MemoryReportError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

/// A memory report could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum MemoryReportError {
    /// Writing it failed.
    #[error("writing the memory report {path}")]
    Write {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// Reading it failed.
    #[error("reading the memory report {path}")]
    Read {
        /// The file.
        path: String,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// It is not a report.
    #[error("the memory report {path} does not parse: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's message.
        message: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steady_window_is_the_middle_half_of_the_run() {
        assert_eq!(steady_window(100_000), (25_000, 75_000));
        assert_eq!(steady_window(3), (0, 3));
        assert_eq!(steady_window(0), (0, 0));
    }

    #[test]
    fn a_report_round_trips_and_a_bad_file_is_named() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("plant.json");
        let r = ProcessMemory {
            counting: true,
            window: (10, 30),
            window_complete: true,
            allocations: 0,
            bytes: 0,
            allocations_total: 1234,
        };
        std::fs::write(&path, serde_json::to_string(&r).unwrap()).unwrap();
        assert_eq!(ProcessMemory::read(&path).unwrap(), r);
        std::fs::write(&path, "{not json").unwrap();
        let e = ProcessMemory::read(&path).unwrap_err().to_string();
        assert!(
            e.contains("plant.json") && e.contains("does not parse"),
            "{e}"
        );
    }
}
