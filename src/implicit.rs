//! Per-body implicit MPM: particle-to-grid transfer, internal force, consistent tangent,
//! factorisation of the iteration matrix M̂ = M + θ²h²K_T (faer sparse Cholesky) and
//! grid-to-particle update.
//!
//! Moreau–Jean θ-scheme on the nodal velocities v (LMGC90's convention):
//!   R(v) = M(v − vⁿ) − h[θ f_int(Δu) + (1 − θ) f_intⁿ + f_ext] − H r = 0,
//!   Δu = h(θ v + (1 − θ) vⁿ),
//! whose Jacobian is M̂ = M + θ²h²K_T. For a linear elastic body one solve is exact.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{MatMut, Side};

use crate::body::Body;
use crate::error::{Error, Result};
use crate::grid::Patch;
use crate::material::{Material, MaterialState, Volumetric};
use crate::math::banded::BandedCholesky;
use crate::math::{hencky_increment, polar_rotation, Mat2, Mat3, Sym, Vec2};
use crate::shape::Stencil;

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
    /// The explicit limit t_e = cell/c_p of the scene (s); sets the contacts' overlap
    /// recovery speed (see `contact::detect`). Infinite: no scene (a bare solver).
    pub explicit_step: f64,
}

const NO_SLOT: u32 = u32::MAX;

/// Nodes lighter than this fraction of a body's heaviest node are its boundary nodes: the
/// ghost penalty ties them to the interior (-).
///
/// Why: a cubic B-spline body has two layers of nodes beyond its outer points, carrying
/// ~10⁻³–10⁻¹ of a full node's mass and stiffness. Nothing but the outermost points holds
/// them, so the compressive stress of those points pushes them outwards; the points' own
/// positions (from N_I) stay put, held by the contacts, but their strain (from ∇N_I)
/// sees the outer nodes recede. Boundary material then keeps less compression than its
/// positions imply: a block compressed in a frictionless box (uniaxial strain, ν = 0.45,
/// 6 cells across) carried 57% of the analytic wall force, its volume fell 4% where the
/// box lost 8%, and the shortfall grew with the number of steps at a given wall travel
/// (the compaction's stress fell 40% from 1× to 10× the explicit step).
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
/// [`ghost_time`], and the penalty does the same at every step. With a fixed stiffness
/// instead (γ = β E', the former penalty), what it did grew with the step:
/// the outer nodes' drift per step is held by γ, the drift over a loading by γh, and the
/// penalty also resists the legitimate non-quadratic deformation of a coarse particle's
/// boundary (a contact flattening a disc 6 cells across) by γh. A coarse compaction then
/// stiffened with the step: σ(0.95) of 30 discs at 6 cells was 1.75 / 1.77 / 1.86 MPa at
/// 1× / 3× / 10× the explicit step (β = 0.3; 1.99 / 2.14 / 2.35 at β = 3), and the
/// confined block of tests/boundary_accuracy.rs gained force with the step. With the fixed viscosity the
/// confined block carries 91.6 / 91.3 / 90.9 / 90.0% of the analytic force at 1× / 3× /
/// 10× / 30× the explicit step (β = 0.3), and two discs stacked in a box 1607 / 1607 /
/// 1657 N/m at 1× / 10× / 30× (β = 0.3; 12 cells: 1599 / 1602 at 1× / 3×).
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

/// Interpolation weights of a boundary point on one body's nodes: the cubic B-spline
/// weights of the point's 4×4 stencil on the nodes where the body has mass, divided by
/// their sum. The boundary markers move with these weights and contact impulses act
/// through them.
///
/// Why the plain spline weights, light boundary nodes included: a contact's traction
/// belongs to the boundary, and the outer nodes are the ones the outermost points' stress
/// pushes outwards; with their weights scaled down (by min(1, m_I / (0.01 max m)), as
/// before), those nodes saw none of the contact force that should hold them, and the
/// ghost penalty had to hold them instead, which it does as a viscosity (see
/// [`GHOST_BOUNDARY_MASS_FRACTION`]). Two discs stacked in a box at 6 cells, held at
/// ε = 0.10 (12-cell reference 1594–1605 N/m), with the penalty's former fixed stiffness
/// γ = β E': 1538 / 1663 N/m at 1× / 10× the explicit step with the scaling and β = 3,
/// 1601 / 1631 with plain weights and β = 0.3. (The
/// scaling was introduced against kicks of the nearly massless outer nodes by contact
/// impulses, before the ghost penalty gave those nodes a stiffness.)
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct NodeWeights {
    pub len: u8,
    pub slots: [u32; 16],
    pub weights: [f64; 16],
}

impl NodeWeights {
    /// Weights of the point `x` (m) on `solver`'s nodes; `None` when its stencil nodes
    /// that carry mass hold under 1% of its spline weight.
    pub fn at(solver: &BodySolver, x: &Vec2, cell: f64) -> Option<NodeWeights> {
        let st = Stencil::at(x, cell);
        let mut out = NodeWeights {
            len: 0,
            slots: [0; 16],
            weights: [0.0; 16],
        };
        let mut sum = 0.0;
        for k in 0..16 {
            if st.w[k] > 0.0 {
                if let Some(s) = solver.slot(st.node(k)) {
                    let w = st.w[k];
                    out.slots[out.len as usize] = s as u32;
                    out.weights[out.len as usize] = w;
                    out.len += 1;
                    sum += w;
                }
            }
        }
        // A point whose active nodes carry under 1% of the spline weight is not moved by
        // its body's grid in a meaningful way (renormalising would amplify noise 100×).
        if sum < 1e-2 {
            return None;
        }
        for w in &mut out.weights[..out.len as usize] {
            *w /= sum;
        }
        Some(out)
    }

    /// (slot, weight) pairs.
    pub fn iter(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        (0..self.len as usize).map(|k| (self.slots[k] as usize, self.weights[k]))
    }

    /// Interpolated value Σ w_k v[slot_k].
    pub fn interpolate(&self, v: &[Vec2]) -> Vec2 {
        self.iter()
            .fold(Vec2::zeros(), |acc, (s, w)| acc + w * v[s])
    }
}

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
    // Iteration matrix in CSC (full symmetric pattern; only the lower side is read).
    colptr: Vec<usize>,
    rowidx: Vec<usize>,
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
}

