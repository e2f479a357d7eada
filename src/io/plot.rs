//! PNG line plots (1000×700) with plotters.
//!
//! [`line_plot`] draws any number of `(x, y)` series on linear or logarithmic axes.
//! Points that cannot be drawn (non-finite, or ≤ 0 on a log axis) are skipped and break
//! a line there. Axis ranges come from the drawable points with a 5 % margin (in log
//! space for log axes) unless given; lines are clipped to the axes. The file is
//! rendered to a temporary `.png` in the same directory and renamed into place.
//! Text is drawn with DejaVu Sans, embedded in the binary (`assets/fonts/`, Bitstream
//! Vera licence in `assets/fonts/DejaVuSans-LICENSE.txt`) and registered with plotters
//! under the family name `sans-serif` at the first plot, so no system font or font
//! library is needed.

use std::path::Path;

use plotters::coord::Shift;
use plotters::element::DashedPathElement;
use plotters::prelude::*;

use super::atomic::{commit_temp, sync_file, temp_path_for};
use crate::error::{Error, Result};

/// Image size in pixels.
pub const PLOT_SIZE: (u32, u32) = (1000, 700);

/// How a series is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SeriesStyle {
    /// Solid line.
    #[default]
    Line,
    /// Markers only.
    Markers,
    /// Solid line with a marker at every point.
    LineAndMarkers,
    /// Dashed line (e.g. a model or reference curve).
    Dashed,
}

/// One curve of a plot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Series {
    /// Legend text (empty: not in the legend).
    pub label: String,
    /// Data points `(x, y)` in drawing order.
    pub points: Vec<(f64, f64)>,
    /// How to draw it.
    pub style: SeriesStyle,
}

impl Series {
    /// A series with the given label, points and style.
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, style: SeriesStyle) -> Series {
        Series {
            label: label.into(),
            points,
            style,
        }
    }
}

/// Axis options.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Axes {
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Logarithmic y axis.
    pub log_y: bool,
    /// Fixed x range `(min, max)`; `None`: from the data.
    pub x_range: Option<(f64, f64)>,
    /// Fixed y range `(min, max)`; `None`: from the data.
    pub y_range: Option<(f64, f64)>,
}

/// Distinct colours (matplotlib's tab10).
const COLOURS: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// One axis: log or linear, and its range in transformed (log10 for log) space.
#[derive(Clone, Copy, Debug)]
pub(super) struct Axis {
    pub(super) log: bool,
    pub(super) lo: f64,
    pub(super) hi: f64,
}

impl Axis {
    fn fwd(&self, v: f64) -> Option<f64> {
        if !v.is_finite() || (self.log && v <= 0.0) {
            None
        } else if self.log {
            Some(v.log10())
        } else {
            Some(v)
        }
    }
    fn back(&self, t: f64) -> f64 {
        if self.log {
            10f64.powf(t)
        } else {
            t
        }
    }
    fn range(&self) -> (f64, f64) {
        (self.back(self.lo), self.back(self.hi))
    }
}

/// Range of one axis: the given one (checked) or the data's with a margin.
fn make_axis(name: &str, log: bool, given: Option<(f64, f64)>, data: &[f64]) -> Result<Axis> {
    let probe = Axis {
        log,
        lo: 0.0,
        hi: 1.0,
    };
    if let Some((a, b)) = given {
        let (ta, tb) = (probe.fwd(a), probe.fwd(b));
        return match (ta, tb) {
            (Some(lo), Some(hi)) if lo < hi => Ok(Axis { log, lo, hi }),
            _ => Err(Error::BadParameter {
                name: format!("plot {name}_range"),
                message: format!(
                    "({a}, {b}) must be finite with min < max{}",
                    if log {
                        " and min > 0 on a log axis"
                    } else {
                        ""
                    }
                ),
            }),
        };
    }
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for &t in data {
        lo = lo.min(t);
        hi = hi.max(t);
    }
    let span = hi - lo;
    let (lo, hi) = if span > 1e-12 * lo.abs().max(hi.abs()) && span.is_finite() {
        (lo - 0.05 * span, hi + 0.05 * span)
    } else if log {
        (lo - 0.5, hi + 0.5)
    } else {
        let h = if lo == 0.0 { 1.0 } else { 0.5 * lo.abs() };
        (lo - h, hi + h)
    };
    Ok(Axis { log, lo, hi })
}

