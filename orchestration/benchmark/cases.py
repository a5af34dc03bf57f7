"""The test set of ``contouring benchmark``: which references, on which plants.

Three families, each a list of :class:`Case`:

- ``standard`` (:func:`standard_cases`): the standard contours (:mod:`trajectory.standard`) at
  :data:`SIZE_MM` largest extent and :data:`FEEDS_MM_S`, the axis-limited feed
  (:mod:`trajectory.limited`), on the calibrated stage and the four corners of the box;
- ``paper`` (:func:`paper_cases`): the paper's two experiments (the training set of
  ``contouring tune`` on the calibrated stage; their corner rows are held out);
- ``range`` (:func:`range_cases`, issue 25 item 3): the range users run, on the calibrated
  stage: sizes of 1 to 24 mm, feeds of 4 to 50 mm/s, thin and pointed features (a 10:1
  ellipse, a star with 20 um tips, a 10 x 1 mm slot) and shapes through the image path of
  the paper (acquisition, EFD, :func:`trajectory.pipeline.generate_reference`): a drawn heart
  with its cusp and ``freeform.png`` at three times its training size.

The plant variants are named as ``contouring run --plant`` would not confuse: ``calibrated``
is the stage of every command's defaults (the friction level fitted to the paper,
``docs/reproduction.md``), not ``--plant nominal`` (the friction at its physical level); the
corners scale its true mass and force constant (``docs/tuning.md`` (a.2)).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from trajectory.table import ReferenceTable

#: Largest extent of each standard contour [mm] (``docs/contours.md``: fits the +-12.5 mm travel).
SIZE_MM = 10.0
#: The standard family's contours (fixed, so the set does not grow with trajectory.standard;
#: a later shape such as circle-diamond-square is a range row).
STANDARD_SHAPES = ("circle", "rounded-square", "diamond", "star", "figure-eight", "ellipse")
#: The feeds of the standard family [mm/s].
FEEDS_MM_S = (5.0, 15.0, 30.0)
#: The calibrated stage (every command's default plant; not ``--plant nominal``).
CALIBRATED = "calibrated"
#: The plant variants: the calibrated stage and the corners of the box (mass, K_t factors),
#: in the order of :func:`orchestration.tuning.constraints.corners`.
PLANT_VARIANTS = (CALIBRATED, "M-30% Kt-10%", "M-30% Kt+10%", "M+30% Kt-10%", "M+30% Kt+10%")
#: The families of the test set.
STANDARD, PAPER, RANGE = "standard", "paper", "range"
#: A standard contour the gcode branch adds (trajectory/standard.py); a range row when it exists.
CIRCLE_DIAMOND_SQUARE = "circle-diamond-square"

#: The range family (issue 25 item 3): (name, standard spec, size [mm], feed [mm/s]), all on
#: the limited feed and the calibrated stage.  Sizes at 15 mm/s, feeds on 10 mm contours,
#: thin and pointed features at 10 mm.
RANGE_STANDARD: tuple[tuple[str, str, float, float], ...] = (
    ("circle", "circle", 1.0, 15.0),
    ("circle", "circle", 3.0, 15.0),
    ("circle", "circle", 24.0, 15.0),
    ("rounded-square", "rounded-square", 1.0, 15.0),
    ("rounded-square", "rounded-square", 24.0, 15.0),
    ("circle", "circle", 10.0, 4.0),
    ("circle", "circle", 10.0, 50.0),
    ("rounded-square", "rounded-square", 10.0, 50.0),
    ("diamond", "diamond", 10.0, 50.0),
    ("figure-eight", "figure-eight", 10.0, 50.0),
    ("ellipse-thin", "ellipse:a=5,b=0.5", 10.0, 15.0),
    ("star-sharp", "star:points=5,inner=1.5,tip=0.02", 10.0, 15.0),
    ("star-sharp", "star:points=5,inner=1.5,tip=0.02", 10.0, 30.0),
)
#: The slot: length and width [mm] (a stadium: two lines, two half circles), at these feeds.
SLOT_MM = (10.0, 1.0)
SLOT_FEEDS_MM_S = (15.0, 50.0)
#: Shapes through the image path: (name, image, size [mm], feed [mm/s], harmonics).  The
#: heart is drawn here (:func:`heart_image`); the others are package data of the paper's.
RANGE_IMAGES: tuple[tuple[str, str, float, float, int], ...] = (
    ("image-heart", "heart", 6.0, 15.0, 30),
    ("image-freeform", "freeform.png", 12.0, 40.0, 30),
)


@dataclass(frozen=True)
class Case:
    """One reference of the test set.

    ``contour`` names the shape (with ``size_mm`` and ``feed_mm_s`` it names the row),
    ``plants`` the plant variants it runs on, ``radius`` and ``centre`` [m] the circle of a
    circular reference (the polar controller's), ``training`` the paper's experiments.
    """

    contour: str
    feed_mm_s: float
    table: ReferenceTable
    size_mm: float = SIZE_MM
    family: str = STANDARD
    plants: tuple[str, ...] = PLANT_VARIANTS
    training: bool = False
    radius: float | None = None  # m, circles only
    centre: tuple[float, float] = (0.0, 0.0)


def _limited(path, size_mm: float, feed_mm_s: float, direction: str | None) -> ReferenceTable:
    """One lap of ``path`` at ``size_mm`` largest extent and ``feed_mm_s``, the axis-limited feed
    at the stage's limits (``orchestration.limits``)."""
    from orchestration.limits import stage_limits
    from trajectory.exact import generate_path

    accel, jerk = stage_limits()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return generate_path(path, size=size_mm * 1e-3, feed=feed_mm_s * 1e-3,
                             direction=direction or "ccw", laps=1, feed_profile="limited",
                             axis_accel=accel, axis_jerk=jerk).table


def _standard(name: str, spec: str, size_mm: float, feed_mm_s: float, family: str,
              plants: tuple[str, ...]) -> Case:
    from trajectory.standard import standard_path

    path, direction = standard_path(spec)
    return Case(name, feed_mm_s, _limited(path, size_mm, feed_mm_s, direction), size_mm,
                family, plants, radius=0.5 * size_mm * 1e-3 if name == "circle" else None)


def standard_cases(shapes: Sequence[str], feeds: Sequence[float], size_mm: float = SIZE_MM,
                   plants: Sequence[str] = PLANT_VARIANTS) -> list[Case]:
    """The standard contours at ``feeds`` [mm/s], the limited feed, ``size_mm`` largest
    extent, one lap, on ``plants``."""
    return [_standard(shape.split(":", 1)[0], shape, size_mm, feed, STANDARD, tuple(plants))
            for shape in shapes for feed in feeds]


def paper_cases(plants: Sequence[str] = PLANT_VARIANTS) -> list[Case]:
    """The paper's two experiments (the training set of ``contouring tune``)."""
    from orchestration.experiments import EXPERIMENTS

    out = []
    for e in EXPERIMENTS:
        circle = e.name == "circle"
        out.append(Case(f"paper-{e.name}", e.feed * 1e3, e.reference(), e.size * 1e3, PAPER,
                        tuple(plants), training=True, radius=0.5 * e.size if circle else None))
    return out


def slot_path(length: float, width: float):
    """The slot of ``length`` x ``width`` [m] along x (a stadium: two lines joined by half
    circles of radius ``width / 2``), centred, counter-clockwise from the middle of the
    lower line."""
    from trajectory.path import Arc, Line, chain

    r = 0.5 * width
    h = 0.5 * length - r
    return chain([Line((0.0, -r), (h, -r)), Arc((h, 0.0), r, -0.5 * math.pi, math.pi),
                  Line((h, r), (-h, r)), Arc((-h, 0.0), r, 0.5 * math.pi, math.pi),
                  Line((-h, -r), (0.0, -r))], f"slot {length * 1e3:g} x {width * 1e3:g} mm")


def heart_image(pixels: int = 480, oversample: int = 8) -> np.ndarray:
    """A filled heart, black on white, ``pixels`` square (the classic curve
    :math:`x = 16\\sin^3 t`, :math:`y = 13\\cos t - 5\\cos 2t - 2\\cos 3t - \\cos 4t`: a cusp at
    the bottom, a notch at the top), drawn at ``oversample`` times the resolution and
    area-averaged as ``examples/shapes/make_shapes.py`` draws the paper's shapes."""
    import cv2

    t = np.linspace(0.0, 2.0 * math.pi, 4000, endpoint=False)
    x = 16.0 * np.sin(t) ** 3
    y = 13.0 * np.cos(t) - 5.0 * np.cos(2 * t) - 2.0 * np.cos(3 * t) - np.cos(4 * t)
    scale = 0.42 * pixels / 17.0
    pts = np.column_stack([0.5 * pixels + scale * x, 0.45 * pixels - scale * y])
    shift = 4
    fine = np.full((pixels * oversample, pixels * oversample), 255, np.uint8)
    fixed = np.round(((pts + 0.5) * oversample - 0.5) * (1 << shift)).astype(np.int32)
    cv2.fillPoly(fine, [fixed], 0, lineType=cv2.LINE_8, shift=shift)
    return cv2.resize(fine, (pixels, pixels), interpolation=cv2.INTER_AREA)


def range_cases(plants: Sequence[str] = (CALIBRATED,)) -> list[Case]:
    """The range family (module docstring) on ``plants``; the circle-diamond-square contour
    too when :mod:`trajectory.standard` has it (10 mm, 15 mm/s)."""
    from orchestration.experiments import SHAPES_DIR
    from trajectory.pipeline import generate_reference
    from trajectory.standard import SHAPES

    plants = tuple(plants)
    rows = list(RANGE_STANDARD)
    if CIRCLE_DIAMOND_SQUARE in SHAPES:
        rows.append((CIRCLE_DIAMOND_SQUARE, CIRCLE_DIAMOND_SQUARE, SIZE_MM, 15.0))
    out = [_standard(name, spec, size, feed, RANGE, plants) for name, spec, size, feed in rows]
    length, width = SLOT_MM
    slot = slot_path(length * 1e-3, width * 1e-3)
    out += [Case("slot", feed, _limited(slot, length, feed, None), length, RANGE, plants)
            for feed in SLOT_FEEDS_MM_S]
    for name, image, size, feed, harmonics in RANGE_IMAGES:
        source = heart_image() if image == "heart" else SHAPES_DIR / image
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = generate_reference(source, size=size * 1e-3, feed=feed * 1e-3,
                                       harmonics=harmonics)
        out.append(Case(name, feed, table, size, RANGE, plants))
    return out


#: A batch step's cost that does not grow with the runs, in runs' worth (measured with
#: ``run_batch``: 2.1 ms a step for one run, +6 us per run; ``docs/benchmark.md``).
STEP_OVERHEAD_RUNS = 300
#: Most run-steps of one batch: each run keeps four series of 8 bytes a step (0.8 GB).
MAX_RUN_STEPS = 25_000_000


def length_groups(cases: Sequence[Case], runs_per_plant: int = 1,
                  overhead: float = STEP_OVERHEAD_RUNS,
                  max_run_steps: int = MAX_RUN_STEPS) -> list[list[Case]]:
    """The cases in batches, shortest first, so the whole costs least: a batch is stepped
    as long as its longest reference (the shorter ones padded), each step costing
    ``overhead + runs`` (in runs' worth; a case has ``len(plants) * runs_per_plant`` runs);
    no batch above ``max_run_steps`` (runs times its longest reference), unless one case
    alone is.  Contiguous groups of the cases sorted by length, by dynamic programming."""
    order = sorted(cases, key=lambda c: len(c.table))
    n = len(order)
    runs = [len(c.plants) * max(runs_per_plant, 1) for c in order]
    best = [0.0] + [math.inf] * n
    cut = [0] * (n + 1)
    for j in range(1, n + 1):  # best[j]: the first j cases; the last group order[i:j]
        longest = len(order[j - 1].table)
        total = 0
        for i in range(j - 1, -1, -1):
            total += runs[i]
            if total * longest > max_run_steps and i < j - 1:
                break
            cost = best[i] + longest * (overhead + total)
            if cost < best[j]:
                best[j], cut[j] = cost, i
    groups: list[list[Case]] = []
    j = n
    while j > 0:
        groups.append(order[cut[j]:j])
        j = cut[j]
    return groups[::-1]


def describe(cases: Sequence[Case]) -> list[dict]:
    """One line per case (what ran): family, contour, size, feed, plants, steps, training."""
    return [{"family": c.family, "contour": c.contour, "size_mm": c.size_mm,
             "feed_mm_s": c.feed_mm_s, "plants": len(c.plants), "steps": len(c.table),
             "training": "calibrated stage" if c.training else ""} for c in cases]
