//! Modified proportioning with reduced gradient projections (MPRGP; Dostál & Schöberl,
//! *Comput. Optim. Appl.* 30, 2005; Dostál, *Optimal Quadratic Programming Algorithms*,
//! Springer 2009, ch. 5 and 8) for the contact impulses, with the Tresca fixed point for
//! Coulomb friction (the friction bound μ r_n frozen, solved, updated; Dostál et al.,
//! TFETI for contact with Coulomb friction, 2012).
//!
//! Frictionless, the laws of a step (Signorini on the Delassus operator W, see
//! [`super::nlgs`]) are the optimality conditions of the convex quadratic programme
//!
//!   min ½ rᵀ W r + rᵀ (u_free + bias)  subject to  r_n ≥ 0,
//!
//! whose gradient W r + u_free + bias is the contacts' velocity (m/s). With friction and
//! the bound g = μ r̄_n frozen, |r_t| ≤ g adds box constraints on the tangents; at the
//! fixed point r̄_n = r_n the conditions are Coulomb's law (stick inside the box, slip
//! opposite u_t on its faces). MPRGP solves a box-constrained QP with a symmetric positive
//! (semi)definite matrix by conjugate gradients on the free set, expanded by projected
//! gradient steps of fixed length ᾱ ∈ (0, 2/‖A‖] and proportioned by steps along the
//! chopped gradient when the bound variables carry a larger part of the projected gradient
//! than the free ones. Its rate of convergence is bounded by the spectral condition
//! number of A (Dostál & Schöberl, Thm 3.1), where Gauss–Seidel's grows with the coupling
//! of the contacts through the bodies' compliance, which is long-range at long steps.
//!
//! The QP is solved in the symmetrically scaled variables x = D^{1/2} r, D = diag W, so
//! A = D^{-1/2} W D^{-1/2} has a unit diagonal (Jacobi scaling, which keeps bounds as
//! bounds). ‖A‖ is bounded by Gershgorin's row sums. The stopping rule is NLGS's, on the
//! exact Coulomb laws (not the frozen Tresca bound): max_k W_kk |F_k| at most
//! `tolerance` times the largest |u_free| or |bias|, with F the natural map of
//! [`super::nlgs`]. One MPRGP iteration costs one product with W, as one NLGS sweep costs
//! one pass over W's blocks, so the iteration counts of the two compare directly.

use super::problem::Problem;

/// Γ of the proportioning test ‖β‖² ≤ Γ² φ̃ᵀφ (-): Dostál's recommended 1.
const GAMMA: f64 = 1.0;

/// ᾱ‖A‖ of the expansion steps (-), below Dostál's bound 2.
const STEP: f64 = 1.9;

/// Tresca updates of the friction bound before the solve gives up (NLGS then goes on).
pub const MAX_OUTER: usize = 1000;

/// What an MPRGP solve did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MprgpOutcome {
    /// MPRGP iterations (products with W), over all Tresca updates.
    pub iterations: usize,
    /// Tresca updates of the friction bound (1 without friction).
    pub outer: usize,
    pub converged: bool,
    /// Relative residual of the exact laws at the returned iterate (-).
    pub residual: f64,
}

/// The scaled box QP of one Tresca iterate.
struct Scaled<'a> {
    p: &'a Problem,
    /// s_k = √W_kk.
    s: Vec<f64>,
    /// Lower and upper bounds of x.
    lo: Vec<f64>,
    hi: Vec<f64>,
    /// −(u_free + bias)/s (scaled right-hand side).
    b: Vec<f64>,
    /// ᾱ.
    alpha_bar: f64,
}

