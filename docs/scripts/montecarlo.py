"""Figure and table of ``docs/studies.md``: the Monte Carlo study of the paper circle.

Reads the ``results.csv`` of ``examples/sweeps/montecarlo.toml`` (10,000 runs: 5,000
random stages, each with and without the contour controller) and writes the distribution
of the mean absolute contour error estimate mean |e_n| (Eq. 24) per controller as a
histogram, and prints the percentile table in Markdown.  Regenerate with::

    .venv/bin/contouring sweep examples/sweeps/montecarlo.toml --out results/sweeps/montecarlo
    .venv/bin/python docs/scripts/montecarlo.py results/sweeps/montecarlo [docs/img/montecarlo_en.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from orchestration.sweep import read_results

OUT = Path(__file__).resolve().parents[1] / "img" / "montecarlo_en.png"
PERCENTILES = (1, 5, 25, 50, 75, 95, 99)
METRIC = "mean_abs_e_n_um"


def percentile_table(df) -> str:
    """Markdown: the percentiles of mean |e_n| per controller, and the ratio per stage."""
    ok = df[df["status"] == "ok"]
    by = {c: ok[ok["controller"] == c] for c in ("acceleration", "acceleration+contour")}
    head = "| controller | runs | " + " | ".join(f"p{p}" for p in PERCENTILES) + " |"
    lines = [head, "|" + "---|" * (len(PERCENTILES) + 2)]
    for name, d in by.items():
        q = np.percentile(d[METRIC], PERCENTILES)
        lines.append(f"| {name} | {len(d)} | " + " | ".join(f"{v:.3f}" for v in q) + " |")
    # the same stage with and without: the axes' columns identify it
    keys = [c for c in ok.columns if c.startswith("Plant.")]
    pair = by["acceleration"].merge(by["acceleration+contour"], on=keys, suffixes=("_a", "_c"))
    ratio = pair[f"{METRIC}_c"] / pair[f"{METRIC}_a"]
    q = np.percentile(ratio, PERCENTILES)
    lines.append(f"| ratio with / without (same stage) | {len(pair)} | "
                 + " | ".join(f"{v:.3f}" for v in q) + " |")
    return "\n".join(lines)


def figure(df, path: Path) -> None:
    ok = df[df["status"] == "ok"]
    fig, ax = plt.subplots(figsize=(7.5, 4), layout="constrained")
    bins = np.linspace(0.0, float(ok[METRIC].max()) * 1.02, 80)
    for name, label in (("acceleration", "acceleration controller only"),
                        ("acceleration+contour", "with the contour controller")):
        d = ok[ok["controller"] == name][METRIC]
        ax.hist(d, bins=bins, alpha=0.6, label=f"{label} (median {np.median(d):.2f} um)")
    ax.set_xlabel("mean |e_n| over the run (Eq. 24) [um]")
    ax.set_ylabel("runs")
    ax.set_title(f"Paper circle on {len(ok) // 2} random stages (mass, K_t, friction)")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str]) -> None:
    folder = Path(argv[0])
    df = read_results(folder / "results.csv")
    figure(df, Path(argv[1]) if len(argv) > 1 else OUT)
    print(f"{(df['status'] != 'ok').sum()} runs not ok")
    print(percentile_table(df))


if __name__ == "__main__":
    main(sys.argv[1:])
