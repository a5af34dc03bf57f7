"""The standard test parts: the circle-diamond-square part and the sharp square (hand values)."""

import itertools
import math

import numpy as np
import pytest

from trajectory.errors import TrajectoryParameterError
from trajectory.path import Arc, Line
from trajectory.standard import standard_path


def test_circle_diamond_square_geometry_by_hand():
    path, direction = standard_path("circle-diamond-square:side=20,diamond=12,radius=4")
    s, d, r = 20e-3, 12e-3, 4e-3
    # 4 sides of the square, the lead-in to the diamond, 4 diamond sides, the lead-in to
    # the circle, the circle, the way back: 4 s + 4 d + 2 pi r + 2 (s/2 - r)
    assert path.length == pytest.approx(4 * s + 4 * d + 2 * math.pi * r + 2 * (s / 2 - r),
                                        rel=1e-15)
    assert direction is None and path.closed and path.self_intersecting
    segs = path.segments
    assert [type(x) for x in segs] == [Line] * 11 + [Arc, Line]
    h, k = s / 2, d / math.sqrt(2)
    assert segs[0].a == (0.0, -h) and segs[0].b == (h, -h)  # from the bottom edge's middle
    assert segs[5].a == (0.0, -h) and segs[5].b == pytest.approx((0.0, -k), abs=1e-18)
    assert segs[6].b == pytest.approx((k, 0.0), abs=1e-18)  # the diamond's vertices on the axes
    arc = segs[11]
    assert arc.center == (0.0, 0.0) and arc.radius == r and arc.sweep == 2 * math.pi
    r0, _, _ = path.evaluate(np.array([0.0, path.length]))
    np.testing.assert_allclose(r0, [[0.0, -h], [0.0, -h]], atol=1e-18)  # not re-centred
    path.check()  # continuous; the retraced lead-in is there by design


def test_square_has_four_sharp_corners():
    path, _ = standard_path("square:side=8")
    assert path.length == pytest.approx(32e-3, rel=1e-15)
    t = [seg.local(np.array([0.0]))[1][0] for seg in path.segments]
    turns = [math.degrees(math.atan2(a[0] * b[1] - a[1] * b[0], a @ b))
             for a, b in itertools.pairwise(t)]
    # five lines (the bottom edge in two halves): four 90 degree corners between them, and
    # the two halves meet straight
    assert turns == pytest.approx([90.0] * 4)
    assert t[-1] @ t[0] == pytest.approx(1.0)


@pytest.mark.parametrize("spec, words", [
    ("circle-diamond-square:side=10,diamond=7.1", "diagonal"),
    ("circle-diamond-square:radius=3.5", "diamond/2"),
])
def test_parts_refuse_what_does_not_fit(spec, words):
    with pytest.raises(TrajectoryParameterError, match=words):
        standard_path(spec)
