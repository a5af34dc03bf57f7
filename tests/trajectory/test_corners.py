"""Corners: stopped at (the default) or blended within a tolerance, and the limited feed's
bounds, checked against hand-derived numbers (trajectory/corners.py, trajectory/limited.py)."""

from __future__ import annotations

import itertools
import math
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from trajectory.corners import CornerPolicy, fillet, plan_program, program_reference
from trajectory.errors import TrajectoryParameterError
from trajectory.exact import generate_path
from trajectory.path import Arc, Line, Path, path_kinematics
from trajectory.standard import standard_path

LIMITS = ((21.5, 7.1667), (21500.0, 7166.7))  # orchestration.limits.stage_limits()
TS = 1e-4


def _corner(theta_deg: float, side: float = 2e-3) -> tuple[Line, Line]:
    """Two lines of ``side`` [m] meeting at the origin, the path turning left by theta."""
    th = math.radians(theta_deg)
    return Line((-side, 0.0), (0.0, 0.0)), Line((0.0, 0.0), (side * math.cos(th), side * math.sin(th)))


def _distance_to_lines(points: np.ndarray, lines: tuple[Line, Line]) -> np.ndarray:
    out = np.full(len(points), np.inf)
    for line in lines:
        a, b = np.asarray(line.a), np.asarray(line.b)
        d = b - a
        u = np.clip(((points - a) @ d) / (d @ d), 0.0, 1.0)
        out = np.minimum(out, np.hypot(*(points - (a + u[:, None] * d)).T))
    return out


@pytest.mark.parametrize("theta_deg", [30, 60, 90, 120, 170])
def test_a_fillet_deviates_from_its_corner_by_the_tolerance_exactly(theta_deg):
    # hand: r = eps / (1/cos(theta/2) - 1); the fillet's nearest point to the corner is
    # |CP| - r = eps from it; its largest distance from the lines r (1 - cos(theta/2))
    eps = 10e-6
    lines = _corner(theta_deg)
    line_in, arc, line_out, deviation = fillet(*lines, eps)
    half = math.radians(theta_deg) / 2
    r = eps / (1 / math.cos(half) - 1)
    assert arc.radius == pytest.approx(r, rel=1e-12)
    assert deviation == pytest.approx(eps, rel=1e-12)
    blended = Path((line_in, arc, line_out), closed=False)
    s = np.linspace(0.0, blended.length, 200001)
    q = blended.evaluate(s)[0]
    assert np.hypot(*q.T).min() == pytest.approx(eps, rel=1e-6)  # measured: 1e-6 of the step
    assert _distance_to_lines(q, lines).max() == pytest.approx(r * (1 - math.cos(half)), rel=1e-6)
    # tangent continuity: the arc starts and ends along the lines
    _, t, _ = blended.evaluate(np.array([line_in.length - 1e-12, line_in.length + 1e-12]))
    assert np.allclose(t[0], t[1], atol=2e-12 / arc.radius)  # the arc turns 1e-12 / r


def test_a_fillet_with_no_room_for_the_tolerance_stays_within_it():
    # 170 deg, eps 1 mm: l_t = r tan 85 deg = 1.09 mm > half of the 1 mm lines, so
    # r = 0.5 mm / tan 85 deg = 43.7 um and the deviation r (1/cos 85 deg - 1) = 0.458 mm < eps
    line_in, arc, _line_out, deviation = fillet(*_corner(170, side=1e-3), 1e-3)
    r = 0.5e-3 / math.tan(math.radians(85))
    assert arc.radius == pytest.approx(r, rel=1e-12)
    assert deviation == pytest.approx(r * (1 / math.cos(math.radians(85)) - 1), rel=1e-12)
    assert deviation < 1e-3 and line_in.length == pytest.approx(0.5e-3, rel=1e-12)


def _program(theta_deg: float, policy: CornerPolicy):
    lines = _corner(theta_deg)
    return program_reference(Path(lines, closed=False), [0.03, 0.03], [policy], {},
                             axis_accel=LIMITS[0], axis_jerk=LIMITS[1], sample_time=TS,
                             closed=False)


