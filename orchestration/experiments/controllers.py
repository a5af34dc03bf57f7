"""The contour blocks compared on the paper's experiments (issue 18), with one loop for all.

:func:`contour_system` puts any block that outputs ``i_c.x``, ``i_c.y`` in the contour
controller's place of the paper's loop (Fig. 4), its inputs taken by name from what the
loop offers (:data:`OFFERED`: the fed references, the plant's measurements); beside it
runs the paper's Eq. 24 estimate (a SlidingModeContour with ``enabled = false``, the
component ``Estimator``), so ``e_n``, ``e_t`` are the same estimate for every controller;
the true contour error is the distance to the path.  :func:`compare` runs every block of
:data:`CONTOURS` with its defaults (and the settings of :data:`VARIANTS`) on both
experiments, calibrated plant, the paper's look-ahead.  A circle-only block on a path that
is not its circle is refused (:func:`components.polar.check_circle_reference`) and shown so.

The system is built here until the loop's contour role offers ``--contour NAME`` (the
role and its wiring replace :func:`contour_system`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from components.catalogue import contour_blocks, spec
from components.parameters import with_values
from components.polar import NotACircleError, PolarParams, check_circle_reference
from orchestration.engines.master import simulate
from orchestration.engines.slaves import check_parameters
from orchestration.experiments import DEFAULT_READING, EXPERIMENTS, Experiment, reading
from orchestration.results import summarize, to_results
from orchestration.run import RunError
from orchestration.system import FEED, REFERENCE_SIGNALS, Component, Connection, System
from trajectory.table import ReferenceTable

#: The blocks compared, baseline first (None: the acceleration controller alone), then
#: every block that can fill the contour role.
CONTOURS = (None, *(s.name for s in contour_blocks()))
#: Other settings measured (docs/controllers.md): (label, kind, parameters).
VARIANTS: tuple[tuple[str, str, Mapping[str, Any]], ...] = (
    ("CrossCoupledContour, Ki = 4.9e5 A/(m.s)", "CrossCoupledContour", {"Ki": 4.9e5}),
    ("TaskFrameContour, Ki_n = 4.9e5 A/(m.s)", "TaskFrameContour", {"Ki_n": 4.9e5}),
    ("TaskFrameContour, issue 18's hand-tuned gains", "TaskFrameContour",
     {"Kp_n": 100.0 * 2000.0, "Kd_n": 100.0, "Kp_t": 30.0 * 2000.0, "Kd_t": 30.0}),
    ("CrossCoupledContour, the same normal gains", "CrossCoupledContour",
     {"Kp": 100.0 * 2000.0, "Kd": 100.0}),
)
#: What the contour role offers a block (its inputs are taken from these by name).
OFFERED = {"q_ref": FEED, "v_ref": FEED, "a_ref": FEED, "q": "Plant", "v": "Plant"}
#: The metrics :func:`compare` keeps, in um but the saturated fraction.
METRICS = ("mean_abs_e_n_um", "mean_abs_e_t_um", "mean_abs_e_contour_um",
           "max_abs_e_contour_um", "saturated_fraction")


def contour_system(kind: str | None, table: ReferenceTable,
                   parameters: Mapping[str, Any] | None = None) -> System:
    """The paper's loop with block ``kind`` as the contour controller (None: none), the
    Eq. 24 estimator beside it and the plant starting at the reference's first point."""
    def wire(dst: str, block_kind: str) -> list[Connection]:
        return [Connection(f"{OFFERED[p.name.split('.')[0]]}.{p.name}", f"{dst}.{p.name}")
                for p in spec(block_kind).inputs]

    start = {"q0.x": float(table.data["q_ref.x"].iloc[0]),
             "q0.y": float(table.data["q_ref.y"].iloc[0])}
    comps = [Component("Estimator", "SlidingModeContour", {"enabled": False})]
    conns = wire("Estimator", "SlidingModeContour")
    if kind is not None:
        comps.append(Component("Contour", kind, dict(parameters or {})))
        conns += wire("Contour", kind)
        conns += [Connection(f"Contour.i_c.{a}", f"Controller.i_c.{a}") for a in "xy"]
    comps += [Component("Controller", "AccelerationDOB", {}), Component("Plant", "XYStage", start)]
    conns += [Connection(f"{src}.{s}", f"Controller.{s}") for src, s in
              [(FEED, f"{s}.{a}") for s in ("q_ref", "v_ref", "a_ref") for a in "xy"]
              + [("Plant", f"{s}.{a}") for s in ("q", "v") for a in "xy"]]
    conns += [Connection(f"Controller.i.{a}", f"Plant.i.{a}") for a in "xy"]
    return System(tuple(comps), tuple(conns), tuple(c.name for c in comps))


def run_block(kind: str | None, table: ReferenceTable,
              parameters: Mapping[str, Any] | None = None,
              reading_name: str = DEFAULT_READING) -> dict[str, float]:
    """Metrics (um, saturated fraction) of one block (``parameters`` on its defaults) on one
    reference, in the loop of one reading of the paper (its parameters and friction).

    Raises
    ------
    NotACircleError
        A PolarContour on a reference that is not its circle.
    RunError
        If the run stops (a slave's error).
    """
    if kind == "PolarContour":
        check_circle_reference(table.data["q_ref.x"], table.data["q_ref.y"],
                               with_values(PolarParams(), dict(parameters or {})))
    r = reading(reading_name)
    system = contour_system(kind, table, parameters).with_parameters(r.run_parameters())
    check_parameters(system.components)
    fed = table.shifted(r.v_ahead, r.a_ahead)
    raw = simulate(system, {s: fed[s].to_numpy() for s in REFERENCE_SIGNALS}, n_steps=len(table),
                   checked=True)
    res = to_results(raw, table, system, backend="direct",
                     look_ahead={"v_ahead": r.v_ahead, "a_ahead": r.a_ahead})
    if not res.complete:
        raise RunError(f"{kind}: {res.error}")
    df = res.df
    for sig in ("e_n", "e_t"):  # the estimator's, whatever the block also outputs
        if f"Estimator.{sig}" in df:
            df[sig] = df[f"Estimator.{sig}"]
    return summarize(df)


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
            try:
                m = run_block(kind, table, parameters, reading_name)
            except NotACircleError as exc:
                row["refused"] = str(exc).split(";")[0]
                m = {k: float("nan") for k in METRICS}
            rows.append({**row, **{k: m[k] for k in METRICS}})
    df = pd.DataFrame(rows)
    df.attrs["units"] = {k: "1" if k == "saturated_fraction" else "um" for k in METRICS}
    df.attrs["parameters"] = {"blocks": "defaults unless named", "reading": reading_name,
                              "plant": "calibrated for the reading", "backend": "direct"}
    return df
