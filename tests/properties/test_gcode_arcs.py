"""Property: an R arc and the I/J arc about the centre it implies are the same arc, R > 0
never sweeps more than 180 degrees and R < 0 never less, G2 turns clockwise, G3 counter-
clockwise, and both ends are where the program put them."""

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from trajectory.gcode import read_gcode

coordinate = st.floats(-10.0, 10.0, allow_nan=False).map(lambda v: round(v, 4))


@settings(max_examples=40, deadline=None)
@given(sx=coordinate, sy=coordinate, ex=coordinate, ey=coordinate,
       extra=st.floats(1.01, 4.0), sign=st.sampled_from([1, -1]), g=st.sampled_from([2, 3]))
def test_r_and_ij_arcs_agree(tmp_path_factory, sx, sy, ex, ey, extra, sign, g):
    chord = math.hypot(ex - sx, ey - sy)
    if chord < 1e-2:
        return
    r = sign * round(0.5 * chord * extra, 6)
    folder = tmp_path_factory.mktemp("arc")
    (folder / "r.ngc").write_text(f"G21 G0 X{sx} Y{sy}\nG{g} X{ex} Y{ey} R{r} F600\n")
    (arc,) = read_gcode(folder / "r.ngc").path.segments
    assert (arc.sweep < 0) == (g == 2)
    if sign > 0:
        assert abs(arc.sweep) <= math.pi + 1e-9
    else:
        assert abs(arc.sweep) >= math.pi - 1e-9
    assert math.isclose(arc.radius * 1e3, abs(r), rel_tol=1e-12)
    ends = arc.ends() * 1e3
    np.testing.assert_allclose(ends, [[sx, sy], [ex, ey]], atol=1e-9)
    i, j = arc.center[0] * 1e3 - sx, arc.center[1] * 1e3 - sy
    (folder / "ij.ngc").write_text(f"G21 G0 X{sx} Y{sy}\nG{g} X{ex} Y{ey} I{i!r} J{j!r} F600\n")
    (same,) = read_gcode(folder / "ij.ngc").path.segments
    np.testing.assert_allclose(same.center, arc.center, atol=1e-15)
    assert math.isclose(same.sweep, arc.sweep, rel_tol=1e-9, abs_tol=1e-12)
