"""``contouring trajectory`` and the reference table on bad input: one-line refusals naming
the image, the file or the flag; limits estimated before allocating (issue 11).  The
refusal contract is ``refused`` in tests/conftest.py."""

from __future__ import annotations

import json
import time

import cv2
import numpy as np
import pandas as pd
import pytest

from trajectory import ReferenceTable
from trajectory.acquisition import MIN_COMPACTNESS, acquire_boundary
from trajectory.errors import ShapeError, TableError
from trajectory.pipeline import MAX_SAMPLES
from trajectory.table import COLUMNS, check_time, sidecar_path


def traj(image, out, *extra):
    return ["trajectory", image, "--size-mm", 0.3, "--out", out, *extra]


def white(size=256):
    return np.full((size, size), 255, np.uint8)


@pytest.mark.parametrize(("content", "said"), [
    (b"", "is empty"),
    (b"not a picture\n", "cannot be decoded"),
    (b"\x89PNG\r\n\x1a\n" + b"\0" * 40, "cannot be decoded"),  # a PNG cut after its signature
])
def test_an_unreadable_image_is_refused_naming_it(refused, tmp_path, content, said):
    image, out = tmp_path / "shape.png", tmp_path / "ref.csv"
    image.write_bytes(content)
    refused(traj(image, out), code=1, names=[str(image), said], absent=[out, sidecar_path(out)])


@pytest.mark.parametrize("drawing", ["arc", "line"])
def test_an_open_stroke_is_refused_naming_the_image(refused, tmp_path, drawing):
    # a 270 degree arc of radius 80 px and a 220 px line, both 4 px wide: pi w / L = 0.03
    # and 0.06, below MIN_COMPACTNESS (a disk has 1)
    img = white()
    if drawing == "arc":
        cv2.ellipse(img, (128, 128), (80, 80), 0, 0, 270, 0, 4)
    else:
        cv2.line(img, (40, 60), (210, 200), 0, 4)
    image, out = tmp_path / f"{drawing}.png", tmp_path / "ref.csv"
    cv2.imwrite(str(image), img)
    refused(traj(image, out), code=1, names=[str(image), "open line or arc", "closed outline"],
            absent=[out])


def test_a_closed_outline_drawn_with_a_pen_is_accepted(tmp_path):
    img = white()
    cv2.circle(img, (128, 128), 80, 0, 3)  # a ring: its outer edge is a closed curve
    boundary = acquire_boundary(img)
    perimeter = np.sum(np.hypot(*(np.roll(boundary.points, -1, axis=0) - boundary.points).T))
    # the outer edge of the ring is a circle of radius ~81.5 px: quotient near 1
    assert 4 * np.pi * boundary.area_px / perimeter**2 > 0.95 > MIN_COMPACTNESS


def test_a_shape_only_in_the_alpha_channel_is_found(tmp_path):
    rgba = np.zeros((256, 256, 4), np.uint8)  # black everywhere, the disk only in alpha
    cv2.circle(rgba, (128, 128), 60, (0, 0, 0, 255), -1)
    cv2.imwrite(str(tmp_path / "alpha.png"), rgba)
    opaque = white()
    cv2.circle(opaque, (128, 128), 60, 0, -1)  # the same disk, black on white
    cv2.imwrite(str(tmp_path / "opaque.png"), opaque)
    a = acquire_boundary(tmp_path / "alpha.png")
    b = acquire_boundary(tmp_path / "opaque.png")
    np.testing.assert_array_equal(a.points, b.points)
    assert a.area_px == pytest.approx(np.pi * 60**2, rel=0.01)  # a disk of radius 60 px


def test_a_blur_that_erases_the_shape_is_named_not_called_uniform(refused, shapes_dir, tmp_path):
    out = tmp_path / "ref.csv"
    result = refused(traj(shapes_dir / "circle.png", out, "--blur-px", 1000), code=1,
                     names=["--blur-px 1000", "circle.png"], absent=[out])
    assert "uniform" not in result.stderr
    img = np.full((64, 64), 128, np.uint8)
    with pytest.raises(ShapeError, match="uniform"):  # a uniform image still says so
        acquire_boundary(img)


@pytest.mark.parametrize(("extra", "samples"), [
    # the 0.3 mm circle is 0.9425 mm round: at 1e-9 mm/s 9.4e8 s, 9.4e12 samples
    (["--feed-mm-s", "1e-9"], "9.42e+12"),
    # a 1 km circle at 15 mm/s: pi * 1e6 mm / 15 mm/s = 2.09e5 s, 2.09e9 samples
    (["--size-mm", "1e6"], "2.09e+09"),
])
def test_a_reference_past_the_sample_limit_is_refused_before_allocating(refused, shapes_dir,
                                                                        tmp_path, extra, samples):
    out = tmp_path / "ref.csv"
    args = traj(shapes_dir / "circle.png", out)
    args[args.index("--size-mm"):args.index("--size-mm") + 2] = []
    start = time.perf_counter()
    refused([*args, "--size-mm", 0.3, *extra] if extra[0] != "--size-mm" else [*args, *extra],
            code=1, names=[samples, f"{MAX_SAMPLES:,}", "--feed-mm-s", "--size-mm"], absent=[out])
    assert time.perf_counter() - start < 30  # refused from the estimate, not after the work


