//! One run of the `mpmcd` binary, timed, and the curve it recorded.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use crate::cases::{Case, E, NU, RHO};
use crate::error::{monotone, p_wave_speed};

pub(crate) struct Run {
    pub(crate) case: String,
    pub(crate) cells: f64,
    pub(crate) dt: f64,
    pub(crate) ratio: f64,
    pub(crate) wall: f64,
    pub(crate) cpu: f64,
    pub(crate) steps: usize,
    pub(crate) status: String,
    pub(crate) curve: Option<(Vec<f64>, Vec<f64>)>,
    pub(crate) error: f64,
}

/// User + system CPU seconds of the waited-for children of this process, so far.
pub(crate) fn children_cpu() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

/// Two columns of a history.csv, by name, and the run's step count: the last row's `step`
/// (a run recording once per `dt` of time writes fewer rows than steps after a retry), or
/// the number of rows when there is no `step` column.
pub(crate) fn read_columns(
    path: &Path,
    x: &str,
    y: &str,
) -> Result<(Vec<f64>, Vec<f64>, usize), String> {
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
    let is = col("step").ok();
    let (mut xs, mut ys) = (Vec::new(), Vec::new());
    let mut last_step = None;
    for l in lines {
        let f: Vec<&str> = l.split(',').collect();
        let p = |i: usize| {
            f.get(i)
                .and_then(|s| s.parse::<f64>().ok())
                .unwrap_or(f64::NAN)
        };
        xs.push(p(ix));
        ys.push(p(iy));
        if let Some(i) = is {
            last_step = Some(p(i));
        }
    }
    let n = match last_step {
        Some(s) if s.is_finite() && s >= 0.0 => s as usize,
        _ => xs.len(),
    };
    Ok((xs, ys, n))
}

pub(crate) fn run_one(
    bin: &Path,
    out: &Path,
    threads: usize,
    case: &Case,
    cells: f64,
    ratio: f64,
) -> Run {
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
