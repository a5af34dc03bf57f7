"""Any gains file judged under the current rules of ``docs/tuning.md`` (``contouring gains
check``; ``contouring tune`` prints the same table of its result).

:func:`check_gains` evaluates a gains file (a tuned one or a user's own) on the training
runs with the same :class:`~orchestration.tuning.tune.Problem` a tune uses: every
constraint's value, bound and margin, the |S| peak at the nominal plant and at each corner
(Changes 9), and the objective on each training run; :func:`evaluation_table` makes that
table of one evaluation (the check's, or a tune's best), :func:`format_table` prints it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from orchestration.tuning import constraints as limits
from orchestration.tuning.gains import NO_BLOCK, GainsError, GainsFile, read

#: The columns of the table (one row per constraint, plant peak, or training figure).
COLUMNS = ("kind", "name", "plant", "value", "bound", "unit", "margin", "satisfied", "active")
#: The training figure reported per run and as the objective.
OBJECTIVE_UNIT = "um"


def _row(kind: str, name: str, plant: str, value: float, bound: float, unit: str
         ) -> dict[str, Any]:
    evaluated = not (isinstance(value, float) and math.isnan(value))
    has_bound = math.isfinite(bound)
    margin = limits.margin(value, bound) if evaluated and has_bound else math.nan
    return {"kind": kind, "name": name, "plant": plant, "value": float(value),
            "bound": float(bound), "unit": unit, "margin": margin,
            "satisfied": (not evaluated) or (not has_bound) or margin <= 0,
            "active": evaluated and has_bound and limits.active(value, bound)}


def evaluation_table(evaluation: Any, block: str | None = None) -> pd.DataFrame:
    """The table of one :class:`~orchestration.tuning.tune.Evaluation`: a row per
    constraint (``kind`` "constraint"; ``margin`` = value / bound - 1, > 0 violated; NaN:
    not evaluated, "n/a"), per plant's |S| peak ("peak": nominal and the four corners,
    Changes 9; the constraint ``sensitivity_peak`` is their worst), the objective and each
    training run's mean |e_contour| ("training", in um, no bound).

    ``attrs``: ``block``, ``feasible``, ``violated`` (the constraints past their bound),
    ``objective`` [um]."""
    rows = [_row("constraint", name, "worst" if name.startswith("sensitivity") or
                 name.startswith("corner") else "nominal", value, bound, unit)
            for name, (value, bound, unit) in evaluation.constraints.items()]
    rows += [_row("peak", "sensitivity_peak", plant, value, limits.S_PEAK_MAX, "1")
             for plant, value in evaluation.peaks.items()]
    objective = evaluation.objective
    rows.append(_row("training", "objective (mean over the runs)", "nominal", objective,
                     math.nan, OBJECTIVE_UNIT))
    for run, metrics in evaluation.training.items():
        rows.append(_row("training", f"mean_abs_e_contour {run}", "nominal",
                         float(metrics.get("mean_abs_e_contour_um", math.nan)), math.nan,
                         OBJECTIVE_UNIT))
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    violated = [r["name"] for r in rows if r["kind"] == "constraint" and not r["satisfied"]]
    if not math.isfinite(objective):
        violated.append("the training runs (a run did not complete)")
    table.attrs.update({"block": block or NO_BLOCK, "feasible": not violated,
                        "violated": violated, "objective": objective})
    return table


def _training(gains: GainsFile | None, block: str | None, base: Mapping[str, Any],
              names: Sequence[str] | None) -> list[tuple[str, Any]]:
    """The training runs: ``names`` (experiments or reference CSV paths), else the file's
    own (``train_sources``, else ``train``), else the paper's experiments the block accepts
    (``docs/tuning.md`` Changes 5)."""
    from orchestration.experiments import EXPERIMENTS, path_refusal
    from orchestration.system import build_system
    from trajectory.table import ReferenceTable

    by_name = {e.name: e for e in EXPERIMENTS}
    given = list(names or [])
    if not given and gains is not None:
        provenance = gains.provenance
        given = [s.split()[1] if s.startswith("experiment ") else s
                 for s in provenance.get("train_sources", [])] or \
            [t for t in str(provenance.get("train", "")).split(",") if t]
    explicit = bool(given)
    out = []
    for item in given or list(by_name):
        if item in by_name:
            out.append((item, by_name[item].reference()))
        elif Path(item).is_file():
            out.append((Path(item).stem, ReferenceTable.read_csv(item)))
        else:
            raise GainsError(f"training run {item!r}: neither an experiment "
                             f"({', '.join(by_name)}) nor a reference CSV file")
    blocks = {"Contour": NO_BLOCK if block is None else block}
    kept = [(n, t) for n, t in out
            if explicit or path_refusal(t, build_system(t, True, dict(base), blocks=blocks)) is None]
    if not kept:
        raise GainsError(f"{block or NO_BLOCK} accepts none of the training runs")
    return kept


def check_gains(source: str | Path | GainsFile, contour: str | None = None,
                training: Sequence[str] | None = None, reading: str | None = None
                ) -> pd.DataFrame:
    """Judge the gains of ``source`` (a gains file's path, or a :class:`GainsFile`) under
    the current rules: :func:`evaluation_table` of the gains on the training runs.

    Parameters
    ----------
    source
        The gains file.
    contour
        The block it must be for (``"none"``: the per-axis loop); ``None`` takes the
        file's.  A file of another block is refused (:class:`GainsError`, naming both).
    training
        Experiment names or reference CSV paths; default the file's own training runs
        (its provenance), else the paper's experiments the block accepts.
    reading
        The reading of the paper (``READINGS``); default the file's, else ``literal``.

    The bound of (c) is measured again (Table 1's loop on the same runs).  ``attrs`` as
    :func:`evaluation_table`'s, with ``source`` and ``training`` (the run names).
    """
    from orchestration.experiments import READINGS
    from orchestration.tuning.tune import Problem

    gains = source if isinstance(source, GainsFile) else read(source)
    label = str(source) if not isinstance(source, GainsFile) else "the gains"
    if contour is not None and contour != gains.tune.block:
        raise GainsError(f"gains file {label} is for the block {gains.tune.block}, not "
                         f"{contour}: check it with --contour {gains.tune.block}")
    block = None if gains.tune.block == NO_BLOCK else gains.tune.block
    name = reading or str(gains.provenance.get("reading", "literal"))
    if name not in READINGS:
        raise GainsError(f"reading: unknown reading {name!r}; known: {', '.join(READINGS)}")
    base = READINGS[name].run_parameters()
    runs = _training(gains, block, base, training)
    problem = Problem(block, runs, base=base, v_ahead=READINGS[name].v_ahead,
                      a_ahead=READINGS[name].a_ahead)
    problem.measure_reference_noise()
    [evaluation] = problem.evaluate_gains([dict(gains.gains)])
    table = evaluation_table(evaluation, block)
    table.attrs.update({"source": label, "training": [n for n, _ in runs],
                        "noise_reference_A": problem.noise_reference})
    return table


def _number(value: float, unit: str = "1") -> str:
    """A value as printed, labelled (a length in um, a pure number bare)."""
    if isinstance(value, float) and math.isnan(value):
        return "n/a"
    if unit == "m":
        return f"{value * 1e6:.4g} um"
    return f"{value:.4g}" + ("" if unit == "1" else f" {unit}")


def format_table(table: pd.DataFrame) -> str:
    """The table as text: one line per row (its bound and how far within or past it), the
    violated ones marked, and a last line saying feasible or which are violated."""
    lines = []
    for r in table.itertuples(index=False):
        where = f" @ {r.plant}" if r.kind == "peak" else ""
        bound = ""
        if math.isfinite(r.bound):
            bound = f" (bound {_number(r.bound, r.unit)}"
            if math.isfinite(r.margin):
                bound += (f", {-r.margin:.1%} within" if r.margin <= 0
                          else f", {r.margin:.1%} past")
            bound += ")"
        mark = ("" if r.satisfied else " VIOLATED") + (" active" if r.active else "")
        lines.append(f"  {r.name}{where}: {_number(r.value, r.unit)}{bound}{mark}")
    if table.attrs.get("feasible"):
        lines.append("feasible: every constraint within its bound")
    else:
        lines.append("infeasible: violated " + ", ".join(table.attrs.get("violated", [])))
    return "\n".join(lines)


__all__ = ["COLUMNS", "check_gains", "evaluation_table", "format_table"]
