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
//! - `disc_slow`, `compaction30_slow`: the elastic disc (to ε = 0.10) and the compaction
//!   under a 0.02 m/s wall, at 1× to 2000× the explicit limit (full grid only).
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
use std::time::Instant;

mod cases;
mod error;
mod output;
mod runs;

use cases::{cases, Case};
use error::{relative_l2, SAMPLES};
use output::{read_csv, write_csv, write_plots, TimeAxis};
use runs::{run_one, Run};

/// The command line.
struct Options {
    quick: bool,
    out: PathBuf,
    bin: PathBuf,
    threads: usize,
    only: Vec<String>,
    replot: bool,
    max_cells: f64,
    time: TimeAxis,
}

/// Prints `message` and exits with status 2 (a bad command line).
fn fail(message: &str) -> ! {
    eprintln!("{message}");
    std::process::exit(2)
}

fn parse_args() -> Options {
    let exe = std::env::current_exe().expect("path of this executable");
    let mut o = Options {
        quick: false,
        out: PathBuf::from("out/accuracy"),
        // target/release/accuracy → target/release/mpmcd
        bin: exe
            .parent()
            .map(|p| p.join("mpmcd"))
            .unwrap_or_else(|| PathBuf::from("mpmcd")),
        threads: 2,
        only: Vec::new(),
        replot: false,
        max_cells: f64::INFINITY,
        time: TimeAxis::Wall,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut val = |name: &str| {
            args.next()
                .unwrap_or_else(|| fail(&format!("{name} needs a value")))
        };
        match a.as_str() {
            "--quick" => o.quick = true,
            "--out" => o.out = PathBuf::from(val("--out")),
            "--bin" => o.bin = PathBuf::from(val("--bin")),
            "--threads" => {
                o.threads = val("--threads")
                    .parse()
                    .unwrap_or_else(|_| fail("--threads: expected a positive integer"))
            }
            "--case" => o.only.push(val("--case")),
            "--replot" => o.replot = true,
            "--max-cells" => {
                o.max_cells = val("--max-cells")
                    .parse()
                    .unwrap_or_else(|_| fail("--max-cells: expected a number"))
            }
            "--time" => {
                o.time = match val("--time").as_str() {
                    "wall" => TimeAxis::Wall,
                    "cpu" => TimeAxis::Cpu,
                    other => fail(&format!("--time {other}: allowed wall or cpu")),
                }
            }
            _ => fail(
                "usage: accuracy [--quick] [--out DIR] [--bin PATH] [--threads N] [--case NAME]... [--max-cells N] [--time wall|cpu] [--replot]",
            ),
        }
    }
    o
}

/// Runs one case onto `runs` (finest resolution first at the smallest step: the
/// reference of the case) and sets each run's error against that reference.
fn run_case(o: &Options, case: &Case, runs: &mut Vec<Run>) {
    let first = runs.len();
    let mut cells: Vec<f64> = case
        .cells
        .iter()
        .copied()
        .filter(|&c| c <= o.max_cells)
        .collect();
    cells.reverse();
    if cells.is_empty() {
        return;
    }
    if let Some(rc) = case.reference_cells.filter(|&rc| rc <= o.max_cells) {
        runs.push(run_one(&o.bin, &o.out, o.threads, case, rc, case.ratios[0]));
    }
    for &c in &cells {
        for &r in &case.ratios {
            runs.push(run_one(&o.bin, &o.out, o.threads, case, c, r));
        }
    }
    let reference = runs[first].curve.clone();
    for r in &mut runs[first..] {
        if let (Some((x, y)), Some((xr, yr))) = (&r.curve, &reference) {
            r.error = relative_l2(x, y, xr, yr, SAMPLES).unwrap_or(f64::NAN);
        }
    }
    // After each case, so that an interrupted study keeps what it has measured.
    write_output(&o.out, runs, o.time);
}

fn write_output(out: &Path, runs: &[Run], time: TimeAxis) {
    write_csv(runs, out);
    write_plots(runs, out, time);
    eprintln!("wrote {}", out.join("accuracy.csv").display());
}

fn main() {
    let o = parse_args();
    if o.replot {
        write_plots(&read_csv(&o.out.join("accuracy.csv")), &o.out, o.time);
        return;
    }
    if !o.bin.exists() {
        fail(&format!(
            "mpmcd binary not found at {} (build it with `cargo build --release`, or pass --bin)",
            o.bin.display()
        ));
    }
    std::fs::create_dir_all(&o.out).expect("create the output directory");
    let t_all = Instant::now();
    let mut runs: Vec<Run> = Vec::new();
    for case in cases(o.quick, &o.only) {
        run_case(&o, &case, &mut runs);
    }
    eprintln!("all runs: {:.0} s wall", t_all.elapsed().as_secs_f64());
}

#[cfg(test)]
mod tests;
