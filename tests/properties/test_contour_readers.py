"""Hypothesis: the point-CSV reader and the ``--standard`` spec parser.

Each accepts what it documents, returning what was written (points to round-off, values
in SI), and refuses everything else with the project's own error, never a foreign one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trajectory.cad import POINT_UNITS, parse_points
from trajectory.errors import ShapeError, TrajectoryParameterError
from trajectory.standard import SHAPES, UNITS, parse_standard

SETTINGS = settings(max_examples=150, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

coordinate = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False, allow_infinity=False)


@SETTINGS
@given(points=st.lists(st.tuples(coordinate, coordinate), min_size=4, max_size=40, unique=True),
       unit=st.sampled_from(sorted(POINT_UNITS)), style=st.sampled_from(["x [{}]", "x_{}", "x ({})"]),
       close=st.booleans())
def test_point_csv_round_trip(points, unit, style, close):
    pts = np.array(points, float)
    if np.any(np.hypot(*np.diff(pts, axis=0).T) == 0):
        return
    rows = [*points, points[0]] if close else points
    header = f"{style.format(unit)},{style.format(unit).replace('x', 'y', 1)}"
    text = header + "\n" + "\n".join(f"{x!r},{y!r}" for x, y in rows) + "\n"
    got = parse_points(text, "p.csv")
    assert got.shape == (len(points), 2)
    assert np.array_equal(got, pts * POINT_UNITS[unit])


@SETTINGS
@given(text=st.text(max_size=200))
def test_point_csv_refuses_with_its_own_error(text):
    try:
        got = parse_points(text, "p.csv")
    except ShapeError as exc:
        assert "p.csv" in str(exc)
    else:
        assert got.ndim == 2 and got.shape[1] == 2 and len(got) >= 4


def spec_values(shape):
    """Valid ``key=value`` items of ``shape`` (a subset, any order) and the SI values."""
    items = []
    for p in shape.parameters:
        if p.choices:
            items.append(st.sampled_from(p.choices).map(lambda v, k=p.key: (k, v, v)))
        elif p.unit == "1":
            items.append(st.integers(3, 12).map(lambda v, k=p.key: (k, str(v), v)))
        else:
            items.append(st.floats(0.1, 50, allow_nan=False).map(
                lambda v, k=p.key, u=p.unit: (k, repr(v), v * UNITS[u])))
    return st.tuples(*items).flatmap(lambda all_: st.sets(st.sampled_from(range(len(all_)))).map(
        lambda pick: [all_[i] for i in sorted(pick)]))


@SETTINGS
@given(data=st.data(), name=st.sampled_from(sorted(SHAPES)))
def test_spec_parser_returns_what_was_given(data, name):
    chosen = data.draw(spec_values(SHAPES[name]))
    spec = name + (":" + ",".join(f"{k}={raw}" for k, raw, _ in chosen) if chosen else "")
    try:
        got_name, values = parse_standard(spec)
    except TrajectoryParameterError as exc:  # a valid number out of range (corner > side/2, ...)
        assert exc.parameter == "standard"
        return
    assert got_name == name
    assert set(values) == {p.key for p in SHAPES[name].parameters}
    for key, _, si in chosen:
        if isinstance(si, float):
            assert math.isclose(values[key], si, rel_tol=1e-15)
        else:
            assert values[key] == si


@SETTINGS
@given(spec=st.text(max_size=60))
def test_spec_parser_refuses_with_its_own_error(spec):
    try:
        name, _values = parse_standard(spec)
    except TrajectoryParameterError as exc:
        assert exc.parameter == "standard" and str(exc)
    else:
        assert name in SHAPES


@pytest.mark.parametrize(("spec", "message"), [
    ("hexagon", "unknown shape 'hexagon'"),
    ("circle:size=3", "no parameter 'size'"),
    ("circle:radius=-1", "radius must be > 0"),
    ("circle:radius=1,radius=2", "given twice"),
    ("star:points=2.5", "integer"),
    ("rounded-square:side=2,corner=2", "at most side/2"),
    ("circle:direction=up", "one of ccw, cw"),
    ("circle:radius", "not key=value"),
])
def test_spec_parser_messages(spec, message):
    with pytest.raises(TrajectoryParameterError, match=message):
        parse_standard(spec)
