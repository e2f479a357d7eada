//! Wall contact against analytic solutions: a block squeezed between frictionless walls,
//! free at its sides (uniaxial stress) or confined by two more walls (uniaxial strain).
//! Both states are homogeneous, so the wall force is known exactly; what the test sees is
//! how well the contact and the boundary of the body carry it at a coarse resolution
//! (6 cells across, the compaction's) and at large time steps.
//!
//! Why these tests exist: without the ghost penalty (`ghost_penalty: 0`) the confined
//! block carried 57% of the analytic force at 3× the explicit step and its volume fell by
//! half of what the box lost; the free block 89%. The outer nodes of the body, held by
//! nothing but the outermost points, receded under their stress, and the boundary
//! material lost compression that its positions (held by the contacts) said it had.
//! (With the contacts acting on the outer nodes too, as now, it carries 37% without it.)

use crate::common;
use common::block;

use mpmcd::material::{LinearElastic, Material};
use mpmcd::math::Vec2;
use mpmcd::{Scene, SolverSettings};

/// Paper material: E = 10 MPa, ν = 0.45, ρ = 1000 kg/m³.
const YOUNG: f64 = 10e6;
const POISSON: f64 = 0.45;
const DENSITY: f64 = 1000.0;
/// Block side (m) and cells across it.
const SIDE: f64 = 3e-3;
const CELLS: f64 = 6.0;

struct Squeeze {
    /// Wall force over the analytic one at the strains checked.
    ratio: Vec<(f64, f64)>,
    /// Block area over its initial area, and the analytic value, at the last strain.
    area: (f64, f64),
}

/// Squeezes the block to each strain of `at` with the top wall at `speed` (m/s) and a
/// step of `mult` × cell/c_p; `confined` adds the side walls.
fn squeeze(confined: bool, mult: f64, speed: f64, ghost: f64, at: &[f64]) -> Squeeze {
    squeeze_held(confined, mult, speed, ghost, 0.0, at)
}

/// [`squeeze`] with the ghost hold β_h = `hold` (`ghost_hold`).
fn squeeze_held(
    confined: bool,
    mult: f64,
    speed: f64,
    ghost: f64,
    hold: f64,
    at: &[f64],
) -> Squeeze {
    let cell = SIDE / CELLS;
    let law = LinearElastic::new(YOUNG, POISSON, DENSITY).unwrap();
    let c_p = law.p_wave_speed();
    let settings = SolverSettings {
        dt: mult * cell / c_p,
        flip: 0.0,
        ghost_penalty: ghost,
        ghost_hold: hold,
        ..Default::default()
    };
    let mut s = Scene::new(cell, settings).unwrap();
    s.add_material(Material::LinearElastic(law.clone()));
    // Off the grid lines by 0.3 cell, so that no boundary sits on a node line.
    let c0 = Vec2::new(0.3 * cell, 0.3 * cell);
    s.add_body(block(cell, SIDE, SIDE, c0, DENSITY)).unwrap();
    s.add_wall(c0, Vec2::new(0.0, 1.0), 0.0).unwrap();
    let top = s
        .add_wall(c0 + Vec2::new(0.0, SIDE), Vec2::new(0.0, -1.0), 0.0)
        .unwrap();
    if confined {
        s.add_wall(c0, Vec2::new(1.0, 0.0), 0.0).unwrap();
        s.add_wall(c0 + Vec2::new(SIDE, 0.0), Vec2::new(-1.0, 0.0), 0.0)
            .unwrap();
    }
    let (lambda, mu) = (law.lambda(), law.shear());
    // Uniaxial strain: σyy = (λ + 2μ) εyy; uniaxial (plane-strain) stress: σyy =
    // E/(1 − ν²) εyy. The small-strain update integrates Δε in the current
    // configuration, so εyy is the logarithmic strain ln(h0/h).
    let modulus = if confined {
        lambda + 2.0 * mu
    } else {
        YOUNG / (1.0 - POISSON * POISSON)
    };
    let area0 = s.bodies[0].volume();
    let t_ramp = 0.01 * SIDE / speed;
    let (mut t, mut k) = (0.0, 0);
    let mut ratio = Vec::new();
    let mut area = (0.0, 0.0);
    while k < at.len() {
        let f = if t < t_ramp {
            0.5 - 0.5 * (std::f64::consts::PI * t / t_ramp).cos()
        } else {
            1.0
        };
        s.walls[top].velocity = Vec2::new(0.0, -speed * f);
        let r = s.step().unwrap();
        assert!(r.contact.converged, "NLGS converged");
        t += r.dt;
        let eps = s.walls[top].travel / SIDE;
        if eps >= at[k] {
            let xs: Vec<f64> = s.bodies[0].surface.iter().map(|x| x.x).collect();
            let width = xs.iter().cloned().fold(f64::MIN, f64::max)
                - xs.iter().cloned().fold(f64::MAX, f64::min);
            let log_strain = -(1.0 - eps).ln();
            let analytic = modulus * log_strain * width;
            ratio.push((eps, s.walls[top].normal_force() / analytic));
            // Uniaxial strain keeps the width, so the area follows the height.
            area = (s.bodies[0].volume() / area0, 1.0 - eps);
            k += 1;
        }
    }
    Squeeze { ratio, area }
}

