"""Section 3.1: boundary acquisition, checked against shapes of known outline."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from scipy.spatial import cKDTree

from trajectory import (
    ImageError,
    ShapeError,
    TrajectoryWarning,
    acquire_boundary,
    evolving_square_start,
    fit_efd,
)
from trajectory.efd import distance_to_curve

METHODS = ("contour", "tracking")


def signed_area(points):
    x, y = points[:, 0], points[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.mark.parametrize("method", METHODS)
def test_circle_points_lie_on_the_known_radius(circle_image, method):
    image, (cx, cy), radius = circle_image
    boundary = acquire_boundary(image, method=method)
    r = np.hypot(boundary.points[:, 0] - cx, boundary.points[:, 1] - cy)
    # Sub-pixel edges: every point within 0.1 px of the true circle.
    assert np.max(np.abs(r - radius)) < 0.1
    assert boundary.n_shapes == 1
    assert boundary.polarity == "dark"
    assert len(boundary.points) > 2 * np.pi * radius * 0.7


@pytest.mark.parametrize("method", METHODS)
def test_start_point_and_direction(circle_image, method):
    image, _, _ = circle_image
    region = image < 128
    start = evolving_square_start(region)
    for direction, sign in (("ccw", -1), ("cw", 1)):  # ccw on screen: negative area, y down
        b = acquire_boundary(image, method=method, direction=direction)
        assert b.start_px == start
        assert np.hypot(*(b.points[0] - start)) < 1.5
        assert np.sign(signed_area(b.points)) == sign


def test_evolving_square_reaches_the_pixel_nearest_the_corner():
    region = np.zeros((20, 20), bool)
    region[5, 12] = region[9, 9] = region[12, 3] = True
    # max(r, c): 12, 9, 12 -> the square first reaches (row 9, col 9).
    assert evolving_square_start(region) == (9, 9)
    region[9, 9] = False
    region[8, 9] = True  # max 9 again, |r - c| = 1
    region[9, 7] = True  # max 9, |r - c| = 2
    assert evolving_square_start(region) == (9, 8)


@pytest.mark.parametrize("method", METHODS)
def test_light_on_dark_image(circle_image, method):
    image, (cx, cy), radius = circle_image
    inverted = 255 - image
    for polarity in ("auto", "light"):
        b = acquire_boundary(inverted, method=method, polarity=polarity)
        assert b.polarity == "light"
        r = np.hypot(b.points[:, 0] - cx, b.points[:, 1] - cy)
        assert np.max(np.abs(r - radius)) < 0.1
    # Asking for a dark shape in this image finds the background, which touches the border.
    with pytest.raises(ShapeError, match="touches the image border"):
        acquire_boundary(inverted, method=method, polarity="dark")


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("shape", ["ellipse_image", "blob_image"])
def test_ellipse_and_nonconvex_traced_and_fitted_within_one_pixel(request, shape, method):
    image, outline = request.getfixturevalue(shape)
    boundary = acquire_boundary(image, method=method)
    # The points follow the drawn outline closely ...
    d_points = cKDTree(outline).query(boundary.points)[0]
    assert d_points.max() < 0.3
    # ... and the 30-harmonic curve stays within 1 px of it, both ways round.
    efd = fit_efd(boundary.points, 30)
    assert distance_to_curve(efd, outline).max() < 1.0
    assert cKDTree(outline).query(efd.sample(4000))[0].max() < 1.0


def test_blob_is_nonconvex(draw):
    outline = draw.blob_outline()
    hull = cv2.convexHull(outline.astype(np.float32))
    assert cv2.contourArea(hull) > 1.03 * cv2.contourArea(outline.astype(np.float32))


def test_several_shapes_take_the_largest_and_say_so(draw):
    image = draw.coverage_disk((200, 300), (80.0, 100.0), 50.0)
    small = draw.coverage_disk((200, 300), (230.0, 100.0), 20.0)
    both = np.minimum(image, small)
    with pytest.warns(TrajectoryWarning, match="holds 2 shapes; the largest"):
        b = acquire_boundary(both)
    assert b.n_shapes == 2
    assert np.hypot(*(b.points.mean(axis=0) - (80.0, 100.0))) < 0.1


def test_unreadable_and_missing_files(tmp_path):
    bogus = tmp_path / "not-an-image.png"
    bogus.write_bytes(b"this is not a PNG")
    with pytest.raises(ImageError, match="cannot be decoded"):
        acquire_boundary(bogus)
    with pytest.raises(ImageError, match="does not exist"):
        acquire_boundary(tmp_path / "missing.png")


def test_image_without_shape():
    with pytest.raises(ShapeError, match="uniform"):
        acquire_boundary(np.full((50, 50), 255, np.uint8))


def test_shape_touching_the_border_is_not_closed(draw):
    outline = draw.blob_outline(center=(60.0, 120.0))  # extends past x = 0
    with pytest.raises(ShapeError, match="touches the image border"):
        acquire_boundary(draw.polygon((240, 270), outline))


def test_explicit_threshold(circle_image):
    image, (cx, cy), radius = circle_image
    b = acquire_boundary(image, threshold=100)
    assert b.threshold == 100.0
    r = np.hypot(b.points[:, 0] - cx, b.points[:, 1] - cy)
    # Edge at grey 100 on a dark disk: inside the half-coverage radius by < 1 px.
    assert np.all(np.abs(r - radius) < 1.0)
    with pytest.raises(ValueError, match="threshold"):
        acquire_boundary(image, threshold=300)
