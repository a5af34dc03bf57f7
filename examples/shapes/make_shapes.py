"""Draw the paper's shapes (package data in ``orchestration/data/shapes/``) with OpenCV.

Run from the repository root (it rewrites both PNG files)::

    .venv/bin/python examples/shapes/make_shapes.py

Both shapes are drawn filled in black on white with OpenCV at 8 times the final resolution
(``cv2.circle`` / ``cv2.fillPoly`` with sub-pixel coordinates) and reduced with
``cv2.resize(..., interpolation=cv2.INTER_AREA)``: each final pixel's grey level is the
fraction of it the shape covers (area anti-aliasing, sharper than ``LINE_AA``).

``circle.png``
    A disk of radius 200 px centred in a 512 x 512 image, for the paper's first experiment
    (150 um radius: ``--size-mm 0.3``).
``freeform.png``
    A smooth non-convex blob in a 640 x 560 image, for the paper's second experiment (an
    arbitrary closed shape of a few mm: ``--size-mm 4``).
    Its outline is the polar curve
    r(phi) = R (1 + 0.20 cos 2 phi + 0.15 sin 3 phi + 0.06 cos(5 phi + 0.7)), which has
    three concave stretches.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

#: The images are package data of ``orchestration`` (see orchestration.experiments.SHAPES_DIR).
SHAPES_DIR = Path(__file__).resolve().parents[2] / "orchestration" / "data" / "shapes"
SHIFT = 4  # sub-pixel bits for OpenCV's drawing functions
SCALE = 1 << SHIFT
OVERSAMPLE = 8  # drawing resolution / final resolution


def freeform_outline(center: tuple[float, float], radius: float, count: int = 4000) -> np.ndarray:
    """Vertices ``(x, y)`` in pixels of the free-form blob (see the module docstring)."""
    phi = np.linspace(0.0, 2.0 * np.pi, count, endpoint=False)
    r = radius * (1 + 0.20 * np.cos(2 * phi) + 0.15 * np.sin(3 * phi)
                  + 0.06 * np.cos(5 * phi + 0.7))
    return np.column_stack([center[0] + r * np.cos(phi), center[1] - r * np.sin(phi)])


def _fine(value: float) -> int:
    """A final-image pixel coordinate as a fixed-point coordinate of the fine image."""
    return round(((value + 0.5) * OVERSAMPLE - 0.5) * SCALE)


def _reduce(fine: np.ndarray) -> np.ndarray:
    height, width = fine.shape[0] // OVERSAMPLE, fine.shape[1] // OVERSAMPLE
    return cv2.resize(fine, (width, height), interpolation=cv2.INTER_AREA)


def draw_circle() -> np.ndarray:
    """The circle image: white 512 x 512, black disk of radius 200 px at the centre."""
    fine = np.full((512 * OVERSAMPLE, 512 * OVERSAMPLE), 255, np.uint8)
    centre = (_fine(255.5), _fine(255.5))
    radius = round(200 * OVERSAMPLE * SCALE)
    cv2.circle(fine, centre, radius, 0, thickness=-1, lineType=cv2.LINE_8, shift=SHIFT)
    return _reduce(fine)


def draw_freeform() -> np.ndarray:
    """The free-form image: white 640 x 560, black blob (see the module docstring)."""
    fine = np.full((560 * OVERSAMPLE, 640 * OVERSAMPLE), 255, np.uint8)
    outline = freeform_outline((320.0, 280.0), 190.0)
    vertices = np.array([[_fine(x), _fine(y)] for x, y in outline], dtype=np.int32)
    cv2.fillPoly(fine, [vertices], 0, lineType=cv2.LINE_8, shift=SHIFT)
    return _reduce(fine)


def main() -> None:
    """Write both images into the package data folder."""
    for name, image in (("circle.png", draw_circle()), ("freeform.png", draw_freeform())):
        path = SHAPES_DIR / name
        if not cv2.imwrite(str(path), image):
            raise OSError(f"OpenCV could not write {path}")
        print(f"wrote {path} ({image.shape[1]} x {image.shape[0]} px)")


if __name__ == "__main__":
    main()
