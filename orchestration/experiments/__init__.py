"""The paper's experiments (Section 5) and the one calibration made to reproduce them.

- Experiment 1: a circle of 150 um radius at 15 mm/s, its reference made from
  ``circle.png`` (:data:`SHAPES_DIR`) by the trajectory pipeline (as the paper does), 5 laps,
  10 harmonics (30 fit the pixel noise of the drawn circle and ripple its acceleration
  reference by +/-5 %; 10 keep it within +/-0.5 %);
- Experiment 2: a free-form closed shape at 20 mm/s (``freeform.png``,
  4 mm across: "relatively bigger"), one lap, 30 harmonics (the shape needs them: 20
  leave 0.9 px of fit error).

Each runs with the acceleration controller alone and with the contour controller added.

Calibration (see ``docs/reproduction.md``): the paper gives no disturbance. The plant's
physics is chosen first (:meth:`components.StageParams.nominal`); then *one* scalar, the
friction level (Coulomb and breakaway force of both axes scaled together), is fitted so
that the acceleration-controller-only circle run gives the paper's mean abs e_n of
2.511 um.  The other seven numbers of the paper's table are predictions.  The fitted
level of the default reading is the default of the plant parameters themselves
(:data:`components.stage.CALIBRATED_FRICTION_SCALE`), so every command, the Python
``run()`` and the FMUs' start values use the calibrated stage.

Readings (:data:`READINGS`): the text leaves open choices that decide the result (Eq. 21
parallel or cascaded, the exponent of Eq. 27's reaching law, the length unit of k1 and
k2, the timing of the look-ahead).  Each reading is a set of parameter values with its
own friction scale, fitted by the same procedure; ``contouring paper --reading NAME``
runs one.

The module imports nothing heavier than the blocks and the system description: the
trajectory pipeline, pandas and the run are imported by the functions that use them, so
the command line lists the readings and plants in ``--help`` without loading numpy.
"""

from __future__ import annotations

import importlib.resources
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any

from components.common.atomic import atomic_output
from components.dob import FEEDBACK_FORMS
from components.roles import AXES, PLANT
from components.roles import CONTOUR as CONTOUR_ROLE
from components.stage import CALIBRATED_FRICTION_SCALE, NOMINAL_FC, NOMINAL_FS
from components.table import A_AHEAD as PAPER_A_AHEAD
from components.table import V_AHEAD as PAPER_V_AHEAD
from orchestration.engines.interrupts import is_interruption
from orchestration.engines.slaves import check_parameters
from orchestration.metric_keys import ESTIMATES, metric_key
from orchestration.system import (
    GAUSS_SEIDEL,
    PAPER_BLOCKS,
    SystemDescriptionError,
    paper_system,
    played_parameters,
)

if TYPE_CHECKING:
    import pandas as pd

    from orchestration.results import Results
    from trajectory.table import ReferenceTable

#: The paper's shapes: package data of ``orchestration`` (``orchestration/data/shapes/``),
#: found with :mod:`importlib.resources` so an installed wheel has them too.
SHAPES_DIR = Path(str(importlib.resources.files("orchestration").joinpath("data", "shapes")))

#: The metrics of a run ``summary.csv`` keeps (um), and the paper's (:data:`PAPER_PREFIX`).
SUMMARY_METRICS = (metric_key("mean_abs", "e_n"), metric_key("mean_abs", "e_t"),
                   metric_key("mean_abs", "e_contour"), metric_key("max_abs", "e_contour"))
PAPER_PREFIX = "paper_"
PAPER_METRICS = tuple(PAPER_PREFIX + metric_key("mean_abs", e) for e in ESTIMATES)
#: Columns of ``summary.csv``.
SUMMARY_COLUMNS = ("reading", "experiment", "controller", "contour_block", *SUMMARY_METRICS, *PAPER_METRICS,
                   "saturated_fraction", "status")
#: The summary of a series (``summary.partial.csv`` when a run did not complete).
SUMMARY_FILE = "summary.csv"


