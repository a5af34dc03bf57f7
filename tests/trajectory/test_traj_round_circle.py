"""A drawn circle's reference is as round as its image allows (issue: the sub-pixel snap).

The circles are drawn at run time with ``cv2.circle``.  Radius spread = max - min of the
distance from the least-squares circle centre to the 10-harmonic EFD curve.
"""

import cv2
import numpy as np
import pytest
from scipy import ndimage

from trajectory.acquisition import acquire_boundary
from trajectory.efd import fit_efd

SHIFT = 8  # cv2 fixed-point bits: sub-pixel centre and radius


def _draw(radius, centre, size, supersample=1):
    """A dark disk on white; ``supersample > 1``: drawn binary that much finer, then
    averaged down (``INTER_AREA``), i.e. the pixel coverage to 1/supersample**2."""
    s = supersample
    img = np.full((size * s, size * s), 255, np.uint8)
    c = tuple(round(((v + 0.5) * s - 0.5) * 2**SHIFT) for v in centre)
    line = cv2.LINE_AA if s == 1 else cv2.LINE_8
    cv2.circle(img, c, round(radius * s * 2**SHIFT), 0, -1, line, SHIFT)
    return img if s == 1 else cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)


def _kasa(p):
    A = np.column_stack([2 * p[:, 0], 2 * p[:, 1], np.ones(len(p))])
    cx, cy, _ = np.linalg.lstsq(A, (p**2).sum(1), rcond=None)[0]
    return cx, cy


def _efd_spread(points):
    curve = fit_efd(points, 10).sample(20000)
    cx, cy = _kasa(curve)
    r = np.hypot(curve[:, 0] - cx, curve[:, 1] - cy)
    return float(np.ptp(r))


def _image_ripple(img, radius, centre, harmonics=10):
    """Spread of the image's own 50 % grey-level radius, harmonics 2..10 (no pipeline)."""
    th = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    rr = np.linspace(radius - 3, radius + 3, 1201)
    X = centre[0] + np.outer(np.cos(th), rr)
    Y = centre[1] + np.outer(np.sin(th), rr)
    v = ndimage.map_coordinates(img.astype(float), [Y.ravel(), X.ravel()], order=1)
    cross = np.array([np.interp(127.5, row, rr) for row in v.reshape(X.shape)])
    spectrum = np.fft.rfft(cross)
    spectrum[0] = spectrum[1] = 0  # mean radius and centre offset
    spectrum[harmonics + 1:] = 0
    return float(np.ptp(np.fft.irfft(spectrum, len(th))))


def _plain_boundary(img):
    blurred = cv2.GaussianBlur(img, (0, 0), 1.0)
    _, mask = cv2.threshold(blurred, 0, 255, cv2.THRESH_BINARY_INV + cv2.THRESH_OTSU)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return max(contours, key=cv2.contourArea)[:, 0, :].astype(float)


@pytest.mark.parametrize("radius", [60.3, 150.7])
def test_a_coverage_exact_circle_gives_a_round_reference(radius):
    # coverage to 1/16 px: each boundary pixel's edge is within 1/32 px of the circle,
    # so the fitted curve must be too
    size = int(2 * radius + 40)
    centre = (size / 2 + 0.37, size / 2 - 0.19)
    img = _draw(radius, centre, size, supersample=16)
    spread = _efd_spread(acquire_boundary(img).points)
    assert spread < 1 / 32
    assert spread < _efd_spread(_plain_boundary(img))


@pytest.mark.parametrize("radius", [100.1, 300.2])
def test_an_antialiased_cv2_circle_is_as_round_as_its_image(radius):
    # cv2's LINE_AA edge is not a pixel coverage: its width varies with the edge's
    # orientation, so the image's own 50 % level has a 4-fold ripple (~0.04-0.1 px).
    # The reference may carry that ripple but add no more than 1/32 px to it.
    size = int(2 * radius + 40)
    centre = (size / 2 + 0.37, size / 2 - 0.19)
    img = _draw(radius, centre, size)
    ripple = _image_ripple(img, radius, centre)
    spread = _efd_spread(acquire_boundary(img).points)
    assert spread < ripple + 1 / 32
    assert spread < _efd_spread(_plain_boundary(img))
