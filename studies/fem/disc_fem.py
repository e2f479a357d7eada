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

# The model, by subject: mesh.py (the quarter disc and its T6 mesh), element.py (T6
# geometry and B-bar, the material laws, the stress rotation), solver.py (assembly,
# Newton with the contact active set, the CSV outputs), analytic.py (Johnson and Hertz)
# and report.py (the tables of docs/reference/README.md).

import argparse
import sys
import time

from element import POISSON, YOUNG, Material
from report import report
from solver import DiscFEM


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
