//! accuracy.csv and the figures, written after each case and read back by `--replot`.

use std::path::Path;

use mpmcd::io::plot::{line_plot, Axes, Series, SeriesStyle};

use crate::runs::Run;

/// Which time the figures put on their abscissa.
#[derive(Clone, Copy, PartialEq)]
pub(crate) enum TimeAxis {
    Wall,
    Cpu,
}

pub(crate) fn write_csv(runs: &[Run], out: &Path) {
    let mut csv = String::from("case,cells,dt,dt_over_explicit,error,wall_s,cpu_s,steps,status\n");
    for r in runs {
        csv += &format!(
            "{},{},{:e},{},{:.6e},{:.3},{:.3},{},{}\n",
            r.case, r.cells, r.dt, r.ratio, r.error, r.wall, r.cpu, r.steps, r.status
        );
    }
    mpmcd::io::atomic::write_atomic(out.join("accuracy.csv"), csv.as_bytes())
        .expect("write accuracy.csv");
}

/// Runs back from an accuracy.csv (without their curves), to redraw the figures.
pub(crate) fn read_csv(path: &Path) -> Vec<Run> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        eprintln!("{}: {e}", path.display());
        std::process::exit(2)
    });
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty() && !l.starts_with("case,"))
        .map(|l| {
            let f: Vec<&str> = l.splitn(9, ',').collect();
            let num = |i: usize| f.get(i).and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
            Run {
                case: f[0].to_string(),
                cells: num(1),
                dt: num(2),
                ratio: num(3),
                error: num(4),
                wall: num(5),
                cpu: num(6),
                steps: num(7) as usize,
                status: f.get(8).unwrap_or(&"").to_string(),
                curve: None,
            }
        })
        .collect()
}

pub(crate) fn write_plots(runs: &[Run], out: &Path, time: TimeAxis) {
    let t = |r: &Run| {
        if time == TimeAxis::Wall {
            r.wall
        } else {
            r.cpu
        }
    };
    let series_of = |case: Option<&str>| -> Vec<Series> {
        let mut s = Vec::new();
        let mut keys: Vec<(&str, f64)> = runs
            .iter()
            .filter(|r| case.is_none_or(|c| c == r.case))
            .map(|r| (r.case.as_str(), r.cells))
            .collect();
        keys.dedup();
        for (c, cells) in keys {
            // The reference itself (error 0) has no place on a log axis.
            let pts: Vec<(f64, f64)> = runs
                .iter()
                .filter(|r| r.case == c && r.cells == cells && r.error > 0.0)
                .map(|r| (t(r), r.error))
                .collect();
            if !pts.is_empty() {
                let label = if case.is_some() {
                    format!("{cells} cells")
                } else {
                    format!("{c}, {cells} cells")
                };
                s.push(Series::new(label, pts, SeriesStyle::LineAndMarkers));
            }
        }
        s
    };
    let axes = Axes {
        log_x: true,
        log_y: true,
        ..Default::default()
    };
    let x_label = if time == TimeAxis::Wall {
        "wall time per run (s)"
    } else {
        "CPU time per run, user + system (s)"
    };
    let y_label = "relative L2 error against the finest run";
    let what = if time == TimeAxis::Wall {
        "wall"
    } else {
        "CPU"
    };
    if let Err(e) = line_plot(
        out.join("accuracy.png"),
        &format!(
            "Error against {what} time (each curve: dt from {} the explicit limit)",
            step_span(runs, None)
        ),
        x_label,
        y_label,
        &series_of(None),
        axes,
    ) {
        eprintln!("accuracy.png: {e}");
    }
    let mut names: Vec<&str> = runs.iter().map(|r| r.case.as_str()).collect();
    names.dedup();
    for c in names {
        if let Err(e) = line_plot(
            out.join(format!("accuracy_{c}.png")),
            &format!(
                "{c}: error against {what} time (dt from {} explicit)",
                step_span(runs, Some(c))
            ),
            x_label,
            y_label,
            &series_of(Some(c)),
            Axes {
                y_range: decades(runs.iter().filter(|r| r.case == c).map(|r| r.error)),
                ..axes
            },
        ) {
            eprintln!("accuracy_{c}.png: {e}");
        }
    }
}

/// "A× down to B×": the largest and the smallest step of the runs of `case` (all runs
/// when `None`), in multiples of the explicit limit.
fn step_span(runs: &[Run], case: Option<&str>) -> String {
    let ratios = runs
        .iter()
        .filter(|r| case.is_none_or(|c| c == r.case))
        .map(|r| r.ratio);
    match mpmcd_studies::positive_span(ratios) {
        Some((lo, hi)) => format!("{hi}× down to {lo}×"),
        None => "no run".to_string(),
    }
}

pub(crate) use mpmcd_studies::decades;
