//! What accuracy costs: runs the shipped scripts through the `mpmcd` binary over a grid of
//! resolutions (cells across a diameter) and time steps (multiples of the explicit limit
//! cell/c_p), and measures each run's error against the finest, smallest-step run of its
//! case (for the compaction a finer resolution run at that step alone), together with its
//! wall and CPU time.
//!
//!   cargo build --release && cargo run --release -p mpmcd-studies --bin accuracy -- [--quick] [--out DIR]
//!
//! Run it from the repository root (it runs `scripts/*.rhai` by relative path).
//! Options: `--quick` (a small grid, about a minute), `--out DIR` (default
//! `out/accuracy`), `--bin PATH` (the mpmcd binary; default: the one next to this
//! program, i.e. `target/release/mpmcd`), `--threads N` (passed to mpmcd, default 2),
//! `--case NAME` (only this case; repeatable), `--max-cells N` (leave out the resolutions
//! above N, for a cheaper study: the reference is then the finest one left), `--time wall|cpu` (abscissa of the figures,
//! default wall), `--replot` (no runs: redraw the figures from `DIR/accuracy.csv`, e.g.
//! after concatenating the CSVs of studies run case by case).
//!
//! Cases:
//! - `disc_elastic`: `scripts/single_disc.rhai`, E = 10 MPa, ν = 0.45; curve σyy(ε).
//! - `disc_plastic`: the same disc, von Mises with σy = 0.4 MPa, H = 1 MPa; curve σyy(ε).
//! - `compaction30`: `scripts/compaction.rhai --set count=30`, elastic; curve σ(Φ).
//!
//! Error of a run: relative L2 distance of its curve to the reference curve (the finest
//! resolution at the smallest time step of the case: 16 cells for `compaction30`), both interpolated linearly on a
//! common uniform abscissa over the range both runs cover (see [`relative_l2`]).
//!
//! Writes, after each case, `accuracy.csv` (case, cells, dt (s), dt/explicit limit, error, wall_s, cpu_s
//! (user + system of the mpmcd process), steps, status), `accuracy.png` (error against
//! wall time, log-log, one curve per case and resolution along the time steps) and one
//! `accuracy_<case>.png` per case. Each run's own output stays under `DIR/runs/`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use mpmcd::io::plot::{line_plot, Axes, Series, SeriesStyle};

/// Material of all cases (the scripts' defaults, passed explicitly so that the explicit
/// limit computed here is the one of the run): E (Pa), ν (-), ρ (kg/m³).
const E: f64 = 10.0e6;
const NU: f64 = 0.45;
const RHO: f64 = 1000.0;
/// Disc diameter of single_disc.rhai (m).
const DISC_D: f64 = 0.06;
/// Mean diameter of compaction.rhai's 2–4 mm d⁻² law (m).
fn compaction_d_mean() -> f64 {
    mpmcd::generate::mean_diameter(2e-3, 4e-3)
}

/// P-wave speed of plane strain, c_p = sqrt(E(1−ν)/(ρ(1+ν)(1−2ν))) (m/s).
pub fn p_wave_speed(e: f64, nu: f64, rho: f64) -> f64 {
    (e * (1.0 - nu) / (rho * (1.0 + nu) * (1.0 - 2.0 * nu))).sqrt()
}

/// Linear interpolation of the polyline `(x, y)` (x increasing) at `t` within its range.
fn interp(x: &[f64], y: &[f64], t: f64) -> f64 {
    let i = x.partition_point(|&v| v < t);
    if i == 0 {
        return y[0];
    }
    if i >= x.len() {
        return y[x.len() - 1];
    }
    let (x0, x1) = (x[i - 1], x[i]);
    if x1 <= x0 {
        return y[i];
    }
    y[i - 1] + (y[i] - y[i - 1]) * (t - x0) / (x1 - x0)
}

/// Keeps the points whose abscissa strictly exceeds every earlier one, so that the curve
/// can be interpolated (a recorded Φ can step back by round-off when nothing moves).
pub fn monotone(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let (mut xo, mut yo) = (Vec::new(), Vec::new());
    for (&a, &b) in x.iter().zip(y) {
        if a.is_finite() && b.is_finite() && xo.last().is_none_or(|&l| a > l) {
            xo.push(a);
            yo.push(b);
        }
    }
    (xo, yo)
}

