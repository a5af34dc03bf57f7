"""``contouring trajectory``: the user's edge (mm, mm/s), errors as messages, files."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from click.testing import CliRunner

from orchestration.cli import main
from trajectory import ReferenceTable


def run(*args):
    return CliRunner().invoke(main, ["trajectory", *map(str, args)])


def test_circle_command_prints_the_summary_and_writes_the_table(shapes_dir, tmp_path):
    out = tmp_path / "ref.csv"
    plot = tmp_path / "ref.png"
    result = run(shapes_dir / "circle.png", "--size-mm", 0.3, "--feed-mm-s", 15, "--out", out,
                 "--harmonics", 10, "--plot", plot)
    assert result.exit_code == 0, result.output
    for label in ("path length", "mm", "duration", "samples", "reconstruction", "px", "um",
                  "speed error"):
        assert label in result.output
    table = ReferenceTable.read_csv(out)
    assert table.path_length == pytest.approx(np.pi * 0.3e-3, rel=1e-3)
    assert table.metadata["parameters"]["feed"] == pytest.approx(0.015)
    assert plot.stat().st_size > 10_000


def test_um_per_px_tracking_cw_and_laps(shapes_dir, tmp_path):
    out = tmp_path / "free.csv"
    result = run(shapes_dir / "freeform.png", "--um-per-px", 2.0, "--feed-mm-s", 20,
                 "--method", "tracking", "--direction", "cw", "--laps", 2, "--out", out)
    assert result.exit_code == 0, result.output
    meta = ReferenceTable.read_csv(out).metadata
    assert meta["parameters"]["pixel_size"] == pytest.approx(2e-6)
    assert meta["acquisition"]["method"] == "tracking"
    assert meta["spline"]["laps"] == 2


@pytest.mark.parametrize(("args", "message"), [
    (["--size-mm", 0.3, "--feed-mm-s", 0], "positive"),
    (["--size-mm", -1], "positive"),
    (["--size-mm", 0.3, "--um-per-px", 1.0], "exactly one"),
    ([], "exactly one"),
    (["--size-mm", 0.3, "--sample-time-s", 0], "positive"),
    (["--size-mm", 0.3, "--harmonics", 0], "harmonics"),
    (["--size-mm", 0.3, "--laps", 0], "laps"),
])
def test_bad_options_are_messages_and_write_nothing(shapes_dir, tmp_path, args, message):
    result = run(shapes_dir / "circle.png", "--out", tmp_path / "ref.csv", *args)
    assert result.exit_code != 0
    assert message in result.output
    assert "Traceback" not in result.output
    assert list(tmp_path.iterdir()) == []


def test_bad_images_are_messages_and_write_nothing(tmp_path, draw):
    out_dir = tmp_path / "out"
    cases = {}
    garbage = tmp_path / "garbage.png"
    garbage.write_bytes(b"\x89PNG but not really")
    cases[garbage] = "cannot be decoded"
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.full((50, 50), 255, np.uint8))
    cases[blank] = "no shape"
    border = tmp_path / "border.png"
    cv2.imwrite(str(border), draw.coverage_disk((80, 80), (10.0, 40.0), 30.0))
    cases[border] = "touches the image border"
    tiny = tmp_path / "tiny.png"
    cv2.imwrite(str(tiny), draw.coverage_disk((20, 20), (10.0, 10.0), 3.0))
    cases[tiny] = "too few for 30 harmonics"
    cases[tmp_path / "missing.png"] = "does not exist"
    for image, message in cases.items():
        result = run(image, "--size-mm", 1, "--out", out_dir / "ref.csv")
        assert result.exit_code == 1, (image, result.output)
        assert message in result.output, (image, result.output)
        assert "Traceback" not in result.output
        assert not out_dir.exists()


def test_several_shapes_say_which_one_is_used(tmp_path, draw):
    image = np.minimum(draw.coverage_disk((120, 220), (60.0, 60.0), 40.0),
                       draw.coverage_disk((120, 220), (170.0, 60.0), 20.0))
    path = tmp_path / "two.png"
    cv2.imwrite(str(path), image)
    result = run(path, "--size-mm", 1, "--harmonics", 10, "--out", tmp_path / "ref.csv")
    assert result.exit_code == 0, result.output
    assert "holds 2 shapes; the largest" in result.output