impl Scaled<'_> {
    /// y = A x.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let (sym, val) = self.p.w.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        y.iter_mut().for_each(|v| *v = 0.0);
        for (j, &xj) in x.iter().enumerate() {
            if xj != 0.0 {
                let xs = xj / self.s[j];
                for k in cp[j]..cp[j + 1] {
                    y[ri[k]] += val[k] * xs;
                }
            }
        }
        for (v, s) in y.iter_mut().zip(&self.s) {
            *v /= s;
        }
    }

    /// g = A x − b.
    fn gradient(&self, x: &[f64], g: &mut [f64]) {
        self.apply(x, g);
        for (gi, bi) in g.iter_mut().zip(&self.b) {
            *gi -= bi;
        }
    }

    fn project(&self, x: &mut [f64]) {
        for ((xi, l), h) in x.iter_mut().zip(&self.lo).zip(&self.hi) {
            *xi = xi.clamp(*l, *h);
        }
    }

    fn free(&self, x: &[f64], i: usize) -> bool {
        self.lo[i] < x[i] && x[i] < self.hi[i]
    }

    /// The free gradient φ (g on the free set) and the chopped gradient β (the part of g
    /// that points into the feasible set at a bound); returns (β·β, φ̃·φ) with φ̃ the
    /// reduced free gradient.
    fn split(&self, x: &[f64], g: &[f64], phi: &mut [f64], beta: &mut [f64]) -> (f64, f64) {
        let (mut bb, mut pp) = (0.0, 0.0);
        for i in 0..x.len() {
            phi[i] = 0.0;
            beta[i] = 0.0;
            if self.lo[i] == self.hi[i] {
                continue;
            }
            if self.free(x, i) {
                phi[i] = g[i];
                let reduced = if g[i] > 0.0 {
                    ((x[i] - self.lo[i]) / self.alpha_bar).min(g[i])
                } else {
                    ((x[i] - self.hi[i]) / self.alpha_bar).max(g[i])
                };
                pp += reduced * g[i];
            } else if x[i] <= self.lo[i] {
                beta[i] = g[i].min(0.0);
            } else {
                beta[i] = g[i].max(0.0);
            }
            bb += beta[i] * beta[i];
        }
        (bb, pp)
    }

    /// The largest α ≥ 0 with x − α p feasible.
    fn feasible_step(&self, x: &[f64], p: &[f64]) -> f64 {
        let mut a = f64::INFINITY;
        for i in 0..x.len() {
            if p[i] > 0.0 {
                a = a.min((x[i] - self.lo[i]) / p[i]);
            } else if p[i] < 0.0 {
                a = a.min((x[i] - self.hi[i]) / p[i]);
            }
        }
        a.max(0.0)
    }

    /// The relative residual of the exact laws (frictional bound μ r_n of the iterate
    /// itself) at x with gradient g (-).
    fn residual(&self, x: &[f64], g: &[f64]) -> f64 {
        let p = self.p;
        let d = p.dims;
        let mut worst = 0.0f64;
        for c in 0..p.bias.len() {
            let n = c * d;
            let sn = self.s[n];
            // W_nn F_n = min(W_nn r_n, u_n + bias) = s_n min(x_n, g_n).
            worst = worst.max((sn * x[n].min(g[n])).abs());
            if d == 2 {
                let t = n + 1;
                let st = self.s[t];
                let lim = p.mu[c].max(0.0) * (x[n] / sn).max(0.0) * st;
                worst = worst.max((st * (x[t] - (x[t] - g[t]).clamp(-lim, lim))).abs());
            }
        }
        worst / p.scale
    }
}

/// Vector dot product.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The iterate of an MPRGP solve in the scaled variables, with its work vectors.
struct Iterate {
    /// x = D^{1/2} r.
    x: Vec<f64>,
    /// g = A x − b (scaled velocity).
    g: Vec<f64>,
    /// Free gradient φ.
    phi: Vec<f64>,
    /// Chopped gradient β.
    beta: Vec<f64>,
    /// Conjugate search direction.
    p: Vec<f64>,
    /// A p (or A β in a proportioning step).
    ap: Vec<f64>,
    /// Products with A so far.
    iterations: usize,
}

/// What the solve has found so far: the last residual of the exact laws, whether it
/// met the tolerance, and the iterate with the smallest residual.
struct Track {
    residual: f64,
    converged: bool,
    best: (Vec<f64>, f64),
}

