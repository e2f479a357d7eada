//! Semismooth Newton method on the natural map of the contact laws (Alart & Curnier 1991;
//! the primal–dual active-set view of Hintermüller, Ito & Kunisch 2002; Acary & Brogliato,
//! *Numerical Methods for Nonsmooth Dynamical Systems*, 2008, ch. 12–13). How it is
//! combined with NLGS and MPRGP is in [`super::solve`].
//!
//! The unknowns are the impulses r (N·s/m) of all contacts, stacked in contact space:
//! index k = d·c + a for component a (0: normal, 1: tangent, only with friction, d = 2) of
//! contact c. With u = W r + u_free the contacts' local velocities (m/s), the laws hold
//! exactly when F(r) = 0, component by component:
//!
//! - F_n = r_n − max(0, r_n − (u_n + bias)/W_nn) (Signorini),
//! - F_t = r_t − clamp(r_t − u_t/W_tt, ±μ max(r_n, 0)) (Coulomb),
//!
//! the residual that [`super::nlgs`] uses as its stopping rule: the iteration stops when
//! max_k W_kk |F_k| (a velocity) is at most `tolerance` times the largest |u_free| or
//! |bias| of the contacts, the same test and scale as NLGS.
//!
//! F is piecewise linear. On each piece its (generalised) Jacobian has one row per
//! component: an open normal (r_n − (u_n + bias)/W_nn ≤ 0) the identity row, an active
//! normal the row of W divided by W_nn, a sticking tangent (|r_t − u_t/W_tt| < μ r_n) the
//! row of W divided by W_tt, a sliding one e_t ∓ μ e_n (the sign of the slip), and a
//! tangent whose normal impulse is r_n ≤ 0 the identity row. The identity and sliding
//! rows are solved for directly, which leaves a system on the Delassus rows A. Without
//! a sliding tangent on an active normal it is D_A⁻¹W_AA + εI (D = diag W), which times
//! D_A is the symmetric positive definite W_AA + εD_A: it is solved by sparse Cholesky
//! (faer, lower triangle). With such sliding tangents it is not symmetric and is solved
//! by sparse LU (faer); so is the symmetric system when its Cholesky factor fails. The
//! symbolic Cholesky analysis is done on a set U of rows that covers the Delassus rows and
//! kept while it covers them: the rows of U outside A enter the factor as identity rows
//! with a zero right-hand side, so the Delassus rows' solution is the reduced system's, and
//! the analysis is redone only when a Delassus row outside U appears (U then grows by it)
//! or U has grown well beyond A (U is then A). The symbolic LU is kept while A does not
//! change.
//!
//! Regularisation: boundary markers a cell apart make W nearly singular (see [`super::nlgs`]), so
//! the active rows get ε added on the diagonal of the *Jacobian* only (a compliance
//! ε·W_kk in velocity per unit impulse). F itself is not changed, so a converged iterate
//! satisfies the exact laws; the perturbed Jacobian bounds the step along the near-null
//! directions of W (the split of the impulse among redundant contacts, which moves no
//! velocity) and costs at most a linear rate in them. ε adapts as the damping parameter
//! of a Levenberg–Marquardt method does (Moré 1978; Nocedal & Wright, *Numerical
//! Optimization*, §10.3), driven by the line search: each solve starts at
//! [`REGULARISATION`]; a step shorter than [`SHORT_STEP`] raises ε tenfold, a full step
//! lowers it tenfold (not below the start), and a line search that finds no descent
//! raises it a hundredfold and recomputes the step from the same iterate, up to
//! [`MAX_REGULARISATION`]. A short step means that the Newton step crosses kinks of F
//! near the iterate, mostly along the near-null directions, where a larger ε shortens it.
//!
//! Globalisation: backtracking (Armijo) line search on the merit ½ Σ_k (W_kk F_k)², the
//! step halved until the merit falls by the factor 1 − 2σα (σ = 10⁻⁴). When Newton stops
//! without converging (the iteration cap [`MAX_ITERATIONS`], a singular factor, no
//! descent at the largest ε, a non-finite value), it returns its best iterate (smallest
//! residual), from which the fall-backs of [`super::solve`] continue. A recomputed step
//! counts as an iteration.
//!
//! The same method is used by Siconos (`fc2d_nsgs` / semismooth Newton solvers) and
//! LMGC90; the data are the per-body dense blocks of W (`BodyDelassus::w`), summed into
//! one sparse matrix of contact space.

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, Lu, SymbolicLlt, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat};
use faer::{MatMut, Side};

