//! The stages of one step, each timed alone, on a representative scene: a jammed packing
//! of 60 elastic discs (2–4 mm, `generate::packing`) at the compaction script's
//! resolution (12 cells across the mean diameter) and time step (20× the explicit limit,
//! 23.7 µs), as `CompactionBox::default_elastic`, compressed by the
//! top wall at 2 m/s for a few steps so that wall and body–body contacts carry load.
//!
//!   cargo bench --bench stages
//!
//! Benches (one thread, the stage's work over all bodies): `particle_to_grid`,
//! `assembly` (material evaluation with the residual, then the iteration matrix
//! M̂ = M + θ²h²K), `factorisation` (Cholesky of the assembled M̂), `delassus` (W = HᵀM̂⁻¹H
//! by back-substitution), `nlgs` (the contact solve, warm-started as in a step),
//! `grid_to_particle`, and `step` (a whole step, 1 and 2 threads). The stage benches
//! call the step's own stage functions (`mpmcd::pipeline::stages`) in the order
//! `Scene::step` does.

use std::time::Duration;

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkGroup, Criterion};
use mpmcd::compaction_box::CompactionBox;
use mpmcd::math::Vec2;
use mpmcd::mpm::StepParams;
use mpmcd::pipeline::stages::{self, Nodal};
use mpmcd::pipeline::ContactProblem;
use mpmcd::Scene;

/// Discs in the packing.
const COUNT: usize = 60;
/// Steps of compression before measuring (0.2 mm of lid travel at 2 m/s).
const WARM_UP_STEPS: usize = 20;

fn packed_scene() -> Scene {
    let mut s = CompactionBox::default_elastic(COUNT).expect("scene").scene;
    for _ in 0..WARM_UP_STEPS {
        s.step().unwrap();
    }
    s
}

fn params(s: &Scene) -> StepParams {
    s.step_params(s.settings.dt)
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

/// A bench group timed by the wall clock.
type Group<'a> = BenchmarkGroup<'a, WallTime>;

/// The packed scene and what the stage benches take from it: the step's parameters, the
/// cell size (m), the gravity the plan applies (m/s²) and the contact problem of the next
/// step.
struct Fixture {
    s: Scene,
    p: StepParams,
    cell: f64,
    gravity: Vec2,
    prep: ContactProblem,
}

/// Packs the scene, builds its contact problem and prints what the scene holds.
fn fixture() -> Fixture {
    let s = packed_scene();
    let p = params(&s);
    let cell = s.grid.cell;
    let gravity = if s.plan().gravity {
        s.gravity
    } else {
        Vec2::zeros()
    };
    let prep = s.contact_problem().expect("contact problem");
    let active = prep.contacts.iter().filter(|c| c.impulse[0] > 0.0).count();
    println!(
        "scene: {} discs, {} points, {} contacts ({} warm-started active); {}",
        s.bodies.len(),
        s.point_count(),
        prep.contacts.len(),
        active,
        s.solver_summary()
    );
    Fixture {
        s,
        p,
        cell,
        gravity,
        prep,
    }
}

/// A bench group of 10 samples, 0.5 s of warm-up and `seconds` of measurement.
fn group<'a>(c: &'a mut Criterion, name: String, seconds: u64) -> Group<'a> {
    let mut g = c.benchmark_group(name);
    g.sample_size(10);
    g.warm_up_time(Duration::from_millis(500));
    g.measurement_time(Duration::from_secs(seconds));
    g
}

