"""CAD completeness (issue 30): DXF CIRCLE, ELLIPSE, POLYLINE; several contours taken alike
in SVG and DXF; one gap tolerance; z; circle metadata; a BOM; a cut DXF; open drawings."""

import math
import warnings

import ezdxf
import numpy as np
import pytest
from scipy.special import ellipe

from trajectory.cad import GAP_TOLERANCE, read_path
from trajectory.errors import ShapeError, TrajectoryParameterError, TrajectoryWarning
from trajectory.exact import generate_path

MM = 1e-3


def dxf(tmp_path, draw, name="d.dxf"):
    doc = ezdxf.new()
    doc.header["$INSUNITS"] = 4
    draw(doc.modelspace())
    doc.saveas(tmp_path / name)
    return tmp_path / name


def test_dxf_circle_is_one_exact_arc_with_its_circle_metadata(tmp_path):
    path = read_path(dxf(tmp_path, lambda m: m.add_circle((3, 4), 2.5)))
    assert path.length == pytest.approx(2 * math.pi * 2.5 * MM, rel=1e-15)
    table = generate_path(path, feed=0.01).table
    assert table.metadata["circle"]["radius_m"] == pytest.approx(2.5 * MM)
    np.testing.assert_allclose(table.metadata["circle"]["centre_m"], [0, 0], atol=1e-15)  # centred


def test_dxf_ellipse_has_the_complete_elliptic_integral_length(tmp_path):
    # a = 5, b = 3 mm, major axis along (1, 1): the perimeter 4 a E(1 - b^2/a^2)
    a, b = 5.0, 3.0
    major = (a / math.sqrt(2), a / math.sqrt(2), 0)
    path = read_path(dxf(tmp_path, lambda m: m.add_ellipse((1, 2), major, b / a)))
    assert path.length == pytest.approx(4 * a * ellipe(1 - b**2 / a**2) * MM, rel=1e-13)
    r = path.evaluate(np.array([0.0]))[0][0]
    np.testing.assert_allclose(r, np.array([1 + major[0], 2 + major[1]]) * MM, atol=1e-15)


def test_dxf_2d_polyline_with_bulges(tmp_path):
    bulge = math.tan(math.pi / 8)  # quarter circles of radius 1 on a 4 mm square
    pts = [(2, -1, 0), (2, 1, bulge), (1, 2, 0), (-1, 2, bulge), (-2, 1, 0), (-2, -1, bulge),
           (-1, -2, 0), (1, -2, bulge)]
    path = read_path(dxf(tmp_path, lambda m: m.add_polyline2d(pts, format="xyb", close=True)))
    assert [type(s).__name__ for s in path.segments] == ["Line", "Arc"] * 4
    assert path.length == pytest.approx((4 * 2 + 2 * math.pi * 1) * MM, rel=1e-14)


def test_3d_polyline_not_planar_is_refused_and_constant_z_is_noted(tmp_path):
    square = [(0, 0, 1), (4, 0, 1), (4, 4, 1), (0, 4, 1)]
    file = dxf(tmp_path, lambda m: m.add_polyline3d(square, close=True))
    with pytest.warns(TrajectoryWarning, match=r"at z = 1 mm; taken in the XY plane"):
        assert read_path(file).length == pytest.approx(16 * MM)
    tilted = [(0, 0, 0), (4, 0, 0), (4, 4, 2), (0, 4, 2)]
    with pytest.raises(ShapeError, match=r"not planar: z from 0 to 2 mm"):
        read_path(dxf(tmp_path, lambda m: m.add_polyline3d(tilted, close=True), "t.dxf"))


def test_an_arc_in_another_plane_is_refused(tmp_path):
    file = dxf(tmp_path, lambda m: m.add_circle((0, 0), 1, dxfattribs={"extrusion": (0, 0, -1)}))
    with pytest.raises(ShapeError, match=r"CIRCLE #\w+ lies in a plane with extrusion"):
        read_path(file)


