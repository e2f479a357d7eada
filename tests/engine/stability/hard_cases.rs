//! The hard cases, each run through `run_checked`: nearly incompressible discs, perfect and
//! nearly zero-strength plasticity, time steps far above the explicit limit, size and
//! stiffness contrasts, fast impact, compaction close to Φ = 1, and a still scene.

use mpmcd::body::signed_distance;
use mpmcd::generate::PackingSpec;
use mpmcd::material::{LinearElastic, Material, Volumetric};
use mpmcd::math::Vec2;
use mpmcd::{Scene, SolverSettings};

use super::{
    elastic, elastic_energy, energy, interpenetration, run_checked, settings, squeezed_disc,
    von_mises, Ramp, DENSITY, DIAMETER, QUASI_STATIC_SLACK, YOUNG,
};

// ---------------------------------------------------------------------------------------
// 1. Nearly incompressible

/// Pressure p = −tr σ/3 (Pa) of each point and a smoothed field: the volume-weighted mean
/// over the points within 1.5 cells. Returns the RMS of p − p̄ relative to the RMS of
/// p − ⟨p⟩ over the points at least 2 cells inside the boundary (the smoothing window
/// there is full). A checkerboard (the volumetric locking mode, alternating sign from
/// point to point) shows up as a ratio near 1; a smooth field that varies over the
/// disc's size R gives ~ (1.5 cell / R)², here ≪ 1.
fn checkerboard_ratio(s: &Scene) -> f64 {
    let b = &s.bodies[0];
    let p: Vec<f64> = b
        .points
        .state
        .iter()
        .map(|st| -(st.stress.xx + st.stress.yy + st.stress.zz) / 3.0)
        .collect();
    let x = &b.points.position;
    let cell = s.grid.cell;
    let r2 = (1.5 * cell).powi(2);
    let inside: Vec<usize> = (0..p.len())
        .filter(|&q| {
            signed_distance(&b.surface, &x[q], f64::INFINITY)
                .map(|(d, _)| d < -2.0 * cell)
                .unwrap_or(false)
        })
        .collect();
    assert!(
        inside.len() > 20,
        "too few interior points: {}",
        inside.len()
    );
    let mean = inside.iter().map(|&q| p[q]).sum::<f64>() / inside.len() as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for &q in &inside {
        let (mut sw, mut sp) = (0.0, 0.0);
        for k in 0..p.len() {
            if (x[k] - x[q]).norm_squared() <= r2 {
                sw += b.points.volume[k];
                sp += b.points.volume[k] * p[k];
            }
        }
        num += (p[q] - sp / sw).powi(2);
        den += (p[q] - mean).powi(2);
    }
    (num / den).sqrt()
}

/// Squeezes the disc to ε = 0.2 and returns (checkerboard ratio, top wall force in N/m).
/// `checked`: every step goes through `run_checked` (the case's asserts).
fn incompressible(poisson: f64, volumetric: Volumetric, checked: bool) -> (f64, f64, u64, usize) {
    // 12 cells across (5 mm), h = 100 µs: 0.5 m/s moves the wall 0.01 cell per step.
    let law = LinearElastic::new(YOUNG, poisson, DENSITY)
        .unwrap()
        .with_volumetric(volumetric);
    let (mut s, top) = squeezed_disc(Material::LinearElastic(law), 12.0, settings(1e-4), 0.5);
    let what = format!("ν = {poisson} ({volumetric:?})");
    let (steps, _, _, retries) = if checked {
        run_checked(&mut s, &what, QUASI_STATIC_SLACK, 1e-9, |s| {
            s.walls[top].travel < 0.2 * DIAMETER
        })
    } else {
        // Figures only: the largest interpenetration is printed, nothing asserted.
        let mut worst: f64 = 0.0;
        let mut retries = 0;
        while s.walls[top].travel < 0.2 * DIAMETER {
            retries += s.step().unwrap().retries;
            worst = worst.max(interpenetration(&s) / s.grid.cell);
        }
        println!("{what}: largest interpenetration {worst:.3} cell");
        (s.step_count, 0.0, worst, retries)
    };
    println!(
        "ν = {poisson}: E_el = {:.3e} J/m, KE = {:.3e}, mean σyy = {:.3e} Pa, F_top = {:.3e} N/m, F_bottom = {:.3e}, travel {:.3e} m, volume {:.3e}",
        elastic_energy(&s),
        s.kinetic_energy(),
        s.bodies[0].mean_stress()[(1, 1)],
        s.walls[top].normal_force(),
        s.walls[0].normal_force(),
        s.walls[top].travel,
        s.bodies[0].volume()
    );
    (
        checkerboard_ratio(&s),
        s.walls[top].normal_force(),
        steps,
        retries,
    )
}

