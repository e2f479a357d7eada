//! Scaling of the default compaction with the number of discs N: the packing
//! generator's own time, then the real job (`scripts/compaction.rhai`) as a subprocess,
//! one (N, seed) at a time.
//!
//!   cargo build --release
//!   cargo run --release -p mpmcd-studies --bin scaling -- [N ...] [--seeds 1,2,3] [--force]
//!       [--runs DIR] [--figures DIR]
//!   cargo run --release -p mpmcd-studies --bin scaling -- --packing-only 3000 10000 [--seeds 1]
//!   cargo run --release -p mpmcd-studies --bin scaling -- --memory 300 [--steps 5]
//!
//! For each N (default 100 300 1000) and seed (default 1) it times `PackingSpec::generate`
//! at the script's defaults (2–4 mm, target fraction 0.9, frictionless preparation), then
//! runs `mpmcd scripts/compaction.rhai --set count=N --set seed=S --set vtk_every=0
//! --out RUNS/nN_sS --force` (the `mpmcd` binary next to this program, target/release)
//! and reads its `history.csv` and `run.json`. One row per (N, seed) goes to
//! `FIGURES/scaling.csv` (default docs/figures), rewritten after each run; rows already
//! there are skipped unless `--force`, so an interrupted study resumes. Columns:
//!
//! - `N`, `seed`, `points` (material points, from the run's plan);
//! - `packing_s`: the packing generator alone (s, wall, in this process);
//! - `steps`, `retries` (failed attempts retried at a smaller step, summed);
//! - `contact_iters_mean`, `contact_iters_max`: NLGS sweeps per recorded step;
//! - `wall_s`: the job's whole wall time (run.json: packing, set-up, steps, output, fits);
//! - `step_s_total`: wall time of the steps, from the `wall_s` column (which counts from
//!   the start of the scene's output): its last value minus its first, over the steps
//!   between (so the first step and the set-up before it are left out);
//! - `us_per_point_step`: `step_s_total` / (steps in it × points) × 10⁶ (µs);
//! - `peak_rss_mb`: the job's peak resident set (run.json `peak_memory_bytes`, MB =
//!   10⁶ B), `bytes_per_point`: the same over the points;
//! - `sigma_090_mpa`, `sigma_095_mpa`: the bottom-wall stress (compression positive)
//!   interpolated at Φ = 0.90 and 0.95 on the first crossing (MPa);
//! - `cpu_s` (user + system of the job), `threads` (run.json), `load_1min` (the
//!   machine's load average when the job started: the cores may be shared).
//!
//! Then `scaling.png`: µs per point-step and contact iterations per step against N, and
//! peak resident memory against the points.
//!
//! `--packing-only N ...` times the generator alone into `scaling_packing.csv` (N, seed,
//! seconds, packing fraction, jammed). `--memory N` builds the default compaction scene
//! of N discs through the Rust API and measures the process's resident set stage by
//! stage (packing, scene, first step, further steps, a checkpoint encoding, a VTK frame:
//! each stage's own peak, from `VmHWM` reset before it through `/proc/self/clear_refs`,
//! Linux only), and `Scene::memory_report` by part; it writes `scaling_memory.csv` and
//! prints both tables.

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use mpmcd::generate::PackingSpec;

/// Default disc counts of the study.
const DEFAULT_COUNTS: [usize; 3] = [100, 300, 1000];
/// Header of scaling.csv.
const HEADER: &str = "N,seed,points,packing_s,steps,retries,contact_iters_mean,\
contact_iters_max,wall_s,step_s_total,us_per_point_step,peak_rss_mb,bytes_per_point,\
sigma_090_mpa,sigma_095_mpa,cpu_s,threads,load_1min";

/// One (N, seed) of the study.
#[derive(Clone, Debug, PartialEq)]
struct Row {
    n: usize,
    seed: u64,
    points: usize,
    packing_s: f64,
    steps: u64,
    retries: u64,
    iters_mean: f64,
    iters_max: f64,
    wall_s: f64,
    step_s_total: f64,
    us_per_point_step: f64,
    peak_rss_mb: f64,
    bytes_per_point: f64,
    sigma_090: f64,
    sigma_095: f64,
    cpu_s: f64,
    threads: usize,
    load_1min: f64,
}

