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

/// The stiffness of one 4×4 stencil: entry `[l][k]` couples row node I = k with column
/// node J = l of the stencil (N·s/m per m/s, once scaled by θ²h²V), by component pair.
#[derive(Clone, Copy)]
struct StencilBlock {
    xx: [[f64; 16]; 16],
    xy: [[f64; 16]; 16],
    yx: [[f64; 16]; 16],
    yy: [[f64; 16]; 16],
}

impl Default for StencilBlock {
    fn default() -> Self {
        StencilBlock {
            xx: [[0.0; 16]; 16],
            xy: [[0.0; 16]; 16],
            yx: [[0.0; 16]; 16],
            yy: [[0.0; 16]; 16],
        }
    }
}

/// [`BodySolver::add_point_stiffnesses`] as a `pulp` operation.
struct PointStiffnesses<'a> {
    solver: &'a mut BodySolver,
    body: &'a Body,
    c: f64,
}

impl pulp::WithSimd for PointStiffnesses<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        self.solver.add_point_stiffnesses_impl(self.body, self.c)
    }
}

/// Bodies whose matrix half-bandwidth is at most this use the banded factorisation, the
/// others faer's sparse Cholesky (fill-reducing ordering pays off for large bodies: a
/// disc of about 60 cells across has b ≈ 390; docs/decisions.md).
const BANDED_MAX_BANDWIDTH: usize = 400;

impl BodySolver {
    /// The coupling pattern of the active nodes within `reach` nodes: the rank table, the
    /// half-bandwidth and, for bodies too wide for the band, the sparse (CSC) pattern.
    fn build_pattern(&mut self, reach: i64) {
        let n = self.nodes.len();
        let w = (2 * reach + 1) as usize;
        self.rank.clear();
        self.rank.resize(n * w * w, -1);
        let mut max_offset = 0usize;
        for j in 0..n {
            let nj = self.nodes[j];
            let mut count = 0i16;
            for dy in -reach..=reach {
                for dx in -reach..=reach {
                    if let Some(s) = self.slot([nj[0] + dx, nj[1] + dy]) {
                        self.rank[j * w * w + ((dy + reach) * w as i64 + dx + reach) as usize] =
                            count;
                        count += 1;
                        max_offset = max_offset.max(s.saturating_sub(j));
                    }
                }
            }
        }
        // Largest row − column: dof 2s + 1 of a node against dof 2j of one s − j below.
        self.bandwidth = if n == 0 { 0 } else { 2 * max_offset + 1 };
        self.symbolic_mat = None;
        self.symbolic = None;
        self.factor = None;
        if self.bandwidth > self.banded_limit.unwrap_or(BANDED_MAX_BANDWIDTH) {
            self.banded = None;
            let (mut colptr, mut rowidx) = (vec![0usize], Vec::new());
            for j in 0..n {
                let nj = self.nodes[j];
                let start = rowidx.len();
                for dy in -reach..=reach {
                    for dx in -reach..=reach {
                        if let Some(s) = self.slot([nj[0] + dx, nj[1] + dy]) {
                            rowidx.push(2 * s);
                            rowidx.push(2 * s + 1);
                        }
                    }
                }
                colptr.push(rowidx.len());
                rowidx.extend_from_within(start..);
                colptr.push(rowidx.len());
            }
            let ndof = 2 * n;
            self.symbolic_mat = Some(SymbolicSparseColMat::new_checked(
                ndof, ndof, colptr, None, rowidx,
            ));
        }
        self.pattern_nodes = self.nodes.clone();
        self.pattern_reach = reach;
    }

    /// Whether the iteration matrix is assembled into the band (and factorised by the
    /// banded Cholesky) rather than into the sparse pattern.
    fn is_banded(&self) -> bool {
        self.symbolic_mat.is_none()
    }

