"""Reporting on a finished sweep: the summary table in display units and the plots."""

from __future__ import annotations

import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from components.common.atomic import atomic_output
from orchestration.experiments import SUMMARY_METRICS, Controller
from orchestration.sweep.model import METRICS, Sweep, display_scale

#: The status of a run whose metrics are whole; the others (``incomplete``: the run
#: stopped midway; ``error``: it could not run) are left out of the statistics and plots.
OK = "ok"
#: The summary table in display units, beside ``results.csv``.
TABLE_FILE = "table.md"


def summary_table(sweep: Sweep, df: pd.DataFrame,
                  metrics: Sequence[str] = SUMMARY_METRICS) -> pd.DataFrame:
    """The results with display units: swept values in mm/s and mm where they are speeds
    and lengths, metrics in um, status; column names carry the units.

    The metrics of a run that is not ``ok`` are left empty: an incomplete run's metrics
    cover only the part it ran.
    """
    whole = df["status"] == OK
    cols: dict[str, Any] = {"base": df["base"], "controller": df["controller"]}
    if "contour" in df:  # an axis over the blocks of the contour role
        cols["contour"] = df["contour"]
    for a in sweep.axes:
        scale, unit = display_scale(a)
        cols[f"{a.name} [{unit}]"] = pd.to_numeric(df[a.name], errors="coerce") * scale \
            if a.unit != "1" or a.factors else df[a.name]
    for m in metrics:
        cols[m.removesuffix("_um") + " [um]"] = df[m].where(whole)
    cols["wall [s]"] = df["wall_time_s"]
    cols["status"] = df["status"]
    return pd.DataFrame(cols)


def markdown_table(table: pd.DataFrame, floatfmt: str = ".3g", right: bool = False) -> str:
    """A GitHub-flavoured markdown table of ``table`` (no extra dependency).

    Floats are formatted with ``floatfmt`` (NaN as an empty cell); ``right`` aligns every
    column to the right.
    """
    def fmt(v: Any) -> str:
        if isinstance(v, float | np.floating):
            return "" if math.isnan(v) else format(float(v), floatfmt)
        return str(v)

    rule = "---:" if right else "---"
    lines = ["| " + " | ".join(map(str, table.columns)) + " |",
             "|" + "|".join(rule for _ in table.columns) + "|"]
    lines += ["| " + " | ".join(fmt(v) for v in row) + " |" for row in table.itertuples(index=False)]
    return "\n".join(lines)


