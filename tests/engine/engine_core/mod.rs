//! Validation of the engine core (issue "engine core"): grid transfers, strain, tangent,
//! momentum balance with walls and the kinematic update, against exact solutions and
//! discrete invariants. Every tolerance is derived in a comment next to its assert; none
//! is an output of the code itself.

mod kinematics;
mod solve;

use crate::common::{node_x, Lcg};
use mpmcd::body::{Body, Points};
use mpmcd::material::{LinearElastic, Material, VonMises};
use mpmcd::math::{Mat2, Sym, Vec2};
use mpmcd::mpm::{BodySolver, Kinematics};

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
                .filter(|&k| st.w(k) > 0.0 && s.slot(st.node(k)).is_none())
                .map(|k| st.g(k).norm() * du(node_x(st.node(k), cell)).norm())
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
