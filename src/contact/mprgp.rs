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
pub struct Outcome {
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

impl Problem {
    /// Solves the contact problem by MPRGP from `r` (warm start, stacked impulses in
    /// N·s/m), at most `max_iterations` products with W in all. On return `r` holds the
    /// converged iterate, or the one with the smallest residual (admissible: r_n ≥ 0,
    /// |r_t| ≤ μ r_n of the Tresca update it was computed with).
    pub fn mprgp(&self, r: &mut [f64], tolerance: f64, max_iterations: usize) -> Outcome {
        let m = r.len();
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
        let mut qp = Scaled {
            p: self,
            lo: vec![0.0; m],
            hi: vec![f64::INFINITY; m],
            b,
            alpha_bar: STEP / norm,
            s,
        };
        let mut x: Vec<f64> = r.iter().zip(&qp.s).map(|(ri, si)| ri * si).collect();
        let mut g = vec![0.0; m];
        let mut phi = vec![0.0; m];
        let mut beta = vec![0.0; m];
        let mut p = vec![0.0; m];
        let mut ap = vec![0.0; m];
        let mut iterations = 0;
        let mut outer = 0;
        let mut residual = f64::INFINITY;
        let mut converged = false;
        let mut best = (x.clone(), f64::INFINITY);
        'outer: while outer < MAX_OUTER && iterations < max_iterations {
            outer += 1;
            // The Tresca bounds from the current normal impulses.
            if d == 2 {
                for c in 0..self.bias.len() {
                    let (n, t) = (c * d, c * d + 1);
                    let lim = self.mu[c].max(0.0) * (x[n] / qp.s[n]).max(0.0) * qp.s[t];
                    qp.lo[t] = -lim;
                    qp.hi[t] = lim;
                }
            }
            qp.project(&mut x);
            qp.gradient(&x, &mut g);
            iterations += 1;
            residual = qp.residual(&x, &g);
            if residual <= tolerance || !residual.is_finite() {
                converged = residual <= tolerance;
                break;
            }
            // The Tresca QP solved inexactly: to a tenth of the present residual of the
            // exact laws (the bound itself is that far from its fixed point), and to half
            // the tolerance at the end, so that the fixed point is reached to it.
            let inner_tol = if d == 2 {
                (0.1 * residual).max(0.5 * tolerance)
            } else {
                0.5 * tolerance
            };
            // ‖β‖² and ‖φ‖² of the split of the current gradient: every branch below ends
            // by splitting the gradient of its new iterate.
            let mut norms = qp.split(&x, &g, &mut phi, &mut beta);
            p.copy_from_slice(&phi);
            while iterations < max_iterations {
                let (bb, pp) = norms;
                if bb <= GAMMA * GAMMA * pp {
                    // Conjugate gradient step on the free set, or an expansion.
                    qp.apply(&p, &mut ap);
                    iterations += 1;
                    let pap = dot(&p, &ap);
                    let a_cg = if pap > 0.0 {
                        dot(&g, &p) / pap
                    } else {
                        f64::INFINITY
                    };
                    let a_f = qp.feasible_step(&x, &p);
                    if a_cg <= a_f {
                        for i in 0..m {
                            x[i] -= a_cg * p[i];
                            g[i] -= a_cg * ap[i];
                        }
                        norms = qp.split(&x, &g, &mut phi, &mut beta);
                        let gamma = if pap > 0.0 { dot(&phi, &ap) / pap } else { 0.0 };
                        for i in 0..m {
                            p[i] = phi[i] - gamma * p[i];
                        }
                    } else {
                        for i in 0..m {
                            x[i] -= a_f * p[i];
                            g[i] -= a_f * ap[i];
                        }
                        qp.split(&x, &g, &mut phi, &mut beta);
                        for i in 0..m {
                            x[i] -= qp.alpha_bar * phi[i];
                        }
                        qp.project(&mut x);
                        qp.gradient(&x, &mut g);
                        iterations += 1;
                        norms = qp.split(&x, &g, &mut phi, &mut beta);
                        p.copy_from_slice(&phi);
                    }
                } else {
                    // Proportioning: release bound variables along the chopped gradient.
                    qp.apply(&beta, &mut ap);
                    iterations += 1;
                    let bab = dot(&beta, &ap);
                    let a = if bab > 0.0 {
                        dot(&g, &beta) / bab
                    } else {
                        qp.alpha_bar
                    };
                    for i in 0..m {
                        x[i] -= a * beta[i];
                    }
                    qp.project(&mut x);
                    qp.gradient(&x, &mut g);
                    iterations += 1;
                    norms = qp.split(&x, &g, &mut phi, &mut beta);
                    p.copy_from_slice(&phi);
                }
                if x.iter().any(|v| !v.is_finite()) {
                    break 'outer;
                }
                residual = qp.residual(&x, &g);
                if residual <= tolerance {
                    converged = true;
                    break 'outer;
                }
                if residual < best.1 {
                    best.0.copy_from_slice(&x);
                    best.1 = residual;
                }
                // The frozen bound's own residual: the projected gradient of the box QP.
                let box_residual = tresca_residual(&qp, &x, &g);
                if box_residual <= inner_tol {
                    continue 'outer;
                }
            }
        }
        if !converged && best.1 < residual {
            x = best.0;
            residual = best.1;
        }
        for ((ri, xi), si) in r.iter_mut().zip(&x).zip(&qp.s) {
            *ri = xi / si;
        }
        Outcome {
            iterations,
            outer,
            converged,
            residual,
        }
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
