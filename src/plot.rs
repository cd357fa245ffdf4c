//! Figures: time histories drawn to PNG with `plotters`, for `aeroloop log plot` and the study
//! reports.
//!
//! The text is drawn with DejaVu Sans, embedded in the binary (`assets/fonts`, its licence
//! beside it) through plotters' `ab_glyph` renderer, so a figure needs no system font library
//! (fontconfig, freetype) on the machine that draws it.
use aeroloop_runtime::log::Series;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The embedded font.
static FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The output file cannot be written.
    #[error("cannot write the figure {path}: {reason}")]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Nothing to draw.
    #[error("{0}")]
    Empty(String),
    /// The embedded font did not load (a build defect).
    #[error("the embedded font does not load")]
    Font,
}

/// One panel: its title, its y axis and the series drawn on it.
#[derive(Debug, Clone)]
pub struct Panel {
    /// Shown above the panel.
    pub title: String,
    /// The y axis's label.
    pub y_label: String,
    /// The series, overlaid.
    pub series: Vec<Series>,
    /// The y axis's range; `None`: the data's own. Lines outside it are clipped at the frame.
    pub y_range: Option<(f64, f64)>,
}

impl Panel {
    /// One panel per series, each titled and labelled by it.
    #[must_use]
    pub fn one_per_series(series: Vec<Series>) -> Vec<Panel> {
        series
            .into_iter()
            .map(|s| Panel {
                title: s.label.clone(),
                y_label: axis_label(&s),
                series: vec![s],
                y_range: None,
            })
            .collect()
    }

    /// One panel with every series overlaid.
    #[must_use]
    pub fn overlaid(title: &str, series: Vec<Series>) -> Panel {
        let units: Vec<&str> = series.iter().map(|s| s.unit.as_str()).collect();
        let y_label = if units.windows(2).all(|w| w[0] == w[1]) && !units.is_empty() {
            if units[0].is_empty() {
                "value".to_string()
            } else {
                format!("value [{}]", units[0])
            }
        } else {
            "value".to_string()
        };
        Panel {
            title: title.to_string(),
            y_label,
            series,
            y_range: None,
        }
    }
}

fn axis_label(s: &Series) -> String {
    if s.unit.is_empty() {
        s.label.clone()
    } else {
        format!("{} [{}]", s.label, s.unit)
    }
}

fn font() -> Result<(), PlotError> {
    static LOADED: OnceLock<bool> = OnceLock::new();
    let ok = *LOADED.get_or_init(|| register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(PlotError::Font)
    }
}

/// A palette that stays apart when overlaid.
const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(23, 190, 207),
];

/// The x and y ranges of a panel's points, widened a little so lines do not sit on the frame.
fn ranges(panel: &Panel) -> Option<((f64, f64), (f64, f64))> {
    let pts = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter())
        .filter(|(t, v)| t.is_finite() && v.is_finite());
    let mut r: Option<((f64, f64), (f64, f64))> = None;
    for (t, v) in pts {
        let ((x0, x1), (y0, y1)) = r.get_or_insert(((*t, *t), (*v, *v)));
        *x0 = x0.min(*t);
        *x1 = x1.max(*t);
        *y0 = y0.min(*v);
        *y1 = y1.max(*v);
    }
    r.map(|((x0, x1), (y0, y1))| {
        let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
        if let Some(y) = panel.y_range {
            return ((x0, x1), y);
        }
        let pad = if y1 > y0 {
            0.05 * (y1 - y0)
        } else {
            0.5 * y0.abs().max(1.0)
        };
        ((x0, x1), (y0 - pad, y1 + pad))
    })
}

/// Draws `panels` one above the other, time on the x axis, into the PNG `path`, `title` on top.
pub fn draw(path: &Path, title: &str, panels: &[Panel]) -> Result<(), PlotError> {
    font()?;
    if panels.is_empty() {
        return Err(PlotError::Empty("nothing to plot".to_string()));
    }
    let write_error = |reason: String| PlotError::Write {
        path: path.to_path_buf(),
        reason,
    };
    // The file is made first, so an unwritable path is reported as such rather than as a
    // drawing failure.
    std::fs::File::create(path).map_err(|e| write_error(e.to_string()))?;
    let height = (panels.len() as u32 * 260).clamp(360, 2600);
    let root = BitMapBackend::new(path, (1100, height)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| write_error(e.to_string()))?;
    let root = root
        .titled(title, (FAMILY, 22))
        .map_err(|e| write_error(e.to_string()))?;
    for (area, panel) in root.split_evenly((panels.len(), 1)).iter().zip(panels) {
        let Some(((x0, x1), (y0, y1))) = ranges(panel) else {
            continue;
        };
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, (FAMILY, 16))
            .margin(8)
            .x_label_area_size(34)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| write_error(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("time [s]")
            .y_desc(&panel.y_label)
            .label_style((FAMILY, 12))
            .draw()
            .map_err(|e| write_error(e.to_string()))?;
        for (i, s) in panel.series.iter().enumerate() {
            let colour = COLOURS[i % COLOURS.len()];
            let line = chart
                .draw_series(LineSeries::new(
                    s.points.iter().copied().filter(|(_, v)| v.is_finite()),
                    colour.stroke_width(1),
                ))
                .map_err(|e| write_error(e.to_string()))?;
            if panel.series.len() > 1 {
                line.label(axis_label(s)).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                });
            }
        }
        if panel.series.len() > 1 {
            chart
                .configure_series_labels()
                .label_font((FAMILY, 12))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(|e| write_error(e.to_string()))?;
        }
    }
    root.present().map_err(|e| write_error(e.to_string()))?;
    Ok(())
}
