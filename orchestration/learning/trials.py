"""The trials of iterative learning: each a run from the same initial state, and its metrics.

Trial 0 plays the original reference (:math:`u_0 = 0`: the plain run); after trial
:math:`k` the block's update (:func:`orchestration.learning.ilc.update`) gives the
correction of trial :math:`k + 1`, played as a shaped reference table
(:func:`orchestration.learning.ilc.shaped`).  Every trial starts the plant at the
reference's first point at rest, with its observer and filters reset (a new run), so the
trials differ only by the learned signal.  The error the update reads is the measured
position minus the original reference (the encoder's, what the machine has); the metrics
are the true position's against the original path (``docs/learning.md``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from components.roles import AXES
from orchestration.learning.ilc import LearningDesign, correction_frame, shaped, update
from orchestration.results.metrics import PathDistance, path_errors, reference_frame
from orchestration.tuning.constraints import current_noise
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD, ReferenceTable

#: The per-trial metrics and their units (the tidy table's columns after ``trial``).
TRIAL_UNITS: dict[str, str] = {
    "trial": "1",
    "mean_abs_e_contour_um": "um", "max_abs_e_contour_um": "um",
    "mean_abs_e_n_um": "um", "max_abs_e_n_um": "um",
    "mean_abs_e_t_um": "um", "max_abs_e_t_um": "um",
    "current_noise_A": "A", "saturated_fraction": "1", "max_abs_u_um": "um",
    "complete": "1",
}
UM = 1e6


def trial_metrics(df: pd.DataFrame, table: ReferenceTable, u: np.ndarray, h: float,
                  distance: Any = None) -> dict[str, float]:
    """The metrics of one trial's run ``df`` against the original ``table``.

    ``e_contour``: the true position's distance to the original path
    (:func:`~orchestration.results.metrics.contour_error`); ``e_n``, ``e_t``: the true
    position's errors in the original reference's frame (Eq. 24, the frame held below
    ``v_min`` as the controller holds it); the current noise of ``docs/tuning.md`` (c)
    (:func:`orchestration.tuning.constraints.current_noise`, the commanded current ``i``);
    the fraction of steps at the amplifier's limit.  ``distance``: the original path's
    :class:`~orchestration.results.metrics.PathDistance` (the same distances, its k-d tree
    built once for all the trials), made here if not given.
    """
    n = len(df)
    data = table.data.iloc[:n]
    fed = table.shifted(PAPER_V_AHEAD, PAPER_A_AHEAD).iloc[:n]
    qx, qy = df["q_true.x"].to_numpy(), df["q_true.y"].to_numpy()
    if distance is None:
        distance = PathDistance(table.data["q_ref.x"].to_numpy(), table.data["q_ref.y"].to_numpy())
    ec = distance(qx, qy)
    frame = reference_frame(fed["v_ref.x"].to_numpy(), fed["v_ref.y"].to_numpy())
    e_n, e_t = path_errors(frame, qx, qy, data["q_ref.x"].to_numpy(), data["q_ref.y"].to_numpy())
    from orchestration.results.metrics import summarize

    sat = summarize(df).get("saturated_fraction", float("nan")) if n else float("nan")
    out = {}
    for name, e in (("e_contour", ec), ("e_n", e_n), ("e_t", e_t)):
        out[f"mean_abs_{name}_um"] = float(np.mean(np.abs(e)) * UM)
        out[f"max_abs_{name}_um"] = float(np.max(np.abs(e)) * UM)
    out["current_noise_A"] = current_noise([{a: df[f"i.{a}"].to_numpy() for a in AXES}], h)
    out["saturated_fraction"] = float(sat)
    out["max_abs_u_um"] = float(np.max(np.abs(u)) * UM)
    return out


@dataclass
class Trials:
    """What the trials gave: the per-trial table, each trial's learned signal and run."""

    design: LearningDesign
    metrics: list[dict[str, float]] = field(default_factory=list)
    signals: list[pd.DataFrame] = field(default_factory=list)
    complete: bool = True
    error: str | None = None
    #: The correction the last finished trial played [m], ``(samples, 2)``.
    last_u: np.ndarray | None = None

    @property
    def table(self) -> pd.DataFrame:
        """The tidy per-trial table, units in ``attrs["units"]``, the design beside them."""
        df = pd.DataFrame(self.metrics, columns=list(TRIAL_UNITS))
        df.attrs.update({"units": dict(TRIAL_UNITS), "design": self.design.describe(),
                         "complete": self.complete, "error": self.error})
        return df