/// With the F-bar option (tests/engine/anti_locking.rs) and the ghost penalty: pressure
/// checkerboard ratios 0.30 (ν = 0.49) and 0.35 (0.499) against 0.28 at ν = 0.3, force
/// ratio F(0.499)/F(0.49) = 1.02, interpenetration 0.020 cell. Without the ghost penalty
/// the unlocked disc let the boundary markers between contact markers sink 0.126 cell
/// into the fixed wall (limit 0.1); scaling the penalty with λ + 2μ instead of
/// E/(1 − ν²) locked the boundary layer at ν = 0.499 (ratio 0.57).
#[test]
fn case1_nearly_incompressible_disc_has_no_checkerboard_or_locking() {
    let fbar = Volumetric::FBar;
    let (ref_ratio, ref_force, _, _) = incompressible(0.3, fbar, true);
    println!("ν = 0.3: checkerboard ratio {ref_ratio:.3}, force {ref_force:.4e} N/m");
    let mut forces = Vec::new();
    for nu in [0.49, 0.499] {
        let (ratio, force, steps, retries) = incompressible(nu, fbar, true);
        println!(
            "ν = {nu}: checkerboard ratio {ratio:.3}, force {force:.4e} N/m, {steps} steps, {retries} retries"
        );
        // A checkerboard would make the point-to-point oscillation comparable to the whole
        // variation (ratio ~ 1); a compressible disc (ν = 0.3, no locking possible) sets
        // the level of a smooth field on this grid. Twice that level and below 0.5.
        assert!(
            ratio < (2.0 * ref_ratio).max(0.1) && ratio < 0.5,
            "ν = {nu}: pressure checkerboard ratio {ratio:.3} (ν = 0.3: {ref_ratio:.3})"
        );
        forces.push(force);
    }
    // Locking shows as a stiffening that diverges as ν → 1/2. Without it the response
    // tends to the incompressible limit: the plane-strain modulus E/(1 − ν²) changes by
    // 1.2 % from ν = 0.49 to 0.499, and the bulk that ν adds is squeezed out sideways
    // (free surfaces). 10 % allows for the large-strain contact nonlinearity.
    let ratio = forces[1] / forces[0];
    assert!(
        ratio < 1.10 && ratio > 0.95,
        "force at ν = 0.499 / ν = 0.49 = {ratio:.3}: locking"
    );
}

