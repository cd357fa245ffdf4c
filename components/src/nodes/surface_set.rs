//! A surface set of actuator models ([`crate::actuators::SurfaceSet`]) as the actuator node.
use super::common::{node_event, CommandWatch, PartFaults};
use crate::actuators::{HardOverDirection, InjectedSurfaceFault, SurfaceSet, SurfaceSetConfig};
use crate::config::InvalidConfig;
use aeroloop_schemas::{
    event_code, part_fault, severity, FrameTime, Inputs, NodeRole, Outputs, PartFault, Sample,
    StepCore, SurfacePositions, MAX_SURFACES,
};

/// A surface set as the actuator node: virtual commands in, real surface deflections and rates
/// out, with position/rate saturation flags (bit i: surface i limited this frame).
///
/// Each surface publishes its position and rate (what an actuator position sensor measures) and,
/// apart, the deflection the plant sees, `effectiveness · position`: a loss of effectiveness (a
/// damaged surface that moves but produces less force) reaches every plant this way, whatever
/// its model; with effectiveness 1 the two are equal.
///
/// Contract: built for one frame period; the first step outputs the initial positions; every later
/// step advances `[t − dt, t]` with the command held from before (zero at first) — one period at a
/// time when `dt` is several (frames the node did not step; a `dt` that is not a whole number of
/// periods is refused, with an event, and nothing published) — outputs, then latches the command
/// released this frame. A command of the wrong length is not used (event).
#[derive(Debug, Clone)]
pub struct SurfaceSetNode {
    core: SurfaceSet,
    v: [f64; MAX_SURFACES],
    n_virtual: usize,
    started: bool,
    /// The safe state after a stale command (`command_timeout`), if configured.
    watch: Option<CommandWatch>,
    /// The surface faults injected from outside.
    part_faults: PartFaults,
}

impl SurfaceSetNode {
    /// A surface-set node stepping every `period_s`, or every problem of `config`.
    pub fn new(config: &SurfaceSetConfig, period_s: f64) -> Result<Self, InvalidConfig> {
        let core = SurfaceSet::new(config, period_s)?;
        Ok(SurfaceSetNode {
            core,
            v: [0.0; MAX_SURFACES],
            n_virtual: config.virtual_controls.len(),
            started: false,
            part_faults: PartFaults::new(false),
            watch: config.command_timeout.as_ref().map(|t| {
                CommandWatch::new(
                    t,
                    &[0.0; MAX_SURFACES][..config.virtual_controls.len().min(MAX_SURFACES)],
                )
            }),
        })
    }
}

impl StepCore for SurfaceSetNode {
    fn role(&self) -> NodeRole {
        NodeRole::Actuator
    }

    fn set_part_faults(&mut self, faults: &[PartFault]) {
        let core = &mut self.core;
        self.part_faults.update(faults, |i, f| {
            core.set_injected(
                i,
                f.map(|f| match f.kind {
                    part_fault::JAM => InjectedSurfaceFault::Jam,
                    part_fault::LOSS => InjectedSurfaceFault::Loss(f.value),
                    _ if f.value > 0.0 => InjectedSurfaceFault::HardOver(HardOverDirection::Max),
                    _ => InjectedSurfaceFault::HardOver(HardOverDirection::Min),
                }),
            );
        });
    }

    fn step(&mut self, time: &FrameTime, inputs: &Inputs, outputs: &mut Outputs) {
        self.part_faults
            .say(NodeRole::Actuator, self.core.names(), &mut outputs.events);
        let n = self.core.len();
        let mut u = [0.0; MAX_SURFACES];
        let mut rate = [0.0; MAX_SURFACES];
        let mut effective = [0.0; MAX_SURFACES];
        let mut saturated = 0u32;
        if self.started {
            // The surfaces move on through frames the node did not step (a real-time frame
            // skipped after an overrun): the time since the last step is a whole number of the
            // set's periods, each advanced in turn with the command held.
            let period = self.core.period();
            let periods = (time.dt / period).round();
            let whole = periods >= 1.0 && (time.dt - periods * period).abs() <= 1e-9 * time.dt;
            if !whole {
                outputs.events.push(node_event(
                    NodeRole::Actuator,
                    severity::ERROR,
                    event_code::INPUT_REJECTED,
                    time.dt,
                    "frame: not a whole number of periods",
                ));
                return;
            }
            let from = time.t - time.dt;
            for p in 0..periods as u64 {
                let t = from + p as f64 * period;
                match self.core.step(t, period, &self.v[..self.n_virtual]) {
                    Ok(out) => {
                        for (i, s) in out.surfaces().iter().enumerate() {
                            u[i] = s.position;
                            rate[i] = s.rate;
                            // What the plant sees: a loss of effectiveness scales the deflection.
                            effective[i] = s.effective;
                            if s.position_saturated || s.rate_saturated {
                                saturated |= 1 << i;
                            }
                        }
                    }
                    // Refused (a non-finite time): the surfaces stay where they were.
                    Err(_) => return,
                }
            }
        } else {
            self.started = true;
            for i in 0..n {
                if let Some(s) = self.core.surface(i) {
                    u[i] = s.position();
                    effective[i] = s.effectiveness_at(time.t) * s.position();
                }
            }
        }
        let command = match &mut self.watch {
            Some(w) => w.command(time, inputs.command.as_ref(), &mut outputs.events),
            None => inputs.command.as_ref().map(|c| c.values()),
        };
        if let Some(c) = command {
            if c.len() == self.n_virtual {
                self.v[..self.n_virtual].copy_from_slice(c);
            } else {
                outputs.events.push(node_event(
                    NodeRole::Actuator,
                    severity::WARNING,
                    event_code::INPUT_REJECTED,
                    c.len() as f64,
                    "command: wrong length",
                ));
            }
        }
        let mut s = SurfacePositions::blank(NodeRole::Actuator);
        if s.set_with_effective(&u[..n], &rate[..n], &effective[..n])
            .is_ok()
        {
            s.saturated = saturated;
            outputs.surfaces = Some(s);
        }
    }
}
