//! Hard cases stay numerically stable (issue 7): nearly incompressible discs, perfect and
//! nearly zero-strength plasticity, time steps far above the explicit limit, size and
//! stiffness contrasts, fast impact, compaction close to Φ = 1, and a still scene that
//! must stay still. Each case asserts that every field stays finite, that the energy does
//! not grow where it cannot physically, that boundaries do not interpenetrate by more than
//! 0.1 cell, and that every step converged or was retried. The tests also cover the
//! adaptive stepping itself (retry, growth, clear failure with the last good state kept)
//! and the scene check. Tolerances are justified next to each assert.

mod adaptive;
mod hard_cases;

use mpmcd::analysis::measure::boundary_gap;
use mpmcd::material::{LinearElastic, Material, VonMises};
use mpmcd::math::Vec2;
use mpmcd::pipeline::StepReport;
use mpmcd::wall::{WallMotion, WallQuery};
use mpmcd::{Scene, SolverSettings};

/// Paper single disc: D = 60 mm, E = 10 MPa, ρ = 1000 kg/m³.
const DIAMETER: f64 = 0.06;
const YOUNG: f64 = 10e6;
const DENSITY: f64 = 1000.0;

fn elastic(young: f64, poisson: f64) -> Material {
    Material::LinearElastic(LinearElastic::new(young, poisson, DENSITY).unwrap())
}

fn von_mises(poisson: f64, yield_stress: f64, hardening: f64) -> Material {
    Material::VonMises(
        VonMises::new(
            LinearElastic::new(YOUNG, poisson, DENSITY).unwrap(),
            yield_stress,
            hardening,
        )
        .unwrap(),
    )
}

/// Top wall speed `speed` (m/s) reached over a linear ramp of `ramp` (s), which avoids the
/// impact wave of a sudden start.
struct Ramp {
    speed: f64,
    ramp: f64,
}

impl WallMotion for Ramp {
    fn velocity(&mut self, q: &WallQuery) -> mpmcd::Result<Vec2> {
        Ok(Vec2::new(0.0, -self.speed * (q.time / self.ramp).min(1.0)))
    }
}

/// The single disc between a fixed bottom wall and a top wall moving down at `speed`,
/// frictionless, `cells` cells across the diameter. Returns the scene and the top wall.
fn squeezed_disc(
    material: Material,
    cells: f64,
    settings: SolverSettings,
    speed: f64,
) -> (Scene, usize) {
    // Walls 0.05 cell clear of the disc: no boundary overlap at the start.
    let gap = 0.05 * DIAMETER / cells;
    let mut s = Scene::new(DIAMETER / cells, settings).unwrap();
    let m = s.add_material(material);
    s.add_disc(
        Vec2::new(0.0, DIAMETER / 2.0),
        DIAMETER / 2.0,
        m,
        Vec2::zeros(),
    )
    .unwrap();
    s.add_wall(Vec2::new(0.0, -gap), Vec2::new(0.0, 1.0), 0.0)
        .unwrap();
    let top = s
        .add_wall(Vec2::new(0.0, DIAMETER + gap), Vec2::new(0.0, -1.0), 0.0)
        .unwrap();
    s.walls[top].motion = Some(Box::new(Ramp { speed, ramp: 1e-3 }));
    (s, top)
}

/// Settings with PIC transfers (`flip` = 0, as the compaction script uses). The energy
/// bound below needs them: the θ = 1/2 scheme conserves the grid's energy, and with PIC
/// the points' kinetic energy is at most the grid's (Jensen's inequality on the
/// interpolation), whereas FLIP carries point velocities that the grid does not see and
/// may add energy (the known FLIP noise), so no bound holds for it.
fn settings(dt: f64) -> SolverSettings {
    SolverSettings {
        dt,
        flip: 0.0,
        ..Default::default()
    }
}

/// Elastic strain energy Σ ½ σ:C⁻¹:σ V_p (J/m) with the isotropic compliance
/// ε = ((1 + ν)σ − ν tr σ I)/E applied to the full plane-strain stress (σzz included):
/// for a plastic point this is the energy stored in its elastic strain.
fn elastic_energy(s: &Scene) -> f64 {
    let mut w = 0.0;
    for b in &s.bodies {
        let e = s.materials[b.material].elastic();
        let (young, nu) = (e.young, e.poisson);
        for (st, v) in b.points.state.iter().zip(&b.points.volume) {
            let t = st.stress;
            let tr = t.xx + t.yy + t.zz;
            let ss = t.xx * t.xx + t.yy * t.yy + t.zz * t.zz + 2.0 * t.xy * t.xy;
            w += 0.5 * ((1.0 + nu) * ss - nu * tr * tr) / young * v;
        }
    }
    w
}

fn energy(s: &Scene) -> f64 {
    s.kinetic_energy() + elastic_energy(s)
}

/// Every point field and boundary marker is finite and every volume positive.
fn assert_finite(s: &Scene, what: &str) {
    for b in &s.bodies {
        let p = &b.points;
        for q in 0..p.len() {
            let ok = p.position[q].iter().all(|x| x.is_finite())
                && p.velocity[q].iter().all(|x| x.is_finite())
                && p.displacement[q].iter().all(|x| x.is_finite())
                && p.state[q].stress.is_finite()
                && p.state[q].eq_plastic_strain.is_finite()
                && p.volume[q].is_finite()
                && p.volume[q] > 0.0;
            assert!(
                ok,
                "{what}: body {} point {q} not finite or volume ≤ 0",
                b.id
            );
        }
        assert!(
            b.surface.iter().all(|x| x.x.is_finite() && x.y.is_finite()),
            "{what}: body {} boundary not finite",
            b.id
        );
    }
}