/// Figures for the report: ratio and force with the standard strain and with F-bar.
#[test]
#[ignore = "figures only (~2 min): cargo test --release --test engine -- --ignored case1_figures --nocapture"]
fn case1_figures() {
    for vol in [Volumetric::Standard, Volumetric::FBar] {
        for nu in [0.3, 0.49, 0.499] {
            let (ratio, force, steps, retries) = incompressible(nu, vol, false);
            println!(
                "FIG {vol:?} ν = {nu}: checkerboard ratio {ratio:.3}, force {force:.4e} N/m, {steps} steps, {retries} retries"
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// 2. Perfect plasticity and a tiny yield stress

#[test]
fn case2_perfect_plasticity_and_tiny_yield_stress() {
    // H = 0 with the paper's σy to ε = 0.3, and σy = 1e-3 E (10 kPa) with H = 0: the disc
    // flows almost like a fluid under the wall. Kinematics finite: large strain.
    for (sy, label) in [
        (0.4e6, "H = 0, σy = 0.4 MPa"),
        (1e-3 * YOUNG, "σy = 1e-3 E"),
    ] {
        let st = SolverSettings {
            kinematics: mpmcd::mpm::Kinematics::Finite,
            ..settings(1e-4)
        };
        let (mut s, top) = squeezed_disc(von_mises(0.45, sy, 0.0), 12.0, st, 0.5);
        let (steps, w_in, pen, retries) =
            run_checked(&mut s, label, QUASI_STATIC_SLACK, 1e-9, |s| {
                s.walls[top].travel < 0.3 * DIAMETER
            });
        let fp = mpmcd::analysis::measure::plastic_fraction(&s);
        println!(
            "{label}: {steps} steps, {retries} retries, W_in {w_in:.3e} J/m, E {:.3e} J/m, \
             plastic fraction {fp:.2}, penetration {pen:.3} cell",
            energy(&s)
        );
        // The plastic work dissipates most of the input: at ε = 0.3 nearly the whole disc
        // has yielded (perfect plasticity, strain 30 × the yield strain or more).
        assert!(fp > 0.5, "{label}: plastic fraction {fp}");
        // The stored energy is bounded by σy²/(2E)·V per point of yielded material plus
        // the elastic rest: for σy = 1e-3 E it is ≤ 1e-3 of the wall work here.
        if sy < 1e5 {
            assert!(
                energy(&s) < 0.05 * w_in,
                "{label}: stored {:e} of {w_in:e}",
                energy(&s)
            );
        }
    }
}

// ---------------------------------------------------------------------------------------
// 3. Time steps far above the explicit limit

#[test]
fn case3_time_steps_100_and_1000_times_the_explicit_limit() {
    for factor in [100.0, 1000.0] {
        let (probe, _) = squeezed_disc(elastic(YOUNG, 0.45), 12.0, settings(1e-5), 0.05);
        let dt = factor * probe.explicit_limit();
        // A slow wall (0.05 m/s) so that the 1000× step (26 ms) still moves it 0.26 cell.
        let (mut s, top) = squeezed_disc(elastic(YOUNG, 0.45), 12.0, settings(dt), 0.05);
        let what = format!("dt = {factor} × cell/c_p");
        // Few steps: the quadrature error of the wall work is ~ 1/n; 10 % for n ≥ 3.
        let (steps, _, pen, retries) = run_checked(&mut s, &what, 0.10, 1e-9, |s| {
            s.walls[top].travel < 0.05 * DIAMETER
        });
        println!(
            "{what} (dt = {dt:.2e} s): {steps} steps, {retries} retries, penetration {pen:.3} cell"
        );
        // The disc carries the load: the bottom wall sees a compressive force.
        assert!(
            s.walls[0].normal_force() > 0.0,
            "{what}: no load on the bottom wall"
        );
    }
}

// ---------------------------------------------------------------------------------------
// 4. Size ratio 10:1, a disc 2 cells across

#[test]
fn case4_size_ratio_ten_and_a_disc_two_cells_across() {
    // Big disc D = 60 mm on 3 mm cells (20 cells); small disc 6 mm (2 cells) approaching
    // it at 0.5 m/s from a gap of half a cell, no walls, no gravity.
    let cell = 3e-3;
    let mut s = Scene::new(cell, settings(2e-5)).unwrap();
    let m = s.add_material(elastic(YOUNG, 0.45));
    let (rb, rs) = (0.03, 0.003);
    s.add_disc(Vec2::zeros(), rb, m, Vec2::zeros()).unwrap();
    s.add_disc(
        Vec2::new(0.0, rb + rs + 0.5 * cell),
        rs,
        m,
        Vec2::new(0.0, -0.5),
    )
    .unwrap();
    let warnings = s.check();
    println!("scene check: {warnings:?}");
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("body 1") && w.contains("cells across")),
        "the 2-cell disc is reported as under-resolved: {warnings:?}"
    );
    // A warning is one sentence: no run of spaces from a lost line continuation.
    assert!(warnings.iter().all(|w| !w.contains("  ")), "{warnings:?}");
    // No external work: E(t) ≤ E(0). Slack 1e-6 of E(0): round-off of the energy sums
    // (the scheme itself conserves or dissipates).
    let e0 = energy(&s);
    let (steps, _, pen, retries) = run_checked(&mut s, "10:1", 1e-6, e0, |s| s.step_count < 400);
    let v_small = s.bodies[1].momentum() / s.bodies[1].mass();
    println!(
        "10:1: {steps} steps, {retries} retries, penetration {pen:.3} cell, small disc v = {:.3?} m/s, E/E0 = {:.3}",
        v_small,
        energy(&s) / e0
    );
    // Momentum is conserved by the contact impulses (equal and opposite); 1e-6 covers
    // the round-off of sums over ~1000 points and the NLGS tolerance (1e-6 on impulses).
    let p = s.momentum();
    let p0 = s.bodies[1].mass() * 0.5;
    assert!(
        (p.y + p0).abs() < 1e-6 * p0,
        "momentum y {} vs {}",
        p.y,
        -p0
    );
    // The small disc bounced: it moves up (away from the big one) at the end.
    assert!(v_small.y > 0.0, "small disc still approaching: {v_small:?}");
}

// ---------------------------------------------------------------------------------------
// 5. Stiffness ratio 1000:1

#[test]
fn case5_stiffness_ratio_1000() {
    // Two discs D = 20 mm, 10 cells across, soft (E = 10 MPa) at rest and stiff
    // (E = 10 GPa) approaching at 0.5 m/s from a quarter-cell gap.
    let d = 0.02;
    let cell = d / 10.0;
    let mut s = Scene::new(cell, settings(2e-5)).unwrap();
    let soft = s.add_material(elastic(YOUNG, 0.45));
    let stiff = s.add_material(elastic(1000.0 * YOUNG, 0.3));
    s.add_disc(Vec2::zeros(), d / 2.0, soft, Vec2::zeros())
        .unwrap();
    s.add_disc(
        Vec2::new(d + 0.25 * cell, 0.0),
        d / 2.0,
        stiff,
        Vec2::new(-0.5, 0.0),
    )
    .unwrap();
    let e0 = energy(&s);
    // 600 steps of 20 µs: contact lasts ~ a few ms (soft disc, Hertz-like); slack as case 4.
    let (steps, _, pen, retries) = run_checked(&mut s, "1000:1", 1e-6, e0, |s| s.step_count < 600);
    let v: Vec<f64> = s
        .bodies
        .iter()
        .map(|b| (b.momentum() / b.mass()).x)
        .collect();
    println!(
        "1000:1: {steps} steps, {retries} retries, penetration {pen:.3} cell, v = {v:.3?} m/s, E/E0 = {:.3}",
        energy(&s) / e0
    );
    // The soft disc was pushed away (moves −x), the stiff one slowed down.
    assert!(v[0] < 0.0 && v[1] > -0.5, "velocities {v:?}");
}

// ---------------------------------------------------------------------------------------
// 6. Fast loading

/// A loose packing of `count` discs in a box with four walls; returns the scene and the
/// top wall's index.
fn boxed_packing(count: usize, target: f64, cells: f64, dt: f64) -> (Scene, usize, f64) {
    let p = PackingSpec {
        count,
        d_min: 2e-3,
        d_max: 4e-3,
        seed: 3,
        width: None,
        target_fraction: target,
        prep_friction: 0.0,
    }
    .generate()
    .unwrap();
    let mut s = Scene::new(2.8e-3 / cells, settings(dt)).unwrap();
    let m = s.add_material(elastic(YOUNG, 0.45));
    for d in &p.discs {
        s.add_disc(
            Vec2::new(d.center[0], d.center[1]),
            d.radius,
            m,
            Vec2::zeros(),
        )
        .unwrap();
    }
    let (lo, hi) = (p.box_min, p.box_max);
    s.add_wall(Vec2::new(0.0, lo[1]), Vec2::new(0.0, 1.0), 0.0)
        .unwrap();
    let top = s
        .add_wall(Vec2::new(0.0, hi[1]), Vec2::new(0.0, -1.0), 0.0)
        .unwrap();
    s.add_wall(Vec2::new(lo[0], 0.0), Vec2::new(1.0, 0.0), 0.0)
        .unwrap();
    s.add_wall(Vec2::new(hi[0], 0.0), Vec2::new(-1.0, 0.0), 0.0)
        .unwrap();
    (s, top, (hi[0] - lo[0]) * (hi[1] - lo[1]))
}

fn packing_fraction(s: &Scene, top: usize, box0: f64, width: f64) -> f64 {
    mpmcd::analysis::measure::particle_volume(s) / (box0 - width * s.walls[top].travel)
}

/// Interpenetration 0.066 cell with body contacts every half cell (the option
/// `body_contact_spacing: 0.5`); at the default one per cell it is 0.163 (the larger
/// body's boundary sagging between the smaller one's contacts), 0.34 with node-based
/// contact.
#[test]
fn case6_wall_at_20_m_per_s_hits_a_packing() {
    // 6 discs, 4 cells across the mean diameter, h = 5 µs: the wall moves 0.14 cell per
    // step and the discs it hits cross many cells over the 1.5 ms of the run.
    let (mut s, top, area) = boxed_packing(6, 0.6, 4.0, 5e-6);
    // Body contacts every half cell (`body_contact_spacing: 0.5`): at one per cell the
    // larger body's boundary sags 0.163 cell into the smaller one between two contacts.
    s.settings.contact.body_marker_spacing = 2;
    s.walls[top].velocity = Vec2::new(0.0, -20.0);
    let cell = s.grid.cell;
    let height = s.walls[top].point.y - s.walls[0].point.y;
    let _ = area;
    // The impact is not quasi-static: each step's force-times-travel is exact to O(h) in
    // the impulse; 5 % covers it over ~300 steps (measured far below).
    let (steps, w_in, pen, retries) = run_checked(&mut s, "20 m/s", 0.05, 1e-9, |s| {
        s.walls[top].travel < 0.3 * height
    });
    let travelled: f64 = s
        .bodies
        .iter()
        .flat_map(|b| b.points.displacement.iter())
        .map(|u| u.norm())
        .fold(0.0, f64::max)
        / cell;
    println!(
        "20 m/s: {steps} steps, {retries} retries, W_in {w_in:.3e} J/m, penetration {pen:.3} cell, \
         farthest point moved {travelled:.1} cells"
    );
    assert!(travelled > 3.0, "points crossed only {travelled:.1} cells");
}

// ---------------------------------------------------------------------------------------
// 7. Compaction past Φ = 0.97

/// Energy bounded (node-based contact blew up at step 95), interpenetration 0.069 cell.
///
/// At 6 cells across the mean diameter (the smallest disc 4.3 cells: at 4 across the mean
/// it would be 2.9, below the scene check's `MIN_CELLS_ACROSS`) and with body contacts
/// every half cell (`body_contact_spacing: 0.5`, the setting docs/scripting.md gives for
/// packings past Φ ≈ 0.97). Measured deepest interpenetration toward Φ = 0.99:
///
/// | cells across ⟨d⟩ | contacts 1 per cell | 2 per cell |
/// |---|---|---|
/// | 4 | 1.01 | 0.095 |
/// | 6 | 0.209 | 0.069 |
/// | 8 | 0.124 | 0.061 |
///
/// (With the ghost penalty at β = 3 and the contacts' weights scaled down on the light
/// outer nodes, the engine before the default β = 0.3: 0.68 / 0.159 / 0.167 at one
/// contact per cell, 0.122 / 0.058 / 0.053 at two.)
///
/// At one contact per cell the deepest point is a boundary marker of the smaller disc
/// between two of its own contact markers, bulging into the larger one as the last voids
/// close; the bulge is a fraction of the strain, so it shrinks slowly (in cells) with the
/// resolution. Adding such markers as contacts only once they overlap (0.03–0.05 cell) did
/// not help: 0.15–0.18 cell at 6 cells, and at 0.02 cell the push-out of the initial
/// overlaps pumped energy (blow-up at step 7).
#[test]
fn case7_compaction_toward_phi_099() {
    let cells = 6.0;
    // dt = 1e-5 s at 4 cells, scaled with the cell: the same multiple of cell/c_p.
    let (mut s, top, box0) = boxed_packing(8, 0.9, cells, 1e-5 * 4.0 / cells);
    s.settings.contact.body_marker_spacing = 2;
    let width = {
        let w = &s.walls;
        (w[3].point.x - w[2].point.x).abs()
    };
    s.walls[top].motion = Some(Box::new(Ramp {
        speed: 1.0,
        ramp: 1e-4,
    }));
    let target = 0.99;
    let (steps, w_in, pen, retries) =
        run_checked(&mut s, "Φ → 0.99", QUASI_STATIC_SLACK, 1e-9, |s| {
            packing_fraction(s, top, box0, width) < target && s.step_count < 3000
        });
    let phi = packing_fraction(&s, top, box0, width);
    println!(
        "Φ → {target}: reached Φ = {phi:.4} in {steps} steps, {retries} retries, W_in {w_in:.3e} J/m, \
         penetration {pen:.3} cell, σ = {:.3e} Pa",
        s.walls[0].normal_force() / width
    );
    assert!(phi >= target, "compaction stopped at Φ = {phi}");
}

// ---------------------------------------------------------------------------------------
// 8. A still scene stays still

#[test]
fn case8_still_scene_stays_still_for_ten_thousand_steps() {
    // Two touching discs (gap 0) resting on a wall (gap 0), no load, no gravity, 4 cells
    // across each: a tiny scene, 10⁴ steps.
    let d = 0.004;
    let cell = d / 4.0;
    let mut s = Scene::new(cell, settings(1e-5)).unwrap();
    let m = s.add_material(elastic(YOUNG, 0.45));
    s.add_disc(Vec2::new(0.0, d / 2.0), d / 2.0, m, Vec2::zeros())
        .unwrap();
    s.add_disc(Vec2::new(d, d / 2.0), d / 2.0, m, Vec2::zeros())
        .unwrap();
    s.add_wall(Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), 0.0)
        .unwrap();
    let x0: Vec<Vec2> = s
        .bodies
        .iter()
        .flat_map(|b| b.points.position.clone())
        .collect();
    // Zero stress and velocity give zero forces and impulses exactly, so E stays 0;
    // the floor 1e-30 J/m (~ a displacement of 1e-17 m) is round-off of nothing.
    let (steps, _, pen, retries) =
        run_checked(&mut s, "still", 0.0, 1e-30, |s| s.step_count < 10_000);
    let x1: Vec<Vec2> = s
        .bodies
        .iter()
        .flat_map(|b| b.points.position.clone())
        .collect();
    let moved = x0
        .iter()
        .zip(&x1)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    println!(
        "still: {steps} steps, {retries} retries, E = {:e} J/m, largest displacement {moved:e} m, penetration {pen:.3} cell",
        energy(&s)
    );
    // No motion: below 1e-9 cell (round-off of positions of order 1e-3 m is 1e-19 m).
    assert!(moved < 1e-9 * cell, "moved {moved:e} m");
    assert_eq!(retries, 0);
}
