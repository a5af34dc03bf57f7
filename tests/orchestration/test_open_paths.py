"""Open references (a G-code program, an open drawing): the contour distance has no
wrap-around, the pre-run checks and the metrics take them, the ISO figures refuse them."""

import math
import warnings

import numpy as np
import pandas as pd
import pytest

from orchestration.results.metrics import contour_error

R = 2e-3


def test_distance_to_an_open_arc_does_not_wrap_round():
    """Three quarters of a circle, 0 to 270 degrees: a point on the missing quarter's
    circle at 315 degrees is 2 R sin(22.5 deg) from both ends, not on the path."""
    phi = np.linspace(0.0, 1.5 * np.pi, 30001)
    px, py = R * np.cos(phi), R * np.sin(phi)
    x, y = R * math.cos(math.radians(315)), R * math.sin(math.radians(315))
    e = contour_error(np.array([x]), np.array([y]), px, py)
    assert abs(e[0]) == pytest.approx(2 * R * math.sin(math.pi / 8), rel=1e-12)
    # the same points of a closed circle: on it
    phi = np.linspace(0.0, 2 * np.pi, 40001)
    closed = contour_error(np.array([x]), np.array([y]), R * np.cos(phi), R * np.sin(phi))
    assert abs(closed[0]) < 1e-12


def test_distance_beyond_the_end_of_an_open_line_is_to_its_end():
    px, py = np.linspace(0.0, 1e-3, 101), np.zeros(101)
    e = contour_error(np.array([1.3e-3, -0.4e-3]), np.array([0.4e-3, 0.3e-3]), px, py)
    np.testing.assert_allclose(np.abs(e), [0.5e-3, 0.5e-3], rtol=1e-12)


def test_iso_figures_refuse_a_reference_that_is_no_circle():
    from orchestration.results.iso230 import circle_figures

    t = np.linspace(0, 1, 200)
    df = pd.DataFrame({"t": t, "q_ref.x": t * 1e-3, "q_ref.y": 0 * t, "v_ref.x": 1e-3 + 0 * t,
                       "v_ref.y": 0 * t, "q_true.x": t * 1e-3, "q_true.y": 0 * t})
    with pytest.raises(ValueError, match="ISO 230-4 figures are for a circle"):
        circle_figures(df, 1e-3)


def test_a_run_on_an_open_drawing_checks_and_measures_it(tmp_path):
    """An open L (3 mm then 2 mm) at 10 mm/s: the pre-run checks pass, the run starts and
    ends at rest at the two ends, the contour error is measured against the open path."""
    import ezdxf

    from orchestration.run import run
    from trajectory.cad import read_path
    from trajectory.exact import generate_path

    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    doc.modelspace().add_lwpolyline([(0, 0), (3, 0), (3, 2)])
    doc.saveas(tmp_path / "l.dxf")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = generate_path(read_path(tmp_path / "l.dxf", open_path=True), feed=0.01).table
    res = run(table, backend="direct")
    assert res.complete
    q = table.data[["q_ref.x", "q_ref.y"]].to_numpy()
    assert np.hypot(*(q[-1] - q[0])) == pytest.approx(math.hypot(3, 2) * 1e-3, rel=1e-12)
    assert table.metadata["path"]["closed"] is False
    assert 0 < res.metrics["max_abs_e_contour_um"] < 50
