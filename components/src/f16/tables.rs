//! The F-16 aerodynamic and engine tables: loading and the book's interpolation rules.
//!
//! Why fixed arrays: the tables have the fixed shapes of NASA TP-1538 as printed in Stevens &
//! Lewis (2nd ed., Appendix A), and the per-step model reads them thousands of times a second.
//! Parsing into `[[f64; 12]; 5]`-style arrays once, refusing any other shape with an error that
//! names the table, means the step path does no bounds bookkeeping and never allocates. The
//! alternative (keeping `Vec<Vec<f64>>` and checking shapes at each look-up) was rejected: a bad
//! file would surface as a panic mid-flight instead of a clear message at load.
//!
//! Interpolation follows the book's FORTRAN routines (`CX`, `CM`, `CL`, `DLDA`, `DAMP`, ...,
//! Appendix A): linear between breakpoints and, beyond either end, linear *extrapolation* along the
//! end interval (the routines clamp the cell index, not the fraction). The rolling- and
//! yawing-moment tables `CL`, `CN` are stored over `|β|` and made odd in β by multiplying with
//! the sign of β (FORTRAN `SIGN(1.0, BETA)`, so β = 0 counts as positive).
use serde::Deserialize;

/// Number of angle-of-attack breakpoints (−10° … 45° in 5° steps).
pub const N_ALPHA: usize = 12;
/// Number of `|β|` breakpoints of the `CL`, `CN` tables (0° … 30°).
pub const N_BETA_ABS: usize = 7;
/// Number of β breakpoints of the control-derivative tables (−30° … 30°).
pub const N_BETA: usize = 7;
/// Number of elevator breakpoints (−24° … 24°).
pub const N_ELEVATOR: usize = 5;
/// Number of altitude breakpoints of the thrust tables (0 … 50,000 ft).
pub const N_ALTITUDE: usize = 6;
/// Number of Mach breakpoints of the thrust tables (0 … 1).
pub const N_MACH: usize = 6;

/// A table over (rows, angle of attack): `data[row][alpha]`.
pub type AlphaTable<const R: usize> = [[f64; N_ALPHA]; R];
/// A thrust table: `data[mach][altitude]`, lbf.
pub type ThrustTable = [[f64; N_ALTITUDE]; N_MACH];

/// The embedded table file (a copy of the shared NASA TP-1538 / Stevens & Lewis data).
pub const EMBEDDED_TABLES: &str = include_str!("../../data/f16/stevens_lewis_f16.toml");

/// The table file could not be turned into the model's tables.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TableError {
    /// The text is not TOML, or a key is missing, unknown or of the wrong type.
    #[error("F-16 table file: {0}")]
    Parse(String),
    /// A table or axis has the wrong number of rows or values.
    #[error("F-16 table `{table}`: wrong shape: expected {expected}, found {found}")]
    Shape {
        /// The table (or axis) named as in the file, e.g. `cx` or `axes.alpha_deg`.
        table: String,
        /// The shape the model needs.
        expected: String,
        /// What the file holds.
        found: String,
    },
    /// A 2-D table names the wrong breakpoint axis for its rows or columns.
    #[error("F-16 table `{table}`: `{which}` must be `{expected}`, found `{found}`")]
    WrongAxis {
        /// The table.
        table: String,
        /// `rows` or `columns`.
        which: &'static str,
        /// The axis the model reads that direction with.
        expected: &'static str,
        /// The axis the file names.
        found: String,
    },
    /// An axis's breakpoints are not finite and strictly increasing.
    #[error(
        "F-16 axis `{axis}`: breakpoints must be finite and strictly increasing, found {found}"
    )]
    Breakpoints {
        /// The axis, e.g. `axes.mach`.
        axis: String,
        /// The offending pair or value.
        found: String,
    },
    /// A table value or a constant is not a finite number (or a constant not positive).
    #[error("F-16 table `{table}`: {problem}")]
    Value {
        /// The table or constant.
        table: String,
        /// What is wrong.
        problem: String,
    },
}

