"""Assembly, Newton solver with the contact active set, and outputs of the
finite-element reference (disc_fem.py).

Assembler sums element matrices and vectors into the global stiffness and force;
DiscFEM holds the mesh, the state (displacement, stress, ebar_p at the quadrature
points) and the contact nodes, and runs the load increments (small, updated or rotated
kinematics; Newton on the free degrees of freedom with the consistent tangent, a
regula-falsi cut-back of overshooting steps, the unilateral plate by an active set),
recording the plate force, contact half-width, mean stress, plastic area fraction and
the diagnostics; write_csv and read_csv are the CSV format of those outputs.
The equations are in the docstring of disc_fem.py.
Units: SI (m, Pa, N/m; forces of the quarter model in N/m).
"""

import csv
import os
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from element import QW, Geometry, rotate_stress
from mesh import R, build_mesh, mesh_quality

COLUMNS = ["eps", "force_N_per_m", "contact_half_width_m", "mean_stress_yy_Pa",
           "plastic_area_fraction"]
DIAG_COLUMNS = ["eps", "force_N_per_m", "contact_half_width_m", "mean_stress_yy_Pa",
                "plastic_area_fraction", "max_von_mises_Pa", "area_m2",
                "identity_mismatch", "identity_mismatch_start", "contact_nodes",
                "newton_iterations", "active_set_passes"]


class Assembler:
    """Sparse pattern of the global stiffness, summed by bincount."""

    def __init__(self, elems, ndof):
        self.edof = np.empty((len(elems), 12), dtype=np.int64)
        self.edof[:, 0::2] = 2 * elems
        self.edof[:, 1::2] = 2 * elems + 1
        rows = np.repeat(self.edof, 12, axis=1).ravel()
        cols = np.tile(self.edof, (1, 12)).ravel()
        key = rows * ndof + cols
        uk, self.inv = np.unique(key, return_inverse=True)
        self.nnz = len(uk)
        r, c = uk // ndof, uk % ndof
        self.indptr = np.searchsorted(r, np.arange(ndof + 1))
        self.indices = c
        self.ndof = ndof

    def matrix(self, ke):
        data = np.bincount(self.inv, weights=ke.ravel(), minlength=self.nnz)
        return sp.csr_matrix((data, self.indices, self.indptr), shape=(self.ndof, self.ndof))

    def vector(self, fe):
        return np.bincount(self.edof.ravel(), weights=fe.ravel(), minlength=self.ndof)


