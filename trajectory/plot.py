"""Figures of a trajectory generation, like the paper's Figs. 2 and 3 (matplotlib, Agg).

Plots use mm, mm/s and m/s2 at this edge, labelled on every axis; the data stay in SI.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from trajectory.table import temp_beside

if TYPE_CHECKING:
    from trajectory.pipeline import Generation


def plot_generation(generation: Generation, path: str | Path) -> Path:
    """Save a three-panel figure of ``generation`` to ``path`` (format from its suffix).

    Panels: the image with the acquired boundary points, the start point and the EFD curve
    (Fig. 2); the EFD curve and the points in mm (Fig. 3); the tangential speed and the
    acceleration magnitude of the references over time.
    """
    gen = generation
    fig = Figure(figsize=(15, 4.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax_img, ax_mm, ax_t = fig.subplots(1, 3)

    points = gen.boundary.points
    curve_px = gen.efd_px.sample(2048)
    ax_img.imshow(gen.image, cmap="gray", vmin=0, vmax=255)
    ax_img.plot(points[:, 0], points[:, 1], ".", ms=2, color="tab:blue",
                label=f"boundary points ({len(points)}, {gen.boundary.method})")
    ax_img.plot(*np.vstack([curve_px, curve_px[:1]]).T, "-", lw=1, color="tab:orange",
                label=f"EFD, n = {gen.efd_px.harmonics}")
    ax_img.plot(*gen.boundary.start_px, "x", ms=10, mew=2, color="tab:red", label="start point")
    ax_img.set(title="acquisition (px)", xlabel="x [px]", ylabel="y [px]")
    ax_img.legend(loc="lower right", fontsize=8)

    curve_mm = gen.efd.sample(2048) * 1e3
    q_mm = gen.sampled.q * 1e3
    scale_mm = gen.pixel_size * 1e3
    a0, c0 = gen.efd_px.a0, gen.efd_px.c0
    ox, oy = gen.efd.a0 * 1e3, gen.efd.c0 * 1e3
    pts_mm = np.column_stack([(points[:, 0] - a0) * scale_mm + ox,
                              -(points[:, 1] - c0) * scale_mm + oy])
    ax_mm.plot(pts_mm[:, 0], pts_mm[:, 1], ".", ms=2, color="tab:blue", label="boundary points")
    ax_mm.plot(*np.vstack([curve_mm, curve_mm[:1]]).T, "-", lw=1, color="tab:orange",
               label="EFD curve")
    ax_mm.plot(q_mm[0, 0], q_mm[0, 1], "o", color="tab:red", label="q_ref at t = 0")
    err = gen.error_px
    ax_mm.set(title=f"EFD fit: max error {err['max']:.3f} px = {err['max'] * gen.pixel_size * 1e6:.3g} um",
              xlabel="x [mm]", ylabel="y [mm]", aspect="equal")
    ax_mm.legend(loc="lower right", fontsize=8)

    t = gen.sampled.t
    speed = np.hypot(*gen.sampled.v.T) * 1e3
    accel = np.hypot(*gen.sampled.a.T)
    ax_t.plot(t, speed, color="tab:blue", label="|v_ref| [mm/s]")
    ax_t.set(title="references", xlabel="t [s]", ylabel="|v_ref| [mm/s]")
    ax_a = ax_t.twinx()
    ax_a.plot(t, accel, color="tab:green", lw=0.8, label="|a_ref| [m/s2]")
    ax_a.set_ylabel("|a_ref| [m/s2]")
    ax_t.legend(loc="lower center", fontsize=8)
    ax_a.legend(loc="upper right", fontsize=8)

    return save_figure(fig, path)


def save_figure(fig: Figure, path: str | Path, dpi: int = 120) -> Path:
    """Save ``fig`` to ``path`` (format from the suffix), renamed into place when whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_beside(path)  # renamed when whole: a full disk leaves no truncated picture
    try:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".").lower() or "png")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def plot_reference(table, path: str | Path) -> Path:
    """Two panels of a reference table: the path in mm with its start (and its end, for an
    open path), and the speed and
    the per-axis accelerations over time."""
    d = table.data
    fig = Figure(figsize=(11, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    ax_p, ax_t = fig.subplots(1, 2)
    ax_p.plot(d["q_ref.x"] * 1e3, d["q_ref.y"] * 1e3, lw=1, color="tab:orange", label="q_ref")
    ax_p.plot(d["q_ref.x"].iloc[0] * 1e3, d["q_ref.y"].iloc[0] * 1e3, "o", color="tab:red",
              label="start")
    end = (d["q_ref.x"].iloc[-1], d["q_ref.y"].iloc[-1])
    if np.hypot(end[0] - d["q_ref.x"].iloc[0], end[1] - d["q_ref.y"].iloc[0]) > 0:  # open
        ax_p.plot(end[0] * 1e3, end[1] * 1e3, "s", color="tab:red", mfc="none", label="end")
    ax_p.set(title=str(table.metadata.get("source", "")), xlabel="x [mm]", ylabel="y [mm]",
             aspect="equal")
    ax_p.legend(loc="lower right", fontsize=8)
    t = d["t"].to_numpy()
    ax_t.plot(t, np.hypot(d["v_ref.x"], d["v_ref.y"]) * 1e3, color="tab:blue", label="|v_ref| [mm/s]")
    ax_t.set(title="references", xlabel="t [s]", ylabel="|v_ref| [mm/s]")
    ax_a = ax_t.twinx()
    for axis, colour in (("x", "tab:green"), ("y", "tab:purple")):
        ax_a.plot(t, d[f"a_ref.{axis}"], color=colour, lw=0.8, label=f"a_ref.{axis} [m/s2]")
    ax_a.set_ylabel("a_ref [m/s2]")
    ax_t.legend(loc="lower center", fontsize=8)
    ax_a.legend(loc="upper right", fontsize=8)
    return save_figure(fig, path)
