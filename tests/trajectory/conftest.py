"""Synthetic shapes with known outlines, drawn with OpenCV or by exact pixel coverage."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import cv2
import ezdxf
import numpy as np
import pytest

OVERSAMPLE = 4
SHIFT = 4


def coverage_disk(shape: tuple[int, int], center: tuple[float, float], radius: float,
                  ink: int = 0, paper: int = 255) -> np.ndarray:
    """A disk whose pixels' grey levels are the fraction of them it covers (8 x 8 samples).

    Pixel (row r, column c) covers [c - 0.5, c + 0.5] x [r - 0.5, r + 0.5], so the edge is
    at ``radius`` from ``center`` in pixel-centre coordinates, as the tracer reports them.
    """
    sub = 8
    offsets = (np.arange(sub) + 0.5) / sub - 0.5
    rows = (np.arange(shape[0])[:, None] + offsets[None, :]).ravel()
    cols = (np.arange(shape[1])[:, None] + offsets[None, :]).ravel()
    inside = np.hypot(cols[None, :] - center[0], rows[:, None] - center[1]) <= radius
    covered = inside.reshape(shape[0], sub, shape[1], sub).mean(axis=(1, 3))
    return np.rint(paper + (ink - paper) * covered).astype(np.uint8)


def draw_polygon(shape: tuple[int, int], outline: np.ndarray, ink: int = 0,
                 paper: int = 255) -> np.ndarray:
    """Fill ``outline`` (x, y px) with OpenCV at 4x resolution, then area-average down."""
    fine = np.full((shape[0] * OVERSAMPLE, shape[1] * OVERSAMPLE), paper, np.uint8)
    scaled = np.rint(((outline + 0.5) * OVERSAMPLE - 0.5) * (1 << SHIFT)).astype(np.int32)
    cv2.fillPoly(fine, [scaled], ink, lineType=cv2.LINE_8, shift=SHIFT)
    return cv2.resize(fine, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)


def ellipse_outline(center=(120.0, 100.0), axes=(85.0, 50.0), angle=0.4, count=20000):
    """Points of a rotated ellipse (x, y px)."""
    u = np.linspace(0, 2 * np.pi, count, endpoint=False)
    x, y = axes[0] * np.cos(u), axes[1] * np.sin(u)
    c, s = np.cos(angle), np.sin(angle)
    return np.column_stack([center[0] + c * x - s * y, center[1] + s * x + c * y])


def blob_outline(center=(130.0, 120.0), radius=80.0, count=20000):
    """A smooth non-convex blob (three concave stretches)."""
    phi = np.linspace(0, 2 * np.pi, count, endpoint=False)
    r = radius * (1 + 0.20 * np.cos(2 * phi) + 0.15 * np.sin(3 * phi)
                  + 0.06 * np.cos(5 * phi + 0.7))
    return np.column_stack([center[0] + r * np.cos(phi), center[1] - r * np.sin(phi)])


@pytest.fixture(scope="session")
def draw() -> SimpleNamespace:
    """The drawing helpers of this module, for tests that build their own images."""
    return SimpleNamespace(coverage_disk=coverage_disk, polygon=draw_polygon,
                           ellipse_outline=ellipse_outline, blob_outline=blob_outline)


@pytest.fixture
def circle_image() -> tuple[np.ndarray, tuple[float, float], float]:
    """(image, centre, radius): a dark disk of radius 140.0 px, off-grid centre."""
    center, radius = (170.3, 160.7), 140.0
    return coverage_disk((330, 345), center, radius), center, radius


@pytest.fixture
def ellipse_image() -> tuple[np.ndarray, np.ndarray]:
    outline = ellipse_outline()
    return draw_polygon((200, 240), outline), outline


@pytest.fixture
def blob_image() -> tuple[np.ndarray, np.ndarray]:
    outline = blob_outline()
    return draw_polygon((240, 270), outline), outline


@pytest.fixture
def shapes_dir() -> Path:
    from orchestration.experiments import SHAPES_DIR

    return SHAPES_DIR


# -- one rounded square (side 2 mm, corners 0.5 mm) as an SVG, a DXF and a point CSV ----
SQUARE_SIDE, SQUARE_CORNER = 2.0, 0.5  # mm


def write_svg(file):
    h, r = SQUARE_SIDE / 2, SQUARE_CORNER
    d = (f"M {h} 0 L {h} {-(h - r)} A {r} {r} 0 0 0 {h - r} {-h} L {-(h - r)} {-h} "
         f"A {r} {r} 0 0 0 {-h} {-(h - r)} L {-h} {h - r} A {r} {r} 0 0 0 {-(h - r)} {h} "
         f"L {h - r} {h} A {r} {r} 0 0 0 {h} {h - r} Z")
    file.write_text(f'<svg xmlns="http://www.w3.org/2000/svg" width="4mm" height="4mm" '
                    f'viewBox="-2 -2 4 4"><path d="{d}"/></svg>')
    return file


def write_dxf(file):
    h, r = SQUARE_SIDE / 2, SQUARE_CORNER
    bulge = math.tan(math.pi / 8)  # a quarter circle
    pts = [(h, 0, 0), (h, h - r, bulge), (h - r, h, 0), (-(h - r), h, bulge), (-h, h - r, 0),
           (-h, -(h - r), bulge), (-(h - r), -h, 0), (h - r, -h, bulge), (h, -(h - r), 0)]
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    doc.modelspace().add_lwpolyline(pts, format="xyb", close=True)
    doc.saveas(file)
    return file


def write_csv(file, spacing_mm=0.001):
    from trajectory.cad import read_path

    path = read_path(write_svg(file.with_suffix(".svg")))
    s = np.arange(0.0, path.length, spacing_mm * 1e-3)
    q = path.evaluate(s)[0] * 1e3
    file.write_text("x [mm],y [mm]\n" + "\n".join(f"{float(x)!r},{float(y)!r}" for x, y in q) + "\n")
    return file




@pytest.fixture
def square_drawings(tmp_path):
    """``{"svg": path, "dxf": path, "csv": path}``: the same rounded square, drawn three ways
    (the CSV: points 1 um apart along the exact path)."""
    return {"svg": write_svg(tmp_path / "sq.svg"), "dxf": write_dxf(tmp_path / "sq.dxf"),
            "csv": write_csv(tmp_path / "sq.csv")}
