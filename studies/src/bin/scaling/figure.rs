//! scaling.png: µs per point-step, contact iterations and peak memory against N.

use std::path::Path;

use crate::table::Row;

/// The embedded font of the library's plots (registered as `sans-serif`).
pub(crate) static FONT_TTF: &[u8] = include_bytes!("../../../../assets/fonts/DejaVuSans.ttf");

pub(crate) const COLOURS: [plotters::style::RGBColor; 3] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(44, 160, 44),
];

/// A log tick label: 1, 2, 3 and 5 times a power of ten (every tick when `dense`, for
/// an axis shorter than a decade), the others empty.
pub(crate) fn log_tick(v: f64, dense: bool) -> String {
    if v <= 0.0 || !v.is_finite() {
        return String::new();
    }
    let m = v / 10f64.powf(v.log10().floor());
    if dense
        || [1.0, 2.0, 3.0, 5.0, 10.0]
            .iter()
            .any(|k| (m - k).abs() < 1e-6 * k)
    {
        let digits = (2.0 - v.log10().floor()).clamp(0.0, 6.0) as usize;
        let s = format!("{v:.digits$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        String::new()
    }
}

/// Log range of positive values with a margin of a factor 1.4.
pub(crate) fn log_range(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    mpmcd_studies::positive_span(vals).map(|(lo, hi)| (lo / 1.4, hi * 1.4))
}

/// A series of a panel: label, points, and whether a line joins them.
pub(crate) type PanelSeries = (String, Vec<(f64, f64)>, bool);

/// One log–log panel.
pub(crate) fn panel<DB: plotters::prelude::DrawingBackend>(
    area: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[PanelSeries],
) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let all = || series.iter().flat_map(|s| s.1.iter().copied());
    // y over whole decades, so that values within one decade still get labelled ticks.
    let (Some(xr), Some(yr)) = (
        log_range(all().map(|p| p.0)),
        mpmcd_studies::decades(all().map(|p| p.1)),
    ) else {
        return Ok(());
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 22))
        .margin(15)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale())
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(y_label)
        .x_label_formatter(&|v| log_tick(*v, xr.1 / xr.0 < 10.0))
        .y_label_formatter(&|v| log_tick(*v, yr.1 / yr.0 < 10.0))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        // plotters' default of 10 light lines between log keypoints crowds the last,
        // partial decade into a grey band; 2 keep the 2–9 grid of a whole decade readable.
        .max_light_lines(2)
        .x_labels(6)
        .draw()
        .map_err(e)?;
    for (k, (label, pts, line)) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        if *line {
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(e)?;
        }
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))
            .map_err(e)?
            .label(label.clone())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font(("sans-serif", 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    Ok(())
}

/// Means over the seeds of `f`, per N, in N order (for the lines).
pub(crate) fn mean_by_n(
    rows: &[Row],
    x: impl Fn(&Row) -> f64,
    f: impl Fn(&Row) -> f64,
) -> Vec<(f64, f64)> {
    let mut ns: Vec<usize> = rows.iter().map(|r| r.n).collect();
    ns.sort_unstable();
    ns.dedup();
    ns.iter()
        .map(|&n| {
            let g: Vec<&Row> = rows.iter().filter(|r| r.n == n).collect();
            let m = |h: &dyn Fn(&Row) -> f64| g.iter().map(|r| h(r)).sum::<f64>() / g.len() as f64;
            (m(&x), m(&f))
        })
        .collect()
}

pub(crate) fn draw_figure(path: &Path, rows: &[Row]) -> Result<(), String> {
    use plotters::prelude::*;
    if rows.is_empty() {
        return Ok(());
    }
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT_TTF)
        .map_err(|_| "the embedded font could not be parsed".to_string())?;
    let tmp = mpmcd::io::atomic::temp_path_for(path, Some("png"));
    {
        let root = BitMapBackend::new(&tmp, (1650, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let areas = root.split_evenly((1, 3));
        let n = |r: &Row| r.n as f64;
        let each = |f: &dyn Fn(&Row) -> f64, x: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
            rows.iter().map(|r| (x(r), f(r))).collect()
        };
        panel(
            &areas[0],
            "Step cost per material point",
            "discs N",
            "µs per point-step (wall)",
            &[
                ("each run".into(), each(&|r| r.us_per_point_step, &n), false),
                (
                    "mean over seeds".into(),
                    mean_by_n(rows, n, |r| r.us_per_point_step),
                    true,
                ),
            ],
        )?;
        panel(
            &areas[1],
            "NLGS sweeps per step",
            "discs N",
            "contact iterations per step",
            &[
                (
                    "mean over the run".into(),
                    mean_by_n(rows, n, |r| r.iters_mean),
                    true,
                ),
                (
                    "max over the run".into(),
                    mean_by_n(rows, n, |r| r.iters_max),
                    true,
                ),
            ],
        )?;
        panel(
            &areas[2],
            "Peak resident memory",
            "material points",
            "peak resident set (MB)",
            &[(
                "each run".into(),
                each(&|r| r.peak_rss_mb, &|r| r.points as f64),
                false,
            )],
        )?;
        root.present().map_err(|e| e.to_string())?;
    }
    mpmcd::io::atomic::commit_temp(&tmp, path).map_err(|e| e.to_string())
}
