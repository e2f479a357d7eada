//! The material update at an iterate and the momentum residual R(v) of the θ-scheme.

use super::stencil::{active, stress_force};
use super::{BodySolver, Kinematics, StepParams};
use crate::body::Body;
use crate::material::{Material, MaterialState};
use crate::math::{hencky_increment, polar_rotation, Mat2, Mat3, Sym, Vec2};

/// Finite-kinematics stress update of one point for the step's displacement gradient
/// G = ∇Δu: the start state rotated by the rotation R of F = I + G, then the material
/// update with the Hencky increment ln V. With the projection, `jbar` = J̄ adds
/// ½ ln(J̄/J) I₂ to it (F̄ = (J̄/J)^{1/2} F) and `dp` shifts the start pressure (see
/// `residual_fbar`). Returns the material tangent ∂σ/∂(ln V). A J or J̄ ≤ 0 gives NaN,
/// which the step's guards catch (retry).
pub(super) fn finite_update(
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
/// the step's rotation in the derivative of ln V) is left to the Newton iterations,
/// whose convergence it keeps linear (figures in docs/decisions.md).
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

impl BodySolver {
    /// Nodal displacement increment Δu = h(θ v + (1 − θ) vⁿ) (m).
    pub fn increment(&self, v: &[Vec2], p: &StepParams) -> Vec<Vec2> {
        v.iter()
            .zip(&self.v_n)
            .map(|(v, vn)| p.dt * (p.theta * v + (1.0 - p.theta) * vn))
            .collect()
    }

    /// ∇Δu at point `q`: Σ_I Δu_I ⊗ ∇N_I(x_q) over its stencil.
    pub(super) fn point_gradient(&self, q: usize, du: &[Vec2]) -> Mat2 {
        let st = &self.stencils[q];
        let mut gd = Mat2::zeros();
        for (k, s) in active(&self.slots[q]) {
            gd += du[s] * st.g(k).transpose();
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
            self.build_ghost(body, material, p.ghost_penalty, p.ghost_hold, p.dt);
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
            for (k, s) in active(&self.slots[q]) {
                f[s] -= vol * stress_force(&sig, &st.g(k));
            }
        }
        if !self.ghost_lines.is_empty() {
            self.add_ghost_force(&du, &mut f);
        }
        self.momentum_residual(v, &f, p)
    }

    /// R(v) = M(v − vⁿ) − h[θ f + (1 − θ) fⁿ + f_ext], interleaved x, y.
    pub(super) fn momentum_residual(&self, v: &[Vec2], f: &[Vec2], p: &StepParams) -> Vec<f64> {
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
}