impl Row {
    fn to_csv(&self) -> String {
        format!(
            "{},{},{},{:.3},{},{},{:.1},{},{:.2},{:.2},{:.3},{:.1},{:.0},{:.4},{:.4},{:.2},{},{:.2}",
            self.n,
            self.seed,
            self.points,
            self.packing_s,
            self.steps,
            self.retries,
            self.iters_mean,
            self.iters_max,
            self.wall_s,
            self.step_s_total,
            self.us_per_point_step,
            self.peak_rss_mb,
            self.bytes_per_point,
            self.sigma_090,
            self.sigma_095,
            self.cpu_s,
            self.threads,
            self.load_1min
        )
    }

    fn from_csv(line: &str) -> Option<Row> {
        let f: Vec<&str> = line.trim().split(',').collect();
        if f.len() != HEADER.split(',').count() {
            return None;
        }
        let x = |i: usize| f[i].parse::<f64>().ok();
        Some(Row {
            n: f[0].parse().ok()?,
            seed: f[1].parse().ok()?,
            points: f[2].parse().ok()?,
            packing_s: x(3)?,
            steps: f[4].parse().ok()?,
            retries: f[5].parse().ok()?,
            iters_mean: x(6)?,
            iters_max: x(7)?,
            wall_s: x(8)?,
            step_s_total: x(9)?,
            us_per_point_step: x(10)?,
            peak_rss_mb: x(11)?,
            bytes_per_point: x(12)?,
            sigma_090: x(13)?,
            sigma_095: x(14)?,
            cpu_s: x(15)?,
            threads: f[16].parse().ok()?,
            load_1min: x(17)?,
        })
    }
}

/// The rows of a scaling.csv text (the header and unreadable lines skipped).
fn parse_csv(text: &str) -> Vec<Row> {
    text.lines()
        .filter(|l| !l.starts_with("N,") && !l.trim().is_empty())
        .filter_map(Row::from_csv)
        .collect()
}

fn write_csv(path: &Path, rows: &[Row]) -> mpmcd::Result<()> {
    let mut text = format!("{HEADER}\n");
    for r in rows {
        text += &r.to_csv();
        text.push('\n');
    }
    mpmcd::io::write_atomic(path, text.as_bytes())
}

/// y interpolated linearly at the first crossing of x = `at` (x rising through it);
/// NaN when x never reaches `at` or starts above it.
fn interpolate_at_first_crossing(x: &[f64], y: &[f64], at: f64) -> f64 {
    // The first sample at or beyond `at` (NaN samples never are).
    let Some(i) = x.iter().zip(y).position(|(&xi, _)| xi >= at) else {
        return f64::NAN;
    };
    if i == 0 {
        return if x[0] == at { y[0] } else { f64::NAN };
    }
    let (x0, x1) = (x[i - 1], x[i]);
    if x0.is_nan() {
        return f64::NAN;
    }
    let t = (at - x0) / (x1 - x0);
    y[i - 1] + t * (y[i] - y[i - 1])
}

/// What the study reads from a history.csv.
#[derive(Debug, PartialEq)]
struct History {
    /// Step number of the first and the last row.
    first_step: u64,
    last_step: u64,
    retries: u64,
    iters_mean: f64,
    iters_max: f64,
    /// `wall_s` of the last row minus that of the first (s).
    step_s: f64,
    sigma_090: f64,
    sigma_095: f64,
}

fn parse_history(text: &str) -> Result<History, String> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or("empty history")?
        .trim()
        .split(',')
        .collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or(format!("history.csv has no column `{n}`"))
    };
    let names = [
        "step",
        "retries",
        "contact_iters",
        "wall_s",
        "packing_fraction",
        "stress",
    ];
    let idx: Vec<usize> = names.iter().map(|n| col(n)).collect::<Result<_, _>>()?;
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); names.len()];
    for l in lines.filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = l.trim().split(',').collect();
        for (c, &i) in cols.iter_mut().zip(&idx) {
            c.push(
                f.get(i)
                    .and_then(|s| s.parse::<f64>().ok())
                    .unwrap_or(f64::NAN),
            );
        }
    }
    let [step, retries, iters, wall, phi, stress] = &cols[..] else {
        unreachable!("six columns")
    };
    if step.is_empty() {
        return Err("history.csv has no rows".into());
    }
    let finite = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|x| x.is_finite())
            .collect::<Vec<_>>()
    };
    let it = finite(iters);
    Ok(History {
        first_step: step[0] as u64,
        last_step: step[step.len() - 1] as u64,
        retries: finite(retries).iter().sum::<f64>() as u64,
        iters_mean: it.iter().sum::<f64>() / it.len().max(1) as f64,
        iters_max: it.iter().copied().fold(0.0, f64::max),
        step_s: wall[wall.len() - 1] - wall[0],
        sigma_090: interpolate_at_first_crossing(phi, stress, 0.90) / 1e6,
        sigma_095: interpolate_at_first_crossing(phi, stress, 0.95) / 1e6,
    })
}

