//! The adaptive regularisation of the semismooth Newton contact method
//! (`src/contact/newton.rs`): Newton alone, with ε adapted to its line search (the
//! default) and with ε fixed at its smallest value, on the same contact problems.
//!
//!   cargo run --release -p mpmcd-studies --bin newton_damping -- [--count N] [--seed S]
//!       [--speed V] [--friction MU] [--steps N] [--cap N]
//!
//! The compaction box of `count` discs (default 30, packing seed `seed`, default 2; 2–4 mm,
//! 12 cells across ⟨d⟩, E = 10 MPa, ν = 0.45, jammed start as in `compaction.rhai`) under
//! a top wall at `speed` m/s (default 0.02) with the script's default step (0.2 cells of
//! wall travel, 1950× the explicit limit at 0.02 m/s), its contacts every half cell below
//! 1 m/s, and Coulomb friction `friction` (default 0.3) between the grains and on the
//! walls. On each of the first `steps` steps (default 60) it takes the step's contact
//! problem (`Scene::contact_problem`) and runs Newton alone on it from the step's warm
//! start with at most `cap` iterations (default 300), both ways, then advances the scene
//! by its own step (the default solver "auto", with the adaptive ε). One thread. Prints
//! per step the contacts, each variant's iterations, stop and time, and the totals.

use std::time::Instant;

use mpmcd::contact::newton;
use mpmcd::contact::problem::{self, Problem};
use mpmcd::generate::PackingSpec;
use mpmcd::settings::SolverSettings;
use mpmcd_studies::{numeric_arg, slow_compaction};

/// What one variant did over all problems.
#[derive(Default)]
struct Totals {
    iterations: usize,
    converged: usize,
    seconds: f64,
}

fn main() -> mpmcd::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let count = numeric_arg(&args, "--count", 30.0) as usize;
    let seed = numeric_arg(&args, "--seed", 2.0) as u64;
    let speed = numeric_arg(&args, "--speed", 0.02);
    let friction = numeric_arg(&args, "--friction", 0.3);
    let steps = numeric_arg(&args, "--steps", 60.0) as usize;
    let cap = numeric_arg(&args, "--cap", 300.0) as usize;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| run(count, seed, speed, friction, steps, cap))
}

fn run(
    count: usize,
    seed: u64,
    speed: f64,
    friction: f64,
    steps: usize,
    cap: usize,
) -> mpmcd::Result<()> {
    let spec = PackingSpec {
        count,
        seed,
        target_fraction: 0.9,
        ..Default::default()
    };
    let mut scene = slow_compaction(&spec, speed, friction, SolverSettings::default())?;
    let fixed = newton::Options {
        max_iterations: cap,
        max_regularisation: newton::REGULARISATION,
        ..Default::default()
    };
    let adaptive = newton::Options {
        max_iterations: cap,
        ..Default::default()
    };
    let tolerance = scene.settings.contact.tolerance;
    println!("| step | dt (s) | contacts | fixed ε: iterations, stop (ms) | adaptive ε: iterations, stop (ms) |");
    println!("|---|---|---|---|---|");
    let (mut tf, mut ta) = (Totals::default(), Totals::default());
    let mut problems = 0;
    for k in 0..steps {
        let p = scene.contact_problem()?;
        let scale = problem::velocity_scale(&p.contacts);
        if let Some(prob) = Problem::assemble(&p.contacts, &p.ops, &p.entries, scale) {
            problems += 1;
            let warm = prob.impulses(&p.contacts);
            let mut cells = Vec::new();
            for (opts, tot) in [(&fixed, &mut tf), (&adaptive, &mut ta)] {
                let mut r = warm.clone();
                let t = Instant::now();
                let out = prob.iterate(&mut r, tolerance, opts);
                let s = t.elapsed().as_secs_f64();
                tot.iterations += out.iterations;
                tot.converged += out.converged as usize;
                tot.seconds += s;
                cells.push(format!(
                    "{}, {:?} ({:.1})",
                    out.iterations,
                    out.stop,
                    s * 1e3
                ));
            }
            println!(
                "| {k} | {:.3e} | {} | {} | {} |",
                scene.step_size.current_dt.min(scene.settings.dt),
                p.contacts.len(),
                cells[0],
                cells[1]
            );
        }
        scene.step()?;
    }
    for (name, t) in [("fixed ε", &tf), ("adaptive ε", &ta)] {
        println!(
            "\n{name}: {} of {problems} problems converged, {} iterations, {:.3} s",
            t.converged, t.iterations, t.seconds
        );
    }
    Ok(())
}
