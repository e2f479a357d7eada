"""Tables of docs/reference/README.md from the committed CSVs of the finite-element
disc (disc_fem.py --report DIR): the headline results, mesh convergence, the locking,
increment-size and stress-rotation checks, Johnson against the FEM, the equilibrium
identity, small against updated kinematics, and the onset of plasticity (FEM and Hertz).
Units as printed: P in N/m, stresses in kPa (or MPa), lengths in mm, strains
dimensionless.
"""

import math
import os

import numpy as np
from scipy.optimize import brentq

from analytic import eps_of_force, hertz_half_width, hertz_max_von_mises, johnson_force
from mesh import D
from solver import read_csv


def interp(x, xs, ys):
    return float(np.interp(x, xs, ys))


CHECKPOINTS = [0.02, 0.05, 0.10, 0.14, 0.16]
RUNS = [("elastic", "updated"), ("elastic", "small"), ("j2_H0", "updated"),
        ("j2_H1MPa", "updated"), ("j2_H3MPa", "updated"), ("j2_H1MPa", "small")]


def report(ref):
    """Prints the tables of docs/reference/README.md from the CSVs under ref."""
    def path(name):
        return os.path.join(ref, name)

    data = _headline(path)
    _mesh_convergence(path)
    _compare(path, "locking check (standard = sym grad du, base = B-bar)", [
        ("elastic small level 3", "convergence/disc_fem_elastic_small_standard.csv",
         "disc_fem_elastic_small.csv"),
        ("J2 H=0 updated level 2", "convergence/disc_fem_j2_H0_updated_level2_standard.csv",
         "convergence/disc_fem_j2_H0_updated_level2.csv")])
    _compare(path, "increment size (J2 H=1 MPa updated, level 2, base 340 increments)", [
        ("170 increments", "convergence/disc_fem_j2_H1MPa_updated_level2_steps170.csv",
         "convergence/disc_fem_j2_H1MPa_updated_level2.csv"),
        ("680 increments", "convergence/disc_fem_j2_H1MPa_updated_level2_steps680.csv",
         "convergence/disc_fem_j2_H1MPa_updated_level2.csv")])
    _compare(path, "stress rotation (rotated vs updated, level 2)", [
        ("elastic", "convergence/disc_fem_elastic_rotated_level2.csv",
         "convergence/disc_fem_elastic_updated_level2.csv"),
        ("J2 H=1 MPa", "convergence/disc_fem_j2_H1MPa_rotated_level2.csv",
         "convergence/disc_fem_j2_H1MPa_updated_level2.csv")])
    _johnson(data)
    _identity(path)
    _small_vs_updated(data)
    _departure(path)
    _departure_by_level(path)
    _elastic_yield_onset(path)
    _hertz_yield_onset()


def _headline(path):
    """P and mean stress of the reference runs at the checkpoints; returns their CSVs
    by (material, kinematics)."""
    print("## headline: P (N/m) and mean -sigma_yy (kPa)")
    print("| run | " + " | ".join(f"eps={e:g}" for e in CHECKPOINTS) + " |")
    print("|---|" + "---|" * len(CHECKPOINTS))
    data = {}
    for mat, kin in RUNS:
        f = path(f"disc_fem_{mat}_{kin}.csv")
        if not os.path.exists(f):
            continue
        d = read_csv(f)
        data[(mat, kin)] = d
        cells = [f"{interp(e, d['eps'], d['force_N_per_m']):.1f} / "
                 f"{interp(e, d['eps'], d['mean_stress_yy_Pa']) / 1e3:.2f}"
                 for e in CHECKPOINTS]
        print(f"| {mat} {kin} | " + " | ".join(cells) + " |")
    return data


def _mesh_convergence(path):
    """P per mesh level (updated kinematics) relative to the finest level."""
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
        print("| level | h_c | " + " | ".join(f"eps={e:g}" for e in CHECKPOINTS) + " |")
        print("|---|---|" + "---|" * len(CHECKPOINTS))
        for lv, d in levels:
            cells = []
            for e in CHECKPOINTS:
                p = interp(e, d["eps"], d["force_N_per_m"])
                pf = interp(e, fin["eps"], fin["force_N_per_m"])
                cells.append(f"{p:.1f} ({100 * (p - pf) / pf:+.2f}%)" if lv < 3 else f"{p:.1f}")
            print(f"| {lv} | D/{100 * 2 ** (lv - 1)} | " + " | ".join(cells) + " |")


def _compare(path, title, pairs):
    """P and mean stress of each (label, file, base file) relative to the base."""
    rows = [(lab, path(f), path(g)) for lab, f, g in pairs
            if os.path.exists(path(f)) and os.path.exists(path(g))]
    if not rows:
        return
    print(f"\n## {title}: P and mean -sigma_yy relative to the base run")
    print("| run | " + " | ".join(f"eps={e:g}" for e in CHECKPOINTS) + " |")
    print("|---|" + "---|" * len(CHECKPOINTS))
    for lab, f, g in rows:
        d, b = read_csv(f), read_csv(g)
        cells = []
        for e in CHECKPOINTS:
            dp = interp(e, d["eps"], d["force_N_per_m"]) / interp(e, b["eps"], b["force_N_per_m"]) - 1
            ds = (interp(e, d["eps"], d["mean_stress_yy_Pa"])
                  / interp(e, b["eps"], b["mean_stress_yy_Pa"]) - 1)
            cells.append(f"{100 * dp:+.2f}% / {100 * ds:+.2f}%")
        print(f"| {lab} | " + " | ".join(cells) + " |")


def _johnson(data):
    """Johnson's plate force and Hertz's half-width against the elastic FEM."""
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


def _identity(path):
    """Largest mismatches of the equilibrium identity in the diag files."""
    print("\n## equilibrium identity: max |mismatch| over increments (diag files)")
    for mat, kin in RUNS:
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


def _small_vs_updated(data):
    """P and mean stress of the updated runs relative to the small-strain ones."""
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


def first_crossing(x, y, level):
    """Linearly interpolated x where y first reaches level (None if never)."""
    k = np.flatnonzero(y >= level)
    if len(k) == 0:
        return None
    k = int(k[0])
    if k == 0:
        return float(x[0])
    return float(x[k - 1] + (level - y[k - 1]) / (y[k] - y[k - 1]) * (x[k] - x[k - 1]))


def _departure(path):
    """Where each J2 run's mean stress and P fall 3% below the elastic run's, and its
    first plastic increment."""
    print("\n## elastic-plastic departure: 3% below the elastic curve (per increment)")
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


def _departure_by_level(path):
    """The 3% departure and the first plastic output per mesh level (updated)."""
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


def _elastic_yield_onset(path):
    """Onset of yield from the elastic run's largest von Mises stress."""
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


def _hertz_yield_onset():
    """P, depth and strain where the Hertz solutions' largest von Mises stress is 0.4 MPa."""
    for far, lab in ((False, "Hertz line contact alone"),
                     (True, "Hertz + the disc's far field p/(pi R)")):
        pj = brentq(lambda p: hertz_max_von_mises(p, far_field=far)[0] - 0.4e6, 1.0, 1e5)
        q, depth = hertz_max_von_mises(pj, far_field=far)
        print(f"{lab}: max von Mises = 0.4 MPa at P = {pj:.0f} N/m (depth {depth:.2f} a, "
              f"a = {hertz_half_width(pj) * 1e3:.3f} mm), i.e. eps {eps_of_force(pj):.4f} "
              f"(Johnson) and nominal 4P/(pi D) = {4 * pj / (math.pi * D) / 1e3:.1f} kPa")
