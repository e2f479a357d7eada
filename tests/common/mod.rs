//! Helpers shared by several test files (`mod common;`); each file uses some of them.
#![allow(dead_code)]

use mpmcd::body::{Body, Points};
use mpmcd::material::Material;
use mpmcd::math::{Mat2, Sym, Vec2};
use mpmcd::mpm::{BodySolver, Kinematics, StepParams};

/// Central finite differences of R(v) on every dof, against the columns of the
/// assembled M̂ = M + θ²h²K_T. Returns the largest error relative to the largest entry of
/// the stiffness part θ²h²K_T (the mass diagonal, known exactly, is removed from both, so
/// the comparison is on K alone).
pub fn tangent_fd_error(
    body: &Body,
    mat: &Material,
    s: &mut BodySolver,
    v: &[Vec2],
    p: &StepParams,
) -> (f64, Vec<f64>) {
    let n = s.ndof();
    let a = assembled_stiffness(body, mat, s, v, p);
    let fd = fd_stiffness(body, mat, s, v, p);
    let kmax = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let err = a
        .iter()
        .zip(&fd)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs() / kmax));
    debug_assert_eq!(a.len(), n * n);
    (err, a)
}

/// The stiffness part θ²h²K_T of the assembled M̂ at v (dense, column-major, the mass
/// diagonal removed).
pub fn assembled_stiffness(
    body: &Body,
    mat: &Material,
    s: &mut BodySolver,
    v: &[Vec2],
    p: &StepParams,
) -> Vec<f64> {
    let n = s.ndof();
    s.residual(body, mat, v, p);
    s.assemble_iteration_matrix(body, p);
    let mut a = s.iteration_matrix_dense();
    for (i, m) in s.mass.iter().enumerate() {
        a[(2 * i) * n + 2 * i] -= m;
        a[(2 * i + 1) * n + 2 * i + 1] -= m;
    }
    a
}

/// ∂R/∂v − M by central finite differences on every dof (dense, column-major).
pub fn fd_stiffness(
    body: &Body,
    mat: &Material,
    s: &mut BodySolver,
    v: &[Vec2],
    p: &StepParams,
) -> Vec<f64> {
    let n = s.ndof();
    let vmax = v.iter().fold(0.0f64, |m, x| m.max(x.norm()));
    // δ = 1e-6 |v|: the strain changes by hθδ|∇N| ~ 1e-6 of the increment, so truncation
    // (δ/|v|)² ~ 1e-12 even where the radial return curves the response; round-off is
    // ~1e-16 |R|/δ ~ 1e-10 of the entries.
    let delta = 1e-6 * vmax;
    let mut out = vec![0.0; n * n];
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
            out[j * n + i] = fd;
        }
    }
    s.residual(body, mat, v, p);
    out
}

/// Deterministic pseudo-random numbers in [−1, 1) (LCG, no dependency).
pub struct Lcg(pub u64);
impl Lcg {
    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    }
}

/// A rectangular block w × h (m) of density `density` (kg/m³) with its lower-left corner
/// at `corner`, 2×2 points per cell and a CCW boundary polyline with markers every quarter cell.
pub fn block(cell: f64, w: f64, h: f64, corner: Vec2, density: f64) -> Body {
    let sub = 0.5 * cell;
    let (nx, ny) = ((w / sub).round() as usize, (h / sub).round() as usize);
    let vol = w * h / (nx * ny) as f64;
    let mut points = Points::default();
    for j in 0..ny {
        for i in 0..nx {
            let x = corner + Vec2::new((i as f64 + 0.5) * sub, (j as f64 + 0.5) * sub);
            points.push(x, Vec2::zeros(), vol, density);
        }
    }
    let q = 0.25 * cell;
    let (mx, my) = ((w / q).round() as usize, (h / q).round() as usize);
    let mut surface = Vec::new();
    surface.extend((0..mx).map(|k| corner + Vec2::new(k as f64 * q, 0.0)));
    surface.extend((0..my).map(|k| corner + Vec2::new(w, k as f64 * q)));
    surface.extend((0..mx).map(|k| corner + Vec2::new(w - k as f64 * q, h)));
    surface.extend((0..my).map(|k| corner + Vec2::new(0.0, h - k as f64 * q)));
    Body {
        id: 0,
        material: 0,
        points,
        surface,
    }
}

/// Position (m) of grid node `n` on a grid of `cell` (m).
pub fn node_x(n: [i64; 2], cell: f64) -> Vec2 {
    Vec2::new(n[0] as f64 * cell, n[1] as f64 * cell)
}

