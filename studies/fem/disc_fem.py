#!/usr/bin/env python3
"""Finite-element reference: diametrical compression of one disc between two rigid plates.

What it computes
----------------
A disc of diameter D = 0.06 m (plane strain, E = 10 MPa, nu = 0.45) is squeezed between
two rigid, frictionless, unilateral (Signorini) plates. The bottom plate is fixed at
y = 0 and the top plate, at y = D at the start, moves down; the nominal strain is
eps = (top-plate travel)/D, from 0 to eps_max (default 0.17). Quasi-statically, and with
no friction, the problem is symmetric about the disc's horizontal and vertical diameters:
the disc centre stays midway between the plates, so moving the top plate by eps*D with
the bottom one fixed is the same deformation, up to a rigid translation by eps*D/2, as
moving both plates towards the centre by eps*D/2. The script therefore models the
quarter disc x >= 0, y >= 0 (origin at the disc centre, radius R = D/2) with
u_x = 0 on x = 0, u_y = 0 on y = 0, and a plate at y = R (1 - eps).

Per load increment it reports
* force_N_per_m: the plate force P of the full disc (N per metre of thickness,
  compressive positive) = 2 x the contact reaction of the quarter;
* contact_half_width_m: the half-width a of the contact, midway between the outermost
  boundary node in contact and the next boundary node (resolution: half a node spacing);
* mean_stress_yy_Pa: the area-averaged -sigma_yy, (1/A) * integral(-sigma_yy dA), over
  the current area A ("updated", "rotated") or the reference area ("small");
* plastic_area_fraction: the area fraction of quadrature points with ebar_p > 0.
With --diag it also writes, per increment, the largest von Mises stress (at the
quadrature points), the current area, the number of contact nodes, Newton iterations,
active-set passes and two relative mismatches of the equilibrium identity
integral(sigma_yy dA) = sum_a f_y,a y_a over the contact nodes (f_y their reactions):
  identity_mismatch: for "updated"/"rotated" against -P h/4 on the quarter with the
    integral over the end-of-increment mesh (h = D(1-eps), the current plate distance);
    for "small" with the reference heights Y_a;
  identity_mismatch_start: the discrete identity on the mesh the increment was solved
    on, which holds to round-off at equilibrium.

Units: SI throughout (m, Pa, N/m).

Discretisation
--------------
* Quadratic 6-node triangles (T6), isoparametric (mid-side nodes on the circle), 3-point
  Gauss rule, on an unstructured mesh graded towards the contact arc (the part of the
  circle within 50 degrees of the pole, wider than any contact reached here). Element
  edge length h(p) = s * min(h_c + g d, h_max), d the distance to that arc,
  h_c = D/100, g = 0.25, h_max = R/7.5 at level 1 and s = 2^(1 - level): each level
  halves every element size (level 3: h_c = D/400). The mesh comes from a force-
  equilibrium smoothing of a Delaunay triangulation (Persson & Strang's distmesh),
  seeded deterministically.
* Volumetric strain: "bbar" (default) is the mean-dilatation B-bar (P2/P0, free of
  volumetric locking): the in-plane dilatation theta = tr(grad du) of each quadrature
  point is replaced by its element mean theta_bar in the 3D volumetric part,
  eps_bar = eps + (theta_bar - theta)/3 (1, 1, 1) over (xx, yy, zz), so eps_zz = 0 holds
  in the element mean and the 3D deviator of eps is kept pointwise; "standard" uses
  sym grad du with eps_zz = 0 at every point.
* Materials (Voigt strain (xx, yy, gamma_xy, zz), stress (xx, yy, xy, zz)); with
  d eps_zz = 0 these are mpmcd's plane-strain laws:
  - elastic: d sigma = lambda tr(d eps) 1 + 2 mu d eps;
  - j2: von Mises with linear isotropic hardening, sigma_yield = sigma_y + H ebar_p;
    radial return in the 3D deviatoric space with sigma_zz kept: trial
    sigma_tr = sigma_n + C:d eps, s_tr = dev sigma_tr (its zz entry reset to
    -(s_xx + s_yy)), q_tr = sqrt(3/2 s_tr:s_tr), f = q_tr - sigma_yield(ebar_p);
    if f > 0: dgamma = f/(3 mu + H), sigma = sigma_tr - 3 mu dgamma s_tr/q_tr,
    ebar_p += dgamma; consistent tangent K 1x1 + 2 mu beta I_dev - 2 mu gbar n x n,
    beta = 1 - 3 mu dgamma/q_tr, gbar = 3 mu/(3 mu + H) - (1 - beta), n = s_tr/|s_tr|
    (mpmcd's definitions; mpmcd uses the in-plane rows and columns, the zz ones enter
    here through eps_bar_zz).
* Kinematics:
  - small: geometrically linear; strains from the reference mesh, gap
    g = y_plate - (Y + u_y) on the reference geometry plus displacement;
  - updated: incremental updated Lagrangian, hypo-elastic/plastic without stress
    rotation: in each increment the strain increment is sym grad(du) on the mesh at the
    start of the increment, sigma_{n+1} = update(sigma_n, d eps), the internal force is
    integral(B^T sigma_{n+1} dA) on that mesh, and after convergence the nodes move by du;
  - rotated: as updated, with the old stress first rotated by the polar rotation of
    F = I + grad du (sigma <- R sigma R^T, sigma_zz unchanged); the Newton matrix omits
    the rotation's derivative.
* Contact: node-to-plane on every node of the circular boundary, active set: contact
  nodes have u_y prescribed to put them on the plate; a node whose reaction turns tensile
  is released, a free node that penetrates is added, until both hold.
* Per increment and active set: Newton on the free degrees of freedom with the
  consistent tangent, sparse LU (SuperLU), converged when the residual's largest entry is
  below 1e-10 of the largest internal nodal force (elastic steps: one solve, checked).
  A full Newton step that overshoots (the directional derivative d.r(du + d) above half
  of |d.r(du)|) is cut back by regula falsi on that derivative: the increment is the
  minimiser of a convex incremental potential along d.

How to run
----------
  export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
  python3 studies/fem/disc_fem.py --material elastic --kinematics updated --level 3 \\
      --out docs/reference/disc_fem_elastic_updated.csv
  python3 studies/fem/disc_fem.py --material j2 --sigma-y 0.4e6 --hardening 1e6 \\
      --kinematics updated --level 3 --out docs/reference/disc_fem_j2_H1MPa_updated.csv
  python3 studies/fem/disc_fem.py --report docs/reference    # tables of the README
Options: --eps-max, --steps (increments to eps_max; default 340 per 0.17), --sample
(output spacing of eps, default 0.0025), --volumetric {bbar,standard}, --diag PATH.
Runtime (one core, 340 increments): level 3 (6,291 elements, 25,720 unknowns) about
70 s elastic small, 140 s elastic updated, 7-10 min J2; level 2 (1,485 elements)
20-80 s; level 1 (337 elements) 2-17 s. studies/fem/run_all.sh regenerates every
committed result (about 50 minutes).
"""

