//! The ghost penalty: a third-difference penalty on lines of four nodes that include a
//! boundary node, which ties the light outer nodes of a body to its interior.

use super::stencil::active;
use super::BodySolver;
use crate::body::Body;
use crate::material::Material;
use crate::math::{Mat2, Vec2};

/// Nodes lighter than this fraction of a body's heaviest node are its boundary nodes: the
/// ghost penalty ties them to the interior (-).
///
/// Why (measurements in docs/decisions.md, "Ghost penalty"): a cubic B-spline body has
/// two layers of nodes beyond its outer points, carrying ~10⁻³–10⁻¹ of a full node's
/// mass and stiffness, which nothing but the outermost points holds.
///
/// The penalty (a ghost penalty in the sense of Burman 2010, used for MPM by Coombs et
/// al. 2023, here in finite-difference form) adds ½ γ |Δ³Δu|² for every four
/// consecutive active nodes along a grid line that include a boundary node, where Δ³
/// is the third difference (−1, 3, −3, 1). Δ³ vanishes on quadratic fields, so smooth
/// deformation is not resisted; only the free, non-smooth motion of the outer nodes is.
/// The penalty acts on the step increment only (the grid is rebuilt every step), is
/// linear, and keeps the stiffness pattern (lines span four nodes, within the pattern's
/// reach of three).
///
/// Acting on the increment, it is a viscosity: its force γ Δ³Δu is γh Δ³v. So γ is set
/// from a fixed viscosity, γ = η/h with η = β E' t_c, E' = E/(1 − ν²) and t_c =
/// [`ghost_time`], and the penalty does the same at every step (a fixed stiffness
/// instead stiffens a coarse packing with the step; see docs/decisions.md).
///
/// The viscosity scales with the cell (η ∝ t_c ∝ cell), so refining the grid removes it.
///
/// A viscosity relaxes: over a loading of duration T the outer nodes drift by ∝ T/η, so
/// under slow loading a confined boundary tends to the state without the penalty. The
/// optional hold (`ghost_hold` β_h > 0) adds an elastic part on the body's *total*
/// displacement, ½ β_h E' |c·(Uⁿ + Δu)|² per line, with Uⁿ reconstructed from the
/// points (see `ghost_rest`): what it holds does not depend on the speed or the step.
/// It also resists the non-smooth part of real deformation that the grid does not
/// resolve (a contact narrower than about a cell), so it is off by default
/// (docs/decisions.md, "The ghost hold").
pub const GHOST_BOUNDARY_MASS_FRACTION: f64 = 0.9;

/// The ghost penalty's time t_c = cell · √(ρ/E') (s), E' = E/(1 − ν²) the plane-strain
/// modulus (Pa), ρ the density (kg/m³): the time a wave of speed √(E'/ρ) takes to cross a
/// cell. E' rather than the P-wave modulus λ + 2μ, which grows without bound as ν → ½
/// and would switch the penalty off for near-incompressible bodies (t_c → 0). For ν =
/// 0.45, t_c is 1.74 × the explicit step cell/c_p.
pub fn ghost_time(cell: f64, modulus: f64, density: f64) -> f64 {
    cell * (density / modulus).sqrt()
}

/// Third difference along a line of four nodes.
const GHOST_STENCIL: [f64; 4] = [-1.0, 3.0, -3.0, 1.0];