/// Relative L2 distance of curve `(x, y)` to the reference `(xr, yr)`:
/// sqrt(Σ (y(t) − yr(t))²) / sqrt(Σ yr(t)²) over `n` uniform abscissae t spanning the
/// range both curves cover, each curve interpolated linearly (abscissae increasing).
/// `None` when the curves share no range or the reference is zero there.
pub fn relative_l2(x: &[f64], y: &[f64], xr: &[f64], yr: &[f64], n: usize) -> Option<f64> {
    if x.len() < 2 || xr.len() < 2 || n < 2 {
        return None;
    }
    let lo = x[0].max(xr[0]);
    let hi = x[x.len() - 1].min(xr[xr.len() - 1]);
    if hi <= lo {
        return None;
    }
    let (mut num, mut den) = (0.0, 0.0);
    for k in 0..n {
        let t = lo + (hi - lo) * k as f64 / (n - 1) as f64;
        let d = interp(x, y, t) - interp(xr, yr, t);
        let r = interp(xr, yr, t);
        num += d * d;
        den += r * r;
    }
    (den > 0.0).then(|| (num / den).sqrt())
}

/// Points of the common abscissa for the error.
const SAMPLES: usize = 400;

struct Case {
    name: &'static str,
    script: &'static str,
    /// Diameter that `cells` divides (m).
    diameter: f64,
    sets: Vec<(&'static str, String)>,
    /// The script's `cells` parameter is an integer (typed like its default).
    integer_cells: bool,
    /// History columns: abscissa, ordinate.
    x: &'static str,
    y: &'static str,
    cells: Vec<f64>,
    ratios: Vec<f64>,
    /// A finer resolution run at the smallest ratio only, as the reference (when it is
    /// within `--max-cells`); else the finest of `cells` is.
    reference_cells: Option<f64>,
}

struct Run {
    case: String,
    cells: f64,
    dt: f64,
    ratio: f64,
    wall: f64,
    cpu: f64,
    steps: usize,
    status: String,
    curve: Option<(Vec<f64>, Vec<f64>)>,
    error: f64,
}

/// User + system CPU seconds of the waited-for children of this process, so far.
fn children_cpu() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

/// Two columns of a history.csv, by name.
fn read_columns(path: &Path, x: &str, y: &str) -> Result<(Vec<f64>, Vec<f64>, usize), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty history")?.split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or(format!("no column {n}"))
    };
    let (ix, iy) = (col(x)?, col(y)?);
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let p = |i: usize| {
            f.get(i)
                .and_then(|s| s.parse::<f64>().ok())
                .unwrap_or(f64::NAN)
        };
        xs.push(p(ix));
        ys.push(p(iy));
    }
    let n = xs.len();
    Ok((xs, ys, n))
}

fn run_one(bin: &Path, out: &Path, threads: usize, case: &Case, cells: f64, ratio: f64) -> Run {
    let limit = case.diameter / cells / p_wave_speed(E, NU, RHO);
    let dt = ratio * limit;
    let dir = out
        .join("runs")
        .join(format!("{}_c{}_r{}", case.name, cells, ratio));
    let mut cmd = Command::new(bin);
    cmd.arg(case.script)
        .arg("--out")
        .arg(&dir)
        .args(["--force", "--quiet", "--threads", &threads.to_string()])
        .args([
            "--set",
            &if case.integer_cells {
                format!("cells={}", cells as i64)
            } else {
                format!("cells={cells:?}")
            },
        ])
        .args(["--set", &format!("dt={dt:e}")]);
    for (k, v) in &case.sets {
        cmd.args(["--set", &format!("{k}={v}")]);
    }
    cmd.stdout(std::process::Stdio::null());
    let cpu0 = children_cpu();
    let t0 = Instant::now();
    let res = cmd.output();
    let wall = t0.elapsed().as_secs_f64();
    let cpu = children_cpu() - cpu0;
    let mut status = match &res {
        Ok(o) if o.status.success() => "ok".to_string(),
        Ok(o) => {
            let err = String::from_utf8_lossy(&o.stderr);
            let line = err
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .unwrap_or("");
            format!("failed ({}): {}", o.status, line.replace(',', ";"))
        }
        Err(e) => format!("not started: {e}"),
    };
    let (curve, steps) = match read_columns(&dir.join("history.csv"), case.x, case.y) {
        Ok((x, y, n)) => (Some(monotone(&x, &y)), n),
        Err(e) => {
            if status == "ok" {
                status = format!("no curve: {e}");
            }
            (None, 0)
        }
    };
    eprintln!(
        "{:14} cells {:>4} dt {:.3e} s ({:>5} × explicit) {:6.1} s wall {:6.1} s cpu {:>6} steps  {}",
        case.name, cells, dt, ratio, wall, cpu, steps, status
    );
    Run {
        case: case.name.to_string(),
        cells,
        dt,
        ratio,
        wall,
        cpu,
        steps,
        status,
        curve: if res.as_ref().is_ok_and(|o| o.status.success()) {
            curve
        } else {
            None
        },
        error: f64::NAN,
    }
}