import argparse
import csv
import math
import os
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import brentq
from scipy.spatial import Delaunay

D = 0.06
R = D / 2
YOUNG = 10e6
POISSON = 0.45
CONTACT_ARC = math.radians(50.0)
COLUMNS = ["eps", "force_N_per_m", "contact_half_width_m", "mean_stress_yy_Pa",
           "plastic_area_fraction"]
DIAG_COLUMNS = ["eps", "force_N_per_m", "contact_half_width_m", "mean_stress_yy_Pa",
                "plastic_area_fraction", "max_von_mises_Pa", "area_m2",
                "identity_mismatch", "identity_mismatch_start", "contact_nodes",
                "newton_iterations", "active_set_passes"]


# ----------------------------------------------------------------------------- mesh

def quarter_sdf(p):
    """Signed distance (approximate at the corners) to the quarter disc x, y >= 0, r <= R."""
    r = np.hypot(p[:, 0], p[:, 1])
    return np.maximum.reduce([r - R, -p[:, 0], -p[:, 1]])


def contact_arc_distance(p):
    """Distance from p to the arc of the circle within CONTACT_ARC of the pole (0, R)."""
    phi = np.arctan2(p[:, 0], p[:, 1])
    r = np.hypot(p[:, 0], p[:, 1])
    end = R * np.array([math.sin(CONTACT_ARC), math.cos(CONTACT_ARC)])
    d_end = np.hypot(p[:, 0] - end[0], p[:, 1] - end[1])
    return np.where(phi <= CONTACT_ARC, np.abs(R - r), d_end)


def mesh_size(level):
    """(h_c, g, h_max) of the element-size function at a mesh level (1 = coarsest)."""
    s = 2.0 ** (1 - level)
    return s * D / 100, s * 0.25, s * R / 7.5


