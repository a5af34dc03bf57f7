"""The contour blocks compared on the paper's experiments (issue 18), in the paper's loop.

Each block of the contour role (:func:`components.catalogue.for_role`) takes the contour
controller's place in the loop of Fig. 4 (:func:`orchestration.system.build_system` with
``blocks={"Contour": kind}``), wired from its ports by the roles; ``e_n``, ``e_t`` are the
paper's Eq. 24 errors in the reference frame for every controller (the block's own
estimate where it records the same signals, the metrics' frame errors otherwise:
:mod:`orchestration.results.metrics`); the true contour error is the distance to the
path.  :func:`compare` runs every block of :data:`CONTOURS` with its defaults (and the
settings of :data:`VARIANTS`) on both experiments, calibrated plant, the paper's
look-ahead.  A block that refuses the path before the run (the circle-only
PolarContour on a path that is not its circle: the catalogue entry's pre-run check) is
shown so.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from components.catalogue import for_role
from components.roles import CONTOUR
from orchestration.engines.prerun import RunError
from orchestration.experiments import DEFAULT_READING, EXPERIMENTS, Experiment, path_refusal, reading
from orchestration.run import run
from orchestration.system import build_system
from trajectory.table import ReferenceTable

#: The blocks compared, baseline first (None: the acceleration controller alone), then
#: every block that can fill the contour role.
CONTOURS = (None, *for_role(CONTOUR))
#: Other settings measured (docs/controllers.md): (label, kind, parameters).
VARIANTS: tuple[tuple[str, str, Mapping[str, Any]], ...] = (
    ("CrossCoupledContour, Ki = 4.9e5 A/(m.s)", "CrossCoupledContour", {"Ki": 4.9e5}),
    ("TaskFrameContour, Ki_n = 4.9e5 A/(m.s)", "TaskFrameContour", {"Ki_n": 4.9e5}),
    ("TaskFrameContour, issue 18's hand-tuned gains", "TaskFrameContour",
     {"Kp_n": 100.0 * 2000.0, "Kd_n": 100.0, "Kp_t": 30.0 * 2000.0, "Kd_t": 30.0}),
    ("CrossCoupledContour, the same normal gains", "CrossCoupledContour",
     {"Kp": 100.0 * 2000.0, "Kd": 100.0}),
)
#: The metrics :func:`compare` keeps, in um but the saturated fraction.
METRICS = ("mean_abs_e_n_um", "mean_abs_e_t_um", "mean_abs_e_contour_um",
           "max_abs_e_contour_um", "saturated_fraction")


def _parameters(parameters: Mapping[str, Any] | None, reading_name: str) -> dict[str, Any]:
    """The reading's run parameters and the block's own (``{"Ki": ...}`` -> ``Contour.Ki``)."""
    own = {f"{CONTOUR}.{k}": v for k, v in (parameters or {}).items()}
    return {**reading(reading_name).run_parameters(), **own}


def refusal(kind: str | None, table: ReferenceTable,
            parameters: Mapping[str, Any] | None = None,
            reading_name: str = DEFAULT_READING) -> str | None:
    """Why block ``kind`` refuses the path of ``table`` before any run (its catalogue
    entry's pre-run check: :func:`orchestration.experiments.path_refusal`), or None."""
    return path_refusal(table, build_system(table, blocks={CONTOUR: kind},
                                            parameters=_parameters(parameters, reading_name)))


def run_block(kind: str | None, table: ReferenceTable,
              parameters: Mapping[str, Any] | None = None,
              reading_name: str = DEFAULT_READING) -> dict[str, float]:
    """Metrics (um, saturated fraction) of one block (``parameters`` on its defaults) on one
    reference, in the loop of one reading of the paper (its parameters and friction),
    direct backend.

    Raises
    ------
    RunError
        If the block refuses the path, or the run stops (a slave's error).
    """
    r = reading(reading_name)
    res = run(table, blocks={CONTOUR: kind}, parameters=_parameters(parameters, reading_name),
              backend="direct", v_ahead=r.v_ahead, a_ahead=r.a_ahead)
    if not res.complete:
        raise RunError(f"{kind}: {res.error}")
    return res.metrics


def compare(experiments: tuple[Experiment, ...] = EXPERIMENTS, variants: bool = True,
            reading_name: str = DEFAULT_READING) -> pd.DataFrame:
    """One row per experiment and block (defaults), then the :data:`VARIANTS`, in the loop
    of reading ``reading_name`` (:data:`orchestration.experiments.READINGS`).

    Columns ``experiment``, ``controller``, ``refused`` (the reason, or empty) and
    :data:`METRICS`; units in ``df.attrs["units"]``.
    """
    runs = [(kind or "acceleration controller alone", kind, {}) for kind in CONTOURS]
    runs += list(VARIANTS) if variants else []
    rows = []
    for exp in experiments:
        table = exp.reference()
        for label, kind, parameters in runs:
            row: dict[str, Any] = {"experiment": exp.name, "controller": label, "refused": ""}
            why = refusal(kind, table, parameters, reading_name)
            if why is not None:
                row["refused"] = why.split(";")[0]
                m = dict.fromkeys(METRICS, float("nan"))
            else:
                m = run_block(kind, table, parameters, reading_name)
            rows.append({**row, **{k: m[k] for k in METRICS}})
    df = pd.DataFrame(rows)
    df.attrs["units"] = {k: "1" if k == "saturated_fraction" else "um" for k in METRICS}
    df.attrs["parameters"] = {"blocks": "defaults unless named", "reading": reading_name,
                              "plant": "calibrated for the reading", "backend": "direct"}
    return df