/// Benches the stages before the contact solve: particle-to-grid, the assembly (the
/// material stage and the iteration matrix) and the factorisation.
fn bench_grid_stages(g: &mut Group, f: &Fixture) {
    let (s, p, cell, gravity) = (&f.s, &f.p, f.cell, f.gravity);
    let mut solvers = s.contact_problem().expect("contact problem").solvers;
    g.bench_function("particle_to_grid", |b| {
        b.iter(|| stages::particle_to_grid(&mut solvers, &s.bodies, &s.materials, cell, gravity))
    });

    // The material stage, then the assembly half of the factorisation stage.
    let mut solvers = s.contact_problem().expect("contact problem").solvers;
    let v: Nodal<Vec2> = solvers.iter().map(|sv| sv.v_n.clone()).collect();
    g.bench_function("assembly", |b| {
        b.iter(|| {
            let r = stages::material(&mut solvers, &s.bodies, &s.materials, &v, p);
            for (sv, body) in solvers.iter_mut().zip(&s.bodies) {
                sv.assemble_iteration_matrix(body, p);
            }
            std::hint::black_box(r);
        })
    });

    // The factorisation alone: the banded factor overwrites its matrix, so each timed
    // factorisation follows an untimed assembly of the same matrix.
    let mut solvers = s.contact_problem().expect("contact problem").solvers;
    g.bench_function("factorisation", |b| {
        b.iter_custom(|iters| {
            let mut timed = Duration::ZERO;
            for _ in 0..iters {
                for (sv, body) in solvers.iter_mut().zip(&s.bodies) {
                    sv.assemble_iteration_matrix(body, p);
                }
                let t0 = std::time::Instant::now();
                for (sv, body) in solvers.iter_mut().zip(&s.bodies) {
                    sv.factorize_assembled(body.id, 0).unwrap();
                }
                timed += t0.elapsed();
            }
            timed
        })
    });
}

/// Benches the Delassus operator and the NLGS solve (warm-started as in a step), and
/// prints the solve's contacts, iterations and residual.
fn bench_contact_stages(g: &mut Group, f: &Fixture) {
    let (s, prep) = (&f.s, &f.prep);
    let dims = prep.dims;
    g.bench_function("delassus", |b| {
        b.iter_batched_ref(
            || prep.contacts.clone(),
            |cs| stages::delassus_operator(cs, &prep.solvers, &prep.v_free, dims),
            BatchSize::SmallInput,
        )
    });

    let mut cs = prep.contacts.clone();
    let (ops, entries) = stages::delassus_operator(&mut cs, &prep.solvers, &prep.v_free, dims);
    let r = stages::contact_solve(&mut cs.clone(), &ops, &entries, &s.settings.contact, false);
    println!(
        "nlgs: {} contacts, {} iterations to residual {:.1e} (converged: {})",
        r.contacts, r.iterations, r.residual, r.converged
    );
    g.bench_function("nlgs", |b| {
        b.iter_batched_ref(
            || cs.clone(),
            |cs| stages::contact_solve(cs, &ops, &entries, &s.settings.contact, false),
            BatchSize::SmallInput,
        )
    });
}

/// Benches grid-to-particle, on a fresh copy of the bodies each time (the update moves
/// them).
fn bench_grid_to_particle(g: &mut Group, f: &Fixture) {
    let (s, p, cell, prep) = (&f.s, &f.p, f.cell, &f.prep);
    g.bench_function("grid_to_particle", |b| {
        b.iter_batched_ref(
            || s.bodies.clone(),
            |bodies| stages::grid_to_particle(&prep.solvers, bodies, &prep.v_free, p, cell),
            BatchSize::LargeInput,
        )
    });
}

/// Benches a whole step of the packed scene on pools of 1 and 2 threads.
fn bench_step(c: &mut Criterion) {
    let mut g = group(c, format!("step_{COUNT}_discs"), 4);
    for threads in [1, 2] {
        let tp = pool(threads);
        let mut sc = tp.install(packed_scene);
        g.bench_function(format!("{threads}_threads"), |b| {
            b.iter(|| tp.install(|| sc.step()).unwrap())
        });
    }
    g.finish();
}

fn bench_stages(c: &mut Criterion) {
    // The stage benches run on one thread: the global pool (used by the contact
    // detection's parallel loops) gets one; the whole-step benches use their own pools.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global();
    let f = fixture();
    let mut g = group(c, format!("stages_{COUNT}_discs"), 3);
    bench_grid_stages(&mut g, &f);
    bench_contact_stages(&mut g, &f);
    bench_grid_to_particle(&mut g, &f);
    g.finish();
    bench_step(c);
}

criterion_group!(benches, bench_stages);
criterion_main!(benches);