/// The breakpoint axes, in degrees, ft and Mach.
#[derive(Debug, Clone, PartialEq)]
pub struct Axes {
    /// Angle of attack, deg.
    pub alpha_deg: [f64; N_ALPHA],
    /// `|β|`, deg (`CL`, `CN`).
    pub beta_abs_deg: [f64; N_BETA_ABS],
    /// β, deg (control-derivative tables).
    pub beta_deg: [f64; N_BETA],
    /// Elevator, deg.
    pub elevator_deg: [f64; N_ELEVATOR],
    /// Altitude, ft (thrust).
    pub altitude_ft: [f64; N_ALTITUDE],
    /// Mach number (thrust).
    pub mach: [f64; N_MACH],
}

/// Mass, inertia, geometry and surface limits (Stevens & Lewis, 2nd ed., Appendix A).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct F16Constants {
    /// Weight, lbf.
    pub weight_lbf: f64,
    /// Roll inertia, slug ft².
    pub jxx_slugft2: f64,
    /// Pitch inertia, slug ft².
    pub jyy_slugft2: f64,
    /// Yaw inertia, slug ft².
    pub jzz_slugft2: f64,
    /// Product of inertia, slug ft².
    pub jxz_slugft2: f64,
    /// Wing area S, ft².
    pub wing_area_ft2: f64,
    /// Span b, ft.
    pub span_ft: f64,
    /// Mean aerodynamic chord c̄, ft.
    pub chord_ft: f64,
    /// Reference CG of the moment data, fraction of c̄.
    pub xcg_reference_mac: f64,
    /// Engine angular momentum along body x, slug ft²/s.
    pub engine_angular_momentum_slugft2_per_s: f64,
    /// Gravity, ft/s².
    pub g_ft_s2: f64,
    /// Elevator deflection limit, deg.
    pub elevator_limit_deg: f64,
    /// Aileron deflection limit, deg.
    pub aileron_limit_deg: f64,
    /// Rudder deflection limit, deg.
    pub rudder_limit_deg: f64,
    /// The first-order actuator lag of TP-1538 (Nguyen et al., 1979) on every surface, rad/s.
    pub actuator_lambda_rad_s: f64,
    /// Elevator rate limit of TP-1538, deg/s.
    pub elevator_rate_limit_deg_s: f64,
    /// Aileron rate limit of TP-1538, deg/s.
    pub aileron_rate_limit_deg_s: f64,
    /// Rudder rate limit of TP-1538, deg/s.
    pub rudder_rate_limit_deg_s: f64,
}

/// The nine damping derivatives at one angle of attack (book routine `DAMP`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DampingCoefficients {
    /// `CXq`.
    pub cxq: f64,
    /// `CYr`.
    pub cyr: f64,
    /// `CYp`.
    pub cyp: f64,
    /// `CZq`.
    pub czq: f64,
    /// `Clr`.
    pub clr: f64,
    /// `Clp`.
    pub clp: f64,
    /// `Cmq`.
    pub cmq: f64,
    /// `Cnr`.
    pub cnr: f64,
    /// `Cnp`.
    pub cnp: f64,
}

/// All tables and constants of the model, in fixed arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct F16Data {
    /// Breakpoints.
    pub axes: Axes,
    /// Mass, inertia, geometry, limits.
    pub constants: F16Constants,
    /// Damping derivatives `[CXq, CYr, CYp, CZq, Clr, Clp, Cmq, Cnr, Cnp][alpha]`.
    pub damping: AlphaTable<9>,
    /// `CX[elevator][alpha]`.
    pub cx: AlphaTable<N_ELEVATOR>,
    /// `CZ[alpha]` (β and elevator terms added by formula).
    pub cz: [f64; N_ALPHA],
    /// `CM[elevator][alpha]`.
    pub cm: AlphaTable<N_ELEVATOR>,
    /// `CL[|β|][alpha]`.
    pub cl: AlphaTable<N_BETA_ABS>,
    /// `CN[|β|][alpha]`.
    pub cn: AlphaTable<N_BETA_ABS>,
    /// `DLDA[β][alpha]`, per 20° aileron.
    pub dlda: AlphaTable<N_BETA>,
    /// `DLDR[β][alpha]`, per 30° rudder.
    pub dldr: AlphaTable<N_BETA>,
    /// `DNDA[β][alpha]`, per 20° aileron.
    pub dnda: AlphaTable<N_BETA>,
    /// `DNDR[β][alpha]`, per 30° rudder.
    pub dndr: AlphaTable<N_BETA>,
    /// Idle thrust, lbf.
    pub thrust_idle: ThrustTable,
    /// Military thrust, lbf.
    pub thrust_mil: ThrustTable,
    /// Maximum (afterburner) thrust, lbf.
    pub thrust_max: ThrustTable,
}

