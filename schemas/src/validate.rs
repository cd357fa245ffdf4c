//! Validation every consumer applies to every sample before using it.
use crate::samples::*;
use crate::{health, NodeRole, Topic, MAX_ABS_VALUE, MAX_LINKS, MAX_STATES, MAX_SURFACES};

/// Why a sample was rejected.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// The header's schema id or version is not this type's.
    #[error("{topic}: schema {found_id} v{found_version} where {expected_id} v{expected_version} was expected")]
    WrongSchema {
        /// Topic of the expected type.
        topic: Topic,
        /// Schema id found.
        found_id: u16,
        /// Version found.
        found_version: u16,
        /// Schema id expected.
        expected_id: u16,
        /// Version expected.
        expected_version: u16,
    },
    /// The header names no known node.
    #[error("{topic}: unknown source node id {id}")]
    UnknownSource {
        /// Topic of the sample.
        topic: Topic,
        /// The id found.
        id: u16,
    },
    /// A length field exceeds its array's capacity.
    #[error("{topic}.{field}: length {len} exceeds capacity {capacity}")]
    LengthOverCapacity {
        /// Topic of the sample.
        topic: Topic,
        /// The field.
        field: &'static str,
        /// The length found.
        len: u32,
        /// The capacity.
        capacity: usize,
    },
    /// A value is NaN or infinite.
    #[error("{topic}.{field}[{index}] is not finite")]
    NonFinite {
        /// Topic of the sample.
        topic: Topic,
        /// The field.
        field: &'static str,
        /// Index within the field.
        index: usize,
    },
    /// A value is outside its range.
    #[error("{topic}.{field}[{index}] = {value} is out of range")]
    OutOfRange {
        /// Topic of the sample.
        topic: Topic,
        /// The field.
        field: &'static str,
        /// Index within the field.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// Validation of one sample: finite, in range, lengths within capacity, a known header.
pub trait Validate {
    /// Checks the sample; the first problem found is returned.
    fn validate(&self) -> Result<(), SampleError>;
}

fn check_header<S: Sample>(s: &S) -> Result<(), SampleError> {
    let h = s.header();
    if h.schema_id != S::TOPIC as u16 || h.schema_version != S::VERSION {
        return Err(SampleError::WrongSchema {
            topic: S::TOPIC,
            found_id: h.schema_id,
            found_version: h.schema_version,
            expected_id: S::TOPIC as u16,
            expected_version: S::VERSION,
        });
    }
    if NodeRole::from_id(h.source).is_none() {
        return Err(SampleError::UnknownSource {
            topic: S::TOPIC,
            id: h.source,
        });
    }
    Ok(())
}

fn check_len(
    topic: Topic,
    field: &'static str,
    len: u32,
    capacity: usize,
) -> Result<usize, SampleError> {
    if len as usize > capacity {
        return Err(SampleError::LengthOverCapacity {
            topic,
            field,
            len,
            capacity,
        });
    }
    Ok(len as usize)
}

fn check_values(topic: Topic, field: &'static str, values: &[f64]) -> Result<(), SampleError> {
    for (index, &value) in values.iter().enumerate() {
        if !value.is_finite() {
            return Err(SampleError::NonFinite {
                topic,
                field,
                index,
            });
        }
        if value.abs() > MAX_ABS_VALUE {
            return Err(SampleError::OutOfRange {
                topic,
                field,
                index,
                value,
            });
        }
    }
    Ok(())
}

impl Validate for Tick {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        let n = check_len(Topic::Tick, "links", self.link_count, MAX_LINKS)?;
        for (index, l) in self.links[..n].iter().enumerate() {
            if Topic::from_id(l.topic).is_none() || NodeRole::from_id(l.consumer).is_none() {
                return Err(SampleError::OutOfRange {
                    topic: Topic::Tick,
                    field: "links",
                    index,
                    value: f64::from(l.topic),
                });
            }
            if l.status > crate::link_status::MAX {
                return Err(SampleError::OutOfRange {
                    topic: Topic::Tick,
                    field: "links.status",
                    index,
                    value: f64::from(l.status),
                });
            }
        }
        if self.backup_law >> crate::NODE_ROLES.len() != 0 {
            return Err(SampleError::OutOfRange {
                topic: Topic::Tick,
                field: "backup_law",
                index: 0,
                value: f64::from(self.backup_law),
            });
        }
        for (index, f) in self.part_faults.iter().enumerate() {
            if f.kind > crate::part_fault::MAX || !f.value.is_finite() {
                return Err(SampleError::OutOfRange {
                    topic: Topic::Tick,
                    field: "part_faults",
                    index,
                    value: f64::from(f.kind),
                });
            }
        }
        for role in crate::NODE_ROLES {
            let code = self.corruption(role);
            if code > crate::corruption::MAX {
                return Err(SampleError::OutOfRange {
                    topic: Topic::Tick,
                    field: "corrupt",
                    index: role as usize,
                    value: f64::from(code),
                });
            }
        }
        if self.dt_ns == 0 {
            return Err(SampleError::OutOfRange {
                topic: Topic::Tick,
                field: "dt_ns",
                index: 0,
                value: 0.0,
            });
        }
        Ok(())
    }
}

