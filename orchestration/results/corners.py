"""The contour error at the corners of a path and at its axis reversals.

What users of a contouring controller judge it by on their own parts: the error where the
path turns sharply (a corner, stopped at or blended, :mod:`trajectory.corners`) and where
an axis reverses (the quadrant glitch, :func:`orchestration.results.iso230.reversals`).

A *corner* is found on the reference alone (a run's ``q_ref`` and ``v_ref``, whatever
made them): where the direction of :math:`\\mathbf{v}^{ref}` turns by more than
:data:`CORNER_ANGLE` within :data:`CORNER_SPAN` of path length, samples at rest skipped
(so a stop at a corner counts by the directions before and after it). One corner per
such stretch, at its sample of sharpest turn (for a stop: where the reference rests).
Its *window* is the time from :data:`CORNER_BEFORE` before the reference enters the
stretch to :data:`CORNER_AFTER` after it leaves it (the windows of the reversals:
:data:`~orchestration.results.iso230.REVERSAL_BEFORE`,
:data:`~orchestration.results.iso230.REVERSAL_AFTER`); the corner's figure is the peak
:math:`|e_{contour}|` in it.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from orchestration.metric_keys import UM
from orchestration.results.iso230 import REVERSAL_AFTER, REVERSAL_BEFORE, reversals

#: Turn of the reference direction [rad] within CORNER_SPAN that makes a corner (20 deg).
CORNER_ANGLE = math.radians(20.0)
#: Path length [m] over which the turn is measured (0.2 mm).
CORNER_SPAN = 0.2e-3
#: The window about a corner [s] (as for an axis reversal).
CORNER_BEFORE = REVERSAL_BEFORE
CORNER_AFTER = REVERSAL_AFTER
#: The columns of :func:`corner_table`.
COLUMNS = ("kind", "t_s", "x_mm", "y_mm", "turn_deg", "peak_e_contour_um", "t_peak_s",
           "window_start_s", "window_end_s")


def corners(t: np.ndarray, q: np.ndarray, v: np.ndarray) -> list[tuple[int, int, int, float]]:
    """``(k, k_in, k_out, turn)`` of each corner of the reference (module docstring): the
    sample of the corner, the first and last samples of its stretch and the turn [rad]."""
    speed = np.hypot(v[:, 0], v[:, 1])
    moving = np.flatnonzero(speed > 1e-9 * max(float(speed.max(initial=0.0)), 1e-300))
    if len(moving) < 3:
        return []
    theta = np.unwrap(np.arctan2(v[moving, 1], v[moving, 0]))
    step = np.hypot(*np.diff(q[moving], axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(step)])
    lo = np.searchsorted(s, s - CORNER_SPAN / 2, side="left")
    hi = np.searchsorted(s, s + CORNER_SPAN / 2, side="right") - 1
    turn = theta[hi] - theta[lo]
    sharp = np.abs(turn) > CORNER_ANGLE
    out = []
    edges = np.flatnonzero(np.diff(np.r_[0, sharp.astype(int), 0]))
    for a, b in zip(edges[::2], edges[1::2], strict=True):  # stretches a..b-1
        size = np.abs(turn[a:b])
        top = a + np.flatnonzero(size >= size.max() * (1 - 1e-9))
        i = int(top[len(top) // 2])  # the middle of the sharpest turn
        k_in, k_out = moving[lo[a]], moving[hi[b - 1]]
        k = moving[i]
        rest = k_in + np.flatnonzero(speed[k_in:k_out + 1] == 0)
        if len(rest):  # a stop at the corner: where the reference rests
            k = int(rest[len(rest) // 2])
        out.append((int(k), int(k_in), int(k_out), float(turn[i])))
    return out


def corner_table(df: pd.DataFrame) -> pd.DataFrame:
    """Every corner and axis reversal of a run with its peak :math:`|e_{contour}|` in its
    window, in time order (:data:`COLUMNS`; positions in mm, errors in um)."""
    t = df["t"].to_numpy(float)
    q = df[["q_ref.x", "q_ref.y"]].to_numpy(float)
    v = df[["v_ref.x", "v_ref.y"]].to_numpy(float)
    e = np.abs(df["e_contour"].to_numpy(float))
    rows = []
    eps = 1e-9 * (t[1] - t[0]) if len(t) > 1 else 0.0
    for k, k_in, k_out, turn in corners(t, q, v):
        start, end = t[k_in] - CORNER_BEFORE, t[k_out] + CORNER_AFTER
        lo = int(np.searchsorted(t, start - eps, side="left"))
        hi = int(np.searchsorted(t, end + eps, side="right"))
        j = lo + int(np.argmax(e[lo:hi]))
        rows.append(("corner", t[k], q[k, 0] * 1e3, q[k, 1] * 1e3, math.degrees(turn),
                     e[j] * UM, t[j], start, end))
    for r in reversals(df):
        rows.append((f"reversal {r['axis']}", r["t_s"], r["x_m"] * 1e3, r["y_m"] * 1e3,
                     float("nan"), r["peak_e_contour_um"], r["t_peak_s"],
                     r["t_s"] - REVERSAL_BEFORE, r["t_s"] + REVERSAL_AFTER))
    table = pd.DataFrame(rows, columns=list(COLUMNS)).sort_values("t_s", kind="stable")
    table = table.reset_index(drop=True)
    table.attrs["units"] = {"t_s": "s", "x_mm": "mm", "y_mm": "mm", "turn_deg": "deg",
                            "peak_e_contour_um": "um", "t_peak_s": "s",
                            "window_start_s": "s", "window_end_s": "s"}
    table.attrs["window"] = (f"corner: {CORNER_BEFORE * 1e3:g} ms before entering to "
                             f"{CORNER_AFTER * 1e3:g} ms after leaving a turn of more than "
                             f"{math.degrees(CORNER_ANGLE):g} deg within "
                             f"{CORNER_SPAN * 1e3:g} mm; reversal: {REVERSAL_BEFORE * 1e3:g} ms "
                             f"before to {REVERSAL_AFTER * 1e3:g} ms after")
    return table


def worst(df: pd.DataFrame, n: int = 3) -> pd.DataFrame:
    """The ``n`` corners or reversals of a run with the largest peak |e_contour|."""
    table = corner_table(df)
    out = table.sort_values("peak_e_contour_um", ascending=False, kind="stable").head(n)
    out.attrs.update(table.attrs)
    return out


def worst_lines(df: pd.DataFrame, n: int = 3) -> list[str]:
    """``contouring run``'s lines for :func:`worst` (empty: no corner, no reversal)."""
    table = worst(df, n)
    if table.empty:
        return []
    lines = [f"worst corners and reversals (peak |e_contour| in the window: "
             f"{table.attrs['window']}):"]
    for row in table.itertuples():
        turn = "" if math.isnan(row.turn_deg) else f", turn {row.turn_deg:+.0f} deg"
        lines.append(f"  {row.kind:10s} at ({row.x_mm:.4g}, {row.y_mm:.4g}) mm, t = "
                     f"{row.t_s:.4f} s{turn}: {row.peak_e_contour_um:.4f} um")
    return lines


