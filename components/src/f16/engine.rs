//! The F-16 engine: throttle gearing, power lag and thrust (Stevens & Lewis, 2nd ed., Appendix A,
//! routines `TGEAR`, `PDOT`, `RTAU`, `THRUST`).
//!
//! Why a first-order lag on "power" with a rate that depends on how far the power must move, and
//! a jump of target across 50 %: that is how the book models the afterburner light-off of the
//! F100 engine (power 0–50 % is idle → military, 50–100 % is military → maximum). Keeping the
//! book's piecewise rules exactly, rather than a smooth approximation, is what lets the published
//! trims and responses be reproduced. The throttle gearing puts 77 % of throttle travel at
//! military power.
use super::tables::{interp2, F16Data};

/// Commanded power (percent) for throttle `throttle` in 0..1 (book `TGEAR`): `64.94 δt` up to
/// `δt = 0.77` (military power, 50 %), `217.38 δt − 117.38` above (100 % at `δt = 1`). Values
/// outside 0..1 continue the formula (the trim uses that to tell how far beyond the limit a
/// request would need the throttle).
#[must_use]
pub fn throttle_gearing(throttle: f64) -> f64 {
    if throttle <= 0.77 {
        64.94 * throttle
    } else {
        217.38 * throttle - 117.38
    }
}

/// Reciprocal time constant of the power lag for a power change `dp` (percent), 1/s (book `RTAU`):
/// 1 for `dp ≤ 25`, 0.1 for `dp ≥ 50`, linear `1.9 − 0.036 dp` between.
#[must_use]
pub fn rtau(dp: f64) -> f64 {
    if dp <= 25.0 {
        1.0
    } else if dp >= 50.0 {
        0.1
    } else {
        1.9 - 0.036 * dp
    }
}

/// Rate of change of the actual power `p3` (percent/s) towards the commanded power `p1` (book
/// `PDOT`). Crossing 50 % (afterburner) goes through an intermediate target: 60 % when lighting
/// the afterburner from below, 40 % when leaving it from above.
#[must_use]
pub fn power_rate(p3: f64, p1: f64) -> f64 {
    let (target, rate) = match (p1 >= 50.0, p3 >= 50.0) {
        (true, true) => (p1, 5.0),
        (true, false) => (60.0, rtau(60.0 - p3)),
        (false, true) => (40.0, 5.0),
        (false, false) => (p1, rtau(p1 - p3)),
    };
    rate * (target - p3)
}

/// Thrust, lbf, at actual power `power` (percent), altitude and Mach (book `THRUST`): the idle,
/// military and maximum tables are interpolated bilinearly in (Mach, altitude), extrapolating on
/// the end cells, then blended: idle → military over 0–50 %, military → maximum over 50–100 %.
#[must_use]
pub fn thrust(data: &F16Data, power: f64, altitude_ft: f64, mach: f64) -> f64 {
    let a = &data.axes;
    let at = |t| interp2(&a.mach, &a.altitude_ft, t, mach, altitude_ft);
    let mil = at(&data.thrust_mil);
    if power < 50.0 {
        let idle = at(&data.thrust_idle);
        idle + (mil - idle) * power * 0.02
    } else {
        let max = at(&data.thrust_max);
        mil + (max - mil) * (power - 50.0) * 0.02
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gearing_and_lag_follow_the_book() {
        assert!((throttle_gearing(0.77) - 50.0038).abs() < 1e-9);
        assert!((throttle_gearing(1.0) - 100.0).abs() < 1e-9);
        assert_eq!(throttle_gearing(0.0), 0.0);
        assert_eq!(rtau(10.0), 1.0);
        assert_eq!(rtau(60.0), 0.1);
        assert!((rtau(30.0) - (1.9 - 1.08)).abs() < 1e-12);
        // Below 50 %: first order at rate RTAU(P1 − P3).
        assert!((power_rate(10.0, 20.0) - 10.0).abs() < 1e-12);
        // Lighting the afterburner from 20 %: target 60 %, rate RTAU(40) = 0.46.
        assert!((power_rate(20.0, 80.0) - (1.9 - 0.036 * 40.0) * 40.0).abs() < 1e-12);
        // In afterburner: rate 5 towards P1; leaving it: rate 5 towards 40 %.
        assert!((power_rate(60.0, 70.0) - 50.0).abs() < 1e-12);
        assert!((power_rate(60.0, 10.0) + 100.0).abs() < 1e-12);
        assert_eq!(power_rate(30.0, 30.0), 0.0);
    }

    #[test]
    fn thrust_hits_table_values_and_blends() -> Result<(), crate::f16::TableError> {
        let d = F16Data::embedded()?;
        assert_eq!(thrust(&d, 0.0, 0.0, 0.0), 1060.0);
        assert_eq!(thrust(&d, 50.0, 10_000.0, 0.2), 9150.0);
        assert_eq!(thrust(&d, 100.0, 20_000.0, 0.4), 12250.0);
        assert!((thrust(&d, 25.0, 0.0, 0.0) - (1060.0 + 12680.0) / 2.0).abs() < 1e-9);
        assert!((thrust(&d, 75.0, 0.0, 0.0) - (12680.0 + 20000.0) / 2.0).abs() < 1e-9);
        Ok(())
    }
}
