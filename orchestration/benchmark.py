"""``contouring benchmark``: every contour block and the per-axis loop, default and tuned gains,
over the held-out test set of ``docs/tuning.md`` (issue 20 item 2).

The test set: the standard contours (:mod:`trajectory.standard`, each at
:data:`SIZE_MM` largest extent as ``docs/contours.md``) at 5, 15 and 30 mm/s with the
axis-limited feed (:mod:`trajectory.limited`), the paper's two experiments, each on the
calibrated stage and on the four corners of the robustness box (true mass +-30 %, true
K_t +-10 %, :func:`orchestration.tuning.constraints.corners`).  The training set of
``contouring tune`` is the paper's two experiments on the calibrated (nominal) stage: those
rows are marked ``training`` and ranked apart, every other row is held out.

One (controller, gains) is one batch of the batch backend: every reference and plant
variant at once (:func:`orchestration.engines.batch.run_batch` with one reference per run).
A row's metrics are over its own run's steps: the true contour error, e_n and e_t (um), the
ISO 230-4 F and G for circles (from the true position over the last revolution of the
cruise, :func:`orchestration.results.iso230.circle_figures`), the saturated fraction, the
commanded current's RMS above 1 kHz (``docs/tuning.md`` (c),
:func:`orchestration.tuning.constraints.current_noise`) and the step cost (the batch's wall
time per run-step).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from components.catalogue import for_role
from components.common.errors import ContouringError
from components.roles import AXES, CONTOUR, CONTROLLER, PLANT
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.results.iso230 import circle_figures
from orchestration.results.metrics import metric_key
from orchestration.system import NO_BLOCK
from orchestration.tuning import constraints as limits
from orchestration.tuning import gains as gains_file
from trajectory.table import ReferenceTable

#: Largest extent of each standard contour [mm] (``docs/contours.md``: fits the +-12.5 mm travel).
SIZE_MM = 10.0
#: The feeds of the test set [mm/s].
FEEDS_MM_S = (5.0, 15.0, 30.0)
#: The plant variants: the calibrated stage and the corners of the box (mass, K_t factors).
PLANT_VARIANTS = ("nominal", "M-30% Kt-10%", "M-30% Kt+10%", "M+30% Kt-10%", "M+30% Kt+10%")
#: The block of the contour role that is refused off circles.
POLAR = "PolarContour"
#: The contours that are circles (the standard one and the paper's): where every block runs.
CIRCLES = ("circle", "paper-circle")
#: The statuses of a row.
COMPLETE, NOT_TUNED, NOT_A_CIRCLE = "complete", "not tuned", "refused: not a circle"
#: The gains columns' values.
DEFAULT, TUNED = "default", "tuned"
#: The series each run keeps: the commanded current (noise) and the true position (F, G).
CURRENT = tuple(f"{CONTROLLER}.i.{a}" for a in AXES)
POSITION = tuple(f"{PLANT}.q_true.{a}" for a in AXES)
#: The columns of the leaderboard, units in the names (um, A, us; fractions are "1").
COLUMNS = ("controller", "gains", "contour", "feed_mm_s", "plant", "set",
           "mean_abs_e_contour_um", "max_abs_e_contour_um", "mean_abs_e_n_um", "max_abs_e_n_um",
           "mean_abs_e_t_um", "max_abs_e_t_um", "F_um", "G_um", "saturated_fraction",
           "current_noise_A", "step_cost_us", "steps", "status")
#: Units of the columns (the sidecar ``leaderboard.units.csv``).
UNITS = {"feed_mm_s": "mm/s", "saturated_fraction": "1 (fraction of steps)",
         "current_noise_A": "A (RMS above 1 kHz)",
         "step_cost_us": "us per step (direct backend, the shortest reference, nominal plant)",
         "steps": "1", **{c: "um" for c in COLUMNS if c.endswith("_um")}}


class BenchmarkError(ContouringError, ValueError):
    """A benchmark request that cannot be made (a bad gains directory or file); says which."""


@dataclass(frozen=True)
class Case:
    """One reference of the test set: its name, feed, table, the circle's radius and centre."""

    contour: str
    feed_mm_s: float
    table: ReferenceTable
    training: bool = False
    radius: float | None = None  # m, circles only
    centre: tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class Entry:
    """One (controller, gains) of the leaderboard: ``block`` None is the per-axis loop."""

    block: str | None
    gains: str  # DEFAULT or TUNED
    parameters: Mapping[str, float] | None  # None: tuned but no file (not tuned)

    @property
    def controller(self) -> str:
        return NO_BLOCK if self.block is None else self.block


