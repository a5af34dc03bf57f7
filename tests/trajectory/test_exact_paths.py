"""Exact paths: the standard shapes against their formulas, CAD readers, the limited feed."""

from __future__ import annotations

import math

import ezdxf
import numpy as np
import pytest
from scipy.special import ellipe

from trajectory.cad import read_path
from trajectory.errors import ShapeError
from trajectory.exact import generate_path
from trajectory.limited import plan_limited
from trajectory.path import path_kinematics
from trajectory.standard import standard_path

SHAPES = ("circle", "rounded-square", "diamond", "star", "figure-eight", "ellipse")
#: Lemniscate constant: the lemniscate of half width a is 2 * varpi * a long.
VARPI = math.gamma(0.25) ** 2 / (2.0 * math.sqrt(2.0 * math.pi))


def perimeter(spec: str) -> float:
    """Each shape's length by hand (defaults: mm in the spec, m here)."""
    return {
        "circle": 2 * math.pi * 5e-3,
        "rounded-square": 4 * (10e-3 - 2 * 0.5e-3) + 2 * math.pi * 0.5e-3,
        "diamond": 4 * (7e-3 - 2 * 0.5e-3) + 2 * math.pi * 0.5e-3,
        "figure-eight": 2 * VARPI * 5e-3,
        "ellipse": 4 * 5e-3 * ellipe(1 - (3 / 5) ** 2),
    }[spec]


@pytest.mark.parametrize("spec", SHAPES)
def test_each_shape_is_closed_and_arc_length_parametrised(spec):
    path, _ = standard_path(spec)
    length = path.length
    r = path.evaluate(np.array([0.0, length * (1 - 1e-16)]))[0]
    assert np.hypot(*(r[1] - r[0])) < 1e-12 * length
    # the chord sum of a fine polygon converges to the arc length from below, as h^2:
    # Richardson's extrapolation of two of them is the length to O(h^4)
    chords = []
    for n in (100_000, 200_000):
        q = path.evaluate(np.linspace(0.0, length, n + 1))[0]
        chords.append(np.hypot(*np.diff(q, axis=0).T).sum())
    assert chords[0] < chords[1] <= length
    assert abs(chords[1] + (chords[1] - chords[0]) / 3 - length) < 1e-9 * length
    # |dr/ds| = 1: a step ds moves the point by ds (to second order)
    s = np.linspace(0, length, 997)[:-1]
    ds = 1e-7 * length
    step = np.hypot(*(path.evaluate(s + ds)[0] - path.evaluate(s)[0]).T)
    assert np.allclose(step, ds, rtol=1e-6)
    if spec != "star":
        assert abs(length - perimeter(spec)) < 1e-9 * length


def test_star_length_from_its_edges():
    path, _ = standard_path("star:points=5,outer=5,inner=2,tip=0.2")
    k, ro, ri, rho = 5, 5e-3, 2e-3, 0.2e-3
    a = np.array([ro * np.cos(np.pi / 2), ro * np.sin(np.pi / 2)])
    b = np.array([ri * np.cos(np.pi / 2 + np.pi / k), ri * np.sin(np.pi / 2 + np.pi / k)])
    edge = np.hypot(*(b - a))
    # the turn at a tip and at a notch, from the polygon's angles
    c = np.array([ro * np.cos(np.pi / 2 + 2 * np.pi / k), ro * np.sin(np.pi / 2 + 2 * np.pi / k)])
    d1, d2 = (b - a) / edge, (c - b) / np.hypot(*(c - b))
    notch = abs(math.atan2(d1[0] * d2[1] - d1[1] * d2[0], d1 @ d2))
    tip = (2 * np.pi + k * notch) / k  # the turns add up to one revolution
    straight = 2 * k * edge - k * 2 * rho * (math.tan(tip / 2) + math.tan(notch / 2))
    assert path.length == pytest.approx(straight + k * rho * (tip + notch), rel=1e-12)


