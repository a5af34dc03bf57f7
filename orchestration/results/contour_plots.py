"""The pictures contouring people expect: a ballbar-style polar plot of a circle's radial
error, and any path coloured by its contour error with the worst points marked.

Lengths in mm, errors in um at this edge, labelled; the data stay in SI.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from orchestration.results.iso230 import circle_samples, least_squares_circle
from trajectory.plot import save_figure

COLOURS = {"ccw": "tab:blue", "cw": "tab:red"}


def plot_polar(runs: Mapping[str, object], centre: tuple[float, float], radius: float,
               path: str | Path, figures: Mapping[str, float] | None = None) -> Path:
    """Radial error :math:`|q_{true} - c| - R` of each run (``{"ccw": results, "cw": ...}``)
    about the nominal centre ``c`` [m], magnified on polar axes whose radius is the error in
    um (the nominal circle at 0), with the band of G(b) about the joint least-squares
    centre shaded (the tolerance band the figure is judged by)."""
    fig = Figure(figsize=(6.4, 6.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="polar")
    errors, xs, ys = {}, [], []
    for name, res in runs.items():
        x, y = circle_samples(res.df, centre)
        xs.append(x)
        ys.append(y)
        theta = np.arctan2(y - centre[1], x - centre[0])
        errors[name] = (theta, (np.hypot(x - centre[0], y - centre[1]) - radius) * 1e6)
    xc, yc, _ = least_squares_circle(np.concatenate(xs), np.concatenate(ys))
    r_all = np.hypot(np.concatenate(xs) - xc, np.concatenate(ys) - yc)
    span = max(max(np.abs(e).max() for _, e in errors.values()), 1e-3)
    base = 2.0 * span  # the nominal circle sits at this radius of the plot
    ring = np.linspace(0, 2 * np.pi, 721)
    lo, hi = (r_all.min() - radius) * 1e6, (r_all.max() - radius) * 1e6
    ax.fill_between(ring, base + lo, base + hi, color="0.85", label=f"G(b) band {hi - lo:.3g} um")
    ax.plot(ring, np.full_like(ring, base), "k--", lw=0.8, label=f"nominal R = {radius * 1e3:g} mm")
    for name, (theta, e) in errors.items():
        order = np.argsort(theta)
        ax.plot(theta[order], base + e[order], lw=1.0, color=COLOURS.get(name), label=name)
    ticks = np.linspace(-span, span, 5)
    ax.set_rticks(base + ticks)
    ax.set_yticklabels([f"{t:+.2g}" for t in ticks], fontsize=7)
    ax.set_rlim(0, base + 1.2 * span)
    ax.set_rlabel_position(100)
    title = "radial error [um] (magnified; nominal circle dashed)"
    if figures:
        title += "\n" + ", ".join(f"{k.replace('_um', '')} = {v:.3g} um" for k, v in figures.items())
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower left", bbox_to_anchor=(-0.1, -0.12), fontsize=8, ncol=2)
    return save_figure(fig, path)


def plot_error_map(results: object, path: str | Path, worst: int = 5) -> Path:
    """The true path coloured by |e_contour| [um], the reference dashed, and the ``worst``
    points (at least 5 % of the largest extent apart, so each lap's same peak is marked
    once) marked with their value."""
    df = results.df
    x, y = df["q_true.x"].to_numpy() * 1e3, df["q_true.y"].to_numpy() * 1e3
    e = np.abs(df["e_contour"].to_numpy()) * 1e6
    fig = Figure(figsize=(7.2, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(df["q_ref.x"] * 1e3, df["q_ref.y"] * 1e3, "--", color="0.6", lw=0.8, label="q_ref")
    points = ax.scatter(x, y, c=e, s=2, cmap="viridis", label="q_true")
    fig.colorbar(points, ax=ax, label="|e_contour| [um]")
    order = np.argsort(e)[::-1]
    picked: list[int] = []
    spacing = 0.05 * max(np.ptp(x), np.ptp(y))
    for k in order:
        if all(math.hypot(x[k] - x[j], y[k] - y[j]) > spacing for j in picked):
            picked.append(int(k))
        if len(picked) == worst:
            break
    for rank, k in enumerate(picked, start=1):
        ax.plot(x[k], y[k], "x", color="tab:red", ms=9, mew=2)
        ax.annotate(f"{rank}: {e[k]:.3g} um", (x[k], y[k]), textcoords="offset points",
                    xytext=(6, 6), fontsize=8, color="tab:red")
    label = df.attrs.get("label") or ""
    ax.set(title=f"{label} contour error: max {e.max():.3g} um, mean {e.mean():.3g} um",
           xlabel="x [mm]", ylabel="y [mm]", aspect="equal")
    ax.legend(loc="lower right", fontsize=8)
    return save_figure(fig, path)
