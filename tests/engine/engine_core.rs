//! Validation of the engine core (issue "engine core"): grid transfers, strain, tangent,
//! momentum balance with walls and the kinematic update, against exact solutions and
//! discrete invariants. Every tolerance is derived in a comment next to its assert; none
//! is an output of the code itself.

use crate::common;
use common::{
    assembled_stiffness, asymmetry, fd_stiffness, node_x, tangent_fd_error, tangent_params,
    velocity_for_increment, Lcg, TangentDisc,
};
use mpmcd::body::{Body, Points};
use mpmcd::material::{LinearElastic, Material, MaterialState, VonMises};
use mpmcd::math::{Mat2, Sym, Vec2};
use mpmcd::mpm::{BodySolver, Kinematics, StepParams};
use mpmcd::wall::{WallMotion, WallQuery};
use mpmcd::{Scene, SolverSettings};

/// Paper material: E = 10 MPa, ν = 0.45, ρ = 1000 kg/m³.
const YOUNG: f64 = 10e6;
const POISSON: f64 = 0.45;
const DENSITY: f64 = 1000.0;

fn elastic_law() -> LinearElastic {
    LinearElastic::new(YOUNG, POISSON, DENSITY).unwrap()
}

fn elastic() -> Material {
    Material::LinearElastic(elastic_law())
}

fn von_mises(yield_stress: f64, hardening: f64) -> Material {
    Material::VonMises(VonMises::new(elastic_law(), yield_stress, hardening).unwrap())
}

/// A body made by hand from point positions inside a disc of `radius` around `center`:
/// equal point volumes summing to πR², a CCW boundary polyline of `markers` markers.
fn hand_body(xs: &[Vec2], center: Vec2, radius: f64, velocity: Vec2, markers: usize) -> Body {
    let vol = std::f64::consts::PI * radius * radius / xs.len() as f64;
    let mut points = Points::default();
    for x in xs {
        points.push(*x, velocity, vol, DENSITY);
    }
    let surface = (0..markers)
        .map(|k| {
            let a = 2.0 * std::f64::consts::PI * k as f64 / markers as f64;
            center + radius * Vec2::new(a.cos(), a.sin())
        })
        .collect();
    Body {
        id: 0,
        material: 0,
        points,
        surface,
    }
}

/// Points on the half-cell lattice (i·cell/2, j·cell/2) inside the disc: grid nodes, cell
/// edges and cell centres, i.e. points exactly on the B-spline knots (where a weight of
/// the 4×4 stencil is exactly 0 and `floor` decides the stencil).
fn lattice_points(center: Vec2, radius: f64, cell: f64) -> Vec<Vec2> {
    let half = 0.5 * cell;
    let n = (radius / half).ceil() as i64 + 2;
    let (ci, cj) = (
        (center.x / half).round() as i64,
        (center.y / half).round() as i64,
    );
    let mut xs = Vec::new();
    for j in cj - n..=cj + n {
        for i in ci - n..=ci + n {
            let x = Vec2::new(i as f64 * half, j as f64 * half);
            if (x - center).norm() < radius {
                xs.push(x);
            }
        }
    }
    xs
}

/// Points uniformly random inside a disc (positions unrelated to the grid).
fn random_points(center: Vec2, radius: f64, n: usize, rng: &mut Lcg) -> Vec<Vec2> {
    let mut xs = Vec::new();
    while xs.len() < n {
        let d = Vec2::new(rng.next(), rng.next()) * radius;
        if d.norm() < radius {
            xs.push(center + d);
        }
    }
    xs
}

/// Exact plane-strain elastic stress increment C:ε for an in-plane strain (ε_zz = 0).
fn elastic_stress(eps: &Mat2) -> Sym {
    let m = elastic_law();
    let (l, mu) = (m.lambda(), m.shear());
    let tr = eps[(0, 0)] + eps[(1, 1)];
    Sym::new(
        l * tr + 2.0 * mu * eps[(0, 0)],
        l * tr + 2.0 * mu * eps[(1, 1)],
        mu * (eps[(0, 1)] + eps[(1, 0)]),
        l * tr,
    )
}

fn sym_max_diff(a: &Sym, b: &Sym) -> f64 {
    [a.xx - b.xx, a.yy - b.yy, a.xy - b.xy, a.zz - b.zz]
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
}

