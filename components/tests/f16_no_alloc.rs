//! The F-16's step path (`derivatives`, `rk4_step`, `outputs`) allocates nothing: a per-thread
//! counting global allocator proves it.
use aeroloop_components::f16::{trim, F16Config, TrimRequest, TrimSolverConfig, F16};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

/// Counts allocations made through the global allocator, per thread and only while that thread's
/// `COUNTING` flag is set, so the harness's threads do not disturb a measurement.
struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = COUNTING.try_with(|on| {
        if on.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

fn allocations_in(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.with(Cell::get);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.with(Cell::get) - before
}

// SAFETY: every call is forwarded unchanged to the system allocator; only a counter is added.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn derivatives_and_rk4_steps_do_not_allocate() {
    let m = match F16::new(&F16Config::default()) {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    };
    let t = match trim(
        &m,
        &TrimRequest::wings_level(502.0, 0.0),
        &TrimSolverConfig::default(),
    ) {
        Ok(t) => t,
        Err(e) => panic!("{e}"),
    };
    // The counter works: a Vec allocates.
    assert!(allocations_in(|| drop(std::hint::black_box(vec![1u8; 8]))) >= 1);
    let mut x = t.state;
    let n = allocations_in(|| {
        for k in 0..1000 {
            let mut u = t.control;
            u[1] += if k % 200 < 100 { 1.0 } else { -1.0 }; // exercise all table cells a little
            u[2] = 2.0;
            x = m.rk4_step(&x, &u, 0.001);
            std::hint::black_box(m.derivatives(&x, &u));
            std::hint::black_box(m.outputs(&x, &u));
        }
    });
    println!("allocations in 1000 RK4 steps: {n}; final Vt {:.3}", x[0]);
    assert_eq!(n, 0);
}
