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

use std::path::PathBuf;

use mpmcd::compaction_box::CompactionBox;
use mpmcd::io::plot::{line_plot, Axes, Series, SeriesStyle};
use mpmcd::pipeline::Stage;
use mpmcd::Scene;

/// Steps of compression before measuring, so that the contacts carry load.
const WARM_UP_STEPS: usize = 20;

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
        for _ in 0..WARM_UP_STEPS {
            s.step()?;
        }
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

fn main() -> mpmcd::Result<()> {
    let mut count = 300usize;
    let mut steps = 20usize;
    let mut threads = vec![1usize, 2];
    let mut out = PathBuf::from("out/thread_scaling");
    let mut args = std::env::args().skip(1);
    let usage = || -> ! {
        eprintln!("usage: thread_scaling [--count N] [--steps N] [--threads 1,2,...] [--out DIR]");
        std::process::exit(2)
    };
    while let Some(a) = args.next() {
        let v = args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--count" => count = v.parse().unwrap_or_else(|_| usage()),
            "--steps" => steps = v.parse().unwrap_or_else(|_| usage()),
            "--threads" => {
                threads = v
                    .split(',')
                    .map(|t| t.trim().parse().unwrap_or_else(|_| usage()))
                    .collect()
            }
            "--out" => out = PathBuf::from(v),
            _ => usage(),
        }
    }
    if steps == 0 || threads.is_empty() || threads.contains(&0) {
        usage();
    }
    mpmcd::io::atomic::ensure_dir(&out)?;
    let mut runs = Vec::new();
    for &t in &threads {
        let m = measure(count, steps, t)?;
        println!(
            "{t} thread(s): {:.2} ms per step wall, {:.2} ms CPU",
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
        runs.push(m);
    }
    let base = &runs[0];
    let mut csv = String::from("threads,stage,seconds_per_step,speedup,cpu_seconds_per_step\n");
    for m in &runs {
        csv += &format!(
            "{},step,{:.6e},{:.4},{:.6e}\n",
            m.threads,
            m.step,
            base.step / m.step,
            m.cpu
        );
        for (st, sec) in &m.stages {
            let b = base
                .stages
                .iter()
                .find(|(s0, _)| s0 == st)
                .map(|x| x.1)
                .unwrap_or(f64::NAN);
            csv += &format!("{},{},{:.6e},{:.4},\n", m.threads, st.name(), sec, b / sec);
        }
    }
    mpmcd::io::atomic::write_atomic(out.join("thread_scaling.csv"), csv.as_bytes())?;
    println!(
        "speedup of a step at {} threads: {:.2}",
        runs.last().unwrap().threads,
        base.step / runs.last().unwrap().step
    );

    // Speedup t(1)/t(n) of the whole step and of each stage that takes at least 1% of it.
    let nmax = runs.iter().map(|m| m.threads).max().unwrap_or(1) as f64;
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
    println!("wrote {}", out.join("thread_scaling.csv").display());
    Ok(())
}