def test_a_blended_corner_driven_stays_within_the_tolerance():
    eps = 10e-6
    gen = _program(90, CornerPolicy("blend", eps))
    q = gen.table.data[["q_ref.x", "q_ref.y"]].to_numpy()
    v = gen.table.data[["v_ref.x", "v_ref.y"]].to_numpy()
    # hand: r (1 - cos 45 deg) = eps cos 45 deg = 7.07 um from the lines, eps from the corner
    assert _distance_to_lines(q, _corner(90)).max() <= eps * math.cos(math.pi / 4) + 1e-12
    assert np.hypot(*q.T).min() >= eps * (1 - 1e-9)
    speed = np.hypot(*v.T)
    corner = np.argmin(np.hypot(*q.T))
    assert speed[corner] > 0.0  # it does not stop: it blends
    # no jump: every sample-to-sample change of v_ref within the axis accelerations
    assert np.all(np.abs(np.diff(v, axis=0)) / TS <= np.array(LIMITS[0]) * (1 + 1e-9))


def test_a_stopped_corner_comes_to_rest_there_and_never_jumps():
    gen = _program(90, CornerPolicy("stop"))
    q = gen.table.data[["q_ref.x", "q_ref.y"]].to_numpy()
    v = gen.table.data[["v_ref.x", "v_ref.y"]].to_numpy()
    speed = np.hypot(*v.T)
    # the profile rests at the corner (s = 2 mm); the sample nearest it is within half a
    # sample of the rest, so slower than A_x Ts / 2
    profile = gen.profile
    assert np.all(profile.sd_grid[profile.s_grid == 2e-3] == 0.0)
    assert speed[np.argmin(np.hypot(*q.T))] <= LIMITS[0][0] * TS / 2
    assert np.all(np.abs(np.diff(v, axis=0)) / TS <= np.array(LIMITS[0]) * (1 + 1e-9))
    assert gen.profile.stops == 1


def test_each_segment_keeps_its_own_feed():
    # 10 mm at 20 mm/s then 10 mm at 5 mm/s, no corner (collinear): the feed drops to 5 mm/s
    path = Path((Line((0.0, 0.0), (0.01, 0.0)), Line((0.01, 0.0), (0.02, 0.0))), closed=False)
    _, profile = plan_program(path, [0.02, 0.005], [CornerPolicy("stop")], {},
                              axis_accel=LIMITS[0], axis_jerk=LIMITS[1], sample_time=TS,
                              closed=False)
    t = np.arange(0.0, profile.duration, TS)
    s, sd, _ = profile.sample(t)
    assert sd[s < 0.01].max() == 0.02 and sd[s > 0.01].max() == 0.005
    assert profile.stops == 0  # collinear: no corner


def test_a_dwell_holds_the_stop_for_its_time():
    path = Path((Line((0.0, 0.0), (0.005, 0.0)), Line((0.005, 0.0), (0.01, 0.0))), closed=False)
    _, still = plan_program(path, [0.01, 0.01], [CornerPolicy("stop")], {0: 0.25},
                            axis_accel=LIMITS[0], axis_jerk=LIMITS[1], sample_time=TS, closed=False)
    _, moving = plan_program(path, [0.01, 0.01], [CornerPolicy("stop")], {0: 0.0},
                             axis_accel=LIMITS[0], axis_jerk=LIMITS[1], sample_time=TS, closed=False)
    assert still.duration == pytest.approx(moving.duration + 0.25, abs=1e-12)
    s, sd, _ = still.sample(np.array([still.duration / 2]))  # the middle: in the dwell
    assert s[0] == pytest.approx(0.005, abs=1e-15) and sd[0] == 0.0


def test_an_svg_like_rectangle_stops_at_its_four_corners():
    w, h = 4e-3, 2e-3
    rect = Path((Line((0, 0), (w, 0)), Line((w, 0), (w, h)), Line((w, h), (0, h)),
                 Line((0, h), (0, 0))), closed=True, source="rect.svg")
    gen = generate_path(rect, feed=0.03, feed_profile="limited", axis_accel=LIMITS[0],
                        axis_jerk=LIMITS[1])
    v = gen.table.data[["v_ref.x", "v_ref.y"]].to_numpy()
    assert gen.profile.stops == 3  # and the start/end corner: at rest there anyway
    assert np.all(np.abs(np.diff(v, axis=0)) / TS <= np.array(LIMITS[0]) * (1 + 1e-9))
    peak = gen.table.metadata["summary"]["max_accel_m_s2"]
    assert peak >= np.abs(np.diff(v, axis=0)).max() / TS  # the summary counts every change


