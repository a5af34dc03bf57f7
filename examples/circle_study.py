"""Scripted runs from Python: the paper's circle with and without the contour controller.

Run from the repository root after `make demo` (or any `make` set-up):

    .venv/bin/python examples/circle_study.py [--out DIR]

It generates the reference from the image, runs both controllers through the FMUs,
prints the metrics in um and writes a plot and the results as CSV under results/example/.
"""

import argparse
from pathlib import Path

parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
parser.add_argument("--out", type=Path, default=Path("results") / "example",
                    help="folder of the plot and the CSVs [default: results/example]")
out = parser.parse_args().out  # --help ends here, before anything runs

from orchestration.experiments import EXPERIMENTS, calibrated_parameters  # noqa: E402
from orchestration.results import plot_runs  # noqa: E402
from orchestration.run import run  # noqa: E402

circle = EXPERIMENTS[0]
table = circle.reference()  # 150 um radius, 15 mm/s, from orchestration/data/shapes/circle.png
print(f"reference: {len(table)} samples, {table.duration:.3f} s, "
      f"path {table.path_length * 1e3:.3f} mm")

runs = []
for contour in (False, True):
    res = run(table, contour=contour, backend="fmi", parameters=calibrated_parameters())
    label = "acceleration + contour" if contour else "acceleration only"
    m = res.metrics
    print(f"{label:24s} mean|e_n| = {m['mean_abs_e_n_um']:.3f} um, "
          f"mean|e_t| = {m['mean_abs_e_t_um']:.3f} um, "
          f"max|e_contour| = {m['max_abs_e_contour_um']:.3f} um")
    res.to_csv(out / f"circle_{'contour' if contour else 'acceleration'}.csv")
    runs.append((res, label))

# the DataFrame is tidy: one row per 1e-4 s step, SI units, units in df.attrs
df = runs[1][0].df
print(df[["t", "e_n", "e_t", "e_contour", "i.x", "i_c.x"]].describe().T[["mean", "std"]])
plot_runs([r for r, _ in runs], [label for _, label in runs], out / "circle.png")
print(f"written under {out}/")
