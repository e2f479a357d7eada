"""T6 element and material laws for the finite-element reference (disc_fem.py).

The quadratic 6-node triangle with its 3-point Gauss rule; Geometry, the shape-function
gradients, quadrature weights and B (or mean-dilatation B-bar) matrices of one mesh
configuration; Material, the plane-strain elastic and von Mises (linear isotropic
hardening, radial return, consistent tangent) laws with the disc's Young's modulus and
Poisson's ratio; and the polar rotation of the old stress of the "rotated" kinematics.
The equations are in the docstring of disc_fem.py. Voigt order: strain (xx, yy,
gamma_xy, zz), stress (xx, yy, xy, zz).
Units: SI (m, Pa; strains dimensionless).
"""

import numpy as np

YOUNG = 10e6
POISSON = 0.45

_QP = np.array([[1 / 6, 1 / 6], [2 / 3, 1 / 6], [1 / 6, 2 / 3]])
QW = np.full(3, 1 / 6)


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
        self.wdet = QW[None, :] * det  # (ne, nq)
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