use super::problem::Problem;

/// Newton iterations of one solve before the fall-backs take over.
pub const MAX_ITERATIONS: usize = 200;

/// Smallest ε of the Jacobian regularisation on active rows (-), where every solve starts:
/// the diagonal of an active row, W_kk/W_kk = 1, becomes 1 + ε. See docs/decisions.md,
/// "Semismooth Newton".
pub const REGULARISATION: f64 = 1e-8;

/// Largest ε of the adaptive regularisation (-): the diagonal of an active row doubled.
pub const MAX_REGULARISATION: f64 = 1.0;

/// Factor by which ε grows after a short step (α < [`SHORT_STEP`]) and shrinks after a
/// full step (α = 1) (-).
const ADAPT: f64 = 10.0;

/// Factor by which ε grows when the line search finds no descent; the step is then
/// recomputed from the same iterate (-).
const ADAPT_NO_DESCENT: f64 = 100.0;

/// Step length below which an accepted step counts as short (-).
const SHORT_STEP: f64 = 1.0 / 64.0;

/// Armijo constant σ of the line search (-).
const ARMIJO: f64 = 1e-4;

/// Merits of the last iterates that the nonmonotone line search compares with
/// (Grippo, Lampariello & Lucidi 1986).
const NONMONOTONE: usize = 3;

/// Smallest step length of the line search before it reports no descent (-).
const MIN_STEP: f64 = 1.0 / 1048576.0;

/// The Newton iteration's settings.
#[derive(Clone, Copy, Debug)]
pub struct Options {
    /// Newton iterations before it stops (the solve then falls back, see [`super::solve`]).
    pub max_iterations: usize,
    /// Smallest ε of the Jacobian regularisation, the one each solve starts with (-).
    pub regularisation: f64,
    /// Largest ε of the adaptive regularisation (-); at or below `regularisation`, ε stays
    /// fixed at `regularisation` (for comparisons).
    pub max_regularisation: f64,
    /// Solve a symmetric reduced system by Cholesky (the default); `false`: by LU, as a
    /// system with sliding tangents (for comparisons).
    pub cholesky: bool,
    /// Keep a symbolic analysis while its rows cover the Delassus rows (the default);
    /// `false`: analyse the reduced system anew whenever its rows change (for comparisons).
    pub keep_analysis: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            max_iterations: MAX_ITERATIONS,
            regularisation: REGULARISATION,
            max_regularisation: MAX_REGULARISATION,
            cholesky: true,
            keep_analysis: true,
        }
    }
}

/// Kind of a row of the generalised Jacobian.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Row {
    /// F_k = r_k: open normal, or tangent without normal impulse or friction.
    Identity,
    /// F_k = (u_k + bias)/W_kk: active normal or sticking tangent.
    Delassus,
    /// F_t = r_t − c r_n with c = ±μ: sliding tangent.
    Slide(f64),
}

/// Why Newton stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stop {
    Converged,
    IterationCap,
    SingularFactor,
    NoDescent,
    NonFinite,
}

/// What the Newton iterations did.
#[derive(Clone, Copy, Debug)]
pub struct NewtonOutcome {
    pub iterations: usize,
    pub converged: bool,
    pub stop: Stop,
    /// Relative residual of the returned iterate (-).
    pub residual: f64,
    /// Newton steps solved by Cholesky and by LU.
    pub cholesky_solves: usize,
    pub lu_solves: usize,
    /// Symbolic analyses of the linear systems (Cholesky and LU).
    pub analyses: usize,
}

/// A symbolic analysis of the Newton system on the rows `rows` (sorted) of contact space,
/// a superset of the Delassus rows it is used for: `pos[k]` is row k's place in `rows`
/// (`usize::MAX` outside), `pattern` the pattern of W on them (the lower triangle for
/// Cholesky, the whole for LU) and `symbolic` its analysis.
struct Analysis<S> {
    rows: Vec<usize>,
    pos: Vec<usize>,
    pattern: SymbolicSparseColMat<usize>,
    symbolic: S,
}