def run_trials(table: ReferenceTable, name: str, design: LearningDesign, trials: int, *,
               blocks: Mapping[str, str | None] | None = None,
               parameters: Mapping[str, Any] | None = None, backend: str = "direct",
               signal: str = "q", start: np.ndarray | None = None,
               on_trial: Callable[[int, dict[str, float], np.ndarray], None] | None = None
               ) -> Trials:
    """Trial 0 and ``trials`` learning trials of ``design`` on ``table`` (named ``name``),
    each a fresh run (trial ``k`` plays the correction of ``k`` updates).

    ``blocks`` and ``parameters`` choose the loop as for :func:`orchestration.run.run`;
    ``signal`` is the position the update reads: ``"q"`` the encoder's (default),
    ``"q_true"`` the true one (a simulation's privilege, for comparison); ``start`` a
    correction to start from (a learned table's, shape ``(samples, 2)`` [m]; zero by
    default, so trial 0 is the plain run; a start has learned already, so the first update
    takes ``design.gamma``, not ``gamma_first``); ``on_trial(k, metrics, u)`` is called after
    each trial.  A :class:`KeyboardInterrupt` between or in trials is re-raised with the
    trials so far as its attribute ``trials`` (``complete = False``).
    A run that stops early (an interruption, a failing slave) ends the trials: what
    finished is kept, ``complete`` is ``False`` and ``error`` says why.
    """
    from orchestration.run import run

    if signal not in ("q", "q_true"):
        raise ValueError(f"signal must be 'q' or 'q_true', got {signal!r}")
    if not (isinstance(trials, int) and trials >= 1):
        raise ValueError(f"trials must be a whole number >= 1, got {trials!r}")
    h = float(table.data["t"].iloc[1] - table.data["t"].iloc[0])
    u = np.zeros((len(table.data), len(AXES))) if start is None else np.asarray(start, float)
    out = Trials(design)
    try:
        _trials(table, name, design, trials, blocks, parameters, backend, signal, u, h, out,
                on_trial, run, 0 if start is None else 1)
    except KeyboardInterrupt as exc:
        out.complete, out.error = False, "interrupted by the user (Ctrl-C)"
        exc.trials = out
        raise
    return out


def _trials(table, name, design, trials, blocks, parameters, backend, signal, u, h, out,
            on_trial, run, learned_before) -> None:
    distance = PathDistance(table.data["q_ref.x"].to_numpy(), table.data["q_ref.y"].to_numpy())
    for k in range(trials + 1):
        played = table if not u.any() else shaped(table, u, name)
        res = run(played, blocks=blocks, parameters=parameters, backend=backend,
                  label=f"trial {k}")
        df = res.df
        if not res.complete:
            out.complete, out.error = False, res.error
            break
        row = {"trial": k, **trial_metrics(df, table, u, h, distance), "complete": True}
        out.metrics.append(row)
        out.signals.append(correction_frame(table, u))
        out.last_u = u
        if on_trial is not None:
            on_trial(k, row, u)
        e = np.column_stack([df[f"{signal}.{a}"].to_numpy() - table.data[f"q_ref.{a}"].to_numpy()
                             for a in AXES])
        u = update(u, e, design, table, k + learned_before)  # gamma_first: first only