impl Problem {
    /// The scaled QP of the problem with the bounds 0 ≤ x < ∞ (the tangents' are set by
    /// [`Scaled::tresca_bounds`] before they are used), for `m` stacked impulses:
    /// s = √diag W, b = −(u_free + bias)/s, and ᾱ = [`STEP`]/‖A‖ with ‖A‖ bounded by
    /// Gershgorin's row sums.
    fn scaled(&self, m: usize) -> Scaled<'_> {
        let d = self.dims;
        let s: Vec<f64> = self.diag.iter().map(|w| w.sqrt()).collect();
        let mut b = vec![0.0; m];
        for c in 0..self.bias.len() {
            b[c * d] = -(self.q[c * d] + self.bias[c]) / s[c * d];
            if d == 2 {
                b[c * d + 1] = -self.q[c * d + 1] / s[c * d + 1];
            }
        }
        // Gershgorin: ‖A‖ ≤ max_i Σ_j |A_ij|.
        let mut rows = vec![0.0f64; m];
        {
            let (sym, val) = self.w.parts();
            let (cp, ri) = (sym.col_ptr(), sym.row_idx());
            for j in 0..m {
                for k in cp[j]..cp[j + 1] {
                    rows[ri[k]] += val[k].abs() / (s[ri[k]] * s[j]);
                }
            }
        }
        let norm = rows
            .iter()
            .copied()
            .fold(0.0, f64::max)
            .max(f64::MIN_POSITIVE);
        Scaled {
            p: self,
            lo: vec![0.0; m],
            hi: vec![f64::INFINITY; m],
            b,
            alpha_bar: STEP / norm,
            s,
        }
    }

    /// Solves the contact problem by MPRGP from `r` (warm start, stacked impulses in
    /// N·s/m), at most `max_iterations` products with W in all. On return `r` holds the
    /// converged iterate, or the one with the smallest residual (admissible: r_n ≥ 0,
    /// |r_t| ≤ μ r_n of the Tresca update it was computed with).
    pub fn mprgp(&self, r: &mut [f64], tolerance: f64, max_iterations: usize) -> MprgpOutcome {
        let m = r.len();
        let d = self.dims;
        let mut qp = self.scaled(m);
        let x: Vec<f64> = r.iter().zip(&qp.s).map(|(ri, si)| ri * si).collect();
        let mut it = Iterate {
            x,
            g: vec![0.0; m],
            phi: vec![0.0; m],
            beta: vec![0.0; m],
            p: vec![0.0; m],
            ap: vec![0.0; m],
            iterations: 0,
        };
        let mut outer = 0;
        let mut track = Track {
            residual: f64::INFINITY,
            converged: false,
            best: (it.x.clone(), f64::INFINITY),
        };
        while outer < MAX_OUTER && it.iterations < max_iterations {
            outer += 1;
            qp.tresca_bounds(&it.x);
            qp.project(&mut it.x);
            qp.gradient(&it.x, &mut it.g);
            it.iterations += 1;
            track.residual = qp.residual(&it.x, &it.g);
            if track.residual <= tolerance || !track.residual.is_finite() {
                track.converged = track.residual <= tolerance;
                break;
            }
            // The Tresca QP solved inexactly: to a tenth of the present residual of the
            // exact laws (the bound itself is that far from its fixed point), and to half
            // the tolerance at the end, so that the fixed point is reached to it.
            let inner_tol = if d == 2 {
                (0.1 * track.residual).max(0.5 * tolerance)
            } else {
                0.5 * tolerance
            };
            if qp.solve_box(&mut it, &mut track, tolerance, inner_tol, max_iterations) {
                break;
            }
        }
        let Track {
            mut residual,
            converged,
            best,
        } = track;
        let mut x = it.x;
        if !converged && best.1 < residual {
            x = best.0;
            residual = best.1;
        }
        for ((ri, xi), si) in r.iter_mut().zip(&x).zip(&qp.s) {
            *ri = xi / si;
        }
        MprgpOutcome {
            iterations: it.iterations,
            outer,
            converged,
            residual,
        }
    }
}