/// Tolerance on the wall force: the dynamic overstress of the moving wall ρ c_p v is
/// 1e4 Pa at 0.05 m/s, 0.5% of σyy at ε = 0.05 when confined and 1.5% when free; the
/// discretisation at 6 cells measured 0.8–1.3% below the analytic force when free and
/// 1.7–2.2% when confined, at β = 10 (3× and 10×). 3%.
const FORCE_TOL: f64 = 0.03;

/// β of the ghost penalty at which the blocks meet [`FORCE_TOL`].
const LARGE_BETA: f64 = 10.0;

/// Free, at β = 10 the block meets 3%. At the default β = 0.3 it is softer (measured
/// 96.9–97.7% of the analytic force at 3× and 10×; see the confined block below for
/// why the default is small); bound 0.95 there, against a regression.
#[test]
fn free_block_carries_the_uniaxial_stress_force() {
    let default = mpmcd::SolverSettings::default().ghost_penalty;
    for (beta, lo) in [(LARGE_BETA, 1.0 - FORCE_TOL), (default, 0.95)] {
        for mult in [3.0, 10.0] {
            let r = squeeze(false, mult, 0.05, beta, &[0.05, 0.08]);
            println!(
                "free block, β = {beta}, {mult}× cell/c_p: F/F_analytic {:?}",
                r.ratio
            );
            for (eps, q) in &r.ratio {
                assert!(
                    (lo..1.0 + FORCE_TOL).contains(q),
                    "β = {beta}, {mult}×: ε = {eps:.3}: F/F_analytic = {q:.4}"
                );
            }
        }
    }
}

/// Confined, at β = 10 the block meets the same 3% and fills the box to 0.5%. At the
/// default β = 0.3 it is softer (measured 89.7–91.3% of the analytic force at 3× and 10×,
/// up to 0.9% more area than the box): the default is small because the penalty, a
/// viscosity on the boundary nodes, also keeps coarse particles from bending (see
/// `scene::default_ghost_penalty`); a square block aligned with the grid is the case
/// that needs it most. Bounds 0.88 and 1% there: a regression shows, the known
/// shortfall does not fail.
#[test]
fn confined_block_carries_the_uniaxial_strain_force_and_loses_the_box_area() {
    let default = mpmcd::SolverSettings::default().ghost_penalty;
    // (β, lowest and highest F/F_analytic, largest relative excess of area over the box)
    let cases = [
        (LARGE_BETA, 1.0 - FORCE_TOL, 1.0 + FORCE_TOL, 5e-3),
        (default, 0.88, 1.0 + FORCE_TOL, 1e-2),
    ];
    for (beta, lo, hi, area_tol) in cases {
        for mult in [3.0, 10.0] {
            let r = squeeze(true, mult, 0.05, beta, &[0.05, 0.08]);
            println!(
                "confined block, β = {beta}, {mult}× cell/c_p: F/F_analytic {:?}, area {:.5} (box {:.5})",
                r.ratio, r.area.0, r.area.1
            );
            for (eps, q) in &r.ratio {
                assert!(
                    (lo..hi).contains(q),
                    "β = {beta}, {mult}×: ε = {eps:.3}: F/F_analytic = {q:.4}"
                );
            }
            // The block fills the box: its area falls with the box's. An overlap of the
            // walls of 0.01 cell per side would leave 0.7% more area; measured 0.14% at
            // β = 10.
            assert!(
                (r.area.0 / r.area.1 - 1.0).abs() < area_tol,
                "β = {beta}, {mult}×: area {:.5} of the initial, box {:.5}",
                r.area.0,
                r.area.1
            );
        }
    }
}

