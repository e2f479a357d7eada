//! Grid transfers and the kinematic update against exact motions: rigid translation (and
//! `Scene::add_body`'s checks), the uniform-strain patch test, and rigid rotation with
//! small and finite kinematics.

use crate::common::{node_x, velocity_for_increment, Lcg};
use mpmcd::body::{Body, Points};
use mpmcd::material::MaterialState;
use mpmcd::math::{Mat2, Sym, Vec2};
use mpmcd::mpm::{BodySolver, Kinematics, StepParams};
use mpmcd::{Scene, SolverSettings};

use super::{
    dropped_gradient, elastic, elastic_law, elastic_stress, hand_body, lattice_points,
    random_points, spin_correction, sym_max, sym_max_diff, DENSITY, YOUNG,
};

// ---------------------------------------------------------------------------------------
// 1. Rigid translation
// ---------------------------------------------------------------------------------------

/// A free disc (no walls, no gravity) given a uniform velocity translates rigidly: no
/// stress, conserved momentum, displacement v·t, unchanged volumes.
///
/// The velocity moves the points by exactly one cell in x and half a cell in y per step,
/// so the lattice body keeps its points on grid nodes, cell edges and cell centres at
/// every step (to round-off, which makes `floor` pick either neighbouring stencil: both
/// must work). Run for the generated disc and the lattice body, FLIP and PIC, small and
/// finite kinematics.
#[test]
fn free_disc_translates_rigidly_without_stress() {
    let cell = 5e-3;
    let dt = 1e-4;
    let steps = 50;
    let v0 = Vec2::new(cell / dt, 0.5 * cell / dt);
    let center = Vec2::new(0.0, 0.03);
    let radius = 0.02;
    let mut worst_stress: f64 = 0.0;
    let mut worst_mom: f64 = 0.0;
    let mut worst_disp: f64 = 0.0;
    for lattice in [false, true] {
        for kinematics in [Kinematics::Small, Kinematics::Finite] {
            for flip in [1.0, 0.0] {
                let settings = SolverSettings {
                    dt,
                    flip,
                    kinematics,
                    ..Default::default()
                };
                let mut s = Scene::new(cell, settings).unwrap();
                let m = s.add_material(elastic());
                if lattice {
                    let xs = lattice_points(center, radius, cell);
                    let on_knots = xs
                        .iter()
                        .filter(|x| {
                            let f = x.x / cell;
                            (f - f.round()).abs() < 1e-12
                        })
                        .count();
                    assert!(on_knots > xs.len() / 3, "points on cell edges: {on_knots}");
                    let n_markers = (2.0 * std::f64::consts::PI * radius / (0.25 * cell)).ceil();
                    let b = hand_body(&xs, center, radius, v0, n_markers as usize);
                    s.add_body(b).unwrap();
                } else {
                    s.add_disc(center, radius, m, v0).unwrap();
                }
                assert!(!s.plan().walls && !s.plan().gravity);
                let p0 = s.momentum();
                let x0 = s.bodies[0].points.position.clone();
                let m0 = s.bodies[0].surface.clone();
                let vol0 = s.bodies[0].points.volume.clone();
                for _ in 0..steps {
                    s.step().unwrap();
                    let b = &s.bodies[0];
                    // Round-off bound: the strain increment Σ_I Δu_I ⊗ ∇N_I of a uniform
                    // Δu (|Δu| ≈ 1.1 cell) cancels 16 terms of size |Δu|/cell, leaving
                    // ~16·1e-16·1.1 ≈ 2e-15 per step, 1e-13 after 50 steps, i.e. a stress
                    // of ~(λ + 2μ)·1e-13 ≈ 4e-13 E. 1e-9 E leaves three orders of margin
                    // and still catches any kernel whose gradients do not sum to zero
                    // (a 1e-6 defect gives ~1e-6 E).
                    for st in &b.points.state {
                        let smax = sym_max(&st.stress);
                        worst_stress = worst_stress.max(smax / YOUNG);
                        assert!(smax < 1e-9 * YOUNG, "stress {smax} Pa");
                    }
                    // Σ m_p v_p = Σ_I m_I v_I and v = vⁿ up to round-off of the solve
                    // (~1e-16 per operation, a few hundred per dof): 1e-12 relative.
                    let dp = (s.momentum() - p0).norm() / p0.norm();
                    worst_mom = worst_mom.max(dp);
                    assert!(dp < 1e-12, "momentum drift {dp:e}");
                }
                let t = steps as f64 * dt;
                let b = &s.bodies[0];
                let ut = v0 * t;
                // Displacement: 50 increments of Σ N_I Δu_I, each exact to a few 1e-16
                // (partition of unity, vⁿ = Σwmv/Σwm): ~1e-14 relative, bound 1e-12.
                for (q, u) in b.points.displacement.iter().enumerate() {
                    let e = (u - ut).norm() / ut.norm();
                    worst_disp = worst_disp.max(e);
                    assert!(e < 1e-12, "point {q}: displacement error {e:e}");
                    let ex = (b.points.position[q] - x0[q] - ut).norm() / ut.norm();
                    assert!(ex < 1e-12, "point {q}: position error {ex:e}");
                }
                // Boundary markers follow the same grid displacement.
                for (x, x0) in b.surface.iter().zip(&m0) {
                    let e = (x - x0 - ut).norm() / ut.norm();
                    assert!(e < 1e-12, "marker error {e:e}");
                }
                // det(I + ∇Δu) = 1 + O(1e-15) per step: volumes to 1e-12.
                for (v, v0) in b.points.volume.iter().zip(&vol0) {
                    assert!((v / v0 - 1.0).abs() < 1e-12);
                }
            }
        }
    }
    println!(
        "rigid translation: max stress {worst_stress:.2e} E (tol 1e-9), momentum drift \
         {worst_mom:.2e} (tol 1e-12), displacement error {worst_disp:.2e} (tol 1e-12)"
    );
}