impl<S> Analysis<S> {
    /// Whether the analysis can serve the Delassus rows `act`: it covers them, and its
    /// extra rows (identity rows in the factor, whose fill is wasted) are at most
    /// [`EXTRA_ROWS`] of them.
    fn serves(&self, act: &[usize]) -> bool {
        act.iter().all(|&k| self.pos[k] != usize::MAX) && few_extra(self.rows.len(), act.len())
    }
}

/// Whether `rows` rows that cover `act` Delassus rows carry at most [`EXTRA_ROWS`] extra.
fn few_extra(rows: usize, act: usize) -> bool {
    (rows - act) as f64 <= EXTRA_ROWS * act as f64
}

/// Largest share of rows beyond the Delassus rows that a kept symbolic analysis may carry
/// (-). Past it the analysis is redone on the Delassus rows alone.
const EXTRA_ROWS: f64 = 0.25;

/// The reduced Newton system of the last iteration: its Delassus rows, their places, and
/// per factorisation its symbolic analysis (see [`Analysis`]).
#[derive(Default)]
struct Workspace {
    act: Vec<usize>,
    pos: Vec<usize>,
    /// The whole pattern of W and its symbolic LU.
    lu: Option<Analysis<SymbolicLu<usize>>>,
    /// The lower triangle of W and its symbolic Cholesky.
    llt: Option<Analysis<SymbolicLlt<usize>>>,
    values: Vec<f64>,
    /// Steps solved by Cholesky and by LU so far.
    cholesky_solves: usize,
    lu_solves: usize,
    /// Symbolic analyses done so far (Cholesky and LU).
    analyses: usize,
}

impl Workspace {
    /// Takes `act` as the Delassus rows of a system of `m` rows, and their places; the LU's
    /// analysis, which is on the Delassus rows alone, is dropped.
    fn place(&mut self, act: Vec<usize>, m: usize) {
        self.pos.clear();
        self.pos.resize(m, usize::MAX);
        for (p, &k) in act.iter().enumerate() {
            self.pos[k] = p;
        }
        self.act = act;
        self.lu = None;
    }

    /// The rows of a new analysis for the Delassus rows: with `keep` the union of those of
    /// the `last` analysis and the Delassus rows, unless that union carries more than
    /// [`EXTRA_ROWS`] extra rows; else the Delassus rows.
    fn cover<S>(&self, last: Option<&Analysis<S>>, keep: bool) -> Vec<usize> {
        let Some(last) = last.filter(|_| keep) else {
            return self.act.clone();
        };
        let mut rows: Vec<usize> = (0..self.pos.len())
            .filter(|&k| self.pos[k] != usize::MAX || last.pos[k] != usize::MAX)
            .collect();
        if !few_extra(rows.len(), self.act.len()) {
            rows.clone_from(&self.act);
        }
        rows
    }
}

/// F, u and the residual measures at one iterate.
struct Eval {
    u: Vec<f64>,
    f: Vec<f64>,
    /// max_k W_kk |F_k| / scale (-).
    residual: f64,
    /// ½ Σ_k (W_kk F_k)² (m²/s²).
    merit: f64,
}

impl Problem {
    fn eval(&self, r: &[f64], e: &mut Eval) {
        let d = self.dims;
        e.u.copy_from_slice(&self.q);
        let (sym, val) = self.w.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        for (j, &rj) in r.iter().enumerate() {
            if rj != 0.0 {
                for k in cp[j]..cp[j + 1] {
                    e.u[ri[k]] += val[k] * rj;
                }
            }
        }
        let (mut worst, mut merit) = (0.0f64, 0.0);
        for c in 0..self.bias.len() {
            let n = c * d;
            let wn = self.diag[n];
            let rn = r[n];
            e.f[n] = rn - (rn - (e.u[n] + self.bias[c]) / wn).max(0.0);
            if d == 2 {
                let (t, wt) = (n + 1, self.diag[n + 1]);
                let lim = self.mu[c] * rn.max(0.0);
                e.f[t] = r[t] - (r[t] - e.u[t] / wt).clamp(-lim, lim);
            }
            for k in n..n + d {
                let v = e.f[k] * self.diag[k];
                worst = worst.max(v.abs());
                merit += 0.5 * v * v;
            }
        }
        e.residual = worst / self.scale;
        e.merit = merit;
    }