fn sym_max(a: &Sym) -> f64 {
    [a.xx, a.yy, a.xy, a.zz]
        .iter()
        .fold(0.0f64, |m, x| m.max(x.abs()))
}

/// The part of the B-spline sums that the engine leaves out: a stencil node with a weight
/// w > 0 is dropped when the body's mass there is below 1e-14 of the mean point mass
/// (`BodySolver::particle_to_grid`), which happens for points within ~4e-5 cells of a
/// knot two cells from the node (w = b³/6, b the distance to the end of the support).
/// The dropped node's gradient |∇N| = b²/(2 cell) is then ≲ 1e-9/cell, so linear
/// reproduction is exact only up to that. Returns, per point, the bound
/// Σ_dropped |∇N_k|·|Δu_k| on the resulting error of ∇Δu (a strain), so that the tests
/// can account for it instead of hiding it; it is 0 for points with complete stencils.
fn dropped_gradient(body: &Body, s: &BodySolver, cell: f64, du: impl Fn(Vec2) -> Vec2) -> Vec<f64> {
    body.points
        .position
        .iter()
        .map(|x| {
            let st = mpmcd::shape::Stencil::at(x, cell);
            (0..16)
                .filter(|&k| st.w[k] > 0.0 && s.slot(st.node(k)).is_none())
                .map(|k| st.g[k].norm() * du(node_x(st.node(k), cell)).norm())
                .sum()
        })
        .collect()
}

/// The spin correction of a uniform increment gradient `l` on `body` (see the patch test).
fn spin_correction(kinematics: Kinematics, l: &Mat2, body: &Body) -> (Mat2, Vec2) {
    if kinematics != Kinematics::Small {
        return (Mat2::zeros(), Vec2::zeros());
    }
    let phi = 0.5 * (l[(1, 0)] - l[(0, 1)]);
    let (sn, cs) = phi.sin_cos();
    let pts = &body.points;
    let vol: f64 = pts.volume.iter().sum();
    let c = pts
        .position
        .iter()
        .zip(&pts.volume)
        .fold(Vec2::zeros(), |acc, (x, v)| acc + *v * x)
        / vol;
    (Mat2::new(cs - 1.0, phi - sn, sn - phi, cs - 1.0), c)
}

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
// 3. Tangent vs finite differences
// ---------------------------------------------------------------------------------------

