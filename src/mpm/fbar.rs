//! The projected volumetric strain (B-bar for small kinematics, F-bar for finite
//! kinematics; [`Volumetric::FBar`](crate::material::Volumetric::FBar)), the cell-averaged
//! J̄ of Coombs et al. 2018.

use super::residual::finite_update;
use super::stencil::{active, stress_force};
use super::{BodySolver, Kinematics, StepParams, NO_SLOT};
use crate::body::Body;
use crate::material::{Material, MaterialState};
use crate::math::{Mat2, Sym, Vec2};

/// The points' volume change projected onto piecewise functions N̂ (see
/// [`Volumetric::FBar`]): for a point field a_q, â_I = Σ_q N̂_I(x_q) V_q a_q / W_I with
/// W_I = Σ_q N̂_I(x_q) V_q, and back at a point ā_p = Σ_I N̂_I(x_p) â_I (a lumped L2
/// projection). Σ_p V_p ā_p = Σ_q V_q a_q (partition of unity of N̂), so the body's
/// volume change is kept exactly. The functions are the cell indicators (the
/// cell-averaged J̄ of Coombs et al. 2018, [`PER_POINT`] = 1); the code is written for
/// any local basis with [`PER_POINT`] functions per point, β blocks of side [`BETA`] and
/// B̄ blocks of side [`BBAR`].
#[derive(Default)]
pub(super) struct Projection {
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
    pub(super) jbar: Vec<f64>,
    /// Per point: projected θ (small kinematics) or J (finite) at the last evaluation.
    mean: Vec<f64>,
    /// Per point: projected minus own mean stress tr σⁿ/3 at the start of the step (Pa),
    /// added to the start state's isotropic part (see `residual_fbar`).
    pub(super) pressure_shift: Vec<f64>,
    /// Scratch per function.
    acc_a: Vec<f64>,
    acc_b: Vec<f64>,
}

impl Projection {
    /// Projects the point field `a` (into `out`) through the nodes, using `acc` as scratch.
    pub(super) fn smooth(&self, a: &[f64], vol: &[f64], acc: &mut Vec<f64>, out: &mut Vec<f64>) {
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
/// al. 2018). A point touches one function, its own cell's; the basis keeps the matrix
/// pattern of the standard strain (the bases compared are in docs/decisions.md).
const PER_POINT: usize = 1;

/// Side of a projection function's β block: the B-spline nodes its points touch (all
/// points of a cell share their 4×4 stencil, from the cell's node − 1).
const BETA: usize = 4;

/// Side of a point's B̄ block: its cell's β block, i.e. its own stencil.
const BBAR: usize = 4;

/// Node reach of the matrix pattern with the projection (largest offset in a B̄ block):
/// that of the standard pattern.
pub(super) const FBAR_REACH: i64 = BBAR as i64 - 1;

impl BodySolver {
    /// The projection nodes and weights of the body's points (see [`Projection`]).
    pub(super) fn projection(&self, body: &Body, mut pr: Projection) -> Projection {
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
                pr.grad[ii][k] += wv * st.g(k);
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

    /// Each point's ∇Δu (kept in `grad_du`), and the field the projection averages, a
    /// (θ = tr ∇Δu for small kinematics, J = det(I + ∇Δu) for finite), with J itself.
    fn volume_changes(
        &mut self,
        np: usize,
        du: &[Vec2],
        kinematics: Kinematics,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut a = Vec::with_capacity(np);
        let mut j = Vec::with_capacity(np);
        for q in 0..np {
            let gd = self.point_gradient(q, du);
            self.grad_du[q] = gd;
            let jq = (Mat2::identity() + gd).determinant();
            j.push(jq);
            a.push(match kinematics {
                Kinematics::Small => gd.trace(),
                Kinematics::Finite => jq,
            });
        }
        (a, j)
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
    pub(super) fn residual_fbar(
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
        let (a, j) = self.volume_changes(np, &du, p.kinematics);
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
        let (mut f, sm) = self.stress_forces(body, material, p, &pr, &a, &mean);
        let mut proj = std::mem::take(&mut pr.acc_b);
        pr.smooth(&sm, &pts.volume, &mut acc, &mut proj);
        for q in 0..np {
            let st = &self.stencils[q];
            let c = pts.volume[q] * proj[q];
            for (k, s) in active(&self.slots[q]) {
                f[s] -= c * st.g(k);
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

    /// Each point's trial state from its projected strain increment (Δε̄ of B-bar, or the
    /// F-bar update with J̄ = `mean`; `a` the points' own θ or J) with the start state's
    /// pressure projected too, its tangent, and the internal force without the projected
    /// mean stress, −Σ_q V_q [B_qᵀσ_q − s_q b_q] (N/m); returns that force per node and
    /// each point's s_q = ½(σxx + σyy) (Pa).
    fn stress_forces(
        &mut self,
        body: &Body,
        material: &Material,
        p: &StepParams,
        pr: &Projection,
        a: &[f64],
        mean: &[f64],
    ) -> (Vec<Vec2>, Vec<f64>) {
        let pts = &body.points;
        let n = self.nodes.len();
        let mut f = vec![Vec2::zeros(); n];
        let np = pts.len();
        let mut sm = Vec::with_capacity(np);
        for q in 0..np {
            let st = &self.stencils[q];
            let gd = self.grad_du[q];
            let old = pts.state[q];
            // The start state's pressure is its projection too: the pressure is then
            // the projection of the total volume change, not a sum of projected
            // increments (Coombs et al. average the total J). Only tr σ changes (J2
            // flow ignores it), the shift does not depend on Δu (the tangent is
            // unchanged), and the force at n is unchanged (the projection of the
            // in-plane mean is the same).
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
            for (k, s) in active(&self.slots[q]) {
                let g = st.g(k);
                f[s] -= vol * (stress_force(&sig, &g) - s_own * g);
            }
        }
        (f, sm)
    }

    /// Stiffness part c·Σ V B̄ᵀ D B̄ with the projected volumetric row (see
    /// [`residual_fbar`](Self::residual_fbar)), B̄ over the BBAR × BBAR nodes of the
    /// point's block (for cells: its own stencil), b̄_p = Σ_I N̂_I(x_p) β_I. For node J with e = ½(b̄_J − ∇N_J) the
    /// columns (x, y) of B̄_J are ([gx + ex, ex, gy], [ey, gy + ey, gx]). With the
    /// material's consistent D this is the exact Jacobian for small kinematics (Δε̄ is
    /// linear in Δu); for finite kinematics it drops the derivatives of the rotation and
    /// the logarithm (the standard path adds their symmetric part, see
    /// [`finite_tangent_correction`]).
    pub(super) fn assemble_fbar(&mut self, body: &Body, c: f64) {
        let Some(pr) = self.fbar.take() else {
            return;
        };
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
                gown[idx] = st.g(k);
                e[idx] -= st.g(k);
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
                    // K_IJ = B̄_Iᵀ (D B̄_J).
                    let kij = [
                        dot(&bb[k][0], &db[l][0]),
                        dot(&bb[k][1], &db[l][0]),
                        dot(&bb[k][0], &db[l][1]),
                        dot(&bb[k][1], &db[l][1]),
                    ];
                    self.add_block(sl[k] as usize, sj, off as usize, kij);
                }
            }
        }
        self.fbar = Some(pr);
    }
}