/// Clips the segment p–q to the box (Liang–Barsky), in transformed space.
pub(super) fn clip(
    p: (f64, f64),
    q: (f64, f64),
    x: &Axis,
    y: &Axis,
) -> Option<((f64, f64), (f64, f64))> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let mut t0: f64 = 0.0;
    let mut t1: f64 = 1.0;
    for (pk, qk) in [
        (-dx, p.0 - x.lo),
        (dx, x.hi - p.0),
        (-dy, p.1 - y.lo),
        (dy, y.hi - p.1),
    ] {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    // Unclipped ends are returned exactly, so callers can compare them with `==`.
    let a = if t0 > 0.0 {
        (p.0 + t0 * dx, p.1 + t0 * dy)
    } else {
        p
    };
    let b = if t1 < 1.0 {
        (p.0 + t1 * dx, p.1 + t1 * dy)
    } else {
        q
    };
    Some((a, b))
}

fn inside(p: (f64, f64), x: &Axis, y: &Axis) -> bool {
    p.0 >= x.lo && p.0 <= x.hi && p.1 >= y.lo && p.1 <= y.hi
}

/// What to draw of one series, in data coordinates: clipped polylines, and points
/// (markers, or lone points of a line that would otherwise be invisible).
struct Geometry {
    lines: Vec<Vec<(f64, f64)>>,
    points: Vec<(f64, f64)>,
}

fn geometry(s: &Series, x: &Axis, y: &Axis) -> Geometry {
    let to_t = |&(a, b): &(f64, f64)| Some((x.fwd(a)?, y.fwd(b)?));
    let back = |(a, b): (f64, f64)| (x.back(a), y.back(b));
    let mut lines: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut points = Vec::new();
    let want_markers = matches!(s.style, SeriesStyle::Markers | SeriesStyle::LineAndMarkers);
    let want_lines = s.style != SeriesStyle::Markers;
    // Runs of drawable points.
    let mut runs: Vec<Vec<(f64, f64)>> = vec![Vec::new()];
    for p in &s.points {
        match to_t(p) {
            Some(t) => runs.last_mut().expect("non-empty").push(t),
            None => runs.push(Vec::new()),
        }
    }
    for run in runs.iter().filter(|r| !r.is_empty()) {
        if want_markers || (want_lines && run.len() == 1) {
            points.extend(run.iter().copied().filter(|&p| inside(p, x, y)).map(back));
        }
        if !want_lines {
            continue;
        }
        let mut current: Vec<(f64, f64)> = Vec::new();
        for w in run.windows(2) {
            match clip(w[0], w[1], x, y) {
                Some((a, b)) => {
                    let continues = a == w[0] && !current.is_empty();
                    if !continues {
                        if current.len() > 1 {
                            lines.push(std::mem::take(&mut current));
                        }
                        current.clear();
                        current.push(back(a));
                    }
                    current.push(back(b));
                    if b != w[1] {
                        lines.push(std::mem::take(&mut current));
                    }
                }
                None => {
                    if current.len() > 1 {
                        lines.push(std::mem::take(&mut current));
                    }
                    current.clear();
                }
            }
        }
        if current.len() > 1 {
            lines.push(current);
        }
    }
    Geometry { lines, points }
}

