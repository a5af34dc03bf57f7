"""The Results tables of ``docs/tuning.md``: tuned gains against the catalogue defaults
(Table 1's for the paper's controller and the per-axis loop), the same constraints.

For each gains file given (``contouring tune``'s output), the candidate at the block's
catalogue defaults is evaluated by the same :class:`orchestration.tuning.tune.Problem` on
the file's own training runs, and both rows printed as markdown; then where each optimum
sits in its box of equal reach (Changes 6) and the physical quantities it sets::

    .venv/bin/python docs/scripts/tuning_table.py examples/gains/*.toml
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from orchestration.experiments import EXPERIMENTS, READINGS
from orchestration.tuning import constraints as limits
from orchestration.tuning.gains import NO_BLOCK, read
from orchestration.tuning.reach import physical
from orchestration.tuning.tune import Problem

CORNERS = limits.PLANTS[1:]


def _v(value, digits=4):
    if isinstance(value, str) or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.{digits}g}"


def _um(value):
    return value if isinstance(value, str) else value * 1e6


def _problem(gains):
    experiments = {e.name: e for e in EXPERIMENTS}
    block = None if gains.tune.block == NO_BLOCK else gains.tune.block
    reading = str(gains.provenance.get("reading", "literal"))
    train = str(gains.provenance.get("train", ",".join(experiments))).split(",")
    problem = Problem(block, [(n, experiments[n].reference()) for n in train],
                      base=READINGS[reading].run_parameters(),
                      ties=dict(gains.provenance.get("ties", {})))
    problem.noise_reference = float(gains.provenance["noise_reference_A"])
    return problem


def _row(label, g, values, per_run, objective, binds):
    text = ", ".join(f"{k.split('.', 1)[1]} {v:.4g}" for k, v in g.items())
    worst = max((values.get(f"sensitivity_peak.{c}", math.nan) for c in CORNERS),
                key=lambda v: -math.inf if isinstance(v, str) or math.isnan(v) else v)
    return (f"| {label} | {text} | "
            + " | ".join(_v(per_run.get(e.name, math.nan)) for e in EXPERIMENTS)
            + f" | **{_v(objective)}** | {_v(values.get('sensitivity_peak.nominal', math.nan))} "
              f"| {_v(worst)} | {_v(values.get('corner_spectral_radius', math.nan))} "
              f"| {_v(_um(values.get('corner_position_error', math.nan)), 3)} "
              f"| {_v(values.get('saturated_fraction', math.nan))} "
              f"| {_v(values.get('current_noise', math.nan))} | {binds} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+")
    args = parser.parse_args()
    print("| controller | gains | " + " | ".join(f"{e.name} [um]" for e in EXPERIMENTS)
          + " | objective [um] | |S| nominal | |S| worst corner (<= 2) | corner radius (< 1) "
            "| corner position error [um] (<= 100, simulated) | saturated (<= 0.01) "
            "| noise [A] | binds |")
    print("|---" * (3 + len(EXPERIMENTS) + 8) + "|")
    placed = []
    for path in args.files:
        gains = read(path)
        problem = _problem(gains)
        label = Path(path).stem
        table1 = problem.evaluate_gains([problem.default_gains])[0]
        values = {n: v for n, (v, _, _) in table1.constraints.items()}
        values.update({f"sensitivity_peak.{p}": v for p, v in table1.peaks.items()})
        print(_row(f"{label}, defaults", {n: table1.gains[n] for n in problem.names}, values,
                   {k: t["mean_abs_e_contour_um"] for k, t in table1.training.items()},
                   table1.objective, "-"))
        values = {n: c.value for n, c in gains.constraints.items()}
        binds = ", ".join(n for n, c in gains.constraints.items()
                          if c.active and "." not in n) or "none within 2 %"
        print(_row(f"{label}, tuned", {n: gains.gains[n] for n in problem.names}, values,
                   {k: t["mean_abs_e_contour_um"] for k, t in gains.training.items()},
                   gains.tune.objective_value, binds))
        placed.append((label, problem, gains))
    print()
    print("| controller | gain | where in its box (0 low end, 1 high end) | sets | on x | on y |")
    print("|---|---|---|---|---|---|")
    for label, problem, gains in placed:
        u = problem.box.coordinates_of(gains.gains)
        rows = {r["gain"]: r for r in physical(problem.block, gains.gains, problem.base)}
        for name, where in zip(problem.names, u, strict=True):
            r = rows[name]
            edge = " (edge)" if where < 0.01 or where > 0.99 else ""
            print(f"| {label} | {name.split('.', 1)[1]} = {gains.gains[name]:.4g} | "
                  f"{where:.2f}{edge} | {r['quantity']} [{r['unit']}], {r['direction']} | "
                  f"{_v(r['x'], 3)} | {_v(r['y'], 3)} |")


if __name__ == "__main__":
    main()