impl Validate for Sensors {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        let n = check_len(Topic::Sensors, "y", self.len, MAX_STATES)?;
        check_values(Topic::Sensors, "y", &self.y[..n])
    }
}

impl Validate for Estimate {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        let t = Topic::Estimate;
        let n = check_len(t, "x", self.len, MAX_STATES)?;
        check_values(t, "x", &self.x[..n])?;
        let np = check_len(t, "params", self.param_len, crate::MAX_PARAMS)?;
        check_values(t, "params", &self.params[..np])?;
        check_values(t, "param_variance", &self.param_variance[..np])?;
        check_values(t, "excitation", &[self.excitation])?;
        for (index, &value) in self.param_variance[..np]
            .iter()
            .chain([&self.excitation])
            .enumerate()
        {
            if value < 0.0 {
                let field = if index < np {
                    "param_variance"
                } else {
                    "excitation"
                };
                return Err(SampleError::OutOfRange {
                    topic: t,
                    field,
                    index,
                    value,
                });
            }
        }
        Ok(())
    }
}

impl Validate for ActuatorCommand {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        let n = check_len(Topic::ActuatorCommand, "u_c", self.len, MAX_SURFACES)?;
        check_values(Topic::ActuatorCommand, "u_c", &self.u_c[..n])
    }
}

impl Validate for SurfacePositions {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        let n = check_len(Topic::SurfacePositions, "u", self.len, MAX_SURFACES)?;
        check_values(Topic::SurfacePositions, "u", &self.u[..n])?;
        check_values(Topic::SurfacePositions, "rate", &self.rate[..n])?;
        check_values(Topic::SurfacePositions, "effective", &self.effective[..n])
    }
}

impl Validate for ControllerTelemetry {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        let t = Topic::ControllerTelemetry;
        let n = check_len(t, "x_m", self.len, MAX_STATES)?;
        let nr = check_len(t, "r", self.r_len, MAX_SURFACES)?;
        check_values(t, "x_m", &self.x_m[..n])?;
        check_values(t, "e", &self.e[..n])?;
        check_values(t, "r", &self.r[..nr])?;
        check_values(t, "theta_norm", &[self.theta_norm, self.u_ad_norm])
    }
}

impl Validate for Heartbeat {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        if self.state > health::MAX {
            return Err(SampleError::OutOfRange {
                topic: Topic::Heartbeat,
                field: "state",
                index: 0,
                value: f64::from(self.state),
            });
        }
        Ok(())
    }
}