class Controller(StrEnum):
    """The two controllers of Section 5, by the names results and sweep files use.

    ``ACCELERATION``: the acceleration controller with disturbance observer alone
    (Eqs. 19-23); ``CONTOUR``: with the sliding-mode contour controller added (Eqs. 24-29).
    """

    ACCELERATION = "acceleration"
    CONTOUR = "acceleration+contour"

    @property
    def contour(self) -> bool:
        """Whether the contour controller acts (Eq. 29's i_c)."""
        return self is Controller.CONTOUR

    def loop(self, contour_block: str | None = None) -> dict[str, Any]:
        """The keyword arguments ``contour`` and ``blocks`` of :func:`orchestration.run.run`
        (and :class:`orchestration.engines.batch.BatchRun`) for this controller.

        ``ACCELERATION``: the paper's contour block stays in the loop with its current off,
        so its estimate of Eq. 24 is recorded (the same for every ``contour_block``: one
        baseline to compare the contour controllers with); ``CONTOUR``: the block
        ``contour_block`` of the contour role (default: the paper's sliding-mode controller;
        ``none``: no contour block, the per-axis loop, e_n and e_t from the path frame).
        """
        if not self.contour:
            return {"contour": False, "blocks": None}
        return {"contour": True,
                "blocks": None if contour_block is None else {CONTOUR_ROLE: contour_block}}

    def block(self, contour_block: str | None = None) -> str:
        """What the contour role holds in this controller's runs, as ``summary.csv`` names
        it: the block (``none`` for no contour block), or the paper's block with ``(off)``
        for the acceleration controller alone."""
        if not self.contour:
            return f"{PAPER_BLOCKS[CONTOUR_ROLE]} (off)"
        return contour_block or PAPER_BLOCKS[CONTOUR_ROLE]

    def parameters(self, values: Mapping[str, Any], contour_block: str | None = None) -> dict:
        """``values`` for this controller's runs: a contour block's own parameters
        (``Contour.*``) go to the runs of that block only, unless it is the paper's block
        (the acceleration-only runs keep the paper's block, off, which the values fit)."""
        if self.contour or contour_block in (None, PAPER_BLOCKS[CONTOUR_ROLE]):
            return dict(values)
        return {k: v for k, v in values.items() if not k.startswith(CONTOUR_ROLE + ".")}


#: The controllers' names, in the order of the paper's tables.
CONTROLLERS = tuple(c.value for c in Controller)


@dataclass(frozen=True)
class Experiment:
    """One of the paper's experiments: the shape, its scale and feed, the paper's values.

    ``paper`` maps a controller name to the paper's (mean abs e_n, mean abs e_t) in um.
    """

    name: str
    title: str
    image: str
    size: float  # largest extent of the shape [m]
    feed: float  # tangential feed [m/s]
    laps: int
    harmonics: int
    paper: Mapping[str, tuple[float, float]]

    @property
    def trajectory(self) -> dict[str, Any]:
        """The keyword arguments of :func:`trajectory.pipeline.generate_reference` (SI units)."""
        return {"size": self.size, "feed": self.feed, "laps": self.laps, "harmonics": self.harmonics}

    def reference(self, shapes_dir: Path = SHAPES_DIR, **overrides: Any) -> ReferenceTable:
        """The reference table, generated from the image by the trajectory pipeline."""
        from trajectory.pipeline import generate_reference

        return generate_reference(shapes_dir / self.image, **{**self.trajectory, **overrides})


EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment("circle", "Experiment 1: circle, 150 um radius, 15 mm/s", "circle.png",
               0.3e-3, 15e-3, 5, 10,
               {"acceleration": (2.511, 1.335), "acceleration+contour": (0.272, 0.202)}),
    Experiment("freeform", "Experiment 2: free-form shape, 4 mm, 20 mm/s", "freeform.png",
               4e-3, 20e-3, 1, 30,
               {"acceleration": (1.896, 0.710), "acceleration+contour": (0.191, 0.234)}),
)

@dataclass(frozen=True)
class Reading:
    """One reading of what the paper leaves open: parameter values and their calibration.

    ``parameters`` are flat ``Component.name`` values applied on top of the defaults;
    ``friction_scale`` is the friction level fitted for this reading by :func:`calibrate`
    (``tests/orchestration/test_experiments.py`` re-runs the fit); ``source`` quotes the
    paper's text the reading comes from.
    """

    name: str
    description: str
    parameters: Mapping[str, Any]
    friction_scale: float
    source: str
    v_ahead: float = PAPER_V_AHEAD
    a_ahead: float = PAPER_A_AHEAD

    def run_parameters(self, friction_scale: float | None = None) -> dict[str, Any]:
        """The reading's parameters with its friction level (or ``friction_scale``)."""
        scale = self.friction_scale if friction_scale is None else friction_scale
        return {**self.parameters, **friction_parameters(scale)}


