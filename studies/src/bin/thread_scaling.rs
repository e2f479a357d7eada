//! Thread scaling of a step: the default compaction scene (a jammed packing of 300 elastic
//! discs of 2–4 mm, 12 cells across the mean diameter, dt = 20× the explicit limit
//! (23.7 µs), top wall at 2 m/s, as `scripts/compaction.rhai`) stepped on rayon pools of 1 and 2 threads, with the time of
//! each stage from the scene's stage timers (`Scene::counters`).
//!
//!   cargo run --release -p mpmcd-studies --bin thread_scaling -- [--count N] [--steps N] [--threads 1,2] [--out DIR]
//!
//! Writes `thread_scaling.csv` (threads, stage, seconds per step (wall), speedup against
//! 1 thread, and for the whole step the process CPU seconds per step) and
//! `thread_scaling.png` (speedup against threads, whole step and each stage above 1% of
//! it, with the ideal line). Default output directory: `out/thread_scaling`.

use std::path::{Path, PathBuf};

use mpmcd::compaction_box::CompactionBox;
use mpmcd::io::plot::{line_plot, Axes, Series, SeriesStyle};
use mpmcd::pipeline::Stage;
use mpmcd::Scene;
use mpmcd_studies::{stage_seconds, warm_up};

fn scene(count: usize) -> mpmcd::Result<Scene> {
    Ok(CompactionBox::default_elastic(count)?.scene)
}

/// User + system CPU seconds of this process so far.
fn process_cpu() -> f64 {
    // SAFETY: getrusage only writes the struct it is given.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    s(u.ru_utime) + s(u.ru_stime)
}

struct Measured {
    threads: usize,
    step: f64,
    cpu: f64,
    stages: Vec<(Stage, f64)>,
}

fn measure(count: usize, steps: usize, threads: usize) -> mpmcd::Result<Measured> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| mpmcd::Error::Scene(format!("thread pool of {threads}: {e}")))?;
    pool.install(|| {
        let mut s = scene(count)?;
        warm_up(&mut s)?;
        let c0 = process_cpu();
        let t = s.timed_steps(steps)?;
        let cpu = (process_cpu() - c0) / steps as f64;
        Ok(Measured {
            threads,
            step: t.step,
            cpu,
            stages: t.stages,
        })
    })
}

/// The command line: disc count, timed steps, thread counts, output directory.
struct Options {
    count: usize,
    steps: usize,
    threads: Vec<usize>,
    out: PathBuf,
}

/// Reads the options from the command line; prints the usage and exits on a bad one.
fn options() -> Options {
    let mut o = Options {
        count: 300,
        steps: 20,
        threads: vec![1, 2],
        out: PathBuf::from("out/thread_scaling"),
    };
    let mut args = std::env::args().skip(1);
    let usage = || -> ! {
        eprintln!("usage: thread_scaling [--count N] [--steps N] [--threads 1,2,...] [--out DIR]");
        std::process::exit(2)
    };
    while let Some(a) = args.next() {
        let v = args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--count" => o.count = v.parse().unwrap_or_else(|_| usage()),
            "--steps" => o.steps = v.parse().unwrap_or_else(|_| usage()),
            "--threads" => {
                o.threads = v
                    .split(',')
                    .map(|t| t.trim().parse().unwrap_or_else(|_| usage()))
                    .collect()
            }
            "--out" => o.out = PathBuf::from(v),
            _ => usage(),
        }
    }
    if o.steps == 0 || o.threads.is_empty() || o.threads.contains(&0) {
        usage();
    }
    o
}

/// Prints a run's wall and CPU time per step and each stage's time and share of the step.
fn print_run(m: &Measured) {
    println!(
        "{} thread(s): {:.2} ms per step wall, {:.2} ms CPU",
        m.threads,
        m.step * 1e3,
        m.cpu * 1e3
    );
    for (st, sec) in &m.stages {
        println!(
            "  {:18} {:8.3} ms  {:5.1}%",
            st.name(),
            sec * 1e3,
            100.0 * sec / m.step
        );
    }
}

/// The CSV of the runs: per thread count the whole step (with its CPU time) and each
/// stage, in seconds per step, with the speedup against the first run.
fn csv(runs: &[Measured]) -> String {
    let base = &runs[0];
    let mut csv = String::from("threads,stage,seconds_per_step,speedup,cpu_seconds_per_step\n");
    for m in runs {
        csv += &format!(
            "{},step,{:.6e},{:.4},{:.6e}\n",
            m.threads,
            m.step,
            base.step / m.step,
            m.cpu
        );
        for (st, sec) in &m.stages {
            let b = stage_seconds(&base.stages, st);
            csv += &format!("{},{},{:.6e},{:.4},\n", m.threads, st.name(), sec, b / sec);
        }
    }
    csv
}

/// Speedup t(1)/t(n) of the whole step, the ideal line, and the speedup of each stage
/// that takes at least 1% of the first run's step.
fn speedup_series(runs: &[Measured], nmax: f64) -> Vec<Series> {
    let base = &runs[0];
    let mut series = vec![
        Series::new(
            "whole step",
            runs.iter()
                .map(|m| (m.threads as f64, base.step / m.step))
                .collect(),
            SeriesStyle::LineAndMarkers,
        ),
        Series::new("ideal", vec![(1.0, 1.0), (nmax, nmax)], SeriesStyle::Dashed),
    ];
    for (st, sec1) in &base.stages {
        if *sec1 < 0.01 * base.step {
            continue;
        }
        let pts: Vec<(f64, f64)> = runs
            .iter()
            .filter_map(|m| {
                m.stages
                    .iter()
                    .find(|(s, _)| s == st)
                    .map(|(_, sec)| (m.threads as f64, sec1 / sec))
            })
            .collect();
        series.push(Series::new(
            format!(
                "{} ({:.0}% of a 1-thread step)",
                st.name(),
                100.0 * sec1 / base.step
            ),
            pts,
            SeriesStyle::LineAndMarkers,
        ));
    }
    series
}

/// Writes `thread_scaling.png`: the speedup against the number of threads.
fn plot(runs: &[Measured], count: usize, out: &Path) -> mpmcd::Result<()> {
    let nmax = runs.iter().map(|m| m.threads).max().unwrap_or(1) as f64;
    let series = speedup_series(runs, nmax);
    line_plot(
        out.join("thread_scaling.png"),
        &format!(
            "Speedup of a step ({count} discs, {} cells across ⟨d⟩, dt = {}× cell/c_p)",
            mpmcd::compaction_box::DEFAULT_CELLS,
            mpmcd::compaction_box::DEFAULT_DT_RATIO
        ),
        "threads",
        "speedup t(1 thread) / t(n threads)",
        &series,
        Axes {
            y_range: Some((0.0, nmax + 0.5)),
            ..Default::default()
        },
    )?;
    Ok(())
}

fn main() -> mpmcd::Result<()> {
    let Options {
        count,
        steps,
        threads,
        out,
    } = options();
    mpmcd::io::atomic::ensure_dir(&out)?;
    let mut runs = Vec::new();
    for &t in &threads {
        let m = measure(count, steps, t)?;
        print_run(&m);
        runs.push(m);
    }
    mpmcd::io::atomic::write_atomic(out.join("thread_scaling.csv"), csv(&runs).as_bytes())?;
    println!(
        "speedup of a step at {} threads: {:.2}",
        runs.last().unwrap().threads,
        runs[0].step / runs.last().unwrap().step
    );
    plot(&runs, count, &out)?;
    println!("wrote {}", out.join("thread_scaling.csv").display());
    Ok(())
}
