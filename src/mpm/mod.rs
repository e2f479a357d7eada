//! Per-body implicit MPM (paper §2.2): particle-to-grid transfer, internal force,
//! consistent tangent, factorisation of the iteration matrix M̂ = M + θ²h²K_T and
//! grid-to-particle update. One [`BodySolver`] is the workspace of one body for one step.
//!
//! Moreau–Jean θ-scheme on the nodal velocities v (LMGC90's convention):
//!   R(v) = M(v − vⁿ) − h[θ f_int(Δu) + (1 − θ) f_intⁿ + f_ext] − H r = 0,
//!   Δu = h(θ v + (1 − θ) vⁿ),
//! whose Jacobian is M̂ = M + θ²h²K_T. For a linear elastic body one solve is exact.
//!
//! The stages of a body's step, one file each:
//! - [`stencil`]: the cubic B-spline weights of a point on the body's active nodes;
//! - [`transfer`]: particle → grid and grid → particle (with the spin correction);
//! - [`residual`]: material update at an iterate and the momentum residual R(v);
//! - [`ghost`]: the ghost penalty on the boundary nodes;
//! - [`fbar`]: the projected volumetric strain (anti-locking option);
//! - [`system`]: assembly and factorisation of M̂, and its solves.

mod fbar;
mod ghost;
mod residual;
mod stencil;
mod system;
mod transfer;

pub use ghost::{ghost_time, GHOST_BOUNDARY_MASS_FRACTION};
pub use stencil::NodeWeights;

use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::SymbolicSparseColMat;

use crate::grid::Patch;
use crate::material::MaterialState;
use crate::math::banded::BandedCholesky;
use crate::math::{Mat2, Mat3, Vec2};
use crate::shape::Stencil;

use fbar::Projection;

/// How a point's strain increment and stress rotation follow from ∇Δu.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Kinematics {
    /// Infinitesimal strain Δε = sym ∇Δu, no stress rotation; volume update of Eq. 4
    /// (the paper's formulation).
    #[default]
    Small,
    /// Rotation-safe: F = I + ∇Δu = R·U, Δε = ln V (Hencky), old stress and plastic strain
    /// rotated by R. A rigid rotation produces no strain.
    Finite,
}

impl crate::names::Named for Kinematics {
    const NAMES: &'static [(&'static str, Self)] =
        &[("small", Kinematics::Small), ("finite", Kinematics::Finite)];
}

/// Settings of the per-body implicit solve that every stage needs.
#[derive(Clone, Copy, Debug)]
pub struct StepParams {
    /// Time step h (s).
    pub dt: f64,
    /// θ of the Moreau–Jean scheme, in [0.5, 1].
    pub theta: f64,
    /// FLIP fraction of the grid-to-particle velocity update (1 = FLIP, 0 = PIC).
    pub flip: f64,
    pub kinematics: Kinematics,
    /// Body force per unit mass (m/s²).
    pub gravity: Vec2,
    /// Ghost penalty β (-), see [`GHOST_BOUNDARY_MASS_FRACTION`].
    pub ghost_penalty: f64,
    /// Ghost hold β_h (-), see `ghost`.
    pub ghost_hold: f64,
    /// The explicit limit t_e = cell/c_p of the scene (s); sets the contacts' overlap
    /// recovery speed (see `contact::detect`). Infinite: no scene (a bare solver).
    pub explicit_step: f64,
}

const NO_SLOT: u32 = u32::MAX;

