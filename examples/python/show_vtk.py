#!/usr/bin/env python3
"""Render the last particle frame of an mpmcd run, coloured by von Mises stress.

Usage:
    show_vtk.py OUT_DIR [PNG] [--backend auto|pyvista|matplotlib]

Reads OUT_DIR/particles.pvd, takes its last frame, and writes PNG (default
OUT_DIR/von_mises.png). Wall segments from OUT_DIR/walls.pvd are drawn too when there.

Backends:
  pyvista     off-screen VTK rendering. VTK >= 9.4 wheels pick EGL/OSMesa when there
              is no X display; on a headless Linux machine this needs Mesa's EGL
              (Debian/Ubuntu: libegl1 libegl-mesa0 libgl1-mesa-dri).
  matplotlib  a plain scatter plot (no OpenGL at all).
  auto        (default) tries pyvista in a child process -- a missing OpenGL context
              can abort the process instead of raising -- and falls back to matplotlib.

Needs: pip install pyvista   (brings vtk, numpy and matplotlib).
"""
import argparse
import os
import subprocess
import sys
import xml.etree.ElementTree as ET


def last_frame(out_dir, name):
    """(vtu path, time) of the last frame of OUT_DIR/NAME.pvd, or None without one."""
    pvd = os.path.join(out_dir, f"{name}.pvd")
    if not os.path.exists(pvd):
        return None
    sets = ET.parse(pvd).getroot().findall("./Collection/DataSet")
    if not sets:
        return None
    last = max(sets, key=lambda d: float(d.get("timestep", "0")))
    return os.path.join(out_dir, last.get("file")), float(last.get("timestep"))


def render_pyvista(particles, walls, time, png):
    import pyvista as pv

    pv.OFF_SCREEN = True
    mesh = pv.read(particles)
    plotter = pv.Plotter(off_screen=True, window_size=(1200, 900))
    plotter.set_background("white")
    plotter.add_mesh(
        mesh,
        scalars="von_mises",
        cmap="viridis",
        point_size=6,
        render_points_as_spheres=True,
        scalar_bar_args={"title": "von Mises (Pa)", "color": "black"},
    )
    if walls is not None:
        plotter.add_mesh(pv.read(walls), color="black", line_width=3)
    plotter.add_text(f"t = {time:.6g} s", color="black", font_size=12)
    plotter.view_xy()
    plotter.screenshot(png)
    plotter.close()


def read_points(path):
    """Points and point data of a .vtu, with whichever reader is installed."""
    try:
        import pyvista as pv

        m = pv.read(path)
        return m.points, {k: m.point_data[k] for k in m.point_data.keys()}
    except ImportError:
        import meshio

        m = meshio.read(path)
        return m.points, dict(m.point_data)


def render_matplotlib(particles, walls, time, png):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pts, data = read_points(particles)
    fig, ax = plt.subplots(figsize=(10, 7.5), dpi=120)
    sc = ax.scatter(pts[:, 0], pts[:, 1], c=data["von_mises"], s=4, cmap="viridis", linewidths=0)
    fig.colorbar(sc, ax=ax, label="von Mises (Pa)")
    if walls is not None:
        wpts, _ = read_points(walls)
        for i in range(0, len(wpts) - 1, 2):
            ax.plot(wpts[i : i + 2, 0], wpts[i : i + 2, 1], "k-", lw=2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"t = {time:.6g} s")
    fig.savefig(png, bbox_inches="tight")
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out_dir")
    ap.add_argument("png", nargs="?")
    ap.add_argument("--backend", choices=["auto", "pyvista", "matplotlib"], default="auto")
    a = ap.parse_args()

    frame = last_frame(a.out_dir, "particles")
    if frame is None:
        sys.exit(f"show_vtk: {a.out_dir}/particles.pvd is missing or lists no frame")
    particles, time = frame
    wall_frame = last_frame(a.out_dir, "walls")
    walls = wall_frame[0] if wall_frame else None
    png = a.png or os.path.join(a.out_dir, "von_mises.png")

    if a.backend == "pyvista":
        render_pyvista(particles, walls, time, png)
    elif a.backend == "matplotlib":
        render_matplotlib(particles, walls, time, png)
    else:
        cmd = [sys.executable, os.path.abspath(__file__), a.out_dir, png, "--backend", "pyvista"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0 or not os.path.exists(png):
            print(
                "show_vtk: pyvista off-screen rendering failed, using matplotlib\n"
                + r.stderr.strip()[-2000:],
                file=sys.stderr,
            )
            render_matplotlib(particles, walls, time, png)
    print(png)


if __name__ == "__main__":
    main()
