"""The numbers of the benchmark's report, as DataFrames (no prose: the Reading is
written by hand in ``docs/benchmark.md``).

- :func:`ranking`: one line per (controller, gains), by the held-out mean;
- :func:`ratios` and :func:`spreads`: each row's improvement over a reference entry on the
  same row (the tuned per-axis loop; Table 1, i.e. the same block at its defaults), its
  median, 10th and 90th percentile and worst, overall and :func:`by` feed or size;
- :func:`worst_places`: each entry's largest max |e_contour|, on which row, where on the path;
- :func:`noise_summary`: the rows above rule (c)'s bound, per entry;
- :func:`binding` and :func:`sensitivity_corners`: the constraints at each optimum and
  |S| at the calibrated plant and the four corners of the box.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from orchestration.benchmark.evaluation import COMPLETE, DEFAULT, NOT_A_CIRCLE, ROW_KEY, TUNED
from orchestration.system import NO_BLOCK

#: The contours that are circles: where every block runs (the polar controller included).
CIRCLES = ("circle", "paper-circle")
#: The statistic the ratio tables use: an improvement is the reference's mean |e_contour|
#: over the entry's on the same row (> 1: the entry is better).
METRIC = "mean_abs_e_contour_um"
#: The percentiles of a spread.
LOW, HIGH = 10, 90


def label(ctrl: str, gains: str) -> str:
    """``"SlidingModeContour tuned"``; the per-axis loop as ``"per-axis (none) ..."``."""
    return f"{'per-axis (none)' if ctrl == NO_BLOCK else ctrl} {gains}"


def _complete(df: pd.DataFrame) -> pd.DataFrame:
    return df[df["status"] == COMPLETE]


def ranking(df: pd.DataFrame) -> pd.DataFrame:
    """One line per (controller, gains): mean |e_contour| over the held-out rows (the rank)
    and over the held-out circles alone (where every block runs, the polar controller
    included), over the training rows, the worst max, the mean noise and saturation, the
    statuses.  A (controller, gains) with fewer complete held-out rows than the most (the
    polar controller: circles only) is ranked after the others, its mean being over part
    of the set."""
    ok = _complete(df)
    out = []
    for (ctrl, gains), g in df.groupby(["controller", "gains"], sort=False):
        mine = ok[(ok["controller"] == ctrl) & (ok["gains"] == gains)]
        held, train = mine[mine["set"] == "held-out"], mine[mine["set"] == "training"]
        circles = held[held["contour"].isin(CIRCLES)]
        out.append({"controller": ctrl, "gains": gains,
                    "held_out_mean_abs_e_contour_um": held[METRIC].mean(),
                    "held_out_circles_mean_abs_e_contour_um": circles[METRIC].mean(),
                    "held_out_max_abs_e_contour_um": held["max_abs_e_contour_um"].max(),
                    "training_mean_abs_e_contour_um": train[METRIC].mean(),
                    "current_noise_A": mine["current_noise_A"].mean(),
                    "saturated_fraction_max": mine["saturated_fraction"].max(),
                    "rows": len(g), "complete": len(mine), "held_out_complete": len(held),
                    "status": "; ".join(sorted(set(g["status"].astype(str).map(status_kind))))})
    r = pd.DataFrame(out)
    if not len(r):
        return r
    part = r["held_out_complete"] < r["held_out_complete"].max()
    r["ranked"] = np.where(part, "apart (part of the set)", "all held-out rows")
    r = r.assign(_part=part).sort_values(["_part", "held_out_mean_abs_e_contour_um"],
                                         na_position="last")
    return r.drop(columns="_part").reset_index(drop=True)


def status_kind(status: str) -> str:
    """``"error: Plant ... outside the travel"`` -> ``"error"`` (the message is in the row);
    ``complete``, ``not tuned`` and ``refused: not a circle`` as they are."""
    if status.startswith(("error: ", "refused: ")) and status != NOT_A_CIRCLE:
        return status.split(":", 1)[0]
    return status


def failed(df: pd.DataFrame) -> pd.DataFrame:
    """The rows that ran and did not complete, or that a run refused (not the polar
    controller off circles): which entry, which row, the message."""
    kinds = df["status"].astype(str).map(status_kind)
    return df.loc[kinds.isin(["error", "refused"]),
                  ["controller", "gains", *ROW_KEY, "steps", "status"]].reset_index(drop=True)


def per_contour(df: pd.DataFrame) -> pd.DataFrame:
    """Mean |e_contour| [um] per (family, contour) (rows) and (controller, gains) (columns),
    the sizes, feeds and plant variants averaged (complete rows only)."""
    t = _complete(df).pivot_table(index=["family", "contour"], columns=["controller", "gains"],
                                  values=METRIC, aggfunc="mean")
    t.columns = [label(*c) for c in t.columns]
    return t


def _table1(ctrl: str) -> tuple[str, str]:
    """Table 1 for ``ctrl``: the same block at its defaults (for the per-axis loop, Table 1's
    acceleration controller, which is its own defaults)."""
    return ctrl, DEFAULT


#: The references of the ratio tables: name -> the (controller, gains) of an entry.
REFERENCES: dict[str, Callable[[str], tuple[str, str]]] = {
    "per-axis tuned": lambda ctrl: (NO_BLOCK, TUNED),
    "Table 1": _table1,
}


def ratios(df: pd.DataFrame, held_out: bool = True) -> pd.DataFrame:
    """One line per (entry, row, reference): the improvement, the reference's mean
    |e_contour| over the entry's on the same row (:data:`ROW_KEY`), both complete; an entry
    against itself is left out (Table 1 of a default entry)."""
    ok = _complete(df)
    if held_out:
        ok = ok[ok["set"] == "held-out"]
    key = list(ROW_KEY)
    by_entry = {k: g.set_index(key)[METRIC] for k, g in ok.groupby(["controller", "gains"])}
    out = []
    for (ctrl, gains), mine in by_entry.items():
        for name, ref_of in REFERENCES.items():
            ref_key = ref_of(ctrl)
            if ref_key == (ctrl, gains) or ref_key not in by_entry:
                continue
            ref = by_entry[ref_key]
            both = mine.index.intersection(ref.index)
            if not len(both):
                continue
            r = (ref.loc[both] / mine.loc[both]).rename("improvement").reset_index()
            r.insert(0, "reference", name)
            r.insert(0, "gains", gains)
            r.insert(0, "controller", ctrl)
            out.append(r)
    cols = ["controller", "gains", "reference", *key, "improvement"]
    return pd.concat(out, ignore_index=True)[cols] if out else pd.DataFrame(columns=cols)


def _stats(x: pd.Series) -> dict[str, float]:
    x = x.replace([np.inf, -np.inf], np.nan).dropna()
    if not len(x):
        return dict.fromkeys(("median", f"p{LOW}", f"p{HIGH}", "worst", "rows"), math.nan)
    return {"median": float(x.median()), f"p{LOW}": float(np.percentile(x, LOW)),
            f"p{HIGH}": float(np.percentile(x, HIGH)), "worst": float(x.min()), "rows": len(x)}


def spreads(r: pd.DataFrame) -> pd.DataFrame:
    """Per (entry, reference): the median, 10th and 90th percentile and the worst (the
    smallest) improvement over its rows, and how many rows."""
    out = [{"controller": c, "gains": g, "reference": ref, **_stats(x["improvement"])}
           for (c, g, ref), x in r.groupby(["controller", "gains", "reference"], sort=False)]
    return pd.DataFrame(out)


def by(r: pd.DataFrame, column: str, reference: str) -> pd.DataFrame:
    """Against ``reference``: per entry (rows) and value of ``column`` (``feed_mm_s``,
    ``size_mm``; columns), the cell ``"median [p10, p90] worst"`` of its improvements."""
    sub = r[r["reference"] == reference]

    def cell(x: pd.Series) -> str:
        s = _stats(x)
        if math.isnan(s["median"]):
            return "-"
        return (f"{s['median']:.3g} [{s[f'p{LOW}']:.3g}, {s[f'p{HIGH}']:.3g}] "
                f"{s['worst']:.3g}")

    if not len(sub):
        return pd.DataFrame()
    t = sub.groupby(["controller", "gains", column])["improvement"].apply(cell).unstack(column)
    t.columns = [f"{v:g}" for v in t.columns]
    t.index = pd.Index([label(c, g) for c, g in t.index], name="entry")
    return t.fillna("-")


PLACE = ("max_abs_e_contour_um", *ROW_KEY, "set", "max_e_contour_t_s", "max_e_contour_s_mm",
         "max_e_contour_along", "max_e_contour_x_mm", "max_e_contour_y_mm")


def worst_places(df: pd.DataFrame) -> pd.DataFrame:
    """Per (controller, gains), sorted worst first: its largest max |e_contour| over the
    complete rows, the row (family, contour, size, feed, plant, set) and where on the path
    it happens (time, arc length, fraction of the lap, reference position)."""
    ok = _complete(df).dropna(subset=["max_abs_e_contour_um"])
    if not len(ok):
        return pd.DataFrame(columns=["controller", "gains", *PLACE])
    idx = ok.groupby(["controller", "gains"], sort=False)["max_abs_e_contour_um"].idxmax()
    out = ok.loc[idx, ["controller", "gains", *PLACE]]
    return out.sort_values("max_abs_e_contour_um", ascending=False).reset_index(drop=True)


def noise_summary(df: pd.DataFrame) -> pd.DataFrame:
    """Per (controller, gains), over its complete held-out rows: how many are above (c)'s
    bound on its training runs (``docs/tuning.md`` Changes 10), the largest noise over that
    bound and its row, the contours of the rows above; and how many are above twice Table
    1's paper loop on the same row."""
    ok = _complete(df)
    ok = ok[ok["set"] == "held-out"]
    out = []
    for (ctrl, gains), g in ok.groupby(["controller", "gains"], sort=False):
        q = g["current_noise_A"] / g["current_noise_bound_A"]
        above = g[g["noise_above_bound"].astype(bool)]
        worst = g.loc[q.idxmax()] if q.notna().any() else None
        out.append({"controller": ctrl, "gains": gains,
                    "training_bound_A": float(g["current_noise_bound_A"].max()),
                    "held_out_rows": len(g), "above_bound": len(above),
                    "worst_noise_over_bound": float(q.max()),
                    "worst_row": "-" if worst is None else
                    f"{worst['contour']} {worst['size_mm']:g} mm {worst['feed_mm_s']:g} mm/s "
                    f"{worst['plant']}",
                    "contours_above": ", ".join(sorted(set(above["contour"]))) or "-",
                    "above_row_bound": int((g["current_noise_A"]
                                            > g["current_noise_row_bound_A"]).sum())})
    return pd.DataFrame(out)