impl Scaled<'_> {
    /// The Tresca bounds |x_t| ≤ μ r_n s_t from the current normal impulses r_n = x_n/s_n
    /// (with friction only).
    fn tresca_bounds(&mut self, x: &[f64]) {
        let d = self.p.dims;
        if d == 2 {
            for c in 0..self.p.bias.len() {
                let (n, t) = (c * d, c * d + 1);
                let lim = self.p.mu[c].max(0.0) * (x[n] / self.s[n]).max(0.0) * self.s[t];
                self.lo[t] = -lim;
                self.hi[t] = lim;
            }
        }
    }

    /// MPRGP on the box QP of the present bounds from `it` (its gradient up to date),
    /// until the exact laws meet `tolerance`, the box QP's own residual meets
    /// `inner_tol`, or `max_iterations` products are spent. Returns `true` when the whole
    /// solve is to stop (converged, or a non-finite iterate).
    fn solve_box(
        &self,
        it: &mut Iterate,
        track: &mut Track,
        tolerance: f64,
        inner_tol: f64,
        max_iterations: usize,
    ) -> bool {
        // ‖β‖² and ‖φ‖² of the split of the current gradient: every step below ends by
        // splitting the gradient of its new iterate.
        let mut norms = self.split(&it.x, &it.g, &mut it.phi, &mut it.beta);
        it.p.copy_from_slice(&it.phi);
        while it.iterations < max_iterations {
            let (bb, pp) = norms;
            norms = if bb <= GAMMA * GAMMA * pp {
                self.cg_step(it)
            } else {
                self.proportioning_step(it)
            };
            if it.x.iter().any(|v| !v.is_finite()) {
                return true;
            }
            track.residual = self.residual(&it.x, &it.g);
            if track.residual <= tolerance {
                track.converged = true;
                return true;
            }
            if track.residual < track.best.1 {
                track.best.0.copy_from_slice(&it.x);
                track.best.1 = track.residual;
            }
            // The frozen bound's own residual: the projected gradient of the box QP.
            let box_residual = tresca_residual(self, &it.x, &it.g);
            if box_residual <= inner_tol {
                return false;
            }
        }
        false
    }

    /// A conjugate gradient step on the free set along p, or, when the CG step length
    /// would leave the box, an expansion step (see [`Self::expansion_step`]). Returns
    /// (β·β, φ̃·φ) of the new iterate.
    fn cg_step(&self, it: &mut Iterate) -> (f64, f64) {
        self.apply(&it.p, &mut it.ap);
        it.iterations += 1;
        let pap = dot(&it.p, &it.ap);
        let a_cg = if pap > 0.0 {
            dot(&it.g, &it.p) / pap
        } else {
            f64::INFINITY
        };
        let a_f = self.feasible_step(&it.x, &it.p);
        if a_cg <= a_f {
            let Iterate {
                x,
                g,
                phi,
                beta,
                p,
                ap,
                ..
            } = it;
            step_along(x, g, p, ap, a_cg);
            let norms = self.split(x, g, phi, beta);
            let gamma = if pap > 0.0 { dot(phi, ap) / pap } else { 0.0 };
            for i in 0..x.len() {
                p[i] = phi[i] - gamma * p[i];
            }
            norms
        } else {
            self.expansion_step(it, a_f)
        }
    }

    /// The expansion step: the feasible step of length `a_f` along p (A p in `it.ap`), then
    /// a projected step of fixed length ᾱ along the free gradient, which restarts the
    /// conjugate directions. Returns (β·β, φ̃·φ) of the new iterate.
    fn expansion_step(&self, it: &mut Iterate, a_f: f64) -> (f64, f64) {
        let Iterate {
            x,
            g,
            phi,
            beta,
            p,
            ap,
            iterations,
        } = it;
        step_along(x, g, p, ap, a_f);
        self.split(x, g, phi, beta);
        for i in 0..x.len() {
            x[i] -= self.alpha_bar * phi[i];
        }
        self.project(x);
        self.gradient(x, g);
        *iterations += 1;
        let norms = self.split(x, g, phi, beta);
        p.copy_from_slice(phi);
        norms
    }

    /// The proportioning step: releases bound variables by the step along the chopped
    /// gradient β that minimises the QP on that line (ᾱ when β·Aβ = 0), projected onto
    /// the box; it restarts the conjugate directions. Returns (β·β, φ̃·φ) of the new iterate.
    fn proportioning_step(&self, it: &mut Iterate) -> (f64, f64) {
        let Iterate {
            x,
            g,
            phi,
            beta,
            p,
            ap,
            iterations,
        } = it;
        self.apply(beta, ap);
        *iterations += 1;
        let bab = dot(beta, ap);
        let a = if bab > 0.0 {
            dot(g, beta) / bab
        } else {
            self.alpha_bar
        };
        for i in 0..x.len() {
            x[i] -= a * beta[i];
        }
        self.project(x);
        self.gradient(x, g);
        *iterations += 1;
        let norms = self.split(x, g, phi, beta);
        p.copy_from_slice(phi);
        norms
    }
}

/// The relative residual of the box QP with the frozen Tresca bounds (-): the natural map
/// x − P(x − g) in velocity units.
fn tresca_residual(qp: &Scaled, x: &[f64], g: &[f64]) -> f64 {
    let mut worst = 0.0f64;
    for i in 0..x.len() {
        let v = x[i] - (x[i] - g[i]).clamp(qp.lo[i], qp.hi[i]);
        worst = worst.max((qp.s[i] * v).abs());
    }
    worst / qp.p.scale
}

/// One step of length `a` along the direction p: x ← x − a p and, A being linear, the
/// gradient g ← g − a (A p), with A p given in `ap`.
fn step_along(x: &mut [f64], g: &mut [f64], p: &[f64], ap: &[f64], a: f64) {
    for i in 0..x.len() {
        x[i] -= a * p[i];
        g[i] -= a * ap[i];
    }
}