// ---------------------------------------------------------------- interpolation

/// The cell of `points` used for `x` and the fraction along it: `(i, t)` with
/// `x = points[i] + t (points[i+1] − points[i])`. Inside the range `0 ≤ t ≤ 1`; below the first
/// breakpoint `i = 0, t < 0` and above the last `i = N − 2, t > 1` (the end cells extrapolate).
/// Needs `N ≥ 2`.
#[must_use]
pub fn cell<const N: usize>(points: &[f64; N], x: f64) -> (usize, f64) {
    let mut i = 0;
    while i + 2 < N && x >= points[i + 1] {
        i += 1;
    }
    (i, (x - points[i]) / (points[i + 1] - points[i]))
}

/// 1-D linear interpolation of `values` over `points` at `x`, extrapolating linearly beyond the
/// ends (book routines `CZ`, `DAMP`). Needs `N ≥ 2`.
#[must_use]
pub fn interp1<const N: usize>(points: &[f64; N], values: &[f64; N], x: f64) -> f64 {
    let (i, t) = cell(points, x);
    values[i] + t * (values[i + 1] - values[i])
}

/// 2-D (bilinear) interpolation of `data[row][column]` at `(r, c)`, extrapolating linearly beyond
/// the ends in both directions (book routines `CX`, `CM`, `DLDA`, ..., `THRUST`). Needs `R, C ≥ 2`.
#[must_use]
pub fn interp2<const R: usize, const C: usize>(
    rows: &[f64; R],
    columns: &[f64; C],
    data: &[[f64; C]; R],
    r: f64,
    c: f64,
) -> f64 {
    let (i, s) = cell(rows, r);
    let (j, t) = cell(columns, c);
    let low = data[i][j] + t * (data[i][j + 1] - data[i][j]);
    let high = data[i + 1][j] + t * (data[i + 1][j + 1] - data[i + 1][j]);
    low + s * (high - low)
}

/// `+1` for `β ≥ 0` (FORTRAN `SIGN(1.0, BETA)`), `−1` otherwise.
fn sign(beta: f64) -> f64 {
    if beta < 0.0 {
        -1.0
    } else {
        1.0
    }
}

impl F16Data {
    /// Parses the embedded copy of the Stevens & Lewis tables ([`EMBEDDED_TABLES`]).
    ///
    /// # Errors
    /// Only if the embedded file was edited into a bad shape (tests guard it).
    pub fn embedded() -> Result<Self, TableError> {
        Self::from_toml_str(EMBEDDED_TABLES)
    }

    /// Parses a table file's text (the layout of `data/f16/stevens_lewis_f16.toml`).
    ///
    /// # Errors
    /// [`TableError`] naming the table and the problem: unknown or missing keys, a table of the
    /// wrong shape, rows/columns naming the wrong axis, breakpoints not increasing, non-finite values.
    pub fn from_toml_str(text: &str) -> Result<Self, TableError> {
        let raw: RawFile = toml::from_str(text).map_err(|e| TableError::Parse(e.to_string()))?;
        raw.into_data()
    }

    /// Axial force coefficient `CX(α, δe)` (book routine `CX`), angles in degrees.
    #[must_use]
    pub fn cx(&self, alpha_deg: f64, elevator_deg: f64) -> f64 {
        let a = &self.axes;
        interp2(
            &a.elevator_deg,
            &a.alpha_deg,
            &self.cx,
            elevator_deg,
            alpha_deg,
        )
    }

    /// Side force coefficient `CY = −0.02 β + 0.021 δa/20 + 0.086 δr/30` (book routine `CY`), deg.
    #[must_use]
    pub fn cy(&self, beta_deg: f64, aileron_deg: f64, rudder_deg: f64) -> f64 {
        -0.02 * beta_deg + 0.021 * (aileron_deg / 20.0) + 0.086 * (rudder_deg / 30.0)
    }

    /// Normal force coefficient `CZ(α)(1 − (β/57.3)²) − 0.19 δe/25` (book routine `CZ`), deg.
    #[must_use]
    pub fn cz(&self, alpha_deg: f64, beta_deg: f64, elevator_deg: f64) -> f64 {
        let cz = interp1(&self.axes.alpha_deg, &self.cz, alpha_deg);
        cz * (1.0 - (beta_deg / 57.3).powi(2)) - 0.19 * (elevator_deg / 25.0)
    }

