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
use crate::material::{Material, MaterialState};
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
}

const NO_SLOT: u32 = u32::MAX;

/// Nodes lighter than this fraction of a body's heaviest node count less in the
/// interpolation of its boundary markers and contacts: a node's spline weight is scaled by
/// min(1, m_I / (fraction · max m)) (-).
///
/// Why: the outermost nodes of a body carry ~10⁻³ of a full node's mass, and a contact
/// impulse spread onto them gave them tens of m/s in one step (M̂ is nearly empty there),
/// which kicked the outer material points and threw boundary markers interpolated from
/// them hundreds of cells away (a 100-disc compaction at 6 cells per diameter, step 179).
/// The scaling is continuous in the nodal mass: a hard cut-off made the weights jump when
/// a node crossed it, and a disc pressed on a wall chattered (wall forces off by 26%).
/// Nodes above 1% are those within about 1.5 cells of the outer points; the markers, a
/// quarter cell outside those points, lose under 0.5% of their spline weight.
pub const BOUNDARY_NODE_MASS_FRACTION: f64 = 1e-2;

/// Interpolation weights of a boundary point on one body's nodes: the cubic B-spline
/// weights of the point's 4×4 stencil on the nodes where the body has mass, scaled down on
/// light nodes (see [`BOUNDARY_NODE_MASS_FRACTION`]), divided by their sum.
/// The boundary markers move with these weights and contact impulses act through them.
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
                    let w = st.w[k] * (solver.mass[s] / solver.boundary_mass_floor).min(1.0);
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
    /// Nodal mass below which boundary markers and contacts weigh a node less (kg/m),
    /// see [`BOUNDARY_NODE_MASS_FRACTION`].
    pub boundary_mass_floor: f64,
    /// Internal force at the start of the step (N/m).
    f_n: Vec<Vec2>,
    /// External (body) force (N/m).
    f_ext: Vec<Vec2>,
    stencils: Vec<Stencil>,
    slots: Vec<[u32; 16]>,
    /// Trial material state at the current iterate.
    pub trial: Vec<MaterialState>,
    tangents: Vec<Mat3>,
    grad_du: Vec<Mat2>,
    // Iteration matrix in CSC (full symmetric pattern; only the lower side is read).
    colptr: Vec<usize>,
    rowidx: Vec<usize>,
    values: Vec<f64>,
    rank: Vec<[i16; 49]>,
    pattern_nodes: Vec<[i64; 2]>,
    symbolic_mat: Option<SymbolicSparseColMat<usize>>,
    symbolic: Option<SymbolicLlt<usize>>,
    factor: Option<Llt<usize, f64>>,
    /// Half-bandwidth of the pattern in dof (max row − column).
    bandwidth: usize,
    banded: Option<BandedCholesky>,
}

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

    /// Particle → grid: nodal mass, velocity vⁿ, internal force at n, body force.
    pub fn particle_to_grid(&mut self, body: &Body, cell: f64, gravity: Vec2) {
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
        self.boundary_mass_floor =
            BOUNDARY_NODE_MASS_FRACTION * self.mass.iter().cloned().fold(0.0, f64::max);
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
    }

    /// Nodal displacement increment Δu = h(θ v + (1 − θ) vⁿ) (m).
    pub fn increment(&self, v: &[Vec2], p: &StepParams) -> Vec<Vec2> {
        v.iter()
            .zip(&self.v_n)
            .map(|(v, vn)| p.dt * (p.theta * v + (1.0 - p.theta) * vn))
            .collect()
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
        let du = self.increment(v, p);
        let pts = &body.points;
        let np = pts.len();
        self.trial.resize(np, MaterialState::default());
        self.tangents.resize(np, Mat3::zeros());
        self.grad_du.resize(np, Mat2::zeros());
        let n = self.nodes.len();
        let mut f = vec![Vec2::zeros(); n];
        for q in 0..np {
            let st = &self.stencils[q];
            let mut gd = Mat2::zeros();
            for k in 0..16 {
                let s = self.slots[q][k];
                if s != NO_SLOT {
                    gd += du[s as usize] * st.g[k].transpose();
                }
            }
            self.grad_du[q] = gd;
            let old = pts.state[q];
            let (start, de) = match p.kinematics {
                Kinematics::Small => (old, Sym::sym_of(&gd)),
                Kinematics::Finite => {
                    let fm = Mat2::identity() + gd;
                    let r = polar_rotation(&fm);
                    let rotated = MaterialState {
                        stress: old.stress.rotated(&r),
                        plastic_strain: old.plastic_strain.rotated(&r),
                        eq_plastic_strain: old.eq_plastic_strain,
                    };
                    (rotated, hencky_increment(&fm))
                }
            };
            let mut new = MaterialState::default();
            self.tangents[q] = material.update(&start, &de, &mut new);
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
        let mut r = vec![0.0; 2 * n];
        for i in 0..n {
            let ri = self.mass[i] * (v[i] - self.v_n[i])
                - p.dt * (p.theta * f[i] + (1.0 - p.theta) * self.f_n[i] + self.f_ext[i]);
            r[2 * i] = ri.x;
            r[2 * i + 1] = ri.y;
        }
        r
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

    fn build_pattern(&mut self) {
        let n = self.nodes.len();
        self.rank.clear();
        self.rank.resize(n, [-1; 49]);
        self.colptr.clear();
        self.rowidx.clear();
        self.colptr.push(0);
        let mut nb = Vec::with_capacity(49);
        for j in 0..n {
            nb.clear();
            let nj = self.nodes[j];
            for dy in -3..=3i64 {
                for dx in -3..=3i64 {
                    if let Some(s) = self.slot([nj[0] + dx, nj[1] + dy]) {
                        self.rank[j][((dy + 3) * 7 + dx + 3) as usize] = nb.len() as i16;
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
        if self.symbolic_mat.is_none() || self.pattern_nodes != self.nodes {
            self.build_pattern();
        }
        self.values.clear();
        self.values.resize(self.rowidx.len(), 0.0);
        let c = p.theta * p.theta * p.dt * p.dt;
        for (i, m) in self.mass.iter().enumerate() {
            let center = 24; // offset (0, 0)
            let r = self.rank[i][center] as usize;
            self.values[self.colptr[2 * i] + 2 * r] += m;
            self.values[self.colptr[2 * i + 1] + 2 * r + 1] += m;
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
                    let r = self.rank[sj][off as usize] as usize;
                    // K_IJ = B_Iᵀ (D B_J): rows (x, y) of node I, columns (x, y) of node J.
                    let e = &db[l];
                    let kxx = g.x * e[0] + g.y * e[4];
                    let kxy = g.x * e[1] + g.y * e[5];
                    let kyx = g.y * e[2] + g.x * e[4];
                    let kyy = g.y * e[3] + g.x * e[5];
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
            pts.position[q] += dx;
            pts.displacement[q] += dx;
            pts.volume[q] *= (Mat2::identity() + self.grad_du[q]).determinant();
            pts.state[q] = self.trial[q];
        }
        // Boundary markers move with the grid displacement interpolated with the weights
        // the contacts use (renormalised over the nodes that carry mass), so a contact
        // closes exactly the gap its marker closes.
        for x in body.surface.iter_mut() {
            if let Some(w) = NodeWeights::at(self, x, cell) {
                *x += w.interpolate(&du);
            }
        }
    }
}