def plot_corners(df: pd.DataFrame, path: str | Path) -> Path:
    """|e_contour| [um] coloured along the reference path, the corners (o) and reversals
    (x) marked, saved to ``path``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import LineCollection
    from matplotlib.figure import Figure

    from trajectory.plot import save_figure

    q = df[["q_ref.x", "q_ref.y"]].to_numpy(float) * 1e3
    e = np.abs(df["e_contour"].to_numpy(float)) * UM
    table = corner_table(df)
    fig = Figure(figsize=(7, 6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    pieces = np.stack([q[:-1], q[1:]], axis=1)
    lines = LineCollection(pieces, array=0.5 * (e[:-1] + e[1:]), cmap="viridis", linewidths=2)
    ax.add_collection(lines)
    fig.colorbar(lines, ax=ax, label="|e_contour| [um]")
    for kind, marker in (("corner", "o"), ("reversal", "x")):
        pick = table["kind"].str.startswith(kind)
        if pick.any():
            ax.scatter(table.loc[pick, "x_mm"], table.loc[pick, "y_mm"], marker=marker,
                       facecolors="none" if marker == "o" else "red", edgecolors="red",
                       color="red", s=60, label=f"{kind}s ({int(pick.sum())})", zorder=3)
    ax.autoscale()
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title("|e_contour| along the path")
    if not table.empty:
        ax.legend(loc="best")
    return save_figure(fig, path)