    /// Pitching moment coefficient `CM(α, δe)` (book routine `CM`), deg.
    #[must_use]
    pub fn cm(&self, alpha_deg: f64, elevator_deg: f64) -> f64 {
        let a = &self.axes;
        interp2(
            &a.elevator_deg,
            &a.alpha_deg,
            &self.cm,
            elevator_deg,
            alpha_deg,
        )
    }

    /// Rolling moment coefficient `CL(α, β)`, odd in β (book routine `CL`), deg.
    #[must_use]
    pub fn cl(&self, alpha_deg: f64, beta_deg: f64) -> f64 {
        let a = &self.axes;
        sign(beta_deg)
            * interp2(
                &a.beta_abs_deg,
                &a.alpha_deg,
                &self.cl,
                beta_deg.abs(),
                alpha_deg,
            )
    }

    /// Yawing moment coefficient `CN(α, β)`, odd in β (book routine `CN`), deg.
    #[must_use]
    pub fn cn(&self, alpha_deg: f64, beta_deg: f64) -> f64 {
        let a = &self.axes;
        sign(beta_deg)
            * interp2(
                &a.beta_abs_deg,
                &a.alpha_deg,
                &self.cn,
                beta_deg.abs(),
                alpha_deg,
            )
    }

    /// Rolling moment per 20° of aileron `DLDA(α, β)`, deg.
    #[must_use]
    pub fn dlda(&self, alpha_deg: f64, beta_deg: f64) -> f64 {
        self.beta_table(&self.dlda, alpha_deg, beta_deg)
    }

    /// Rolling moment per 30° of rudder `DLDR(α, β)`, deg.
    #[must_use]
    pub fn dldr(&self, alpha_deg: f64, beta_deg: f64) -> f64 {
        self.beta_table(&self.dldr, alpha_deg, beta_deg)
    }

    /// Yawing moment per 20° of aileron `DNDA(α, β)`, deg.
    #[must_use]
    pub fn dnda(&self, alpha_deg: f64, beta_deg: f64) -> f64 {
        self.beta_table(&self.dnda, alpha_deg, beta_deg)
    }

    /// Yawing moment per 30° of rudder `DNDR(α, β)`, deg.
    #[must_use]
    pub fn dndr(&self, alpha_deg: f64, beta_deg: f64) -> f64 {
        self.beta_table(&self.dndr, alpha_deg, beta_deg)
    }

    fn beta_table(&self, t: &AlphaTable<N_BETA>, alpha_deg: f64, beta_deg: f64) -> f64 {
        interp2(
            &self.axes.beta_deg,
            &self.axes.alpha_deg,
            t,
            beta_deg,
            alpha_deg,
        )
    }

    /// The damping derivatives at `α` (book routine `DAMP`), deg.
    #[must_use]
    pub fn damping(&self, alpha_deg: f64) -> DampingCoefficients {
        let (i, t) = cell(&self.axes.alpha_deg, alpha_deg);
        let d = |k: usize| {
            let row = &self.damping[k];
            row[i] + t * (row[i + 1] - row[i])
        };
        DampingCoefficients {
            cxq: d(0),
            cyr: d(1),
            cyp: d(2),
            czq: d(3),
            clr: d(4),
            clp: d(5),
            cmq: d(6),
            cnr: d(7),
            cnp: d(8),
        }
    }
}

// ---------------------------------------------------------------- file layout