@pytest.mark.filterwarnings("ignore:the path .* is too short to reach the feed")
def test_the_ladder_of_limits_looser_is_never_slower():
    path, _ = standard_path("circle:radius=2")

    def duration(feed, accel, jerk):
        return generate_path(path, feed=feed, feed_profile="limited", axis_accel=(accel, accel),
                             axis_jerk=(jerk, jerk)).profile.duration

    for name, ladder in (("accel", [duration(0.03, a, 2e4) for a in (0.1, 10.0, 1e6)]),
                         ("jerk", [duration(0.03, 20.0, j) for j in (10.0, 1e4, 1e9)]),
                         ("feed", [duration(f, 20.0, 2e4) for f in (0.01, 0.3, 10.0)])):
        assert all(b <= a * (1 + 1e-9) for a, b in itertools.pairwise(ladder)), (name, ladder)
    # at 10 m/s the feed never binds on a 2 mm circle: sqrt(A r) = 0.2 m/s at most
    assert duration(10.0, 20.0, 2e4) == pytest.approx(duration(1.0, 20.0, 2e4), rel=1e-12)


def test_a_motion_beyond_the_sample_limit_is_refused_before_it_is_built():
    # 2 sqrt(L / A): 39.1 mm at 1e-6 m/s2 needs at least 395 s, 3.96e6 samples > 2e6
    path, _ = standard_path("rounded-square")
    with pytest.raises(TrajectoryParameterError, match=r"at least 395\.\d s .*axis_accel"):
        generate_path(path, feed=0.03, feed_profile="limited", axis_accel=(1e-6, 1e-6),
                      axis_jerk=LIMITS[1])


def test_the_jerk_bounds_the_shortest_motion_before_it_is_built():
    # one line of L = 10 mm at rest at both ends, J = |(1e-9, 1e-9)| = 1.414e-9 m/s3 alone:
    # the rest-to-rest move +J, -J, +J (a quarter, a half, a quarter) covers J T^3 / 32, so
    # T >= (32 L / J)^(1/3) = (2.263e8 s^3)^(1/3) = 609.4 s: 6.09e6 samples > 2e6
    path = Path([Line((0.0, 0.0), (0.01, 0.0))], closed=False)
    with pytest.raises(TrajectoryParameterError, match=r"at least 609\.4 s .*axis_jerk 1e-09"):
        generate_path(path, feed=0.03, feed_profile="limited", axis_accel=(20.0, 20.0),
                      axis_jerk=(1e-9, 1e-9))


MEMORY_LIMIT = 2 * 2**30


