//! What an operator can inject into a running group (`aeroloop inject RUN TARGET FAULT`), and the
//! form the request takes on the run's command channel: the words of the command line, parsed in
//! one place for the command and for the scheduler that records and carries out the request.
//!
//! Why here, beside `[[fault]]`: an injected corruption is the scenario's `corrupt` fault given
//! from outside, with the same [`Corruption`] kinds; the command line and the scheduler must read
//! them alike. On the channel a request is an event whose text is `WORD TARGET` (`stop
//! controller`, `cut actuator_command:actuator`, `corrupt:nan controller`) and whose value is the
//! duration in seconds (0: none) — the event's text is too short to carry both.
use super::Corruption;
use aeroloop_schemas::{part_fault, NodeRole, Topic, NODE_ROLES};
use std::time::Duration;

/// A fault an operator can inject.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Injection {
    /// SIGKILL: the process dies at once, without a word.
    Kill,
    /// SIGTERM: the process is asked to stop.
    Term,
    /// SIGSTOP — the process hangs — then, after the duration if one is given, SIGCONT.
    Stop(Option<Duration>),
    /// SIGCONT: a stopped process goes on.
    Cont,
    /// A link (`TOPIC:CONSUMER`) releases nothing for the duration: the consumer holds.
    Cut(Duration),
    /// Every data sample the node publishes is damaged, for the duration (else to the end of the
    /// run): the scheduler's ticks tell the node's shell, as a `corrupt` fault would.
    Corrupt(Corruption, Option<Duration>),
    /// Every step of the node takes this many µs longer (busy, on the CPU), for the duration
    /// (else to the end of the run): the scheduler's ticks tell the node's shell, as a `slow`
    /// fault would.
    Slow(u32, Option<Duration>),
    /// A sensor of the plant or a surface of the actuator fails for the duration (else to the
    /// end of the run): the scheduler's ticks tell the node that owns it, as the scenario's
    /// sensor faults and surface failures would.
    Part(PartInjection, Option<Duration>),
}

/// A sensor's or surface's fault: a [`part_fault`] code and its parameter (`bias=0.02`,
/// `loss=0.3`, `hard_over=max` is +1 and `min` −1; 0 for `stuck` and `jam`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PartInjection {
    /// The [`part_fault`] code.
    pub kind: u16,
    /// Its parameter.
    pub value: f64,
}

impl PartInjection {
    /// Whether it is a sensor's fault (else a surface's).
    #[must_use]
    pub fn is_sensor(&self) -> bool {
        part_fault::is_sensor(self.kind)
    }

    /// Its word: `stuck`, `bias=0.02`, `noise=10`, `jam`, `loss=0.3`, `hard_over=max`.
    fn word(&self) -> String {
        let name = part_fault::name(self.kind);
        match self.kind {
            part_fault::STUCK | part_fault::JAM => name.to_string(),
            part_fault::HARD_OVER if self.value > 0.0 => format!("{name}=max"),
            part_fault::HARD_OVER => format!("{name}=min"),
            _ => format!("{name}={}", self.value),
        }
    }

    /// The fault of a word ([`PartInjection::word`]), or why not.
    fn parse(word: &str) -> Option<Result<Self, String>> {
        let (name, value) = match word.split_once('=') {
            Some((n, v)) => (n, Some(v)),
            None => (word, None),
        };
        let kind = part_fault::from_name(name)?;
        let bad = |why: &str| Some(Err(format!("`{word}`: {why}")));
        let number = value.map(|v| v.parse::<f64>().ok().filter(|x| x.is_finite()));
        let value = match (kind, value, number) {
            (part_fault::STUCK | part_fault::JAM, None, _) => 0.0,
            (part_fault::STUCK | part_fault::JAM, Some(_), _) => {
                return bad(&format!("{name} takes no value"))
            }
            (part_fault::HARD_OVER, Some("max"), _) => 1.0,
            (part_fault::HARD_OVER, Some("min"), _) => -1.0,
            (part_fault::HARD_OVER, ..) => return bad("a hard-over goes to max or min"),
            (_, None, _) => return bad(&format!("{name} needs a value, {name}=NUMBER")),
            (_, Some(_), None | Some(None)) => return bad("the value is not a finite number"),
            (part_fault::NOISE, _, Some(Some(k))) if k < 0.0 => {
                return bad("the noise factor must be at least 0")
            }
            (part_fault::LOSS, _, Some(Some(k))) if !(0.0..=1.0).contains(&k) => {
                return bad("the remaining effectiveness must be in [0, 1]")
            }
            (_, _, Some(Some(v))) => v,
        };
        Some(Ok(PartInjection { kind, value }))
    }
}