/// Tick label: short, no float noise.
pub(super) fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        return "0".into();
    }
    if !(1e-3..1e4).contains(&a) {
        let s = format!("{v:.3e}");
        let (m, e) = s.split_once('e').unwrap_or((&s, "0"));
        let m = if m.contains('.') {
            m.trim_end_matches('0').trim_end_matches('.')
        } else {
            m
        };
        return format!("{m}e{e}");
    }
    let s = format!("{v:.4}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// Tick label on a log axis: only 1, 2 and 5 times a power of ten are labelled (the
/// other grid lines stay unlabelled, so labels never crowd).
fn axis_tick(log: bool, v: f64) -> String {
    if !log || v <= 0.0 {
        return fmt_tick(v);
    }
    let m = v / 10f64.powf(v.log10().floor());
    if [1.0, 2.0, 5.0, 10.0]
        .iter()
        .any(|k| (m - k).abs() < 1e-6 * k)
    {
        fmt_tick(v)
    } else {
        String::new()
    }
}

/// The embedded TrueType font all plot text uses.
static FONT_TTF: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers [`FONT_TTF`] as plotters' `sans-serif` (once per process).
pub(super) fn register_font() -> std::result::Result<(), String> {
    static REGISTERED: std::sync::OnceLock<std::result::Result<(), String>> =
        std::sync::OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_TTF)
                .map_err(|_| "the embedded font (DejaVu Sans) could not be parsed".to_string())
        })
        .clone()
}

pub(super) fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::Format(format!("plot {}: {e}", path.display()))
}

/// Draws the series on a chart with the given coordinates (the body is the same for
/// the four linear/log combinations, whose coordinate types differ).
macro_rules! draw_chart {
    ($root:expr, $path:expr, $title:expr, $xl:expr, $yl:expr, $xs:expr, $ys:expr, $xlog:expr, $ylog:expr, $geoms:expr, $series:expr) => {{
        let mut chart = ChartBuilder::on($root)
            .caption($title, ("sans-serif", 28))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(90)
            .build_cartesian_2d($xs, $ys)
            .map_err(|e| plot_err($path, e))?;
        chart
            .configure_mesh()
            .x_desc($xl)
            .y_desc($yl)
            .x_label_formatter(&|v: &f64| axis_tick($xlog, *v))
            .y_label_formatter(&|v: &f64| axis_tick($ylog, *v))
            .label_style(("sans-serif", 18))
            .axis_desc_style(("sans-serif", 22))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| plot_err($path, e))?;
        let mut any_label = false;
        for (k, (s, g)) in $series.iter().zip($geoms.iter()).enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let line = colour.stroke_width(2);
            let dot = colour.filled();
            if s.style != SeriesStyle::Markers && s.style != SeriesStyle::LineAndMarkers {
                // Lone points of a line series.
                chart
                    .draw_series(g.points.iter().map(|&p| Circle::new(p, 3, dot)))
                    .map_err(|e| plot_err($path, e))?;
            }
            let anno = match s.style {
                SeriesStyle::Line => chart
                    .draw_series(g.lines.iter().map(|l| PathElement::new(l.clone(), line)))
                    .map_err(|e| plot_err($path, e))?,
                SeriesStyle::Dashed => chart
                    .draw_series(
                        g.lines
                            .iter()
                            .map(|l| DashedPathElement::new(l.clone().into_iter(), 10, 6, line)),
                    )
                    .map_err(|e| plot_err($path, e))?,
                SeriesStyle::Markers | SeriesStyle::LineAndMarkers => {
                    if s.style == SeriesStyle::LineAndMarkers {
                        chart
                            .draw_series(g.lines.iter().map(|l| PathElement::new(l.clone(), line)))
                            .map_err(|e| plot_err($path, e))?;
                    }
                    chart
                        .draw_series(g.points.iter().map(|&p| Circle::new(p, 4, dot)))
                        .map_err(|e| plot_err($path, e))?
                }
            };
            if !s.label.is_empty() {
                any_label = true;
                let anno = anno.label(s.label.clone());
                match s.style {
                    SeriesStyle::Line => {
                        anno.legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 24, y)], line)
                        });
                    }
                    SeriesStyle::Dashed => {
                        anno.legend(move |(x, y)| {
                            DashedPathElement::new(
                                vec![(x, y), (x + 24, y)].into_iter(),
                                6,
                                4,
                                line,
                            )
                        });
                    }
                    SeriesStyle::Markers => {
                        anno.legend(move |(x, y)| Circle::new((x + 12, y), 4, dot));
                    }
                    SeriesStyle::LineAndMarkers => {
                        anno.legend(move |(x, y)| {
                            EmptyElement::at((x, y))
                                + PathElement::new(vec![(0, 0), (24, 0)], line)
                                + Circle::new((12, 0), 4, dot)
                        });
                    }
                }
            }
        }
        if any_label {
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .label_font(("sans-serif", 18))
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(|e| plot_err($path, e))?;
        }
    }};
}

