//! `aeroloop trim`: a trim of the Stevens & Lewis F-16 and its linearisation, for people (tables)
//! or machines (`--json`).
use aeroloop_components::f16::{
    linearise, trim, F16Config, LinearisationConfig, Manoeuvre, SecondOrderMode, Trim, TrimError,
    TrimRequest, TrimSolverConfig, F16,
};
use nalgebra::DMatrix;
use serde::Serialize;
use std::fmt::Write as _;

/// The flight condition asked for on the command line.
#[derive(Debug, Clone, Copy)]
pub struct TrimArgs {
    /// True airspeed, ft/s.
    pub speed_ft_s: f64,
    /// Altitude, ft.
    pub altitude_ft: f64,
    /// Centre of gravity, fraction of the mean aerodynamic chord.
    pub xcg: f64,
    /// Flight-path angle, deg.
    pub gamma_deg: f64,
    /// Coordinated turn at this turn rate, rad/s.
    pub turn_rate_rad_s: Option<f64>,
    /// Steady pull-up at this pitch rate, rad/s.
    pub pull_up_rad_s: Option<f64>,
    /// Relative central-difference step of the linearisation.
    pub step: f64,
}

/// Why no trim was printed.
#[derive(Debug, thiserror::Error)]
pub enum TrimCommandError {
    /// The request itself is invalid (out of the envelope, a bad CG, both a turn and a pull-up).
    #[error("{0}")]
    BadRequest(String),
    /// The request is valid but no admissible equilibrium exists (e.g. beyond maximum thrust).
    #[error("{0}")]
    NoTrim(TrimError),
}

#[derive(Debug, Serialize)]
struct Matrix {
    rows: Vec<&'static str>,
    columns: Vec<&'static str>,
    data: Vec<Vec<f64>>,
}

#[derive(Debug, Serialize)]
struct Mode {
    name: &'static str,
    eigenvalues: Vec<[f64; 2]>,
    natural_frequency_rad_s: Option<f64>,
    damping_ratio: Option<f64>,
    time_constant_s: Option<f64>,
}