/// `Scene::add_body` refuses a body whose material does not exist or that has no points.
#[test]
fn add_body_checks_its_input() {
    let mut s = Scene::new(1e-3, SolverSettings::default()).unwrap();
    let b = hand_body(
        &[Vec2::new(0.0, 0.0)],
        Vec2::zeros(),
        1e-3,
        Vec2::zeros(),
        16,
    );
    assert!(s.add_body(b.clone()).is_err(), "no material yet");
    s.add_material(elastic());
    let mut empty = b.clone();
    empty.points = Points::default();
    assert!(s.add_body(empty).is_err());
    assert_eq!(s.add_body(b.clone()).unwrap(), 0);
    let mut b2 = b;
    b2.id = 7;
    assert_eq!(s.add_body(b2).unwrap(), 1);
    assert_eq!(s.bodies[1].id, 1);
    // The solver workspace exists: the bodies step.
    s.step().unwrap();
}

// ---------------------------------------------------------------------------------------
// 2. Patch test
// ---------------------------------------------------------------------------------------

/// Uniform strain patch test through the solver API: nodal increments of a linear field
/// Δu_I = u₀ + L(x_I − c) must give every point, interior or at the edge, the exact
/// plane-strain stress σ_old + C:sym L (σzz gets λ tr ε), and must move it by exactly
/// u₀ + L(x_p − c) with V ← det(I + L)V. Cubic B-splines reproduce linear fields, so this
/// holds at any point whose 4×4 stencil is complete (every body node with a weight is
/// active), whatever the point density or position: generated disc, lattice points on
/// knots, random points. Point velocities and old stresses are random, so vⁿ and the old
/// stress are arbitrary; θ = 0.5 and 0.75 check the increment formula.
///
/// With finite kinematics the exact answer is σ = R σ_old Rᵀ + C:ln V, computed here
/// independently from an SVD F = W Σ Zᵀ (R = W Zᵀ, ln V = W ln Σ Wᵀ).
#[test]
#[allow(clippy::needless_range_loop)] // q indexes several parallel point arrays
fn uniform_strain_patch_test() {
    let cell = 4e-3;
    let center = Vec2::new(0.0213, -0.0087);
    let radius = 0.015;
    let mut rng = Lcg(2024);
    let l = Mat2::new(1.3e-3, -0.7e-3, 0.4e-3, -2.1e-3);
    let u0 = Vec2::new(2e-4, -1e-4);
    let c = center + Vec2::new(0.003, -0.002);
    let mat = elastic();
    let law = elastic_law();
    let mut worst_dropped: f64 = 0.0;
    let bodies = vec![
        Body::disc(0, 0, DENSITY, center, radius, cell, 2, Vec2::zeros()).unwrap(),
        hand_body(
            &lattice_points(center, radius, cell),
            center,
            radius,
            Vec2::zeros(),
            64,
        ),
        hand_body(
            &random_points(center, radius, 300, &mut rng),
            center,
            radius,
            Vec2::zeros(),
            64,
        ),
    ];
    let mut worst: f64 = 0.0;
    for base in &bodies {
        for theta in [0.5, 0.75] {
            for kinematics in [Kinematics::Small, Kinematics::Finite] {
                let mut body = base.clone();
                for q in 0..body.points.len() {
                    body.points.velocity[q] = Vec2::new(rng.next(), rng.next()) * 0.3;
                    body.points.state[q].stress = Sym::new(
                        2e4 * rng.next(),
                        2e4 * rng.next(),
                        2e4 * rng.next(),
                        2e4 * rng.next(),
                    );
                }
                let p = StepParams {
                    dt: 2e-4,
                    theta,
                    flip: 1.0,
                    kinematics,
                    gravity: Vec2::zeros(),
                    ghost_penalty: 3.0,
                    ghost_hold: 0.0,
                    explicit_step: f64::INFINITY,
                };
                let mut s = BodySolver::default();
                s.particle_to_grid(&body, cell, Vec2::zeros());
                let field = |x: Vec2| u0 + l * (x - c);
                let dropped = dropped_gradient(&body, &s, cell, field);
                worst_dropped = worst_dropped.max(dropped.iter().cloned().fold(0.0, f64::max));
                let du: Vec<Vec2> = s.nodes.iter().map(|n| field(node_x(*n, cell))).collect();
                let v = velocity_for_increment(&s, &du, &p);
                // The engine's increment reproduces the prescribed Δu (round-off of v).
                for (a, b) in s.increment(&v, &p).iter().zip(&du) {
                    assert!((a - b).norm() < 1e-12 * b.norm().max(1e-4));
                }
                s.residual(&body, &mat, &v, &p);
                let f = Mat2::identity() + l;
                let (rot, de) = match kinematics {
                    Kinematics::Small => (Mat2::identity(), 0.5 * (l + l.transpose())),
                    Kinematics::Finite => {
                        let svd = f.svd(true, true);
                        let (w, z) = (svd.u.unwrap(), svd.v_t.unwrap());
                        let ln = Mat2::from_diagonal(&svd.singular_values.map(f64::ln));
                        (w * z, w * ln * w.transpose())
                    }
                };
                let ds = elastic_stress(&de);
                for q in 0..body.points.len() {
                    let old = body.points.state[q].stress;
                    let exact = old.rotated(&rot).add(&ds);
                    // Round-off: ∇Δu sums 16 terms of size |L|·|x_I − c|/cell ≲ 6|L|, so
                    // its error is ~1e-16·16·6 ≈ 1e-14 |L|; with σ_old ≲ 2e4 Pa ~ |C:ε| the
                    // stress is exact to ~1e-14 relative. 1e-10 of max(|C:ε|, |σ_old|)
                    // catches any reproduction defect (a missing edge node changes ∇Δu by
                    // O(|L|·N_I), ≳ 1e-6 relative for the smallest weights used here).
                    // A dropped node (see `dropped_gradient`) adds at most g = dropped[q] to
                    // |∇Δu|, i.e. at most 2(λ + 2μ)·g to a stress component (|C| ≤ λ + 2μ per
                    // component, ×2 for the rotation-free sym part); that bound is added.
                    let scale = sym_max(&ds).max(sym_max(&old));
                    let tol = 1e-10 + 2.0 * law.p_wave_modulus() * dropped[q] / scale;
                    let err = sym_max_diff(&s.trial[q].stress, &exact) / scale;
                    worst = worst.max(err);
                    assert!(
                        err < tol,
                        "{kinematics:?} θ {theta}: point {q} at {:?}: stress error {err:e}",
                        body.points.position[q]
                    );
                }
                let x0 = body.points.position.clone();
                let vol0 = body.points.volume.clone();
                // Small kinematics integrates the body's mean spin exactly: points move by
                // A (x − c̄) more and the volume ratio is det(I + L + A), A = R(φ) − I − φJ,
                // φ = ½(L_yx − L_xy), c̄ the points' centroid (implicit::SpinCorrection).
                let (a, cbar) = spin_correction(kinematics, &l, &body);
                s.grid_to_particle(&mut body, &v, &p, cell);
                let det = (f + a).determinant();
                for q in 0..body.points.len() {
                    let exact = u0 + l * (x0[q] - c) + a * (x0[q] - cbar);
                    // Σ N_I Δu_I with |Δu_I| ~ 1e-4 m: exact to ~1e-15 relative.
                    let e = (body.points.displacement[q] - exact).norm() / exact.norm();
                    assert!(e < 1e-12, "displacement error {e:e}");
                    let ev = (body.points.volume[q] - det * vol0[q]).abs() / vol0[q];
                    assert!(ev < 1e-12, "volume error {ev:e}");
                }
            }
        }
    }
    println!(
        "patch test: worst stress error {worst:.2e} (tol 1e-10 + dropped-node bound); \
         largest dropped-node gradient {worst_dropped:.1e} (strain)"
    );
}

