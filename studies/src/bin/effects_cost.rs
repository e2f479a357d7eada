//! What the effects plan saves: the default compaction scene (`CompactionBox`: elastic,
//! frictionless, no gravity) stepped as it is, and with each effect switched on in a form
//! that leaves the physics unchanged, so that only the cost differs:
//!
//! - `plasticity`: von Mises with σy = 10¹⁵ Pa (never yields) — the Newton loop with the
//!   return mapping runs instead of one linear solve;
//! - `friction`: μ = 10⁻¹² on bodies and walls — the 2D (stick/slip) contact solve runs
//!   instead of the scalar one;
//! - `gravity`: g = 10⁻¹² m/s² — the nodal body forces are assembled;
//! - `all`: the three together.
//!
//!   cargo run --release -p mpmcd-studies --bin effects_cost -- [--count N] [--steps N] [--reps N] [--out DIR]
//!
//! One thread; the variants are measured in turn, `reps` rounds, and the median per-step
//! time of each is reported, so that load on the machine affects all variants alike.
//! Writes `effects_cost.csv` (variant, plan, median seconds per step, ratio to the
//! baseline, stage times of the median round). Default output directory: `out/effects_cost`.

use std::path::PathBuf;

use mpmcd::compaction_box::CompactionBox;
use mpmcd::material::{LinearElastic, Material, VonMises};
use mpmcd::math::Vec2;
use mpmcd::pipeline::Stage;
use mpmcd::Scene;
use mpmcd_studies::{stage_seconds, warm_up};

const VARIANTS: [&str; 5] = ["baseline", "plasticity", "friction", "gravity", "all"];

fn scene(variant: &str, count: usize) -> mpmcd::Result<Scene> {
    let elastic = LinearElastic::new(10e6, 0.45, 1000.0)?;
    let plastic = matches!(variant, "plasticity" | "all");
    let material = if plastic {
        Material::VonMises(VonMises::new(elastic, 1e15, 0.0)?)
    } else {
        Material::LinearElastic(elastic)
    };
    let mut s = CompactionBox::default_with(count, material)?.scene;
    if matches!(variant, "friction" | "all") {
        s.friction = 1e-12;
        for w in &mut s.walls {
            w.friction = 1e-12;
        }
    }
    if matches!(variant, "gravity" | "all") {
        s.gravity = Vec2::new(0.0, -1e-12);
    }
    Ok(s)
}

struct Round {
    step: f64,
    stages: Vec<(Stage, f64)>,
}

fn measure(variant: &str, count: usize, steps: usize) -> mpmcd::Result<(Round, String)> {
    let mut s = scene(variant, count)?;
    warm_up(&mut s)?;
    let t = s.timed_steps(steps)?;
    let (step, stages) = (t.step, t.stages);
    let plan = s
        .plan()
        .describe()
        .into_iter()
        .map(|(k, v)| format!("{k}={v}"))
        .collect::<Vec<_>>()
        .join("; ");
    Ok((Round { step, stages }, plan))
}

/// The command line: disc count, timed steps, rounds, output directory.
struct Options {
    count: usize,
    steps: usize,
    reps: usize,
    out: PathBuf,
}

/// Reads the options from the command line; prints the usage and exits on a bad one.
fn options() -> Options {
    let mut o = Options {
        count: 100,
        steps: 10,
        reps: 3,
        out: PathBuf::from("out/effects_cost"),
    };
    let mut args = std::env::args().skip(1);
    let usage = || -> ! {
        eprintln!("usage: effects_cost [--count N] [--steps N] [--reps N] [--out DIR]");
        std::process::exit(2)
    };
    while let Some(a) = args.next() {
        let v = args.next().unwrap_or_else(|| usage());
        match a.as_str() {
            "--count" => o.count = v.parse().unwrap_or_else(|_| usage()),
            "--steps" => o.steps = v.parse().unwrap_or_else(|_| usage()),
            "--reps" => o.reps = v.parse().unwrap_or_else(|_| usage()),
            "--out" => o.out = PathBuf::from(v),
            _ => usage(),
        }
    }
    if o.steps == 0 || o.reps == 0 || o.count == 0 {
        usage();
    }
    o
}

/// Measures every variant in turn, `reps` rounds, on one thread: each variant's rounds,
/// and its plan as described by the last round.
fn rounds(o: &Options) -> mpmcd::Result<(Vec<Vec<Round>>, Vec<String>)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .map_err(|e| mpmcd::Error::Scene(format!("thread pool: {e}")))?;
    let mut rounds: Vec<Vec<Round>> = VARIANTS.iter().map(|_| Vec::new()).collect();
    let mut plans = vec![String::new(); VARIANTS.len()];
    for _ in 0..o.reps {
        for (i, v) in VARIANTS.iter().enumerate() {
            let (r, plan) = pool.install(|| measure(v, o.count, o.steps))?;
            rounds[i].push(r);
            plans[i] = plan;
        }
    }
    Ok((rounds, plans))
}

/// The round of median step time of each variant.
fn medians(rounds: Vec<Vec<Round>>) -> Vec<Round> {
    let mut medians: Vec<Round> = Vec::new();
    for r in rounds {
        let mut r = r;
        r.sort_by(|a, b| a.step.total_cmp(&b.step));
        medians.push(r.swap_remove(r.len() / 2));
    }
    medians
}

/// Prints each variant's median step time and ratio to the baseline, and returns the CSV
/// of the step and stage times (s per step) with their ratios to the baseline's.
fn report(medians: &[Round], plans: &[String]) -> String {
    let mut csv = String::from("variant,plan,stage,seconds_per_step,ratio_to_baseline\n");
    let base = medians[0].step;
    for (i, m) in medians.iter().enumerate() {
        println!(
            "{:10} {:8.2} ms per step  ×{:.3}   [{}]",
            VARIANTS[i],
            m.step * 1e3,
            m.step / base,
            plans[i]
        );
        csv += &format!(
            "{},\"{}\",step,{:.6e},{:.4}\n",
            VARIANTS[i],
            plans[i],
            m.step,
            m.step / base
        );
        for (st, sec) in &m.stages {
            let b = stage_seconds(&medians[0].stages, st);
            csv += &format!(
                "{},\"{}\",{},{:.6e},{:.4}\n",
                VARIANTS[i],
                plans[i],
                st.name(),
                sec,
                sec / b
            );
        }
    }
    csv
}

fn main() -> mpmcd::Result<()> {
    let o = options();
    mpmcd::io::atomic::ensure_dir(&o.out)?;
    let (rounds, plans) = rounds(&o)?;
    let medians = medians(rounds);
    let csv = report(&medians, &plans);
    let path = o.out.join("effects_cost.csv");
    mpmcd::io::atomic::write_atomic(&path, csv.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}
