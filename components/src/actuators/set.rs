//! A set of surfaces between a controller's virtual controls and a plant's effective controls.
//!
//! Why two matrices rather than one "mixer": the controller allocates virtual controls to real
//! surfaces (`allocation`), but the plant's tables know only the effective controls, so the real
//! positions must be mapped back (`effect`). With a healthy set `effect · allocation = I` and the
//! surfaces are invisible; a failed surface breaks that identity, which is exactly the `[B]`-matrix
//! change the adaptive laws must absorb.
use super::config::SurfaceSetConfig;
use super::surface::{InjectedSurfaceFault, Surface, SurfaceOutput};
use super::ActuatorStepError;
use crate::config::{into_result, InvalidConfig};
use aeroloop_schemas::MAX_SURFACES;

/// The set at the end of a frame: every surface and the plant's effective controls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfaceSetOutput {
    surfaces: [SurfaceOutput; MAX_SURFACES],
    commands: [f64; MAX_SURFACES],
    effective: [f64; MAX_SURFACES],
    n_surfaces: usize,
    n_effective: usize,
}

impl SurfaceSetOutput {
    /// Every surface, in config order.
    #[must_use]
    pub fn surfaces(&self) -> &[SurfaceOutput] {
        &self.surfaces[..self.n_surfaces]
    }

    /// The surface commands after allocation (before any limit), deg.
    #[must_use]
    pub fn commands(&self) -> &[f64] {
        &self.commands[..self.n_surfaces]
    }

    /// The effective controls, in `effective_controls` order:
    /// `δ_eff[k] = Σ_i effect[k][i] · effective_i`.
    #[must_use]
    pub fn effective(&self) -> &[f64] {
        &self.effective[..self.n_effective]
    }
}

/// Named surfaces driven through an allocation matrix, mapped back to effective controls.
///
/// Call contract:
/// - [`SurfaceSet::new`]`(config, dt)` runs [`SurfaceSetConfig::validate_for_period`] and builds
///   every [`Surface`] for the frame period `dt` (the only allocation).
/// - [`SurfaceSet::step`]`(t, dt, v)` reads one value per virtual control, commands
///   `u_c = allocation · v`, steps every surface over `[t, t + dt]` (see [`Surface`]'s contract)
///   and returns the surfaces and `δ_eff = effect · diag(k) · u` at `t + dt`.
///   [`SurfaceSet::step_surfaces`] takes the surface commands directly (no allocation matrix).
///   Neither allocates or reads a clock; a refused frame leaves every surface unchanged.
/// - [`SurfaceSet::reset`] resets every surface.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceSet {
    surfaces: [Option<Surface>; MAX_SURFACES],
    allocation: [[f64; MAX_SURFACES]; MAX_SURFACES],
    effect: [[f64; MAX_SURFACES]; MAX_SURFACES],
    n_surfaces: usize,
    n_virtual: usize,
    n_effective: usize,
    names: Vec<String>,
    period: f64,
}

impl SurfaceSet {
    /// The set of `config` for frame period `dt`, or every problem of the config.
    ///
    /// # Errors
    /// [`InvalidConfig`] naming each bad key (`surfaces[1].rate_limit_deg_s`,
    /// `failures[0].surface`, `surfaces[0].model.delay_s`, `allocation[2]`, `dt`...).
    pub fn new(config: &SurfaceSetConfig, dt: f64) -> Result<Self, InvalidConfig> {
        into_result(config.validate_for_period(dt))?;
        let mut surfaces: [Option<Surface>; MAX_SURFACES] = Default::default();
        for (slot, s) in surfaces.iter_mut().zip(&config.surfaces) {
            let mine = config.failures.iter().filter(|f| f.surface == s.name);
            *slot = Some(Surface::build(s, mine, dt)?);
        }
        let mut allocation = [[0.0; MAX_SURFACES]; MAX_SURFACES];
        for (row, src) in allocation.iter_mut().zip(&config.allocation) {
            row[..src.len()].copy_from_slice(src);
        }
        let mut effect = [[0.0; MAX_SURFACES]; MAX_SURFACES];
        for (row, src) in effect.iter_mut().zip(&config.effect) {
            row[..src.len()].copy_from_slice(src);
        }
        Ok(SurfaceSet {
            surfaces,
            allocation,
            effect,
            n_surfaces: config.surfaces.len(),
            n_virtual: config.virtual_controls.len(),
            n_effective: config.effective_controls.len(),
            names: config.surfaces.iter().map(|s| s.name.clone()).collect(),
            period: dt,
        })
    }

