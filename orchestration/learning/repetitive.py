"""Repetitive control in a run: the lap period from the reference, the run, the lap table.

The block is :class:`components.learning.RepetitiveControl` in the Reference role; this
module gives it its table and lap period and measures each lap against the original path
(``docs/learning.md``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from components.roles import AXES, REFERENCE
from orchestration.learning.ilc import LearningError
from orchestration.tuning.constraints import current_noise
from trajectory.table import ReferenceTable

RC_BLOCK = "RepetitiveControl"
#: The lap table's columns and units.
LAP_UNITS = {"lap": "1", "t_start_s": "s", "t_end_s": "s", "mean_abs_e_contour_um": "um",
             "max_abs_e_contour_um": "um", "current_noise_A": "A", "saturated_fraction": "1"}


def lap_period(table: ReferenceTable) -> float:
    """The lap period [s] of ``table`` by the one rule,
    :func:`orchestration.system.lap_period` (from the table's record of its laps, path
    length and feed), its refusal as this module's error.

    Raises
    ------
    LearningError
        For a reference that is not periodic (one lap, or no record of its laps), naming why.
    """
    from orchestration.system import NotPeriodicError
    from orchestration.system import lap_period as recorded_lap_period

    try:
        return recorded_lap_period(table.metadata)
    except NotPeriodicError as exc:  # the one rule, orchestration.system's
        raise LearningError(str(exc)) from None


def run_repetitive(table: ReferenceTable, *, gain: float = 1.0, lead: int = 0, taps: int = 46,
                   blocks: Mapping[str, str | None] | None = None,
                   parameters: Mapping[str, Any] | None = None, period: float | None = None):
    """One run of the loop with the repetitive controller playing ``table``.

    ``period`` [s] is the lap period (from :func:`lap_period` by default).  Returns the
    run's :class:`~orchestration.results.Results` (its ``e_contour`` against the original
    path: the run's table is the original one) and the lap table (:func:`laps`).

    The block plays ``table`` itself, handed over in memory by the direct backend (its
    ``table`` parameter left empty: :func:`orchestration.run.execute`), no file between.
    """
    from orchestration.run import run

    T = lap_period(table) if period is None else float(period)
    given = {**(parameters or {}), f"{REFERENCE}.table": "",
             f"{REFERENCE}.lap_period": T, f"{REFERENCE}.gain": float(gain),
             f"{REFERENCE}.lead": int(lead), f"{REFERENCE}.taps": int(taps)}
    res = run(table, blocks={**(blocks or {}), REFERENCE: RC_BLOCK}, backend="direct",
              parameters=given, label=RC_BLOCK)
    return res, laps(res.df, T)


def laps(df: pd.DataFrame, period: float) -> pd.DataFrame:
    """Per lap of ``period`` [s] from ``t = 0``: mean and max |e_contour| [um], the current
    noise above 1 kHz [A] (``docs/tuning.md`` (c)) and the saturated fraction; the rows
    after the last whole lap (the stop ramp and the hold) are the last row, lap ``"rest"``."""
    h = float(df["t"].iloc[1] - df["t"].iloc[0])
    whole = math.floor(df["t"].iloc[-1] / period + 1e-9)
    index = np.minimum(np.floor(df["t"].to_numpy() / period + 1e-9).astype(int), whole)
    i_max = {a: float(df.attrs.get("parameters", {}).get("Plant", {}).get(f"i_max.{a}", math.inf))
             for a in AXES}
    rows = []
    for k in range(whole + 1):
        part = df[index == k]
        if part.empty:
            continue
        e = np.abs(part["e_contour"].to_numpy()) * 1e6
        sat = np.zeros(len(part), bool)
        for a in AXES:
            sat |= np.abs(part[f"i_applied.{a}"].to_numpy()) >= i_max[a] * (1 - 1e-12)
        rows.append({"lap": str(k + 1) if k < whole else "rest",
                     "t_start_s": float(part["t"].iloc[0]), "t_end_s": float(part["t"].iloc[-1]),
                     "mean_abs_e_contour_um": float(e.mean()), "max_abs_e_contour_um": float(e.max()),
                     "current_noise_A": current_noise([{a: part[f"i.{a}"].to_numpy() for a in AXES}], h),
                     "saturated_fraction": float(sat.mean())})
    out = pd.DataFrame(rows, columns=list(LAP_UNITS))
    out.attrs["units"] = dict(LAP_UNITS)
    out.attrs["lap_period_s"] = period
    return out