impl Injection {
    /// The request's word ([`Injection::request`]): the fault without its duration.
    fn word(&self) -> String {
        match self {
            Injection::Kill => "kill".into(),
            Injection::Term => "term".into(),
            Injection::Stop(_) => "stop".into(),
            Injection::Cont => "cont".into(),
            Injection::Cut(_) => "cut".into(),
            Injection::Corrupt(how, _) => format!("corrupt:{}", how.name()),
            Injection::Slow(us, _) => format!("slow:{us}us"),
            Injection::Part(p, _) => p.word(),
        }
    }

    /// Its duration, if it has one.
    #[must_use]
    pub fn duration(&self) -> Option<Duration> {
        match *self {
            Injection::Stop(d)
            | Injection::Corrupt(_, d)
            | Injection::Slow(_, d)
            | Injection::Part(_, d) => d,
            Injection::Cut(d) => Some(d),
            Injection::Kill | Injection::Term | Injection::Cont => None,
        }
    }

    /// The request told to the scheduler for this fault into `target`: its text (`WORD TARGET`)
    /// and its value (the duration, s; 0 for none).
    #[must_use]
    pub fn request(&self, target: Target) -> (String, f64) {
        (
            format!("{} {target}", self.word()),
            self.duration().map_or(0.0, |d| d.as_secs_f64()),
        )
    }

    /// The fault and its target of a request's text and value ([`Injection::request`]).
    pub fn from_request(text: &str, seconds: f64) -> Result<(Injection, Target), String> {
        let (word, target) = text
            .split_once(' ')
            .ok_or_else(|| format!("`{text}` is not WORD TARGET"))?;
        let target: Target = target.parse()?;
        let duration = (seconds.is_finite() && seconds > 0.0 && seconds < MAX_SECONDS)
            .then(|| Duration::from_nanos((seconds * 1e9).round() as u64));
        let fault = match (word, duration) {
            ("kill", _) => Injection::Kill,
            ("term", _) => Injection::Term,
            ("stop", d) => Injection::Stop(d),
            ("cont", _) => Injection::Cont,
            ("cut", Some(d)) => Injection::Cut(d),
            ("cut", None) => {
                return Err(format!("`{text}`: a cut needs a duration, got {seconds}"))
            }
            (w, d) => {
                if let Some(p) = PartInjection::parse(w) {
                    return Ok((
                        Injection::Part(p.map_err(|e| format!("`{text}`: {e}"))?, d),
                        target,
                    ));
                }
                let corrupt = w.strip_prefix("corrupt:").and_then(Corruption::from_name);
                let slow = w
                    .strip_prefix("slow:")
                    .and_then(|c| c.strip_suffix("us"))
                    .and_then(|us| us.parse::<u32>().ok())
                    .filter(|us| *us <= MAX_SLOW_US)
                    .filter(|us| *us > 0);
                match (corrupt, slow) {
                    (Some(how), _) => Injection::Corrupt(how, d),
                    (_, Some(us)) => Injection::Slow(us, d),
                    _ => return Err(format!("`{text}`: unknown fault `{w}`")),
                }
            }
        };
        Ok((fault, target))
    }
}

/// The longest duration a fault takes, s (a day).
const MAX_SECONDS: f64 = 86_400.0;

