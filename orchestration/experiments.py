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
defaults are chosen from physics; then *one* scalar, the friction level (Coulomb and
breakaway force of both axes scaled together), is fitted so that the
acceleration-controller-only circle run gives the paper's mean abs e_n of 2.511 um. The
other three rows of the paper's table are predictions.
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from components import AxisParams
from orchestration.results import Results, plot_runs
from orchestration.run import run
from trajectory.pipeline import generate_reference
from trajectory.table import ReferenceTable

#: The paper's shapes: package data of ``orchestration`` (``orchestration/data/shapes/``),
#: found with :mod:`importlib.resources` so an installed wheel has them too.
SHAPES_DIR = Path(str(importlib.resources.files("orchestration").joinpath("data", "shapes")))

#: Columns of ``summary.csv``.
SUMMARY_COLUMNS = (
    "experiment", "controller", "mean_abs_e_n_um", "mean_abs_e_t_um",
    "mean_abs_e_contour_um", "max_abs_e_contour_um", "paper_mean_abs_e_n_um",
    "paper_mean_abs_e_t_um",
)
CONTROLLERS = ("acceleration", "acceleration+contour")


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
        return generate_reference(shapes_dir / self.image, **{**self.trajectory, **overrides})


EXPERIMENTS: tuple[Experiment, ...] = (
    Experiment("circle", "Experiment 1: circle, 150 um radius, 15 mm/s", "circle.png",
               0.3e-3, 15e-3, 5, 10,
               {"acceleration": (2.511, 1.335), "acceleration+contour": (0.272, 0.202)}),
    Experiment("freeform", "Experiment 2: free-form shape, 4 mm, 20 mm/s", "freeform.png",
               4e-3, 20e-3, 1, 30,
               {"acceleration": (1.896, 0.710), "acceleration+contour": (0.191, 0.234)}),
)

#: Friction scale fitted by :func:`calibrate` per reading of Eq. 21 (see the module doc).
#: ``tests/orchestration/test_experiments.py`` re-runs the fit and checks these values.
FRICTION_SCALE: dict[str, float] = {"parallel": 2.535, "cascaded": 13.763}


def friction_parameters(scale: float) -> dict[str, float]:
    """``Plant.Fc.*`` and ``Plant.Fs.*`` scaled from the physical defaults."""
    base = AxisParams()
    out = {}
    for axis in ("x", "y"):
        out[f"Plant.Fc.{axis}"] = base.Fc * scale
        out[f"Plant.Fs.{axis}"] = base.Fs * scale
    return out


def calibrated_parameters(feedback: str = "parallel") -> dict[str, Any]:
    """The paper-reproduction parameters for one reading of Eq. 21."""
    return {"Controller.feedback": feedback, **friction_parameters(FRICTION_SCALE[feedback])}


def calibrate(
    feedback: str = "parallel",
    target_um: float = 2.511,
    bracket: tuple[float, float] = (0.25, 30.0),
    xtol: float = 1e-3,
) -> float:
    """Fit the friction scale so the acceleration-only circle gives ``target_um`` mean abs e_n.

    Uses the direct backend (identical to the FMUs to round-off) and scipy's ``brentq``.
    """
    from scipy.optimize import brentq

    table = EXPERIMENTS[0].reference()

    def residual(scale: float) -> float:
        res = run(table, contour=False, backend="direct",
                  parameters={"Controller.feedback": feedback, **friction_parameters(scale)})
        if not res.complete:
            raise RuntimeError(f"calibration run failed at scale {scale}: {res.error}")
        return res.metrics["mean_abs_e_n_um"] - target_um

    return float(brentq(residual, *bracket, xtol=xtol))


def run_paper(
    out_dir: str | Path,
    *,
    backend: str = "fmi",
    order: str = "gauss-seidel",
    feedback: str = "parallel",
    parameters: Mapping[str, Any] | None = None,
    experiments: tuple[Experiment, ...] = EXPERIMENTS,
    reference_overrides: Mapping[str, Any] | None = None,
    fmu_dir: str | Path | None = None,
    progress: bool = False,
    on_run: Callable[[str, str, Results], None] | None = None,
) -> pd.DataFrame:
    """Run the paper's experiments with and without the contour controller.

    Writes, under ``out_dir``: ``<experiment>_<controller>.csv`` with its sidecar for
    each run, ``<experiment>.png`` (XY paths with a magnified region and the errors over
    time, like Figs. 5-10), and ``summary.csv``.  Returns the summary table.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    values = {**calibrated_parameters(feedback), **(parameters or {})}
    rows = []
    for exp in experiments:
        table = exp.reference(**(reference_overrides or {}))
        table.to_csv(out / f"{exp.name}_reference.csv")
        runs = []
        for controller in CONTROLLERS:
            res = run(table, contour=controller != "acceleration", backend=backend, order=order,
                      parameters=values, fmu_dir=fmu_dir, label=controller, progress=progress)
            res.to_csv(out / f"{exp.name}_{controller.replace('+', '_')}.csv")
            if on_run is not None:
                on_run(exp.name, controller, res)
            m = res.metrics
            paper_n, paper_t = exp.paper[controller]
            rows.append({
                "experiment": exp.name, "controller": controller,
                "mean_abs_e_n_um": m["mean_abs_e_n_um"], "mean_abs_e_t_um": m["mean_abs_e_t_um"],
                "mean_abs_e_contour_um": m["mean_abs_e_contour_um"],
                "max_abs_e_contour_um": m["max_abs_e_contour_um"],
                "paper_mean_abs_e_n_um": paper_n, "paper_mean_abs_e_t_um": paper_t,
                "complete": res.complete,
            })
            runs.append(res)
        plot_runs(runs, list(CONTROLLERS), out / f"{exp.name}.png", title=exp.title)
    summary = pd.DataFrame(rows)
    summary[list(SUMMARY_COLUMNS)].to_csv(out / "summary.csv", index=False)
    return summary
