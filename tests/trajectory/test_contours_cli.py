"""``contouring trajectory`` with --standard and drawings, ``shapes`` and ``circle-test``."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from orchestration.cli import main
from trajectory import ReferenceTable


def invoke(*args):
    return CliRunner().invoke(main, [*map(str, args)])


@pytest.mark.parametrize("kind", ["standard", "svg", "dxf", "csv"])
def test_each_input_kind_writes_a_table(tmp_path, square_drawings, kind):
    out = tmp_path / "ref.csv"
    source = (["--standard", "rounded-square:side=2,corner=0.5"] if kind == "standard"
              else [square_drawings[kind]])
    result = invoke("trajectory", *source, "--size-mm", 4, "--feed-mm-s", 10, "--out", out)
    assert result.exit_code == 0, result.output
    table = ReferenceTable.read_csv(out)
    q = table.data[["q_ref.x", "q_ref.y"]].to_numpy()
    # --size-mm 4 doubles the 2 mm square: the path is 2 * (4 * 1 + 2 pi 0.5) mm long
    # (the CSV's spline through points 1 um apart: to 1e-9 m in 7 mm before scaling)
    rel = 2e-7 if kind == "csv" else 1e-12
    assert table.path_length == pytest.approx(2 * (4e-3 + math.pi * 1e-3), rel=rel)
    assert np.ptp(q, axis=0) == pytest.approx([4e-3, 4e-3], rel=1e-6)


def test_drawing_units_when_no_size(tmp_path, square_drawings):
    out = tmp_path / "ref.csv"
    result = invoke("trajectory", square_drawings["dxf"], "--out", out)
    assert result.exit_code == 0, result.output
    assert ReferenceTable.read_csv(out).path_length == pytest.approx(4e-3 + math.pi * 1e-3,
                                                                     rel=1e-12)


def test_limited_feed_from_the_command_line(tmp_path):
    out = tmp_path / "ref.csv"
    result = invoke("trajectory", "--standard", "star", "--feed-mm-s", 30, "--feed-profile",
                    "limited", "--axis-accel", "2,1", "--axis-jerk", "2000,1000", "--out", out)
    assert result.exit_code == 0, result.output
    d = ReferenceTable.read_csv(out).data
    assert np.abs(d["a_ref.x"]).max() <= 2 * (1 + 1e-9)
    assert np.abs(d["a_ref.y"]).max() <= 1 * (1 + 1e-9)


def write_open_svg(tmp_path):
    file = tmp_path / "open.svg"
    file.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm" '
                    'viewBox="0 0 10 10"><path d="M 0 0 L 5 0 L 5 5"/></svg>')
    return [file]


def write_bow_csv(tmp_path):
    file = tmp_path / "bow.csv"
    file.write_text("x [mm],y [mm]\n0,0\n4,4\n4,0\n0,4\n")
    return [file]


@pytest.mark.parametrize(("make", "words"), [
    (lambda p: ["--standard", "hexagon"], ["--standard", "unknown shape 'hexagon'"]),
    (lambda p: ["--standard", "star:spikes=3"], ["--standard", "no parameter 'spikes'"]),
    (write_open_svg, ["open.svg", "open", "mm"]),
    (write_bow_csv, ["bow.csv", "crosses itself at (2, 2) mm"]),
    (lambda p: ["--standard", "circle:direction=cw", "--direction", "ccw"], ["--direction"]),
    (lambda p: ["--standard", "circle", "--harmonics", 3], ["--harmonics", "images only"]),
])
def test_bad_input_is_one_line_exit_2_and_no_file(tmp_path, make, words):
    args = make(tmp_path)
    out = tmp_path / "out" / "ref.csv"
    result = invoke("trajectory", *args, "--out", out)
    assert result.exit_code == 2, result.output
    error = [line for line in result.output.splitlines() if line.startswith("Error")]
    assert len(error) == 1
    for word in words:
        assert word in error[0]
    assert "Traceback" not in result.output
    assert not out.parent.exists()


def test_shapes_lists_every_shape_with_units():
    result = invoke("shapes")
    assert result.exit_code == 0
    for word in ("circle", "rounded-square", "diamond", "star", "figure-eight", "ellipse",
                 "radius", "= 5.0 mm", "points", "deg"):
        assert word in result.output


def test_circle_test_writes_both_runs_the_plot_and_the_figures(tmp_path):
    out = tmp_path / "ct"
    result = invoke("circle-test", "--size-mm", 2, "--feed-mm-s", 30, "--laps", 2,
                    "--no-contour", "--out", out)
    assert result.exit_code == 0, result.output
    figures = json.loads((out / "circle_test.json").read_text())
    assert set(figures["G_um"]) == {"cw", "ccw"} and set(figures["F_um"]) == {"cw", "ccw"}
    # G(b) is the band of both together: at least each direction's own band
    assert figures["Gb_um"] >= max(figures["G_um"].values()) - 1e-9
    for name in ("ccw.csv", "cw.csv", "polar.png", "error_map_ccw.png"):
        assert (out / name).stat().st_size > 0


def signed_area(table: ReferenceTable) -> float:
    x, y = table.data["q_ref.x"].to_numpy(), table.data["q_ref.y"].to_numpy()
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@pytest.mark.parametrize(("args", "sense"), [
    (["--standard", "rounded-square"], 1), (["--standard", "rounded-square", "--direction", "cw"], -1),
    (["--standard", "circle:direction=cw"], -1), (["--standard", "circle:direction=cw",
                                                   "--direction", "cw"], -1),
])
def test_direction_sets_the_sense_of_travel(tmp_path, args, sense):
    out = tmp_path / "ref.csv"
    result = invoke("trajectory", *args, "--feed-mm-s", 30, "--out", out)
    assert result.exit_code == 0, result.output
    area = signed_area(ReferenceTable.read_csv(out))
    # the rounded square's area: side^2 - (4 - pi) corner^2 (10 mm, 0.5 mm); the circle's pi R^2
    expected = 100e-6 - (4 - math.pi) * 0.25e-6 if "rounded-square" in args[1] else math.pi * 25e-6
    assert area == pytest.approx(sense * expected, rel=1e-6)


def test_limited_feed_over_two_laps_covers_both(tmp_path):
    out = tmp_path / "ref.csv"
    result = invoke("trajectory", "--standard", "star", "--laps", 2, "--feed-mm-s", 15,
                    "--feed-profile", "limited", "--out", out)
    assert result.exit_code == 0, result.output
    table = ReferenceTable.read_csv(out)
    one_lap = ReferenceTable.read_csv(out).metadata["path"]["length_m"]
    assert table.path_length == pytest.approx(2 * one_lap, rel=1e-12)
    d = table.data
    assert np.abs(d["a_ref.y"]).max() <= 7.17 and np.abs(d["a_ref.x"]).max() <= 21.5


def test_limited_feed_is_refused_for_an_image(tmp_path, shapes_dir):
    result = invoke("trajectory", shapes_dir / "circle.png", "--size-mm", 1, "--feed-profile",
                    "limited", "--out", tmp_path / "ref.csv")
    assert result.exit_code == 2 and "--feed-profile" in result.output
    assert list(tmp_path.iterdir()) == []
