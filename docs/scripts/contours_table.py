"""The table of docs/contours.md: the paper's two controllers on every standard contour.

Each standard shape at its default size (10 mm largest extent, scaled by --size-mm), at 5,
15 and 30 mm/s, with the constant and the limited feed; the contour controller on and off
(the direct backend: for two runs per reference it is faster than the batch
backend with their time series kept, which the reversal and circle figures need).
Prints a markdown table: mean and
max |e_contour|, the peak at axis reversals, and for the circle the ISO 230-4 F, G (ccw)
and G(b) (cw and ccw). Run: ``.venv/bin/python docs/scripts/contours_table.py``.
"""

from __future__ import annotations

import sys
import warnings

from orchestration.cli.trajectory import exact_reference
from orchestration.results.iso230 import bidirectional_deviation, circle_figures, circle_samples
from orchestration.run import run
from trajectory.standard import SHAPES

FEEDS_MM_S = (5.0, 15.0, 30.0)
SIZE_MM = 10.0


def runs(spec: str, feed: float, profile: str, laps: int = 1):
    table, _ = exact_reference(None, spec, size_mm=SIZE_MM, feed_mm_s=feed, laps=laps,
                               feed_profile=profile)
    return table, [run(table, contour=on, backend="direct") for on in (True, False)]


def main() -> None:
    shapes = sys.argv[1:] or list(SHAPES)
    print("| shape | feed [mm/s] | feed profile | controller | mean abs e_c [um] | max abs e_c [um] "
          "| max at reversal [um] | F [um] | G [um] | G(b) [um] |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in shapes:
        for feed in FEEDS_MM_S:
            for profile in ("constant", "limited"):
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    laps = 2 if name == "circle" else 1
                    _, res = runs(name, feed, profile, laps)
                    gb = [None, None]
                    if name == "circle":
                        _, res_cw = runs("circle:direction=cw", feed, profile, laps)
                        for i in (0, 1):
                            pair = [circle_samples(r.df) for r in (res[i], res_cw[i])]
                            gb[i] = bidirectional_deviation(pair) * 1e6
                for i, controller in enumerate(("contour on", "--no-contour")):
                    m = res[i].metrics
                    if name == "circle":
                        f = circle_figures(res[i].df, 0.5 * SIZE_MM * 1e-3)
                        circle = f"{f['F_um']:+.4f} | {f['G_um']:.3f} | {gb[i]:.3f}"
                    else:
                        circle = "- | - | -"
                    print(f"| {name} | {feed:g} | {profile} | {controller} | "
                          f"{m['mean_abs_e_contour_um']:.4f} | {m['max_abs_e_contour_um']:.3f} | "
                          f"{m['max_reversal_e_contour_um']:.3f} | {circle} |", flush=True)


if __name__ == "__main__":
    main()