def test_two_closed_contours_the_longer_is_taken_alike_in_svg_and_dxf(tmp_path):
    """The issue's case: 8 mm and 40 mm squares; DXF took the first silently."""
    small = [(0, 0), (2, 0), (2, 2), (0, 2)]
    large = [(0, 0), (10, 0), (10, 10), (0, 10)]

    def draw(m):
        m.add_lwpolyline(small, close=True)
        m.add_lwpolyline(large, close=True)

    svg = tmp_path / "two.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="20mm" height="20mm" '
                   'viewBox="0 0 20 20"><path d="M 0 0 H 2 V 2 H 0 Z"/>'
                   '<path d="M 0 0 H 10 V 10 H 0 Z"/></svg>')
    for file, names in ((dxf(tmp_path, draw), r"LWPOLYLINE #\w+ \(40 mm\).*LWPOLYLINE #\w+ \(8 mm\)"),
                        (svg, r"path 2 of 2 \(40 mm\).*path 1 of 2 \(8 mm\)")):
        with pytest.warns(TrajectoryWarning, match=r"2 closed contours; the longest, " + names):
            assert read_path(file).length == pytest.approx(40 * MM)


@pytest.mark.parametrize("gap_um, closed", [(0.05, True), (0.5, False)])
def test_one_gap_tolerance_for_svg_and_dxf(tmp_path, gap_um, closed):
    g = gap_um * 1e-3  # mm
    assert GAP_TOLERANCE == 1e-7

    def draw(m):  # a LINE chain whose last line stops short of the start
        m.add_line((0, 0), (4, 0))
        m.add_line((4, 0), (4, 4))
        m.add_line((4, 4), (0, 4))
        m.add_line((0, 4), (0, g))

    svg = tmp_path / "gap.svg"
    svg.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm" '
                   f'viewBox="0 0 10 10"><path d="M 0 0 L 4 0 L 4 4 L 0 4 L 0 {g!r}"/></svg>')
    for file in (dxf(tmp_path, draw), svg):
        if closed:
            assert read_path(file).closed
        else:
            with pytest.raises(ShapeError, match=r"is open: .*gap tolerance 0.1 um"):
                read_path(file)


def test_svg_circle_gets_the_circle_metadata(tmp_path):
    file = tmp_path / "c.svg"
    file.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="20mm" height="20mm" '
                    'viewBox="0 0 20 20"><circle cx="7" cy="9" r="4"/></svg>')
    table = generate_path(read_path(file), feed=0.01).table
    assert table.metadata["circle"]["radius_m"] == pytest.approx(4 * MM, rel=1e-15)


def test_points_csv_with_a_byte_order_mark(tmp_path):
    file = tmp_path / "bom.csv"
    file.write_bytes("\ufeffx [mm],y [mm]\n0,0\n4,0\n4,4\n0,4\n".encode())
    assert read_path(file).closed


def test_a_cut_dxf_is_one_line(tmp_path):
    whole = dxf(tmp_path, lambda m: m.add_circle((0, 0), 1)).read_text()
    cut = tmp_path / "cut.dxf"
    cut.write_text(whole[: len(whole) // 2])
    with pytest.raises(ShapeError) as info:
        read_path(cut)
    assert str(info.value).startswith(f"{cut}: cannot read the DXF") and "\n" not in str(info.value)


def test_open_drawings_run_once_at_rest_at_both_ends(tmp_path):
    file = dxf(tmp_path, lambda m: m.add_lwpolyline([(0, 0), (6, 0), (6, 3)]))
    with pytest.raises(ShapeError, match=r"is open: it ends at \(6, 3\) mm, 6.708 mm from its "
                                         r"start \(0, 0\) mm.*open_path"):
        read_path(file)
    path = read_path(file, open_path=True)
    assert not path.closed and path.length == pytest.approx(9 * MM)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", TrajectoryWarning)
        table = generate_path(path, feed=0.01).table
    d = table.data
    start, end = d[["q_ref.x", "q_ref.y"]].to_numpy()[[0, -1]]
    assert np.hypot(*(end - start)) == pytest.approx(math.hypot(6, 3) * MM, rel=1e-12)
    assert d[["v_ref.x", "v_ref.y"]].to_numpy()[[0, -1]].tolist() == [[0, 0], [0, 0]]
    assert table.path_length == pytest.approx(9 * MM, rel=1e-12)
    with pytest.raises(TrajectoryParameterError, match="laps must be 1"):
        generate_path(path, feed=0.01, laps=2)


def test_open_svg_that_would_cross_only_if_closed(tmp_path):
    """A Z of lines: open it is simple; its closing segment would cross it."""
    file = tmp_path / "z.svg"
    file.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm" '
                    'viewBox="0 0 10 10"><path d="M 0 0 L 4 0 L 0 4 L 4 4"/></svg>')
    assert read_path(file, open_path=True).length == pytest.approx((8 + 4 * math.sqrt(2)) * MM)