@pytest.mark.parametrize("flags, code, says", [
    (["--axis-jerk", "1e9"], 0, "what binds"),
    (["--axis-jerk", "1e8"], 0, "what binds"),
    (["--axis-accel", "1e-6"], 2, "--axis-accel"),
    (["--axis-jerk", "1e-9"], 2, "--axis-jerk"),  # refused before planning (the bound)
    (["--axis-jerk", "0.2"], 2, "--axis-jerk"),  # planned, refused before it is sampled
])
def test_extreme_limits_stay_within_memory(tmp_path, flags, code, says):
    # run under a 2 GiB address-space limit: a regression fails here, not on the machine
    script = textwrap.dedent(f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, ({MEMORY_LIMIT}, {MEMORY_LIMIT}))
        from orchestration.cli import main
        sys.argv = ["contouring", "trajectory", "--standard", "rounded-square", "--feed-mm-s",
                    "30", "--feed-profile", "limited", *{flags!r}, "--out", {str(tmp_path / "j.csv")!r}]
        main()
    """)
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == code, done.stderr
    text = done.stdout + done.stderr
    assert says in text and "Traceback" not in text and "None" not in text
    assert (tmp_path / "j.csv").exists() == (code == 0)


def test_axis_limits_with_the_constant_feed_are_refused(tmp_path):
    from click.testing import CliRunner

    from orchestration.cli import main

    result = CliRunner().invoke(main, ["trajectory", "--standard", "circle", "--axis-accel", "5",
                                       "--out", str(tmp_path / "r.csv")])
    assert result.exit_code == 2
    assert "--axis-accel" in result.output and "--feed-profile limited" in result.output
    assert not (tmp_path / "r.csv").exists()


def test_path_kinematics_of_a_stop_are_at_rest():
    # the sampled reference at the stop: v = T * 0 whatever the tangent there
    path = Path(_corner(90), closed=False)
    _, v, a = path_kinematics(path, np.array([2e-3]), np.array([0.0]), np.array([0.0]))
    assert np.all(v == 0.0) and np.all(a == 0.0)


def _arc_from(p, heading_deg, radius, sweep_deg):
    """The arc starting at ``p`` along ``heading`` [deg], turning left (sweep > 0) or right."""
    h = math.radians(heading_deg)
    side = 1.0 if sweep_deg > 0 else -1.0
    centre = (p[0] - side * radius * math.sin(h), p[1] + side * radius * math.cos(h))
    start = math.atan2(p[1] - centre[1], p[0] - centre[0])
    return Arc(centre, radius, start, math.radians(sweep_deg))


@pytest.mark.parametrize("theta_deg", [30, 60, 90, 120, 170])
def test_the_general_fillet_of_two_lines_is_the_closed_form(theta_deg):
    from trajectory.fillets import fillet_any

    eps = 10e-6
    lines = _corner(theta_deg)
    *_, closed = fillet(*lines, eps)
    got = fillet_any(*lines, eps)
    assert eps * (1 - 1e-9) <= got[3] <= eps and closed == pytest.approx(eps, rel=1e-12)
    assert got[1].radius == pytest.approx(eps / (1 / math.cos(math.radians(theta_deg) / 2) - 1),
                                          rel=1e-8)


@pytest.mark.parametrize("case", ["line-arc", "arc-line", "arc-arc", "line-cw-arc"])
def test_a_fillet_next_to_an_arc_is_tangent_and_within_the_tolerance(case):
    from trajectory.fillets import fillet_any

    eps, side = 10e-6, 2e-3
    p = (0.0, 0.0)
    if case.startswith("line"):
        first = Line((-side, 0.0), p)
    else:  # an arc ending at p heading +x: the one from p heading -x, driven backwards
        back = _arc_from(p, 180.0, 3e-3, -60.0)
        first = Arc(back.center, back.radius, back.start + back.sweep, -back.sweep)
    second = (Line(p, (side * math.cos(math.radians(80)), side * math.sin(math.radians(80))))
              if case.endswith("line")
              else _arc_from(p, 80.0, 2.5e-3, -50.0 if case == "line-cw-arc" else 50.0))
    got = fillet_any(first, second, eps)
    assert got is not None
    a, arc, b, deviation = got
    assert eps * (1 - 1e-9) <= deviation <= eps
    blended = Path((a, arc, b), closed=False)
    q = blended.evaluate(np.linspace(0.0, blended.length, 400001))[0]
    assert np.hypot(*q.T).min() == pytest.approx(deviation, rel=1e-5)
    for joint in (a.length, a.length + arc.length):  # tangent at both joints
        _, t, _ = blended.evaluate(np.array([joint - 1e-12, joint + 1e-12]))
        assert np.allclose(t[0], t[1], atol=1e-6)
    # the fillet's circle touches both programmed curves: r from a line, R -+ r from an arc
    for seg in (first, second):
        if isinstance(seg, Line):
            d = np.asarray(seg.b) - np.asarray(seg.a)
            w = np.asarray(arc.center) - np.asarray(seg.a)
            assert abs(d[0] * w[1] - d[1] * w[0]) / np.hypot(*d) == pytest.approx(arc.radius, rel=1e-9)
        else:
            dist = np.hypot(*(np.asarray(arc.center) - np.asarray(seg.center)))
            assert min(abs(dist - (seg.radius - arc.radius)), abs(dist - (seg.radius + arc.radius))
                       ) <= 1e-9 * seg.radius


def _rectangle(w=4e-3, h=2e-3):
    return Path((Line((0, 0), (w, 0)), Line((w, 0), (w, h)), Line((w, h), (0, h)),
                 Line((0, h), (0, 0))), closed=True, source="rect.svg")


def test_an_svg_like_rectangle_blended_within_a_tolerance_does_not_stop():
    eps = 20e-6
    gen = generate_path(_rectangle(), feed=0.03, feed_profile="limited", axis_accel=LIMITS[0],
                        axis_jerk=LIMITS[1], corner_tolerance=eps)
    assert gen.profile.stops == 0 and len(gen.path.segments) == 8  # four lines, four fillets
    q = gen.table.data[["q_ref.x", "q_ref.y"]].to_numpy()
    # the rectangle centred: corners at (+-2, +-1) mm; each is eps from the blend
    corners = np.array([[2e-3, 1e-3], [-2e-3, 1e-3], [-2e-3, -1e-3], [2e-3, -1e-3]])
    nearest = np.hypot(*(q[:, None, :] - corners[None]).transpose(2, 0, 1)).min(axis=0)
    assert np.all(nearest >= eps * (1 - 1e-6))
    v = gen.table.data[["v_ref.x", "v_ref.y"]].to_numpy()
    assert np.all(np.abs(np.diff(v, axis=0)) / TS <= np.array(LIMITS[0]) * (1 + 1e-9))


def test_the_summary_counts_the_jump_of_the_constant_feed_at_a_corner():
    # the constant feed drives the corners at 15 mm/s: v_ref turns 90 deg in one sample,
    # |dv| = sqrt(2) 15 mm/s = 21.2 mm/s, so the peak |a| is 21.2e-3 / 1e-4 = 212 m/s2
    gen = generate_path(_rectangle(), feed=0.015)
    peak = gen.table.metadata["summary"]["max_accel_m_s2"]
    assert peak == pytest.approx(math.sqrt(2) * 0.015 / TS, rel=1e-9)


def test_a_standard_contour_error_names_the_contour_not_none(tmp_path):
    from click.testing import CliRunner

    from orchestration.cli import main

    result = CliRunner().invoke(main, ["trajectory", "--standard", "rounded-square",
                                       "--feed-profile", "limited", "--axis-accel", "1e-6",
                                       "--out", str(tmp_path / "r.csv")])
    assert result.exit_code == 2
    assert "None" not in result.output and "--axis-accel" in result.output


def test_a_planner_error_on_a_standard_contour_names_it(tmp_path, monkeypatch):
    # before: click's BadParameter with param_hint=str(None): "Invalid value for None: ..."
    from click.testing import CliRunner

    import trajectory.exact
    from orchestration.cli import main
    from trajectory.errors import TrajectoryError

    def fails(*args, **kwargs):
        raise TrajectoryError("toppra found no feed profile")

    monkeypatch.setattr(trajectory.exact, "generate_path", fails)
    result = CliRunner().invoke(main, ["trajectory", "--standard", "circle", "--out",
                                       str(tmp_path / "r.csv")])
    assert result.exit_code == 2
    assert "Invalid value for --standard circle: toppra found no feed profile" in result.output


@pytest.mark.parametrize("theta_deg", [30, 60, 90, 120, 170])
def test_the_g2_blend_deviates_from_its_corner_by_the_tolerance_exactly(theta_deg):
    # hand: B(1/2) - V = (d/32)(1 + 5 (2/3) + 10 (1/3))(T2 - T1), |T2 - T1| = 2 sin(theta/2),
    # so delta = (23/48) d sin(theta/2) = eps; on the bisector: eps cos(theta/2) from the lines
    from trajectory.fillets import g2_blend

    eps = 10e-6
    lines = _corner(theta_deg)
    half = math.radians(theta_deg) / 2
    line_in, curve, line_out, deviation = g2_blend(*lines, eps)
    d = eps / (23 / 48 * math.sin(half))
    assert line_in.length == pytest.approx(2e-3 - d, rel=1e-12) and deviation == pytest.approx(eps, rel=1e-12)
    blended = Path((line_in, curve, line_out), closed=False)
    q, _, kappa = blended.evaluate(np.linspace(0.0, blended.length, 400001))
    assert np.hypot(*q.T).min() == pytest.approx(eps, rel=1e-9)
    assert _distance_to_lines(q, lines).max() == pytest.approx(eps * math.cos(half), rel=1e-9)
    # G2: no curvature jump where it meets the lines (zero there), tangent continuous
    ends = curve.local(np.array([0.0, curve.length]))[2]  # u(s) by Newton: round-off
    assert np.all(np.abs(ends) <= 1e-12 * np.abs(kappa).max())
    for joint in (line_in.length, line_in.length + curve.length):
        _, t, _ = blended.evaluate(np.array([joint - 1e-12, joint + 1e-12]))
        assert np.allclose(t[0], t[1], atol=1e-9)


def test_blending_the_test_part_is_faster_than_stopping():
    path, _ = standard_path("circle-diamond-square")

    def duration(tol):
        return generate_path(path, feed=0.03, feed_profile="limited", axis_accel=LIMITS[0],
                             axis_jerk=LIMITS[1], corner_tolerance=tol).profile.duration

    stop, tight, loose = duration(None), duration(10e-6), duration(100e-6)
    assert loose < tight < stop