    /// Surface names, in config order.
    #[must_use]
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// The index of surface `name`.
    #[must_use]
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// The frame period the set was built for, s.
    #[must_use]
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Number of surfaces.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n_surfaces
    }

    /// Always false: a set has at least one surface.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.n_surfaces == 0
    }

    /// Surface `i`, if it exists.
    #[must_use]
    pub fn surface(&self, i: usize) -> Option<&Surface> {
        self.surfaces.get(i).and_then(Option::as_ref)
    }

    /// Puts surface `i` under `fault` from its next frame on ([`Surface::set_injected`];
    /// `None` lifts it). Returns whether there is a surface `i`. No allocation.
    pub fn set_injected(&mut self, i: usize, fault: Option<InjectedSurfaceFault>) -> bool {
        match self.surfaces.get_mut(i).and_then(Option::as_mut) {
            Some(s) => {
                s.set_injected(fault);
                true
            }
            None => false,
        }
    }

    /// Resets every surface.
    pub fn reset(&mut self) {
        for s in self.surfaces.iter_mut().flatten() {
            s.reset();
        }
    }

    /// Allocates the virtual controls `v` and steps every surface over `[t, t + dt]`.
    ///
    /// # Errors
    /// [`ActuatorStepError::LengthMismatch`] when `v.len()` is not the number of virtual controls,
    /// and the errors of [`SurfaceSet::step_surfaces`].
    pub fn step(
        &mut self,
        t: f64,
        dt: f64,
        v: &[f64],
    ) -> Result<SurfaceSetOutput, ActuatorStepError> {
        if v.len() != self.n_virtual {
            return Err(ActuatorStepError::LengthMismatch {
                expected: self.n_virtual,
                got: v.len(),
            });
        }
        let mut u_c = [0.0; MAX_SURFACES];
        for (u, row) in u_c.iter_mut().zip(&self.allocation).take(self.n_surfaces) {
            *u = row.iter().zip(v).map(|(a, x)| a * x).sum();
        }
        self.step_surfaces(t, dt, &u_c[..self.n_surfaces])
    }

    /// Steps every surface over `[t, t + dt]` with the surface commands `u_c` (deg).
    ///
    /// # Errors
    /// [`ActuatorStepError`]: `u_c.len()` not the number of surfaces, a non-finite command (the
    /// first one's index), non-finite `t`, or `dt` not the construction period.
    pub fn step_surfaces(
        &mut self,
        t: f64,
        dt: f64,
        u_c: &[f64],
    ) -> Result<SurfaceSetOutput, ActuatorStepError> {
        if u_c.len() != self.n_surfaces {
            return Err(ActuatorStepError::LengthMismatch {
                expected: self.n_surfaces,
                got: u_c.len(),
            });
        }
        if let Some((i, &value)) = u_c.iter().enumerate().find(|(_, u)| !u.is_finite()) {
            return Err(ActuatorStepError::NonFiniteCommand { surface: i, value });
        }
        if let Some(s) = self.surfaces[0].as_ref() {
            s.check_frame(t, dt)?;
        }
        let idle = SurfaceOutput {
            position: 0.0,
            rate: 0.0,
            effectiveness: 1.0,
            effective: 0.0,
            position_saturated: false,
            rate_saturated: false,
            failure: None,
        };
        let mut out = SurfaceSetOutput {
            surfaces: [idle; MAX_SURFACES],
            commands: [0.0; MAX_SURFACES],
            effective: [0.0; MAX_SURFACES],
            n_surfaces: self.n_surfaces,
            n_effective: self.n_effective,
        };
        out.commands[..self.n_surfaces].copy_from_slice(u_c);
        for ((slot, s), &u) in out
            .surfaces
            .iter_mut()
            .zip(self.surfaces.iter_mut().flatten())
            .zip(u_c)
        {
            *slot = s.advance(t, u);
        }
        for (e, row) in out
            .effective
            .iter_mut()
            .zip(&self.effect)
            .take(self.n_effective)
        {
            *e = row
                .iter()
                .zip(&out.surfaces[..self.n_surfaces])
                .map(|(k, s)| k * s.effective)
                .sum();
        }
        Ok(out)
    }
}
