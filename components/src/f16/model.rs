//! The nonlinear six-degree-of-freedom F-16 (Stevens & Lewis, 2nd ed., ch. 2 and Appendix A,
//! subroutine `F`).
//!
//! Why the book's flat-Earth, body-axis force/moment equations written in (Vt, α, β) rather than
//! (u, v, w) or quaternions: the published trims, linear models and the studies' experiments are
//! stated in these variables, and the Euler-angle singularity at θ = ±90° lies outside every
//! manoeuvre the studies fly. The equations are transcribed term by term from the book's
//! subroutine so that a reviewer can check them against it.
use super::atmosphere::air_data;
use super::engine::{power_rate, throttle_gearing, thrust};
use super::tables::F16Data;
use super::{F16Config, F16Damage, F16Error};
use crate::config::InvalidConfig;

/// Number of states.
pub const N_STATES: usize = 13;
/// Number of controls.
pub const N_CONTROLS: usize = 4;

/// Index of true airspeed Vt, ft/s.
pub const VT: usize = 0;
/// Index of angle of attack α, rad.
pub const ALPHA: usize = 1;
/// Index of sideslip β, rad.
pub const BETA: usize = 2;
/// Index of roll angle φ, rad.
pub const PHI: usize = 3;
/// Index of pitch angle θ, rad.
pub const THETA: usize = 4;
/// Index of heading ψ, rad.
pub const PSI: usize = 5;
/// Index of roll rate p, rad/s.
pub const P: usize = 6;
/// Index of pitch rate q, rad/s.
pub const Q: usize = 7;
/// Index of yaw rate r, rad/s.
pub const R: usize = 8;
/// Index of north position, ft.
pub const NORTH: usize = 9;
/// Index of east position, ft.
pub const EAST: usize = 10;
/// Index of altitude, ft.
pub const ALTITUDE: usize = 11;
/// Index of engine power, percent (0–100).
pub const POWER: usize = 12;

/// Index of throttle, 0..1.
pub const THROTTLE: usize = 0;
/// Index of elevator, deg.
pub const ELEVATOR: usize = 1;
/// Index of aileron, deg.
pub const AILERON: usize = 2;
/// Index of rudder, deg.
pub const RUDDER: usize = 3;

/// State names, in index order (for printing and reports).
pub const STATE_NAMES: [&str; N_STATES] = [
    "vt_ft_s",
    "alpha_rad",
    "beta_rad",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "north_ft",
    "east_ft",
    "altitude_ft",
    "power_pct",
];
/// Control names, in index order.
pub const CONTROL_NAMES: [&str; N_CONTROLS] =
    ["throttle", "elevator_deg", "aileron_deg", "rudder_deg"];

const RTOD: f64 = 57.29578;

/// Quantities computed along with the derivatives (book subroutine `F`'s outputs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F16Outputs {
    /// Mach number.
    pub mach: f64,
    /// Dynamic pressure, lbf/ft².
    pub qbar_psf: f64,
    /// Thrust, lbf.
    pub thrust_lbf: f64,
    /// Normal acceleration `−a_z/g` (positive up), g.
    pub normal_accel_g: f64,
    /// Lateral acceleration `a_y/g`, g.
    pub lateral_accel_g: f64,
}

/// The nonlinear F-16 plant: `ẋ = f(x, u)`.
///
/// Call contract: [`F16::new`] parses the embedded tables and validates the config (refusing a
/// bad one); [`F16::derivatives`] and [`F16::rk4_step`] are pure functions of their arguments —
/// time enters only as the step `dt` — and never allocate. Controls are not clamped here: surface
/// limits belong to the actuator models (the trim checks them). States: `[Vt, α, β, φ, θ, ψ, p,
/// q, r, north, east, altitude, power]` (ft, rad, rad/s, percent); controls `[throttle (0..1),
/// elevator, aileron, rudder (deg)]`.
#[derive(Debug, Clone)]
pub struct F16 {
    data: F16Data,
    xcg: f64,
    damage: F16Damage,
    /// The roll inertia flown (the book's times the damage's factor), slug·ft².
    jxx: f64,
    mass: f64,
    gam: f64,
    xpq: f64,
    xqr: f64,
    zpq: f64,
    ypr: f64,
}

impl F16 {
    /// The model on the embedded Stevens & Lewis tables.
    ///
    /// # Errors
    /// [`F16Error::Config`] when `config` is invalid, [`F16Error::Tables`] if the embedded table
    /// file does not parse (guarded by tests).
    pub fn new(config: &F16Config) -> Result<Self, F16Error> {
        let data = F16Data::embedded()?;
        Ok(Self::with_data(data, config)?)
    }