impl std::fmt::Display for Injection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.word())?;
        match self.duration() {
            Some(d) => write!(f, ":{}ms", d.as_millis()),
            None => Ok(()),
        }
    }
}

/// Why a fault's text is not one.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum InjectionParseError {
    /// Not a fault this command knows.
    #[error("unknown fault `{0}`: expected kill, term, stop, stop:DURATION (e.g. stop:300ms, stop:1.5s), cont, corrupt:HOW[:DURATION] (HOW: nan, infinity, out_of_range, stale_seq, wrong_schema, wrong_frame), slow:COMPUTE[:DURATION] (e.g. slow:15ms:300ms), for a link cut:DURATION, for a sensor stuck, bias=VALUE or noise=FACTOR, for a surface jam, loss=FACTOR or hard_over=max|min (each [:DURATION])")]
    Unknown(String),
    /// A sensor's or surface's fault with a value that is not one.
    #[error("fault {0}")]
    Part(String),
    /// `slow:` with a compute time that is not one.
    #[error("fault `{text}`: `{compute}` is not an extra compute time per step (a number followed by us or ms, ≥ 1 µs and ≤ {MAX_SLOW_US} µs)")]
    Compute {
        /// The whole fault.
        text: String,
        /// The compute part.
        compute: String,
    },
    /// A duration that is not one.
    #[error("fault `{text}`: `{duration}` is not a duration (a number followed by ms or s, > 0, under a day)")]
    Duration {
        /// The whole fault.
        text: String,
        /// The duration part.
        duration: String,
    },
}

/// The most extra compute per step a `slow:` injection takes, µs (what a tick carries).
const MAX_SLOW_US: u32 = 10_000_000;

/// Seconds of `d` (`300ms`, `1.5s`, `500us`), if it is a number with a unit.
fn seconds_of(d: &str) -> Option<f64> {
    let (number, scale) = if let Some(us) = d.strip_suffix("us") {
        (us, 1e-6)
    } else if let Some(ms) = d.strip_suffix("ms") {
        (ms, 1e-3)
    } else if let Some(s) = d.strip_suffix('s') {
        (s, 1.0)
    } else {
        return None;
    };
    number.trim().parse::<f64>().ok().map(|n| n * scale)
}

/// `d` of a fault's text (`300ms`, `1.5s`).
fn parse_duration(text: &str, d: &str) -> Result<Duration, InjectionParseError> {
    match seconds_of(d) {
        Some(s) if s.is_finite() && s > 0.0 && s < MAX_SECONDS => Ok(Duration::from_secs_f64(s)),
        _ => Err(InjectionParseError::Duration {
            text: text.to_string(),
            duration: d.to_string(),
        }),
    }
}

/// `c` of a `slow:` fault's text (`500us`, `15ms`), µs.
fn parse_compute(text: &str, c: &str) -> Result<u32, InjectionParseError> {
    let us = seconds_of(c).map(|s| (s * 1e6).round());
    match us {
        Some(us) if us >= 1.0 && us <= f64::from(MAX_SLOW_US) => Ok(us as u32),
        _ => Err(InjectionParseError::Compute {
            text: text.to_string(),
            compute: c.to_string(),
        }),
    }
}

