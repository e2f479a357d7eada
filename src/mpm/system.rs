//! Assembly of the iteration matrix M̂ = M + θ²h²K_T, its factorisation (banded Cholesky
//! for narrow bodies, faer's sparse Cholesky otherwise) and its solves.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, SymbolicLlt};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{MatMut, Side};

use super::fbar::FBAR_REACH;
use super::stencil::active;
use super::{BodySolver, StepParams};
use crate::body::Body;
use crate::error::{Error, Result};
use crate::math::banded::{dot, BandedCholesky};

/// Bodies whose matrix half-bandwidth is at most this use the banded factorisation, the
/// others faer's sparse Cholesky (fill-reducing ordering pays off for large bodies).
const BANDED_MAX_BANDWIDTH: usize = 160;

impl BodySolver {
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
            self.add_point_stiffness(q, c * body.points.volume[q]);
        }
    }

    /// Adds point `q`'s stiffness B_Iᵀ D B_J over its active stencil nodes, scaled by
    /// `scale` = θ²h² V_q (s² m²/m), with the finite-kinematics correction when there
    /// is one.
    fn add_point_stiffness(&mut self, q: usize, scale: f64) {
        let st = &self.stencils[q];
        let d = self.tangents[q] * scale;
        let sl = &self.slots[q];
        // D·B_J for each stencil node J (3×2), B_J = [[gx,0],[0,gy],[gy,gx]].
        let mut db = [[0.0f64; 6]; 16];
        for (l, _) in active(sl) {
            let g = st.g[l];
            for r in 0..3 {
                db[l][2 * r] = d[(r, 0)] * g.x + d[(r, 2)] * g.y;
                db[l][2 * r + 1] = d[(r, 1)] * g.y + d[(r, 2)] * g.x;
            }
        }
        // Finite kinematics: C·g_J, cg[l][2a + b][c] = Σ_d C[(a,b),(c,d)] g_J,d, with C
        // the point's `finite_tangent_correction`; K_IJ[a][c] += Σ_b g_I,b cg[(a,b)][c].
        let correction = self.finite_correction.get(q).map(|cq| {
            let mut cg = [[[0.0f64; 2]; 4]; 16];
            for (l, _) in active(sl) {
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
        for (l, sj) in active(sl) {
            let (lx, ly) = ((l % 4) as i64, (l / 4) as i64);
            for (k, _) in active(sl) {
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

    /// The compliance HᵀM̂⁻¹H (m/s per N·s/m) of the columns of H given sparsely as
    /// (dof, value) lists, as an ncols × ncols column-major matrix: the body's block of the
    /// Delassus operator (paper §2.3). With the banded factor M̂ = LLᵀ it is ZᵀZ with
    /// Z = L⁻¹H, one forward substitution per column from the column's first non-zero dof
    /// (exactly symmetric); with the sparse factor, Hᵀ(M̂⁻¹H) by full solves.
    pub fn compliance(&self, cols: &[Vec<(usize, f64)>]) -> Vec<f64> {
        let (n, m) = (self.ndof(), cols.len());
        let mut w = vec![0.0; m * m];
        if n == 0 || m == 0 {
            return w;
        }
        let mut z = vec![0.0; n * m];
        for (c, col) in cols.iter().enumerate() {
            for &(dof, v) in col {
                z[c * n + dof] += v;
            }
        }
        if let Some(band) = &self.banded {
            let starts: Vec<usize> = cols
                .iter()
                .map(|col| col.iter().map(|e| e.0).min().unwrap_or(n))
                .collect();
            for (c, zc) in z.chunks_mut(n).enumerate() {
                band.forward_in_place(zc, starts[c]);
            }
            for c in 0..m {
                for a in c..m {
                    let s = starts[a].max(starts[c]);
                    let v = dot(&z[a * n + s..(a + 1) * n], &z[c * n + s..(c + 1) * n]);
                    w[c * m + a] = v;
                    w[a * m + c] = v;
                }
            }
            return w;
        }
        self.solve_in_place(&mut z, m);
        for c in 0..m {
            let yc = &z[c * n..(c + 1) * n];
            for (a, col) in cols.iter().enumerate() {
                w[c * m + a] = col.iter().map(|&(dof, v)| v * yc[dof]).sum();
            }
        }
        w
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
}