#: The readings, by name.  The friction scale only depends on what the
#: acceleration-controller-only circle sees (Eq. 21's form, the look-ahead): the
#: readings of Eq. 27 share the literal one's.
READINGS: dict[str, Reading] = {r.name: r for r in (
    Reading("literal", "Table 1 in SI units, Eq. 27 linear (|s| sgn(s) = s), Eq. 21 parallel",
            {"Controller.feedback": "parallel"}, CALIBRATED_FRICTION_SCALE,
            "Eq. 21 as printed (a sum of two gain terms), Eq. 27 |s| sgn(s), Table 1 k = 10"),
    Reading("cascaded", "as literal, Eq. 21 read as a position loop around a velocity loop",
            {"Controller.feedback": "cascaded"}, 13.763,
            "Eq. 21 q_des'' = q_ref'' + K_v e_p + K_p e_p: the repeated e_p read as "
            "K_v (e_v + K_p e_p)"),
    Reading("k-per-mm", "as literal, k1 and k2 in A per mm/s (1000 x the SI gain)",
            {"Controller.feedback": "parallel", "Contour.length_unit": 1e-3},
            CALIBRATED_FRICTION_SCALE,
            "Table 1 k1 = k2 = 10 without a unit, Kp, Kv, C, g in 1/s or rad/s"),
    Reading("power-rate", "as literal, Eq. 27 as the power-rate law |s|^0.5 sgn(s) in SI units",
            {"Controller.feedback": "parallel", "Contour.alpha": 0.5},
            CALIBRATED_FRICTION_SCALE,
            "Eq. 27 i_c' = -[k1 k2] |s| sgn(s): an exponent lost in typesetting"),
    Reading("power-rate-mm", "as power-rate, s in mm/s",
            {"Controller.feedback": "parallel", "Contour.alpha": 0.5,
             "Contour.length_unit": 1e-3}, CALIBRATED_FRICTION_SCALE,
            "Eq. 27 with an exponent and Table 1's k1, k2 in A per (mm/s)^0.5"),
    Reading("zero-delay", "as literal, look-ahead of a loop without delay (v 0, a 0.5 samples)",
            {"Controller.feedback": "parallel"}, 2.609,
            "Section 3.3 'one sampling time ahead ... two': compensates a one-sample "
            "delay this loop does not have", v_ahead=0.0, a_ahead=0.5),
)}
#: The reading ``contouring paper`` runs by default (criterion: ``docs/reproduction.md``).
DEFAULT_READING = "literal"

#: Friction scale per form of Eq. 21 alone (the sweep's ``feedback``; the forms are
#: :data:`components.dob.FEEDBACK_FORMS`): the reading that differs from the literal one
#: only in that form.
FRICTION_SCALE: dict[str, float] = {
    form: READINGS["literal" if form == "parallel" else form].friction_scale
    for form in FEEDBACK_FORMS
}


def reading(name: str | Reading) -> Reading:
    """The :class:`Reading` called ``name``; an unknown name is refused, listing the known."""
    if isinstance(name, Reading):
        return name
    try:
        return READINGS[name]
    except KeyError:
        from orchestration.run import RunError

        raise RunError(f"unknown reading {name!r}; known: {', '.join(READINGS)}") from None


def friction_parameters(scale: float) -> dict[str, float]:
    """``Plant.Fc.*`` and ``Plant.Fs.*``: the physical friction level times ``scale``."""
    out = {}
    for axis in AXES:
        out[f"{PLANT}.Fc.{axis}"] = round(NOMINAL_FC * scale, 9)
        out[f"{PLANT}.Fs.{axis}"] = round(NOMINAL_FS * scale, 9)
    return out


#: The uncalibrated physical plant (``--plant nominal``): friction at its physical level.
NOMINAL_PLANT = friction_parameters(1.0)
PLANTS = ("calibrated", "nominal")


def calibrated_parameters(feedback: str = "parallel") -> dict[str, Any]:
    """The paper-reproduction parameters for one reading of Eq. 21."""
    return {"Controller.feedback": feedback, **friction_parameters(FRICTION_SCALE[feedback])}