impl std::str::FromStr for Injection {
    type Err = InjectionParseError;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "kill" => return Ok(Injection::Kill),
            "term" => return Ok(Injection::Term),
            "stop" => return Ok(Injection::Stop(None)),
            "cont" => return Ok(Injection::Cont),
            _ => {}
        }
        if let Some(d) = text.strip_prefix("stop:") {
            return Ok(Injection::Stop(Some(parse_duration(text, d)?)));
        }
        if let Some(d) = text.strip_prefix("cut:") {
            return Ok(Injection::Cut(parse_duration(text, d)?));
        }
        if let Some(rest) = text.strip_prefix("slow:") {
            let (compute, d) = rest.split_once(':').unwrap_or((rest, ""));
            let us = parse_compute(text, compute)?;
            let d = if rest.contains(':') {
                Some(parse_duration(text, d)?)
            } else {
                None
            };
            return Ok(Injection::Slow(us, d));
        }
        {
            let (word, d) = text.split_once(':').unwrap_or((text, ""));
            if let Some(p) = PartInjection::parse(word) {
                let p = p.map_err(InjectionParseError::Part)?;
                let d = if text.contains(':') {
                    Some(parse_duration(text, d)?)
                } else {
                    None
                };
                return Ok(Injection::Part(p, d));
            }
        }
        if let Some(rest) = text.strip_prefix("corrupt:") {
            let (how, d) = rest.split_once(':').unwrap_or((rest, ""));
            let how = Corruption::from_name(how)
                .ok_or_else(|| InjectionParseError::Unknown(text.to_string()))?;
            let d = if d.is_empty() && !rest.contains(':') {
                None
            } else {
                Some(parse_duration(text, d)?)
            };
            return Ok(Injection::Corrupt(how, d));
        }
        Err(InjectionParseError::Unknown(text.to_string()))
    }
}

/// Whom a fault is injected into: a node of the group, its launcher, or a link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// `aeroloop node <role> ...`.
    Node(NodeRole),
    /// `aeroloop run ...`, the launcher.
    Launcher,
    /// A link, `TOPIC:CONSUMER` (a topic as one consumer sees it).
    Link(Topic, NodeRole),
    /// A sensor of the plant, `sensor:NAME` (its name in `[sensors] sensors`).
    Sensor(PartName),
    /// A surface of the actuator, `surface:NAME` (its name in `[actuator] surfaces`).
    Surface(PartName),
}

/// A sensor's or surface's name as a target names it: at most [`PartName::CAPACITY`] bytes,
/// kept in place so that a [`Target`] stays a plain value.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct PartName {
    bytes: [u8; PartName::CAPACITY],
    len: u8,
}

impl PartName {
    /// The longest name, bytes.
    pub const CAPACITY: usize = 40;

    /// `name`, if it is not empty, fits and has no space (a request's words are split at one).
    pub fn new(name: &str) -> Result<Self, String> {
        if name.is_empty() || name.len() > Self::CAPACITY || name.contains(char::is_whitespace) {
            return Err(format!(
                "`{name}` is not a sensor's or surface's name (1 to {} bytes, no spaces)",
                Self::CAPACITY
            ));
        }
        let mut bytes = [0; Self::CAPACITY];
        bytes[..name.len()].copy_from_slice(name.as_bytes());
        Ok(PartName {
            bytes,
            len: name.len() as u8,
        })
    }

    /// The name.
    #[must_use]
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..usize::from(self.len)]).unwrap_or("")
    }
}

impl std::fmt::Debug for PartName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl std::str::FromStr for Target {
    type Err = String;