def standard_cases(shapes: Sequence[str], feeds: Sequence[float],
                   size_mm: float = SIZE_MM) -> list[Case]:
    """The standard contours at ``feeds`` [mm/s], the limited feed, ``size_mm`` largest
    extent, one lap."""
    from orchestration.limits import stage_limits
    from trajectory.exact import generate_path
    from trajectory.standard import standard_path

    accel, jerk = stage_limits()
    out = []
    for shape in shapes:
        path, direction = standard_path(shape)
        for feed in feeds:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                gen = generate_path(path, size=size_mm * 1e-3, feed=feed * 1e-3,
                                    direction=direction or "ccw", laps=1,
                                    feed_profile="limited", axis_accel=accel, axis_jerk=jerk)
            name = shape.split(":", 1)[0]
            out.append(Case(name, feed, gen.table,
                            radius=0.5 * size_mm * 1e-3 if name == "circle" else None))
    return out


def paper_cases() -> list[Case]:
    """The paper's two experiments (the training set of ``contouring tune``)."""
    from orchestration.experiments import EXPERIMENTS

    out = []
    for e in EXPERIMENTS:
        circle = e.name == "circle"
        r = 0.5 * e.size if circle else None
        out.append(Case(f"paper-{e.name}", e.feed * 1e3, e.reference(), training=True,
                        radius=r, centre=(0.0, 0.0)))
    return out


def read_gains_dir(directory: Path | str, blocks: Sequence[str | None]) -> dict[str | None, dict]:
    """The tuned gains of each block (``None``: the per-axis loop) from the gains TOMLs of
    ``directory`` (``*.toml``, as ``contouring tune --out`` writes them).

    Raises
    ------
    BenchmarkError
        A directory that is not one, an unreadable file, a file for an unknown block, two
        files for one block.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise BenchmarkError(f"--gains-dir {directory}: not a directory")
    known = {NO_BLOCK if b is None else b: b for b in blocks}
    out: dict[str | None, dict] = {}
    seen: dict[str, Path] = {}
    for path in sorted(directory.glob("*.toml")):
        if path.stem.endswith(".partial"):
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


def entries(tuned: Mapping[str | None, Mapping[str, Any]],
            blocks: Sequence[str | None]) -> list[Entry]:
    """Every block with its defaults and with its tuned gains (None where not tuned)."""
    out = []
    for b in blocks:
        out.append(Entry(b, DEFAULT, {}))
        out.append(Entry(b, TUNED, tuned[b]["gains"] if b in tuned else None))
    return out


def benchmarked_blocks() -> list[str | None]:
    """The contour role's blocks and ``None`` (the acceleration controller alone)."""
    return [*for_role(CONTOUR), None]


def _row(entry: Entry, case: Case, plant: str, status: str, steps: int = 0) -> dict[str, Any]:
    row = dict.fromkeys(COLUMNS, math.nan)
    row.update(controller=entry.controller, gains=entry.gains, contour=case.contour,
               feed_mm_s=case.feed_mm_s, plant=plant,
               set="training" if case.training and plant == "nominal" else "held-out",
               status=status, steps=steps)
    return row


def _series_frame(outcome: Any, table: ReferenceTable) -> pd.DataFrame:
    """The reference and the true position of a run, row k+1 of the reference beside row k
    of the series (the plant after step k)."""
    n = len(outcome.series[POSITION[0]])
    d = table.data.iloc[1:n + 1]
    m = len(d)
    return pd.DataFrame({c: d[c].to_numpy() for c in ("q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y")}
                        | {f"q_true.{a}": outcome.series[p][:m] for a, p in zip(AXES, POSITION,
                                                                                strict=True)})