/// The assembled iteration matrix is the exact Jacobian of the residual, for an elastic
/// body and for a von Mises body in the plastic regime (H = 0 and H = 1 MPa), and for the
/// elastic body with the ghost penalty, at a non-uniform increment. The time step makes θ²h²K ~ 100 M so the check is on K.
#[test]
fn iteration_matrix_is_the_jacobian_of_the_residual() {
    let disc = TangentDisc::new(DENSITY);
    let sigma_y = 0.4e6;
    let mut rng = Lcg(99);
    let law = elastic_law();
    let mu = law.shear();
    let p = tangent_params(Kinematics::Small, 3.0);
    // Deviatoric strain along diag(1, −1) raising q by ~0.3σy (from q₀ = 0.95σy along
    // the same direction), a volumetric part, and a quadratic term that makes the strain
    // vary by ±30 % across the disc (`TangentDisc::field`).
    let e = 0.3 * sigma_y / (2.0 * 3f64.sqrt() * mu);
    let l = Mat2::new(e + 2e-4, 0.2 * e, 0.1 * e, -e + 2e-4);
    let b = 0.3 * e;
    let a0 = 0.95 * sigma_y / 3f64.sqrt();
    // The material cases without the ghost penalty, whose boundary-node stiffness
    // (~20β(λ + 2μ) on the diagonal) would otherwise dominate the comparison of the
    // plastic with the elastic tangent; then the elastic case with it.
    let cases: Vec<(&str, Material, f64)> = vec![
        ("elastic", elastic(), 0.0),
        ("von Mises H = 0", von_mises(sigma_y, 0.0), 0.0),
        ("von Mises H = 1 MPa", von_mises(sigma_y, 1e6), 0.0),
        ("elastic with ghost penalty β = 3", elastic(), 3.0),
    ];
    let mut k_elastic: Option<Vec<f64>> = None;
    for (name, mat, ghost) in &cases {
        let p = StepParams {
            ghost_penalty: *ghost,
            explicit_step: f64::INFINITY,
            ..p
        };
        // Pre-stress: pressure 1e5 Pa plus the deviator q₀ = 0.95σy along diag(1, −1).
        let body = disc.prestressed(&mut rng, |_| Sym::new(a0 - 1e5, -a0 - 1e5, 0.0, -1e5));
        let (mut s, v) = disc.on_grid(&body, &l, b, &p);
        s.residual(&body, mat, &v, &p);
        if mat.is_plastic() {
            // The regime is the intended one: every point yields, with its trial yield
            // function f = Δγ(3μ + H) at least 0.05σy from the kink, far beyond the FD
            // perturbation (~1e-6 of the increment).
            let h = match mat {
                Material::VonMises(vm) => vm.hardening,
                _ => unreachable!(),
            };
            let fmin = s
                .trial
                .iter()
                .map(|t| t.eq_plastic_strain * (3.0 * mu + h))
                .fold(f64::INFINITY, f64::min);
            assert!(
                fmin > 0.05 * sigma_y,
                "{name}: some point is near the kink: f = {fmin}"
            );
        }
        let (err, a) = tangent_fd_error(&body, mat, &mut s, &v, &p);
        let n = s.ndof();
        let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mmax = s.mass.iter().fold(0.0f64, |m, x| m.max(*x));
        assert!(
            kmax > 10.0 * mmax,
            "stiffness part should dominate: {kmax} vs {mmax}"
        );
        // Associated flow, symmetric consistent tangent: M̂ symmetric to round-off.
        let asym = asymmetry(&a, n);
        assert!(asym < 1e-12 * kmax, "{name}: asymmetry {asym:e}");
        match &k_elastic {
            None => k_elastic = Some(a.clone()),
            Some(_) if *ghost > 0.0 => {}
            Some(ke) => {
                // The plastic tangent really differs from the elastic one (the check would
                // otherwise not test the return-mapping tangent).
                let diff = a
                    .iter()
                    .zip(ke)
                    .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()));
                assert!(
                    diff > 0.1 * kmax,
                    "{name}: plastic tangent ≈ elastic ({diff:e})"
                );
            }
        }
        println!("{name}: ndof {n}, FD vs M̂ max error {err:.2e} of max θ²h²K (tol 1e-6)");
        // FD error budget above: ~1e-10; a wrong factor anywhere in K is O(1e-2) or more.
        assert!(err < 1e-6, "{name}: FD error {err:e}");
    }
}

/// Finite kinematics: the assembled matrix is the symmetric part of the exact Jacobian.
/// The residual rotates the pre-stress with the step's rotation and takes the Hencky
/// increment, whose derivatives the material tangent D alone misses; the iteration
/// matrix keeps their symmetric part (it must stay symmetric for Cholesky and the
/// Delassus operator); the skew rest is of order |σ|/E and of the step's rotation.
#[test]
fn finite_kinematics_matrix_is_the_symmetric_part_of_the_jacobian() {
    let disc = TangentDisc::new(DENSITY);
    let sigma_y = 0.4e6;
    let mut rng = Lcg(7);
    let mu = elastic_law().shear();
    let p = tangent_params(Kinematics::Finite, 0.0);
    // A rotation of 0.1 rad with a stretch that raises q by ~0.3σy from the pre-stress
    // q₀ = 0.95σy, plus a quadratic part (as in the small-kinematics test above).
    let e = 0.3 * sigma_y / (2.0 * 3f64.sqrt() * mu);
    let (sn, cs) = 0.1f64.sin_cos();
    let l =
        Mat2::new(cs - 1.0, -sn, sn, cs - 1.0) + Mat2::new(e + 2e-4, 0.2 * e, 0.1 * e, -e + 2e-4);
    let b = 0.3 * e;
    let a0 = 0.95 * sigma_y / 3f64.sqrt();
    for (name, mat) in [
        ("elastic", elastic()),
        ("von Mises H = 1 MPa", von_mises(sigma_y, 1e6)),
    ] {
        let body = disc.prestressed(&mut rng, |_| Sym::new(a0 - 1e5, -a0 - 1e5, 0.3 * a0, -1e5));
        let (mut s, v) = disc.on_grid(&body, &l, b, &p);
        let a = assembled_stiffness(&body, &mat, &mut s, &v, &p);
        let fd = fd_stiffness(&body, &mat, &mut s, &v, &p);
        let n = s.ndof();
        let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let (mut err, mut skew): (f64, f64) = (0.0, 0.0);
        for i in 0..n {
            for j in 0..n {
                let sym = 0.5 * (fd[j * n + i] + fd[i * n + j]);
                err = err.max((a[j * n + i] - sym).abs() / kmax);
                skew = skew.max(0.5 * (fd[j * n + i] - fd[i * n + j]).abs() / kmax);
            }
        }
        println!(
            "{name}: ndof {n}, assembled vs sym(FD Jacobian) {err:.2e}, skew part of the Jacobian {skew:.2e} of max θ²h²K"
        );
        // The FD of the residual is good to ~1e-10 (see `fd_stiffness`) and the point
        // tangents' forward differences (step 1e-7) to ~1e-7 of D (measured 5e-8 elastic,
        // 1.3e-7 von Mises); without the correction (D on the Hencky increment alone) the
        // elastic error was 3.2e-2. 1e-5 separates the two by three orders.
        assert!(err < 1e-5, "{name}: assembled matrix vs sym(FD) {err:e}");
        // What is left to Newton, the skew part: the rotated pre-stress (|σ|/E ~ 3e-2)
        // and the step's rotation in the derivative of ln V (0.1 rad here); measured
        // 0.07–0.08. An O(1) skew part would mean the residual itself is wrong.
        assert!(skew < 0.2, "{name}: skew part {skew:e}");
    }
}

