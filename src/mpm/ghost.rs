//! The ghost penalty: a third-difference penalty on lines of four nodes that include a
//! boundary node, which ties the light outer nodes of a body to its interior.

use super::BodySolver;
use crate::material::Material;
use crate::math::Vec2;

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
    /// The ghost-penalty lines of the current nodes and γ = β E' t_c / h (see
    /// [`GHOST_BOUNDARY_MASS_FRACTION`] and [`ghost_time`]); none when β = 0.
    pub(super) fn build_ghost(&mut self, material: &Material, beta: f64, dt: f64) {
        self.ghost_built = true;
        self.ghost_lines.clear();
        // γ from the plane-strain modulus E/(1 − ν²), which stays bounded as ν → ½
        // (λ + 2μ does not), and a fixed viscosity η = β E' t_c: γ = η/h (see
        // [`GHOST_BOUNDARY_MASS_FRACTION`]).
        let e = material.elastic();
        let modulus = e.young / (1.0 - e.poisson * e.poisson);
        self.ghost_gamma = beta * modulus * ghost_time(self.cell, modulus, e.density) / dt;
        if beta <= 0.0 {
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
    }

    /// Adds the ghost-penalty force −γ Σ_lines c (c·Δu), c = [`GHOST_STENCIL`].
    pub(super) fn add_ghost_force(&self, du: &[Vec2], f: &mut [Vec2]) {
        for line in &self.ghost_lines {
            let d = (0..4).fold(Vec2::zeros(), |acc, k| {
                acc + GHOST_STENCIL[k] * du[line[k] as usize]
            });
            for k in 0..4 {
                f[line[k] as usize] -= self.ghost_gamma * GHOST_STENCIL[k] * d;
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
