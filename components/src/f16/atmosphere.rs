//! The book's standard atmosphere (Stevens & Lewis, 2nd ed., Appendix A, routine `ADC`).
//!
//! Why this simple model rather than the full 1976 US Standard Atmosphere: the published trims
//! and linear models of the book were computed with it, and reproducing them is the model's
//! acceptance test. Temperature lapses linearly (`T = 519 (1 − 0.703e-5 h)` °R) up to 35,000 ft
//! and is constant (390 °R) above; density is `ρ = 2.377e-3 (1 − 0.703e-5 h)^4.14` slug/ft³ at
//! every altitude (the book does not switch to the isothermal exponential above the tropopause,
//! and neither do we). Valid for `h` well below 142,000 ft, where the lapse factor reaches zero.

/// Sea-level density, slug/ft³.
pub const RHO0_SLUG_FT3: f64 = 2.377e-3;

/// Air data at one speed and altitude (book routine `ADC`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirData {
    /// Density ρ, slug/ft³.
    pub density_slug_ft3: f64,
    /// Temperature, °R.
    pub temperature_r: f64,
    /// Mach number.
    pub mach: f64,
    /// Dynamic pressure `½ ρ V²`, lbf/ft².
    pub qbar_psf: f64,
    /// Static pressure `1715 ρ T`, lbf/ft².
    pub static_pressure_psf: f64,
}

/// The book's `ADC(VT, ALT)`: density, temperature, Mach and dynamic pressure at true airspeed
/// `vt_ft_s` and altitude `altitude_ft`.
#[must_use]
pub fn air_data(vt_ft_s: f64, altitude_ft: f64) -> AirData {
    let tfac = 1.0 - 0.703e-5 * altitude_ft;
    let temperature_r = if altitude_ft >= 35_000.0 {
        390.0
    } else {
        519.0 * tfac
    };
    let density_slug_ft3 = RHO0_SLUG_FT3 * tfac.powf(4.14);
    AirData {
        density_slug_ft3,
        temperature_r,
        mach: vt_ft_s / (1.4 * 1716.3 * temperature_r).sqrt(),
        qbar_psf: 0.5 * density_slug_ft3 * vt_ft_s * vt_ft_s,
        static_pressure_psf: 1715.0 * density_slug_ft3 * temperature_r,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sea_level_and_tropopause() {
        let a = air_data(502.0, 0.0);
        assert!((a.density_slug_ft3 - 2.377e-3).abs() < 1e-15);
        assert!((a.mach - 502.0 / (1.4f64 * 1716.3 * 519.0).sqrt()).abs() < 1e-15);
        assert!((a.qbar_psf - 0.5 * 2.377e-3 * 502.0 * 502.0).abs() < 1e-9);
        // Sea-level speed of sound ≈ 1116 ft/s, static pressure ≈ 2116 psf.
        assert!((a.vt_sound() - 1116.0).abs() < 1.0);
        assert!((a.static_pressure_psf - 2116.0).abs() < 2.0);
        let hi = air_data(900.0, 40_000.0);
        assert_eq!(hi.temperature_r, 390.0);
        assert!(hi.density_slug_ft3 < 0.3 * 2.377e-3 && hi.density_slug_ft3 > 0.2 * 2.377e-3);
    }

    impl AirData {
        fn vt_sound(&self) -> f64 {
            (1.4 * 1716.3 * self.temperature_r).sqrt()
        }
    }
}