def distmesh(fd, fh, h0, pfix, seed=1, maxit=3000):
    """Persson & Strang's distmesh2d: points and Delaunay triangles of {fd < 0}, edge
    lengths following fh (relative), h0 the smallest one."""
    rng = np.random.default_rng(seed)
    geps, ttol, fscale, dt, dptol = 1e-3 * h0, 0.1, 1.2, 0.2, 1e-3
    deps = math.sqrt(np.finfo(float).eps) * h0
    xs = np.arange(0.0, R + h0, h0)
    ys = np.arange(0.0, R + h0, h0 * math.sqrt(3) / 2)
    x, y = np.meshgrid(xs, ys)
    x[1::2, :] += h0 / 2
    p = np.column_stack([x.ravel(), y.ravel()])
    p = p[fd(p) < -geps]
    r0 = 1.0 / fh(p) ** 2
    p = p[rng.random(len(p)) < r0 / r0.max()]
    keep = np.min(np.linalg.norm(p[:, None, :] - pfix[None, :, :], axis=2), axis=1) > 0.5 * h0
    p = np.vstack([pfix, p[keep]])
    nfix = len(pfix)
    pold = np.full_like(p, np.inf)
    t = bars = None
    for _ in range(maxit):
        if np.max(np.linalg.norm(p - pold, axis=1)) / h0 > ttol:
            pold = p.copy()
            t = Delaunay(p).simplices
            t = t[fd(p[t].mean(axis=1)) < -geps]
            e = np.sort(np.vstack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
            bars = np.unique(e, axis=0)
        bv = p[bars[:, 0]] - p[bars[:, 1]]
        length = np.linalg.norm(bv, axis=1)
        hb = fh(0.5 * (p[bars[:, 0]] + p[bars[:, 1]]))
        l0 = hb * fscale * math.sqrt(np.sum(length ** 2) / np.sum(hb ** 2))
        force = np.maximum(l0 - length, 0.0)
        fv = (force / length)[:, None] * bv
        ftot = np.zeros_like(p)
        np.add.at(ftot, bars[:, 0], fv)
        np.add.at(ftot, bars[:, 1], -fv)
        ftot[:nfix] = 0.0
        p = p + dt * ftot
        d = fd(p)
        out = d > 0
        if np.any(out):
            q = p[out]
            gx = (fd(q + [deps, 0.0]) - d[out]) / deps
            gy = (fd(q + [0.0, deps]) - d[out]) / deps
            p[out] -= (d[out] / (gx ** 2 + gy ** 2))[:, None] * np.column_stack([gx, gy])
        inside = d < -geps
        if np.max(np.linalg.norm(dt * ftot[inside], axis=1)) / h0 < dptol:
            break
    t = Delaunay(p).simplices
    t = t[fd(p[t].mean(axis=1)) < -geps]
    return p, t


def build_mesh(level):
    """T6 mesh of the quarter disc: nodes (n, 2), elements (ne, 6) ordered
    (v0, v1, v2, m01, m12, m20) counter-clockwise, and the boundary node sets."""
    hc, g, hmax = mesh_size(level)

    def fh(p):
        return np.minimum(hc + g * contact_arc_distance(p), hmax)

    pfix = np.array([[0.0, 0.0], [R, 0.0], [0.0, R]])
    p, t = distmesh(quarter_sdf, fh, hc, pfix)
    used = np.unique(t)
    remap = -np.ones(len(p), dtype=int)
    remap[used] = np.arange(len(used))
    p, t = p[used].copy(), remap[t]
    # Counter-clockwise vertices.
    a = p[t[:, 1]] - p[t[:, 0]]
    b = p[t[:, 2]] - p[t[:, 0]]
    cw = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0] < 0
    t[cw] = t[cw][:, [0, 2, 1]]
    # Boundary edges: snap their vertices onto the boundary piece they lie on.
    e = np.sort(np.vstack([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    ue, inv, cnt = np.unique(e, axis=0, return_inverse=True, return_counts=True)
    bedges = ue[cnt == 1]
    tol = 1e-6 * hc
    for v in np.unique(bedges):
        x, y = p[v]
        r = math.hypot(x, y)
        if abs(x) < tol:
            p[v, 0] = 0.0
        if abs(y) < tol:
            p[v, 1] = 0.0
        if abs(r - R) < tol:
            if abs(x) < tol:
                p[v] = [0.0, R]
            elif abs(y) < tol:
                p[v] = [R, 0.0]
            else:
                p[v] *= R / r
    nv = len(p)
    # Mid-side nodes, one per unique edge; on the circle they sit at mid-angle.
    inv = inv.ravel()
    ne = len(t)
    mid = p[ue].mean(axis=1)
    on_arc = np.abs(np.hypot(p[ue, 0], p[ue, 1]) - R) < 1e-12 * R
    arc_edge = (cnt == 1) & on_arc.all(axis=1)
    mid[arc_edge] *= (R / np.hypot(mid[arc_edge, 0], mid[arc_edge, 1]))[:, None]
    nodes = np.vstack([p, mid])
    mids = nv + inv.reshape(3, ne).T  # edges (0,1), (1,2), (2,0)
    elems = np.column_stack([t, mids])
    x, y = nodes[:, 0], nodes[:, 1]
    rr = np.hypot(x, y)
    sets = {
        "x0": np.flatnonzero(np.abs(x) < 1e-14 * R),
        "y0": np.flatnonzero(np.abs(y) < 1e-14 * R),
    }
    arc = np.flatnonzero(np.abs(rr - R) < 1e-12 * R)
    arc = arc[np.argsort(np.arctan2(x[arc], y[arc]))]  # from the pole outwards
    sets["arc"] = arc
    return nodes, elems, sets


def mesh_quality(nodes, elems):
    """Smallest and mean of the triangles' smallest angles (degrees), on the vertices."""
    p = nodes[elems[:, :3]]
    angs = []
    for i in range(3):
        u = p[:, (i + 1) % 3] - p[:, i]
        v = p[:, (i + 2) % 3] - p[:, i]
        c = np.sum(u * v, axis=1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        angs.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
    m = np.min(np.array(angs), axis=0)
    return m.min(), m.mean()


# --------------------------------------------------------------------- elements

_QP = np.array([[1 / 6, 1 / 6], [2 / 3, 1 / 6], [1 / 6, 2 / 3]])
_QW = np.full(3, 1 / 6)


def _t6_dn(xi, eta):
    l1 = 1.0 - xi - eta
    dxi = [-(4 * l1 - 1), 4 * xi - 1, 0.0, 4 * (l1 - xi), 4 * eta, -4 * eta]
    deta = [-(4 * l1 - 1), 0.0, 4 * eta - 1, -4 * xi, 4 * xi, 4 * (l1 - eta)]
    return np.column_stack([dxi, deta])


DN_REF = np.array([_t6_dn(*q) for q in _QP])  # (nq, 6, 2)


class Geometry:
    """Shape-function gradients, weights and the B (or B-bar) matrices of one mesh
    configuration x; `serial` tells configurations apart."""

    count = 0

    def __init__(self, x, elems, bbar):
        Geometry.count += 1
        self.serial = Geometry.count
        xe = x[elems]  # (ne, 6, 2)
        jac = np.einsum("qak,eai->eqik", DN_REF, xe)  # dx_i/dxi_k
        det = jac[..., 0, 0] * jac[..., 1, 1] - jac[..., 0, 1] * jac[..., 1, 0]
        if np.any(det <= 0):
            raise RuntimeError("inverted element (det J <= 0)")
        jinv = np.empty_like(jac)
        jinv[..., 0, 0] = jac[..., 1, 1] / det
        jinv[..., 1, 1] = jac[..., 0, 0] / det
        jinv[..., 0, 1] = -jac[..., 0, 1] / det
        jinv[..., 1, 0] = -jac[..., 1, 0] / det
        g = np.einsum("qak,eqki->eqai", DN_REF, jinv)  # dN_a/dx_i
        self.wdet = _QW[None, :] * det  # (ne, nq)
        ne, nq = det.shape
        # Strain rows (xx, yy, gamma_xy, zz) of the 12 element dofs (a, i) interleaved.
        b = np.zeros((ne, nq, 4, 12))
        b[:, :, 0, 0::2] = g[..., 0]
        b[:, :, 1, 1::2] = g[..., 1]
        b[:, :, 2, 0::2] = g[..., 1]
        b[:, :, 2, 1::2] = g[..., 0]
        if bbar:
            # Mean dilatation: theta -> its element mean in the 3D volumetric part,
            # eps_bar = eps + (theta_bar - theta)/3 (1, 1, 0, 1).
            div = g.reshape(ne, nq, 12)
            mean = np.einsum("eq,eqj->ej", self.wdet, div) / self.wdet.sum(axis=1)[:, None]
            corr = (mean[:, None, :] - div) / 3.0
            b[:, :, 0, :] += corr
            b[:, :, 1, :] += corr
            b[:, :, 3, :] += corr
        self.b = b
        self.grad = g

    def grad_u(self, du_e):
        """Displacement-increment gradient d du_i/dx_j at the quadrature points."""
        return np.einsum("eai,eqaj->eqij", du_e, self.grad)


# --------------------------------------------------------------------- materials

class Material:
    """Plane-strain elastic or von Mises (linear isotropic hardening) law, vectorised
    over quadrature points. Stress arrays are (..., 4): xx, yy, xy, zz."""

    def __init__(self, young, poisson, sigma_y=None, hardening=0.0):
        self.lam = young * poisson / ((1 + poisson) * (1 - 2 * poisson))
        self.mu = young / (2 * (1 + poisson))
        self.k = self.lam + 2 * self.mu / 3
        self.sigma_y = sigma_y
        self.h = hardening
        l, m = self.lam, self.mu
        # Voigt order (xx, yy, gamma_xy, zz).
        self.c = np.array([[l + 2 * m, l, 0.0, l], [l, l + 2 * m, 0.0, l],
                           [0.0, 0.0, m, 0.0], [l, l, 0.0, l + 2 * m]])

    @property
    def plastic(self):
        return self.sigma_y is not None

    def increment(self, de):
        """Elastic stress increment of a tensor strain increment de (..., 4: xx, yy, xy, zz);
        de_zz = 0 is plane strain."""
        tr = de[..., 0] + de[..., 1] + de[..., 3]
        l, m = self.lam, self.mu
        return np.stack([l * tr + 2 * m * de[..., 0], l * tr + 2 * m * de[..., 1],
                         2 * m * de[..., 2], l * tr + 2 * m * de[..., 3]], axis=-1)

    def update(self, s_old, eb_old, de):
        """(stress, ebar_p, Voigt tangent (..., 4, 4)) after the increment de."""
        trial = s_old + self.increment(de)
        shape = de.shape[:-1]
        tang = np.broadcast_to(self.c, shape + (4, 4)).copy()
        if not self.plastic:
            return trial, eb_old, tang
        p = (trial[..., 0] + trial[..., 1] + trial[..., 3]) / 3
        s = trial.copy()
        s[..., 0] -= p
        s[..., 1] -= p
        s[..., 3] = -(s[..., 0] + s[..., 1])
        ss = s[..., 0] ** 2 + s[..., 1] ** 2 + s[..., 3] ** 2 + 2 * s[..., 2] ** 2
        q = np.sqrt(1.5 * ss)
        f = q - (self.sigma_y + self.h * eb_old)
        pl = f > 0
        new = trial
        eb = eb_old.copy()
        if np.any(pl):
            mu, h, k = self.mu, self.h, self.k
            qp, sp_ = q[pl], s[pl]
            dg = f[pl] / (3 * mu + h)
            ratio = 3 * mu * dg / qp
            new = trial.copy()
            new[pl] = trial[pl] - ratio[:, None] * sp_
            eb[pl] += dg
            beta = 1 - ratio
            gbar = 3 * mu / (3 * mu + h) - ratio
            n = sp_ / np.sqrt(ss[pl])[:, None]  # (xx, yy, xy, zz)
            dpl = np.zeros((len(qp), 4, 4))
            normal = [0, 1, 3]
            for i in normal:
                for j in normal:
                    dpl[:, i, j] = k + 2 * mu * beta * ((2 / 3) if i == j else (-1 / 3))
            dpl[:, 2, 2] = mu * beta
            dpl -= (2 * mu * gbar)[:, None, None] * n[:, :, None] * n[:, None, :]
            tang[pl] = dpl
        return new, eb, tang

    def von_mises(self, s):
        p = (s[..., 0] + s[..., 1] + s[..., 3]) / 3
        return np.sqrt(1.5 * ((s[..., 0] - p) ** 2 + (s[..., 1] - p) ** 2
                              + (s[..., 3] - p) ** 2 + 2 * s[..., 2] ** 2))


def rotate_stress(s, gu):
    """Old stress rotated by the polar rotation of F = I + gu (in-plane; zz kept)."""
    f00, f01 = 1 + gu[..., 0, 0], gu[..., 0, 1]
    f10, f11 = gu[..., 1, 0], 1 + gu[..., 1, 1]
    ang = np.arctan2(f10 - f01, f00 + f11)
    c, si = np.cos(ang), np.sin(ang)
    sxx, syy, sxy = s[..., 0], s[..., 1], s[..., 2]
    out = s.copy()
    out[..., 0] = c * c * sxx - 2 * c * si * sxy + si * si * syy
    out[..., 1] = si * si * sxx + 2 * c * si * sxy + c * c * syy
    out[..., 2] = c * si * (sxx - syy) + (c * c - si * si) * sxy
    return out


# ------------------------------------------------------------------------ solver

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
        ne, nq = len(self.elems), len(_QW)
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
            cons = np.unique(np.concatenate([2 * self.sets["x0"], 2 * self.sets["y0"] + 1,
                                             2 * act + 1]))
            free = np.setdiff1d(np.arange(self.ndof), cons)
            du[self.sets["x0"], 0] = 0.0
            du[self.sets["y0"], 1] = 0.0
            du[act, 1] = y_plate - x[act, 1]
            key = (tuple(act), geo.serial)
            flat = du.reshape(-1)
            s, eb, tang, fint = self._evaluate(du, geo)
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
                total_it += 1
                base = flat[free].copy()
                flat[free] = base + d
                s, eb, tang, fint = self._evaluate(du, geo)
                if linear_k:
                    continue
                # Line search on the directional derivative g(alpha) = d . r(du + alpha d)
                # (Illinois regula falsi), taken when the full step overshoots.
                g0 = d @ r
                g1 = d @ fint[free]
                if g1 > 0.5 * abs(g0):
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
            else:
                raise RuntimeError("Newton did not converge")
            # Active-set check.
            fy = fint[2 * arc + 1]
            ynew = x[arc, 1] + du[arc, 1]
            in_set = np.isin(arc, act)
            pen = (~in_set) & (ynew - y_plate > 1e-12 * R)
            fmax = max(np.max(np.abs(fy[in_set])), 1e-30)
            tens = in_set & (fy > 1e-9 * fmax)
            if not pen.any() and not tens.any():
                break
            new = set(self.active) | set(arc[pen].tolist())
            new -= set(arc[tens].tolist())
            if frozenset(new) in seen:
                # Cycling: release only the most tensile node, add the penetrating ones.
                new = set(self.active) | set(arc[pen].tolist())
                if tens.any():
                    worst = arc[tens][np.argmax(fy[tens])]
                    new.discard(int(worst))
            seen.add(frozenset(self.active))
            self.active = new
            if passes > 60:
                raise RuntimeError("active set did not settle")
        return du, s, eb, fint, total_it, passes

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


# ------------------------------------------------------------------------ report

def johnson_force(eps, young=YOUNG, nu=POISSON):
    """Plate force P (N/m) of Johnson's plane-strain cylinder between two flat plates for
    the total approach delta = eps D: delta = 2P(1-nu^2)/(pi E) (2 ln(4R/a) - 1),
    a = sqrt(4 P R (1-nu^2)/(pi E))."""
    es = young / (1 - nu ** 2)
    delta = eps * D

    def f(p):
        a = math.sqrt(4 * p * R / (math.pi * es))
        return 2 * p / (math.pi * es) * (2 * math.log(4 * R / a) - 1) - delta

    return brentq(f, 1e-9, 1e6, xtol=1e-12, rtol=1e-14)


def eps_of_force(p, young=YOUNG, nu=POISSON):
    """Johnson's nominal strain delta/D for the plate force p (N/m)."""
    a = hertz_half_width(p, young, nu)
    return 2 * p * (1 - nu ** 2) / (math.pi * young) * (2 * math.log(4 * R / a) - 1) / D


def hertz_half_width(p, young=YOUNG, nu=POISSON):
    return math.sqrt(4 * p * R * (1 - nu ** 2) / (math.pi * young))


def hertz_max_von_mises(p, nu=POISSON, far_field=True):
    """Largest von Mises stress on the load axis under the plate for a plate force p:
    plane-strain Hertz line contact (McEwen: p0 = 2p/(pi a), sigma_x, sigma_z along the
    depth z) and, with far_field, the rest of the disc's (Brazilian) solution near that
    contact, a uniform horizontal tension p/(pi R); sigma_out = nu (sigma_x + sigma_z).
    Returns (q_max, depth of it / a)."""
    a = hertz_half_width(p)
    p0 = 2 * p / (math.pi * a)
    z = np.linspace(0.0, 3.0, 30001)
    sx = -p0 * ((1 + 2 * z ** 2) / np.sqrt(1 + z ** 2) - 2 * z)
    if far_field:
        sx = sx + p / (math.pi * R)
    sz = -p0 / np.sqrt(1 + z ** 2)
    sy = nu * (sx + sz)
    q = np.sqrt(0.5 * ((sx - sz) ** 2 + (sz - sy) ** 2 + (sy - sx) ** 2))
    i = int(np.argmax(q))
    return q[i], z[i]


def interp(x, xs, ys):
    return float(np.interp(x, xs, ys))


def report(ref):
    """Prints the tables of docs/reference/README.md from the CSVs under ref."""
    def path(name):
        return os.path.join(ref, name)

    checkpoints = [0.02, 0.05, 0.10, 0.14, 0.16]
    runs = [("elastic", "updated"), ("elastic", "small"), ("j2_H0", "updated"),
            ("j2_H1MPa", "updated"), ("j2_H3MPa", "updated"), ("j2_H1MPa", "small")]
    print("## headline: P (N/m) and mean -sigma_yy (kPa)")
    print("| run | " + " | ".join(f"eps={e:g}" for e in checkpoints) + " |")
    print("|---|" + "---|" * len(checkpoints))
    data = {}
    for mat, kin in runs:
        f = path(f"disc_fem_{mat}_{kin}.csv")
        if not os.path.exists(f):
            continue
        d = read_csv(f)
        data[(mat, kin)] = d
        cells = [f"{interp(e, d['eps'], d['force_N_per_m']):.1f} / "
                 f"{interp(e, d['eps'], d['mean_stress_yy_Pa']) / 1e3:.2f}"
                 for e in checkpoints]
        print(f"| {mat} {kin} | " + " | ".join(cells) + " |")

    print("\n## mesh convergence: P (N/m) per level, relative to the finest")
    for mat in ["elastic", "j2_H0", "j2_H1MPa"]:
        levels = []
        for lv in (1, 2, 3):
            f = path(f"convergence/disc_fem_{mat}_updated_level{lv}.csv")
            if lv == 3:
                f = path(f"disc_fem_{mat}_updated.csv")
            if os.path.exists(f):
                levels.append((lv, read_csv(f)))
        if len(levels) < 2:
            continue
        fin = levels[-1][1]
        print(f"\n{mat} updated")
        print("| level | h_c | " + " | ".join(f"eps={e:g}" for e in checkpoints) + " |")
        print("|---|---|" + "---|" * len(checkpoints))
        for lv, d in levels:
            cells = []
            for e in checkpoints:
                p = interp(e, d["eps"], d["force_N_per_m"])
                pf = interp(e, fin["eps"], fin["force_N_per_m"])
                cells.append(f"{p:.1f} ({100 * (p - pf) / pf:+.2f}%)" if lv < 3 else f"{p:.1f}")
            print(f"| {lv} | D/{100 * 2 ** (lv - 1)} | " + " | ".join(cells) + " |")

    def compare(title, pairs):
        """P and mean stress of each (label, file, base file) relative to the base."""
        rows = [(lab, path(f), path(g)) for lab, f, g in pairs
                if os.path.exists(path(f)) and os.path.exists(path(g))]
        if not rows:
            return
        print(f"\n## {title}: P and mean -sigma_yy relative to the base run")
        print("| run | " + " | ".join(f"eps={e:g}" for e in checkpoints) + " |")
        print("|---|" + "---|" * len(checkpoints))
        for lab, f, g in rows:
            d, b = read_csv(f), read_csv(g)
            cells = []
            for e in checkpoints:
                dp = interp(e, d["eps"], d["force_N_per_m"]) / interp(e, b["eps"], b["force_N_per_m"]) - 1
                ds = (interp(e, d["eps"], d["mean_stress_yy_Pa"])
                      / interp(e, b["eps"], b["mean_stress_yy_Pa"]) - 1)
                cells.append(f"{100 * dp:+.2f}% / {100 * ds:+.2f}%")
            print(f"| {lab} | " + " | ".join(cells) + " |")

    compare("locking check (standard = sym grad du, base = B-bar)", [
        ("elastic small level 3", "convergence/disc_fem_elastic_small_standard.csv",
         "disc_fem_elastic_small.csv"),
        ("J2 H=0 updated level 2", "convergence/disc_fem_j2_H0_updated_level2_standard.csv",
         "convergence/disc_fem_j2_H0_updated_level2.csv")])
    compare("increment size (J2 H=1 MPa updated, level 2, base 340 increments)", [
        ("170 increments", "convergence/disc_fem_j2_H1MPa_updated_level2_steps170.csv",
         "convergence/disc_fem_j2_H1MPa_updated_level2.csv"),
        ("680 increments", "convergence/disc_fem_j2_H1MPa_updated_level2_steps680.csv",
         "convergence/disc_fem_j2_H1MPa_updated_level2.csv")])
    compare("stress rotation (rotated vs updated, level 2)", [
        ("elastic", "convergence/disc_fem_elastic_rotated_level2.csv",
         "convergence/disc_fem_elastic_updated_level2.csv"),
        ("J2 H=1 MPa", "convergence/disc_fem_j2_H1MPa_rotated_level2.csv",
         "convergence/disc_fem_j2_H1MPa_updated_level2.csv")])

    print("\n## Johnson (plane strain) vs FEM, elastic")
    print("| eps | P Johnson | P small (diff) | P updated (diff) | a Hertz(P_J) | a small |")
    print("|---|---|---|---|---|---|")
    for e in [0.0025, 0.005, 0.01, 0.015, 0.02]:
        pj = johnson_force(e)
        cells = [f"{e:g}", f"{pj:.2f}"]
        for kin in ("small", "updated"):
            d = data.get(("elastic", kin))
            p = interp(e, d["eps"], d["force_N_per_m"])
            cells.append(f"{p:.2f} ({100 * (p - pj) / pj:+.2f}%)")
        d = data[("elastic", "small")]
        cells.append(f"{hertz_half_width(pj) * 1e3:.3f} mm")
        cells.append(f"{interp(e, d['eps'], d['contact_half_width_m']) * 1e3:.3f} mm")
        print("| " + " | ".join(cells) + " |")

    print("\n## equilibrium identity: max |mismatch| over increments (diag files)")
    for mat, kin in runs:
        f = path(f"diag/disc_fem_{mat}_{kin}_diag.csv")
        if os.path.exists(f):
            d = read_csv(f)
            m = np.abs(d["identity_mismatch"][1:])
            m0 = np.abs(d["identity_mismatch_start"][1:])
            i = int(np.argmax(m))
            print(f"{mat} {kin}: vs P h/4: max {m.max():.2e} (at eps {d['eps'][1:][i]:.4f}), "
                  f"at eps 0.05/0.10/0.16 " + "/".join(
                      f"{interp(e, d['eps'], d['identity_mismatch']):+.2e}"
                      for e in (0.05, 0.10, 0.16))
                  + f"; discrete identity on the solved mesh: max {m0.max():.1e}")

    print("\n## small vs updated (P and mean stress, updated relative to small)")
    for mat in ["elastic", "j2_H1MPa"]:
        a, b = data.get((mat, "small")), data.get((mat, "updated"))
        if a is None or b is None:
            continue
        for e in [0.05, 0.10, 0.16]:
            ps, pu = interp(e, a["eps"], a["force_N_per_m"]), interp(e, b["eps"], b["force_N_per_m"])
            ss = interp(e, a["eps"], a["mean_stress_yy_Pa"])
            su = interp(e, b["eps"], b["mean_stress_yy_Pa"])
            print(f"{mat} eps {e:g}: P small {ps:.1f} updated {pu:.1f} ({100 * (pu - ps) / ps:+.2f}%);"
                  f" mean syy small {ss / 1e3:.2f} kPa updated {su / 1e3:.2f} kPa "
                  f"({100 * (su - ss) / ss:+.2f}%)")

    print("\n## elastic-plastic departure: 3% below the elastic curve (per increment)")

    def first_crossing(x, y, level):
        """Linearly interpolated x where y first reaches level (None if never)."""
        k = np.flatnonzero(y >= level)
        if len(k) == 0:
            return None
        k = int(k[0])
        if k == 0:
            return float(x[0])
        return float(x[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (x[k] - x[k - 1]))

    for kin in ("updated", "small"):
        fe = path(f"diag/disc_fem_elastic_{kin}_diag.csv")
        for mat in ["j2_H0", "j2_H1MPa", "j2_H3MPa"]:
            fp = path(f"diag/disc_fem_{mat}_{kin}_diag.csv")
            if not (os.path.exists(fe) and os.path.exists(fp)):
                continue
            el, pl = read_csv(fe), read_csv(fp)
            eps = pl["eps"][1:]
            cells = []
            for col, lab in (("mean_stress_yy_Pa", "mean stress"), ("force_N_per_m", "P")):
                rel = 1 - pl[col][1:] / np.interp(eps, el["eps"], el[col])
                e3 = first_crossing(eps, rel, 0.03)
                if e3 is None:
                    cells.append(f"{lab}: none")
                    continue
                cells.append(f"{lab}: eps {e3:.4f}, mean syy "
                             f"{interp(e3, pl['eps'], pl['mean_stress_yy_Pa']) / 1e3:.1f} kPa, "
                             f"P {interp(e3, pl['eps'], pl['force_N_per_m']):.0f} N/m")
            k = np.flatnonzero(pl["plastic_area_fraction"] > 0)
            if len(k):
                k = int(k[0])
                cells.append(f"first plastic point in the increment to eps {pl['eps'][k]:.4f} "
                             f"(mean syy {pl['mean_stress_yy_Pa'][k - 1] / 1e3:.1f}-"
                             f"{pl['mean_stress_yy_Pa'][k] / 1e3:.1f} kPa)")
            print(f"{mat} {kin}: " + "; ".join(cells))
    print("\nby mesh level (outputs every 0.0025, updated kinematics):")
    for mat in ["j2_H0", "j2_H1MPa"]:
        for lv in (1, 2, 3):
            sfx = f"_updated_level{lv}.csv" if lv < 3 else "_updated.csv"
            sub = "convergence/" if lv < 3 else ""
            fe, fp = path(f"{sub}disc_fem_elastic{sfx}"), path(f"{sub}disc_fem_{mat}{sfx}")
            if not (os.path.exists(fe) and os.path.exists(fp)):
                continue
            el, pl = read_csv(fe), read_csv(fp)
            rel = 1 - pl["mean_stress_yy_Pa"][1:] / el["mean_stress_yy_Pa"][1:]
            e3 = first_crossing(pl["eps"][1:], rel, 0.03)
            k = int(np.flatnonzero(pl["plastic_area_fraction"] > 0)[0])
            print(f"{mat} level {lv}: 3% at eps {e3:.4f}, mean syy "
                  f"{interp(e3, pl['eps'], pl['mean_stress_yy_Pa']) / 1e3:.1f} kPa; "
                  f"first plastic output at eps {pl['eps'][k]:.4f}")
    # Onset of yield from the elastic run's largest von Mises stress.
    for kin in ("updated", "small"):
        f = path(f"diag/disc_fem_elastic_{kin}_diag.csv")
        if os.path.exists(f):
            d = read_csv(f)
            q = d["max_von_mises_Pa"]
            k = int(np.argmax(q >= 0.4e6))
            if q[k] >= 0.4e6 and k > 0:
                e0 = d["eps"][k - 1] + (0.4e6 - q[k - 1]) / (q[k] - q[k - 1]) * (d["eps"][k] - d["eps"][k - 1])
                s0 = interp(e0, d["eps"], d["mean_stress_yy_Pa"])
                p0 = interp(e0, d["eps"], d["force_N_per_m"])
                print(f"elastic {kin}: max von Mises = 0.4 MPa at eps {e0:.5f}, "
                      f"P {p0:.1f} N/m, mean syy {s0 / 1e3:.2f} kPa")
    for far, lab in ((False, "Hertz line contact alone"),
                     (True, "Hertz + the disc's far field p/(pi R)")):
        pj = brentq(lambda p: hertz_max_von_mises(p, far_field=far)[0] - 0.4e6, 1.0, 1e5)
        q, depth = hertz_max_von_mises(pj, far_field=far)
        print(f"{lab}: max von Mises = 0.4 MPa at P = {pj:.0f} N/m (depth {depth:.2f} a, "
              f"a = {hertz_half_width(pj) * 1e3:.3f} mm), i.e. eps {eps_of_force(pj):.4f} "
              f"(Johnson) and nominal 4P/(pi D) = {4 * pj / (math.pi * D) / 1e3:.1f} kPa")


# -------------------------------------------------------------------------- main

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--material", choices=["elastic", "j2"], default="elastic")
    ap.add_argument("--sigma-y", type=float, default=0.4e6, help="J2 yield stress (Pa)")
    ap.add_argument("--hardening", type=float, default=1e6, help="J2 hardening H (Pa)")
    ap.add_argument("--kinematics", choices=["small", "updated", "rotated"], default="updated")
    ap.add_argument("--volumetric", choices=["bbar", "standard"], default="bbar")
    ap.add_argument("--level", type=int, default=3, help="mesh level, h_c = D/(100 2^(level-1))")
    ap.add_argument("--eps-max", type=float, default=0.17)
    ap.add_argument("--steps", type=int, default=None, help="increments (default 2000 eps_max)")
    ap.add_argument("--sample", type=float, default=0.0025, help="output spacing of eps")
    ap.add_argument("--out", default=None, help="CSV of the five output columns")
    ap.add_argument("--diag", default=None, help="CSV of per-increment diagnostics")
    ap.add_argument("--report", metavar="DIR", default=None,
                    help="print the README tables from the CSVs in DIR and exit")
    a = ap.parse_args(argv)
    if a.report:
        report(a.report)
        return 0
    if a.out is None:
        ap.error("--out is required")
    steps = a.steps or int(round(2000 * a.eps_max))
    mat = Material(YOUNG, POISSON, a.sigma_y if a.material == "j2" else None, a.hardening)
    t0 = time.time()
    fem = DiscFEM(a.level, mat, a.kinematics, a.volumetric)
    print(f"{a.material} {a.kinematics} {a.volumetric}: {steps} increments to eps "
          f"{a.eps_max}" + (f", sigma_y {a.sigma_y:g} Pa, H {a.hardening:g} Pa"
                            if a.material == "j2" else ""))
    fem.run(a.eps_max, steps, a.sample, a.out, a.diag)
    print(f"done in {time.time() - t0:.1f} s (cpu {time.process_time():.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