/// Nodal velocities v that give the prescribed nodal increments Δu through
/// Δu = h(θv + (1 − θ)vⁿ), i.e. v = (Δu/h − (1 − θ)vⁿ)/θ.
pub fn velocity_for_increment(s: &BodySolver, du: &[Vec2], p: &StepParams) -> Vec<Vec2> {
    du.iter()
        .zip(&s.v_n)
        .map(|(d, vn)| (d / p.dt - (1.0 - p.theta) * vn) / p.theta)
        .collect()
}

/// The largest |a_ij − a_ji| of a dense n × n matrix.
pub fn asymmetry(a: &[f64], n: usize) -> f64 {
    let mut asym: f64 = 0.0;
    for i in 0..n {
        for j in 0..n {
            asym = asym.max((a[j * n + i] - a[i * n + j]).abs());
        }
    }
    asym
}

/// Step settings of the tangent checks: h = 3e-4 s, θ = ½, FLIP, no gravity. With
/// (θ h c_p / cell)² ≈ 100 the stiffness dominates M̂, so the checks are on K.
pub fn tangent_params(kinematics: Kinematics, ghost_penalty: f64) -> StepParams {
    StepParams {
        dt: 3e-4,
        theta: 0.5,
        flip: 1.0,
        kinematics,
        gravity: Vec2::zeros(),
        ghost_penalty,
        ghost_hold: 0.0,
        explicit_step: f64::INFINITY,
    }
}

/// The disc of the tangent checks: radius 12 mm on a 3 mm grid (8 cells across), its
/// centre off the nodes, 2×2 points per cell.
pub struct TangentDisc {
    pub cell: f64,
    pub center: Vec2,
    pub radius: f64,
    pub body: Body,
}

impl TangentDisc {
    pub fn new(density: f64) -> TangentDisc {
        let (cell, center, radius) = (3e-3, Vec2::new(0.0305, 0.0297), 0.012);
        let body = Body::disc(0, 0, density, center, radius, cell, 2, Vec2::zeros()).unwrap();
        TangentDisc {
            cell,
            center,
            radius,
            body,
        }
    }

    /// A smooth, non-uniform increment: l·d + b (d_x²/(2r), d_x d_y/r) with d = x − centre
    /// (m). Cubic B-splines reproduce the gradient of quadratics exactly, so the field is
    /// non-uniform (by ±b/|l| across the disc) but carries no interpolation error.
    pub fn field(&self, l: &Mat2, b: f64, x: Vec2) -> Vec2 {
        let d = x - self.center;
        l * d
            + Vec2::new(
                b * d.x * d.x / (2.0 * self.radius),
                b * d.x * d.y / self.radius,
            )
    }

    /// `body` (this disc, pre-stressed) on its grid (standard volumetric strain), and the
    /// nodal velocity whose increment is [`field`](Self::field)`(l, b, ·)` at every node.
    pub fn on_grid(
        &self,
        body: &Body,
        l: &Mat2,
        b: f64,
        p: &StepParams,
    ) -> (BodySolver, Vec<Vec2>) {
        let mut s = BodySolver::default();
        s.particle_to_grid(body, self.cell, Vec2::zeros());
        let du: Vec<Vec2> = s
            .nodes
            .iter()
            .map(|n| self.field(l, b, node_x(*n, self.cell)))
            .collect();
        let v = velocity_for_increment(&s, &du, p);
        (s, v)
    }

    /// A copy of the disc whose points have random velocities (up to 0.05 m/s per
    /// component, from `rng`) and the pre-stress `stress(rng)` (Pa), point by point.
    pub fn prestressed(&self, rng: &mut Lcg, mut stress: impl FnMut(&mut Lcg) -> Sym) -> Body {
        let mut body = self.body.clone();
        for q in 0..body.points.len() {
            body.points.velocity[q] = Vec2::new(rng.next(), rng.next()) * 0.05;
            body.points.state[q].stress = stress(rng);
        }
        body
    }
}

/// Runs the mpmcd binary with `args` from the package root and returns its output.
pub fn mpmcd(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_mpmcd"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .output()
        .expect("mpmcd runs")
}

/// A `history.csv` text without its `wall_s` (wall-clock) column, line by line: what two
/// runs of the same scene must agree on exactly.
pub fn without_wall_clock(text: &str) -> Vec<String> {
    let mut lines = text.lines();
    let Some(first) = lines.next() else {
        return Vec::new();
    };
    let header: Vec<&str> = first.split(',').collect();
    let skip = header.iter().position(|h| *h == "wall_s");
    std::iter::once(first)
        .chain(lines)
        .map(|l| {
            l.split(',')
                .enumerate()
                .filter(|(i, _)| Some(*i) != skip)
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}