impl Validate for Event {
    fn validate(&self) -> Result<(), SampleError> {
        check_header(self)?;
        if !self.value.is_finite() {
            return Err(SampleError::NonFinite {
                topic: Topic::Event,
                field: "value",
                index: 0,
            });
        }
        if core::str::from_utf8(&self.text).is_err() {
            return Err(SampleError::OutOfRange {
                topic: Topic::Event,
                field: "text",
                index: 0,
                value: 0.0,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flags;

    fn stamped<S: Sample>(mut s: S) -> S {
        let h = s.header_mut();
        h.schema_id = S::TOPIC as u16;
        h.schema_version = S::VERSION;
        h.source = NodeRole::Plant as u16;
        h.flags = flags::VALID;
        s
    }

    /// Every rule, on one sample type each: a valid sample passes and each defect is named.
    fn check<S: Sample + Validate>(
        good: S,
        defect: impl Fn(&mut S),
        expected: impl Fn(&SampleError) -> bool,
    ) {
        let good = stamped(good);
        assert_eq!(good.validate(), Ok(()));
        let mut bad = good;
        defect(&mut bad);
        let err = bad.validate().unwrap_err();
        assert!(expected(&err), "unexpected error {err}");
    }

    #[test]
    fn sensors_reject_non_finite_and_out_of_range() {
        let mut s = Sensors::default();
        s.set(&[1.0, 2.0]).unwrap();
        check(
            s,
            |s| s.y[1] = f64::NAN,
            |e| matches!(e, SampleError::NonFinite { index: 1, .. }),
        );
        check(
            s,
            |s| s.y[0] = f64::INFINITY,
            |e| matches!(e, SampleError::NonFinite { index: 0, .. }),
        );
        check(
            s,
            |s| s.y[0] = 2.0 * MAX_ABS_VALUE,
            |e| matches!(e, SampleError::OutOfRange { .. }),
        );
        check(
            s,
            |s| s.len = 99,
            |e| matches!(e, SampleError::LengthOverCapacity { len: 99, .. }),
        );
        // Values past the length are not looked at.
        let mut tail = stamped(s);
        tail.y[5] = 7.0;
        assert_eq!(tail.validate(), Ok(()));
    }

    #[test]
    fn estimate_parameters_are_validated() {
        let mut e = Estimate::default();
        e.set(&[0.1]).unwrap();
        e.set_params(&[0.1], &[2.0]).unwrap();
        check(
            e,
            |e| e.params[0] = f64::NAN,
            |e| {
                matches!(
                    e,
                    SampleError::NonFinite {
                        field: "params",
                        ..
                    }
                )
            },
        );
        check(
            e,
            |e| e.param_variance[0] = -1.0,
            |e| {
                matches!(
                    e,
                    SampleError::OutOfRange {
                        field: "param_variance",
                        ..
                    }
                )
            },
        );
        check(
            e,
            |e| e.excitation = -1.0,
            |e| {
                matches!(
                    e,
                    SampleError::OutOfRange {
                        field: "excitation",
                        ..
                    }
                )
            },
        );
        check(
            e,
            |e| e.param_len = 9,
            |e| {
                matches!(
                    e,
                    SampleError::LengthOverCapacity {
                        field: "params",
                        ..
                    }
                )
            },
        );
        assert!(e.set_params(&[1.0; 9], &[0.0; 9]).is_err());
    }

    #[test]
    fn headers_must_match_the_type() {
        let s = Estimate::default();
        check(
            s,
            |s| s.header.schema_id = Topic::Sensors as u16,
            |e| matches!(e, SampleError::WrongSchema { .. }),
        );
        check(
            s,
            |s| s.header.schema_version = 9,
            |e| matches!(e, SampleError::WrongSchema { .. }),
        );
        check(
            s,
            |s| s.header.source = 42,
            |e| matches!(e, SampleError::UnknownSource { .. }),
        );
    }

    #[test]
    fn every_sample_type_is_validated() {
        let mut c = ActuatorCommand::default();
        c.set(&[0.5]).unwrap();
        check(
            c,
            |c| c.u_c[0] = f64::NEG_INFINITY,
            |e| matches!(e, SampleError::NonFinite { .. }),
        );
        let mut p = SurfacePositions::default();
        p.set(&[0.1], &[0.0]).unwrap();
        check(
            p,
            |p| p.rate[0] = f64::NAN,
            |e| matches!(e, SampleError::NonFinite { field: "rate", .. }),
        );
        let mut t = ControllerTelemetry {
            len: 1,
            r_len: 1,
            ..Default::default()
        };
        t.x_m[0] = 1.0;
        check(
            t,
            |t| t.theta_norm = f64::NAN,
            |e| matches!(e, SampleError::NonFinite { .. }),
        );
        check(
            t,
            |t| t.r_len = 9,
            |e| matches!(e, SampleError::LengthOverCapacity { field: "r", .. }),
        );
        let h = Heartbeat::default();
        check(
            h,
            |h| h.state = 17,
            |e| matches!(e, SampleError::OutOfRange { field: "state", .. }),
        );
        let ev = Event::new(0, 1, 1.0, "x");
        check(
            ev,
            |e| e.value = f64::NAN,
            |e| matches!(e, SampleError::NonFinite { .. }),
        );
        check(
            ev,
            |e| e.text[0] = 0xff,
            |e| matches!(e, SampleError::OutOfRange { field: "text", .. }),
        );
        let tick = Tick {
            dt_ns: 1_000_000,
            link_count: 1,
            ..Default::default()
        };
        let mut tick = tick;
        tick.links[0].topic = Topic::Sensors as u16;
        tick.links[0].consumer = NodeRole::Estimator as u16;
        check(
            tick,
            |t| t.link_count = 1000,
            |e| matches!(e, SampleError::LengthOverCapacity { .. }),
        );
        check(
            tick,
            |t| t.links[0].topic = 77,
            |e| matches!(e, SampleError::OutOfRange { field: "links", .. }),
        );
        check(
            tick,
            |t| t.dt_ns = 0,
            |e| matches!(e, SampleError::OutOfRange { field: "dt_ns", .. }),
        );
    }
}
