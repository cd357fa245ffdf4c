//! A topic's value columns, named as the scenario names its signals.
//!
//! Every tool that shows a sample's values — the CSV and MCAP exports, `log plot`, the topic
//! tools — asks this module what they are called and reads them through it, so one signal has
//! one name everywhere: the name the log's header gives it ([`SignalNames`], written by the
//! launcher from the scenario: `phi_rad`, `q_rad_s`, `elevator_left`), prefixed by the array it
//! sits in where a topic holds the same signal twice (`x_m_q_rad_s`, `e_q_rad_s`,
//! `rate_elevator_left`, `effective_elevator_left`). An entry the header does not name keeps its array-and-index name
//! (`y3`, `x_m0`), which is also every name of a log written without a scenario.
use aeroloop_schemas::record::{Record, Signal, SignalNames};
use aeroloop_schemas::{NodeRole, Topic};

/// Array widths of one topic in a log: the largest lengths seen.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Widths {
    /// `len` of the topic's main arrays.
    pub len: usize,
    /// `r_len` for controller telemetry, `param_len` for estimates.
    pub r_len: usize,
}

/// The widths of every logged topic, indexed by [`topic_index`].
pub type TopicWidths = [Widths; Topic::ALL.len()];

/// Index of `topic` in [`Topic::ALL`].
#[must_use]
pub fn topic_index(topic: Topic) -> usize {
    Topic::ALL.iter().position(|t| *t == topic).unwrap_or(0)
}

/// A sample source's name as the tools show it (`plant`; `#7` for an id that is no node).
#[must_use]
pub(super) fn source_name(id: u16) -> String {
    NodeRole::from_id(id).map_or_else(|| format!("#{id}"), |r| r.name().to_string())
}

/// Widens `widths` to hold `record`'s arrays.
pub fn widen(widths: &mut TopicWidths, record: &Record) {
    let Some(t) = record.topic() else { return };
    let w = &mut widths[topic_index(t)];
    let (len, r_len) = match record {
        Record::Sensors(s) => (s.values().len(), 0),
        Record::Estimate(s) => (s.values().len(), s.parameters().len()),
        Record::ActuatorCommand(s) => (s.values().len(), 0),
        Record::SurfacePositions(s) => (s.values().len(), 0),
        Record::ControllerTelemetry(s) => (
            (s.len as usize).min(s.e.len()),
            (s.r_len as usize).min(s.r.len()),
        ),
        _ => (0, 0),
    };
    w.len = w.len.max(len);
    w.r_len = w.r_len.max(r_len);
}

/// The fields every exported sample has besides its value columns: a value column never takes
/// one of these names.
pub const RESERVED: [&str; 14] = [
    "topic",
    "source",
    "frame",
    "seq",
    "sample_time_s",
    "flags",
    "publish_ns",
    "receive_ns",
    "exec_ns",
    "links",
    "link_status",
    "link_delay_ticks",
    "orders",
    "text",
];

/// One value column.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    /// Its name (unique in its topic).
    pub name: String,
    /// Its unit, empty if none is known.
    pub unit: String,
    /// Whether its values are integers (counts, flags).
    pub integer: bool,
}

/// One cell of a value column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell {
    /// Past the sample's own array length.
    Empty,
    /// A count or a flag word.
    Int(u64),
    /// A value.
    Num(f64),
}

impl Cell {
    /// The cell as a number, if it holds one.
    #[must_use]
    pub fn value(self) -> Option<f64> {
        match self {
            Cell::Empty => None,
            Cell::Int(i) => Some(i as f64),
            Cell::Num(x) => Some(x),
        }
    }
}

struct Columns {
    out: Vec<Column>,
}

impl Columns {
    fn scalar(&mut self, name: &str, unit: &str, integer: bool) {
        self.out.push(Column {
            name: name.to_string(),
            unit: unit.to_string(),
            integer,
        });
    }

    /// `n` entries of an array: by the header's `signals` where it names them (with `prefix`
    /// before the name, if any), else `generic` and the index.
    fn array(&mut self, signals: &[Signal], prefix: &str, generic: &str, n: usize) {
        for i in 0..n {
            let (name, unit) = match signals.get(i) {
                Some(s) if !s.name.is_empty() => (format!("{prefix}{}", s.name), s.unit.clone()),
                _ => (format!("{generic}{i}"), String::new()),
            };
            self.out.push(Column {
                name,
                unit,
                integer: false,
            });
        }
    }