impl BodySolver {
    /// The ghost-penalty lines of the current nodes and γ = β E' t_c / h + β_h E' (see
    /// [`GHOST_BOUNDARY_MASS_FRACTION`] and [`ghost_time`]); none when β = β_h = 0. With
    /// the hold (β_h > 0) also each line's third difference of the body's total
    /// displacement at the start of the step, and its force −β_h E' c (c·Uⁿ) in the
    /// start force fⁿ (see [`Self::ghost_rest`]).
    pub(super) fn build_ghost(
        &mut self,
        body: &Body,
        material: &Material,
        beta: f64,
        hold: f64,
        dt: f64,
    ) {
        self.ghost_built = true;
        self.ghost_lines.clear();
        self.ghost_rest.clear();
        // γ from the plane-strain modulus E/(1 − ν²), which stays bounded as ν → ½
        // (λ + 2μ does not), and a fixed viscosity η = β E' t_c: γ = η/h (see
        // [`GHOST_BOUNDARY_MASS_FRACTION`]).
        let e = material.elastic();
        let modulus = e.young / (1.0 - e.poisson * e.poisson);
        self.ghost_hold = hold * modulus;
        self.ghost_gamma =
            beta * modulus * ghost_time(self.cell, modulus, e.density) / dt + self.ghost_hold;
        if beta <= 0.0 && hold <= 0.0 {
            return;
        }
        let thr = GHOST_BOUNDARY_MASS_FRACTION * self.mass.iter().cloned().fold(0.0, f64::max);
        for (i, nd) in self.nodes.iter().enumerate() {
            for e in [[1i64, 0i64], [0, 1]] {
                let mut line = [i as u32; 4];
                let mut boundary = false;
                let mut complete = true;
                for (k, l) in line.iter_mut().enumerate() {
                    let k = k as i64;
                    match self.slot([nd[0] + e[0] * k, nd[1] + e[1] * k]) {
                        Some(sk) => {
                            *l = sk as u32;
                            boundary |= self.mass[sk] < thr;
                        }
                        None => complete = false,
                    }
                }
                if complete && boundary {
                    self.ghost_lines.push(line);
                }
            }
        }
        if self.ghost_hold > 0.0 {
            self.ghost_rest(body);
        }
    }

    /// The hold's rest state: for every line the third difference c·Uⁿ of the body's
    /// total displacement at the nodes, reconstructed from the points by an affine
    /// particle → grid transfer, Uⁿ_I = Σ_p w_Ip m_p [u_p + (I − F_p⁻¹)(x_I − x_p)] /
    /// Σ_p w_Ip m_p (u_p the point's displacement, F_p its deformation gradient, so
    /// that I − F_p⁻¹ = ∂u/∂x). The reconstruction is exact for any affine motion, a
    /// finite rigid rotation included, so c·Uⁿ vanishes under rigid motion and
    /// homogeneous strain. What it measures is the accumulated drift of the light outer
    /// nodes, which the points keep in their strain (∇N sees the outer nodes, N hardly)
    /// but not in their positions. Adds the hold's force at n, −β_h E' c (c·Uⁿ), to fⁿ,
    /// so that the θ-scheme weights it like an internal force.
    fn ghost_rest(&mut self, body: &Body) {
        let n = self.nodes.len();
        let mut on_line = vec![false; n];
        for line in &self.ghost_lines {
            for &s in line {
                on_line[s as usize] = true;
            }
        }
        let mut acc = vec![Vec2::zeros(); n];
        let mut wsum = vec![0.0; n];
        let pts = &body.points;
        for q in 0..pts.len() {
            let f = pts
                .deformation
                .get(q)
                .copied()
                .unwrap_or_else(Mat2::identity);
            let grad_u = Mat2::identity() - f.try_inverse().unwrap_or_else(Mat2::identity);
            let st = &self.stencils[q];
            for (k, s) in active(&self.slots[q]) {
                if !on_line[s] {
                    continue;
                }
                let nd = self.nodes[s];
                let xi = Vec2::new(nd[0] as f64, nd[1] as f64) * self.cell;
                let w = st.w(k) * pts.mass[q];
                acc[s] += w * (pts.displacement[q] + grad_u * (xi - pts.position[q]));
                wsum[s] += w;
            }
        }
        for s in 0..n {
            if wsum[s] > 0.0 {
                acc[s] /= wsum[s];
            }
        }
        let g = self.ghost_hold;
        for line in &self.ghost_lines {
            let d = (0..4).fold(Vec2::zeros(), |a, k| {
                a + GHOST_STENCIL[k] * acc[line[k] as usize]
            });
            for k in 0..4 {
                self.f_n[line[k] as usize] -= g * GHOST_STENCIL[k] * d;
            }
            self.ghost_rest.push(d);
        }
    }

    /// Adds the ghost-penalty force −γ Σ_lines c (c·Δu), c = [`GHOST_STENCIL`], and with
    /// the hold its part at n, −β_h E' Σ_lines c (c·Uⁿ).
    pub(super) fn add_ghost_force(&self, du: &[Vec2], f: &mut [Vec2]) {
        for (l, line) in self.ghost_lines.iter().enumerate() {
            let d = (0..4).fold(Vec2::zeros(), |acc, k| {
                acc + GHOST_STENCIL[k] * du[line[k] as usize]
            });
            for k in 0..4 {
                f[line[k] as usize] -= self.ghost_gamma * GHOST_STENCIL[k] * d;
            }
            if let Some(rest) = self.ghost_rest.get(l) {
                for k in 0..4 {
                    f[line[k] as usize] -= self.ghost_hold * GHOST_STENCIL[k] * rest;
                }
            }
        }
    }