@pytest.mark.parametrize(("flag", "value", "said"), [
    ("--laps", 0, "integer >= 1"),
    ("--blur-px", -1, "positive number"),
    ("--max-accel", 0, "positive number"),
    ("--max-jerk", -5, "positive number"),
    ("--harmonics", 0, "integer >= 1"),
    ("--threshold", 300, "0..255"),
])
def test_errors_name_the_flag_not_the_field_and_exit_2(refused, shapes_dir, tmp_path, flag,
                                                       value, said):
    out = tmp_path / "ref.csv"
    result = refused(traj(shapes_dir / "circle.png", out, flag, value), code=2,
                     names=[flag, said], absent=[out])
    for field in ("laps", "blur_sigma_px", "max_accel", "max_jerk", "harmonics "):
        if field.strip("_ ").replace("_", "-") not in flag:
            assert field not in result.stderr


@pytest.fixture
def table():
    n = 50
    t = np.arange(n) * 1e-4
    data = pd.DataFrame({c: np.zeros(n) for c in COLUMNS})
    data["t"] = t
    data["q_ref.x"] = 1e-4 * np.cos(t * 100)
    return ReferenceTable(data, {"source": "test"})


def test_a_table_cut_at_a_line_boundary_is_refused_by_its_sample_count(refused, table, tmp_path):
    path = table.to_csv(tmp_path / "ref.csv")
    assert json.loads(sidecar_path(path).read_text())["n_samples"] == 50
    lines = path.read_text().splitlines(keepends=True)
    path.write_text("".join(lines[:26]))  # header + 25 rows: a whole CSV, half the table
    with pytest.raises(TableError, match=r"holds 25 samples but its sidecar says 50"):
        ReferenceTable.read_csv(path)
    out = tmp_path / "run.csv"
    refused(["run", "--reference", path, "--backend", "direct", "--out", out], code=1,
            names=[str(path), "25 samples", "50"], absent=[out])


def test_table_errors_name_the_file_and_the_check(table, tmp_path, spoil):
    path = table.to_csv(tmp_path / "ref.csv")
    spoil(path, 8, 2, "inf")  # line 8 is sample 7 (line 0 is the header)
    with pytest.raises(TableError, match=r"ref.csv'.*sample 7\): column q_ref.x holds inf"):
        ReferenceTable.read_csv(path)
    path.write_text("")
    with pytest.raises(TableError, match=r"ref.csv.*not a numeric CSV"):
        ReferenceTable.read_csv(path)


def test_the_time_check_is_exact_for_long_tables():
    # 6e6 samples (600 s at 10 kHz): successive differences of t scatter by ~2 ulp(600 s) =
    # 2.3e-13 s, more than 1e-9 of a step (1e-13 s), so a check on them refused a long
    # table made right; t_k against k Ts does not
    t = np.arange(6_000_000) * 1e-4
    assert np.ptp(np.diff(t)) > 1e-9 * 1e-4
    assert check_time(t) is None  # kept as it is
    t[1_234_567] += 1e-4 * 1e-7  # within the 1e-6 Ts of accumulated rounding: replaced by k Ts
    assert np.array_equal(check_time(t), np.arange(6_000_000) * 1e-4)
    t[1_234_567] += 1e-4 * 1e-5  # ten times the tolerance: refused, naming the sample
    with pytest.raises(TableError, match="sample 1234567"):
        check_time(t)
    with pytest.raises(TableError, match="start at 0"):
        check_time(np.arange(1, 5) * 1e-4)


def test_reference_csvs_are_mode_0644(table, tmp_path):
    path = table.to_csv(tmp_path / "ref.csv")
    assert path.stat().st_mode & 0o777 == 0o644
    assert sidecar_path(path).stat().st_mode & 0o777 == 0o644


def test_reference_csvs_carry_units_in_their_header_and_old_ones_still_read(table, tmp_path):
    path = table.to_csv(tmp_path / "ref.csv")
    assert path.read_text().splitlines()[0] == (
        "t [s],s [m],q_ref.x [m],q_ref.y [m],v_ref.x [m/s],v_ref.y [m/s],"
        "a_ref.x [m/s2],a_ref.y [m/s2]")
    assert ReferenceTable.read_csv(path).equals(table)
    lines = path.read_text().splitlines()
    path.write_text("\n".join([",".join(COLUMNS), *lines[1:]]) + "\n")  # the old bare header
    assert ReferenceTable.read_csv(path).equals(table)
    path.write_text("\n".join([lines[0].replace("q_ref.x [m]", "q_ref.x [mm]"), *lines[1:]]))
    with pytest.raises(TableError, match=r"q_ref.x is in mm, expected m"):
        ReferenceTable.read_csv(path)


def test_a_full_disk_while_writing_the_table_is_one_line_and_leaves_nothing(refused, shapes_dir,
                                                                          tmp_path, disk_fault):
    disk_fault("full disk")
    out = tmp_path / "ref.csv"
    refused(traj(shapes_dir / "circle.png", out), code=1,
            names=[f"cannot write {out}", "No space left on device"], absent=[out, sidecar_path(out)])
    assert list(tmp_path.iterdir()) == []


def test_a_plot_name_matplotlib_cannot_write_is_refused_before_the_work(refused, shapes_dir,
                                                                       tmp_path):
    out, plot = tmp_path / "ref.csv", tmp_path / "ref.txt"
    refused(traj(shapes_dir / "circle.png", out, "--plot", plot), code=2, names=["--plot", ".txt"],
            absent=[out, plot])