// ---------------------------------------------------------------------------------------
// 4. Momentum balance with walls
// ---------------------------------------------------------------------------------------

/// Top wall velocity ramping linearly from 0 to −`speed` over `ramp` seconds.
struct Ramp {
    speed: f64,
    ramp: f64,
}

impl WallMotion for Ramp {
    fn velocity(&mut self, q: &WallQuery) -> mpmcd::Result<Vec2> {
        Ok(Vec2::new(0.0, -self.speed * (q.time / self.ramp).min(1.0)))
    }
}

/// A disc squeezed between two frictionless walls: over every step the change of the
/// body's momentum equals the sum of the wall impulses on it, −(F_top + F_bottom)·h.
///
/// This is an exact discrete invariant of the linear (elastic) step: Σ m_p v_p =
/// Σ_I m_I v_I for FLIP and PIC, the internal forces sum to zero (Σ_I ∇N_I = 0), and the
/// one solve makes M(v − vⁿ) = h f_int + H r hold to the round-off of the Cholesky
/// solve. So only the contact impulses change the momentum.
#[test]
fn wall_impulses_balance_the_momentum_change() {
    let d = 0.06;
    let cells = 12.0;
    let dt = 1e-5;
    for flip in [1.0, 0.0] {
        let settings = SolverSettings {
            dt,
            flip,
            ..Default::default()
        };
        let mut s = Scene::new(d / cells, settings).unwrap();
        let m = s.add_material(elastic());
        s.add_disc(Vec2::new(0.0, d / 2.0), d / 2.0, m, Vec2::zeros())
            .unwrap();
        let bottom = s
            .add_wall(Vec2::new(0.0, 0.0), Vec2::new(0.0, 1.0), 0.0)
            .unwrap();
        let top = s
            .add_wall(Vec2::new(0.0, d), Vec2::new(0.0, -1.0), 0.0)
            .unwrap();
        s.walls[top].motion = Some(Box::new(Ramp {
            speed: 0.5,
            ramp: 1e-3,
        }));
        let mut worst: f64 = 0.0;
        let mut max_imp: f64 = 0.0;
        let mut loaded_steps = 0;
        // 400 steps: the walls touch the disc's contact markers (one per cell of boundary)
        // after closing the ~0.02-cell sagitta between them, so the bottom wall carries
        // load from about step 130 on.
        for _ in 0..400 {
            let p0 = s.bodies[0].momentum();
            s.step().unwrap();
            let dp = s.bodies[0].momentum() - p0;
            let (ft, fb) = (s.walls[top].force, s.walls[bottom].force);
            let imp = -(ft + fb) * dt;
            // Scale: the impulses in play, |F_top|h + |F_bottom|h (and the momentum).
            let scale = (ft.norm() + fb.norm()) * dt + s.bodies[0].momentum().norm();
            if scale == 0.0 {
                continue;
            }
            if ft.norm() > 0.0 && fb.norm() > 0.0 {
                loaded_steps += 1;
            }
            max_imp = max_imp.max((ft.norm() + fb.norm()) * dt);
            // Round-off of the sparse Cholesky solve: backward error ~1e-16·|M̂|·|v| per
            // dof, summed over ~700 dofs, against impulses of the same order as m|Δv|:
            // ~1e-12 relative. 1e-8 (the brief's bound) leaves a wide margin, while a
            // reaction sign error, a missing 1/h or a lost node impulse is O(1).
            let err = (dp - imp).norm() / scale;
            worst = worst.max(err);
            assert!(
                err < 1e-8,
                "step {}: Δp {dp:?} vs impulses {imp:?}: {err:e}",
                s.step_count
            );
            // Frictionless flat walls push along y only: no x momentum change.
            assert!(dp.x.abs() < 1e-8 * scale);
        }
        assert!(
            loaded_steps > 200,
            "both walls should carry load: {loaded_steps}"
        );
        assert!(s.walls[top].normal_force() > 0.0 && s.walls[bottom].normal_force() > 0.0);
        println!(
            "flip {flip}: impulse balance worst {worst:.2e} (tol 1e-8), max impulse {max_imp:.2e} N·s/m, \
             top {:.1} N/m, bottom {:.1} N/m",
            s.walls[top].normal_force(),
            s.walls[bottom].normal_force()
        );
    }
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

/// The body's block of the Delassus operator, `BodySolver::compliance`, is HᵀM̂⁻¹H for
/// sparse columns H like a contact's (a direction spread over 4×4 nodes with spline-like
/// weights), on the banded factor (a disc 8 cells across) and on the sparse one (27 cells
/// across, half-bandwidth above the banded limit): compared with a dense LU solve of the
/// assembled M̂. Both are backward-stable solves of the same SPD matrix, κ(M̂) ≲ 10⁶ here
/// (θ²h²K against M), so they agree to ~κ·ε ≈ 1e-10 of the largest entry; the bound is
/// 1e-8. W must also be symmetric to the same bound.
#[test]
fn body_compliance_is_the_delassus_block() {
    let mut rng = Lcg(7);
    for (radius, label) in [(0.012, "banded"), (0.04, "sparse")] {
        let cell = 3e-3;
        let center = Vec2::new(0.0505, 0.0497);
        let body = Body::disc(0, 0, DENSITY, center, radius, cell, 2, Vec2::zeros()).unwrap();
        let p = tangent_params(Kinematics::Small, 0.3);
        let mut s = BodySolver::default();
        s.particle_to_grid(&body, cell, Vec2::zeros());
        let v = s.v_n.clone();
        s.residual(&body, &elastic(), &v, &p);
        s.assemble_iteration_matrix(&body, &p);
        let n = s.ndof();
        let a = nalgebra::DMatrix::from_column_slice(n, n, &s.iteration_matrix_dense());
        s.factorize_assembled(0, 0).unwrap();
        assert_eq!(s.bandwidth() > 160, label == "sparse", "{label}: path");
        // 12 contact-like columns: 16 consecutive-ish nodes from a random start.
        let cols: Vec<Vec<(usize, f64)>> = (0..12)
            .map(|_| {
                let first = ((rng.next() * 0.5 + 0.5) * (n / 2 - 20) as f64) as usize;
                let dir = Vec2::new(rng.next(), rng.next()).normalize();
                (0..16)
                    .flat_map(|k| {
                        let w = (1.0 + rng.next()) / 16.0;
                        let node = first + k + (k / 4) * 3;
                        [(2 * node, w * dir.x), (2 * node + 1, w * dir.y)]
                    })
                    .filter(|e| e.0 < n)
                    .collect()
            })
            .collect();
        let w = s.compliance(&cols);
        let m = cols.len();
        let mut h = nalgebra::DMatrix::zeros(n, m);
        for (c, col) in cols.iter().enumerate() {
            for &(dof, val) in col {
                h[(dof, c)] += val;
            }
        }
        let y = a.clone().lu().solve(&h).expect("M̂ is regular");
        let w_ref = h.transpose() * y;
        let wmax = w_ref.iter().fold(0.0f64, |x, v| x.max(v.abs()));
        for c in 0..m {
            for r in 0..m {
                let e = (w[c * m + r] - w_ref[(r, c)]).abs() / wmax;
                assert!(e < 1e-8, "{label}: W[{r}][{c}] off by {e:.1e} of max");
                let asym = (w[c * m + r] - w[r * m + c]).abs() / wmax;
                assert!(asym < 1e-8, "{label}: asymmetry {asym:.1e}");
            }
        }
    }
}
