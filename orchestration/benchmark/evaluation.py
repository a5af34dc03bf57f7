"""The leaderboard's rows: every (controller, gains) on every case of the test set.

One group of cases of like length (:func:`orchestration.benchmark.cases.length_groups`) is
one batch of the batch backend: every entry, reference and plant variant at once
(:func:`orchestration.engines.batch.run_batch` with one reference per run).  A row's metrics
are over its own run's steps: the true contour error, e_n and e_t (um), where along the
path the largest |e_contour| happens, the ISO 230-4 F and G for circles (from the true
position over the last revolution of the cruise,
:func:`orchestration.results.iso230.circle_figures`), the saturated fraction, the commanded
current's RMS above 1 kHz (``docs/tuning.md`` (c),
:func:`orchestration.tuning.constraints.current_noise`) against that rule's bound on the
row itself (twice the paper's loop with Table 1's gains on the same reference and plant),
and the step cost.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from components.catalogue import for_role
from components.common.errors import ContouringError
from components.roles import AXES, CONTOUR, CONTROLLER, PLANT
from orchestration.benchmark.cases import PLANT_VARIANTS, Case
from orchestration.system import NO_BLOCK

#: The block of the contour role that is refused off circles.
POLAR = "PolarContour"
#: The paper's contour block: with Table 1's gains, its current noise sets rule (c)'s bound.
PAPER_BLOCK = "SlidingModeContour"
#: The statuses of a row.
COMPLETE, NOT_TUNED, NOT_A_CIRCLE = "complete", "not tuned", "refused: not a circle"
#: How a refused row's status begins (a bad parameter value, a reference the stage refuses).
REFUSED = "refused: "
#: The gains columns' values.
DEFAULT, TUNED = "default", "tuned"
#: The series each run keeps: the commanded current (noise) and the true position (F, G).
CURRENT = tuple(f"{CONTROLLER}.i.{a}" for a in AXES)
POSITION = tuple(f"{PLANT}.q_true.{a}" for a in AXES)
#: What names a row apart from its (controller, gains).
ROW_KEY = ("family", "contour", "size_mm", "feed_mm_s", "plant")
#: The columns of the leaderboard, units in the names (um, mm, s, A, us; fractions are "1").
COLUMNS = ("controller", "gains", *ROW_KEY, "set",
           "mean_abs_e_contour_um", "max_abs_e_contour_um", "mean_abs_e_n_um", "max_abs_e_n_um",
           "mean_abs_e_t_um", "max_abs_e_t_um", "max_e_contour_t_s", "max_e_contour_s_mm",
           "max_e_contour_along", "max_e_contour_x_mm", "max_e_contour_y_mm",
           "F_um", "G_um", "saturated_fraction", "current_noise_A", "current_noise_bound_A",
           "noise_above_bound", "current_noise_row_bound_A", "step_cost_us", "steps", "status")
#: Units of the columns (the sidecar ``leaderboard.units.csv``).
UNITS = {"size_mm": "mm (largest extent)", "feed_mm_s": "mm/s",
         "saturated_fraction": "1 (fraction of steps)",
         "max_e_contour_t_s": "s (time of the largest |e_contour|)",
         "max_e_contour_s_mm": "mm (reference arc length there)",
         "max_e_contour_along": "1 (that arc length over the lap)",
         "max_e_contour_x_mm": "mm (reference position there)",
         "max_e_contour_y_mm": "mm (reference position there)",
         "current_noise_A": "A (RMS above 1 kHz)",
         "current_noise_bound_A": "A (docs/tuning.md (c) on the entry's training runs: twice "
                                  "SlidingModeContour with Table 1's gains there; Changes 10)",
         "noise_above_bound": "bool (current_noise_A above current_noise_bound_A)",
         "current_noise_row_bound_A": "A (twice SlidingModeContour with Table 1's gains on this "
                                      "row)",
         "step_cost_us": "us per step (direct backend, the shortest reference, calibrated stage)",
         "steps": "1", **{c: "um" for c in COLUMNS if c.endswith("_um")}}


class BenchmarkError(ContouringError, ValueError):
    """A benchmark request that cannot be made (a bad gains directory or file); says which."""


@dataclass(frozen=True)
class Entry:
    """One (controller, gains) of the leaderboard: ``block`` None is the per-axis loop."""

    block: str | None
    gains: str  # DEFAULT or TUNED
    parameters: Mapping[str, float] | None  # None: tuned but no file (not tuned)

    @property
    def controller(self) -> str:
        return NO_BLOCK if self.block is None else self.block


def default_gains_dir() -> Path:
    """The tuned gains the project ships, found from the package, not the current folder
    (:data:`orchestration.tuning.gains.SHIPPED_DIR`)."""
    from orchestration.tuning.gains import SHIPPED_DIR

    return SHIPPED_DIR


def read_gains_dir(directory: Path | str, blocks: Sequence[str | None]) -> dict[str | None, dict]:
    """The tuned gains of each block (``None``: the per-axis loop) from the gains TOMLs of
    ``directory`` (``*.toml``, as ``contouring tune --out`` writes them).

    A file whose name ends ``-tied.toml`` is not a block's tuned gains but a special case
    (the paper's controller with its gains tied: a per-axis PD); it is read by
    :func:`read_special` and left out here.

    Raises
    ------
    BenchmarkError
        A directory that is not one, an unreadable file, a file for an unknown block, two
        files for one block.
    """
    from orchestration.tuning import gains as gains_file

    directory = Path(directory)
    if not directory.is_dir():
        raise BenchmarkError(f"gains directory {directory}: not a directory")
    known = {NO_BLOCK if b is None else b: b for b in blocks}
    out: dict[str | None, dict] = {}
    seen: dict[str, Path] = {}
    for path in sorted(directory.glob("*.toml")):
        if path.stem.endswith(".partial") or path.stem.endswith(TIED_SUFFIX):
            continue  # an interrupted tune's best so far is not a tuned result
        try:
            g = gains_file.read(path)
        except gains_file.GainsError as exc:
            raise BenchmarkError(str(exc)) from None
        if g.tune.block not in known:
            raise BenchmarkError(f"gains file {path} is for the block {g.tune.block!r}, which "
                                 f"is not benchmarked (known: {', '.join(known)})")
        if g.tune.block in seen:
            raise BenchmarkError(f"gains files {seen[g.tune.block]} and {path} are both for "
                                 f"the block {g.tune.block}: keep one")
        seen[g.tune.block] = path
        out[known[g.tune.block]] = {"gains": dict(g.gains), "file": path, "tune": g}
    return out


#: The file-name ending of a special case's gains (``SlidingModeContour-tied.toml``).
TIED_SUFFIX = "-tied"
#: The sub-folder of a gains directory that may hold the special cases (``examples/gains/variants``).
VARIANTS = "variants"
#: The gains column of a special case.
TIED = "tuned, tied"


def read_special(directory: Path | str) -> dict[str, dict]:
    """The special cases of ``directory`` and its :data:`VARIANTS` folder
    (``<Block>-tied.toml``: the block tuned with its gains tied, issue 25): block name -> the
    same dict as :func:`read_gains_dir`'s."""
    from orchestration.tuning import gains as gains_file

    out = {}
    here = Path(directory)
    for path in sorted([*here.glob(f"*{TIED_SUFFIX}.toml"),
                        *(here / VARIANTS).glob(f"*{TIED_SUFFIX}.toml")]):
        try:
            g = gains_file.read(path)
        except gains_file.GainsError as exc:
            raise BenchmarkError(str(exc)) from None
        out[g.tune.block] = {"gains": dict(g.gains), "file": path, "tune": g}
    return out


def entries(tuned: Mapping[str | None, Mapping[str, Any]], blocks: Sequence[str | None],
            special: Mapping[str, Mapping[str, Any]] | None = None) -> list[Entry]:
    """Every block with its defaults and with its tuned gains (None where not tuned), and
    each special case of ``special`` after its block."""
    out = []
    for b in blocks:
        out.append(Entry(b, DEFAULT, {}))
        out.append(Entry(b, TUNED, tuned[b]["gains"] if b in tuned else None))
        if special and b in special:
            out.append(Entry(b, TIED, special[b]["gains"]))
    return out


def benchmarked_blocks() -> list[str | None]:
    """The contour role's blocks and ``None`` (the acceleration controller alone)."""
    return [*for_role(CONTOUR), None]


def _row(entry: Entry, case: Case, plant: str, status: str, steps: int = 0) -> dict[str, Any]:
    row = dict.fromkeys(COLUMNS, math.nan)
    row.update(controller=entry.controller, gains=entry.gains, family=case.family,
               contour=case.contour, size_mm=case.size_mm, feed_mm_s=case.feed_mm_s,
               plant=plant, set="training" if case.training and plant == PLANT_VARIANTS[0]
               else "held-out", status=status, steps=steps, noise_above_bound=False)
    return row


def _series_frame(series: Mapping[str, np.ndarray], table: Any) -> pd.DataFrame:
    """The reference and the true position of a run, row k+1 of the reference beside row k
    of the series (the plant after step k)."""
    n = len(series[POSITION[0]])
    d = table.data.iloc[1:n + 1]
    m = len(d)
    return pd.DataFrame({c: d[c].to_numpy() for c in ("q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y")}
                        | {f"q_true.{a}": series[p][:m] for a, p in zip(AXES, POSITION,
                                                                        strict=True)})


def worst_place(series: Mapping[str, np.ndarray], table: Any, distance: Any) -> dict[str, float]:
    """Where the largest |e_contour| of a run happens: the time [s], the reference's arc
    length [mm] and its fraction of the lap, the reference position [mm] (the plant after
    step k beside reference row k+1, as the metrics pair them); ``distance`` is the case's
    :class:`orchestration.results.metrics.PathDistance`."""
    x, y = (np.asarray(series[p], float) for p in POSITION)
    e = np.abs(distance(x, y))
    k = int(np.argmax(e))
    d = table.data
    j = min(k + 1, len(d) - 1)
    lap = float(d["s"].iloc[-1]) or math.nan
    return {"max_e_contour_t_s": float(d["t"].iloc[j]),
            "max_e_contour_s_mm": float(d["s"].iloc[j]) * 1e3,
            "max_e_contour_along": float(d["s"].iloc[j]) / lap,
            "max_e_contour_x_mm": float(d["q_ref.x"].iloc[j]) * 1e3,
            "max_e_contour_y_mm": float(d["q_ref.y"].iloc[j]) * 1e3}


def step_cost(entry: Entry, base: Mapping[str, Any], cases: Sequence[Case]) -> float:
    """The direct (scalar) backend's wall time per step [us] of the loop with ``entry`` on
    the shortest of ``cases`` it runs on (the polar controller: circles), the calibrated
    stage: what one step of the controller costs on its own; NaN when it runs on none."""
    from orchestration.engines.interrupts import is_interruption
    from orchestration.run import RunError, run

    mine = [c for c in cases if entry.block != POLAR or c.radius is not None]
    if entry.parameters is None or not mine:
        return math.nan
    case = min(mine, key=lambda c: len(c.table))
    t0 = time.perf_counter()
    try:
        res = run(case.table, contour=True, backend="direct",
                  parameters={**base, **entry.parameters, **_circle(entry, case)},
                  blocks={CONTOUR: entry.controller})
    except RunError:
        return math.nan
    if is_interruption(res.error):  # the master stops at a step on Ctrl-C or SIGTERM
        raise KeyboardInterrupt(res.error)
    return (time.perf_counter() - t0) / max(len(res.df), 1) * 1e6 if res.complete else math.nan


def with_costs(df: pd.DataFrame, costs: Mapping[tuple[str, str], float]) -> pd.DataFrame:
    """``df`` with each row's ``step_cost_us`` from ``costs[(controller, gains)]`` (rows that
    did not run keep NaN)."""
    ran = df["steps"] > 0
    key = list(zip(df["controller"], df["gains"], strict=True))
    df = df.copy()
    df["step_cost_us"] = [costs.get(k, math.nan) if r else math.nan
                          for k, r in zip(key, ran, strict=True)]
    return df


def _circle(entry: Entry, case: Case) -> dict[str, float]:
    """The polar controller's circle: the case's (it follows one given circle)."""
    if entry.block != POLAR or case.radius is None:
        return {}
    return {f"{CONTOUR}.R": case.radius, f"{CONTOUR}.centre_x": case.centre[0],
            f"{CONTOUR}.centre_y": case.centre[1]}


def evaluate(todo: Sequence[Entry], cases: Sequence[Case], base: Mapping[str, Any],
             v_ahead: float, a_ahead: float,
             progress: Callable[[int], None] | None = None) -> list[dict[str, Any]]:
    """The rows of every (controller, gains) of ``todo`` on every case on each of its plant
    variants (``Case.plants``): one batch (the not-tuned entries give their rows without
    running)."""
    from orchestration.engines.batch import BatchRun, run_batch
    from orchestration.metric_keys import metric_key
    from orchestration.results.iso230 import circle_figures
    from orchestration.results.metrics import PathDistance
    from orchestration.tuning import constraints as limits

    plants = dict(zip(PLANT_VARIANTS, [dict(base), *limits.corners(base)], strict=True))
    combos = [(e, c, v) for e in todo for c in cases for v in c.plants]
    runnable = [i for i, (e, _, _) in enumerate(combos) if e.parameters is not None]
    runs = [BatchRun(True, {**plants[combos[i][2]], **combos[i][0].parameters,
                            **_circle(combos[i][0], combos[i][1])},
                     {CONTOUR: combos[i][0].controller}) for i in runnable]
    outs = run_batch([combos[i][1].table for i in runnable], runs, v_ahead=v_ahead,
                     a_ahead=a_ahead, series=CURRENT + POSITION, progress=progress) \
        if runs else []
    result = dict(zip(runnable, outs, strict=True))
    h = cases[0].table.sample_time
    distances: dict[int, Any] = {}
    rows = []
    for i, (e, c, v) in enumerate(combos):
        if e.parameters is None:
            rows.append(_row(e, c, v, NOT_TUNED))
            continue
        o = result[i]
        if o.refused is not None:
            status = NOT_A_CIRCLE if e.block == POLAR and c.radius is None else \
                f"{REFUSED}{o.refused}"
            rows.append(_row(e, c, v, status))
            continue
        row = _row(e, c, v, COMPLETE if o.error is None else f"error: {o.error}", o.steps)
        for stat in ("mean_abs", "max_abs"):
            for err in ("e_contour", "e_n", "e_t"):
                row[f"{stat}_{err}_um"] = o.metrics.get(metric_key(stat, err), math.nan)
        row["saturated_fraction"] = o.metrics.get("saturated_fraction", math.nan)
        if o.steps > 1:
            row["current_noise_A"] = limits.current_noise(
                [{a: o.series[s] for a, s in zip(AXES, CURRENT, strict=True)}], h)
            if id(c) not in distances:
                q = c.table.data
                distances[id(c)] = PathDistance(q["q_ref.x"].to_numpy(), q["q_ref.y"].to_numpy())
            row.update(worst_place(o.series, c.table, distances[id(c)]))
        if c.radius is not None and o.error is None:
            f = circle_figures(_series_frame(o.series, c.table), c.radius, c.centre)
            row["F_um"], row["G_um"] = f["F_um"], f["G_um"]
        rows.append(row)
    return rows


def corner_peaks(todo: Sequence[Entry], base: Mapping[str, Any]
                 ) -> dict[tuple[str, str], list[float] | str]:
    """|S| peak (``docs/tuning.md`` (a.1), Changes 9) of every entry with gains, at the
    calibrated plant and at the four corners of the box, in the order of
    :data:`PLANT_VARIANTS`: the tuning's own computation
    (:func:`orchestration.tuning.robust.linearized_constraints`, what ``contouring gains
    check`` reports; ``inf`` where the loop is unstable); a string where the law has no
    linearization or the block refuses the gains."""
    from orchestration.tuning import constraints as limits
    from orchestration.tuning.robust import linearized_constraints
    from orchestration.tuning.tune import is_linear

    out: dict[tuple[str, str], list[float] | str] = {}
    for e in todo:
        if e.parameters is None:
            continue
        if not is_linear(e.block, {**base, **e.parameters}):
            out[(e.controller, e.gains)] = "no linearization (docs/tuning.md (a))"
            continue
        try:
            [(_, _, peaks)] = linearized_constraints(e.block, base, [dict(e.parameters)])
        except ValueError as exc:  # a parameter the block refuses (its rows are refused too)
            out[(e.controller, e.gains)] = f"{REFUSED}{exc}"
            continue
        out[(e.controller, e.gains)] = [float(peaks[p]) for p in limits.PLANTS]
    return out


#: The factor of rule (c): the bound is this times the paper's loop with Table 1's gains.
NOISE_FACTOR = 2.0


def _noise_bounds(df: pd.DataFrame) -> tuple[pd.Series, pd.Series]:
    """Per row: (c)'s bound on the training runs of the row's entry (``docs/tuning.md``
    Changes 10: :data:`NOISE_FACTOR` times the RMS of the paper's controller with Table 1's
    gains over the training runs the entry completes, the runs' mean squares averaged as
    (c) does), and the same factor times that loop's noise on the row itself."""
    ok = df[df["status"] == COMPLETE]
    table1 = ok[(ok["controller"] == PAPER_BLOCK) & (ok["gains"] == DEFAULT)]
    row = table1.set_index(list(ROW_KEY))["current_noise_A"] * NOISE_FACTOR
    row_bound = pd.Series(row.reindex(pd.MultiIndex.from_frame(df[list(ROW_KEY)])).to_numpy(),
                          index=df.index)
    reference = table1[table1["set"] == "training"].set_index("contour")["current_noise_A"]
    trained = ok[ok["set"] == "training"].groupby(["controller", "gains"])["contour"].agg(set)
    bound = {}
    for key, contours in trained.items():
        n = reference.reindex(sorted(contours)).to_numpy()
        bound[key] = NOISE_FACTOR * math.sqrt(float(np.mean(n ** 2))) if len(n) else math.nan
    keys = zip(df["controller"], df["gains"], strict=True)
    training = pd.Series([bound.get(k, math.nan) for k in keys], index=df.index, dtype=float)
    return training, row_bound


def frame(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """The leaderboard as a tidy DataFrame, units in ``attrs``, each row's current noise
    against (c)'s bound on its entry's training runs (flagged above it) and beside twice
    Table 1's paper loop on the row itself (:func:`_noise_bounds`; NaN where what it needs
    did not run)."""
    df = pd.DataFrame(list(rows), columns=list(COLUMNS))
    if len(df):
        training, row_bound = _noise_bounds(df)
        df["current_noise_bound_A"] = training
        df["current_noise_row_bound_A"] = row_bound
        df["noise_above_bound"] = (df["current_noise_A"] > training).astype(bool)
    df.attrs["units"] = dict(UNITS)
    return df


def refused_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows a run refused (a bad gains value, a reference the stage refuses), not the
    polar controller off circles (its design) nor an entry without gains."""
    s = df["status"].astype(str)
    return df[s.str.startswith(REFUSED) & (s != NOT_A_CIRCLE)]


__all__ = ["COLUMNS", "COMPLETE", "DEFAULT", "NOT_A_CIRCLE", "NOT_TUNED", "ROW_KEY", "TIED",
           "TUNED", "UNITS", "BenchmarkError", "Entry", "benchmarked_blocks", "corner_peaks",
           "default_gains_dir", "entries", "evaluate", "frame", "read_gains_dir",
           "read_special", "refused_rows", "step_cost", "with_costs"]