    /// The kind of each Jacobian row at the iterate (`e` evaluated at `r`).
    fn rows(&self, r: &[f64], e: &Eval, rows: &mut [Row]) {
        let d = self.dims;
        for c in 0..self.bias.len() {
            let n = c * d;
            rows[n] = if r[n] - (e.u[n] + self.bias[c]) / self.diag[n] > 0.0 {
                Row::Delassus
            } else {
                Row::Identity
            };
            if d == 2 {
                let t = n + 1;
                let lim = self.mu[c] * r[n];
                rows[t] = if self.mu[c] <= 0.0 || r[n] <= 0.0 {
                    Row::Identity
                } else {
                    let s = r[t] - e.u[t] / self.diag[t];
                    if s.abs() < lim {
                        Row::Delassus
                    } else {
                        // F_t = r_t − sign(s) μ r_n.
                        Row::Slide(s.signum() * self.mu[c])
                    }
                };
            }
        }
    }

    /// The Newton step Δr of J Δr = −F at the iterate (`e` evaluated there, `rows` its
    /// Jacobian rows). The identity and sliding rows are solved for directly (Δr_k = −F_k;
    /// Δr_t = −F_t + c Δr_n), which leaves the system of the Delassus rows A:
    /// (W_AA + W_AS C)/W_kk + ε I, with S the sliding tangents of active normals and C
    /// their ±μ, on the pattern of W restricted to A. Without such tangents it is solved
    /// as W_AA + εD_A by Cholesky, else (or when the Cholesky factor fails) by LU.
    /// Returns `false` when the factorisation fails.
    fn step(
        &self,
        e: &Eval,
        rows: &[Row],
        opts: &Options,
        ws: &mut Workspace,
        dx: &mut [f64],
    ) -> bool {
        let eps = opts.regularisation;
        let act = known_parts(e, rows, dx);
        if act.is_empty() {
            return true;
        }
        if ws.act != act {
            ws.place(act, rows.len());
            if !opts.keep_analysis {
                ws.llt = None;
            }
        }
        // rhs_i = −F_i − (W a)_i / W_ii on A, with a the known parts.
        let rhs = self.reduced_rhs(e, ws, dx);
        let symmetric = opts.cholesky
            && (1..rows.len())
                .all(|k| !(matches!(rows[k], Row::Slide(_)) && rows[k - 1] == Row::Delassus));
        let x = match symmetric
            .then(|| self.solve_cholesky(&rhs, eps, opts.keep_analysis, ws))
            .flatten()
        {
            Some(x) => {
                ws.cholesky_solves += 1;
                x
            }
            None => match self.solve_lu(rhs, rows, eps, ws) {
                Some(x) => {
                    ws.lu_solves += 1;
                    x
                }
                None => return false,
            },
        };
        for (&k, xk) in ws.act.iter().zip(&x) {
            dx[k] = *xk;
        }
        // The sliding tangents of Delassus normals: Δr_t = −F_t + c Δr_n.
        for k in 0..rows.len() {
            if let Row::Slide(c) = rows[k] {
                if rows[k - 1] == Row::Delassus {
                    dx[k] += c * dx[k - 1];
                }
            }
        }
        true
    }

    /// The right-hand side −F_i − (W a)_i / W_ii of the reduced system on the Delassus
    /// rows of `ws`, with the known parts a of the other rows in `dx` (N·s/m).
    fn reduced_rhs(&self, e: &Eval, ws: &Workspace, dx: &[f64]) -> Vec<f64> {
        let (sym, val) = self.w.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        let mut wa = vec![0.0; dx.len()];
        for (j, &aj) in dx.iter().enumerate() {
            if aj != 0.0 {
                for k in cp[j]..cp[j + 1] {
                    wa[ri[k]] += val[k] * aj;
                }
            }
        }
        ws.act
            .iter()
            .map(|&i| -e.f[i] - wa[i] / self.diag[i])
            .collect()
    }