/// Deepest interpenetration (m, ≥ 0): boundary markers beyond a wall, and boundary overlap
/// of body pairs (−boundary_gap) whose bounding boxes touch.
fn interpenetration(s: &Scene) -> f64 {
    let mut depth: f64 = 0.0;
    for b in &s.bodies {
        for w in &s.walls {
            for x in &b.surface {
                depth = depth.max(-w.distance(x));
            }
        }
    }
    for i in 0..s.bodies.len() {
        let (alo, ahi) = s.bodies[i].bounds();
        for j in i + 1..s.bodies.len() {
            let (lo, hi) = s.bodies[j].bounds();
            if alo.x > hi.x || alo.y > hi.y || ahi.x < lo.x || ahi.y < lo.y {
                continue;
            }
            depth = depth.max(-boundary_gap(&s.bodies[i], &s.bodies[j]));
        }
    }
    depth
}

/// A step converged: `step()` returning Ok means Newton met its tolerance (possibly after
/// retries); NLGS must have converged too, unless the step was retried down to the floor.
fn assert_converged(r: &StepReport, step: u64, floor_dt: f64, what: &str) {
    assert!(
        r.contact.converged || r.dt <= floor_dt,
        "{what}: NLGS did not converge at step {step} and the step was not retried"
    );
}

/// Interpenetration tolerated: 0.1 cell (the bound). The contacts keep their
/// markers within `contact_slop` (0.001 cell) of the partner's boundary; between two
/// contact markers a boundary follows its body's spline and may sink into the partner by
/// a few hundredths of a cell where it bends most (see `detect::MARKERS_PER_CONTACT`),
/// more in very dense packings (case 7).
const MAX_PENETRATION_CELLS: f64 = 0.1;

/// Bound on E/(E0 + W_in) during a run (a blow-up detector; the strict bound is checked
/// at the end). At the onset of a wall contact the contact impulses do more work on the
/// body than the wall's F·v h (the Signorini bias and slop push-back act at a velocity
/// other than the wall's): measured up to +24 % (ν = 0.3 squeeze, walls clear of the
/// disc at the start), +44 % at h = 100 cell/c_p, after which the ratio falls back
/// towards 1. That excess is a defect of the contact law, left to the contact work;
/// this bound only catches instabilities, which grow by orders of magnitude.
const STARTUP_SLACK: f64 = 1.5;

/// Steps a scene while `go` holds, checking convergence, finiteness, interpenetration and
/// energy at each step. `work_in` accumulates the work the walls do on the bodies
/// (−F·v h per wall, F the force the bodies exert on the wall), so the energy bound is
/// E(t) ≤ E(0) + W_in(t): with θ = 1/2 the Moreau–Jean scheme conserves energy for an
/// elastic body and contacts, plasticity and PIC transfers only dissipate. The slack
/// `rel` is relative to max(E(0) + W_in, floor) (see each caller). Returns (steps, W_in,
/// largest interpenetration in cells, total retries).
fn run_checked(
    s: &mut Scene,
    what: &str,
    rel: f64,
    floor: f64,
    mut go: impl FnMut(&Scene) -> bool,
) -> (u64, f64, f64, usize) {
    let e0 = energy(s);
    let mut work_in = 0.0;
    let mut worst: f64 = 0.0;
    let mut retries = 0;
    let mut worst_ratio: f64 = 0.0;
    let cell = s.grid.cell;
    let floor_dt = s.settings.dt_floor();
    while go(s) {
        let step = s.step_count;
        let r = s
            .step()
            .unwrap_or_else(|e| panic!("{what}: step {step} failed: {e}"));
        retries += r.retries;
        assert_converged(&r, step, floor_dt, what);
        for w in &s.walls {
            work_in -= w.force.dot(&w.velocity) * r.dt;
        }
        assert_finite(s, what);
        worst = worst.max(interpenetration(s) / cell);
        let e = energy(s);
        let bound = (e0 + work_in).max(floor);
        worst_ratio = worst_ratio.max(e / bound);
        assert!(
            e <= bound * STARTUP_SLACK,
            "{what}: energy {e:e} J/m above {STARTUP_SLACK} (E0 + W_in) = {:e} J/m at step {step}: blow-up",
            STARTUP_SLACK * (e0 + work_in)
        );
    }
    let e = energy(s);
    let bound = (e0 + work_in).max(floor);
    println!(
        "{what}: largest E/(E0 + W_in) over the run {worst_ratio:.3}, at the end {:.3}",
        e / bound
    );
    assert!(
        e <= bound * (1.0 + rel),
        "{what}: energy {e:e} J/m above E0 + W_in = {:e} J/m at the end",
        e0 + work_in
    );
    assert!(
        worst < MAX_PENETRATION_CELLS,
        "{what}: interpenetration {worst:.3} cell"
    );
    (s.step_count, work_in, worst, retries)
}

/// Relative slack of the energy bound for quasi-static loading: the wall work is summed
/// with the force of the end of each step times the step's travel (a one-sided rule),
/// whose error for a force growing like δ^{3/2} over n steps is ~ 1/n of the work; runs
/// here have n ≥ 200 steps, 2 % covers it.
const QUASI_STATIC_SLACK: f64 = 0.02;
