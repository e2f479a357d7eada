//! One job of the study as a subprocess, and the process measurements around it.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use mpmcd::generate::PackingSpec;

use crate::table::{parse_history, parse_run_json, Row};

/// The value in bytes of a `KEY: <n> kB` line of /proc/self/status; None elsewhere.
pub(crate) fn status_bytes(key: &str) -> Option<u64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find_map(|l| l.strip_prefix(key))?;
    let kb: u64 = line.trim().strip_suffix("kB")?.trim().parse().ok()?;
    Some(kb * 1024)
}

/// Resets this process's peak resident set (`VmHWM`) to its current one (Linux ≥ 4.0).
pub(crate) fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

pub(crate) fn load_1min() -> f64 {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(f64::NAN)
}

/// User + system CPU seconds of the waited-for children of this process, so far.
pub(crate) fn children_cpu() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_CHILDREN, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

/// The compaction script's packing (its defaults, `count` discs and `seed`).
pub(crate) fn spec(count: usize, seed: u64) -> PackingSpec {
    PackingSpec {
        count,
        seed,
        ..PackingSpec::default()
    }
}

/// Seconds the generator takes for (count, seed), and the packing.
pub(crate) fn time_packing(
    count: usize,
    seed: u64,
) -> mpmcd::Result<(f64, mpmcd::generate::Packing)> {
    let t = Instant::now();
    let (p, _) = spec(count, seed).generate_with_info()?;
    Ok((t.elapsed().as_secs_f64(), p))
}

pub(crate) fn mpmcd_binary() -> Result<PathBuf, String> {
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

pub(crate) fn run_job(
    bin: &Path,
    runs: &Path,
    n: usize,
    seed: u64,
    packing_s: f64,
) -> Result<Row, String> {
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