def calibrate(
    which: str | Reading = DEFAULT_READING,
    target_um: float = 2.511,
    bracket: tuple[float, float] = (0.25, 30.0),
    xtol: float = 1e-3,
) -> float:
    """Fit the friction scale so the acceleration-only circle gives ``target_um`` mean abs e_n.

    ``which`` is a reading (:data:`READINGS`).  Uses the direct backend (identical to
    the FMUs to round-off) and scipy's ``brentq``.
    """
    from scipy.optimize import brentq

    from orchestration.run import run

    r = reading(which)
    table = EXPERIMENTS[0].reference()

    def residual(scale: float) -> float:
        res = run(table, contour=False, backend="direct", parameters=r.run_parameters(scale),
                  v_ahead=r.v_ahead, a_ahead=r.a_ahead)
        if not res.complete:
            raise RuntimeError(f"calibration run failed at scale {scale}: {res.error}")
        return res.metrics[metric_key("mean_abs", "e_n")] - target_um

    return float(brentq(residual, *bracket, xtol=xtol))


#: The ``status`` of a run the contour block refused before it started (its path check).
REFUSED = "refused"


def path_refusal(table: ReferenceTable, system: Any) -> str | None:
    """Why a block of ``system`` refuses the path of ``table`` before any run (its catalogue
    entry's pre-run check: the circle-only polar controller on another path), or None."""
    from orchestration.engines.prerun import RunError, check_paths, table_columns

    try:
        check_paths(table_columns(table), system)
    except RunError as exc:
        return str(exc)
    return None


