#!/usr/bin/env python3
"""Analyse an mpmcd run in Python: the history in pandas, the VTK series in pyvista,
the fits from fit.json, and one figure.

Usage:
    analyze.py OUT_DIR [--png PATH] [--csv PATH]

OUT_DIR is a run's output directory (or one scene's folder of a multi-scene run). It
reads

- OUT_DIR/history.csv into a pandas DataFrame: one row per step, SI units, stresses
  compression positive (see docs/design.md, "Output files");
- OUT_DIR/particles.pvd with pyvista, one snapshot at a time: per snapshot the time (s),
  the number of material points, their total volume (m² per metre of thickness: the
  `volume` point array), the volume-weighted mean von Mises stress (Pa) and the
  volume-weighted mean σ_yy (Pa, tension positive as in the VTK files);
- OUT_DIR/fit.json when the run wrote one (compaction runs): every fitted constant with
  its standard error;

prints a summary, writes the per-snapshot table (default OUT_DIR/snapshots.csv) and
draws analysis.png (default in OUT_DIR): the wall stress against the packing fraction
(or against the strain, for runs without a packing fraction), and the snapshots' total
particle volume against time.

Exit status: 0 done, 1 the output could not be read, 2 bad usage.

Needs: pip install pandas pyvista matplotlib   (tests/python/requirements.txt).
"""
import argparse
import json
import os
import sys


def snapshot_table(pvd_path):
    """A DataFrame with one row per snapshot of a .pvd series (see the module doc)."""
    import numpy as np
    import pandas as pd
    import pyvista as pv

    reader = pv.get_reader(pvd_path)
    rows = []
    for t in reader.time_values:
        reader.set_active_time_value(t)
        data = reader.read()
        meshes = [b for b in data if b is not None] if isinstance(data, pv.MultiBlock) else [data]
        n = 0
        vol = 0.0
        vm = 0.0
        syy = 0.0
        for m in meshes:
            if m.n_points == 0:
                continue
            n += m.n_points
            v = np.asarray(m.point_data["volume"], dtype=float)
            vol += v.sum()
            vm += (v * np.asarray(m.point_data["von_mises"], dtype=float)).sum()
            # The 3×3 stress tensor, row-major: σ_yy is component 4.
            syy += (v * np.asarray(m.point_data["stress"], dtype=float)[:, 4]).sum()
        rows.append(
            {
                "time_s": float(t),
                "points": n,
                "volume_m2": vol,
                "mean_von_mises_pa": vm / vol if vol > 0 else float("nan"),
                "mean_stress_yy_pa": syy / vol if vol > 0 else float("nan"),
            }
        )
    return pd.DataFrame(rows)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir")
    ap.add_argument("--png", help="figure path (default OUT_DIR/analysis.png)")
    ap.add_argument("--csv", help="per-snapshot table (default OUT_DIR/snapshots.csv)")
    args = ap.parse_args()
    out = args.out_dir
    if not os.path.isdir(out):
        print(f"analyze.py: {out} is not a directory", file=sys.stderr)
        return 2

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    hist_path = os.path.join(out, "history.csv")
    pvd_path = os.path.join(out, "particles.pvd")
    try:
        hist = pd.read_csv(hist_path)
        snaps = snapshot_table(pvd_path)
    except Exception as e:  # the reader's own message says what is wrong
        print(f"analyze.py: cannot read {out}: {e}", file=sys.stderr)
        return 1
    if hist.empty or snaps.empty:
        print(f"analyze.py: {out} holds no steps or no snapshots", file=sys.stderr)
        return 1

    # The stress and strain columns: the compaction script's `stress`/`strain`, the
    # single disc's `stress_yy`/`strain_yy`; any script may name its own.
    stress = next((c for c in ("stress", "stress_yy") if c in hist), None)
    strain = next((c for c in ("strain", "strain_yy") if c in hist), None)
    last = hist.iloc[-1]
    print(f"history: {len(hist)} rows, t = {last['time']:.6g} s, columns: {', '.join(hist.columns)}")
    if stress:
        print(f"{stress} (compression positive): max {hist[stress].max():.6g} Pa")
    if "packing_fraction" in hist:
        print(f"packing fraction: {hist['packing_fraction'].iloc[0]:.4f} -> {last['packing_fraction']:.4f}")
    print(f"snapshots: {len(snaps)}")
    print(snaps.to_string(index=False))
    v0 = snaps["volume_m2"].iloc[0]
    print(f"particle volume, last / first snapshot: {snaps['volume_m2'].iloc[-1] / v0:.6f}")

    fit_path = os.path.join(out, "fit.json")
    if os.path.exists(fit_path):
        with open(fit_path) as f:
            fit = json.load(f)
        print(f"fit.json: {', '.join(sorted(fit)) if isinstance(fit, dict) else type(fit).__name__}")
    else:
        print("fit.json: none (this run fits nothing)")

    snaps.to_csv(args.csv or os.path.join(out, "snapshots.csv"), index=False)

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4))
    if "packing_fraction" in hist and hist["packing_fraction"].max() > 0:
        x, xlabel = hist["packing_fraction"], "packing fraction Φ (-)"
    elif strain:
        x, xlabel = hist[strain].abs(), f"|{strain}| (-)"
    else:
        x, xlabel = hist["time"], "time t (s)"
    if stress:
        a.plot(x, hist[stress] / 1e6)
        a.set_ylabel(f"{stress} (MPa, compression positive)")
    a.set_xlabel(xlabel)
    b.plot(snaps["time_s"], snaps["volume_m2"] / v0, "o-")
    b.set_xlabel("time t (s)")
    b.set_ylabel("particle volume / first snapshot (-)")
    fig.tight_layout()
    png = args.png or os.path.join(out, "analysis.png")
    fig.savefig(png, dpi=100)
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