def step_cost(entry: Entry, base: Mapping[str, Any], cases: Sequence[Case]) -> float:
    """The direct (scalar) backend's wall time per step [us] of the loop with ``entry`` on
    the shortest of ``cases`` it runs on (the polar controller: circles), the nominal plant:
    what one step of the controller costs on its own; NaN when it runs on none."""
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
    return (time.perf_counter() - t0) / max(len(res.df), 1) * 1e6 if res.complete else math.nan


def feed_groups(cases: Sequence[Case]) -> list[list[Case]]:
    """The cases in batches of like length (one per feed, the paper's shapes with the
    nearest feed), so a batch pads little."""
    groups: dict[float, list[Case]] = {}
    feeds = sorted({c.feed_mm_s for c in cases if not c.training}) or [c.feed_mm_s for c in cases]
    for c in cases:
        key = min(feeds, key=lambda f: abs(f - c.feed_mm_s))
        groups.setdefault(key, []).append(c)
    return [groups[k] for k in sorted(groups)]


def _circle(entry: Entry, case: Case) -> dict[str, float]:
    """The polar controller's circle: the case's (it follows one given circle)."""
    if entry.block != POLAR or case.radius is None:
        return {}
    return {f"{CONTOUR}.R": case.radius, f"{CONTOUR}.centre_x": case.centre[0],
            f"{CONTOUR}.centre_y": case.centre[1]}


def evaluate(todo: Sequence[Entry], cases: Sequence[Case], base: Mapping[str, Any],
             v_ahead: float, a_ahead: float, variants: Sequence[str] = PLANT_VARIANTS,
             progress: Callable[[int], None] | None = None,
             costs: Mapping[tuple[str, str], float] | None = None) -> list[dict[str, Any]]:
    """The rows of every (controller, gains) of ``todo`` on every case on every plant
    variant: one batch (the not-tuned entries give their rows without running)."""
    plants = dict(zip(PLANT_VARIANTS, [dict(base), *limits.corners(base)], strict=True))
    combos = [(e, c, v) for e in todo for c in cases for v in variants]
    runnable = [i for i, (e, _, _) in enumerate(combos) if e.parameters is not None]
    runs = [BatchRun(True, {**plants[combos[i][2]], **combos[i][0].parameters,
                            **_circle(combos[i][0], combos[i][1])},
                     {CONTOUR: combos[i][0].controller}) for i in runnable]
    outs = run_batch([combos[i][1].table for i in runnable], runs, v_ahead=v_ahead,
                     a_ahead=a_ahead, series=CURRENT + POSITION, progress=progress) \
        if runs else []
    result = dict(zip(runnable, outs, strict=True))
    h = cases[0].table.sample_time
    rows = []
    for i, (e, c, v) in enumerate(combos):
        if e.parameters is None:
            rows.append(_row(e, c, v, NOT_TUNED))
            continue
        o = result[i]
        if o.refused is not None:
            status = NOT_A_CIRCLE if e.block == POLAR and c.radius is None else \
                f"refused: {o.refused}"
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
        row["step_cost_us"] = (costs or {}).get((e.controller, e.gains), math.nan)
        if c.radius is not None and o.error is None:
            f = circle_figures(_series_frame(o, c.table), c.radius, c.centre)
            row["F_um"], row["G_um"] = f["F_um"], f["G_um"]
        rows.append(row)
    return rows


def frame(rows: Sequence[Mapping[str, Any]]) -> pd.DataFrame:
    """The leaderboard as a tidy DataFrame, units in ``attrs``."""
    df = pd.DataFrame(list(rows), columns=list(COLUMNS))
    df.attrs["units"] = dict(UNITS)
    return df