/// Workspace of one body for one time step.
#[derive(Default)]
pub struct BodySolver {
    /// Nodes the body may touch.
    pub patch: Patch,
    /// Patch-local node → active node index (NO_SLOT when inactive).
    slot_of: Vec<u32>,
    /// Active nodes (global integer coordinates).
    pub nodes: Vec<[i64; 2]>,
    /// Lumped nodal mass m_I (kg/m).
    pub mass: Vec<f64>,
    /// Nodal velocity at the start of the step vⁿ (m/s).
    pub v_n: Vec<Vec2>,
    /// Internal force at the start of the step (N/m).
    f_n: Vec<Vec2>,
    /// External (body) force (N/m).
    f_ext: Vec<Vec2>,
    stencils: Vec<Stencil>,
    slots: Vec<[u32; 16]>,
    /// Ghost-penalty lines (four consecutive active nodes along x or y, at least one a
    /// boundary node) and their stiffness γ (Pa); built by the first
    /// [`residual`](Self::residual) of a step that asks for them.
    ghost_lines: Vec<[u32; 4]>,
    ghost_gamma: f64,
    /// The hold's stiffness β_h E' (Pa) and, per line, c·Uⁿ (m); empty without it.
    ghost_hold: f64,
    ghost_rest: Vec<Vec2>,
    ghost_built: bool,
    /// Grid spacing of the last [`particle_to_grid`](Self::particle_to_grid) (m).
    cell: f64,
    /// Trial material state at the current iterate.
    pub trial: Vec<MaterialState>,
    tangents: Vec<Mat3>,
    /// Finite kinematics: per point, the symmetric part of the exact ∂σ/∂(∇Δu) minus
    /// what `tangents` already assembles (see [`finite_tangent_correction`]); empty for
    /// small kinematics and with the volumetric projection (F-bar).
    finite_correction: Vec<[f64; 16]>,
    grad_du: Vec<Mat2>,
    /// Values of the iteration matrix on `symbolic_mat` (CSC, full symmetric pattern; only
    /// the lower side is read), for bodies too wide for the band.
    values: Vec<f64>,
    /// Position of each neighbour within a node's column of the pattern, for offsets
    /// within ±`pattern_reach` nodes: `rank[j·w² + (dy + reach)·w + dx + reach]`,
    /// w = 2·reach + 1 (−1 when the neighbour is inactive).
    rank: Vec<i16>,
    pattern_nodes: Vec<[i64; 2]>,
    symbolic_mat: Option<SymbolicSparseColMat<usize>>,
    symbolic: Option<SymbolicLlt<usize>>,
    factor: Option<Llt<usize, f64>>,
    /// Half-bandwidth of the pattern in dof (max row − column).
    bandwidth: usize,
    banded: Option<BandedCholesky>,
    /// Projection of the anti-locking option (`None`: standard volumetric strain).
    fbar: Option<Projection>,
    /// Node reach of the matrix pattern (3: a point couples its 4×4 stencil;
    /// [`FBAR_REACH`] with the projection, whose B̄ spans BBAR × BBAR nodes).
    pattern_reach: i64,
    /// Largest half-bandwidth factorised banded; `None`: the default limit (tests set a
    /// smaller one to reach the sparse path on a body small enough to check densely).
    #[doc(hidden)]
    pub banded_limit: Option<usize>,
}

impl BodySolver {
    /// Number of unknowns (2 per active node).
    pub fn ndof(&self) -> usize {
        2 * self.nodes.len()
    }

    /// Half-bandwidth (dof) of the iteration matrix.
    pub fn bandwidth(&self) -> usize {
        self.bandwidth
    }

    /// Active index of a global node, if the body has mass there.
    #[inline]
    pub fn slot(&self, n: [i64; 2]) -> Option<usize> {
        self.patch
            .local(n)
            .map(|k| self.slot_of[k])
            .filter(|&s| s != NO_SLOT)
            .map(|s| s as usize)
    }

    /// Heap bytes this workspace holds, by part (`Vec` capacity × element size), for
    /// memory reports: the points' stencils and node slots; the nodal vectors and
    /// ghost-penalty lines; the points' trial states, tangents and ∇Δu; the pattern
    /// (rank table, node list, CSC indices); the banded factor; the sparse values. faer's
    /// Cholesky factor of a sparse body is not included (see [`Self::sparse_pattern`]),
    /// nor the F-bar projection.
    pub fn heap_bytes(&self) -> [(&'static str, usize); 6] {
        fn v<T>(x: &Vec<T>) -> usize {
            x.capacity() * std::mem::size_of::<T>()
        }
        let csc = self.symbolic_mat.as_ref().map_or(0, |m| {
            std::mem::size_of_val(m.col_ptr()) + std::mem::size_of_val(m.row_idx())
        });
        let band = self.banded.as_ref().map_or(0, |b| {
            b.size() * (b.bandwidth() + 1) * std::mem::size_of::<f64>()
        });
        [
            ("stencils", v(&self.stencils) + v(&self.slots)),
            (
                "nodal vectors",
                v(&self.slot_of)
                    + v(&self.nodes)
                    + v(&self.mass)
                    + v(&self.v_n)
                    + v(&self.f_n)
                    + v(&self.f_ext)
                    + v(&self.ghost_lines),
            ),
            (
                "trial states and tangents",
                v(&self.trial) + v(&self.tangents) + v(&self.finite_correction) + v(&self.grad_du),
            ),
            (
                "matrix pattern",
                v(&self.rank) + v(&self.pattern_nodes) + csc,
            ),
            ("banded factor", band),
            ("sparse values", v(&self.values)),
        ]
    }

    /// The sparse (CSC, both triangles) pattern of the iteration matrix of a body too
    /// wide for the band; `None` for a banded body or before the first factorisation.
    pub fn sparse_pattern(&self) -> Option<&SymbolicSparseColMat<usize>> {
        self.symbolic_mat.as_ref()
    }
}
