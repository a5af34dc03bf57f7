"""Trajectory acquisition from an image (paper Section 3.1, Fig. 2).

The image is smoothed with a Gaussian kernel and thresholded (Otsu unless a threshold is
given); the shape is the largest connected region of the chosen polarity. Its outer
boundary is returned as ordered points of one closed curve, in pixels, starting at the
paper's start point (the first shape pixel reached by a square that grows from the top-left
corner of the image), in the chosen direction.

Two tracers produce the ordered points:

``method="contour"`` (default)
    OpenCV's border following (:func:`cv2.findContours`) on the binary image, each pixel
    of the chain then moved onto the sub-pixel edge of the smoothed image.
``method="tracking"``
    The paper's tracker: a window starts at the start point and follows the boundary. Each
    step predicts the next position along the local tangent and corrects it with the
    *normal flow* of the optical-flow (brightness-constancy) equation
    :math:`\\nabla I \\cdot \\mathbf{d} = T - I`, i.e. the window is moved across the edge
    until it sits on the threshold level :math:`T`; the data points are recorded as it
    moves.

Pixel coordinates are ``(x, y) = (column, row)`` of pixel centres, ``y`` pointing down.
"Counter-clockwise" means counter-clockwise as the image is seen on screen, which is also
counter-clockwise in the physical frame (``y`` up) that :mod:`trajectory.efd` scales to.
"""

from __future__ import annotations

import hashlib
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage

from trajectory.defaults import DIRECTIONS, METHODS, POLARITIES
from trajectory.errors import (
    ImageError,
    ShapeError,
    TrajectoryWarning,
    check_choice,
    check_grey_level,
    check_positive,
)

#: Regions smaller than this (pixels) are noise: not counted as "another shape".
MIN_SHAPE_AREA_PX = 16
#: An image whose smoothed grey levels span less than this has no shape in it.
MIN_CONTRAST = 8.0
#: Least isoperimetric quotient 4 pi A / P^2 of a traced outline (1 for a disk, 0.14 for a
#: 20:1 slot, 0.10 for a 30:1 one).  An open line or arc is traced around its stroke, out
#: and back: a stroke w px wide and L px long has about pi w / L (0.06 for a 4 px pen
#: drawing 220 px), almost no area for its perimeter.  Shapes thinner than about 30:1 are
#: refused with them.
MIN_COMPACTNESS = 0.1


@dataclass(frozen=True)
class Boundary:
    """Ordered boundary points of one closed shape, in pixels.

    Attributes
    ----------
    points : numpy.ndarray
        ``(M, 2)`` array of ``(x, y)`` pixel coordinates along the closed curve; the first
        point is not repeated at the end.
    start_px : tuple of int
        The start pixel ``(x, y)`` found by the evolving-square search.
    method, direction, polarity : str
        How the points were obtained (``polarity`` as resolved: ``dark`` or ``light``).
    threshold : float
        Grey level used for the binary image (0-255, of the original polarity).
    edge_level : float
        Grey level of the sub-pixel edge the points lie on (0-255, shape bright).
    n_shapes : int
        Number of shapes (regions of at least ``MIN_SHAPE_AREA_PX`` pixels) in the image.
    area_px : float
        Area enclosed by ``points`` in square pixels.
    image_shape : tuple of int
        ``(height, width)`` of the image.
    image : numpy.ndarray
        The grey image the points were taken from.
    source : dict
        ``path``, ``sha256`` and ``shape_px`` of the image file (see :func:`load_image`).
    metadata : dict
        Further acquisition settings.
    """

    points: np.ndarray
    start_px: tuple[int, int]
    method: str
    direction: str
    polarity: str
    threshold: float
    edge_level: float
    n_shapes: int
    area_px: float
    image_shape: tuple[int, int]
    image: np.ndarray = field(repr=False, compare=False)
    source: dict = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)

    def summary(self) -> dict:
        """JSON-ready description of the acquisition (without the points)."""
        return {
            "method": self.method,
            "direction": self.direction,
            "polarity": self.polarity,
            "threshold": self.threshold,
            "edge_level": self.edge_level,
            "start_px": list(self.start_px),
            "n_points": len(self.points),
            "n_shapes": self.n_shapes,
            "area_px": self.area_px,
            "image_shape_px": list(self.image_shape),
            **self.metadata,
        }


