//! The F-16's step path (`derivatives`, `rk4_step`, `outputs`) allocates nothing: a per-thread
//! counting global allocator proves it.
use aeroloop_components::f16::{trim, F16Config, TrimRequest, TrimSolverConfig, F16};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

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
            x = m.rk4_step(0.001, &x, &u);
            std::hint::black_box(m.derivatives(&x, &u));
            std::hint::black_box(m.outputs(&x, &u));
        }
    });
    println!("allocations in 1000 RK4 steps: {n}; final Vt {:.3}", x[0]);
    assert_eq!(n, 0);
}