def ranking(df: pd.DataFrame) -> pd.DataFrame:
    """One line per (controller, gains): mean |e_contour| over the held-out rows (the rank)
    and over the held-out circles alone (where every block runs, the polar controller
    included), over the training rows, the worst max, the mean noise and saturation, the
    status.  A (controller, gains) with fewer complete held-out rows than the most (the
    polar controller: circles only) is ranked after the others, its mean being over part
    of the set."""
    ok = df[df["status"] == COMPLETE]
    out = []
    for (ctrl, gains), g in df.groupby(["controller", "gains"], sort=False):
        mine = ok[(ok["controller"] == ctrl) & (ok["gains"] == gains)]
        held, train = mine[mine["set"] == "held-out"], mine[mine["set"] == "training"]
        circles = held[held["contour"].isin(CIRCLES)]
        statuses = sorted(set(g["status"]))
        out.append({"controller": ctrl, "gains": gains,
                    "held_out_mean_abs_e_contour_um": held["mean_abs_e_contour_um"].mean(),
                    "held_out_circles_mean_abs_e_contour_um":
                        circles["mean_abs_e_contour_um"].mean(),
                    "held_out_max_abs_e_contour_um": held["max_abs_e_contour_um"].max(),
                    "training_mean_abs_e_contour_um": train["mean_abs_e_contour_um"].mean(),
                    "current_noise_A": mine["current_noise_A"].mean(),
                    "saturated_fraction_max": mine["saturated_fraction"].max(),
                    "rows": len(g), "complete": len(mine), "held_out_complete": len(held),
                    "status": "; ".join(statuses)})
    r = pd.DataFrame(out)
    if not len(r):
        return r
    part = r["held_out_complete"] < r["held_out_complete"].max()
    r["ranked"] = np.where(part, "apart (part of the set)", "all held-out rows")
    r = r.assign(_part=part).sort_values(["_part", "held_out_mean_abs_e_contour_um"],
                                         na_position="last")
    return r.drop(columns="_part").reset_index(drop=True)


__all__ = ["COLUMNS", "UNITS", "BenchmarkError", "Case", "Entry", "benchmarked_blocks", "entries",
           "evaluate", "frame", "paper_cases", "ranking", "read_gains_dir", "standard_cases"]


# --- the report: docs/benchmark.md and its figures -------------------------------------

def _label(ctrl: str, gains: str) -> str:
    return f"{'per-axis (none)' if ctrl == NO_BLOCK else ctrl} {gains}"


def bars_figure(df: pd.DataFrame, path: Path) -> Path:
    """Mean |e_contour| per contour (nominal plant, the feeds averaged), a bar per
    (controller, gains)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = df[(df["status"] == COMPLETE) & (df["plant"] == "nominal")]
    table = ok.pivot_table(index="contour", columns=["controller", "gains"],
                           values="mean_abs_e_contour_um", aggfunc="mean")
    fig, ax = plt.subplots(figsize=(11, 4.8))
    n = max(len(table.columns), 1)
    width = 0.8 / n
    x = np.arange(len(table.index))
    for i, col in enumerate(table.columns):
        ax.bar(x + (i - (n - 1) / 2) * width, table[col].to_numpy(), width, label=_label(*col))
    ax.set_xticks(x, table.index, rotation=20)
    ax.set_yscale("log")
    ax.set_ylabel("mean |e_contour| [um] (nominal plant, mean over feeds)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def front_figure(rank: pd.DataFrame, path: Path) -> Path:
    """Held-out mean |e_contour| against the mean current noise above 1 kHz, one point per
    (controller, gains) that ran on every held-out row, the non-dominated ones joined (the
    front)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    r = rank.dropna(subset=["held_out_mean_abs_e_contour_um", "current_noise_A"])
    if "ranked" in r:  # a mean over part of the set (the polar controller) is not comparable
        r = r[r["ranked"] == "all held-out rows"]
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for _, p in r.iterrows():
        marker = "o" if p["gains"] == TUNED else "s"
        ax.scatter(p["current_noise_A"] * 1e3, p["held_out_mean_abs_e_contour_um"], marker=marker)
        ax.annotate(_label(p["controller"], p["gains"]), (p["current_noise_A"] * 1e3,
                    p["held_out_mean_abs_e_contour_um"]), fontsize=7, xytext=(3, 3),
                    textcoords="offset points")
    pts = r.sort_values("current_noise_A")
    front, best = [], math.inf
    for _, p in pts.iterrows():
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
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _md(df: pd.DataFrame, formats: Mapping[str, str]) -> str:
    head = "| " + " | ".join(df.columns) + " |\n|" + "---|" * len(df.columns) + "\n"
    lines = []
    for _, r in df.iterrows():
        cells = []
        for c in df.columns:
            v = r[c]
            if isinstance(v, float):
                cells.append("-" if math.isnan(v) else format(v, formats.get(c, ".4g")))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def per_contour(df: pd.DataFrame) -> pd.DataFrame:
    """Mean |e_contour| [um] per contour (rows) and (controller, gains) (columns), the feeds
    and plant variants averaged (complete rows only)."""
    ok = df[df["status"] == COMPLETE]
    t = ok.pivot_table(index="contour", columns=["controller", "gains"],
                       values="mean_abs_e_contour_um", aggfunc="mean")
    t.columns = [_label(*c) for c in t.columns]
    t.index = [f"{i} (training shape)" if i.startswith("paper-") else i for i in t.index]
    t.index.name = "contour"
    return t