def load_image(image: str | Path | np.ndarray) -> tuple[np.ndarray, dict]:
    """Read an image as 8-bit grey levels.

    Parameters
    ----------
    image : str, pathlib.Path or numpy.ndarray
        A file OpenCV can decode (PNG, JPEG, BMP, TIFF, ...) or an array (grey ``(H, W)``
        or BGR ``(H, W, 3)``).

    Returns
    -------
    grey : numpy.ndarray
        ``(H, W)`` ``uint8`` image.
    source : dict
        ``path`` and ``sha256`` of the file (``None`` for an array) and its shape.

    Raises
    ------
    ImageError
        If the file is missing or cannot be decoded, or the array is not an image.
    """
    if isinstance(image, np.ndarray):
        grey = _as_grey(image, "image array")
        return grey, {"path": None, "sha256": None, "shape_px": list(grey.shape)}
    path = Path(image)
    if not path.exists():
        raise ImageError(f"image file {str(path)!r} does not exist (expected a PNG/JPEG/BMP/TIFF)")
    if not path.is_file():
        raise ImageError(f"image {str(path)!r} is not a file (expected a PNG/JPEG/BMP/TIFF)")
    raw = path.read_bytes()
    if not raw:
        raise ImageError(f"image file {str(path)!r} is empty (expected a PNG/JPEG/BMP/TIFF)")
    try:
        decoded = cv2.imdecode(np.frombuffer(raw, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    except cv2.error:
        decoded = None
    if decoded is None or decoded.size == 0:
        raise ImageError(
            f"image file {str(path)!r} cannot be decoded by OpenCV "
            "(expected a PNG, JPEG, BMP or TIFF picture)"
        )
    decoded = _flatten(decoded)
    source = {
        "path": str(path),
        "sha256": hashlib.sha256(raw).hexdigest(),
        "shape_px": list(decoded.shape),
    }
    return decoded, source


def _flatten(decoded: np.ndarray) -> np.ndarray:
    """A decoded file as 8-bit grey, transparency composed over white.

    A shape drawn only in the alpha channel (colour channels uniform) is then a dark
    shape on white, as it looks in any viewer; an opaque image is unchanged.
    """
    image = decoded.astype(np.float64)
    if decoded.dtype == np.uint16:
        image /= 257.0
    elif decoded.dtype != np.uint8:
        image = np.clip(image, 0.0, 255.0)
    if image.ndim == 3 and image.shape[2] == 4:
        alpha = image[:, :, 3:] / 255.0
        image = image[:, :, :3] * alpha + 255.0 * (1.0 - alpha)
    if image.ndim == 3:
        image = cv2.cvtColor(image.astype(np.float32), cv2.COLOR_BGR2GRAY)
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def _as_grey(array: np.ndarray, name: str) -> np.ndarray:
    if array.ndim == 3 and array.shape[2] in (3, 4):
        array = cv2.cvtColor(array[:, :, :3].astype(np.uint8), cv2.COLOR_BGR2GRAY)
    if array.ndim != 2 or min(array.shape) < 3:
        raise ImageError(f"{name} must be a 2-D grey or (H, W, 3) colour image, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ImageError(f"{name} contains NaN or infinite values")
    if array.dtype != np.uint8:
        array = np.clip(np.rint(array), 0, 255).astype(np.uint8)
    return array


def acquire_boundary(
    image: str | Path | np.ndarray,
    *,
    method: str = "contour",
    direction: str = "ccw",
    polarity: str = "auto",
    threshold: float | None = None,
    blur_sigma_px: float = 1.0,
    step_px: float = 1.0,
) -> Boundary:
    """Acquire the ordered boundary of the largest closed shape in an image (Section 3.1).

    Parameters
    ----------
    image : str, pathlib.Path or numpy.ndarray
        The picture (see :func:`load_image`).
    method : {"contour", "tracking"}
        ``contour``: OpenCV border following, refined to sub-pixel edge positions (robust,
        the default). ``tracking``: the paper's optical-flow boundary-tracking window.
    direction : {"ccw", "cw"}
        Sense of traversal as the image is seen (counter-clockwise by default).
    polarity : {"auto", "dark", "light"}
        Which pixels are the shape: ``dark`` on light background, ``light`` on dark, or
        ``auto``: the background is the class most of the image border belongs to.
    threshold : float, optional
        Grey level (0-255) of the binary thresholding; Otsu's method when omitted.
    blur_sigma_px : float
        Standard deviation of the Gaussian smoothing kernel, pixels (> 0).
    step_px : float
        Tracking step along the boundary, pixels (``method="tracking"`` only).

    Returns
    -------
    Boundary

    Raises
    ------
    ImageError, ShapeError, TrajectoryParameterError
        Unreadable image; no shape, a shape touching the border (not closed) or one too
        small to trace; a parameter out of range.

    Warns
    -----
    TrajectoryWarning
        If the image holds several shapes: the largest is taken.
    """
    check_choice("method", method, METHODS)
    check_choice("direction", direction, DIRECTIONS)
    check_choice("polarity", polarity, POLARITIES)
    sigma = check_positive("blur_sigma_px", blur_sigma_px, "pixels")
    step = check_positive("step_px", step_px, "pixels")
    threshold = check_grey_level("threshold", threshold)
    grey, source = load_image(image)
    name = repr(source["path"]) if source["path"] else "the image array"

    smooth = cv2.GaussianBlur(grey.astype(np.float64), (0, 0), sigma)
    if float(np.ptp(smooth)) < MIN_CONTRAST <= float(np.ptp(grey)):
        raise ShapeError(
            f"the blur (blur_sigma_px {sigma:g}) smooths the shape in {name} away (grey levels "
            f"{grey.min()}..{grey.max()} before, {smooth.min():.0f}..{smooth.max():.0f} after); "
            f"use a blur of a few pixels, well below the shape's size",
            parameters=("blur_sigma_px",))
    if float(np.ptp(smooth)) < MIN_CONTRAST:
        raise ShapeError(
            f"no shape in {name}: the image is uniform (grey levels "
            f"{smooth.min():.0f}..{smooth.max():.0f}); expected a closed shape that "
            "contrasts with its background"
        )
    smooth8 = np.clip(np.rint(smooth), 0, 255).astype(np.uint8)
    if threshold is None:
        level, _ = cv2.threshold(smooth8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
        low = smooth[smooth8 <= level]
        high = smooth[smooth8 > level]
        # Sub-pixel edges sit half-way between the two classes' grey levels.
        edge = 0.5 * (low.mean() + high.mean()) if low.size and high.size else float(level)
    else:
        level = edge = float(threshold)
    polarity = _resolve_polarity(polarity, smooth, level)
    if polarity == "dark":
        bright, edge_level = 255.0 - smooth, 255.0 - edge
        mask = smooth8 <= level
    else:
        bright, edge_level = smooth, edge
        mask = smooth8 > level

    region, n_shapes, touches = _largest_region(mask)
    if region is None:
        raise ShapeError(
            f"no shape in {name} after thresholding at grey level {level:.0f} "
            f"({polarity} shape): expected a closed {polarity} region of at least "
            f"{MIN_SHAPE_AREA_PX} pixels"
        )
    if touches:
        raise ShapeError(
            f"the largest shape in {name} touches the image border, so its boundary is not "
            "a closed curve inside the image; expected a closed shape with background all "
            "around it (crop with a margin, or check polarity dark/light)",
            parameters=("polarity",))
    if n_shapes > 1:
        warnings.warn(
            f"{name} holds {n_shapes} shapes; the largest ({int(region.sum())} px) is used",
            TrajectoryWarning,
            stacklevel=2,
        )
    start = evolving_square_start(region)
    field_ = _EdgeField(bright, edge_level)
    if method == "contour":
        points = _trace_contour(region, start, field_)
    else:
        points = _trace_tracking(region, start, field_, step)
    points = _drop_close_points(points, 0.25 * min(step, 1.0))
    area = _signed_area(points)
    perimeter = float(np.sum(np.hypot(*(np.roll(points, -1, axis=0) - points).T)))
    if 4 * np.pi * abs(area) < MIN_COMPACTNESS * perimeter**2:
        raise ShapeError(
            f"the shape in {name} is an open line or arc, not a closed outline: it has "
            f"{abs(area):.0f} px^2 of area for {perimeter:.0f} px of perimeter (mean width "
            f"{2 * abs(area) / perimeter:.1f} px); draw a closed outline or fill the shape"
        )
    # Counter-clockwise on screen (y down) has a negative shoelace area in pixel coordinates.
    if (direction == "ccw") != (area < 0):
        points = np.vstack([points[:1], points[:0:-1]])
    return Boundary(
        points=points,
        start_px=start,
        method=method,
        direction=direction,
        polarity=polarity,
        threshold=float(level),
        edge_level=float(edge_level),
        n_shapes=n_shapes,
        area_px=abs(area),
        image_shape=(int(grey.shape[0]), int(grey.shape[1])),
        image=grey,
        source=source,
        metadata={"blur_sigma_px": sigma, "step_px": step},
    )


def _resolve_polarity(polarity: str, smooth: np.ndarray, level: float) -> str:
    if polarity != "auto":
        return polarity
    border = np.concatenate([smooth[0], smooth[-1], smooth[:, 0], smooth[:, -1]])
    return "dark" if np.mean(border > level) >= 0.5 else "light"


def _largest_region(mask: np.ndarray) -> tuple[np.ndarray | None, int, bool]:
    count, labels, stats, _ = cv2.connectedComponentsWithStats(
        mask.astype(np.uint8), connectivity=8
    )
    areas = stats[1:, cv2.CC_STAT_AREA]
    big = np.flatnonzero(areas >= MIN_SHAPE_AREA_PX)
    if count <= 1 or big.size == 0:
        return None, 0, False
    best = 1 + int(big[np.argmax(areas[big])])
    x, y, w, h = stats[best, :4]
    height, width = mask.shape
    touches = x == 0 or y == 0 or x + w == width or y + h == height
    return labels == best, int(big.size), bool(touches)


def evolving_square_start(region: np.ndarray) -> tuple[int, int]:
    """Start point of the paper's tracker: the evolving-square search (Section 3.1).

    A square grows from the top-left corner of the image; the first shape pixel it reaches
    lies on its bottom or right edge. Of those pixels the one nearest the square's
    bottom-right corner is taken (then the upper one), i.e. the pixel minimising
    :math:`\\max(r, c)`, then :math:`|r - c|`, then :math:`r`.

    Parameters
    ----------
    region : numpy.ndarray
        Boolean ``(H, W)`` mask of the shape.

    Returns
    -------
    tuple of int
        ``(x, y)`` = ``(column, row)`` of the start pixel.
    """
    rows, cols = np.nonzero(region)
    if rows.size == 0:
        raise ShapeError("evolving-square search: the shape mask is empty")
    order = np.lexsort((rows, np.abs(rows - cols), np.maximum(rows, cols)))
    return int(cols[order[0]]), int(rows[order[0]])


class _EdgeField:
    """The smoothed image (shape bright) as a smooth function, with its gradient."""

    def __init__(self, bright: np.ndarray, level: float) -> None:
        self.level = float(level)
        self.coeffs = ndimage.spline_filter(bright, order=3, mode="nearest")
        gy, gx = np.gradient(bright)
        self.gx, self.gy = gx, gy

    def _sample(self, grid: np.ndarray, points: np.ndarray, order: int) -> np.ndarray:
        coords = np.vstack([points[:, 1], points[:, 0]])
        return ndimage.map_coordinates(grid, coords, order=order, mode="nearest", prefilter=False)

    def gradient(self, points: np.ndarray) -> np.ndarray:
        return np.column_stack(
            [self._sample(self.gx, points, 1), self._sample(self.gy, points, 1)]
        )

    def snap(self, points: np.ndarray, iterations: int = 6, max_step: float = 1.0) -> np.ndarray:
        """Move points across the edge onto the level ``T`` (normal optical flow).

        The optical-flow constraint :math:`\\nabla I\\cdot\\mathbf{d} = T - I(\\mathbf{p})`
        determines only the flow along :math:`\\nabla I` (the aperture problem); that
        normal flow :math:`\\mathbf{d} = (T - I)\\,\\nabla I / |\\nabla I|^2` is applied a
        few times (Newton's method on the edge), each step clipped to ``max_step`` pixels.
        """
        points = np.array(points, dtype=float)
        for _ in range(iterations):
            value = self._sample(self.coeffs, points, 3)
            grad = self.gradient(points)
            norm2 = np.einsum("ij,ij->i", grad, grad)
            ok = norm2 > 1e-9
            step = np.zeros_like(points)
            step[ok] = ((self.level - value[ok]) / norm2[ok])[:, None] * grad[ok]
            length = np.hypot(step[:, 0], step[:, 1])
            too_long = length > max_step
            step[too_long] *= (max_step / length[too_long])[:, None]
            points += step
            if np.all(length < 1e-6):
                break
        return points


def _trace_contour(region: np.ndarray, start: tuple[int, int], edge: _EdgeField) -> np.ndarray:
    contours, _ = cv2.findContours(
        region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE
    )
    chain = max(contours, key=cv2.contourArea)[:, 0, :].astype(float)
    first = int(np.argmin(np.hypot(chain[:, 0] - start[0], chain[:, 1] - start[1])))
    chain = np.roll(chain, -first, axis=0)
    return edge.snap(chain)


def _trace_tracking(
    region: np.ndarray, start: tuple[int, int], edge: _EdgeField, step: float
) -> np.ndarray:
    # Tangent with the shape (bright, gradient pointing inwards) on the left as seen on
    # screen: (-g_y, g_x) / |g| runs counter-clockwise; the sense is fixed afterwards.
    def tangent(p: np.ndarray) -> np.ndarray:
        g = edge.gradient(p[None, :])[0]
        norm = float(np.hypot(*g))
        if norm < 1e-9:
            raise ShapeError(
                f"boundary tracking lost the edge near pixel ({p[0]:.1f}, {p[1]:.1f}): "
                "no grey-level gradient there; try method='contour' or a larger blur"
            )
        return np.array([-g[1], g[0]]) / norm

    # Any closed curve round the region is shorter than twice its count of edge pixels.
    edge_pixels = int(np.count_nonzero(region & ~ndimage.binary_erosion(region)))
    max_steps = int(2 * edge_pixels / step) + 100
    p0 = edge.snap(np.array([start], dtype=float))[0]
    points = [p0]
    p = p0
    travelled = 0.0
    for _ in range(max_steps):
        t1 = tangent(p)
        t2 = tangent(p + step * t1)  # Heun predictor along the tangent
        guess = p + 0.5 * step * (t1 + t2)
        p_new = edge.snap(guess[None, :], iterations=4, max_step=0.5 * step)[0]
        travelled += float(np.hypot(*(p_new - p)))
        p = p_new
        if travelled > 6 * step and np.hypot(*(p - p0)) < 0.75 * step:
            return np.array(points)
        points.append(p)
    raise ShapeError(
        f"boundary tracking did not return to its start point ({p0[0]:.1f}, {p0[1]:.1f}) "
        f"within {max_steps} steps of {step} px; the boundary may be too thin or "
        "self-touching: try method='contour'"
    )


def _drop_close_points(points: np.ndarray, tol: float) -> np.ndarray:
    keep = [0]
    for i in range(1, len(points)):
        if np.hypot(*(points[i] - points[keep[-1]])) >= tol:
            keep.append(i)
    out = points[keep]
    while len(out) > 3 and np.hypot(*(out[-1] - out[0])) < tol:
        out = out[:-1]
    return out


def _signed_area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
