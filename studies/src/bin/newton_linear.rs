//! The linear solve of the semismooth Newton contact method (`src/contact/newton.rs`):
//! sparse Cholesky of the symmetric reduced system W_AA + εD_A, with its symbolic analysis
//! kept while it covers the active rows (the default) and redone at every change of them,
//! against sparse LU of the same system scaled by D_A⁻¹, on the same contact problems.
//!
//!   cargo run --release -p mpmcd-studies --bin newton_linear -- [--count N] [--speed V]
//!       [--steps N] [--skip N] [--friction MU]
//!
//! The compaction box of `count` discs (default 30; 2–4 mm, 12 cells across ⟨d⟩, E =
//! 10 MPa, ν = 0.45) under a top wall at `speed` m/s (default 0.02) with the script's
//! default step (0.2 cells of wall travel, 1950× the explicit limit at 0.02 m/s) and its
//! contacts every half cell below 1 m/s. It steps `skip` steps (default 40), then on each of
//! the next `steps` steps (default 20) takes the step's contact problem
//! (`Scene::contact_problem`) and runs Newton alone on it from the step's warm start, with
//! the two Cholesky variants and with LU, in turn, timing each (median of 3 runs). One
//! thread. Prints per step the contacts, Newton's iterations and outcome, the symbolic
//! analyses and the times, and the ratios of the summed times.

use std::time::Instant;

use mpmcd::contact::problem::{self, Problem};
use mpmcd::contact::{newton, solve, ContactSettings, ContactSolver};
use mpmcd::generate::PackingSpec;
use mpmcd::settings::SolverSettings;
use mpmcd_studies::{numeric_arg, slow_compaction};

fn main() -> mpmcd::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let count = numeric_arg(&args, "--count", 30.0) as usize;
    let speed = numeric_arg(&args, "--speed", 0.02);
    let steps = numeric_arg(&args, "--steps", 20.0) as usize;
    let skip = numeric_arg(&args, "--skip", 40.0) as usize;
    let friction = numeric_arg(&args, "--friction", 0.0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| run(count, speed, steps, skip, friction))
}

fn run(count: usize, speed: f64, steps: usize, skip: usize, friction: f64) -> mpmcd::Result<()> {
    let spec = PackingSpec {
        count,
        ..Default::default()
    };
    let settings = SolverSettings {
        flip: 1.0,
        ..Default::default()
    };
    let mut scene = slow_compaction(&spec, speed, friction, settings)?;
    for _ in 0..skip {
        scene.step()?;
    }
    println!("| step | contacts | Newton iterations (Cholesky kept / fresh / LU) | converged | analyses (kept / fresh) | Cholesky kept (ms) | Cholesky fresh (ms) | LU (ms) | auto: sweeps + Newton (ms) | newton chain (ms) |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let tolerance = scene.settings.contact.tolerance;
    let (mut t_chol, mut t_fresh, mut t_lu) = (0.0, 0.0, 0.0);
    let (mut t_auto, mut t_newton) = (0.0, 0.0);
    for k in 0..steps {
        let p = scene.contact_problem()?;
        let scale = problem::velocity_scale(&p.contacts);
        if let Some(prob) = Problem::assemble(&p.contacts, &p.ops, &p.entries, scale) {
            let warm = prob.impulses(&p.contacts);
            let solve = |cholesky: bool, keep_analysis: bool| {
                let opts = newton::Options {
                    cholesky,
                    keep_analysis,
                    ..Default::default()
                };
                let mut r = warm.clone();
                let t = Instant::now();
                let out = prob.iterate(&mut r, tolerance, &opts);
                (t.elapsed().as_secs_f64(), out)
            };
            let (mut tc, mut tf, mut tl) = (Vec::new(), Vec::new(), Vec::new());
            let (mut oc, mut of, mut ol) = (None, None, None);
            for _ in 0..3 {
                let (t, o) = solve(true, true);
                tc.push(t);
                oc = Some(o);
                let (t, o) = solve(true, false);
                tf.push(t);
                of = Some(o);
                let (t, o) = solve(false, true);
                tl.push(t);
                ol = Some(o);
            }
            let (oc, of, ol) = (oc.unwrap(), of.unwrap(), ol.unwrap());
            let chain = |solver: ContactSolver| {
                let settings = ContactSettings {
                    solver,
                    ..scene.settings.contact
                };
                let mut c = p.contacts.clone();
                let t = Instant::now();
                let rep = solve::solve(&mut c, &p.ops, &p.entries, &settings);
                (t.elapsed().as_secs_f64(), rep)
            };
            let (ta, ra) = chain(ContactSolver::Auto);
            let (tn, _) = chain(ContactSolver::Newton);
            t_auto += ta;
            t_newton += tn;
            let (mc, mf, ml) = (median(&mut tc), median(&mut tf), median(&mut tl));
            t_chol += mc;
            t_fresh += mf;
            t_lu += ml;
            println!(
                "| {} | {} | {} / {} / {} | {} / {} / {} | {} / {} | {:.2} | {:.2} | {:.2} | {} + {} ({:.2}) | {:.2} |",
                skip + k,
                p.contacts.len(),
                oc.iterations,
                of.iterations,
                ol.iterations,
                oc.converged,
                of.converged,
                ol.converged,
                oc.analyses,
                of.analyses,
                mc * 1e3,
                mf * 1e3,
                ml * 1e3,
                ra.iterations - ra.newton - ra.mprgp,
                ra.newton,
                ta * 1e3,
                tn * 1e3
            );
        }
        scene.step()?;
    }
    println!(
        "\nsum: Cholesky kept {:.3} s, Cholesky fresh {:.3} s, LU {:.3} s; kept / fresh {:.3}, kept / LU {:.3}",
        t_chol,
        t_fresh,
        t_lu,
        t_chol / t_fresh,
        t_chol / t_lu
    );
    println!(
        "chains: auto {:.3} s, newton {:.3} s, ratio newton/auto {:.3}",
        t_auto,
        t_newton,
        t_newton / t_auto
    );
    Ok(())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}