    /// Adds the 2×2 block (K_xx, K_yx, K_xy, K_yy) coupling row node `si` with column
    /// node `sj` (slots), `off` the neighbour offset of `si` in `sj`'s rank table row.
    /// The band keeps the lower triangle only: every assembly loop visits both (I, J) and
    /// (J, I), so the upper entries are their transposes.
    #[inline(always)]
    pub(super) fn add_block(&mut self, si: usize, sj: usize, off: usize, k: [f64; 4]) {
        if let Some(band) = self.banded.as_mut() {
            if si > sj {
                band.add(2 * si, 2 * sj, k[0]);
                band.add(2 * si + 1, 2 * sj, k[1]);
                band.add(2 * si, 2 * sj + 1, k[2]);
                band.add(2 * si + 1, 2 * sj + 1, k[3]);
            } else if si == sj {
                band.add(2 * si, 2 * sj, k[0]);
                band.add(2 * si + 1, 2 * sj, k[1]);
                band.add(2 * si + 1, 2 * sj + 1, k[3]);
            }
            return;
        }
        let w2 = ((2 * self.pattern_reach + 1) * (2 * self.pattern_reach + 1)) as usize;
        let r = self.rank[sj * w2 + off] as usize;
        let sym = self.symbolic_mat.as_ref().expect("sparse pattern");
        let (c0, c1) = (
            sym.col_ptr()[2 * sj] + 2 * r,
            sym.col_ptr()[2 * sj + 1] + 2 * r,
        );
        self.values[c0] += k[0];
        self.values[c0 + 1] += k[1];
        self.values[c1] += k[2];
        self.values[c1 + 1] += k[3];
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
        if self.rank.is_empty() || self.pattern_nodes != self.nodes || self.pattern_reach != reach {
            self.build_pattern(reach);
        }
        let ndof = self.ndof();
        if self.is_banded() {
            // The band is reused from step to step (zeroed), the sparse values dropped.
            self.values = Vec::new();
            match self.banded.as_mut() {
                Some(b) if b.size() == ndof && b.bandwidth() == self.bandwidth => b.clear(),
                _ => self.banded = Some(BandedCholesky::zeros(ndof, self.bandwidth)),
            }
        } else {
            let nnz = self.symbolic_mat.as_ref().map_or(0, |m| m.row_idx().len());
            self.values.clear();
            self.values.resize(nnz, 0.0);
        }
        let c = p.theta * p.theta * p.dt * p.dt;
        let w = (2 * reach + 1) as usize;
        let center = (reach as usize) * (w + 1); // offset (0, 0)
        for i in 0..self.mass.len() {
            let m = self.mass[i];
            self.add_block(i, i, center, [m, 0.0, 0.0, m]);
        }
        if !self.ghost_lines.is_empty() {
            self.assemble_ghost(c, reach);
        }
        if self.fbar.is_some() {
            self.assemble_fbar(body, c);
            return;
        }
        self.add_point_stiffnesses(body, c);
    }

    /// Adds every point's stiffness θ²h²V_q B_Iᵀ D B_J. Points whose stencils cover the same
    /// 4×4 nodes are summed into one dense 16 × 16 block of 2×2 entries, which is then
    /// added to the sparse values once: the scatter is done per occupied cell, not per
    /// point. Compiled for the CPU's widest SIMD (elementwise, so with the same rounding
    /// on every CPU).
    fn add_point_stiffnesses(&mut self, body: &Body, c: f64) {
        pulp::Arch::new().dispatch(PointStiffnesses {
            solver: self,
            body,
            c,
        })
    }

    #[inline(always)]
    fn add_point_stiffnesses_impl(&mut self, body: &Body, c: f64) {
        if self.is_banded() {
            self.add_point_stiffnesses_in::<true>(body, c)
        } else {
            self.add_point_stiffnesses_in::<false>(body, c)
        }
    }

