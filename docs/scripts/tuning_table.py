"""The Results table of ``docs/tuning.md``: tuned gains against Table 1's, same constraints.

For each gains file given (``contouring tune``'s output), the candidate at the block's
catalogue defaults (Table 1's gains for the paper's controller and the per-axis baseline) is
evaluated by the same :class:`orchestration.tuning.tune.Problem` on the same training
runs, and both rows printed as markdown::

    .venv/bin/python docs/scripts/tuning_table.py orchestration/data/gains/*.toml
"""

from __future__ import annotations

import argparse
import math

from components.catalogue import default_parameters
from orchestration.experiments import EXPERIMENTS, READINGS
from orchestration.tuning import constraints as limits
from orchestration.tuning.gains import NO_BLOCK, read
from orchestration.tuning.tune import Problem


def _cell(value, bound):
    if isinstance(value, str) or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    mark = " **active**" if limits.active(value, bound) else ""
    bad = " VIOLATED" if limits.margin(value, bound) > 0 else ""
    return f"{value:.4g}{mark}{bad}"


def _catalogue(problem: Problem) -> list[float]:
    """The tuned parameters' catalogue defaults (Table 1's for the paper's blocks)."""
    kinds = {"Contour": problem.block, "Controller": "AccelerationDOB"}
    return [float(default_parameters(kinds[n.split(".")[0]])[n.split(".", 1)[1]])
            for n in problem.names]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    args = parser.parse_args()
    experiments = {e.name: e for e in EXPERIMENTS}
    names = ("sensitivity_peak", "corner_spectral_radius", "corner_position_error",
             "saturated_fraction", "current_noise")
    print("| controller | gains | " + " | ".join(f"mean abs e_contour {e.name} [um]"
                                                 for e in EXPERIMENTS)
          + " | objective [um] | |S| peak (<= 2) | corner radius (< 1) "
            "| corner position error [m] (<= 1e-4, simulated) | saturated (<= 0.01) "
            "| noise [A] (<= 2x Table 1) |")
    print("|---" * (4 + len(EXPERIMENTS) + 3) + "|")
    for path in args.files:
        gains = read(path)
        block = None if gains.tune.block == NO_BLOCK else gains.tune.block
        reading = str(gains.provenance.get("reading", "literal"))
        # the file's own training runs (the polar controller: the circle, Changes 5)
        train = str(gains.provenance.get("train", ",".join(experiments))).split(",")
        training = [(n, experiments[n].reference()) for n in train]
        problem = Problem(block, training, base=READINGS[reading].run_parameters())
        problem.noise_reference = float(gains.provenance["noise_reference_A"])
        table1 = problem.evaluate_gains([dict(zip(problem.names, _catalogue(problem),
                                                  strict=True))])[0]
        rows = [("Table 1", table1.gains, {n: v for n, (v, _, _) in table1.constraints.items()},
                 {k: t["mean_abs_e_contour_um"] for k, t in table1.training.items()},
                 table1.objective)]
        rows.append(("tuned", gains.gains,
                     {n: c.value for n, c in gains.constraints.items()},
                     {k: t["mean_abs_e_contour_um"] for k, t in gains.training.items()},
                     gains.tune.objective_value))
        bounds = {n: c.bound for n, c in gains.constraints.items()}
        for label, g, cons, per_run, objective in rows:
            text = ", ".join(f"{k.split('.', 1)[1]} {v:.4g}" for k, v in g.items())
            print(f"| {gains.tune.block} ({label}) | {text} | "
                  + " | ".join(f"{per_run[e.name]:.4f}" if e.name in per_run else "-"
                               for e in EXPERIMENTS)
                  + f" | {objective:.4f} | "
                  + " | ".join(_cell(cons.get(n, math.nan), bounds.get(n, math.nan))
                               for n in names) + " |")


if __name__ == "__main__":
    main()