    /// Adds c·γ Σ_lines c cᵀ (the same for x and y) to the assembled values.
    pub(super) fn assemble_ghost(&mut self, c: f64, reach: i64) {
        let w = (2 * reach + 1) as usize;
        let g = c * self.ghost_gamma;
        let lines = std::mem::take(&mut self.ghost_lines);
        for line in &lines {
            for a in 0..4 {
                for b in 0..4 {
                    let (si, sj) = (line[a] as usize, line[b] as usize);
                    let (ni, nj) = (self.nodes[si], self.nodes[sj]);
                    let off = (ni[1] - nj[1] + reach) * w as i64 + (ni[0] - nj[0] + reach);
                    let k = g * GHOST_STENCIL[a] * GHOST_STENCIL[b];
                    self.add_block(si, sj, off as usize, [k, 0.0, 0.0, k]);
                }
            }
        }
        self.ghost_lines = lines;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::LinearElastic;

    /// A disc 10 cells across, its points moved by the affine map x = c + A(X − c) + t
    /// with F = A, then (optionally) its outer points' deformation gradients stretched
    /// along x by `drift` without moving them: the state the drifting outer nodes leave.
    fn moved_disc(drift: f64) -> (Body, BodySolver, f64) {
        let cell = 1e-3;
        let c = Vec2::new(0.0123, -0.0071);
        let radius = 5.0 * cell;
        let mut body = Body::disc(0, 0, 1000.0, c, radius, cell, 2, Vec2::zeros()).unwrap();
        let (sn, cs) = 0.4f64.sin_cos();
        let a = Mat2::new(cs, -sn, sn, cs) * Mat2::new(1.05, 0.02, 0.0, 0.97);
        let t = Vec2::new(0.3 * cell, -0.2 * cell);
        let pts = &mut body.points;
        for q in 0..pts.len() {
            let x0 = pts.position[q];
            let x = c + a * (x0 - c) + t;
            pts.position[q] = x;
            pts.displacement[q] = x - x0;
            let outer = (x0 - c).norm() > radius - cell;
            let stretch = if outer {
                Mat2::new(1.0 + drift, 0.0, 0.0, 1.0)
            } else {
                Mat2::identity()
            };
            pts.deformation[q] = a * stretch;
        }
        let material = Material::LinearElastic(LinearElastic::new(10e6, 0.45, 1000.0).unwrap());
        let mut s = BodySolver::default();
        s.particle_to_grid(&body, cell, Vec2::zeros());
        s.build_ghost(&body, &material, 0.0, 1.0, 1e-4);
        (body, s, cell)
    }

    /// Rigid motion and homogeneous strain leave no rest state: the affine reconstruction
    /// gives every node exactly u(x_I), and c·U of an affine field is zero. Round-off: u
    /// ~ 0.4 radius = 2 mm, summed over ≤ 16 points and the four coefficients (|c| ≤ 3):
    /// ~1e-15 m; bound 1e-12 m, 1e-9 of a cell. Drifted outer points give a rest state of
    /// the order of the drift × a cell (0.01 × 1 mm); 10% of that must show.
    #[test]
    fn the_hold_rests_under_affine_motion_and_sees_the_drift_of_the_outer_nodes() {
        let (_, s, cell) = moved_disc(0.0);
        assert!(s.ghost_lines.len() > 20, "{} lines", s.ghost_lines.len());
        assert_eq!(s.ghost_rest.len(), s.ghost_lines.len());
        let worst = s.ghost_rest.iter().map(|d| d.norm()).fold(0.0, f64::max);
        assert!(worst < 1e-12, "affine motion: |c·U| up to {worst:e} m");
        let (_, s, _) = moved_disc(0.01);
        let worst = s.ghost_rest.iter().map(|d| d.norm()).fold(0.0, f64::max);
        assert!(
            worst > 0.1 * 0.01 * cell,
            "drift: |c·U| at most {worst:e} m"
        );
    }
}