    /// The model on already-parsed tables.
    ///
    /// # Errors
    /// [`InvalidConfig`] when `config` is invalid.
    pub fn with_data(data: F16Data, config: &F16Config) -> Result<Self, InvalidConfig> {
        crate::config::into_result(config.validate())?;
        Ok(Self::built(data, config.xcg, F16Damage::default()))
    }

    /// The same aircraft damaged (study 001's wing loss as far as the model expresses it,
    /// [`F16Damage`]): the moment increments added to the coefficients, the mass and roll inertia
    /// scaled and the inertia combinations of the moment equations recomputed.
    ///
    /// # Errors
    /// [`InvalidConfig`] when `damage` is invalid.
    pub fn with_damage(self, damage: &F16Damage) -> Result<Self, InvalidConfig> {
        crate::config::into_result(damage.validate())?;
        Ok(Self::built(self.data, self.xcg, *damage))
    }

    fn built(data: F16Data, xcg: f64, damage: F16Damage) -> Self {
        let c = &data.constants;
        let jxx = c.jxx_slugft2 * damage.roll_inertia_factor;
        let (jyy, jzz, jxz) = (c.jyy_slugft2, c.jzz_slugft2, c.jxz_slugft2);
        F16 {
            mass: c.weight_lbf * damage.mass_factor / c.g_ft_s2,
            gam: jxx * jzz - jxz * jxz,
            xpq: jxz * (jxx - jyy + jzz),
            xqr: jzz * (jzz - jyy) + jxz * jxz,
            zpq: (jxx - jyy) * jxx + jxz * jxz,
            ypr: jzz - jxx,
            xcg,
            damage,
            jxx,
            data,
        }
    }

    /// The damage flown (none: [`F16Damage::default`]).
    #[must_use]
    pub fn damage(&self) -> &F16Damage {
        &self.damage
    }

    /// The centre-of-gravity position, fraction of the mean aerodynamic chord.
    #[must_use]
    pub fn xcg(&self) -> f64 {
        self.xcg
    }

    /// The tables and constants.
    #[must_use]
    pub fn data(&self) -> &F16Data {
        &self.data
    }

    /// The state derivative `ẋ = f(x, u)` (book subroutine `F`). No allocation.
    #[must_use]
    pub fn derivatives(&self, x: &[f64; N_STATES], u: &[f64; N_CONTROLS]) -> [f64; N_STATES] {
        self.evaluate(x, u).0
    }

    /// The outputs at `(x, u)`: Mach, dynamic pressure, thrust, accelerations.
    #[must_use]
    pub fn outputs(&self, x: &[f64; N_STATES], u: &[f64; N_CONTROLS]) -> F16Outputs {
        self.evaluate(x, u).1
    }

