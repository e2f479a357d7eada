#!/usr/bin/env python3
"""Where the single disc's mean stress leaves the elastic curve (the paper's Fig. 1).

The paper describes its plastic curves as "linear until sigma_y". Yield starts much
earlier, under the contacts. This script shows it twice, independently of mpmcd:

1. From the committed J2 FEM of this folder (docs/reference/disc_fem_*_updated.csv,
   mesh-converged to 0.1%): the strain and mean stress sigma_yy at which the first
   quadrature point yields (plastic_area_fraction > 0), and where the von Mises curve
   falls 3% below the elastic one (linear interpolation between increments).
2. From plane-strain Hertz contact of a cylinder of radius R = D/2 on a rigid flat
   (Johnson, Contact Mechanics, 1985, sections 4.2 and 5.1): the pressure
   p0 = sqrt(P E* / (pi R)), E* = E / (1 - nu^2), the stresses on the axis under the
   contact, sigma_x = -p0 [(1 + 2 z^2/a^2) / sqrt(1 + z^2/a^2) - 2 z/a],
   sigma_z = -p0 / sqrt(1 + z^2/a^2), sigma_y = nu (sigma_x + sigma_z) (plane strain);
   first yield when their largest von Mises stress equals sigma_y, which fixes p0,
   then P and the disc's mean stress P / D.

Run from the repository root (Python standard library only):  python3 studies/fem/yield_onset.py
"""
import csv
import math

D = 0.06          # disc diameter (m)
E = 10e6          # Young's modulus (Pa)
NU = 0.45         # Poisson's ratio (-)
SIGMA_Y = 0.4e6   # yield stress (Pa)
REF = "docs/reference/"


def load(name):
    with open(REF + name) as f:
        return [
            (float(r["eps"]), float(r["mean_stress_yy_Pa"]), float(r["plastic_area_fraction"]))
            for r in csv.DictReader(f)
        ]


def fem_onsets(plastic, elastic, drop=0.03):
    first = next((e, s) for e, s, a in plastic if a > 0.0)
    prev = None
    for (e, s, _), (_, se, _) in zip(plastic, elastic):
        ratio = s / se if se > 0 else 1.0
        if prev is not None and ratio < 1.0 - drop:
            (e0, s0, r0) = prev
            t = (r0 - (1.0 - drop)) / (r0 - ratio)
            return first, (e0 + t * (e - e0), s0 + t * (s - s0))
        prev = (e, s, ratio)
    return first, None


def hertz_first_yield():
    worst = 0.0
    for k in range(1, 4001):
        z = k * 1e-3  # z / a
        q = math.sqrt(1.0 + z * z)
        sx = -((1.0 + 2.0 * z * z) / q - 2.0 * z)
        sz = -1.0 / q
        sy = NU * (sx + sz)
        vm = math.sqrt(0.5 * ((sx - sy) ** 2 + (sy - sz) ** 2 + (sz - sx) ** 2))
        worst = max(worst, vm)
    p0 = SIGMA_Y / worst
    e_star = E / (1.0 - NU * NU)
    load = p0 * p0 * math.pi * (0.5 * D) / e_star
    return worst, p0, load / D


if __name__ == "__main__":
    elastic = load("disc_fem_elastic_updated.csv")
    print("FEM (J2, updated Lagrangian), sigma_y = 0.4 MPa:")
    for h, name in [("0", "H0"), ("1 MPa", "H1MPa"), ("3 MPa", "H3MPa")]:
        first, dep = fem_onsets(load(f"disc_fem_j2_{name}_updated.csv"), elastic)
        print(
            f"  H = {h}: first yield by eps = {first[0]:.4f} (mean sigma_yy {first[1] / 1e3:.0f} kPa,"
            f" {first[1] / SIGMA_Y:.2f} sigma_y); 3% below elastic at eps = {dep[0]:.4f}"
            f" (mean sigma_yy {dep[1] / 1e3:.0f} kPa, {dep[1] / SIGMA_Y:.2f} sigma_y)"
        )
    vm, p0, mean = hertz_first_yield()
    print(
        f"Hertz (plane strain, nu = {NU}): max von Mises {vm:.3f} p0 on the axis, first yield at"
        f" p0 = {p0 / SIGMA_Y:.2f} sigma_y, mean sigma_yy = P/D = {mean / 1e3:.0f} kPa"
        f" ({mean / SIGMA_Y:.2f} sigma_y)"
    )