/// Everything `aeroloop trim` reports.
#[derive(Debug, Serialize)]
pub struct TrimReport {
    request: TrimRequest,
    xcg: f64,
    state: Vec<(&'static str, f64)>,
    control: Vec<(&'static str, f64)>,
    residual: f64,
    iterations: usize,
    a: Matrix,
    b: Matrix,
    longitudinal_a: Matrix,
    longitudinal_b: Matrix,
    lateral_a: Matrix,
    lateral_b: Matrix,
    modes: Vec<Mode>,
}

fn names(indices: &[usize], all: &[&'static str]) -> Vec<&'static str> {
    indices.iter().map(|i| all[*i]).collect()
}

fn matrix(m: &DMatrix<f64>, rows: &[&'static str], columns: &[&'static str]) -> Matrix {
    Matrix {
        rows: rows.to_vec(),
        columns: columns.to_vec(),
        data: (0..m.nrows())
            .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
            .collect(),
    }
}

/// A second-order mode; ωn and ζ only when its roots are a complex pair (a real pair, such as the
/// statically unstable short period of an aft CG, has no meaningful damping ratio).
fn oscillatory(name: &'static str, m: &SecondOrderMode) -> Mode {
    let complex = m.eigenvalues.iter().all(|c| c.im != 0.0);
    Mode {
        name,
        eigenvalues: m.eigenvalues.iter().map(|c| [c.re, c.im]).collect(),
        natural_frequency_rad_s: complex.then(|| m.natural_frequency_rad_s()),
        damping_ratio: complex.then(|| m.damping_ratio()),
        time_constant_s: None,
    }
}

/// Trims and linearises the F-16 for `args`.
pub fn run(args: &TrimArgs) -> Result<TrimReport, TrimCommandError> {
    use aeroloop_components::f16::{
        CONTROL_NAMES, LATERAL_CONTROLS, LATERAL_STATES, LONGITUDINAL_CONTROLS,
        LONGITUDINAL_STATES, STATE_NAMES,
    };
    let (lon_s, lon_c) = (
        names(&LONGITUDINAL_STATES, &STATE_NAMES),
        names(&LONGITUDINAL_CONTROLS, &CONTROL_NAMES),
    );
    let (lat_s, lat_c) = (
        names(&LATERAL_STATES, &STATE_NAMES),
        names(&LATERAL_CONTROLS, &CONTROL_NAMES),
    );
    let model = F16::new(&F16Config { xcg: args.xcg })
        .map_err(|e| TrimCommandError::BadRequest(format!("--xcg: {e}")))?;
    let manoeuvre = match (args.turn_rate_rad_s, args.pull_up_rad_s) {
        (Some(_), Some(_)) => {
            return Err(TrimCommandError::BadRequest(
                "--turn-rate and --pull-up exclude each other".into(),
            ));
        }
        (Some(r), None) => Manoeuvre::CoordinatedTurn { turn_rate_rad_s: r },
        (None, Some(q)) => Manoeuvre::PullUp {
            pitch_rate_rad_s: q,
        },
        (None, None) => Manoeuvre::WingsLevel,
    };
    let request = TrimRequest::wings_level(args.speed_ft_s, args.altitude_ft)
        .flight_path(args.gamma_deg)
        .manoeuvre(manoeuvre);
    let t: Trim = match trim(&model, &request, &TrimSolverConfig::default()) {
        Ok(t) => t,
        Err(e @ (TrimError::OutOfEnvelope(_) | TrimError::Solver(_))) => {
            // Name the command-line option rather than the request's field.
            let mut msg = e.to_string();
            for (field, flag) in [
                ("`vt_ft_s`", "--speed"),
                ("`altitude_ft`", "--altitude"),
                ("`flight_path_deg`", "--gamma"),
                ("`manoeuvre.turn_rate_rad_s`", "--turn-rate"),
                ("`manoeuvre.pitch_rate_rad_s`", "--pull-up"),
            ] {
                msg = msg.replace(field, flag);
            }
            return Err(TrimCommandError::BadRequest(msg));
        }
        Err(e) => return Err(TrimCommandError::NoTrim(e)),
    };
    let lin = linearise(
        &model,
        &t.state,
        &t.control,
        &LinearisationConfig { step: args.step },
    )
    .map_err(|e| TrimCommandError::BadRequest(format!("--step: {e}")))?;
    let (la, lb) = lin.longitudinal();
    let (ta, tb) = lin.lateral();
    let mut modes = Vec::new();
    if let Ok(m) = lin.modes() {
        modes.push(oscillatory("short_period", &m.short_period));
        modes.push(oscillatory("phugoid", &m.phugoid));
        modes.push(oscillatory("dutch_roll", &m.dutch_roll));
        for (name, r) in [("roll", &m.roll), ("spiral", &m.spiral)] {
            modes.push(Mode {
                name,
                eigenvalues: vec![[r.eigenvalue, 0.0]],
                natural_frequency_rad_s: None,
                damping_ratio: None,
                time_constant_s: Some(r.time_constant_s()),
            });
        }
    }
    Ok(TrimReport {
        request,
        xcg: args.xcg,
        state: STATE_NAMES.iter().copied().zip(t.state).collect(),
        control: CONTROL_NAMES.iter().copied().zip(t.control).collect(),
        residual: t.residual,
        iterations: t.iterations,
        a: matrix(&lin.a, &STATE_NAMES, &STATE_NAMES),
        b: matrix(&lin.b, &STATE_NAMES, &CONTROL_NAMES),
        longitudinal_a: matrix(&la, &lon_s, &lon_s),
        longitudinal_b: matrix(&lb, &lon_s, &lon_c),
        lateral_a: matrix(&ta, &lat_s, &lat_s),
        lateral_b: matrix(&tb, &lat_s, &lat_c),
        modes,
    })
}

fn render_matrix(out: &mut String, title: &str, m: &Matrix) {
    let _ = writeln!(out, "\n{title}");
    let _ = write!(out, "{:>14}", "");
    for c in &m.columns {
        let _ = write!(out, " {c:>13}");
    }
    out.push('\n');
    for (r, row) in m.rows.iter().zip(&m.data) {
        let _ = write!(out, "{r:>14}");
        for v in row {
            let _ = write!(out, " {v:>13.5e}");
        }
        out.push('\n');
    }
}

impl TrimReport {
    /// The report as tables; `full` adds the 13-state A and B.
    #[must_use]
    pub fn render(&self, full: bool) -> String {
        let mut out = String::new();
        let r = &self.request;
        let _ = writeln!(
            out,
            "F-16 trim: Vt {} ft/s, h {} ft, γ {}°, {:?}, xcg {} — residual {:.2e} after {} iterations",
            r.vt_ft_s, r.altitude_ft, r.flight_path_deg, r.manoeuvre, self.xcg, self.residual, self.iterations
        );
        let _ = writeln!(out, "\nstate");
        for (n, v) in &self.state {
            let _ = writeln!(out, "  {n:<14} {v:>14.6}");
        }
        let _ = writeln!(out, "control");
        for (n, v) in &self.control {
            let _ = writeln!(out, "  {n:<14} {v:>14.6}");
        }
        render_matrix(&mut out, "longitudinal A", &self.longitudinal_a);
        render_matrix(&mut out, "longitudinal B", &self.longitudinal_b);
        render_matrix(&mut out, "lateral A", &self.lateral_a);
        render_matrix(&mut out, "lateral B", &self.lateral_b);
        if full {
            render_matrix(&mut out, "A (13 states)", &self.a);
            render_matrix(&mut out, "B (13 states × 4 controls)", &self.b);
        }
        let _ = writeln!(out, "\nmodes (of the 13-state A)");
        for m in &self.modes {
            let eig: Vec<String> = m
                .eigenvalues
                .iter()
                .map(|[re, im]| {
                    if *im == 0.0 {
                        format!("{re:.4}")
                    } else {
                        format!("{re:.4}{im:+.4}j")
                    }
                })
                .collect();
            let detail = match (
                m.natural_frequency_rad_s,
                m.damping_ratio,
                m.time_constant_s,
            ) {
                (Some(w), Some(z), _) => format!("ωn {w:.4} rad/s, ζ {z:.4}"),
                (_, _, Some(tau)) => format!("time constant {tau:.3} s"),
                _ if m.eigenvalues.iter().any(|[re, _]| *re > 0.0) => {
                    "real pair, one root unstable".to_string()
                }
                _ => "real pair".to_string(),
            };
            let _ = writeln!(out, "  {:<13} {:<34} {detail}", m.name, eig.join(", "));
        }
        out
    }
}
