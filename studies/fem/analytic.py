"""Analytic references for the finite-element disc (disc_fem.py): Johnson's
plane-strain cylinder between two flat plates (plate force against nominal strain) and
plane-strain Hertz line contact (contact half-width; the largest von Mises stress on the
load axis, with or without the disc's far field).
Units: SI (m, Pa; plate forces in N per metre of thickness; strains dimensionless).
"""

import math

import numpy as np
from scipy.optimize import brentq

from element import POISSON, YOUNG
from mesh import D, R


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