def test_curvature_from_the_formula():
    circle, _ = standard_path("circle:radius=2")
    assert np.allclose(circle.evaluate(np.linspace(0, circle.length, 50))[2], 1 / 2e-3, rtol=1e-12)
    ellipse, _ = standard_path("ellipse:a=5,b=3")  # starts at (a, 0) going up
    a, b = 5e-3, 3e-3
    quarter = ellipse.length / 4
    kappa = ellipse.evaluate(np.array([0.0, quarter, 2 * quarter]))[2]
    assert kappa == pytest.approx([a / b**2, b / a**2, a / b**2], rel=1e-9)
    eight, _ = standard_path("figure-eight:a=5")
    r, _, kappa = eight.evaluate(np.linspace(0, eight.length, 101))
    assert np.allclose(np.abs(kappa), 3 * np.hypot(*r.T) / 5e-3**2, rtol=1e-9, atol=1e-6)
    square, _ = standard_path("rounded-square:side=10,corner=1")
    kappa = square.evaluate(np.linspace(0, square.length, 4001))[2]
    assert set(np.round(np.unique(kappa), 6)) == {0.0, 1000.0}


def test_figure_eight_crosses_itself_by_design_others_do_not():
    eight, _ = standard_path("figure-eight")
    assert eight.self_intersecting
    assert eight.check() is eight  # not refused
    square, _ = standard_path("rounded-square")
    assert square.check() is square


def test_exact_samples_have_the_analytic_velocity_and_acceleration():
    path, _ = standard_path("circle:radius=5")
    gen = generate_path(path, feed=0.015)
    d = gen.table.data
    cruise = gen.profile.cruising(d["t"].to_numpy())
    assert cruise.sum() > 0.8 * len(d)
    assert np.allclose(np.hypot(d["v_ref.x"], d["v_ref.y"])[cruise], 0.015, rtol=1e-14)
    a = np.hypot(d["a_ref.x"], d["a_ref.y"])[cruise]
    assert np.allclose(a, 0.015**2 / 5e-3, rtol=1e-12)  # v^2 / R
    r = np.hypot(d["q_ref.x"], d["q_ref.y"])
    assert np.allclose(r, 5e-3, rtol=1e-14)


# -- CAD (the drawings are written by tests/trajectory/conftest.py) ---------------------
SIDE, CORNER = 2.0, 0.5  # mm, as the drawings


def rounded_square_sdf(p: np.ndarray) -> np.ndarray:
    """Signed distance [m] from points to the rounded square (the exact formula)."""
    h, r = SIDE / 2 * 1e-3, CORNER * 1e-3
    q = np.abs(p) - (h - r)
    outside = np.hypot(np.maximum(q[:, 0], 0), np.maximum(q[:, 1], 0))
    return outside + np.minimum(np.maximum(q[:, 0], q[:, 1]), 0) - r


def test_svg_dxf_and_points_give_the_same_rounded_square(square_drawings):
    svg = read_path(square_drawings["svg"])
    dxf = read_path(square_drawings["dxf"])
    points = read_path(square_drawings["csv"])
    exact = 4 * (SIDE - 2 * CORNER) * 1e-3 + 2 * math.pi * CORNER * 1e-3
    for path in (svg, dxf):
        assert path.length == pytest.approx(exact, rel=1e-14)
    s = np.linspace(0, svg.length, 20001)
    assert np.max(np.abs(svg.evaluate(s)[0] - dxf.evaluate(s)[0])) < 1e-9
    assert np.max(np.abs(rounded_square_sdf(svg.evaluate(s)[0]))) < 1e-12
    q = points.evaluate(np.linspace(0, points.length, 200001))[0]
    assert np.max(np.abs(rounded_square_sdf(q))) < 1e-9
    assert abs(points.length - exact) < 1e-9


def test_dxf_line_arc_chain_in_any_order(tmp_path):
    h, r = SIDE / 2, CORNER
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    msp = doc.modelspace()
    msp.add_line((h, -(h - r)), (h, h - r))
    msp.add_line((-h, -(h - r)), (-h, h - r))  # drawn the other way round
    msp.add_arc((h - r, h - r), r, 0, 90)
    msp.add_arc((-(h - r), -(h - r)), r, 180, 270)
    msp.add_line((h - r, h), (-(h - r), h))
    msp.add_line((h - r, -h), (-(h - r), -h))
    msp.add_arc((-(h - r), h - r), r, 90, 180)
    msp.add_arc((h - r, -(h - r)), r, 270, 360)
    doc.saveas(tmp_path / "chain.dxf")
    path = read_path(tmp_path / "chain.dxf")
    exact = 4 * (SIDE - 2 * CORNER) * 1e-3 + 2 * math.pi * CORNER * 1e-3
    assert path.length == pytest.approx(exact, rel=1e-14)
    q = path.evaluate(np.linspace(0, path.length, 5001))[0]
    assert np.max(np.abs(rounded_square_sdf(q))) < 1e-12