class DiscFEM:
    def __init__(self, level, material, kinematics, volumetric="bbar", log=print):
        self.nodes, self.elems, self.sets = build_mesh(level)
        self.mat = material
        self.kin = kinematics
        self.bbar = volumetric == "bbar"
        self.log = log
        nn = len(self.nodes)
        self.ndof = 2 * nn
        self.asm = Assembler(self.elems, self.ndof)
        ne, nq = len(self.elems), len(QW)
        self.u = np.zeros((nn, 2))
        self.stress = np.zeros((ne, nq, 4))
        self.ebar = np.zeros((ne, nq))
        self.geo = Geometry(self.nodes, self.elems, self.bbar)
        self.area0 = self.geo.wdet.sum()
        self.active = {int(self.sets["arc"][0])}  # the pole touches the plate at eps = 0
        self.lu_cache = {}
        qmin, qmean = mesh_quality(self.nodes, self.elems)
        self.log(f"mesh level {level}: {ne} T6 elements, {nn} nodes, {self.ndof} dofs, "
                 f"{len(self.sets['arc'])} boundary-arc nodes, smallest angle "
                 f"{qmin:.1f} deg (mean of element minima {qmean:.1f})")

    def positions(self):
        return self.nodes + self.u

    def _evaluate(self, du, geo):
        """Stress, ebar_p, tangent and internal force for the increment du (nn, 2)."""
        du_e = du[self.elems]
        gu = geo.grad_u(du_e)
        de = np.einsum("eqrj,ej->eqr", geo.b, du_e.reshape(len(self.elems), 12))
        de[..., 2] *= 0.5  # tensor shear component
        s_old = self.stress
        if self.kin == "rotated":
            s_old = rotate_stress(s_old, gu)
        s, eb, tang = self.mat.update(s_old, self.ebar, de)
        fe = np.einsum("eq,eqri,eqr->ei", geo.wdet, geo.b, s)
        return s, eb, tang, self.asm.vector(fe)

    def _stiffness(self, tang, geo):
        db = np.einsum("eqrs,eqsj->eqrj", tang, geo.b)
        ke = np.einsum("eq,eqri,eqrj->eij", geo.wdet, geo.b, db)
        return self.asm.matrix(ke)

    def _solve_increment(self, y_plate, geo, guess):
        """Newton with the active set fixed, repeated until the active set holds; guess
        (the previous increment) starts Newton and predicts the new contact nodes."""
        x = self.positions()
        arc = self.sets["arc"]
        linear_k = not self.mat.plastic and self.kin != "rotated"
        seen = set()
        du = guess.copy()
        ahead = arc[x[arc, 1] + du[arc, 1] > y_plate]
        self.active |= set(ahead.tolist())
        passes = 0
        total_it = 0
        while True:
            passes += 1
            act = np.array(sorted(self.active), dtype=int)
            free = self._prescribe(du, act, x, y_plate)
            key = (tuple(act), geo.serial)
            s, eb, fint, its = self._newton(du, geo, free, key, linear_k)
            total_it += its
            new = self._next_active_set(du, fint, act, x, y_plate, seen)
            if new is None:
                break
            seen.add(frozenset(self.active))
            self.active = new
            if passes > 60:
                raise RuntimeError("active set did not settle")
        return du, s, eb, fint, total_it, passes

    def _prescribe(self, du, act, x, y_plate):
        """Sets the prescribed entries of du (symmetry planes; the contact nodes act on
        the plate at y_plate) and returns the free degrees of freedom."""
        cons = np.unique(np.concatenate([2 * self.sets["x0"], 2 * self.sets["y0"] + 1,
                                         2 * act + 1]))
        free = np.setdiff1d(np.arange(self.ndof), cons)
        du[self.sets["x0"], 0] = 0.0
        du[self.sets["y0"], 1] = 0.0
        du[act, 1] = y_plate - x[act, 1]
        return free

    def _newton(self, du, geo, free, key, linear_k):
        """Newton on the free entries of du (updated in place) with the consistent
        tangent; with linear_k one factorisation per (active set, mesh) key, kept in
        lu_cache. Returns stress, ebar_p, internal force and the number of solves."""
        flat = du.reshape(-1)
        s, eb, tang, fint = self._evaluate(du, geo)
        solves = 0
        for it in range(40):
            r = fint[free]
            scale = np.max(np.abs(fint))
            if it > 0 and np.max(np.abs(r)) <= 1e-10 * scale:
                break
            if linear_k and it > 1:
                raise RuntimeError("linear step did not converge")
            lu = self.lu_cache.get(key) if linear_k else None
            if lu is None:
                k = self._stiffness(tang, geo)
                kff = k[free][:, free].tocsc()
                lu = spla.splu(kff, permc_spec="MMD_AT_PLUS_A",
                               options=dict(SymmetricMode=True))
                if linear_k:
                    self.lu_cache = {key: lu}
            d = -lu.solve(r)
            solves += 1
            base = flat[free].copy()
            flat[free] = base + d
            s, eb, tang, fint = self._evaluate(du, geo)
            if linear_k:
                continue
            g0 = d @ r
            g1 = d @ fint[free]
            if g1 > 0.5 * abs(g0):
                s, eb, tang, fint = self._line_search(du, geo, free, base, d, g0, g1)
        else:
            raise RuntimeError("Newton did not converge")
        return s, eb, fint, solves

    def _line_search(self, du, geo, free, base, d, g0, g1):
        """Line search on the directional derivative g(alpha) = d . r(du + alpha d)
        (Illinois regula falsi), taken when the full step overshoots: g0 = g(0),
        g1 = g(1) > |g0|/2. Leaves du = base + alpha d on the free entries and returns
        its stress, ebar_p, tangent and internal force."""
        flat = du.reshape(-1)
        lo, glo, hi, ghi = 0.0, g0, 1.0, g1
        for _ in range(12):
            alpha = hi - ghi * (hi - lo) / (ghi - glo)
            flat[free] = base + alpha * d
            s, eb, tang, fint = self._evaluate(du, geo)
            ga = d @ fint[free]
            if abs(ga) <= 0.5 * abs(g0):
                break
            if ga > 0:
                hi, ghi = alpha, ga
                glo *= 0.5
            else:
                lo, glo = alpha, ga
                ghi *= 0.5
        return s, eb, tang, fint

    def _next_active_set(self, du, fint, act, x, y_plate, seen):
        """Active-set check: None when no free node penetrates the plate and no contact
        node pulls on it; otherwise the next set (penetrating nodes added, tensile ones
        released; on a set already seen, only the most tensile node released)."""
        arc = self.sets["arc"]
        fy = fint[2 * arc + 1]
        ynew = x[arc, 1] + du[arc, 1]
        in_set = np.isin(arc, act)
        pen = (~in_set) & (ynew - y_plate > 1e-12 * R)
        fmax = max(np.max(np.abs(fy[in_set])), 1e-30)
        tens = in_set & (fy > 1e-9 * fmax)
        if not pen.any() and not tens.any():
            return None
        new = set(self.active) | set(arc[pen].tolist())
        new -= set(arc[tens].tolist())
        if frozenset(new) in seen:
            # Cycling: release only the most tensile node, add the penetrating ones.
            new = set(self.active) | set(arc[pen].tolist())
            if tens.any():
                worst = arc[tens][np.argmax(fy[tens])]
                new.discard(int(worst))
        return new

    def run(self, eps_max, steps, sample, out, diag=None):
        rows, drows = [], []
        arc = self.sets["arc"]
        every = max(1, int(round(sample / (eps_max / steps))))
        geo = self.geo
        zero = self._record(0.0, np.zeros(self.ndof), geo, 0, 0, 0.0)
        rows.append(zero[:5])
        drows.append(zero)
        t0 = time.time()
        first_yield = None
        du_prev = np.zeros_like(self.u)
        for n in range(1, steps + 1):
            eps = eps_max * n / steps
            y_plate = R * (1 - eps)
            du, s, eb, fint, its, passes = self._solve_increment(y_plate, geo, du_prev)
            du_prev = du
            # Discrete identity on the mesh the increment was solved on:
            # sum_q w sigma_yy = sum_a f_y,a y_a (exact at equilibrium).
            act = np.array(sorted(self.active), dtype=int)
            lhs = np.sum(geo.wdet * s[..., 1])
            ya = (self.nodes if self.kin == "small" else self.positions())[act, 1]
            rhs = np.sum(fint[2 * act + 1] * ya)
            mism_start = (lhs - rhs) / abs(rhs)
            self.u += du
            self.stress, self.ebar = s, eb
            if self.kin != "small":
                geo = Geometry(self.positions(), self.elems, self.bbar)
            rec = self._record(eps, fint, geo, its, passes, mism_start)
            drows.append(rec)
            if first_yield is None and rec[4] > 0:
                first_yield = n
                prev = drows[-2]
                self.log(f"first yield in increment {n}: eps {prev[0]:.5f}-{eps:.5f}, "
                         f"mean sigma_yy {prev[3]:.5g}-{rec[3]:.5g} Pa")
            if n % every == 0 or n == steps:
                rows.append(rec[:5])
                self.log(f"eps {eps:.4f}  P {rec[1]:.6g} N/m  a {rec[2]:.5g} m  "
                         f"mean syy {rec[3]:.6g} Pa  plastic {rec[4]:.4f}  "
                         f"max q {rec[5]:.4g}  id {rec[7]:+.2e} ({rec[8]:+.1e})  contact {rec[9]}  "
                         f"newton {its}  passes {passes}  t {time.time() - t0:.0f}s")
        write_csv(out, COLUMNS, rows)
        if diag:
            write_csv(diag, DIAG_COLUMNS, drows)
        return rows, drows

    def _record(self, eps, fint, geo, its, passes, mism_start):
        arc = self.sets["arc"]
        x = self.positions()
        act = np.array(sorted(self.active), dtype=int)
        fy = fint[2 * act + 1]
        force = -2.0 * fy.sum()
        if eps == 0:
            a = 0.0
        else:
            k = int(np.max(np.flatnonzero(np.isin(arc, act))))
            a = 0.5 * (x[arc[k], 0] + x[arc[min(k + 1, len(arc) - 1)], 0])
        area = geo.wdet.sum()
        isyy = np.sum(geo.wdet * self.stress[..., 1])
        mean = -isyy / area
        pl = np.sum(geo.wdet * (self.ebar > 0)) / area
        qmax = float(np.max(self.mat.von_mises(self.stress)))
        if self.kin == "small":
            ref = np.sum(fy * self.nodes[act, 1])
        else:
            ref = -0.5 * force * R * (1 - eps)
        mism = (isyy - ref) / abs(ref) if ref != 0 else 0.0
        return [eps, force, a, mean, pl, qmax, area, mism, mism_start, len(act), its, passes]


def write_csv(path, cols, rows):
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(cols)
        for r in rows:
            w.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in r])


def read_csv(path):
    with open(path) as f:
        rd = csv.DictReader(f)
        cols = {k: [] for k in rd.fieldnames}
        for row in rd:
            for k in cols:
                cols[k].append(float(row[k]))
    return {k: np.array(v) for k, v in cols.items()}