    /// One classical fourth-order Runge–Kutta step of length `dt` (s) with `u` held. No allocation.
    #[must_use]
    pub fn rk4_step(&self, dt: f64, x: &[f64; N_STATES], u: &[f64; N_CONTROLS]) -> [f64; N_STATES] {
        let add = |a: &[f64; N_STATES], k: &[f64; N_STATES], h: f64| {
            let mut out = *a;
            for (o, k) in out.iter_mut().zip(k) {
                *o += h * k;
            }
            out
        };
        let k1 = self.derivatives(x, u);
        let k2 = self.derivatives(&add(x, &k1, 0.5 * dt), u);
        let k3 = self.derivatives(&add(x, &k2, 0.5 * dt), u);
        let k4 = self.derivatives(&add(x, &k3, dt), u);
        let mut out = *x;
        for i in 0..N_STATES {
            out[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        out
    }

    fn evaluate(
        &self,
        x: &[f64; N_STATES],
        u: &[f64; N_CONTROLS],
    ) -> ([f64; N_STATES], F16Outputs) {
        let d = &self.data;
        let c = &d.constants;
        let (s, b, cbar) = (c.wing_area_ft2, c.span_ft, c.chord_ft);
        let (gd, hx) = (c.g_ft_s2, c.engine_angular_momentum_slugft2_per_s);
        let (axx, ayy, azz, axz) = (self.jxx, c.jyy_slugft2, c.jzz_slugft2, c.jxz_slugft2);
        let (thtl, el, ail, rdr) = (u[THROTTLE], u[ELEVATOR], u[AILERON], u[RUDDER]);

        let vt = x[VT];
        let alpha = x[ALPHA] * RTOD;
        let beta = x[BETA] * RTOD;
        let (phi, theta, psi) = (x[PHI], x[THETA], x[PSI]);
        let (p, q, r) = (x[P], x[Q], x[R]);
        let (alt, pow) = (x[ALTITUDE], x[POWER]);

        // Air data and engine.
        let air = air_data(vt, alt);
        let mut xd = [0.0; N_STATES];
        xd[POWER] = power_rate(pow, throttle_gearing(thtl));
        let t = thrust(d, pow, alt, air.mach);

        // Look-up tables and component build-up.
        let mut cxt = d.cx(alpha, el);
        let mut cyt = d.cy(beta, ail, rdr);
        let mut czt = d.cz(alpha, beta, el);
        let dail = ail / 20.0;
        let drdr = rdr / 30.0;
        let mut clt = d.cl(alpha, beta)
            + d.dlda(alpha, beta) * dail
            + d.dldr(alpha, beta) * drdr
            + self.damage.rolling_moment;
        let mut cmt = d.cm(alpha, el);
        let mut cnt = d.cn(alpha, beta)
            + d.dnda(alpha, beta) * dail
            + d.dndr(alpha, beta) * drdr
            + self.damage.yawing_moment;

        // Damping derivatives and the moment transfer to the actual CG.
        let tvt = 0.5 / vt;
        let b2v = b * tvt;
        let cq = cbar * q * tvt;
        let dmp = d.damping(alpha);
        cxt += cq * dmp.cxq;
        cyt += b2v * (dmp.cyr * r + dmp.cyp * p);
        czt += cq * dmp.czq;
        clt += b2v * (dmp.clr * r + dmp.clp * p);
        let dx = c.xcg_reference_mac - self.xcg;
        cmt += cq * dmp.cmq + czt * dx;
        cnt += b2v * (dmp.cnr * r + dmp.cnp * p) - cyt * dx * cbar / b;

        // Body velocities and trigonometry.
        let cbta = x[BETA].cos();
        let uu = vt * x[ALPHA].cos() * cbta;
        let v = vt * x[BETA].sin();
        let w = vt * x[ALPHA].sin() * cbta;
        let (sth, cth) = theta.sin_cos();
        let (sph, cph) = phi.sin_cos();
        let (spsi, cpsi) = psi.sin_cos();
        let qs = air.qbar_psf * s;
        let qsb = qs * b;
        let rmqs = qs / self.mass;
        let gcth = gd * cth;
        let qsph = q * sph;
        let ay = rmqs * cyt;
        let az = rmqs * czt;

        // Force equations.
        let udot = r * v - q * w - gd * sth + (qs * cxt + t) / self.mass;
        let vdot = p * w - r * uu + gcth * sph + ay;
        let wdot = q * uu - p * v + gcth * cph + az;
        let dum = uu * uu + w * w;
        xd[VT] = (uu * udot + v * vdot + w * wdot) / vt;
        xd[ALPHA] = (uu * wdot - w * udot) / dum;
        xd[BETA] = (vt * vdot - v * xd[VT]) * cbta / dum;

        // Kinematics.
        xd[PHI] = p + (sth / cth) * (qsph + r * cph);
        xd[THETA] = q * cph - r * sph;
        xd[PSI] = (qsph + r * cph) / cth;

        // Moments.
        let roll = qsb * clt;
        let pitch = qs * cbar * cmt;
        let yaw = qsb * cnt;
        let pq = p * q;
        let qr = q * r;
        let qhx = q * hx;
        xd[P] = (self.xpq * pq - self.xqr * qr + azz * roll + axz * (yaw + qhx)) / self.gam;
        xd[Q] = (self.ypr * p * r - axz * (p * p - r * r) + pitch - r * hx) / ayy;
        xd[R] = (self.zpq * pq - self.xpq * qr + axz * roll + axx * (yaw + qhx)) / self.gam;

        // Navigation.
        let t1 = sph * cpsi;
        let t2 = cph * sth;
        let t3 = sph * spsi;
        let s1 = cth * cpsi;
        let s2 = cth * spsi;
        let s3 = t1 * sth - cph * spsi;
        let s4 = t3 * sth + cph * cpsi;
        let s5 = sph * cth;
        let s6 = t2 * cpsi + t3;
        let s7 = t2 * spsi - t1;
        let s8 = cph * cth;
        xd[NORTH] = uu * s1 + v * s3 + w * s6;
        xd[EAST] = uu * s2 + v * s4 + w * s7;
        xd[ALTITUDE] = uu * sth - v * s5 - w * s8;

        let out = F16Outputs {
            mach: air.mach,
            qbar_psf: air.qbar_psf,
            thrust_lbf: t,
            normal_accel_g: -az / gd,
            lateral_accel_g: ay / gd,
        };
        (xd, out)
    }
}