/// An empty table (the file's formula-only sections, `[side_force]` and `[engine]`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Empty {}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAxes {
    alpha_deg: Vec<f64>,
    beta_abs_deg: Vec<f64>,
    beta_deg: Vec<f64>,
    elevator_deg: Vec<f64>,
    altitude_ft: Vec<f64>,
    mach: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(
    non_snake_case,
    reason = "keys spelled as the book's coefficient names"
)]
struct RawDamping {
    CXq: Vec<f64>,
    CYr: Vec<f64>,
    CYp: Vec<f64>,
    CZq: Vec<f64>,
    Clr: Vec<f64>,
    Clp: Vec<f64>,
    Cmq: Vec<f64>,
    Cnr: Vec<f64>,
    Cnp: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCz {
    alpha: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTable {
    rows: String,
    columns: String,
    data: Vec<Vec<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    axes: RawAxes,
    constants: F16Constants,
    damping: RawDamping,
    cx: RawTable,
    cz: RawCz,
    cm: RawTable,
    cl: RawTable,
    cn: RawTable,
    dlda: RawTable,
    dldr: RawTable,
    dnda: RawTable,
    dndr: RawTable,
    #[allow(
        dead_code,
        reason = "formula-only section: accepted so the file stays checked"
    )]
    side_force: Option<Empty>,
    thrust_idle: RawTable,
    thrust_mil: RawTable,
    thrust_max: RawTable,
    #[allow(
        dead_code,
        reason = "formula-only section: accepted so the file stays checked"
    )]
    engine: Option<Empty>,
}

/// A fixed-length row from `v`, every value finite.
fn row<const N: usize>(table: &str, v: &[f64]) -> Result<[f64; N], TableError> {
    let out: [f64; N] = v.try_into().map_err(|_| TableError::Shape {
        table: table.to_owned(),
        expected: format!("{N} values"),
        found: format!("{} values", v.len()),
    })?;
    if let Some(k) = out.iter().position(|x| !x.is_finite()) {
        return Err(TableError::Value {
            table: table.to_owned(),
            problem: format!("value {k} is not finite ({})", out[k]),
        });
    }
    Ok(out)
}

/// A fixed-length, strictly increasing axis.
fn axis<const N: usize>(name: &str, v: &[f64]) -> Result<[f64; N], TableError> {
    let out: [f64; N] = row(name, v)?;
    for k in 1..N {
        if out[k] <= out[k - 1] {
            return Err(TableError::Breakpoints {
                axis: name.to_owned(),
                found: format!("{} after {}", out[k], out[k - 1]),
            });
        }
    }
    Ok(out)
}

impl RawTable {
    /// The `R × C` data of table `name`, checking its axis names.
    fn grid<const R: usize, const C: usize>(
        &self,
        name: &str,
        rows: &'static str,
        columns: &'static str,
    ) -> Result<[[f64; C]; R], TableError> {
        for (which, expected, found) in [
            ("rows", rows, &self.rows),
            ("columns", columns, &self.columns),
        ] {
            if found != expected {
                return Err(TableError::WrongAxis {
                    table: name.to_owned(),
                    which,
                    expected,
                    found: found.clone(),
                });
            }
        }
        if self.data.len() != R {
            return Err(TableError::Shape {
                table: name.to_owned(),
                expected: format!("{R} rows ({rows}) of {C} values ({columns})"),
                found: format!("{} rows", self.data.len()),
            });
        }
        let mut out = [[0.0; C]; R];
        for (k, (dst, src)) in out.iter_mut().zip(&self.data).enumerate() {
            *dst = row(&format!("{name}.data[{k}]"), src).map_err(|e| match e {
                TableError::Shape { table, found, .. } => TableError::Shape {
                    table,
                    expected: format!("{C} values ({columns}) in each of the {R} rows ({rows})"),
                    found,
                },
                other => other,
            })?;
        }
        Ok(out)
    }
}