/// The points' volume change projected onto piecewise functions N̂ (see
/// [`Volumetric::FBar`]): for a point field a_q, â_I = Σ_q N̂_I(x_q) V_q a_q / W_I with
/// W_I = Σ_q N̂_I(x_q) V_q, and back at a point ā_p = Σ_I N̂_I(x_p) â_I (a lumped L2
/// projection). Σ_p V_p ā_p = Σ_q V_q a_q (partition of unity of N̂), so the body's
/// volume change is kept exactly. The functions are the cell indicators (the
/// cell-averaged J̄ of Coombs et al. 2018, [`PER_POINT`] = 1); the code is written for
/// any local basis with [`PER_POINT`] functions per point, β blocks of side [`BETA`] and
/// B̄ blocks of side [`BBAR`].
#[derive(Default)]
struct Projection {
    /// Function key (the cell's integer coordinates) → function index.
    index_of: std::collections::HashMap<[i64; 2], u32>,
    /// Per point: its functions and their weights N̂ (for cells: its own cell, weight 1).
    corner: Vec<[u32; PER_POINT]>,
    weight: Vec<[f64; PER_POINT]>,
    /// W_I (m²/m).
    volume: Vec<f64>,
    /// Integer coordinates of each function's cell.
    node: Vec<[i64; 2]>,
    /// β_I = Σ_q N̂_I(x_q) V_q ∇N(x_q) / W_I on the BETA × BETA B-spline nodes of the
    /// cell's stencil (1/m): the projected divergence row, θ̂_I = Σ_J β_IJ · Δu_J.
    grad: Vec<[Vec2; BETA * BETA]>,
    /// Per point: projected volume ratio J̄ at the last residual evaluation (-).
    jbar: Vec<f64>,
    /// Per point: projected θ (small kinematics) or J (finite) at the last evaluation.
    mean: Vec<f64>,
    /// Per point: projected minus own mean stress tr σⁿ/3 at the start of the step (Pa),
    /// added to the start state's isotropic part (see `residual_fbar`).
    pressure_shift: Vec<f64>,
    /// Scratch per function.
    acc_a: Vec<f64>,
    acc_b: Vec<f64>,
}

impl Projection {
    /// Projects the point field `a` (into `out`) through the nodes, using `acc` as scratch.
    fn smooth(&self, a: &[f64], vol: &[f64], acc: &mut Vec<f64>, out: &mut Vec<f64>) {
        acc.clear();
        acc.resize(self.volume.len(), 0.0);
        for q in 0..a.len() {
            for c in 0..PER_POINT {
                acc[self.corner[q][c] as usize] += self.weight[q][c] * vol[q] * a[q];
            }
        }
        for (x, w) in acc.iter_mut().zip(&self.volume) {
            // W_I = 0 only when every point's weight on I is 0: then â_I is never used.
            if *w > 0.0 {
                *x /= *w;
            }
        }
        out.clear();
        out.extend((0..a.len()).map(|q| {
            (0..PER_POINT)
                .map(|c| self.weight[q][c] * acc[self.corner[q][c] as usize])
                .sum::<f64>()
        }));
    }
}

/// Projection basis: the indicator of each grid cell (the cell-averaged J̄ of Coombs et
/// al. 2018). A point touches one function, its own cell's. Smoother bases were tried on
/// the squeezed disc of `tests/stability.rs` case 1 (ν = 0.49, 12 cells across): bilinear
/// hats on the grid nodes (pressure checkerboard ratio 1.01), on a grid twice as coarse
/// (0.75, and boundary markers sinking 0.45 cell between contacts), quadratic B-splines
/// on the cells (1.15); the cell average gave 0.67 (standard strain: 1.08), keeps the
/// matrix pattern of the standard strain and needs no wider stencil. (These figures are
/// without the projection of the start pressure, which took the cell average to 0.37.)
const PER_POINT: usize = 1;
/// Side of a projection function's β block: the B-spline nodes its points touch (all
/// points of a cell share their 4×4 stencil, from the cell's node − 1).
const BETA: usize = 4;
/// Side of a point's B̄ block: its cell's β block, i.e. its own stencil.
const BBAR: usize = 4;
/// Node reach of the matrix pattern with the projection (largest offset in a B̄ block):
/// that of the standard pattern.
const FBAR_REACH: i64 = BBAR as i64 - 1;

