"""The controllers table of ``docs/controllers.md``: every contour block on the paper's experiments.

:func:`orchestration.experiments.controllers.compare` (each block with its defaults in the
paper's loop, calibrated plant, direct backend, the paper's look-ahead; then the variants
the page discusses), printed as markdown::

    .venv/bin/python docs/scripts/controllers_table.py [--experiment circle|freeform]
        [--reading NAME]
"""

from __future__ import annotations

import argparse

import pandas as pd

from orchestration.experiments import DEFAULT_READING, EXPERIMENTS, READINGS
from orchestration.experiments.controllers import compare


def markdown(df: pd.DataFrame) -> str:
    """The table, a row per experiment and controller (errors in um)."""
    lines = ["| experiment | controller | mean abs e_n [um] | mean abs e_t [um] | "
             "mean abs e_contour [um] | max abs e_contour [um] | saturated |",
             "|---|---|---|---|---|---|---|"]
    for _, r in df.iterrows():
        if r.refused:
            lines.append(f"| {r.experiment} | {r.controller} | refused: not its circle | | | | |")
            continue
        lines.append(f"| {r.experiment} | {r.controller} | {r.mean_abs_e_n_um:.3f} | "
                     f"{r.mean_abs_e_t_um:.3f} | {r.mean_abs_e_contour_um:.3f} | "
                     f"{r.max_abs_e_contour_um:.3f} | {r.saturated_fraction:.1%} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--experiment", choices=[e.name for e in EXPERIMENTS])
    parser.add_argument("--reading", default=DEFAULT_READING, choices=list(READINGS))
    args = parser.parse_args()
    exps = tuple(e for e in EXPERIMENTS if args.experiment in (None, e.name))
    print(markdown(compare(exps, reading_name=args.reading)))


if __name__ == "__main__":
    main()