fn cases(quick: bool, only: &[String]) -> Vec<Case> {
    let disc = |name, sets: Vec<(&'static str, String)>, cells: Vec<f64>, ratios: Vec<f64>| Case {
        name,
        script: "scripts/single_disc.rhai",
        diameter: DISC_D,
        sets,
        integer_cells: true,
        x: "strain_yy",
        y: "stress_yy",
        cells,
        ratios,
        reference_cells: None,
    };
    let material = vec![
        ("E", format!("{E:e}")),
        ("nu", format!("{NU:?}")),
        ("rho", format!("{RHO:?}")),
        // No VTK snapshots mid-run: they are output, not part of what is measured.
        ("vtk_every", "10.0".to_string()),
    ];
    let plastic: Vec<(&'static str, String)> = material
        .iter()
        .cloned()
        .chain([("yield_stress", "4e5".into()), ("H", "1e6".into())])
        .collect();
    let comp_sets: Vec<(&'static str, String)> = material
        .iter()
        .cloned()
        .chain([("count", "30".into()), ("vtk_every", "10.0".into())])
        .collect();
    let all = if quick {
        vec![
            disc(
                "disc_elastic",
                material.clone(),
                vec![8.0, 12.0, 16.0],
                vec![2.0, 10.0, 50.0],
            ),
            disc("disc_plastic", plastic, vec![8.0, 12.0], vec![2.0, 10.0]),
            Case {
                name: "compaction30",
                script: "scripts/compaction.rhai",
                diameter: compaction_d_mean(),
                sets: comp_sets.clone(),
                integer_cells: false,
                x: "packing_fraction",
                y: "stress",
                cells: vec![3.0, 4.0],
                ratios: vec![2.0, 10.0],
                reference_cells: None,
            },
        ]
    } else {
        vec![
            disc(
                "disc_elastic",
                material.clone(),
                vec![8.0, 12.0, 16.0, 24.0, 32.0],
                vec![1.0, 3.0, 10.0, 30.0, 100.0],
            ),
            disc(
                "disc_plastic",
                plastic,
                vec![8.0, 12.0, 16.0, 24.0],
                vec![1.0, 3.0, 10.0, 30.0, 100.0],
            ),
            Case {
                name: "compaction30",
                script: "scripts/compaction.rhai",
                diameter: compaction_d_mean(),
                sets: comp_sets,
                integer_cells: false,
                x: "packing_fraction",
                y: "stress",
                cells: vec![4.0, 6.0, 8.0, 12.0],
                ratios: vec![1.0, 3.0, 10.0, 20.0, 30.0, 100.0],
                // 12 cells is the shipped default; its own error needs a finer reference.
                reference_cells: Some(16.0),
            },
        ]
    };
    all.into_iter()
        .filter(|c| only.is_empty() || only.iter().any(|o| o == c.name))
        .collect()
}

fn main() {
    let mut quick = false;
    let mut out = PathBuf::from("out/accuracy");
    let mut threads = 2usize;
    let mut only = Vec::new();
    let mut replot = false;
    let mut max_cells = f64::INFINITY;
    let mut time = TimeAxis::Wall;
    let exe = std::env::current_exe().expect("path of this executable");
    // target/release/accuracy → target/release/mpmcd
    let mut bin = exe
        .parent()
        .map(|p| p.join("mpmcd"))
        .unwrap_or_else(|| PathBuf::from("mpmcd"));
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = |name: &str| {
            args.next().unwrap_or_else(|| {
                eprintln!("{name} needs a value");
                std::process::exit(2)
            })
        };
        match a.as_str() {
            "--quick" => quick = true,
            "--out" => out = PathBuf::from(val("--out")),
            "--bin" => bin = PathBuf::from(val("--bin")),
            "--threads" => {
                threads = val("--threads").parse().unwrap_or_else(|_| {
                    eprintln!("--threads: expected a positive integer");
                    std::process::exit(2)
                })
            }
            "--case" => only.push(val("--case")),
            "--replot" => replot = true,
            "--max-cells" => {
                max_cells = val("--max-cells").parse().unwrap_or_else(|_| {
                    eprintln!("--max-cells: expected a number");
                    std::process::exit(2)
                })
            }
            "--time" => {
                time = match val("--time").as_str() {
                    "wall" => TimeAxis::Wall,
                    "cpu" => TimeAxis::Cpu,
                    other => {
                        eprintln!("--time {other}: allowed wall or cpu");
                        std::process::exit(2)
                    }
                }
            }
            _ => {
                eprintln!(
                    "usage: accuracy [--quick] [--out DIR] [--bin PATH] [--threads N] [--case NAME]... [--max-cells N] [--time wall|cpu] [--replot]"
                );
                std::process::exit(2)
            }
        }
    }
    if replot {
        write_plots(&read_csv(&out.join("accuracy.csv")), &out, time);
        return;
    }
    if !bin.exists() {
        eprintln!(
            "mpmcd binary not found at {} (build it with `cargo build --release`, or pass --bin)",
            bin.display()
        );
        std::process::exit(2);
    }
    std::fs::create_dir_all(&out).expect("create the output directory");
    let t_all = Instant::now();
    let mut runs: Vec<Run> = Vec::new();
    for case in cases(quick, &only) {
        let first = runs.len();
        // Finest resolution first at the smallest step: the reference of the case.
        let mut cells: Vec<f64> = case
            .cells
            .iter()
            .copied()
            .filter(|&c| c <= max_cells)
            .collect();
        cells.reverse();
        if cells.is_empty() {
            continue;
        }
        if let Some(rc) = case.reference_cells.filter(|&rc| rc <= max_cells) {
            runs.push(run_one(&bin, &out, threads, &case, rc, case.ratios[0]));
        }
        for &c in &cells {
            for &r in &case.ratios {
                runs.push(run_one(&bin, &out, threads, &case, c, r));
            }
        }
        let reference = runs[first].curve.clone();
        for r in &mut runs[first..] {
            if let (Some((x, y)), Some((xr, yr))) = (&r.curve, &reference) {
                r.error = relative_l2(x, y, xr, yr, SAMPLES).unwrap_or(f64::NAN);
            }
        }
        // After each case, so that an interrupted study keeps what it has measured.
        write_csv(&runs, &out);
        write_plots(&runs, &out, time);
        eprintln!("wrote {}", out.join("accuracy.csv").display());
    }
    eprintln!("all runs: {:.0} s wall", t_all.elapsed().as_secs_f64());
}

/// Which time the figures put on their abscissa.
#[derive(Clone, Copy, PartialEq)]
enum TimeAxis {
    Wall,
    Cpu,
}

fn write_csv(runs: &[Run], out: &Path) {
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
fn read_csv(path: &Path) -> Vec<Run> {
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

fn write_plots(runs: &[Run], out: &Path, time: TimeAxis) {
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
            "Error against {what} time (each curve: dt from 100× down to 1× the explicit limit)"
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
            &format!("{c}: error against {what} time (dt from 100× down to 1× explicit)"),
            x_label,
            y_label,
            &series_of(Some(c)),
            axes,
        ) {
            eprintln!("accuracy_{c}.png: {e}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(n: usize, lo: f64, hi: f64) -> Vec<f64> {
        (0..n)
            .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
            .collect()
    }

    #[test]
    fn relative_l2_of_known_curves() {
        // y = x² against y = x² (1 + ε): the relative L2 distance is exactly ε whatever the
        // sampling, so 1e-12 is round-off only.
        let x = grid(101, 0.0, 1.0);
        let y: Vec<f64> = x.iter().map(|t| t * t).collect();
        let y2: Vec<f64> = y.iter().map(|v| v * 1.03).collect();
        let e = relative_l2(&x, &y2, &x, &y, 400).unwrap();
        assert!((e - 0.03).abs() < 1e-12, "{e}");
        // A constant offset c on y = 1 over [0, 1] gives exactly c.
        let one = vec![1.0; 101];
        let off: Vec<f64> = one.iter().map(|v| v + 0.2).collect();
        let e = relative_l2(&x, &off, &x, &one, 400).unwrap();
        assert!((e - 0.2).abs() < 1e-12, "{e}");
    }

    #[test]
    fn interpolation_on_different_abscissae() {
        // sin on a coarse grid against sin on a fine one over [0, π/2]: linear
        // interpolation with spacing h = π/40 errs by ½|f''|s(h − s), whose rms over a cell
        // is |f''|h²/√120; with f'' = −sin that is h²/√120 ≈ 5.6e-4 relative, below 1e-3.
        // Against cos the distance is sqrt((π/2 − 1)/(π/4)) ≈ 0.853 (∫(cos − sin)² and
        // ∫sin² by hand); uniform sampling of 1000 points errs by O(1/1000) of it.
        let xf = grid(2001, 0.0, std::f64::consts::FRAC_PI_2);
        let yf: Vec<f64> = xf.iter().map(|t| t.sin()).collect();
        let xc = grid(21, 0.0, std::f64::consts::FRAC_PI_2);
        let yc: Vec<f64> = xc.iter().map(|t| t.sin()).collect();
        let e = relative_l2(&xc, &yc, &xf, &yf, 1000).unwrap();
        assert!(e < 1e-3, "{e}");
        let ycos: Vec<f64> = xc.iter().map(|t| t.cos()).collect();
        let e = relative_l2(&xc, &ycos, &xf, &yf, 1000).unwrap();
        let exact = ((std::f64::consts::FRAC_PI_2 - 1.0) / std::f64::consts::FRAC_PI_4).sqrt();
        assert!((e - exact).abs() < 0.01, "{e} against {exact}");
    }

    #[test]
    fn only_the_shared_range_counts() {
        // The run covers [0, 0.5] of a reference over [0, 1]; outside that range the run
        // differs wildly, inside it equals the reference: the error is round-off.
        let xr = grid(101, 0.0, 1.0);
        let yr: Vec<f64> = xr.iter().map(|t| 1.0 + t).collect();
        let x = grid(51, 0.0, 0.5);
        let y: Vec<f64> = x.iter().map(|t| 1.0 + t).collect();
        assert!(relative_l2(&x, &y, &xr, &yr, 300).unwrap() < 1e-12);
        // Disjoint ranges have no error at all.
        let x2 = grid(11, 2.0, 3.0);
        assert!(relative_l2(&x2, &y[..11], &xr, &yr, 300).is_none());
    }

    #[test]
    fn monotone_drops_steps_back_and_non_finite() {
        let (x, y) = monotone(
            &[0.1, 0.2, 0.2, 0.15, f64::NAN, 0.3],
            &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
        );
        assert_eq!(x, vec![0.1, 0.2, 0.3]);
        assert_eq!(y, vec![1.0, 2.0, 6.0]);
    }

    #[test]
    fn p_wave_speed_of_the_scripts_material() {
        // E(1−ν)/(ρ(1+ν)(1−2ν)) = 10e6·0.55/(1000·1.45·0.1) = 37931 m²/s² by hand.
        assert!((p_wave_speed(10e6, 0.45, 1000.0) - 37931.034f64.sqrt()).abs() < 1e-3);
    }
}