def _binding(tuned: Mapping[str | None, Mapping[str, Any]]) -> pd.DataFrame:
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


def findings(df: pd.DataFrame, binding: pd.DataFrame | None = None) -> list[str]:
    """The three answers of issue 20's closing note, in numbers from the leaderboard (and,
    for the third, the constraints at each optimum from the gains files)."""
    ok = df[df["status"] == COMPLETE]

    def mean(ctrl: str, gains: str, sub: pd.DataFrame) -> float:
        m = sub[(sub["controller"] == ctrl) & (sub["gains"] == gains)]
        return float(m["mean_abs_e_contour_um"].mean()) if len(m) else math.nan

    held, train = ok[ok["set"] == "held-out"], ok[ok["set"] == "training"]
    lines = []
    smc = "SlidingModeContour"
    a, b = mean(smc, DEFAULT, train), mean(smc, TUNED, train)
    c, d = mean(smc, DEFAULT, held), mean(smc, TUNED, held)
    lines.append(f"1. **The paper's controller ({smc}), tuned against Table 1's gains.** On the "
                 f"paper's experiments (training, nominal stage): {a:.4g} um with Table 1's, "
                 f"{b:.4g} um tuned; on the held-out set: {c:.4g} um with Table 1's, "
                 f"{d:.4g} um tuned (mean |e_contour|)." if not math.isnan(b) else
                 f"1. **The paper's controller ({smc})** has no tuned gains in this run: Table "
                 f"1's give {a:.4g} um on the paper's experiments and {c:.4g} um held out.")
    base = ok[(ok["controller"] == NO_BLOCK) & (ok["gains"] == TUNED)]
    if not len(base):
        lines.append("2. **Contour controllers against the tuned per-axis loop:** the per-axis "
                     "loop has no tuned gains in this run, so the comparison under the same "
                     "constraints cannot be made.")
    else:
        per = ok[ok["gains"] == TUNED].groupby(["contour", "controller"])["mean_abs_e_contour_um"] \
            .mean().unstack()
        parts = []
        for contour, r in per.iterrows():
            ref = r.get(NO_BLOCK, math.nan)
            better = {k: v for k, v in r.items() if k != NO_BLOCK and v < ref}
            if better:
                k = min(better, key=better.get)
                parts.append(f"{contour}: {k} {better[k]:.4g} um vs {ref:.4g} um "
                             f"({ref / better[k]:.2f}x; {len(better)} of "
                             f"{int(r.drop(NO_BLOCK).notna().sum())} tuned blocks beat it)")
            else:
                parts.append(f"{contour}: none beats the per-axis loop ({ref:.4g} um)")
        lines.append("2. **Tuned contour controllers against the tuned per-axis loop** (mean "
                     "|e_contour| per contour, feeds and plant variants averaged): "
                     + "; ".join(parts) + ".")
    if binding is not None and len(binding):
        parts = []
        for ctrl, g in binding.groupby("controller", sort=False):
            act = g[g["active"] == "active"]
            said = [f"{r.constraint} ({r.value if isinstance(r.value, str) else f'{r.value:.4g}'}"
                    f" of {r.bound:.4g}{'' if r.unit == '1' else ' ' + r.unit})"
                    for r in act.itertuples()]
            parts.append(f"{ctrl}: " + (", ".join(said) or "none active"))
        lines.append("3. **The constraints that bind at each optimum** (within 2 % of their "
                     "bound, from the gains files): " + "; ".join(parts) + ".")
    else:
        lines.append("3. **The constraints that bind:** no gains files in this run.")
    return lines