/// Bodies whose matrix half-bandwidth is at most this use the banded factorisation, the
/// others faer's sparse Cholesky (fill-reducing ordering pays off for large bodies).
const BANDED_MAX_BANDWIDTH: usize = 160;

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

    /// Particle → grid with the standard volumetric strain, see
    /// [`particle_to_grid_with`](Self::particle_to_grid_with).
    pub fn particle_to_grid(&mut self, body: &Body, cell: f64, gravity: Vec2) {
        self.particle_to_grid_with(body, cell, gravity, Volumetric::Standard)
    }

    /// Particle → grid: nodal mass, velocity vⁿ, internal force at n, body force; with
    /// [`Volumetric::FBar`] also the cell groups, and the force at n is the B̄ one.
    pub fn particle_to_grid_with(
        &mut self,
        body: &Body,
        cell: f64,
        gravity: Vec2,
        volumetric: Volumetric,
    ) {
        let pts = &body.points;
        let (lo, hi) = body.bounds();
        self.patch = Patch::covering(lo, hi, cell);
        let np = self.patch.len();
        let mut mass = vec![0.0; np];
        let mut mom = vec![Vec2::zeros(); np];
        self.stencils.clear();
        self.stencils
            .extend(pts.position.iter().map(|x| Stencil::at(x, cell)));
        for (p, st) in self.stencils.iter().enumerate() {
            for k in 0..16 {
                if st.w[k] > 0.0 {
                    let l = self.patch.local(st.node(k)).expect("stencil inside patch");
                    mass[l] += st.w[k] * pts.mass[p];
                    mom[l] += st.w[k] * pts.mass[p] * pts.velocity[p];
                }
            }
        }
        // A node is active when the body has (non-denormal) mass there.
        let mean_mass = pts.mass.iter().sum::<f64>() / pts.len().max(1) as f64;
        let thr = 1e-14 * mean_mass;
        self.slot_of.clear();
        self.slot_of.resize(np, NO_SLOT);
        self.nodes.clear();
        self.mass.clear();
        self.v_n.clear();
        for l in 0..np {
            if mass[l] > thr {
                self.slot_of[l] = self.nodes.len() as u32;
                self.nodes.push(self.patch.global(l));
                self.mass.push(mass[l]);
                self.v_n.push(mom[l] / mass[l]);
            }
        }
        self.ghost_built = false;
        self.ghost_lines.clear();
        self.ghost_gamma = 0.0;
        self.cell = cell;
        self.slots.clear();
        for st in &self.stencils {
            let mut s = [NO_SLOT; 16];
            for (k, sk) in s.iter_mut().enumerate() {
                if st.w[k] > 0.0 {
                    let l = self.patch.local(st.node(k)).expect("stencil inside patch");
                    *sk = self.slot_of[l];
                }
            }
            self.slots.push(s);
        }
        let n = self.nodes.len();
        self.f_ext = self.mass.iter().map(|m| *m * gravity).collect();
        self.f_n = vec![Vec2::zeros(); n];
        for p in 0..pts.len() {
            let sig = pts.state[p].stress;
            let v = pts.volume[p];
            let st = &self.stencils[p];
            for k in 0..16 {
                let s = self.slots[p][k];
                if s != NO_SLOT {
                    let g = st.g[k];
                    self.f_n[s as usize] -=
                        v * Vec2::new(sig.xx * g.x + sig.xy * g.y, sig.xy * g.x + sig.yy * g.y);
                }
            }
        }
        let reuse = self.fbar.take().unwrap_or_default();
        self.fbar = match volumetric {
            Volumetric::Standard => None,
            Volumetric::FBar => Some(self.projection(body, reuse)),
        };
        if let Some(pr) = self.fbar.as_mut() {
            let m: Vec<f64> = pts.state.iter().map(|st| st.stress.trace() / 3.0).collect();
            let (mut acc, mut proj) = (Vec::new(), Vec::new());
            pr.smooth(&m, &pts.volume, &mut acc, &mut proj);
            pr.pressure_shift.clear();
            pr.pressure_shift
                .extend(proj.iter().zip(&m).map(|(a, b)| a - b));
        }
        if let Some(pr) = &self.fbar {
            // f = −Σ V B̄ᵀσ: the point's own in-plane mean stress s = ½(σxx + σyy) acting
            // through ∇N is replaced by the projected ŝ (see `residual_fbar`).
            let sm: Vec<f64> = pts
                .state
                .iter()
                .map(|st| 0.5 * (st.stress.xx + st.stress.yy))
                .collect();
            let (mut acc, mut proj) = (Vec::new(), Vec::new());
            pr.smooth(&sm, &pts.volume, &mut acc, &mut proj);
            for p in 0..pts.len() {
                let c = pts.volume[p] * (proj[p] - sm[p]);
                let st = &self.stencils[p];
                for k in 0..16 {
                    let s = self.slots[p][k];
                    if s != NO_SLOT {
                        self.f_n[s as usize] -= c * st.g[k];
                    }
                }
            }
        }
    }

    /// The projection nodes and weights of the body's points (see [`Projection`]).
    fn projection(&self, body: &Body, mut pr: Projection) -> Projection {
        let pts = &body.points;
        pr.index_of.clear();
        pr.corner.clear();
        pr.weight.clear();
        pr.volume.clear();
        pr.node.clear();
        pr.grad.clear();
        for (q, st) in self.stencils.iter().enumerate() {
            // The cell (i, j) = stencil base + 1 holding the point.
            let n = [st.base[0] + 1, st.base[1] + 1];
            let next = pr.volume.len() as u32;
            let id = *pr.index_of.entry(n).or_insert(next);
            if id == next {
                pr.volume.push(0.0);
                pr.node.push(n);
                pr.grad.push([Vec2::zeros(); BETA * BETA]);
            }
            let ii = id as usize;
            let wv = pts.volume[q];
            pr.volume[ii] += wv;
            for k in 0..16 {
                pr.grad[ii][k] += wv * st.g[k];
            }
            let (idx, w) = ([id], [1.0]);
            pr.corner.push(idx);
            pr.weight.push(w);
        }
        for (g, v) in pr.grad.iter_mut().zip(&pr.volume) {
            if *v > 0.0 {
                for x in g.iter_mut() {
                    *x /= *v;
                }
            }
        }
        pr
    }

    /// The ghost-penalty lines of the current nodes and γ = β E' t_c / h (see
    /// [`GHOST_BOUNDARY_MASS_FRACTION`] and [`ghost_time`]); none when β = 0.
    fn build_ghost(&mut self, material: &Material, beta: f64, dt: f64) {
        self.ghost_built = true;
        self.ghost_lines.clear();
        // γ from the plane-strain modulus E/(1 − ν²), not λ + 2μ: the latter grows
        // without bound as ν → ½ and then locked the boundary layer (the pressure of
        // a ν = 0.499 disc turned checkerboard-like, ratio 0.57 against 0.28 at ν = 0.3).
        // A fixed viscosity η = β E' t_c, not a fixed stiffness: the penalty acts on
        // the step's increment, so γ = η/h keeps its force η Δ³v and its effect the same
        // at every step (see [`GHOST_BOUNDARY_MASS_FRACTION`]).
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
    fn add_ghost_force(&self, du: &[Vec2], f: &mut [Vec2]) {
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
    fn assemble_ghost(&mut self, c: f64, reach: i64) {
        let w = (2 * reach + 1) as usize;
        let g = c * self.ghost_gamma;
        for line in &self.ghost_lines {
            for a in 0..4 {
                for b in 0..4 {
                    let (si, sj) = (line[a] as usize, line[b] as usize);
                    let (ni, nj) = (self.nodes[si], self.nodes[sj]);
                    let off = (ni[1] - nj[1] + reach) * w as i64 + (ni[0] - nj[0] + reach);
                    let r = self.rank[sj * w * w + off as usize] as usize;
                    let k = g * GHOST_STENCIL[a] * GHOST_STENCIL[b];
                    self.values[self.colptr[2 * sj] + 2 * r] += k;
                    self.values[self.colptr[2 * sj + 1] + 2 * r + 1] += k;
                }
            }
        }
    }

    /// Nodal displacement increment Δu = h(θ v + (1 − θ) vⁿ) (m).
    pub fn increment(&self, v: &[Vec2], p: &StepParams) -> Vec<Vec2> {
        v.iter()
            .zip(&self.v_n)
            .map(|(v, vn)| p.dt * (p.theta * v + (1.0 - p.theta) * vn))
            .collect()
    }

    /// ∇Δu at point `q`: Σ_I Δu_I ⊗ ∇N_I(x_q) over its stencil.
    fn point_gradient(&self, q: usize, du: &[Vec2]) -> Mat2 {
        let st = &self.stencils[q];
        let mut gd = Mat2::zeros();
        for k in 0..16 {
            let s = self.slots[q][k];
            if s != NO_SLOT {
                gd += du[s as usize] * st.g[k].transpose();
            }
        }
        gd
    }

    /// Evaluates the material at the iterate `v`: trial states and tangents, and returns
    /// the residual R(v) without contact (N·s/m per dof), interleaved x, y.
    pub fn residual(
        &mut self,
        body: &Body,
        material: &Material,
        v: &[Vec2],
        p: &StepParams,
    ) -> Vec<f64> {
        let np = body.points.len();
        self.trial.resize(np, MaterialState::default());
        self.tangents.resize(np, Mat3::zeros());
        // The correction is assembled for the standard volumetric strain only: with the
        // projection its local part would need B̄ in all four components of ∇Δu.
        match (p.kinematics, self.fbar.is_some()) {
            (Kinematics::Finite, false) => self.finite_correction.resize(np, [0.0; 16]),
            _ => self.finite_correction.clear(),
        }
        self.grad_du.resize(np, Mat2::zeros());
        if !self.ghost_built {
            self.build_ghost(material, p.ghost_penalty, p.dt);
        }
        if self.fbar.is_some() {
            return self.residual_fbar(body, material, v, p);
        }
        let du = self.increment(v, p);
        let pts = &body.points;
        let n = self.nodes.len();
        let mut f = vec![Vec2::zeros(); n];
        for q in 0..np {
            let st = &self.stencils[q];
            let gd = self.point_gradient(q, &du);
            self.grad_du[q] = gd;
            let old = pts.state[q];
            let mut new = MaterialState::default();
            match p.kinematics {
                Kinematics::Small => {
                    self.tangents[q] = material.update(&old, &Sym::sym_of(&gd), &mut new);
                }
                Kinematics::Finite => {
                    let d = finite_update(material, &old, &gd, None, 0.0, &mut new);
                    self.tangents[q] = d;
                    self.finite_correction[q] =
                        finite_tangent_correction(material, &old, &gd, &new.stress, &d);
                }
            }
            self.trial[q] = new;
            let sig = new.stress;
            let vol = pts.volume[q];
            for k in 0..16 {
                let s = self.slots[q][k];
                if s != NO_SLOT {
                    let g = st.g[k];
                    f[s as usize] -=
                        vol * Vec2::new(sig.xx * g.x + sig.xy * g.y, sig.xy * g.x + sig.yy * g.y);
                }
            }
        }
        if !self.ghost_lines.is_empty() {
            self.add_ghost_force(&du, &mut f);
        }
        self.momentum_residual(v, &f, p)
    }

    /// R(v) = M(v − vⁿ) − h[θ f + (1 − θ) fⁿ + f_ext], interleaved x, y.
    fn momentum_residual(&self, v: &[Vec2], f: &[Vec2], p: &StepParams) -> Vec<f64> {
        let n = self.nodes.len();
        let mut r = vec![0.0; 2 * n];
        for i in 0..n {
            let ri = self.mass[i] * (v[i] - self.v_n[i])
                - p.dt * (p.theta * f[i] + (1.0 - p.theta) * self.f_n[i] + self.f_ext[i]);
            r[2 * i] = ri.x;
            r[2 * i + 1] = ri.y;
        }
        r
    }

    /// [`residual`](Self::residual) with the projected volumetric strain.
    ///
    /// Small kinematics (B-bar): Δε̄ = sym ∇Δu + ½(θ̄ − θ) I₂, θ = tr ∇Δu (in-plane, plane
    /// strain), θ̄ its projection; linear in Δu, so an elastic step stays one exact
    /// solve. Finite kinematics (F-bar): F̄ = (J̄/J)^{1/2} F, J = det F, J̄ the projection
    /// of J; F̄ has the rotation of F, and ln V̄ = ln V + ½ ln(J̄/J) I₂.
    /// Internal force −Σ V B̄ᵀσ, B̄ = B + ½ m (b̄ − b)ᵀ, m = (1, 1, 0), b the divergence row:
    /// by the symmetry of the projection this is −Σ_q V_q [B_qᵀσ_q + (ŝ_q − s_q) b_q]
    /// with s = ½(σxx + σyy) and ŝ its projection.
    fn residual_fbar(
        &mut self,
        body: &Body,
        material: &Material,
        v: &[Vec2],
        p: &StepParams,
    ) -> Vec<f64> {
        let du = self.increment(v, p);
        let pts = &body.points;
        let np = pts.len();
        let mut pr = self.fbar.take().expect("projection");
        let mut a = Vec::with_capacity(np);
        let mut j = Vec::with_capacity(np);
        for q in 0..np {
            let gd = self.point_gradient(q, &du);
            self.grad_du[q] = gd;
            let jq = (Mat2::identity() + gd).determinant();
            j.push(jq);
            a.push(match p.kinematics {
                Kinematics::Small => gd.trace(),
                Kinematics::Finite => jq,
            });
        }
        let (mut acc, mut mean, mut jbar) = (
            std::mem::take(&mut pr.acc_a),
            std::mem::take(&mut pr.mean),
            std::mem::take(&mut pr.jbar),
        );
        pr.smooth(&a, &pts.volume, &mut acc, &mut mean);
        match p.kinematics {
            Kinematics::Small => pr.smooth(&j, &pts.volume, &mut acc, &mut jbar),
            Kinematics::Finite => jbar.clone_from(&mean),
        }
        let n = self.nodes.len();
        let mut f = vec![Vec2::zeros(); n];
        let mut sm = Vec::with_capacity(np);
        for q in 0..np {
            let st = &self.stencils[q];
            let gd = self.grad_du[q];
            let old = pts.state[q];
            // The start state's pressure is its projection too: the pressure is then
            // the projection of the total volume change, not a sum of projected
            // increments (Coombs et al. average the total J). Without this, a point
            // keeps the pressure error of each cell it crossed, and the pressure under a
            // moving wall became noisy. Only tr σ changes (J2 flow ignores it), the shift
            // does not depend on Δu (the tangent is unchanged), and the force at n is
            // unchanged (the projection of the in-plane mean is the same).
            let dp = pr.pressure_shift[q];
            let mut new = MaterialState::default();
            self.tangents[q] = match p.kinematics {
                Kinematics::Small => {
                    let mut de = Sym::sym_of(&gd);
                    let shift = 0.5 * (mean[q] - a[q]);
                    de.xx += shift;
                    de.yy += shift;
                    let mut start = old;
                    start.stress.xx += dp;
                    start.stress.yy += dp;
                    start.stress.zz += dp;
                    material.update(&start, &de, &mut new)
                }
                Kinematics::Finite => {
                    finite_update(material, &old, &gd, Some(mean[q]), dp, &mut new)
                }
            };
            self.trial[q] = new;
            let sig = new.stress;
            let s_own = 0.5 * (sig.xx + sig.yy);
            sm.push(s_own);
            let vol = pts.volume[q];
            for k in 0..16 {
                let s = self.slots[q][k];
                if s != NO_SLOT {
                    let g = st.g[k];
                    f[s as usize] -= vol
                        * (Vec2::new(sig.xx * g.x + sig.xy * g.y, sig.xy * g.x + sig.yy * g.y)
                            - s_own * g);
                }
            }
        }
        let mut proj = std::mem::take(&mut pr.acc_b);
        pr.smooth(&sm, &pts.volume, &mut acc, &mut proj);
        for q in 0..np {
            let st = &self.stencils[q];
            let c = pts.volume[q] * proj[q];
            for k in 0..16 {
                let s = self.slots[q][k];
                if s != NO_SLOT {
                    f[s as usize] -= c * st.g[k];
                }
            }
        }
        pr.acc_a = acc;
        pr.acc_b = proj;
        pr.mean = mean;
        pr.jbar = jbar;
        self.fbar = Some(pr);
        if !self.ghost_lines.is_empty() {
            self.add_ghost_force(&du, &mut f);
        }
        self.momentum_residual(v, &f, p)
    }

    /// A scale for the residual: the size of the momentum and impulses in play (N·s/m).
    pub fn residual_scale(&self, v: &[Vec2], p: &StepParams) -> f64 {
        let mut s = 0.0;
        for i in 0..self.nodes.len() {
            s += (self.mass[i] * v[i]).norm_squared()
                + (p.dt * self.f_n[i]).norm_squared()
                + (p.dt * self.f_ext[i]).norm_squared();
        }
        s.sqrt()
    }

    fn build_pattern(&mut self, reach: i64) {
        let n = self.nodes.len();
        let w = (2 * reach + 1) as usize;
        self.rank.clear();
        self.rank.resize(n * w * w, -1);
        self.colptr.clear();
        self.rowidx.clear();
        self.colptr.push(0);
        let mut nb = Vec::with_capacity(w * w);
        for j in 0..n {
            nb.clear();
            let nj = self.nodes[j];
            for dy in -reach..=reach {
                for dx in -reach..=reach {
                    if let Some(s) = self.slot([nj[0] + dx, nj[1] + dy]) {
                        self.rank[j * w * w + ((dy + reach) * w as i64 + dx + reach) as usize] =
                            nb.len() as i16;
                        nb.push(s);
                    }
                }
            }
            for _c in 0..2 {
                for &s in &nb {
                    self.rowidx.push(2 * s);
                    self.rowidx.push(2 * s + 1);
                }
                self.colptr.push(self.rowidx.len());
            }
        }
        let ndof = 2 * n;
        self.bandwidth = 0;
        for j in 0..ndof {
            for &r in &self.rowidx[self.colptr[j]..self.colptr[j + 1]] {
                if r > j {
                    self.bandwidth = self.bandwidth.max(r - j);
                }
            }
        }
        self.symbolic_mat = Some(SymbolicSparseColMat::new_checked(
            ndof,
            ndof,
            self.colptr.clone(),
            None,
            self.rowidx.clone(),
        ));
        self.symbolic = None;
        self.pattern_nodes = self.nodes.clone();
        self.pattern_reach = reach;
    }

    /// Assembles M̂ = M + θ²h²K_T from the tangents of the last [`residual`] call and
    /// factorises it. The symbolic analysis is reused while the active nodes are unchanged.
    pub fn factorize(&mut self, body: &Body, p: &StepParams, step: u64) -> Result<()> {
        self.assemble_iteration_matrix(body, p);
        self.factorize_assembled(body.id, step)
    }

    /// The assembly half of [`factorize`]: M̂ = M + θ²h²K_T into the sparse values. Public
    /// only so that benches can time assembly and factorisation apart.
    #[doc(hidden)]
    pub fn assemble_iteration_matrix(&mut self, body: &Body, p: &StepParams) {
        let reach = if self.fbar.is_some() { FBAR_REACH } else { 3 };
        if self.symbolic_mat.is_none()
            || self.pattern_nodes != self.nodes
            || self.pattern_reach != reach
        {
            self.build_pattern(reach);
        }
        self.values.clear();
        self.values.resize(self.rowidx.len(), 0.0);
        let c = p.theta * p.theta * p.dt * p.dt;
        let w = (2 * reach + 1) as usize;
        for (i, m) in self.mass.iter().enumerate() {
            let center = (reach as usize) * (w + 1); // offset (0, 0)
            let r = self.rank[i * w * w + center] as usize;
            self.values[self.colptr[2 * i] + 2 * r] += m;
            self.values[self.colptr[2 * i + 1] + 2 * r + 1] += m;
        }
        if !self.ghost_lines.is_empty() {
            self.assemble_ghost(c, reach);
        }
        if self.fbar.is_some() {
            self.assemble_fbar(body, c);
            return;
        }
        for q in 0..body.points.len() {
            let st = &self.stencils[q];
            let d = self.tangents[q] * (c * body.points.volume[q]);
            let sl = &self.slots[q];
            // D·B_J for each stencil node J (3×2), B_J = [[gx,0],[0,gy],[gy,gx]].
            let mut db = [[0.0f64; 6]; 16];
            for l in 0..16 {
                if sl[l] == NO_SLOT {
                    continue;
                }
                let g = st.g[l];
                for r in 0..3 {
                    db[l][2 * r] = d[(r, 0)] * g.x + d[(r, 2)] * g.y;
                    db[l][2 * r + 1] = d[(r, 1)] * g.y + d[(r, 2)] * g.x;
                }
            }
            // Finite kinematics: C·g_J, cg[l][2a + b][c] = Σ_d C[(a,b),(c,d)] g_J,d, with C
            // the point's `finite_tangent_correction`; K_IJ[a][c] += Σ_b g_I,b cg[(a,b)][c].
            let correction = self.finite_correction.get(q).map(|cq| {
                let scale = c * body.points.volume[q];
                let mut cg = [[[0.0f64; 2]; 4]; 16];
                for l in 0..16 {
                    if sl[l] == NO_SLOT {
                        continue;
                    }
                    let g = st.g[l];
                    for r in 0..4 {
                        for cc in 0..2 {
                            cg[l][r][cc] =
                                scale * (cq[4 * r + 2 * cc] * g.x + cq[4 * r + 2 * cc + 1] * g.y);
                        }
                    }
                }
                cg
            });
            for l in 0..16 {
                let sj = sl[l];
                if sj == NO_SLOT {
                    continue;
                }
                let sj = sj as usize;
                let (lx, ly) = ((l % 4) as i64, (l / 4) as i64);
                for k in 0..16 {
                    let si = sl[k];
                    if si == NO_SLOT {
                        continue;
                    }
                    let g = st.g[k];
                    let off = ((k / 4) as i64 - ly + 3) * 7 + ((k % 4) as i64 - lx + 3);
                    let r = self.rank[sj * 49 + off as usize] as usize;
                    // K_IJ = B_Iᵀ (D B_J): rows (x, y) of node I, columns (x, y) of node J.
                    let e = &db[l];
                    let mut kxx = g.x * e[0] + g.y * e[4];
                    let mut kxy = g.x * e[1] + g.y * e[5];
                    let mut kyx = g.y * e[2] + g.x * e[4];
                    let mut kyy = g.y * e[3] + g.x * e[5];
                    if let Some(cg) = &correction {
                        let e = &cg[l];
                        kxx += g.x * e[0][0] + g.y * e[1][0];
                        kxy += g.x * e[0][1] + g.y * e[1][1];
                        kyx += g.x * e[2][0] + g.y * e[3][0];
                        kyy += g.x * e[2][1] + g.y * e[3][1];
                    }
                    let c0 = self.colptr[2 * sj] + 2 * r;
                    let c1 = self.colptr[2 * sj + 1] + 2 * r;
                    self.values[c0] += kxx;
                    self.values[c0 + 1] += kyx;
                    self.values[c1] += kxy;
                    self.values[c1 + 1] += kyy;
                }
            }
        }
    }

    /// Stiffness part c·Σ V B̄ᵀ D B̄ with the projected volumetric row (see
    /// [`residual_fbar`](Self::residual_fbar)), B̄ over the BBAR × BBAR nodes of the
    /// point's block (for cells: its own stencil), b̄_p = Σ_I N̂_I(x_p) β_I. For node J with e = ½(b̄_J − ∇N_J) the
    /// columns (x, y) of B̄_J are ([gx + ex, ex, gy], [ey, gy + ey, gx]). With the
    /// material's consistent D this is the exact Jacobian for small kinematics (Δε̄ is
    /// linear in Δu); for finite kinematics it drops the derivatives of the rotation and
    /// the logarithm (the standard path adds their symmetric part, see
    /// [`finite_tangent_correction`]).
    fn assemble_fbar(&mut self, body: &Body, c: f64) {
        let pr = self.fbar.as_ref().expect("projection");
        let reach = FBAR_REACH;
        let w = (2 * reach + 1) as usize;
        const NB: usize = BBAR * BBAR;
        let mut e = [Vec2::zeros(); NB];
        let mut gown = [Vec2::zeros(); NB];
        let mut sl = [NO_SLOT; NB];
        let mut bb = [[[0.0f64; 3]; 2]; NB];
        let mut db = [[[0.0f64; 3]; 2]; NB];
        let mut used = Vec::with_capacity(NB);
        for q in 0..body.points.len() {
            let st = &self.stencils[q];
            let d = self.tangents[q] * (c * body.points.volume[q]);
            // Block origin: the point's stencil base (its cell's node − 1).
            let o = st.base;
            e.iter_mut().for_each(|x| *x = Vec2::zeros());
            gown.iter_mut().for_each(|x| *x = Vec2::zeros());
            for cn in 0..PER_POINT {
                let (a, b) = (0, 0);
                let wt = pr.weight[q][cn];
                let beta = &pr.grad[pr.corner[q][cn] as usize];
                for y in 0..BETA {
                    for x in 0..BETA {
                        e[(x + a) + BBAR * (y + b)] += wt * beta[x + BETA * y];
                    }
                }
            }
            for k in 0..16 {
                let nd = st.node(k);
                let idx = (nd[0] - o[0]) as usize + BBAR * (nd[1] - o[1]) as usize;
                gown[idx] = st.g[k];
                e[idx] -= st.g[k];
            }
            used.clear();
            for l in 0..NB {
                let g = gown[l];
                let h = 0.5 * e[l];
                if g == Vec2::zeros() && h == Vec2::zeros() {
                    continue;
                }
                let Some(s) = self.slot([o[0] + (l % BBAR) as i64, o[1] + (l / BBAR) as i64])
                else {
                    continue;
                };
                sl[l] = s as u32;
                used.push(l);
                bb[l] = [[g.x + h.x, h.x, g.y], [h.y, g.y + h.y, g.x]];
                for col in 0..2 {
                    for rr in 0..3 {
                        db[l][col][rr] = d[(rr, 0)] * bb[l][col][0]
                            + d[(rr, 1)] * bb[l][col][1]
                            + d[(rr, 2)] * bb[l][col][2];
                    }
                }
            }
            let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
            for &l in &used {
                let sj = sl[l] as usize;
                let (lx, ly) = ((l % BBAR) as i64, (l / BBAR) as i64);
                for &k in &used {
                    let off = ((k / BBAR) as i64 - ly + reach) * w as i64
                        + ((k % BBAR) as i64 - lx + reach);
                    let rk = self.rank[sj * w * w + off as usize] as usize;
                    // K_IJ = B̄_Iᵀ (D B̄_J).
                    let c0 = self.colptr[2 * sj] + 2 * rk;
                    let c1 = self.colptr[2 * sj + 1] + 2 * rk;
                    self.values[c0] += dot(&bb[k][0], &db[l][0]);
                    self.values[c0 + 1] += dot(&bb[k][1], &db[l][0]);
                    self.values[c1] += dot(&bb[k][0], &db[l][1]);
                    self.values[c1 + 1] += dot(&bb[k][1], &db[l][1]);
                }
            }
        }
    }

    /// The factorisation half of [`factorize`], of the matrix that
    /// [`assemble_iteration_matrix`] left (`body` and `step` only name a failure).
    #[doc(hidden)]
    pub fn factorize_assembled(&mut self, body: usize, step: u64) -> Result<()> {
        let ndof = self.ndof();
        if self.bandwidth <= BANDED_MAX_BANDWIDTH {
            let mut band = BandedCholesky::zeros(ndof, self.bandwidth);
            for j in 0..ndof {
                for k in self.colptr[j]..self.colptr[j + 1] {
                    let r = self.rowidx[k];
                    if r >= j {
                        band.add(r, j, self.values[k]);
                    }
                }
            }
            band.factorize().map_err(|i| Error::Factorization {
                step,
                body,
                message: format!(
                    "iteration matrix M + θ²h²K is not positive definite (pivot {i} of {ndof}, node {:?})",
                    self.nodes[i / 2]
                ),
            })?;
            self.banded = Some(band);
            self.factor = None;
            return Ok(());
        }
        self.banded = None;
        let sym = self.symbolic_mat.as_ref().expect("pattern built");
        if self.symbolic.is_none() {
            self.symbolic = Some(
                SymbolicLlt::try_new(sym.as_ref(), Side::Lower).map_err(|e| {
                    Error::Factorization {
                        step,
                        body,
                        message: format!("symbolic analysis: {e:?}"),
                    }
                })?,
            );
        }
        let mat = SparseColMatRef::new(sym.as_ref(), &self.values);
        let llt =
            Llt::try_new_with_symbolic(self.symbolic.clone().expect("symbolic"), mat, Side::Lower)
                .map_err(|e| Error::Factorization {
                    step,
                    body,
                    message: format!("iteration matrix M + θ²h²K is not positive definite ({e:?})"),
                })?;
        self.factor = Some(llt);
        Ok(())
    }

    /// The iteration matrix M̂ = M + θ²h²K_T assembled by the last [`factorize`] call, as a
    /// dense ndof × ndof matrix in column-major order (dof 2i + c: component c of active
    /// node i). For tests (finite-difference checks of the tangent); O(ndof²) memory.
    #[doc(hidden)]
    pub fn iteration_matrix_dense(&self) -> Vec<f64> {
        let n = self.ndof();
        let mut a = vec![0.0; n * n];
        if self.values.len() != self.rowidx.len() || self.colptr.len() != n + 1 {
            return a;
        }
        for j in 0..n {
            for k in self.colptr[j]..self.colptr[j + 1] {
                a[j * n + self.rowidx[k]] = self.values[k];
            }
        }
        a
    }

    /// Solves M̂ x = b in place for the columns of `b` (ndof × k, column-major).
    pub fn solve_in_place(&self, b: &mut [f64], ncols: usize) {
        let n = self.ndof();
        if n == 0 || ncols == 0 {
            return;
        }
        if let Some(band) = &self.banded {
            for col in b.chunks_mut(n).take(ncols) {
                band.solve_in_place(col);
            }
            return;
        }
        let m = MatMut::from_column_major_slice_mut(b, n, ncols);
        self.factor.as_ref().expect("factorised").solve_in_place(m);
    }

    /// Grid → particle with the final iterate `v` (after [`residual`] at that `v`):
    /// velocities (FLIP/PIC blend), positions, displacement, volume (Eq. 4), stress, and the
    /// boundary markers.
    pub fn grid_to_particle(&self, body: &mut Body, v: &[Vec2], p: &StepParams, cell: f64) {
        let du = self.increment(v, p);
        let spin = self.spin_correction(body, p);
        let pts = &mut body.points;
        for q in 0..pts.len() {
            let st = &self.stencils[q];
            let mut vp = Vec2::zeros();
            let mut dvp = Vec2::zeros();
            let mut dx = Vec2::zeros();
            for k in 0..16 {
                let s = self.slots[q][k];
                if s != NO_SLOT {
                    let s = s as usize;
                    vp += st.w[k] * v[s];
                    dvp += st.w[k] * (v[s] - self.v_n[s]);
                    dx += st.w[k] * du[s];
                }
            }
            pts.velocity[q] = p.flip * (pts.velocity[q] + dvp) + (1.0 - p.flip) * vp;
            let dx = dx + spin.offset(&pts.position[q]);
            pts.position[q] += dx;
            pts.displacement[q] += dx;
            // F-bar: the projected J̄ (the volume change the stress saw), which keeps the
            // body's total volume Σ V J exactly and each point's volume in step with its
            // pressure. Both carry the spin correction's det(I + G + A)/det(I + G).
            pts.volume[q] *= match &self.fbar {
                None => (Mat2::identity() + self.grad_du[q] + spin.a).determinant(),
                Some(pr) => pr.jbar[q] * spin.volume_factor(&self.grad_du[q]),
            };
            pts.state[q] = self.trial[q];
        }
        // Boundary markers move with the grid displacement interpolated with the weights
        // the contacts use (renormalised over the nodes that carry mass), so a contact
        // closes exactly the gap its marker closes.
        for x in body.surface.iter_mut() {
            if let Some(w) = NodeWeights::at(self, x, cell) {
                *x += w.interpolate(&du) + spin.offset(x);
            }
        }
    }

    /// The body's rigid spin over the step and the correction that integrates it exactly
    /// (see [`SpinCorrection`]), for small kinematics only (finite kinematics measures the
    /// stretch of I + ∇Δu, so its material resists it): φ = Σ_q V_q ½(G_yx − G_xy)_q / Σ V_q,
    /// the volume average of the points' rotation increments G = ∇Δu (rad), about the
    /// points' centroid c = Σ V_q x_q / Σ V_q (m).
    fn spin_correction(&self, body: &Body, p: &StepParams) -> SpinCorrection {
        if p.kinematics != Kinematics::Small {
            return SpinCorrection::none();
        }
        let pts = &body.points;
        let (mut vol, mut phi, mut c) = (0.0, 0.0, Vec2::zeros());
        for (q, g) in self.grad_du.iter().enumerate().take(pts.len()) {
            let v = pts.volume[q];
            vol += v;
            phi += v * 0.5 * (g[(1, 0)] - g[(0, 1)]);
            c += v * pts.position[q];
        }
        if !(vol > 0.0) {
            return SpinCorrection::none();
        }
        SpinCorrection::new(phi / vol, c / vol)
    }
}

/// Exact integration of a body's rigid spin over a step.
///
/// The position update x ← x + Δu moves points along straight lines. For a body turning
/// by φ in the step (Δu = φ k × (x − c)) that is the map I + φJ (J the 90° rotation), a
/// rotation combined with a uniform stretch by √(1 + φ²): the body would grow by the area
/// fraction φ² per step, and with it its volume V ← det(I + ∇Δu)V (Eq. 4), without any
/// stress to resist it. The correction replaces the linearised rotation by the rotation
/// R(φ): every point and boundary marker is moved by A (x − c) more, A = R(φ) − I − φJ,
/// and the volume ratio is det(I + ∇Δu + A). A rigid turn then keeps every volume; a
/// deformation without spin (φ = 0) is unchanged; A = O(φ²), so the strain increment
/// sym ∇Δu that the material sees is left as it is.
#[derive(Clone, Copy, Debug)]
struct SpinCorrection {
    /// A = R(φ) − I − φJ (-).
    a: Mat2,
    /// The centre c (m).
    center: Vec2,
}

impl SpinCorrection {
    fn none() -> Self {
        SpinCorrection {
            a: Mat2::zeros(),
            center: Vec2::zeros(),
        }
    }

    /// The correction of a spin by `phi` (rad) about `center` (m).
    fn new(phi: f64, center: Vec2) -> Self {
        let (s, c) = phi.sin_cos();
        SpinCorrection {
            a: Mat2::new(c - 1.0, phi - s, s - phi, c - 1.0),
            center,
        }
    }

    /// The extra displacement A (x − c) of the point `x` (m).
    fn offset(&self, x: &Vec2) -> Vec2 {
        self.a * (x - self.center)
    }

    /// det(I + G + A)/det(I + G) for a point gradient G = ∇Δu (-).
    fn volume_factor(&self, g: &Mat2) -> f64 {
        let base = (Mat2::identity() + g).determinant();
        if base > 0.0 {
            (Mat2::identity() + g + self.a).determinant() / base
        } else {
            1.0
        }
    }
}

/// Finite-kinematics stress update of one point for the step's displacement gradient
/// G = ∇Δu: the start state rotated by the rotation R of F = I + G, then the material
/// update with the Hencky increment ln V. With the projection, `jbar` = J̄ adds
/// ½ ln(J̄/J) I₂ to it (F̄ = (J̄/J)^{1/2} F) and `dp` shifts the start pressure (see
/// `residual_fbar`). Returns the material tangent ∂σ/∂(ln V). A J or J̄ ≤ 0 gives NaN,
/// which the step's guards catch (retry).
fn finite_update(
    material: &Material,
    old: &MaterialState,
    gd: &Mat2,
    jbar: Option<f64>,
    dp: f64,
    new: &mut MaterialState,
) -> Mat3 {
    let fm = Mat2::identity() + gd;
    let mut start = old.rotated(&polar_rotation(&fm));
    let mut de = hencky_increment(&fm);
    if let Some(jb) = jbar {
        let shift = 0.5 * (jb / fm.determinant()).ln();
        de.xx += shift;
        de.yy += shift;
    }
    start.stress.xx += dp;
    start.stress.yy += dp;
    start.stress.zz += dp;
    material.update(&start, &de, new)
}

/// Step of the forward differences of [`finite_tangent_correction`] in ∇Δu (-): the
/// truncation error is ~1e-7 of the tangent, the round-off ~1e-16 |σ| / 1e-7, far below.
const FINITE_TANGENT_STEP: f64 = 1e-7;

/// Voigt index (xx, yy, xy) of the stress component σ_ab, a, b ∈ {0, 1}.
fn voigt(a: usize, b: usize) -> usize {
    if a == b {
        a
    } else {
        2
    }
}

fn sym_component(s: &Sym, v: usize) -> f64 {
    [s.xx, s.yy, s.xy][v]
}

/// What the finite-kinematics tangent adds to D acting on sym ∇Δu: with A the exact
/// A[(a,b),(c,d)] = ∂σ_ab/∂G_cd of [`finite_update`] (by forward differences, four
/// extra updates of the point), the symmetric part of A minus D's own part
/// D[v(ab)][v(cd)], indexed 2a + b, 2c + d. A contains the derivatives of the
/// start-state rotation and of the logarithm, which D alone drops. Only the symmetric
/// part is kept: the iteration matrix must stay symmetric for its Cholesky factorisation
/// and the Delassus operator. The skew rest (the rotated pre-stress, ~|σ|/E of K, and
/// the step's rotation in the derivative of ln V) is left to the Newton iterations, and
/// it is what keeps their convergence linear: on the yielding disc of
/// tests/anti_locking.rs 6.5 iterations per step instead of 7 without the correction
/// (1.7 with small kinematics, whose tangent is exact).
fn finite_tangent_correction(
    material: &Material,
    old: &MaterialState,
    gd: &Mat2,
    sigma: &Sym,
    d: &Mat3,
) -> [f64; 16] {
    let mut a = [[0.0f64; 4]; 4];
    let mut tmp = MaterialState::default();
    for k in 0..4 {
        let mut g = *gd;
        g[(k / 2, k % 2)] += FINITE_TANGENT_STEP;
        finite_update(material, old, &g, None, 0.0, &mut tmp);
        for (row, ar) in a.iter_mut().enumerate() {
            let v = voigt(row / 2, row % 2);
            ar[k] = (sym_component(&tmp.stress, v) - sym_component(sigma, v)) / FINITE_TANGENT_STEP;
        }
    }
    let mut c = [0.0f64; 16];
    for r in 0..4 {
        for k in 0..4 {
            let own = d[(voigt(r / 2, r % 2), voigt(k / 2, k % 2))];
            c[4 * r + k] = 0.5 * (a[r][k] + a[k][r]) - own;
        }
    }
    c
}