def test_dxf_spline_is_ezdxfs_own_curve(tmp_path):
    # a closed cubic B-spline through 8 control points on a 4 mm square (clamped, the first
    # control point repeated last): the path is the curve ezdxf evaluates, scaled to metres
    ctrl = [(2, 0), (2, 2), (0, 2), (-2, 2), (-2, 0), (-2, -2), (0, -2), (2, -2), (2, 0)]
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    doc.modelspace().add_open_spline(ctrl, degree=3)
    doc.saveas(tmp_path / "spline.dxf")
    path = read_path(tmp_path / "spline.dxf")
    tool = ezdxf.readfile(tmp_path / "spline.dxf").modelspace().query("SPLINE")[0].construction_tool()
    knots = tool.knots()
    u = np.linspace(knots[3], knots[-4], 2001)
    want = np.array([tuple(p)[:2] for p in tool.points(u)]) * 1e-3
    # the same curve in the same parameter: scipy's B-spline is ezdxf's, to round-off
    assert np.max(np.abs(path.segments[0].f(u) - want)) < 1e-15
    # and the path is that curve by arc length: it starts there, and its end closes it
    ends = path.evaluate(np.array([0.0, path.length * (1 - 1e-16)]))[0]
    assert np.allclose(ends, [want[0], want[-1]], atol=1e-15)


def test_open_and_self_intersecting_drawings_say_where(tmp_path):
    (tmp_path / "open.svg").write_text(
        '<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm" viewBox="0 0 10 10">'
        '<path d="M 0 0 L 5 0 L 5 5"/></svg>')
    with pytest.raises(ShapeError, match=r"open.*\(5, -5\) mm.*\(0, -0\) mm|open.*\(5, -5\) mm"):
        read_path(tmp_path / "open.svg")
    (tmp_path / "bow.csv").write_text("x [mm],y [mm]\n0,0\n4,4\n4,0\n0,4\n")
    with pytest.raises(ShapeError, match=r"crosses itself at \(2, 2\) mm"):
        read_path(tmp_path / "bow.csv")


# -- the limited feed ------------------------------------------------------------------
LIMITS = ((2.0, 1.0), (2000.0, 1000.0))


@pytest.mark.parametrize("spec", ["rounded-square:side=10,corner=0.3", "star", "ellipse"])
def test_limited_feed_keeps_every_sample_within_the_axis_limits(spec):
    path, _ = standard_path(spec)
    (ax, ay), (jx, jy) = LIMITS
    ts = 1e-4
    profile = plan_limited(path, 1, 0.03, (ax, ay), (jx, jy), ts)
    t = np.arange(int(np.ceil(profile.duration / ts)) + 1) * ts
    s, sd, sdd = profile.sample(t)
    _, _v, a = path_kinematics(path, s, sd, sdd)
    assert np.all(sd <= 0.03)
    assert np.max(np.abs(a[:, 0])) <= ax * (1 + 1e-9)
    assert np.max(np.abs(a[:, 1])) <= ay * (1 + 1e-9)
    jerk = np.abs(np.diff(a, axis=0)) / ts
    assert np.max(jerk[:, 0]) <= jx * (1 + 1e-9) and np.max(jerk[:, 1]) <= jy * (1 + 1e-9)
    # the constant feed asks the corner for v^2/r: more than the limit, so it had to slow
    assert ay < 0.03**2 / 0.3e-3


def test_limited_feed_reaches_the_constant_feed_on_a_long_straight():
    # corners of 0.3 mm: 30 mm/s would ask kappa v^2 = 3 m/s2, above both limits, so the
    # feed drops below sqrt(A_x / kappa) = 24.5 mm/s there; from that speed to 30 mm/s and
    # back at 1 m/s2 takes 2 (v_f^2 - v^2) / 2a < 0.9 mm of the 9.4 mm side
    path, _ = standard_path("rounded-square:side=10,corner=0.3")
    profile = plan_limited(path, 1, 0.03, LIMITS[0], LIMITS[1], 1e-4)
    t = np.linspace(0, profile.duration, 40001)
    s, sd, sdd = profile.sample(t)
    _, _, kappa = path.evaluate(s)
    assert sd[kappa > 0].min() <= math.sqrt(LIMITS[0][0] * 0.3e-3)
    # the side after the first corner runs from 3.47 to 12.87 mm: its middle
    straight = (s > 6e-3) & (s < 10e-3)
    assert np.all(kappa[straight] == 0) and straight.sum() > 100
    assert np.all(sd[straight] == 0.03) and np.all(sdd[straight] == 0.0)