impl RawFile {
    fn into_data(self) -> Result<F16Data, TableError> {
        let a = &self.axes;
        let axes = Axes {
            alpha_deg: axis("axes.alpha_deg", &a.alpha_deg)?,
            beta_abs_deg: axis("axes.beta_abs_deg", &a.beta_abs_deg)?,
            beta_deg: axis("axes.beta_deg", &a.beta_deg)?,
            elevator_deg: axis("axes.elevator_deg", &a.elevator_deg)?,
            altitude_ft: axis("axes.altitude_ft", &a.altitude_ft)?,
            mach: axis("axes.mach", &a.mach)?,
        };
        check_constants(&self.constants)?;
        let d = &self.damping;
        let damping = [
            row("damping.CXq", &d.CXq)?,
            row("damping.CYr", &d.CYr)?,
            row("damping.CYp", &d.CYp)?,
            row("damping.CZq", &d.CZq)?,
            row("damping.Clr", &d.Clr)?,
            row("damping.Clp", &d.Clp)?,
            row("damping.Cmq", &d.Cmq)?,
            row("damping.Cnr", &d.Cnr)?,
            row("damping.Cnp", &d.Cnp)?,
        ];
        const AL: &str = "alpha_deg";
        const BA: &str = "beta_abs_deg";
        const BE: &str = "beta_deg";
        const EL: &str = "elevator_deg";
        Ok(F16Data {
            axes,
            constants: self.constants,
            damping,
            cx: self.cx.grid("cx", EL, AL)?,
            cz: row("cz.alpha", &self.cz.alpha)?,
            cm: self.cm.grid("cm", EL, AL)?,
            cl: self.cl.grid("cl", BA, AL)?,
            cn: self.cn.grid("cn", BA, AL)?,
            dlda: self.dlda.grid("dlda", BE, AL)?,
            dldr: self.dldr.grid("dldr", BE, AL)?,
            dnda: self.dnda.grid("dnda", BE, AL)?,
            dndr: self.dndr.grid("dndr", BE, AL)?,
            thrust_idle: self
                .thrust_idle
                .grid("thrust_idle", "mach", "altitude_ft")?,
            thrust_mil: self.thrust_mil.grid("thrust_mil", "mach", "altitude_ft")?,
            thrust_max: self.thrust_max.grid("thrust_max", "mach", "altitude_ft")?,
        })
    }
}

fn check_constants(c: &F16Constants) -> Result<(), TableError> {
    let positive = [
        ("weight_lbf", c.weight_lbf),
        ("jxx_slugft2", c.jxx_slugft2),
        ("jyy_slugft2", c.jyy_slugft2),
        ("jzz_slugft2", c.jzz_slugft2),
        ("wing_area_ft2", c.wing_area_ft2),
        ("span_ft", c.span_ft),
        ("chord_ft", c.chord_ft),
        ("g_ft_s2", c.g_ft_s2),
        ("elevator_limit_deg", c.elevator_limit_deg),
        ("aileron_limit_deg", c.aileron_limit_deg),
        ("rudder_limit_deg", c.rudder_limit_deg),
        ("actuator_lambda_rad_s", c.actuator_lambda_rad_s),
        ("elevator_rate_limit_deg_s", c.elevator_rate_limit_deg_s),
        ("aileron_rate_limit_deg_s", c.aileron_rate_limit_deg_s),
        ("rudder_rate_limit_deg_s", c.rudder_rate_limit_deg_s),
    ];
    let finite = [
        ("jxz_slugft2", c.jxz_slugft2),
        ("xcg_reference_mac", c.xcg_reference_mac),
        (
            "engine_angular_momentum_slugft2_per_s",
            c.engine_angular_momentum_slugft2_per_s,
        ),
    ];
    for (name, v) in positive {
        if !(v.is_finite() && v > 0.0) {
            return Err(TableError::Value {
                table: format!("constants.{name}"),
                problem: format!("must be a finite number > 0, got {v}"),
            });
        }
    }
    for (name, v) in finite {
        if !v.is_finite() {
            return Err(TableError::Value {
                table: format!("constants.{name}"),
                problem: format!("must be finite, got {v}"),
            });
        }
    }
    if c.jxx_slugft2 * c.jzz_slugft2 <= c.jxz_slugft2 * c.jxz_slugft2 {
        return Err(TableError::Value {
            table: "constants".to_owned(),
            problem: "inertia not positive definite (Jxx Jzz must exceed Jxz²)".to_owned(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_damping_table_has_the_books_entries_not_the_smoothed_ones() {
        // Stevens & Lewis Appendix A (and TP-1538, base plus leading-edge-flap increment):
        // CYp at α = 45° is −2.27 and Cmq at α = −5° is −0.540; Morelli's smoothed copy has
        // −0.227 and −5.40.
        let t = F16Data::embedded().expect("tables");
        assert_eq!(t.damping(45.0).cyp, -2.27);
        assert_eq!(t.damping(-5.0).cmq, -0.54);
    }

    #[test]
    fn cell_extrapolates_on_the_end_intervals() {
        let p = [0.0, 1.0, 3.0];
        assert_eq!(cell(&p, -1.0), (0, -1.0));
        assert_eq!(cell(&p, 0.5), (0, 0.5));
        assert_eq!(cell(&p, 1.0), (1, 0.0));
        assert_eq!(cell(&p, 3.0), (1, 1.0));
        assert_eq!(cell(&p, 5.0), (1, 2.0));
    }
}