/// What the study reads from a run.json.
#[derive(Debug, PartialEq)]
struct RunJson {
    wall_time_s: f64,
    peak_memory_bytes: Option<u64>,
    points: usize,
    threads: usize,
    finished: bool,
}

fn parse_run_json(text: &str) -> Result<RunJson, String> {
    let info: mpmcd::io::RunInfo =
        serde_json::from_str(text).map_err(|e| format!("run.json: {e}"))?;
    let points = info
        .plan
        .details
        .iter()
        .find(|(k, _)| k == "material points")
        .and_then(|(_, v)| v.parse().ok())
        .ok_or("run.json: no \"material points\" in the plan")?;
    Ok(RunJson {
        wall_time_s: info.wall_time_s,
        peak_memory_bytes: info.peak_memory_bytes,
        points,
        threads: info.threads,
        finished: info.status == mpmcd::io::RunStatus::Finished,
    })
}

/// The value in bytes of a `KEY: <n> kB` line of /proc/self/status; None elsewhere.
fn status_bytes(key: &str) -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find_map(|l| l.strip_prefix(key))?;
    let kb: u64 = line.trim().strip_suffix("kB")?.trim().parse().ok()?;
    Some(kb * 1024)
}

/// Resets this process's peak resident set (`VmHWM`) to its current one (Linux ≥ 4.0).
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

fn load_1min() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN)
}

/// User + system CPU seconds of the waited-for children of this process, so far.
fn children_cpu() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

/// The compaction script's packing (its defaults, `count` discs and `seed`).
fn spec(count: usize, seed: u64) -> PackingSpec {
    PackingSpec {
        count,
        seed,
        ..PackingSpec::default()
    }
}

/// Seconds the generator takes for (count, seed), and the packing.
fn time_packing(count: usize, seed: u64) -> mpmcd::Result<(f64, mpmcd::generate::Packing)> {
    let t = Instant::now();
    let (p, _) = spec(count, seed).generate_with_info()?;
    Ok((t.elapsed().as_secs_f64(), p))
}

fn mpmcd_binary() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    // target/<profile>/scaling → target/<profile>/mpmcd
    let bin = exe
        .parent()
        .map(|d| d.join(format!("mpmcd{}", std::env::consts::EXE_SUFFIX)))
        .ok_or("no directory above this program")?;
    if bin.is_file() {
        Ok(bin)
    } else {
        Err(format!(
            "{} not found: build it first (cargo build --release)",
            bin.display()
        ))
    }
}

fn run_job(bin: &Path, runs: &Path, n: usize, seed: u64, packing_s: f64) -> Result<Row, String> {
    let out = runs.join(format!("n{n}_s{seed}"));
    std::fs::create_dir_all(runs).map_err(|e| format!("{}: {e}", runs.display()))?;
    let log_path = runs.join(format!("n{n}_s{seed}.log"));
    let log = std::fs::File::create(&log_path).map_err(|e| e.to_string())?;
    let load = load_1min();
    let cpu0 = children_cpu();
    let status = Command::new(bin)
        .arg("scripts/compaction.rhai")
        .args(["--set", &format!("count={n}")])
        .args(["--set", &format!("seed={seed}")])
        .args(["--set", "vtk_every=0", "--force", "--out"])
        .arg(&out)
        .stdout(log.try_clone().map_err(|e| e.to_string())?)
        .stderr(log)
        .status()
        .map_err(|e| format!("{}: {e}", bin.display()))?;
    let cpu_s = children_cpu() - cpu0;
    if !status.success() {
        return Err(format!(
            "N = {n}, seed {seed}: mpmcd exited with {status} (log: {})",
            log_path.display()
        ));
    }
    let read = |f: &str| {
        std::fs::read_to_string(out.join(f)).map_err(|e| format!("{}: {e}", out.join(f).display()))
    };
    let h = parse_history(&read("history.csv")?)?;
    let j = parse_run_json(&read("run.json")?)?;
    if !j.finished {
        return Err(format!(
            "N = {n}, seed {seed}: run.json does not say Finished"
        ));
    }
    let timed_steps = h.last_step.saturating_sub(h.first_step);
    let peak = j.peak_memory_bytes.map_or(f64::NAN, |b| b as f64);
    Ok(Row {
        n,
        seed,
        points: j.points,
        packing_s,
        steps: h.last_step,
        retries: h.retries,
        iters_mean: h.iters_mean,
        iters_max: h.iters_max,
        wall_s: j.wall_time_s,
        step_s_total: h.step_s,
        us_per_point_step: h.step_s / (timed_steps.max(1) as f64 * j.points.max(1) as f64) * 1e6,
        peak_rss_mb: peak / 1e6,
        bytes_per_point: peak / j.points.max(1) as f64,
        sigma_090: h.sigma_090,
        sigma_095: h.sigma_095,
        cpu_s,
        threads: j.threads,
        load_1min: load,
    })
}