    /// [`add_point_stiffnesses`] with `LOWER`: only the stencil pairs (row node k, column
    /// node l) with k ≥ l are computed and scattered, the band's lower triangle. Active
    /// slots are numbered row by row like the stencil's nodes, so k ≥ l is slot(k) ≥
    /// slot(l); the entries computed are the same, in the same order, as with both halves.
    #[inline(always)]
    fn add_point_stiffnesses_in<const LOWER: bool>(&mut self, body: &Body, c: f64) {
        let n = body.points.len();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_unstable_by_key(|&q| {
            let b = self.stencils[q].base;
            (b[1], b[0])
        });
        let mut i = 0;
        while i < n {
            let base = self.stencils[order[i]].base;
            let mut kb = StencilBlock::default();
            let mut j = i;
            while j < n && self.stencils[order[j]].base == base {
                let q = order[j];
                self.point_stiffness::<LOWER>(q, c * body.points.volume[q], &mut kb);
                j += 1;
            }
            self.scatter_stencil_block::<LOWER>(order[i], &kb);
            i = j;
        }
    }

    /// Adds point `q`'s stiffness B_Iᵀ D B_J over its 4×4 stencil nodes, scaled by
    /// `scale` = θ²h² V_q (s² m²/m), with the finite-kinematics correction when there
    /// is one, to the stencil block `kb` (every stencil node, active or not: only the
    /// active ones are scattered); with `LOWER`, only the row nodes from k = l rounded
    /// down to a multiple of 4 (whole vectors; the pairs k < l are not scattered).
    #[inline(always)]
    fn point_stiffness<const LOWER: bool>(&self, q: usize, scale: f64, kb: &mut StencilBlock) {
        let st = &self.stencils[q];
        let d = self.tangents[q] * scale;
        let gx: [f64; 16] = std::array::from_fn(|k| st.g(k).x);
        let gy: [f64; 16] = std::array::from_fn(|k| st.g(k).y);
        // D·B_J for each stencil node J (3×2), B_J = [[gx,0],[0,gy],[gy,gx]].
        for l in 0..16 {
            let e: [f64; 6] = std::array::from_fn(|i| {
                let r = i / 2;
                if i % 2 == 0 {
                    d[(r, 0)] * gx[l] + d[(r, 2)] * gy[l]
                } else {
                    d[(r, 1)] * gy[l] + d[(r, 2)] * gx[l]
                }
            });
            // K_IJ = B_Iᵀ (D B_J): rows (x, y) of node I = k, columns (x, y) of node J = l.
            for k in if LOWER { l & !3 } else { 0 }..16 {
                kb.xx[l][k] += gx[k] * e[0] + gy[k] * e[4];
                kb.xy[l][k] += gx[k] * e[1] + gy[k] * e[5];
                kb.yx[l][k] += gy[k] * e[2] + gx[k] * e[4];
                kb.yy[l][k] += gy[k] * e[3] + gx[k] * e[5];
            }
        }
        // Finite kinematics: C·g_J, cg[2a + b][c] = Σ_d C[(a,b),(c,d)] g_J,d, with C the
        // point's `finite_tangent_correction`; K_IJ[a][c] += Σ_b g_I,b cg[(a,b)][c].
        if let Some(cq) = self.finite_correction.get(q) {
            for l in 0..16 {
                let cg: [[f64; 2]; 4] = std::array::from_fn(|r| {
                    std::array::from_fn(|cc| {
                        scale * (cq[4 * r + 2 * cc] * gx[l] + cq[4 * r + 2 * cc + 1] * gy[l])
                    })
                });
                for k in if LOWER { l & !3 } else { 0 }..16 {
                    kb.xx[l][k] += gx[k] * cg[0][0] + gy[k] * cg[1][0];
                    kb.xy[l][k] += gx[k] * cg[0][1] + gy[k] * cg[1][1];
                    kb.yx[l][k] += gx[k] * cg[2][0] + gy[k] * cg[3][0];
                    kb.yy[l][k] += gx[k] * cg[2][1] + gy[k] * cg[3][1];
                }
            }
        }
    }

