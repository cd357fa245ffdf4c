//! The per-step math (filters' `step`, projection, allocation) allocates nothing: a counting
//! global allocator proves it. Construction may allocate; only the step paths are measured.
use aeroloop_components::math::{
    FilterBank, FirstOrderLowPass, IntervalProjection, Projection, PseudoInverseAllocation,
    SecondOrderLowPass,
};
use nalgebra::{DMatrix, SVector};
use std::hint::black_box;

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

#[test]
fn filter_steps_do_not_allocate() {
    let mut first = FirstOrderLowPass::new(20.0, 0.01).expect("valid");
    let mut second =
        SecondOrderLowPass::new(1.5, std::f64::consts::FRAC_1_SQRT_2, 0.01).expect("valid");
    let mut bank = FilterBank::new(vec![
        SecondOrderLowPass::new(2.0, 0.7, 0.01).expect("valid"),
        SecondOrderLowPass::new(1.5, 0.7, 0.01).expect("valid"),
        SecondOrderLowPass::new(1.0, 0.7, 0.01).expect("valid"),
    ]);
    let mut y = [0.0; 3];
    let n = allocations_in(|| {
        for k in 0..1000 {
            let u = (k as f64 * 0.01).sin();
            black_box(first.step(black_box(u)));
            black_box(second.step(black_box(u)));
            bank.step(black_box(&[u, -u, 1.0]), &mut y)
                .expect("lengths");
            black_box(&y);
        }
    });
    assert_eq!(n, 0, "filter steps allocated {n} times");
}

#[test]
fn projection_and_allocation_steps_do_not_allocate() {
    let proj = Projection::new(2.0, 0.1).expect("valid");
    let interval = IntervalProjection::new(0.1, 1.0, 0.1).expect("valid");
    let b = DMatrix::from_row_slice(2, 3, &[1.0, 0.5, 0.0, 0.0, 0.5, 1.0]);
    let alloc = PseudoInverseAllocation::new(&b).expect("valid");
    let theta = [1.9, 0.1, 0.0];
    let theta_s = SVector::<f64, 3>::from(theta);
    let mut y = [0.0; 3];
    let mut u = [0.0; 3];
    let n = allocations_in(|| {
        for k in 0..1000 {
            let s = k as f64 * 1e-3;
            y = [1.0 + s, -s, 0.5];
            proj.project_in_place(black_box(&theta), &mut y)
                .expect("lengths");
            black_box(proj.project(&theta_s, &SVector::<f64, 3>::from(y)));
            black_box(interval.project(black_box(0.99), black_box(s)));
            alloc
                .allocate(black_box(&[s, 1.0]), &mut u)
                .expect("lengths");
            black_box(&u);
        }
    });
    assert_eq!(n, 0, "per-step math allocated {n} times");
}