// ---------------------------------------------------------------------------------------
// 5. Rigid rotation and the kinematics
// ---------------------------------------------------------------------------------------

/// Prescribed rigid rotation, 90° in N increments, through residual + grid_to_particle
/// (no factorisation): nodal increments Δu_I = (R(Δα) − I)(x_I − c), exactly a rotation
/// of the whole body (cubic B-splines reproduce the linear field, so ∇Δu = R − I and the
/// points move on the exact rotation).
///
/// Why not the dynamic test (initial velocity ω × (x − c), free motion)? With straight-line
/// point updates no velocity field rotates a body rigidly: Δu = hω×(x−c) has
/// det(I + ∇Δu) = 1 + h²ω², a spurious dilatation h²ω²/2 per step, (π/2)·hω/2 ≈ 2.5e-3
/// after 90° in 500 steps, against which the body reacts elastically; and a disc set
/// spinning without its centrifugal pre-stress vibrates radially. Measured (12 cells,
/// ω = 3 rad/s, 500 steps of 1 ms, FLIP): max von Mises 78 Pa = 7.8e-6 E with finite and
/// 113 Pa with small kinematics, ten times ρω²R² = 8 Pa: the dynamic stress is set by the
/// dynamics and the time integration, not by the kinematics option, and cannot show the
/// 1e-6 E bound or a 100× separation. The prescribed field isolates what the kinematics
/// option is responsible for:
///
/// * Finite: F = R exactly, polar rotation R, Hencky strain 0 → no stress from zero, and
///   a pre-stress is rotated exactly: σ = R(90°) σ₀ R(90°)ᵀ.
/// * Small: Δε = sym(R − I) = (cos Δα − 1) I per step, no stress rotation, so after N
///   steps ε = −N(1 − cos Δα) I ≈ −(π/2)²/(2N) I (in-plane, ε_zz = 0) and the von Mises
///   stress is exactly 2μN(1 − cos Δα) (σxx = σyy = 2(λ+μ)ε, σzz = 2λε → q = 2μ|ε|).
#[test]
fn rigid_rotation_is_stress_free_with_finite_kinematics() {
    let cell = 4e-3;
    let center = Vec2::new(0.0101, 0.0203);
    let radius = 0.016;
    let n_steps = 200usize;
    let dalpha = std::f64::consts::FRAC_PI_2 / n_steps as f64;
    let (sn, cs) = dalpha.sin_cos();
    let r = Mat2::new(cs, -sn, sn, cs);
    let law = elastic_law();
    let mu = law.shear();
    let mat = elastic();
    let mut vm_max = [0.0f64; 2];
    for (ki, kinematics) in [Kinematics::Finite, Kinematics::Small]
        .into_iter()
        .enumerate()
    {
        for prestress in [false, true] {
            let mut body =
                Body::disc(0, 0, DENSITY, center, radius, cell, 2, Vec2::zeros()).unwrap();
            let sigma0 = Sym::new(-5e4, 0.0, 0.0, -2e4);
            if prestress {
                for st in body.points.state.iter_mut() {
                    *st = MaterialState {
                        stress: sigma0,
                        ..Default::default()
                    };
                }
            }
            let x0 = body.points.position.clone();
            let p = StepParams {
                dt: 1e-3,
                theta: 0.5,
                flip: 1.0,
                kinematics,
                gravity: Vec2::zeros(),
                ghost_penalty: 3.0,
                ghost_hold: 0.0,
                explicit_step: f64::INFINITY,
            };
            let mut s = BodySolver::default();
            for _ in 0..n_steps {
                s.particle_to_grid(&body, cell, Vec2::zeros());
                let du: Vec<Vec2> = s
                    .nodes
                    .iter()
                    .map(|n| (r - Mat2::identity()) * (node_x(*n, cell) - center))
                    .collect();
                let v = velocity_for_increment(&s, &du, &p);
                s.residual(&body, &mat, &v, &p);
                s.grid_to_particle(&mut body, &v, &p, cell);
            }
            // Points end on the exact 90° rotation: x − c → (−(y − c_y), x − c_x).
            // Finite kinematics: N = 200 rotations, each exact to ~1e-16 relative: 1e-12
            // of the radius. Small kinematics adds the spin correction A (x − c̄) of
            // implicit::SpinCorrection, which takes the increment's skew part φ = sin dα as
            // a linearised turn: |A| ≤ φ² per step, so at most N dα² of the radius.
            let tol = match kinematics {
                Kinematics::Finite => 1e-12,
                Kinematics::Small => n_steps as f64 * dalpha * dalpha,
            };
            for (x, x0) in body.points.position.iter().zip(&x0) {
                let d0 = x0 - center;
                let exact = center + Vec2::new(-d0.y, d0.x);
                assert!(
                    (x - exact).norm() < tol * radius,
                    "{kinematics:?}: {:e}",
                    (x - exact).norm() / radius
                );
            }
            let vm = body
                .points
                .state
                .iter()
                .map(|st| st.stress.von_mises())
                .fold(0.0f64, f64::max);
            match (kinematics, prestress) {
                (Kinematics::Finite, false) => {
                    vm_max[ki] = vm;
                    // Exactly zero up to round-off of polar/Hencky (~1e-16 per step, ×E):
                    // 1e-6 E is the brief's bound, ~1e10 above round-off.
                    assert!(vm < 1e-6 * YOUNG, "finite: von Mises {vm} Pa");
                }
                (Kinematics::Finite, true) => {
                    // Objectivity: the pre-stress is carried round with the body.
                    let q = Mat2::new(0.0, -1.0, 1.0, 0.0);
                    let exact = sigma0.rotated(&q);
                    for st in &body.points.state {
                        // 200 products with R: ~1e-14 relative, bound 1e-10.
                        let e = sym_max_diff(&st.stress, &exact) / sym_max(&sigma0);
                        assert!(e < 1e-10, "rotated pre-stress error {e:e}");
                    }
                }
                (Kinematics::Small, false) => {
                    vm_max[ki] = vm;
                    let predicted = 2.0 * mu * n_steps as f64 * (1.0 - dalpha.cos());
                    let approx = mu * std::f64::consts::FRAC_PI_2.powi(2) / n_steps as f64;
                    assert!((predicted / approx - 1.0).abs() < 1e-4);
                    for st in &body.points.state {
                        // A sum of 200 equal increments: exact to ~1e-13, bound 1e-9.
                        let e = (st.stress.von_mises() - predicted).abs() / predicted;
                        assert!(
                            e < 1e-9,
                            "small: von Mises {} vs {predicted}",
                            st.stress.von_mises()
                        );
                    }
                }
                (Kinematics::Small, true) => {
                    // No rotation of the stress: the pre-stress stays along x.
                    for st in &body.points.state {
                        assert!((st.stress.xx - st.stress.yy).abs() > 0.5 * sigma0.xx.abs());
                    }
                }
            }
        }
    }
    println!(
        "90° rotation in {n_steps} steps: von Mises finite {:.2e} Pa ({:.1e} E), small {:.3e} Pa ({:.1e} E)",
        vm_max[0],
        vm_max[0] / YOUNG,
        vm_max[1],
        vm_max[1] / YOUNG
    );
    assert!(vm_max[1] > 100.0 * vm_max[0].max(1e-6 * YOUNG / 100.0));
}
