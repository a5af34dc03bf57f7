"""Trajectory generation time against image size and number of harmonics.

The free-form shape of Experiment 2 (the polar curve of ``examples/shapes/make_shapes.py``)
is drawn anti-aliased into square images of 256 to 2048 px and turned into the 10 kHz
reference table by :func:`trajectory.pipeline.generate` (acquisition, EFD fit, feed
profile, time-based spline) at 4 mm and 20 mm/s, one lap, for 10, 30 and 100 harmonics.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import pandas as pd

from trajectory.pipeline import generate

IMAGE_SIZES = (256, 512, 1024, 2048)
HARMONICS = (10, 30, 100)
REPEATS = 3
TITLE = "Trajectory generation time against image size and number of harmonics"


def blob(size_px: int) -> np.ndarray:
    """The free-form blob, black on white, filling ~70 % of a ``size_px`` square image."""
    phi = np.linspace(0.0, 2.0 * np.pi, 4000, endpoint=False)
    radius = 0.3 * size_px
    r = radius * (1 + 0.20 * np.cos(2 * phi) + 0.15 * np.sin(3 * phi) + 0.06 * np.cos(5 * phi + 0.7))
    centre = size_px / 2
    points = np.column_stack([centre + r * np.cos(phi), centre - r * np.sin(phi)])
    image = np.full((size_px, size_px), 255, np.uint8)
    cv2.fillPoly(image, [np.round(points * 16).astype(np.int32)], 0, lineType=cv2.LINE_AA, shift=4)
    return image


def time_generation(image: np.ndarray, harmonics: int) -> tuple[float, int, int]:
    """Best wall time [s] of ``REPEATS`` generations, boundary points, table rows."""
    best = float("inf")
    for _ in range(REPEATS):
        start = time.perf_counter()
        gen = generate(image, size=4e-3, feed=20e-3, laps=1, harmonics=harmonics)
        best = min(best, time.perf_counter() - start)
    return best, len(gen.boundary.points), len(gen.table)


def run() -> tuple[str, pd.DataFrame, str]:
    rows = []
    for size in IMAGE_SIZES:
        image = blob(size)
        row: dict[str, object] = {"image [px]": f"{size} x {size}"}
        for n in HARMONICS:
            seconds, points, samples = time_generation(image, n)
            row["boundary points"] = points
            row[f"n = {n} [ms]"] = seconds * 1e3
        row["table rows"] = samples
        rows.append(row)
    table = pd.DataFrame(rows)
    table = table[["image [px]", "boundary points", *(f"n = {n} [ms]" for n in HARMONICS), "table rows"]]
    notes = (f"Best of {REPEATS} calls of `trajectory.pipeline.generate` per cell (the whole of "
             "Section 3: acquisition, least-squares EFD fit of n harmonics, jerk-limited feed "
             "profile, time-based spline at 10 kHz), the free-form shape at 4 mm and 20 mm/s, "
             "one lap.  The table rows depend only on path length and feed, not on the image.")
    return TITLE, table, notes