def report(df: pd.DataFrame, tuned: Mapping[str | None, Mapping[str, Any]], img: Path,
           wall_s: float, partial: bool, size_mm: float = SIZE_MM) -> str:
    """The markdown of ``docs/benchmark.md``: the ranking, the training rows apart, the
    per-contour table, the figures (written to ``img``), the binding constraints, the findings."""
    rank = ranking(df)
    bars = bars_figure(df, img / "benchmark_contours.png")
    front = front_figure(rank, img / "benchmark_front.png")
    counts = df["status"].value_counts()
    binding = _binding(tuned)
    not_tuned = sorted(set(df.loc[df["status"] == NOT_TUNED, "controller"]))
    text = [
        "# Benchmark: every contour controller, default and tuned gains, on held-out contours",
        "",
        f"{'**PARTIAL (cut short).** ' if partial else ''}Made by `contouring benchmark --out DIR` "
        f"(`orchestration/benchmark.py`); {len(df)} rows, {wall_s:.0f} s wall time. Statuses: "
        + ", ".join(f"{k}: {v}" for k, v in counts.items()) + ".",
        "",
        f"The test set: the standard contours ({size_mm:g} mm largest extent, one lap, the "
        "axis-limited feed) at "
        + ", ".join(f"{f:g}" for f in sorted(set(df.loc[~df["contour"].str.startswith("paper-"),
                                                         "feed_mm_s"])))
        + " mm/s, the paper's two experiments, each on the calibrated stage and the four "
        "corners of the robustness box (true mass +-30 %, true K_t +-10 %; `docs/tuning.md`). "
        "**Held out**: every row but the paper's experiments on the nominal stage, which are the "
        "training set of `contouring tune`; the ranking is by the held-out mean.",
        "",
        "Not tuned (no gains file in the gains directory): "
        + (", ".join(not_tuned) if not_tuned else "none") + ".",
        "",
        "## Ranking (mean |e_contour| over the held-out rows)",
        "",
        _md(rank, {"current_noise_A": ".3g", "saturated_fraction_max": ".3g"}),
        "## Per contour (mean |e_contour| [um], feeds and plant variants averaged)",
        "",
        "The paper's shapes are the training set on the nominal stage only; their rows here "
        "average the nominal stage (training) and the four corners (held out).",
        "",
        _md(per_contour(df).reset_index(), {}),
        f"![mean |e_contour| per contour]({img.name}/{bars.name})",
        "",
        "## Contour error against current noise",
        "",
        f"![front]({img.name}/{front.name})",
        "",
        "## The constraints at each optimum (from the gains TOMLs)",
        "",
        _md(binding, {}) if len(binding) else "No gains files.\n",
        "## Findings (numbers from this leaderboard)",
        "",
        *findings(df, binding),
        "",
    ]
    return "\n".join(text)


def write(df: pd.DataFrame, out: Path, partial: bool,
          tuned: Mapping[str | None, Mapping[str, Any]], wall_s: float,
          size_mm: float = SIZE_MM) -> list[Path]:
    """``leaderboard.csv`` (``leaderboard.partial.csv`` when cut short; the other removed),
    ``leaderboard.units.csv``, ``report.md`` and ``img/``; each file complete or absent."""
    from orchestration.atomic import atomic_output

    name = "leaderboard.partial.csv" if partial else "leaderboard.csv"
    stale = out / ("leaderboard.csv" if partial else "leaderboard.partial.csv")
    target = out / name
    with atomic_output(target) as tmp:
        df.to_csv(tmp, index=False)
    units = out / "leaderboard.units.csv"
    with atomic_output(units) as tmp:
        pd.DataFrame({"column": list(COLUMNS),
                      "unit": [UNITS.get(c, "") for c in COLUMNS]}).to_csv(tmp, index=False)
    if stale.exists() and not partial:
        stale.unlink()
    md = out / "report.md"
    text = report(df, tuned, out / "img", wall_s, partial, size_mm)
    with atomic_output(md) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return [target, units, md]