#[allow(clippy::too_many_arguments)] // private; the chart's parts, drawn once
fn render(
    root: &DrawingArea<BitMapBackend<'_>, Shift>,
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    geoms: &[Geometry],
    x: Axis,
    y: Axis,
) -> Result<()> {
    root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
    let (x0, x1) = x.range();
    let (y0, y1) = y.range();
    match (x.log, y.log) {
        (false, false) => draw_chart!(
            root,
            path,
            title,
            x_label,
            y_label,
            x0..x1,
            y0..y1,
            false,
            false,
            geoms,
            series
        ),
        (true, false) => draw_chart!(
            root,
            path,
            title,
            x_label,
            y_label,
            (x0..x1).log_scale(),
            y0..y1,
            true,
            false,
            geoms,
            series
        ),
        (false, true) => draw_chart!(
            root,
            path,
            title,
            x_label,
            y_label,
            x0..x1,
            (y0..y1).log_scale(),
            false,
            true,
            geoms,
            series
        ),
        (true, true) => draw_chart!(
            root,
            path,
            title,
            x_label,
            y_label,
            (x0..x1).log_scale(),
            (y0..y1).log_scale(),
            true,
            true,
            geoms,
            series
        ),
    }
    root.present().map_err(|e| plot_err(path, e))
}

/// Draws `series` into the PNG `path` (1000×700), atomically.
///
/// Errors (never panics): [`Error::Format`] when no series has a drawable point
/// ("nothing to plot") or drawing fails (e.g. no font), [`Error::BadParameter`] for an
/// invalid fixed range, [`Error::Io`] when the directory is missing or unwritable.
pub fn line_plot(
    path: impl AsRef<Path>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    axes: Axes,
) -> Result<()> {
    let path = path.as_ref();
    let probe_x = Axis {
        log: axes.log_x,
        lo: 0.0,
        hi: 1.0,
    };
    let probe_y = Axis {
        log: axes.log_y,
        lo: 0.0,
        hi: 1.0,
    };
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for s in series {
        for &(a, b) in &s.points {
            if let (Some(ta), Some(tb)) = (probe_x.fwd(a), probe_y.fwd(b)) {
                xs.push(ta);
                ys.push(tb);
            }
        }
    }
    if xs.is_empty() {
        return Err(plot_err(
            path,
            format!(
                "nothing to plot: {} series without a finite point{}",
                series.len(),
                if axes.log_x || axes.log_y {
                    " (log axes also need positive values)"
                } else {
                    ""
                }
            ),
        ));
    }
    let x = make_axis("x", axes.log_x, axes.x_range, &xs)?;
    let y = make_axis("y", axes.log_y, axes.y_range, &ys)?;
    let geoms: Vec<Geometry> = series.iter().map(|s| geometry(s, &x, &y)).collect();

    write_png(path, PLOT_SIZE, |root| {
        render(root, path, title, x_label, y_label, series, &geoms, x, y)
    })
}

/// Draws a PNG of `size` pixels with `draw` and writes it to `path` whole (a temporary
/// file, synced, then renamed): the directory must exist, the embedded font is
/// registered first, and a failed drawing leaves no file behind.
pub(crate) fn write_png(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<()>,
) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(Error::io(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "directory does not exist"),
        ));
    }
    register_font().map_err(|e| plot_err(path, e))?;
    let tmp = temp_path_for(path, Some("png"));
    let drawn = {
        let root = BitMapBackend::new(&tmp, size).into_drawing_area();
        draw(&root)
    };
    if let Err(e) = drawn.and_then(|()| sync_file(&tmp)) {
        let _ = std::fs::remove_file(&tmp);
        return Err(e);
    }
    commit_temp(&tmp, path)
}

#[cfg(test)]
#[path = "plot_tests.rs"]
mod tests;
