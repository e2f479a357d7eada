//! The anti-locking option (`Volumetric::FBar`, issue 7 case 1): the projected volumetric
//! strain must keep the consistency of the formulation — exact tangent (finite
//! differences), no stress under rigid motion, the same uniform stress as the standard
//! strain in a patch test — and the plan must say what the step does. The disc squeeze
//! that shows the locking itself is `tests/stability.rs` case 1. Tolerances are justified
//! next to each assert.

use mpmcd::body::Body;
use mpmcd::implicit::{BodySolver, Kinematics, StepParams};
use mpmcd::material::{LinearElastic, Material, VonMises, Volumetric};
use mpmcd::math::{Mat2, Sym, Vec2};

const YOUNG: f64 = 10e6;
const DENSITY: f64 = 1000.0;

fn law(poisson: f64) -> LinearElastic {
    LinearElastic::new(YOUNG, poisson, DENSITY)
        .unwrap()
        .with_volumetric(Volumetric::FBar)
}

/// Deterministic pseudo-random numbers in [−1, 1) (LCG, no dependency).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

fn node_x(n: [i64; 2], cell: f64) -> Vec2 {
    Vec2::new(n[0] as f64 * cell, n[1] as f64 * cell)
}

/// Nodal velocities v that give the nodal increments Δu through Δu = h(θv + (1 − θ)vⁿ).
fn velocity_for_increment(s: &BodySolver, du: &[Vec2], p: &StepParams) -> Vec<Vec2> {
    du.iter()
        .zip(&s.v_n)
        .map(|(d, vn)| (d / p.dt - (1.0 - p.theta) * vn) / p.theta)
        .collect()
}

/// Central finite differences of R(v) on every dof against the assembled M̂ = M + θ²h²K
/// (mass diagonal removed from both). Returns the largest error relative to the largest
/// stiffness entry, and the matrix.
fn tangent_fd_error(
    body: &Body,
    mat: &Material,
    s: &mut BodySolver,
    v: &[Vec2],
    p: &StepParams,
) -> (f64, Vec<f64>) {
    let n = s.ndof();
    s.residual(body, mat, v, p);
    s.factorize(body, p, 0).unwrap();
    let mut a = s.iteration_matrix_dense();
    for (i, m) in s.mass.iter().enumerate() {
        a[(2 * i) * n + 2 * i] -= m;
        a[(2 * i + 1) * n + 2 * i + 1] -= m;
    }
    let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let vmax = v.iter().fold(0.0f64, |m, x| m.max(x.norm()));
    // δ = 1e-6 |v|: truncation (δ/|v|)² ~ 1e-12 where the radial return curves the
    // response (zero for the linear B-bar elastic residual); round-off ~1e-16|R|/δ ~ 1e-10.
    let delta = 1e-6 * vmax;
    let mut err: f64 = 0.0;
    for j in 0..n {
        let mut vp = v.to_vec();
        let mut vm = v.to_vec();
        let (node, comp) = (j / 2, j % 2);
        vp[node][comp] += delta;
        vm[node][comp] -= delta;
        let rp = s.residual(body, mat, &vp, p);
        let rm = s.residual(body, mat, &vm, p);
        for i in 0..n {
            let mut fd = (rp[i] - rm[i]) / (2.0 * delta);
            if i == j {
                fd -= s.mass[node];
            }
            err = err.max((fd - a[j * n + i]).abs() / kmax);
        }
    }
    (err, a)
}

/// With small kinematics the B-bar strain is linear in Δu and the material tangent is
/// consistent, so the assembled matrix (which couples 6×6 nodes per point through the
/// projection) is the exact Jacobian, elastic and plastic.
#[test]
fn fbar_iteration_matrix_is_the_jacobian_of_the_residual() {
    let cell = 3e-3;
    let center = Vec2::new(0.0305, 0.0297);
    let radius = 0.012;
    let sigma_y = 0.4e6;
    let body0 = Body::disc(0, 0, DENSITY, center, radius, cell, 2, Vec2::zeros()).unwrap();
    let mut rng = Lcg(7);
    let el = law(0.49);
    let mu = el.shear();
    // (θ h c_p / cell)² ≫ 1: the stiffness dominates M̂, so the check is on K.
    let p = StepParams {
        dt: 3e-4,
        theta: 0.5,
        flip: 1.0,
        kinematics: Kinematics::Small,
        gravity: Vec2::zeros(),
    };
    // Deviatoric strain raising q by ~0.3σy from q₀ = 0.95σy, a volumetric part and a
    // quadratic term that makes the volumetric strain vary across the disc (so the
    // projection does something), plus random nodal noise of 10 % of the strain.
    let e = 0.3 * sigma_y / (2.0 * 3f64.sqrt() * mu);
    let l = Mat2::new(e + 2e-5, 0.2 * e, 0.1 * e, -e + 2e-5);
    let b = 0.3 * e;
    let a0 = 0.95 * sigma_y / 3f64.sqrt();
    for (name, mat) in [
        ("elastic", Material::LinearElastic(el.clone())),
        (
            "von Mises H = 1 MPa",
            Material::VonMises(VonMises::new(el.clone(), sigma_y, 1e6).unwrap()),
        ),
    ] {
        let mut body = body0.clone();
        for q in 0..body.points.len() {
            body.points.velocity[q] = Vec2::new(rng.next(), rng.next()) * 0.05;
            body.points.state[q].stress = Sym::new(a0 - 1e5, -a0 - 1e5, 0.0, -1e5);
        }
        let mut s = BodySolver::default();
        s.particle_to_grid_with(&body, cell, Vec2::zeros(), Volumetric::FBar);
        let du: Vec<Vec2> = s
            .nodes
            .iter()
            .map(|n| {
                let d = node_x(*n, cell) - center;
                l * d
                    + Vec2::new(b * d.x * d.x / (2.0 * radius), b * d.x * d.y / radius)
                    + Vec2::new(rng.next(), rng.next()) * (0.1 * e * cell)
            })
            .collect();
        let v = velocity_for_increment(&s, &du, &p);
        let (err, a) = tangent_fd_error(&body, &mat, &mut s, &v, &p);
        let n = s.ndof();
        let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let mut asym: f64 = 0.0;
        for i in 0..n {
            for j in 0..n {
                asym = asym.max((a[j * n + i] - a[i * n + j]).abs());
            }
        }
        println!("{name}: FD error {err:.2e}, asymmetry {:.2e}", asym / kmax);
        // FD truncation ≲ 1e-12 and round-off ≲ 1e-10 of the entries (see
        // `tangent_fd_error`); a wrong or missing projection term is O(1) of the
        // volumetric stiffness, i.e. ≳ 1e-2 of kmax.
        assert!(err < 1e-6, "{name}: tangent error {err:e}");
        // B̄ᵀ D B̄ with a symmetric D is symmetric to round-off.
        assert!(asym < 1e-12 * kmax, "{name}: asymmetry {asym:e}");
    }
}