    /// Adds the stencil block `kb` (see [`point_stiffness`]) of point `q`'s 4×4 nodes to
    /// the sparse values (column node J = l, row node I = k).
    #[inline(always)]
    fn scatter_stencil_block<const LOWER: bool>(&mut self, q: usize, kb: &StencilBlock) {
        let sl = self.slots[q];
        for (l, sj) in active(&sl) {
            let (lx, ly) = ((l % 4) as i64, (l / 4) as i64);
            for (k, si) in active(&sl) {
                if LOWER && k < l {
                    continue;
                }
                debug_assert!(!LOWER || si >= sj, "slots follow the stencil's node order");
                let off = ((k / 4) as i64 - ly + 3) * 7 + ((k % 4) as i64 - lx + 3);
                let e = [kb.xx[l][k], kb.yx[l][k], kb.xy[l][k], kb.yy[l][k]];
                self.add_block(si, sj, off as usize, e);
            }
        }
    }

    /// The factorisation half of [`factorize`], of the matrix that
    /// [`assemble_iteration_matrix`] left (`body` and `step` only name a failure).
    #[doc(hidden)]
    pub fn factorize_assembled(&mut self, body: usize, step: u64) -> Result<()> {
        let ndof = self.ndof();
        if let Some(band) = self.banded.as_mut() {
            return band.factorize().map_err(|i| Error::Factorization {
                step,
                body,
                message: format!(
                    "iteration matrix M + θ²h²K is not positive definite (pivot {i} of {ndof}, node {:?})",
                    self.nodes[i / 2]
                ),
            });
        }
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

    /// The iteration matrix M̂ = M + θ²h²K_T left by the last
    /// [`assemble_iteration_matrix`] call (before it is factorised: the band is factorised
    /// in place), as a dense ndof × ndof matrix in column-major order (dof 2i + c:
    /// component c of active node i). For tests (finite-difference checks of the
    /// tangent); O(ndof²) memory.
    #[doc(hidden)]
    pub fn iteration_matrix_dense(&self) -> Vec<f64> {
        let n = self.ndof();
        let mut a = vec![0.0; n * n];
        if let Some(band) = &self.banded {
            for j in 0..n {
                for i in j..n.min(j + band.bandwidth() + 1) {
                    let v = band.get(i, j);
                    a[j * n + i] = v;
                    a[i * n + j] = v;
                }
            }
            return a;
        }
        let Some(sym) = &self.symbolic_mat else {
            return a;
        };
        if self.values.len() != sym.row_idx().len() {
            return a;
        }
        for j in 0..n {
            for k in sym.col_ptr()[j]..sym.col_ptr()[j + 1] {
                a[j * n + sym.row_idx()[k]] = self.values[k];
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
            band.forward_columns(&mut z, &starts);
            // The products at the CPU's widest SIMD (`dot`'s sums are the same at any).
            pulp::Arch::new().dispatch(Gram {
                z: &z,
                starts: &starts,
                w: &mut w,
                n,
                m,
            });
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

/// W = ZᵀZ for the m columns of Z (n × m, column-major), column c zero before `starts[c]`,
/// as a `pulp` operation (compiled once per instruction set with the products inlined).
struct Gram<'a> {
    z: &'a [f64],
    starts: &'a [usize],
    w: &'a mut [f64],
    n: usize,
    m: usize,
}

impl pulp::WithSimd for Gram<'_> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) {
        let Gram { z, starts, w, n, m } = self;
        for c in 0..m {
            for a in c..m {
                let s = starts[a].max(starts[c]);
                let v = dot(&z[a * n + s..(a + 1) * n], &z[c * n + s..(c + 1) * n]);
                w[c * m + a] = v;
                w[a * m + c] = v;
            }
        }
    }
}
