"""The benchmark's files: the leaderboard, its units, ``report.md`` and its figures.

The report is generated tables only (:mod:`orchestration.benchmark.tables`) under headings
that say what each number is; what the numbers mean is the Reading of
``docs/benchmark.md``, written by hand (``docs/scripts/benchmark_doc.py`` puts a report
into that page and keeps its Reading).

A file under its final name is complete: a run cut short writes only
``leaderboard.partial.csv`` and ``leaderboard.units.partial.csv`` (every finished row), and
a finished run removes those.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from orchestration.benchmark.evaluation import COLUMNS, NOT_TUNED, UNITS
from orchestration.benchmark.tables import (
    binding,
    by,
    failed,
    label,
    noise_summary,
    per_contour,
    ranking,
    ratios,
    sensitivity_corners,
    spreads,
    status_kind,
    worst_places,
)

#: The files of a finished run (beside ``img/``).
LEADERBOARD, UNITS_FILE, REPORT = "leaderboard.csv", "leaderboard.units.csv", "report.md"
#: The figures, in ``img/``.
FIGURES = ("benchmark_contours.png", "benchmark_front.png")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def bars_figure(df: pd.DataFrame, path: Path) -> Path:
    """Mean |e_contour| per contour (calibrated stage, sizes and feeds averaged), a bar per
    (controller, gains)."""
    plt = _pyplot()
    ok = df[(df["status"] == "complete") & (df["plant"] == "calibrated")]
    table = ok.pivot_table(index="contour", columns=["controller", "gains"],
                           values="mean_abs_e_contour_um", aggfunc="mean")
    fig, ax = plt.subplots(figsize=(13, 5))
    n = max(len(table.columns), 1)
    width = 0.8 / n
    x = np.arange(len(table.index))
    for i, col in enumerate(table.columns):
        ax.bar(x + (i - (n - 1) / 2) * width, table[col].to_numpy(), width, label=label(*col))
    ax.set_xticks(x, table.index, rotation=30, ha="right")
    ax.set_yscale("log")
    ax.set_ylabel("mean |e_contour| [um] (calibrated stage, mean over sizes and feeds)")
    ax.legend(fontsize=7, ncol=3)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, plt, path)


def _save(fig: Any, plt: Any, path: Path) -> Path:
    from components.common.atomic import atomic_output

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return path


def front_figure(rank: pd.DataFrame, path: Path) -> Path:
    """Held-out mean |e_contour| against the mean current noise above 1 kHz, one point per
    (controller, gains) that ran on every held-out row, the non-dominated ones joined (the
    front)."""
    plt = _pyplot()
    r = rank.dropna(subset=["held_out_mean_abs_e_contour_um", "current_noise_A"])
    if "ranked" in r:  # a mean over part of the set (the polar controller) is not comparable
        r = r[r["ranked"] == "all held-out rows"]
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for _, p in r.iterrows():
        x, y = p["current_noise_A"] * 1e3, p["held_out_mean_abs_e_contour_um"]
        ax.scatter(x, y, marker="s" if p["gains"] == "default" else "o")
        ax.annotate(label(p["controller"], p["gains"]), (x, y), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    front, best = [], math.inf
    for _, p in r.sort_values("current_noise_A").iterrows():
        if p["held_out_mean_abs_e_contour_um"] < best:
            best = p["held_out_mean_abs_e_contour_um"]
            front.append((p["current_noise_A"] * 1e3, best))
    if front:
        ax.plot(*zip(*front, strict=True), "k--", lw=0.8, label="front (non-dominated)")
        ax.legend(fontsize=8)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("commanded current RMS above 1 kHz [mA] (mean over rows)")
    ax.set_ylabel("held-out mean |e_contour| [um]")
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    return _save(fig, plt, path)


def md(df: pd.DataFrame, formats: Mapping[str, str] | None = None, index: bool = False) -> str:
    """A markdown table of ``df`` (floats as ``.4g`` unless ``formats`` says, NaN as ``-``)."""
    if index:
        df = df.reset_index()
    formats = formats or {}
    head = "| " + " | ".join(map(str, df.columns)) + " |\n|" + "---|" * len(df.columns) + "\n"
    lines = []
    for _, r in df.iterrows():
        cells = []
        for c in df.columns:
            v = r[c]
            if isinstance(v, float | np.floating):
                cells.append("-" if math.isnan(v) else format(v, formats.get(c, ".4g")))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def set_table(cases: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """What ran (from :func:`orchestration.benchmark.cases.describe`), one line per family and
    contour: its sizes, feeds, how many plants, the steps."""
    d = pd.DataFrame(list(cases))
    if not len(d):
        return d
    out = []
    for (family, contour), g in d.groupby(["family", "contour"], sort=False):
        out.append({"family": family, "contour": contour,
                    "sizes_mm": ", ".join(f"{v:g}" for v in sorted(set(g["size_mm"]))),
                    "feeds_mm_s": ", ".join(f"{v:g}" for v in sorted(set(g["feed_mm_s"]))),
                    "plants": int(g["plants"].max()), "references": len(g),
                    "steps": int(g["steps"].sum()),
                    "training": ", ".join(sorted(set(g["training"]) - {""})) or "-"})
    return pd.DataFrame(out)


def report(df: pd.DataFrame, tuned: Mapping[str | None, Mapping[str, Any]], img: Path,
           wall_s: float, cases: Sequence[Mapping[str, Any]], command: str,
           peaks: Mapping[tuple[str, str], Any] | None = None) -> str:
    """The markdown of ``report.md``: the test set, the ranking, the spreads of the
    improvements, by feed and by size, the worst places, the noise against rule (c), |S|
    at the corners, the per-contour table, the figures (written to ``img``), the binding
    constraints.  Tables only."""
    rank = ranking(df)
    bars = bars_figure(df, img / FIGURES[0])
    front = front_figure(rank, img / FIGURES[1])
    counts = df["status"].astype(str).map(status_kind).value_counts()
    bad = failed(df)
    r = ratios(df)
    not_tuned = sorted(set(df.loc[df["status"] == NOT_TUNED, "controller"]))
    link = img.name
    text = [
        "# Benchmark: every contour controller, default and tuned gains, on held-out contours",
        "",
        f"`{command}`: {len(df)} rows, {wall_s:.0f} s wall time. Statuses: "
        + ", ".join(f"{k}: {v}" for k, v in counts.items()) + ". Not tuned (no gains file): "
        + (", ".join(not_tuned) if not_tuned else "none") + ".",
        "",
        *(["## Rows that did not complete", "", md(bad)] if len(bad) else []),
        "## The test set (what ran)",
        "",
        "Plants: `calibrated` is the stage of every command's defaults (not `--plant "
        "nominal`); the corners scale its true mass (+-30 %) and force constant (+-10 %). "
        "Held out: every row but the paper's experiments on the calibrated stage.",
        "",
        md(set_table(cases)),
        "## Ranking (mean |e_contour| over the held-out rows)",
        "",
        md(rank, {"current_noise_A": ".3g", "saturated_fraction_max": ".3g"}),
        "## Improvement per row: spreads",
        "",
        "Improvement = the reference's mean |e_contour| over the entry's, on the same row "
        "(contour, size, feed, plant); > 1: the entry is better. Held-out rows. References: "
        "the tuned per-axis loop; Table 1 (the same block at its defaults; for the per-axis "
        "loop, Table 1's acceleration controller). Worst = the smallest.",
        "",
        md(spreads(r), {"median": ".3g", "p10": ".3g", "p90": ".3g", "worst": ".3g"}),
    ]
    for ref in ("per-axis tuned", "Table 1"):
        for column, unit in (("feed_mm_s", "mm/s"), ("size_mm", "mm")):
            t = by(r, column, ref)
            text += [f"### Against {ref}, by {column.split('_')[0]} [{unit}]: "
                     "median [p10, p90] worst", "", md(t, index=True) if len(t) else "-\n"]
    text += [
        "## The largest max |e_contour| of each entry, and where",
        "",
        "The row and the reference there (time, arc length from the start, its fraction of "
        "the lap, position).",
        "",
        md(worst_places(df), {"max_e_contour_t_s": ".4f", "max_e_contour_s_mm": ".3f",
                              "max_e_contour_along": ".3f", "max_e_contour_x_mm": ".3f",
                              "max_e_contour_y_mm": ".3f"}),
        "## Current noise of each held-out row against (c)'s bound",
        "",
        "The bound (`docs/tuning.md` (c), Changes 10): twice the noise of SlidingModeContour "
        "with Table 1's gains on the entry's training runs, from this run's training rows. "
        "`above_row_bound`: rows above twice that loop's noise on the same row.",
        "",
        md(noise_summary(df), {"worst_noise_over_bound": ".4f", "training_bound_A": ".4f"}),
        "## |S| peak at the calibrated plant and the four corners",
        "",
        md(sensitivity_corners(peaks)) if peaks else "Not computed.\n",
        "## Per contour (mean |e_contour| [um], sizes, feeds and plant variants averaged)",
        "",
        md(per_contour(df), index=True),
        f"![mean |e_contour| per contour]({link}/{bars.name})",
        "",
        f"![front]({link}/{front.name})",
        "",
        "## The constraints at each optimum (from the gains TOMLs)",
        "",
    ]
    b = binding(tuned)
    text += [md(b) if len(b) else "No gains files.\n"]
    return "\n".join(text)


def write_table(df: pd.DataFrame, out: Path, names: tuple[str, str],
                columns: Sequence[str], units: Mapping[str, str], partial: bool) -> list[Path]:
    """A table and its units sidecar (``names``: the table's file, the sidecar's; ``units``
    of ``columns``), complete or ``.partial``, each written whole."""
    from components.common.atomic import atomic_output
    from orchestration.results import output_path

    paths = []
    sidecar = pd.DataFrame({"column": list(columns), "unit": [units.get(c, "") for c in columns]})
    for name, data in zip(names, (df, sidecar), strict=True):
        target = output_path(out / name, not partial)
        with atomic_output(target) as tmp:
            data.to_csv(tmp, index=False)
        paths.append(target)
    return paths


def write_rows(df: pd.DataFrame, out: Path, partial: bool) -> list[Path]:
    """The leaderboard and its units sidecar, complete or ``.partial``; each written whole."""
    return write_table(df, out, (LEADERBOARD, UNITS_FILE), COLUMNS, UNITS, partial)


def stale_partials(out: Path) -> list[Path]:
    """The partial files a finished run replaces."""
    from orchestration.results import partial_path

    return [partial_path(out / n) for n in (LEADERBOARD, UNITS_FILE)]


def write(df: pd.DataFrame, out: Path, tuned: Mapping[str | None, Mapping[str, Any]],
          wall_s: float, cases: Sequence[Mapping[str, Any]], command: str,
          peaks: Mapping[tuple[str, str], Any] | None = None) -> list[Path]:
    """A finished run: ``leaderboard.csv``, ``leaderboard.units.csv``, ``report.md`` and
    ``img/``, each complete; the partial files removed.  Interrupted while writing, every
    final file this call wrote is removed (so a final name only ever holds a finished run)
    and the interruption propagates."""
    from components.common.atomic import atomic_output

    written: list[Path] = []
    try:
        written += write_rows(df, out, partial=False)
        text = report(df, tuned, out / "img", wall_s, cases, command, peaks)
        written += [out / "img" / f for f in FIGURES]
        md_path = out / REPORT
        with atomic_output(md_path) as tmp:
            Path(tmp).write_text(text, encoding="utf-8")
        written.append(md_path)
    except BaseException:
        for p in [*written, *(out / "img" / f for f in FIGURES)]:
            p.unlink(missing_ok=True)
        raise
    for p in stale_partials(out):
        p.unlink(missing_ok=True)
    return written


__all__ = ["FIGURES", "LEADERBOARD", "REPORT", "UNITS_FILE", "md", "report", "set_table",
           "write", "write_rows", "write_table"]
