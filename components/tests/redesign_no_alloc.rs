//! The per-sample control laws of the redesign module (R-S-T and GPC) allocate nothing, nor does
//! a redesign through the supervisor, measured by a counting global allocator (per thread, so
//! the harness does not disturb it). Their cost is measured by `cargo bench --bench step_cores`.
use aeroloop_components::redesign::{
    ArxModel, GpcConfig, GpcController, PoleSpec, Redesign, RedesignSupervisor, RstConfig,
    RstController, SupervisorConfig,
};

mod alloc_counter;
use alloc_counter::allocations_in;

#[global_allocator]
static GLOBAL: alloc_counter::Counting = alloc_counter::Counting;

#[test]
fn the_counter_sees_an_allocation() {
    let n = allocations_in(|| drop(std::hint::black_box(Vec::<u8>::with_capacity(8))));
    assert_eq!(n, 1);
}

fn model(a1: f64) -> ArxModel {
    ArxModel::from_coefficients(&[a1, 0.7, -0.05], &[1.0, 0.5], 1).unwrap()
}

#[test]
fn rst_step_and_redesign_do_not_allocate() {
    let cfg = RstConfig {
        sample_period_s: 0.02,
        closed_loop_poles: vec![PoleSpec::Continuous {
            omega_rad_s: 5.0,
            zeta: 0.7,
        }],
        tracking_poles: vec![PoleSpec::Continuous {
            omega_rad_s: 3.0,
            zeta: 1.0,
        }],
        integrator: true,
    };
    let mut rst = RstController::new(&cfg, &model(-1.5)).unwrap();
    let mut sup = RedesignSupervisor::new(&SupervisorConfig::default(), &model(-1.5)).unwrap();
    let mut y = 0.0;
    let n = allocations_in(|| {
        for t in 0..500 {
            let m = model(-1.5 + 0.001 * f64::from(t % 7));
            let _ = std::hint::black_box(sup.step(&m, false, &mut rst));
            y = 0.9 * y + 0.01 * rst.step(1.0, y).u;
        }
    });
    assert!(sup.redesigns() > 0);
    assert_eq!(n, 0);
}

#[test]
fn gpc_step_and_redesign_do_not_allocate() {
    let cfg = GpcConfig {
        u_min: -2.0,
        u_max: 2.0,
        du_max: 0.1,
        ..GpcConfig::default()
    };
    let mut gpc = GpcController::new(&cfg, &model(-1.5)).unwrap();
    let mut y = 0.0;
    let n = allocations_in(|| {
        for t in 0..500 {
            if t % 50 == 0 {
                gpc.redesign(&model(-1.5 + 0.001 * f64::from(t))).unwrap();
            }
            y = 0.9 * y + 0.01 * gpc.step(1.0, y).u;
        }
    });
    assert_eq!(n, 0);
}