// ---------------------------------------------------------------- figure

/// The embedded font of the library's plots (registered as `sans-serif`).
static FONT_TTF: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

const COLOURS: [plotters::style::RGBColor; 3] = [
    plotters::style::RGBColor(31, 119, 180),
    plotters::style::RGBColor(255, 127, 14),
    plotters::style::RGBColor(44, 160, 44),
];

/// A log tick label: 1, 2, 3 and 5 times a power of ten (every tick when `dense`, for
/// an axis shorter than a decade), the others empty.
fn log_tick(v: f64, dense: bool) -> String {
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
fn log_range(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = vals
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, 0.0f64), |(a, b), v| (a.min(v), b.max(v)));
    (hi > 0.0).then(|| (lo / 1.4, hi * 1.4))
}

/// A series of a panel: label, points, and whether a line joins them.
type PanelSeries = (String, Vec<(f64, f64)>, bool);

/// One log–log panel.
fn panel<DB: plotters::prelude::DrawingBackend>(
    area: &plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[PanelSeries],
) -> Result<(), String> {
    use plotters::prelude::*;
    let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let all = || series.iter().flat_map(|s| s.1.iter().copied());
    let (Some(xr), Some(yr)) = (log_range(all().map(|p| p.0)), log_range(all().map(|p| p.1)))
    else {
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
fn mean_by_n(rows: &[Row], x: impl Fn(&Row) -> f64, f: impl Fn(&Row) -> f64) -> Vec<(f64, f64)> {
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

fn draw_figure(path: &Path, rows: &[Row]) -> Result<(), String> {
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

// ---------------------------------------------------------------- memory by stage

fn rss() -> f64 {
    status_bytes("VmRSS:").map_or(f64::NAN, |b| b as f64)
}

fn hwm() -> f64 {
    status_bytes("VmHWM:").map_or(f64::NAN, |b| b as f64)
}

/// A stage of the memory study: name, resident set after it, its own peak (B).
type Stage = (String, f64, f64);

/// Runs `f` as a stage: the peak is reset before it, read after it.
fn stage<T>(
    stages: &mut Vec<Stage>,
    name: &str,
    f: impl FnOnce() -> mpmcd::Result<T>,
) -> mpmcd::Result<T> {
    let resettable = reset_peak();
    let out = f()?;
    let peak = if resettable { hwm() } else { f64::NAN };
    stages.push((name.to_string(), rss(), peak));
    Ok(out)
}

fn memory_study(count: usize, steps: usize, figures: &Path, runs: &Path) -> mpmcd::Result<()> {
    use mpmcd::compaction_box::{CompactionBox, DEFAULT_CELLS};
    use mpmcd::material::{LinearElastic, Material};
    let mut stages: Vec<Stage> = vec![("start".into(), rss(), hwm())];
    let packing = stage(&mut stages, "packing generated", || {
        spec(count, 1).generate()
    })?;
    // The script's defaults: 12 cells across ⟨d⟩, dt = 0.2 cells of wall travel at 2 m/s.
    let (d_min, d_max, speed) = (2e-3, 4e-3, 2.0);
    let cell = mpmcd::generate::mean_diameter(d_min, d_max) / DEFAULT_CELLS;
    let settings = mpmcd::SolverSettings {
        dt: 0.2 * cell / speed,
        ..Default::default()
    };
    let material = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0)?);
    let mut b = stage(&mut stages, "scene built", || {
        CompactionBox::new(
            &packing,
            d_min,
            d_max,
            DEFAULT_CELLS,
            material,
            settings,
            speed,
        )
    })?;
    let points: usize = b.scene.bodies.iter().map(|x| x.points.len()).sum();
    stage(&mut stages, "first step", || b.scene.step())?;
    stage(&mut stages, &format!("steps 2 to {steps}"), || {
        for _ in 1..steps {
            b.scene.step()?;
        }
        Ok(())
    })?;
    let report = b.scene.memory_report();
    let run = mpmcd::checkpoint::RunState {
        script: "scaling".into(),
        script_abs: "scaling".into(),
        script_hash: String::new(),
        parameters: Vec::new(),
        threads: rayon::current_num_threads(),
        run_until_index: 0,
        scene: 0,
        stage_end: false,
        every: Vec::new(),
        checkpoint_every: None,
        history_rows: 0,
        wall_s: 0.0,
        write_contacts: false,
    };
    let ckpt = stage(&mut stages, "checkpoint encoded", || {
        Ok(mpmcd::checkpoint::encode(&run, &b.scene)?.len())
    })?;
    let vtk_dir = runs.join(format!("memory_n{count}"));
    stage(&mut stages, "VTK frame written", || {
        let mut o = mpmcd::output::Output::create(&vtk_dir, true)?;
        o.write_vtk(&b.scene)
    })?;
    let mut csv = String::from("kind,name,bytes,bytes_per_point,during_step\n");
    println!(
        "{count} discs, {points} material points, {} active nodes, {} contacts, {} sparse \
         bodies, after {steps} steps; checkpoint {:.1} MB",
        report.nodes,
        report.contacts,
        report.sparse_bodies,
        ckpt as f64 / 1e6
    );
    println!("\nresident set by stage (peak: the stage's own high-water mark)\n");
    println!(
        "| stage | resident after (MB) | peak during (MB) | peak B/point |\n|---|---|---|---|"
    );
    for (name, r, p) in &stages {
        println!(
            "| {name} | {:.1} | {:.1} | {:.0} |",
            r / 1e6,
            p / 1e6,
            p / points as f64
        );
        csv += &format!("stage_rss,{name},{r:.0},{:.1},\n", r / points as f64);
        csv += &format!("stage_peak,{name},{p:.0},{:.1},\n", p / points as f64);
    }
    println!(
        "\nheap by part (Scene::memory_report)\n\n{}",
        report.table()
    );
    for p in &report.parts {
        csv += &format!(
            "part,{},{},{:.1},{}\n",
            p.name,
            p.bytes,
            report.per_point(p.bytes),
            p.during_step
        );
    }
    let path = figures.join("scaling_memory.csv");
    mpmcd::io::write_atomic(&path, csv.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}

// ---------------------------------------------------------------- main

fn packing_only(counts: &[usize], seeds: &[u64], figures: &Path, force: bool) -> mpmcd::Result<()> {
    let path = figures.join("scaling_packing.csv");
    let header = "N,seed,packing_s,fraction,jammed";
    let mut lines: Vec<String> = std::fs::read_to_string(&path)
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.starts_with("N,") && !l.trim().is_empty())
        .map(str::to_string)
        .collect();
    for &n in counts {
        for &seed in seeds {
            let key = format!("{n},{seed},");
            if !force && lines.iter().any(|l| l.starts_with(&key)) {
                println!("N = {n}, seed {seed}: in {}, skipped", path.display());
                continue;
            }
            lines.retain(|l| !l.starts_with(&key));
            let t = Instant::now();
            let (p, info) = spec(n, seed).generate_with_info()?;
            let s = t.elapsed().as_secs_f64();
            println!(
                "N = {n}, seed {seed}: packing {s:.2} s, Φ = {:.4}, jammed {}",
                p.packing_fraction(),
                info.jammed
            );
            lines.push(format!(
                "{n},{seed},{s:.3},{:.5},{}",
                p.packing_fraction(),
                info.jammed
            ));
            lines.sort_by_key(|l| {
                let mut f = l.split(',').map(|x| x.parse::<u64>().unwrap_or(0));
                (f.next().unwrap_or(0), f.next().unwrap_or(0))
            });
            let text = format!("{header}\n{}\n", lines.join("\n"));
            mpmcd::io::write_atomic(&path, text.as_bytes())?;
        }
    }
    Ok(())
}

fn usage() -> ! {
    eprintln!(
        "usage: scaling [N ...] [--seeds S,S,...] [--force] [--runs DIR] [--figures DIR]\n       \
         scaling --packing-only N ... [--seeds S,...]\n       scaling --memory N [--steps K]"
    );
    std::process::exit(2)
}

fn main() {
    let mut counts: Vec<usize> = Vec::new();
    let mut seeds: Vec<u64> = vec![1];
    let mut force = false;
    let mut runs = PathBuf::from("out/scaling");
    let mut figures = PathBuf::from("docs/figures");
    let mut packing = false;
    let mut memory: Option<usize> = None;
    let mut steps = 5usize;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = || args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--seeds" => {
                seeds = value()
                    .split(',')
                    .map(|s| s.trim().parse().unwrap_or_else(|_| usage()))
                    .collect()
            }
            "--force" => force = true,
            "--runs" => runs = PathBuf::from(value()),
            "--figures" => figures = PathBuf::from(value()),
            "--packing-only" => packing = true,
            "--memory" => memory = Some(value().parse().unwrap_or_else(|_| usage())),
            "--steps" => steps = value().parse().unwrap_or_else(|_| usage()),
            n => counts.push(n.parse().unwrap_or_else(|_| usage())),
        }
    }
    if counts.is_empty() {
        counts = DEFAULT_COUNTS.to_vec();
    }
    if seeds.is_empty() || counts.contains(&0) || steps == 0 {
        usage();
    }
    if let Err(e) = std::fs::create_dir_all(&figures) {
        eprintln!("{}: {e}", figures.display());
        std::process::exit(1);
    }
    let result = if let Some(n) = memory {
        memory_study(n, steps, &figures, &runs).map_err(|e| e.to_string())
    } else if packing {
        packing_only(&counts, &seeds, &figures, force).map_err(|e| e.to_string())
    } else {
        study(&counts, &seeds, &figures, &runs, force)
    };
    if let Err(e) = result {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn study(
    counts: &[usize],
    seeds: &[u64],
    figures: &Path,
    runs: &Path,
    force: bool,
) -> Result<(), String> {
    let bin = mpmcd_binary()?;
    let csv = figures.join("scaling.csv");
    let png = figures.join("scaling.png");
    let mut rows = parse_csv(&std::fs::read_to_string(&csv).unwrap_or_default());
    for &n in counts {
        for &seed in seeds {
            if !force && rows.iter().any(|r| r.n == n && r.seed == seed) {
                println!("N = {n}, seed {seed}: in {}, skipped", csv.display());
                continue;
            }
            let (packing_s, _) = time_packing(n, seed).map_err(|e| e.to_string())?;
            print!("N = {n}, seed {seed}: packing {packing_s:.2} s; running the job ... ");
            let _ = std::io::stdout().flush();
            let row = run_job(&bin, runs, n, seed, packing_s)?;
            println!(
                "{} steps, {:.0} s wall, {:.2} µs per point-step, {:.0} MB peak, σ(0.90) = {:.3} MPa",
                row.steps, row.wall_s, row.us_per_point_step, row.peak_rss_mb, row.sigma_090
            );
            rows.retain(|r| !(r.n == n && r.seed == seed));
            rows.push(row);
            rows.sort_by_key(|r| (r.n, r.seed));
            write_csv(&csv, &rows).map_err(|e| e.to_string())?;
            draw_figure(&png, &rows)?;
        }
    }
    draw_figure(&png, &rows)?;
    println!("wrote {} and {}", csv.display(), png.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sigma_is_interpolated_at_the_first_crossing() {
        let phi = [0.85, 0.88, 0.92, 0.96, 0.94, 0.97];
        let sig = [0.0, 1.0e5, 3.0e5, 7.0e5, 6.0e5, 9.0e5];
        // Halfway between 0.88 and 0.92.
        let s = interpolate_at_first_crossing(&phi, &sig, 0.90);
        assert!((s - 2.0e5).abs() < 1e-6, "{s}");
        // The first crossing of 0.95 is between 0.92 and 0.96, not the later one.
        let s = interpolate_at_first_crossing(&phi, &sig, 0.95);
        assert!((s - 6.0e5).abs() < 1e-6, "{s}");
        // An exact sample, one beyond the end, one before the start.
        assert_eq!(interpolate_at_first_crossing(&phi, &sig, 0.96), 7.0e5);
        assert!(interpolate_at_first_crossing(&phi, &sig, 0.98).is_nan());
        assert!(interpolate_at_first_crossing(&phi, &sig, 0.80).is_nan());
        assert!(interpolate_at_first_crossing(&[], &[], 0.9).is_nan());
        // A NaN sample is passed over, not interpolated through.
        let s =
            interpolate_at_first_crossing(&[0.8, f64::NAN, 0.89, 0.91], &[0.0, 5.0, 1.0, 3.0], 0.9);
        assert!((s - 2.0).abs() < 1e-12, "{s}");
    }

    const HISTORY: &str = "step,time,dt,retries,newton_iters,contact_iters,wall_s,coordination,packing_fraction,stress\n\
        1,2.4e-5,2.4e-5,0,1,10,0.50,0,0.85,0\n\
        2,4.8e-5,2.4e-5,1,1,30,0.75,0,0.89,1e5\n\
        3,6.0e-5,1.2e-5,0,1,20,1.00,0,0.91,3e5\n\
        4,8.4e-5,2.4e-5,0,1,60,1.50,4,0.96,8e5\n";

    #[test]
    fn history_columns_are_read_by_name() {
        let h = parse_history(HISTORY).unwrap();
        assert_eq!(h.first_step, 1);
        assert_eq!(h.last_step, 4);
        assert_eq!(h.retries, 1);
        assert_eq!(h.iters_mean, 30.0);
        assert_eq!(h.iters_max, 60.0);
        assert!((h.step_s - 1.0).abs() < 1e-12);
        assert!((h.sigma_090 - 0.2).abs() < 1e-12, "{}", h.sigma_090);
        assert!((h.sigma_095 - 0.7).abs() < 1e-12, "{}", h.sigma_095);
        assert!(parse_history("").is_err());
        assert!(parse_history("step,wall_s\n1,0.5\n").is_err());
        assert!(parse_history(HISTORY.lines().next().unwrap()).is_err());
    }

    #[test]
    fn run_json_gives_points_peak_and_status() {
        let mut info = mpmcd::io::RunInfo::new("scripts/compaction.rhai", b"");
        info.plan.details = vec![("material points".into(), "141276".into())];
        info.wall_time_s = 162.0;
        info.peak_memory_bytes = Some(920_000_000);
        info.threads = 2;
        info.status = mpmcd::io::RunStatus::Finished;
        let j = parse_run_json(&info.to_json().unwrap()).unwrap();
        assert_eq!(
            j,
            RunJson {
                wall_time_s: 162.0,
                peak_memory_bytes: Some(920_000_000),
                points: 141_276,
                threads: 2,
                finished: true,
            }
        );
        info.plan.details.clear();
        assert!(parse_run_json(&info.to_json().unwrap()).is_err());
        assert!(parse_run_json("{").is_err());
    }

    #[test]
    fn csv_rows_round_trip_and_bad_lines_are_skipped() {
        let row = Row {
            n: 300,
            seed: 2,
            points: 141_276,
            packing_s: 1.234,
            steps: 197,
            retries: 0,
            iters_mean: 353.5,
            iters_max: 1528.0,
            wall_s: 162.25,
            step_s_total: 150.5,
            us_per_point_step: 5.432,
            peak_rss_mb: 920.5,
            bytes_per_point: 6516.0,
            sigma_090: 0.3812,
            sigma_095: f64::NAN,
            cpu_s: 278.5,
            threads: 2,
            load_1min: 3.25,
        };
        let text = format!("{HEADER}\n{}\n\nN,seed\n1,2,3\n", row.to_csv());
        let back = parse_csv(&text);
        assert_eq!(back.len(), 1);
        assert!(back[0].sigma_095.is_nan());
        // NaN ≠ NaN, so compare the printed rows.
        assert_eq!(format!("{:?}", back[0]), format!("{row:?}"));
        assert!(parse_csv("").is_empty());
    }

    #[test]
    fn log_ticks_label_one_two_three_five() {
        assert_eq!(log_tick(100.0, false), "100");
        assert_eq!(log_tick(2000.0, false), "2000");
        assert_eq!(log_tick(0.5, false), "0.5");
        assert_eq!(log_tick(300.0, false), "300");
        assert_eq!(log_tick(400.0, false), "");
        assert_eq!(log_tick(400.0, true), "400");
        assert_eq!(log_tick(6.0, true), "6");
        assert_eq!(log_tick(0.0, true), "");
    }
}