/// The same benchmark without the ghost penalty fails it by far: the test above can
/// fail, and the penalty is what makes it pass.
#[test]
fn without_the_ghost_penalty_the_confined_block_is_far_too_soft() {
    let r = squeeze(true, 3.0, 0.05, 0.0, &[0.08]);
    println!(
        "confined block without ghost penalty: {:?}, area {:?}",
        r.ratio, r.area
    );
    assert!(r.ratio[0].1 < 0.8, "{:?}", r.ratio);
}

/// The ghost penalty is a fixed viscosity (γ = η/h): what it does to the confined block
/// does not depend on the step. Measured at the default β: F/F_analytic 0.916 / 0.909 at
/// 1× / 10× the explicit step (ε = 0.05), −0.7%, the large step's own softening. With
/// a fixed stiffness instead (γ = 0.52 E', the default's value at 1×) it rose to 0.967
/// at 10× (+5.7%), the drift of the outer nodes being held by γh. Bound 1.5%.
#[test]
fn the_ghost_penalty_does_the_same_at_every_step() {
    let default = mpmcd::SolverSettings::default().ghost_penalty;
    let f = |mult| squeeze(true, mult, 0.05, default, &[0.05]).ratio[0].1;
    let (f1, f10) = (f(1.0), f(10.0));
    println!("confined block, default β: F/F_analytic {f1:.4} at 1×, {f10:.4} at 10×");
    assert!(
        (f10 / f1 - 1.0).abs() < 0.015,
        "F/F_analytic {f1:.4} at 1×, {f10:.4} at 10×"
    );
}

/// The penalty's viscosity relaxes over the duration of a loading: the confined block
/// squeezed 100× slower (at a 100× longer step, the same 200 steps) keeps less of the
/// analytic force, measured 0.925 at 0.05 m/s and 0.760 at 0.0005 m/s (ε = 0.08), and
/// tends to the state without the penalty (0.38). The ghost hold, a spring on the
/// total displacement, holds the outer nodes at any speed: at β_h = 0.3 measured 0.988 /
/// 0.993 (0.05 / 0.0005 m/s). Bounds: with the hold within [`FORCE_TOL`] of the analytic
/// force at both speeds and within 1.5% of each other (the dynamic overstress ρ c_p v of
/// the faster wall is 0.5% of σyy, see [`FORCE_TOL`]); without it the slow block loses
/// more than 10% against the fast one, so the test sees the defect the hold removes.
#[test]
fn the_ghost_hold_keeps_the_confined_block_stiff_at_any_loading_speed() {
    let default = mpmcd::SolverSettings::default().ghost_penalty;
    let at = [0.05, 0.08];
    let force = |speed: f64, hold: f64| {
        let r = squeeze_held(true, 10.0 * 0.05 / speed, speed, default, hold, &at);
        println!(
            "confined block, {speed} m/s, β_h = {hold}: F/F_analytic {:?}",
            r.ratio
        );
        r.ratio.iter().map(|(_, q)| *q).collect::<Vec<f64>>()
    };
    let (fast, slow) = (force(0.05, 0.3), force(0.0005, 0.3));
    for (f, s) in fast.iter().zip(&slow) {
        assert!(
            (f - 1.0).abs() < FORCE_TOL && (s - 1.0).abs() < FORCE_TOL,
            "{f} {s}"
        );
        assert!((s / f - 1.0).abs() < 0.015, "fast {f}, slow {s}");
    }
    let (fast, slow) = (force(0.05, 0.0), force(0.0005, 0.0));
    assert!(
        slow[1] < 0.9 * fast[1],
        "without the hold: fast {fast:?}, slow {slow:?}"
    );
}
