"""Parameter sweeps: many closed-loop runs from one TOML file, on a Dask cluster.

A sweep file names the base cases (the paper's experiments, or any image or reference
table), the controllers, fixed parameter values and the axes to vary; :func:`load_sweep`
reads it and checks *every* run's parameters before anything runs, and
:func:`run_sweep` runs the points on a ``dask.distributed`` cluster (a
:class:`~dask.distributed.LocalCluster` of worker processes, or an existing scheduler),
appending one row per run to ``results.partial.csv`` as each run finishes (renamed
``results.csv`` once every run is recorded).

The file (all values in SI units, as everywhere inside the project)::

    [sweep]
    name = "feedrate"
    controllers = ["acceleration", "acceleration+contour"]   # default: both
    contour = "SlidingModeContour"   # the contour role's block for the contour runs (default:
                                     # the paper's); a list is an axis over blocks, one
                                     # contour run per block (a "contour" results column)
    learn = "RepetitiveControl"      # a learning block in the Reference role for every run
                                     # (--learn; default or "none": none; a "learn" column)
    backend = "fmi"                  # or "direct", or "batch": direct, each worker's
                                     # share of a trajectory's runs in lockstep (numpy)
    order = "gauss-seidel"           # or "jacobi"
    feedback = "parallel"            # reading of Eq. 21; selects the calibrated friction
    combine = "grid"                 # or "one-at-a-time"
    samples = 8                      # number of random draws (random axes only)
    seed = 1
    timeseries = false               # also write runs/<run_id>.csv for every run

    [[base]]                         # one or more base cases
    experiment = "circle"            # a name of orchestration.experiments.EXPERIMENTS, or:
    # image = "shape.png"            # relative to the sweep file, with size, feed, laps
    # reference = "ref.csv"          # a reference table (its feed and size are fixed)

    [trajectory]                     # fixed trajectory fields for every base (optional)
    laps = 1

    [parameters]                     # fixed FMU parameters on top of the calibrated ones
    "Contour.k1" = 10.0

    [vary]
    feed = { start = 0.005, stop = 0.05, num = 10 }      # grid (spacing = "log" possible)
    "Plant.M.x" = [0.3, 0.45, 0.6]                       # a list of values
    "Contour.k2" = { start = 5.0, stop = 20.0, step = 5.0 }
    "Contour.C11" = { uniform = [300.0, 1200.0] }        # random: [sweep] samples and seed
    mass = { parameters = ["Plant.M.x", "Plant.M.y"], factors = [0.5, 1.0, 2.0] }

An axis key is an FMU parameter (``Plant.M.x``), a trajectory field (``feed``, ``size``,
``harmonics``, ``laps``, ``max_accel``, ``max_jerk``; ``trajectory.feed`` is the same),
or any name with ``parameters = [...]``: the listed targets then move together.
``factors`` multiply each target's nominal value (the base's). With
``combine = "grid"`` the points are the Cartesian product of the grid axes, crossed with
``samples`` joint random draws of the random axes; with ``"one-at-a-time"`` each axis
varies alone, the others at nominal (their column empty in the table).

Each run has a stable id (a hash of everything that defines it: the base's image bytes,
trajectory, controller, a contour block named in the file, every parameter value,
backend, order), so ``resume=True``
skips the runs already recorded and re-runs only the missing or failed ones.
"""

from orchestration.sweep.cluster import dask_client
from orchestration.sweep.execution import OUTPUT_FILES, run_sweep, sweep_inputs, sweep_outputs
from orchestration.sweep.model import METRICS
from orchestration.sweep.reporting import report
from orchestration.sweep.results_file import (
    RESULTS_FILE,
    read_results,
    read_rows,
    recorded_runs,
    results_path,
)
from orchestration.sweep.schema import SweepError
from orchestration.sweep.spec import load_sweep, parse_sweep
from orchestration.sweep.worker import make_reference

__all__ = [
    "METRICS",
    "OUTPUT_FILES",
    "RESULTS_FILE",
    "SweepError",
    "dask_client",
    "load_sweep",
    "make_reference",
    "parse_sweep",
    "read_results",
    "read_rows",
    "recorded_runs",
    "report",
    "results_path",
    "run_sweep",
    "sweep_inputs",
    "sweep_outputs",
]
