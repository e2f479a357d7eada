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
use std::time::Instant;

mod figure;
mod memory;
mod runs;
mod table;

use figure::draw_figure;
use memory::memory_study;
use runs::{mpmcd_binary, run_job, spec, time_packing};
use table::{parse_csv, write_csv};

/// Default disc counts of the study.
const DEFAULT_COUNTS: [usize; 3] = [100, 300, 1000];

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
mod tests;