    /// The columns, a repeated name made unique by its position (`name#3`): a scenario's two
    /// sensors of one source, say, or a sensor named like a common field (`frame`, `source`),
    /// which would otherwise hide it in a CSV header or a JSON message.
    fn finish(mut self) -> Vec<Column> {
        for i in 0..self.out.len() {
            let name = &self.out[i].name;
            if RESERVED.contains(&name.as_str()) || self.out[..i].iter().any(|c| &c.name == name) {
                self.out[i].name = format!("{name}#{i}");
            }
        }
        self.out
    }
}

/// The numeric value columns of `topic`, in order, for arrays of widths `w` and signals named
/// by `names`. The tick's link tables and orders and an event's text are not among them (they
/// are text: the exports add them).
#[must_use]
pub fn value_columns(topic: Topic, w: Widths, names: &SignalNames) -> Vec<Column> {
    let mut c = Columns { out: Vec::new() };
    match topic {
        Topic::Tick => {
            for n in [
                "dt_ns",
                "run_mask",
                "tick_flags",
                "link_count",
                "due_ns",
                "skipped",
            ] {
                c.scalar(n, if n.ends_with("_ns") { "ns" } else { "" }, true);
            }
        }
        Topic::Sensors => c.array(&names.sensors, "", "y", w.len),
        Topic::Estimate => {
            c.scalar("excitation", "", false);
            c.scalar("estimate_flags", "", true);
            c.array(&names.estimate, "", "x", w.len);
            c.array(&names.parameters, "", "param", w.r_len);
            c.array(&names.parameters, "variance_", "param_variance", w.r_len);
        }
        Topic::ActuatorCommand => c.array(&names.commands, "", "u_c", w.len),
        Topic::SurfacePositions => {
            c.scalar("saturated", "", true);
            c.array(&names.surfaces, "", "u", w.len);
            let rates: Vec<Signal> = names.surfaces.iter().map(rate_of).collect();
            c.array(&rates, "rate_", "rate", w.len);
            // What the airframe feels of each surface: effectiveness · position.
            c.array(&names.surfaces, "effective_", "effective", w.len);
        }
        Topic::ControllerTelemetry => {
            c.scalar("theta_norm", "", false);
            c.scalar("u_ad_norm", "", false);
            c.scalar("adaptation_on", "", true);
            c.array(&names.tracked, "x_m_", "x_m", w.len);
            c.array(&names.tracked, "e_", "e", w.len);
            c.array(&names.references, "r_", "r", w.r_len);
        }
        Topic::Heartbeat => {
            for n in [
                "state",
                "frame_done",
                "steps",
                "rejected_inputs",
                "held_inputs",
                "overruns",
                "frames_skipped",
                "late_inputs",
            ] {
                c.scalar(n, "", true);
            }
        }
        Topic::Event => {
            c.scalar("severity", "", true);
            c.scalar("code", "", true);
            c.scalar("value", "", false);
        }
        Topic::CoreState => {}
    }
    c.finish()
}

/// A surface's rate: its position's unit per second.
fn rate_of(s: &Signal) -> Signal {
    Signal {
        name: s.name.clone(),
        unit: if s.unit.is_empty() {
            String::new()
        } else {
            format!("{}/s", s.unit)
        },
    }
}