    /// The pattern of W on the rows `rows` (sorted; `pos` their places, `usize::MAX`
    /// outside), column by column: the whole of it, or with `lower` its lower triangle.
    fn pattern_on(
        &self,
        rows: &[usize],
        pos: &[usize],
        lower: bool,
    ) -> SymbolicSparseColMat<usize> {
        let (sym, _) = self.w.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        let mut col_ptr = Vec::with_capacity(rows.len() + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        for (p, &j) in rows.iter().enumerate() {
            for &i in &ri[cp[j]..cp[j + 1]] {
                let q = pos[i];
                if q != usize::MAX && (!lower || q >= p) {
                    row_idx.push(q);
                }
            }
            col_ptr.push(row_idx.len());
        }
        let n = rows.len();
        SymbolicSparseColMat::new_checked(n, n, col_ptr, None, row_idx)
    }

    /// A symbolic analysis (by `analyse`) of W's pattern on `rows` (the lower triangle
    /// with `lower`).
    fn analysis<S>(
        &self,
        rows: Vec<usize>,
        lower: bool,
        analyse: impl FnOnce(&SymbolicSparseColMat<usize>) -> Option<S>,
    ) -> Option<Analysis<S>> {
        let mut pos = vec![usize::MAX; self.diag.len()];
        for (p, &k) in rows.iter().enumerate() {
            pos[k] = p;
        }
        let pattern = self.pattern_on(&rows, &pos, lower);
        let symbolic = analyse(&pattern)?;
        Some(Analysis {
            rows,
            pos,
            pattern,
            symbolic,
        })
    }

    /// The right-hand side D_i rhs_i on the rows of an analysis `a`: on the Delassus rows
    /// of `ws`, and 0 on the identity rows.
    fn rhs_on<S>(&self, a: &Analysis<S>, ws: &Workspace, rhs: &[f64]) -> Vec<f64> {
        a.rows
            .iter()
            .map(|&i| match ws.pos[i] {
                usize::MAX => 0.0,
                p => self.diag[i] * rhs[p],
            })
            .collect()
    }

    /// Solves the symmetric reduced system (W_AA + εD_A) x = D_A rhs by sparse Cholesky
    /// (the system D_A⁻¹W_AA + εI times D_A), on the rows of the kept analysis (see
    /// [`Analysis`]; with `keep` false, on A alone). `None` when the analysis or the
    /// factor fails.
    fn solve_cholesky(
        &self,
        rhs: &[f64],
        eps: f64,
        keep: bool,
        ws: &mut Workspace,
    ) -> Option<Vec<f64>> {
        if ws.llt.as_ref().is_none_or(|a| !a.serves(&ws.act)) {
            let rows = ws.cover(ws.llt.as_ref(), keep);
            ws.llt = None;
            ws.llt = Some(self.analysis(rows, true, |p| {
                SymbolicLlt::try_new(p.as_ref(), Side::Lower).ok()
            })?);
            ws.analyses += 1;
        }
        let a = ws.llt.as_ref()?;
        let (sym, val) = self.w.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        // Column j's lower triangle: W's rows i ≥ j of the analysis, in W's (sorted) row
        // order, which is the pattern's, since `a.pos` increases with the row. Entries
        // with a row or column outside A are 0, the diagonal of such a row W_jj.
        let mut values = std::mem::take(&mut ws.values);
        values.clear();
        for &j in &a.rows {
            let (c0, c1) = (cp[j], cp[j + 1]);
            let first = c0 + ri[c0..c1].partition_point(|&i| i < j);
            let j_act = ws.pos[j] != usize::MAX;
            for k in first..c1 {
                let i = ri[k];
                if a.pos[i] == usize::MAX {
                    continue;
                }
                let v = if j_act && ws.pos[i] != usize::MAX {
                    val[k] + if i == j { eps * self.diag[j] } else { 0.0 }
                } else if i == j {
                    self.diag[j]
                } else {
                    0.0
                };
                values.push(v);
            }
        }
        let x = (values.len() == a.pattern.row_idx().len())
            .then(|| {
                let mat = SparseColMatRef::new(a.pattern.as_ref(), values.as_slice());
                Llt::try_new_with_symbolic(a.symbolic.clone(), mat, Side::Lower).ok()
            })
            .flatten()
            .map(|llt| {
                let mut x = self.rhs_on(a, ws, rhs);
                let n = x.len();
                llt.solve_in_place(MatMut::from_column_major_slice_mut(&mut x, n, 1));
                ws.act.iter().map(|&i| x[a.pos[i]]).collect::<Vec<f64>>()
            });
        ws.values = values;
        x.filter(|x| x.iter().all(|v| v.is_finite()))
    }

    /// Solves the reduced system (W_AA + W_AS C)/W_kk + εI of `step` by sparse LU, on the
    /// Delassus rows alone: its analysis is kept only while they do not change (an LU on
    /// a superset took up to 1.4× the time; docs/decisions.md). `None` when the analysis
    /// or the factor fails.
    fn solve_lu(
        &self,
        rhs: Vec<f64>,
        rows: &[Row],
        eps: f64,
        ws: &mut Workspace,
    ) -> Option<Vec<f64>> {
        if ws.lu.is_none() {
            let rows = ws.act.clone();
            ws.lu = Some(self.analysis(rows, false, |p| SymbolicLu::try_new(p.as_ref()).ok())?);
            ws.analyses += 1;
        }
        let (pattern, symbolic) = ws.lu.as_ref().map(|a| (&a.pattern, &a.symbolic))?;
        if !self.jacobian_values(rows, eps, &ws.act, &ws.pos, &mut ws.values) {
            return None;
        }
        let jac = SparseColMatRef::new(pattern.as_ref(), ws.values.as_slice());
        let lu = Lu::try_new_with_symbolic(symbolic.clone(), jac).ok()?;
        let mut x = rhs;
        let na = x.len();
        lu.solve_in_place(MatMut::from_column_major_slice_mut(&mut x, na, 1));
        Some(x)
    }

    /// The values of the reduced Jacobian (W_AA + W_AS C)/W_kk + ε I on the pattern of
    /// the Delassus rows `act` (`pos`: each row's place in `act`, or `usize::MAX`), column
    /// by column into `values` (-). Returns `false` when a sliding tangent's column of W
    /// has another pattern than its normal's.
    fn jacobian_values(
        &self,
        rows: &[Row],
        eps: f64,
        act: &[usize],
        pos: &[usize],
        values: &mut Vec<f64>,
    ) -> bool {
        let (sym, val) = self.w.parts();
        let (cp, ri) = (sym.col_ptr(), sym.row_idx());
        values.clear();
        for &j in act {
            // A sliding tangent of this normal adds c W_it / W_ii: columns j and j + 1
            // of W have the same rows (the contact's bodies).
            let slide = match rows.get(j + 1) {
                Some(Row::Slide(c)) if self.dims == 2 && j % 2 == 0 => *c,
                _ => 0.0,
            };
            let kt = if slide != 0.0 { cp[j + 1] } else { 0 };
            if slide != 0.0 && cp[j + 2] - cp[j + 1] != cp[j + 1] - cp[j] {
                return false;
            }
            for k in cp[j]..cp[j + 1] {
                let i = ri[k];
                if pos[i] == usize::MAX {
                    continue;
                }
                let mut v = val[k];
                if slide != 0.0 {
                    v += slide * val[kt + (k - cp[j])];
                }
                v /= self.diag[i];
                if i == j {
                    v += eps;
                }
                values.push(v);
            }
        }
        true
    }

    /// Newton iterations from `r`; on return `r` is the converged iterate, or the best
    /// (smallest residual) when Newton stopped without converging.
    pub fn iterate(&self, r: &mut Vec<f64>, tolerance: f64, opts: &Options) -> NewtonOutcome {
        let m = r.len();
        let new_eval = || Eval {
            u: vec![0.0; m],
            f: vec![0.0; m],
            residual: 0.0,
            merit: 0.0,
        };
        let mut cur = new_eval();
        let mut trial = new_eval();
        self.eval(r, &mut cur);
        let mut best = (r.clone(), cur.residual);
        let mut iterations = 0;
        let mut ws = Workspace::default();
        let stop = 'newton: {
            if !cur.merit.is_finite() {
                break 'newton Stop::NonFinite;
            }
            if cur.residual <= tolerance {
                break 'newton Stop::Converged;
            }
            let mut rows = vec![Row::Identity; m];
            let mut trial_r = vec![0.0; m];
            let mut dx = vec![0.0; m];
            let mut merits: Vec<f64> = Vec::with_capacity(opts.max_iterations);
            // The adaptive ε (see the module docs) and its bounds.
            let eps_min = opts.regularisation;
            let eps_max = opts.max_regularisation.max(eps_min);
            let mut eps = eps_min;
            for it in 1..=opts.max_iterations {
                iterations = it;
                self.rows(r, &cur, &mut rows);
                let o = Options {
                    regularisation: eps,
                    ..*opts
                };
                if !self.step(&cur, &rows, &o, &mut ws, &mut dx)
                    || dx.iter().any(|x| !x.is_finite())
                {
                    break 'newton Stop::SingularFactor;
                }
                // Nonmonotone Armijo test against the largest merit of the last
                // NONMONOTONE iterates.
                merits.push(cur.merit);
                let reference = merits
                    .iter()
                    .rev()
                    .take(NONMONOTONE)
                    .fold(0.0, |a: f64, &b| a.max(b));
                let mut alpha = 1.0;
                let descended = loop {
                    for ((t, x), d) in trial_r.iter_mut().zip(r.iter()).zip(&dx) {
                        *t = x + alpha * d;
                    }
                    self.eval(&trial_r, &mut trial);
                    if trial.merit <= reference - 2.0 * ARMIJO * alpha * cur.merit {
                        break true;
                    }
                    alpha *= 0.5;
                    if alpha < MIN_STEP {
                        break false;
                    }
                };
                if !descended {
                    // No descent along this step: a larger ε, a shorter step, from the
                    // same iterate; at the largest ε, Newton stops.
                    merits.pop();
                    if eps < eps_max {
                        eps = (eps * ADAPT_NO_DESCENT).min(eps_max);
                        continue;
                    }
                    break 'newton Stop::NoDescent;
                }
                if alpha < SHORT_STEP {
                    eps = (eps * ADAPT).min(eps_max);
                } else if alpha == 1.0 {
                    eps = (eps / ADAPT).max(eps_min);
                }
                std::mem::swap(r, &mut trial_r);
                std::mem::swap(&mut cur, &mut trial);
                if cur.residual < best.1 {
                    best.0.copy_from_slice(r);
                    best.1 = cur.residual;
                }
                if cur.residual <= tolerance {
                    break 'newton Stop::Converged;
                }
            }
            Stop::IterationCap
        };
        let converged = stop == Stop::Converged;
        if !converged {
            *r = best.0;
        }
        NewtonOutcome {
            iterations,
            converged,
            stop,
            residual: if converged { cur.residual } else { best.1 },
            cholesky_solves: ws.cholesky_solves,
            lu_solves: ws.lu_solves,
            analyses: ws.analyses,
        }
    }
}

/// The known parts a of the Newton step, Δr_k = −F_k on identity rows and
/// Δr_t = −F_t + c Δr_n on sliding tangents (Δr_n taken as 0 when the normal is a Delassus
/// row, whose Δr is solved for), written into `dx` (N·s/m), 0 on the Delassus rows;
/// returns the Delassus rows.
fn known_parts(e: &Eval, rows: &[Row], dx: &mut [f64]) -> Vec<usize> {
    let m = rows.len();
    let act: Vec<usize> = (0..m).filter(|&k| rows[k] == Row::Delassus).collect();
    for k in 0..m {
        dx[k] = match rows[k] {
            Row::Delassus => 0.0,
            Row::Identity => -e.f[k],
            Row::Slide(c) => {
                let n = k - 1;
                -e.f[k]
                    + if rows[n] == Row::Delassus {
                        0.0
                    } else {
                        c * dx[n]
                    }
            }
        };
    }
    act
}