def run_paper(
    out_dir: str | Path,
    *,
    backend: str = "fmi",
    order: str = GAUSS_SEIDEL,
    reading_name: str | Reading = DEFAULT_READING,
    plant: str = "calibrated",
    parameters: Mapping[str, Any] | None = None,
    experiments: tuple[Experiment, ...] = EXPERIMENTS,
    reference_overrides: Mapping[str, Any] | None = None,
    fmu_dir: str | Path | None = None,
    progress: bool = False,
    on_run: Callable[[str, str, Results], None] | None = None,
    contour: str | None = None,
    record: Mapping[str, Any] | None = None,
    blocks: Mapping[str, str | None] | None = None,
) -> pd.DataFrame:
    """Run the paper's experiments with and without the contour controller.

    ``contour`` is the block of the contour role for the runs with the contour controller
    (default: the paper's sliding-mode controller; ``none``: no contour block; see
    :meth:`Controller.loop`); ``parameters`` of another block than the paper's
    (``Contour.*``) apply to its runs only (:meth:`Controller.parameters`).  ``blocks``
    picks the block of another role for every run (``{"Reference": "RepetitiveControl"}``:
    it plays the experiment's reference, :func:`orchestration.system.played_parameters`;
    a reference it cannot play is a :data:`REFUSED` run, like a path a block refuses).
    ``record`` adds entries to every run's sidecar (the CLI's ``gains_file``).

    ``reading_name`` picks the reading (:data:`READINGS`) with its calibrated friction;
    ``plant = "nominal"`` replaces that friction by the physical level (no calibration).
    Writes, under ``out_dir``: ``<experiment>_<controller>.csv`` with its sidecar for
    each run, ``<experiment>.png`` (XY paths with a magnified region and the errors over
    time, like Figs. 5-10), and ``summary.csv``.  Returns the summary table, with a
    ``status`` per run (``ok``, ``incomplete``, or :data:`REFUSED` where the contour block
    refuses the experiment's path before any run, its reason in ``error``: the circle-only
    PolarContour on the free-form; the other runs go on).

    A run cut short (an error, Ctrl-C, SIGTERM) is written as
    ``<experiment>_<controller>.partial.csv``, the figure holding it as
    ``<experiment>.partial.png`` and the summary as ``summary.partial.csv``; Ctrl-C or SIGTERM
    also ends the series there (``attrs["interrupted"]``). ``attrs["file"]`` is the
    summary's path.
    """
    import pandas as pd

    from orchestration.results import output_path, plot_runs
    from orchestration.run import RunError, run

    r = reading(reading_name)
    if plant not in PLANTS:
        raise RunError(f"plant must be one of {list(PLANTS)}, got {plant!r}")
    values = {**r.run_parameters(), **(NOMINAL_PLANT if plant == "nominal" else {}),
              **(parameters or {})}
    # refused before anything is written: the blocks' own checks, as every run makes them
    for controller in CONTROLLERS:
        loop = _loop(controller, contour, blocks)
        check_parameters(paper_system(loop["contour"], blocks=loop["blocks"])
                         .with_parameters(Controller(controller).parameters(values, contour))
                         .components)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    interrupted = False
    for exp in experiments:
        table = exp.reference(**(reference_overrides or {}))
        table.to_csv(out / f"{exp.name}_reference.csv")
        runs = []
        for controller in CONTROLLERS:
            loop = _loop(controller, contour, blocks)
            own = Controller(controller).parameters(values, contour)
            block = Controller(controller).block(contour)
            why = path_refusal(table, paper_system(loop["contour"], blocks=loop["blocks"])
                               .with_parameters(own))
            try:  # a block of the Reference role plays the experiment's own table
                own = {**played_parameters(loop["blocks"], table,
                                           out / f"{exp.name}_reference.csv", r.v_ahead,
                                           r.a_ahead), **own}
            except SystemDescriptionError as exc:
                why = why or str(exc)
            if why is not None:  # a block for other paths (the circle-only polar controller)
                rows.append({
                    "reading": r.name, "experiment": exp.name, "controller": controller,
                    "contour_block": block,
                    **dict.fromkeys(SUMMARY_METRICS, float("nan")),
                    **dict(zip(PAPER_METRICS, exp.paper[controller], strict=True)),
                    "saturated_fraction": float("nan"),
                    "status": REFUSED, "complete": True, "error": why,
                })
                continue
            res = run(table, **loop, backend=backend, order=order,
                      parameters=own, fmu_dir=fmu_dir, label=controller, progress=progress,
                      v_ahead=r.v_ahead, a_ahead=r.a_ahead)
            res.attrs.update(record or {})
            name = out / f"{exp.name}_{controller.replace('+', '_')}.csv"
            res.to_csv(output_path(name, res.complete))  # cut short: .partial
            if on_run is not None:
                on_run(exp.name, controller, res)
            m = res.metrics
            paper_n, paper_t = exp.paper[controller]
            rows.append({
                "reading": r.name, "experiment": exp.name, "controller": controller,
                "contour_block": block, **{key: m[key] for key in SUMMARY_METRICS},
                **dict(zip(PAPER_METRICS, (paper_n, paper_t), strict=True)),
                "saturated_fraction": m["saturated_fraction"],
                "status": res.status, "complete": res.complete, "error": res.error or "",
            })
            runs.append(res)
            interrupted = is_interruption(res.error)
            if interrupted:  # Ctrl-C or SIGTERM ends the series
                break
        plot = out / f"{exp.name}.png"
        plot_runs(runs, [res.attrs["label"] for res in runs],
                  output_path(plot, all(x.complete for x in runs) and not interrupted),
                  title=exp.title)
        if interrupted:
            break
    summary = pd.DataFrame(rows)
    whole = not interrupted and len(rows) == len(experiments) * len(CONTROLLERS) \
        and bool(summary["complete"].all())
    summary.attrs["file"] = str(output_path(out / SUMMARY_FILE, whole))
    summary.attrs["interrupted"] = interrupted
    with atomic_output(summary.attrs["file"]) as tmp:
        summary[list(SUMMARY_COLUMNS)].to_csv(tmp, index=False)
    return summary


def _loop(controller: str, contour: str | None,
          blocks: Mapping[str, str | None] | None) -> dict[str, Any]:
    """:meth:`Controller.loop` with the blocks of the other roles (``blocks``) added."""
    loop = Controller(controller).loop(contour)
    others = {k: v for k, v in (blocks or {}).items() if k != CONTOUR_ROLE}
    if others:
        loop["blocks"] = {**(loop["blocks"] or {}), **others}
    return loop


def score(summary: pd.DataFrame) -> float:
    """Mean ``|log(ours / paper)|`` over the seven predicted numbers of the paper's table.

    The eight numbers are mean abs e_n and e_t of both experiments and both controllers;
    the acceleration-only circle's e_n is the one fitted, so it is left out.  0 is the
    paper exactly; ``log(2)`` = 0.69 is a factor 2 on average.
    """
    logs = []
    for _, row in summary.iterrows():
        for sig in ESTIMATES:
            if row.experiment == EXPERIMENTS[0].name and row.controller == Controller.ACCELERATION \
                    and sig == "e_n":
                continue
            key = metric_key("mean_abs", sig)
            logs.append(abs(math.log(row[key] / row[PAPER_PREFIX + key])))
    return sum(logs) / len(logs)