def binding(tuned: Mapping[str | None, Mapping[str, Any]]) -> pd.DataFrame:
    """Each tuned block's constraints at its optimum (from its gains TOML): value, bound, active."""
    out = []
    for b, t in tuned.items():
        g = t["tune"]
        for name, c in g.constraints.items():
            out.append({"controller": NO_BLOCK if b is None else b, "status": g.tune.status,
                        "constraint": name, "value": c.value, "bound": c.bound, "unit": c.unit,
                        "active": "active" if c.active else "", "satisfied": c.satisfied})
    return pd.DataFrame(out, columns=["controller", "status", "constraint", "value", "bound",
                                      "unit", "active", "satisfied"])


#: The plant points of the |S| table: the calibrated plant and the four corners.
S_POINTS = ("calibrated", "M-30% Kt-10%", "M-30% Kt+10%", "M+30% Kt-10%", "M+30% Kt+10%")


def sensitivity_corners(peaks: Mapping[tuple[str, str], Any]) -> pd.DataFrame:
    """|S| peaks per entry: ``peaks[(controller, gains)]`` is a sequence of five values (the
    calibrated plant, then the corners in the order of :data:`S_POINTS`) or a string saying
    why there is none; the worst of the five beside them."""
    out = []
    for (ctrl, gains), p in peaks.items():
        row: dict[str, Any] = {"controller": ctrl, "gains": gains}
        if isinstance(p, str):
            row.update(dict.fromkeys(S_POINTS, math.nan), worst=math.nan, note=p)
        else:
            vals = [float(v) for v in p]
            row.update(dict(zip(S_POINTS, vals, strict=True)), worst=max(vals), note="")
        out.append(row)
    return pd.DataFrame(out, columns=["controller", "gains", *S_POINTS, "worst", "note"])
