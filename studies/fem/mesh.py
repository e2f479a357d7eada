"""Mesh of the quarter disc for the finite-element reference (disc_fem.py).

The disc's geometry (diameter D, radius R, the contact arc towards which the mesh is
graded), the signed distance to the quarter disc x, y >= 0, r <= R, the element-size
function of each mesh level, Persson & Strang's distmesh smoothing, and the T6 mesh
(vertices, mid-side nodes on the circle, boundary node sets) with its quality.
Units: lengths in m, angles in radians (mesh_quality reports degrees).
"""

import math

import numpy as np
from scipy.spatial import Delaunay

D = 0.06
R = D / 2
CONTACT_ARC = math.radians(50.0)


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