def plot_sweep(sweep: Sweep, df: pd.DataFrame, out_dir: str | Path,
               metrics: Sequence[str] = METRICS, dpi: int = 90) -> list[Path]:
    """One figure per swept axis: each metric against it, one line per controller.

    Line style tells the base case; a random axis is drawn as a scatter of its runs.
    Other axes: a factor axis listing 1.0 is held at
    nominal; any other axis is averaged over, with the min-max band shaded.  Only runs of
    status ``ok`` are drawn; the title says how many others were left out.  An
    acceleration-only run does not depend on a ``Contour.*`` axis: it is drawn as a
    horizontal line across it.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    ok = df[df["status"] == OK]
    left_out = len(df) - len(ok)
    paths = []
    styles = ["-", "--", ":", "-."]
    lines = _lines(sweep)
    colors = {label: f"C{i}" for i, (label, _) in enumerate(lines)}
    for axis in sweep.axes:
        on_axis = pd.notna(pd.to_numeric(ok[axis.name], errors="coerce"))
        flat = ok[~on_axis] if axis.contour_only else ok.iloc[:0]  # acceleration-only runs
        sub = ok[on_axis] if sweep.combine == "one-at-a-time" or axis.contour_only else ok
        held = []
        drawn = []  # the other random axes: a scatter shows every run, nothing is averaged
        for other in sweep.axes:
            if other is axis or sweep.combine == "one-at-a-time":
                continue
            if other.factors and 1.0 in other.values:
                sub = sub[np.isclose(pd.to_numeric(sub[other.name]), 1.0)]
                held.append(f"{other.name} at nominal")
            elif axis.random is not None and other.random is not None:
                drawn.append(other.name)
            else:
                held.append(f"mean over {other.name} (band: min-max)")
        if drawn:
            held.append(f"each run a point, {len(drawn)} other axes drawn at random too "
                        f"({', '.join(drawn)})" if len(drawn) > 1 else
                        f"each run a point, {drawn[0]} drawn at random too")
        if sub.empty:
            continue
        scale, _ = display_scale(axis)
        nrow = math.ceil(len(metrics) / 3)
        # a fixed grid (constrained layout measured every tick label of every panel: about
        # half of a figure's time, 0.6 s of 1.2 for nine panels)
        fig, axs = plt.subplots(nrow, 3, figsize=(12, 3.2 * nrow), squeeze=False)
        fig.subplots_adjust(left=0.07, right=0.99, bottom=0.28 / nrow, top=1 - 0.3 / nrow,
                            wspace=0.28, hspace=0.55)
        for k, metric in enumerate(metrics):
            ax = axs[k // 3][k % 3]
            for b_i, base in enumerate(sweep.bases):
                for controller, controller_of in lines:
                    d = sub[(sub["base"] == base.name) & controller_of(sub)]
                    level = flat[(flat["base"] == base.name) & controller_of(flat)]
                    if not level.empty:
                        ax.axhline(level[metric].mean(), ls=styles[b_i % len(styles)],
                                   color=colors.get(controller),
                                   label=f"{base.name}, {controller} (no {axis.name})")
                    if d.empty:
                        continue
                    x = pd.to_numeric(d[axis.name]) * scale
                    if axis.random is not None:  # each run its own value: a scatter
                        ax.plot(x, d[metric], ".", ms=1.5, color=colors.get(controller),
                                label=f"{base.name}, {controller}", rasterized=True)
                        continue
                    g = d.assign(_x=x).groupby("_x")[metric]
                    mean = g.mean()
                    ax.plot(mean.index, mean.values, styles[b_i % len(styles)], marker="o", ms=3,
                            color=colors.get(controller), label=f"{base.name}, {controller}")
                    if g.size().max() > 1:
                        ax.fill_between(mean.index, g.min().values, g.max().values,
                                        color=colors.get(controller), alpha=0.15, lw=0)
            sig = metric.removesuffix("_um")
            ax.set_title(sig, fontsize=9)
            ax.set_xlabel(axis.label)
            ax.set_ylabel(f"{sig} [um]")
            ax.grid(True, alpha=0.3)
        axs[0][0].legend(fontsize=7)
        if left_out:
            held.append(f"{left_out} runs not ok left out")
        title = (f"{sweep.name}: metrics against {axis.label}"
                 + (f" ({'; '.join(held)})" if held else ""))
        fig.suptitle(textwrap.fill(title, 150), fontsize=10)  # (12 in at 10 pt: ~150 chars)
        path = plot_path(out, axis)
        with atomic_output(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format="png")
        plt.close(fig)
        paths.append(path)
    return paths


def plot_path(out_dir: str | Path, axis) -> Path:
    """The figure of ``axis`` in the sweep's folder: ``plot_<axis>.png``."""
    return Path(out_dir) / f"plot_{_safe(axis.name)}.png"


def _lines(sweep: Sweep) -> list[tuple[str, Any]]:
    """The lines of a plot: one per controller, and per block of the contour role when the
    sweep lists several (``[sweep] contour``): ``(label, rows selector)``."""
    out = []
    for controller in sweep.controllers:
        for block in sweep.contours if Controller(controller).contour else (None,):
            def rows(df, controller=controller, block=block):
                pick = df["controller"] == controller
                return pick & (df["contour"] == block) if block is not None else pick
            out.append((controller if block is None else f"{controller} ({block})", rows))
    return out


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)


def report(sweep: Sweep, df: pd.DataFrame, out_dir: str | Path) -> tuple[pd.DataFrame, list[Path]]:
    """Write ``table.md`` (the summary in display units) and the plots; return both."""
    out = Path(out_dir)
    table = summary_table(sweep, df)
    bad = int((df["status"] != OK).sum())
    note = (f"{bad} of {len(df)} runs did not complete (status not ok): their metrics are left "
            "out of this table and of the plots; the partial values are in results.csv.\n\n"
            if bad else "")
    with atomic_output(out / TABLE_FILE) as tmp:
        tmp.write_text(f"# Sweep {sweep.name}\n\n{sweep.description}\n\n{note}"
                       + markdown_table(table) + "\n", encoding="utf-8")
    return table, plot_sweep(sweep, df, out)