/// Pushes `record`'s cells, in the order of [`value_columns`] for widths `w`, onto `out`.
pub fn value_cells(record: &Record, w: Widths, out: &mut Vec<Cell>) {
    fn array(out: &mut Vec<Cell>, values: &[f64], n: usize) {
        out.extend((0..n).map(|i| values.get(i).map_or(Cell::Empty, |v| Cell::Num(*v))));
    }
    match record {
        Record::Tick(t) => out.extend(
            [
                t.dt_ns,
                u64::from(t.run_mask),
                u64::from(t.tick_flags),
                u64::from(t.link_count),
                t.due_ns,
                t.skipped,
            ]
            .map(Cell::Int),
        ),
        Record::Sensors(s) => array(out, s.values(), w.len),
        Record::Estimate(s) => {
            let np = s.parameters().len();
            out.push(Cell::Num(s.excitation));
            out.push(Cell::Int(u64::from(s.estimate_flags)));
            array(out, s.values(), w.len);
            array(out, s.parameters(), w.r_len);
            array(out, &s.param_variance[..np], w.r_len);
        }
        Record::ActuatorCommand(s) => array(out, s.values(), w.len),
        Record::SurfacePositions(s) => {
            let n = s.values().len();
            out.push(Cell::Int(u64::from(s.saturated)));
            array(out, s.values(), w.len);
            array(out, &s.rate[..n], w.len);
            array(out, s.effective_values(), w.len);
        }
        Record::ControllerTelemetry(s) => {
            let n = (s.len as usize).min(s.e.len());
            let nr = (s.r_len as usize).min(s.r.len());
            out.push(Cell::Num(s.theta_norm));
            out.push(Cell::Num(s.u_ad_norm));
            out.push(Cell::Int(u64::from(s.adaptation_on)));
            array(out, &s.x_m[..n], w.len);
            array(out, &s.e[..n], w.len);
            array(out, &s.r[..nr], w.r_len);
        }
        Record::Heartbeat(b) => out.extend(
            [
                u64::from(b.state),
                b.frame_done,
                b.steps,
                b.rejected_inputs,
                b.held_inputs,
                b.overruns,
                b.frames_skipped,
                b.late_inputs,
            ]
            .map(Cell::Int),
        ),
        Record::Event(e) => {
            out.push(Cell::Int(u64::from(e.severity)));
            out.push(Cell::Int(u64::from(e.code)));
            out.push(Cell::Num(e.value));
        }
        Record::WallClock(_) => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeroloop_schemas::{ControllerTelemetry, NodeRole, Sample, Sensors};

    fn names() -> SignalNames {
        SignalNames {
            sensors: vec![Signal::named("phi_rad"), Signal::named("q_rad_s")],
            tracked: vec![Signal::named("q_rad_s")],
            references: vec![Signal::named("q_rad_s")],
            ..SignalNames::default()
        }
    }

    #[test]
    fn named_entries_take_the_scenarios_names_and_the_rest_keep_their_index() {
        let w = Widths { len: 3, r_len: 1 };
        let cols = value_columns(Topic::Sensors, w, &names());
        let got: Vec<(&str, &str)> = cols
            .iter()
            .map(|c| (c.name.as_str(), c.unit.as_str()))
            .collect();
        assert_eq!(got, [("phi_rad", "rad"), ("q_rad_s", "rad/s"), ("y2", "")]);
        let tel: Vec<String> = value_columns(Topic::ControllerTelemetry, w, &names())
            .into_iter()
            .map(|c| c.name)
            .collect();
        assert_eq!(
            tel,
            [
                "theta_norm",
                "u_ad_norm",
                "adaptation_on",
                "x_m_q_rad_s",
                "x_m1",
                "x_m2",
                "e_q_rad_s",
                "e1",
                "e2",
                "r_q_rad_s"
            ]
        );
    }

    #[test]
    fn a_repeated_name_is_made_unique_by_its_place() {
        let dup = SignalNames {
            sensors: vec![Signal::named("q"), Signal::named("q")],
            ..SignalNames::default()
        };
        let cols = value_columns(Topic::Sensors, Widths { len: 2, r_len: 0 }, &dup);
        assert_eq!(cols[0].name, "q");
        assert_eq!(cols[1].name, "q#1");
        let clash = SignalNames {
            sensors: vec![Signal::named("frame"), Signal::named("source")],
            ..SignalNames::default()
        };
        let cols = value_columns(Topic::Sensors, Widths { len: 2, r_len: 0 }, &clash);
        assert_eq!(
            (cols[0].name.as_str(), cols[1].name.as_str()),
            ("frame#0", "source#1")
        );
    }

    #[test]
    fn cells_line_up_with_their_columns() {
        let mut s = Sensors::blank(NodeRole::Plant);
        s.set(&[0.5, -1.0]).expect("fits");
        let w = Widths { len: 3, r_len: 0 };
        let mut cells = Vec::new();
        value_cells(&Record::Sensors(s), w, &mut cells);
        assert_eq!(cells, [Cell::Num(0.5), Cell::Num(-1.0), Cell::Empty]);
        assert_eq!(
            cells.len(),
            value_columns(Topic::Sensors, w, &names()).len()
        );
        let mut t = ControllerTelemetry::blank(NodeRole::Controller);
        t.len = 1;
        t.r_len = 1;
        t.x_m[0] = 2.0;
        t.e[0] = 0.25;
        t.r[0] = 3.0;
        t.adaptation_on = 1;
        let w = Widths { len: 1, r_len: 1 };
        cells.clear();
        value_cells(&Record::ControllerTelemetry(t), w, &mut cells);
        let cols = value_columns(Topic::ControllerTelemetry, w, &names());
        let at = |name: &str| {
            let i = cols.iter().position(|c| c.name == name).expect(name);
            cells[i].value()
        };
        assert_eq!(
            (
                at("x_m_q_rad_s"),
                at("e_q_rad_s"),
                at("r_q_rad_s"),
                at("adaptation_on")
            ),
            (Some(2.0), Some(0.25), Some(3.0), Some(1.0))
        );
    }
}