    fn from_str(text: &str) -> Result<Self, Self::Err> {
        if text == "launcher" {
            return Ok(Target::Launcher);
        }
        if let Some(name) = text.strip_prefix("sensor:") {
            return PartName::new(name).map(Target::Sensor);
        }
        if let Some(name) = text.strip_prefix("surface:") {
            return PartName::new(name).map(Target::Surface);
        }
        if let Some((topic, consumer)) = text.split_once(':') {
            let t = Topic::ALL.into_iter().find(|t| t.name() == topic);
            let c = NodeRole::from_name(consumer);
            return match (t, c) {
                (Some(t), Some(c)) => Ok(Target::Link(t, c)),
                (None, _) => Err(format!("link `{text}`: unknown topic `{topic}`")),
                (_, None) => Err(format!("link `{text}`: unknown consumer `{consumer}`")),
            };
        }
        NodeRole::from_name(text).map(Target::Node).ok_or_else(|| {
            format!(
                "unknown node `{text}`: expected launcher, {}",
                NODE_ROLES
                    .iter()
                    .map(|r| r.name())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
    }
}

impl std::fmt::Display for Target {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Target::Node(r) => write!(f, "{r}"),
            Target::Launcher => f.write_str("launcher"),
            Target::Link(t, c) => write!(f, "{}:{}", t.name(), c.name()),
            Target::Sensor(n) => write!(f, "sensor:{}", n.as_str()),
            Target::Surface(n) => write!(f, "surface:{}", n.as_str()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_parse_and_bad_ones_are_named() {
        assert_eq!("kill".parse(), Ok(Injection::Kill));
        assert_eq!("stop".parse(), Ok(Injection::Stop(None)));
        assert_eq!(
            "stop:300ms".parse(),
            Ok(Injection::Stop(Some(Duration::from_millis(300))))
        );
        assert_eq!(
            "stop:1.5s".parse(),
            Ok(Injection::Stop(Some(Duration::from_millis(1500))))
        );
        for bad in [
            "stop:",
            "stop:-1s",
            "stop:abc",
            "stop:5",
            "stop:0ms",
            "corrupt:nan:",
            "corrupt:nan:5",
        ] {
            let e = bad.parse::<Injection>().unwrap_err();
            assert!(
                matches!(e, InjectionParseError::Duration { .. }),
                "{bad}: {e}"
            );
        }
        for bad in ["explode", "corrupt:", "corrupt:garbage:1s", "corrupt"] {
            let e = bad.parse::<Injection>().unwrap_err();
            assert!(
                e.to_string().contains(&format!("unknown fault `{bad}`")),
                "{e}"
            );
        }
        assert_eq!(
            "corrupt:wrong_schema:250ms".parse(),
            Ok(Injection::Corrupt(
                Corruption::WrongSchema,
                Some(Duration::from_millis(250))
            ))
        );
        assert_eq!(
            "corrupt:nan".parse(),
            Ok(Injection::Corrupt(Corruption::Nan, None))
        );
        assert_eq!(
            "slow:15ms:300ms".parse(),
            Ok(Injection::Slow(15_000, Some(Duration::from_millis(300))))
        );
        assert_eq!("slow:500us".parse(), Ok(Injection::Slow(500, None)));
        for bad in ["slow:0us", "slow:11s", "slow:fast", "slow:5"] {
            let e = bad.parse::<Injection>().unwrap_err();
            assert!(
                matches!(e, InjectionParseError::Compute { .. }),
                "{bad}: {e}"
            );
        }
        assert!(matches!(
            "slow:5ms:later".parse::<Injection>(),
            Err(InjectionParseError::Duration { .. })
        ));
        assert_eq!("launcher".parse(), Ok(Target::Launcher));
        assert_eq!("controller".parse(), Ok(Target::Node(NodeRole::Controller)));
        assert!("pilot"
            .parse::<Target>()
            .unwrap_err()
            .contains("unknown node `pilot`"));
        // A link, as `aeroloop margin --link` names it, and its cut.
        assert_eq!(
            "actuator_command:actuator".parse(),
            Ok(Target::Link(Topic::ActuatorCommand, NodeRole::Actuator))
        );
        assert_eq!(
            "cut:200ms".parse(),
            Ok(Injection::Cut(Duration::from_millis(200)))
        );
        assert!(matches!(
            "cut:-2s".parse::<Injection>(),
            Err(InjectionParseError::Duration { .. })
        ));
        let t = Target::Link(Topic::Sensors, NodeRole::Estimator);
        assert_eq!(t.to_string(), "sensors:estimator");
        // A sensor and a surface by name; the topics whose names begin alike stay links.
        assert_eq!(
            "sensor:q".parse::<Target>().map(|t| t.to_string()),
            Ok("sensor:q".into())
        );
        assert!(matches!("surface:elevator".parse(), Ok(Target::Surface(_))));
        assert!(matches!(
            "surface_positions:estimator".parse(),
            Ok(Target::Link(Topic::SurfacePositions, NodeRole::Estimator))
        ));
        assert!("sensor:"
            .parse::<Target>()
            .unwrap_err()
            .contains("not a sensor's or surface's name"));
        assert_eq!(
            "bias=0.02:2s".parse(),
            Ok(Injection::Part(
                PartInjection {
                    kind: part_fault::BIAS,
                    value: 0.02
                },
                Some(Duration::from_secs(2))
            ))
        );
        assert_eq!(
            "hard_over=min".parse(),
            Ok(Injection::Part(
                PartInjection {
                    kind: part_fault::HARD_OVER,
                    value: -1.0
                },
                None
            ))
        );
        for (bad, why) in [
            ("bias", "bias needs a value"),
            ("bias=x", "not a finite number"),
            ("bias=inf", "not a finite number"),
            ("noise=-1", "at least 0"),
            ("loss=1.5", "in [0, 1]"),
            ("hard_over=up", "max or min"),
            ("stuck=1", "takes no value"),
        ] {
            let e = bad.parse::<Injection>().unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains(why), "{bad}: {e}");
        }
        assert!(matches!(
            "jam:soon".parse::<Injection>(),
            Err(InjectionParseError::Duration { .. })
        ));
    }

    #[test]
    fn every_fault_travels_to_the_scheduler_and_back_as_it_was() {
        let node = Target::Node(NodeRole::Controller);
        let link = Target::Link(Topic::SurfacePositions, NodeRole::Estimator);
        let ms = Duration::from_millis;
        let mut cases = vec![
            (Injection::Kill, node),
            (Injection::Term, node),
            (Injection::Stop(None), node),
            (Injection::Stop(Some(ms(300))), node),
            (Injection::Cont, Target::Launcher),
            (Injection::Cut(ms(200)), link),
        ];
        cases.push((Injection::Slow(15_000, Some(ms(300))), node));
        cases.push((
            Injection::Slow(MAX_SLOW_US, None),
            Target::Node(NodeRole::Actuator),
        ));
        for how in Corruption::ALL {
            cases.push((Injection::Corrupt(how, Some(ms(250))), node));
            cases.push((
                Injection::Corrupt(how, None),
                Target::Node(NodeRole::Estimator),
            ));
        }
        let elevator = Target::Surface(PartName::new("elevator_right").expect("a name"));
        let q = Target::Sensor(PartName::new("q").expect("a name"));
        for (kind, value, target) in [
            (part_fault::STUCK, 0.0, q),
            (part_fault::BIAS, -0.0125, q),
            (part_fault::NOISE, 10.0, q),
            (part_fault::JAM, 0.0, elevator),
            (part_fault::LOSS, 0.3, elevator),
            (part_fault::HARD_OVER, 1.0, elevator),
            (part_fault::HARD_OVER, -1.0, elevator),
        ] {
            let p = PartInjection { kind, value };
            cases.push((Injection::Part(p, Some(ms(400))), target));
            cases.push((Injection::Part(p, None), target));
        }
        for (fault, target) in cases {
            let (text, seconds) = fault.request(target);
            // The request's text fits an event's (it would be cut, and misread, otherwise).
            assert!(
                text.len() <= aeroloop_schemas::EVENT_TEXT_LEN,
                "{text}: {} bytes",
                text.len()
            );
            assert_eq!(
                Injection::from_request(&text, seconds),
                Ok((fault, target)),
                "{text} {seconds}"
            );
            // And the command line's form of it parses back to it too.
            assert_eq!(fault.to_string().parse(), Ok(fault), "{fault}");
        }
        assert_eq!(
            Injection::from_request("cut sensors:estimator", 0.0),
            Err("`cut sensors:estimator`: a cut needs a duration, got 0".into())
        );
        assert!(Injection::from_request("melt controller", 1.0)
            .unwrap_err()
            .contains("unknown fault `melt`"));
        assert!(Injection::from_request("kill", 0.0)
            .unwrap_err()
            .contains("not WORD TARGET"));
    }
}
