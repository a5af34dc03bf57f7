"""Corner and reversal metrics on constructed records with known peaks
(orchestration/results/corners.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from orchestration.results.corners import CORNER_AFTER, corner_table, worst, worst_lines

H = 1e-4
V = 0.01  # 10 mm/s


def _record(turn_back: bool = False) -> pd.DataFrame:
    """1 mm along +x at 10 mm/s (0.1 s), 10 ms at rest at (1, 0) mm, then 1 mm along +y
    (or back along -x); e_contour is 3 um 10 ms after the corner, 5 um 95 ms after it
    (outside its window) and 0 elsewhere."""
    n = 1000
    leg = np.arange(n + 1) * V * H
    rest = 100
    t = np.arange(2 * (n + 1) + rest) * H
    x = np.r_[leg, np.full(rest, 1e-3), 1e-3 - leg if turn_back else np.full(n + 1, 1e-3)]
    y = np.r_[np.zeros(n + 1 + rest), np.zeros(n + 1) if turn_back else leg]
    vx = np.r_[np.full(n + 1, V), np.zeros(rest), np.full(n + 1, -V if turn_back else 0.0)]
    vy = np.r_[np.zeros(n + 1 + rest), np.zeros(n + 1) if turn_back else np.full(n + 1, V)]
    vx[[0, n]] = 0.0  # at rest at the start and at the corner
    e = np.zeros(len(t))
    k_corner = n + 1 + rest // 2
    e[k_corner + 100] = 3e-6   # 10 ms after the rest's middle: in the window
    e[len(t) - 50] = 5e-6  # 95 ms after leaving the corner: outside its window
    return pd.DataFrame({"t": t, "q_ref.x": x, "q_ref.y": y, "v_ref.x": vx, "v_ref.y": vy,
                         "e_contour": e})


def test_a_right_angle_corner_and_its_peak():
    table = corner_table(_record())
    corners = table[table["kind"] == "corner"]
    assert len(corners) == 1
    row = corners.iloc[0]
    assert (row.x_mm, row.y_mm) == pytest.approx((1.0, 0.0), abs=1e-12)
    assert row.turn_deg == pytest.approx(90.0, abs=1e-9)
    assert row.peak_e_contour_um == pytest.approx(3.0, rel=1e-12)
    assert row.window_end_s - row.window_start_s > CORNER_AFTER
    assert "5 ms before" in table.attrs["window"]
    assert (table["kind"] != "corner").sum() == 0  # no axis changes sign: no reversal


def test_a_reversal_is_both_a_corner_and_an_axis_reversal():
    table = corner_table(_record(turn_back=True))
    assert sorted(table["kind"]) == ["corner", "reversal x"]
    assert abs(table.loc[table["kind"] == "corner", "turn_deg"].iloc[0]) == pytest.approx(180.0)
    assert list(table["peak_e_contour_um"]) == pytest.approx([3.0, 3.0], rel=1e-12)


def test_the_worst_three_are_the_largest_peaks():
    df = _record(turn_back=True)
    top = worst(df, n=3)  # the reversal is within the corner's turn: one place
    assert list(top["kind"]) == ["corner + reversal x"]
    assert list(top["peak_e_contour_um"]) == pytest.approx([3.0])
    lines = worst_lines(df)
    assert lines[0].startswith("worst corners and reversals") and "(1.0000, 0.0000) mm" in lines[1]


def test_the_plot_is_written(tmp_path):
    from orchestration.results.corners import plot_corners

    out = plot_corners(_record(), tmp_path / "corners.png")
    assert out.stat().st_size > 1000


@pytest.mark.integration
def test_run_prints_the_worst_corners_with_their_positions(tmp_path):
    from click.testing import CliRunner

    from orchestration.cli import main
    from trajectory.exact import generate_path
    from trajectory.path import Line, Path

    square = Path((Line((0, 0), (2e-3, 0)), Line((2e-3, 0), (2e-3, 2e-3)),
                   Line((2e-3, 2e-3), (0, 2e-3)), Line((0, 2e-3), (0, 0))), source="square")
    ref = tmp_path / "square.csv"
    generate_path(square, feed=0.02, feed_profile="limited", axis_accel=(21.5, 7.17),
                  axis_jerk=(21500.0, 7170.0)).table.to_csv(ref)
    plot = tmp_path / "corners.png"
    result = CliRunner().invoke(main, ["run", "--reference", str(ref), "--backend", "direct",
                                       "--quiet", "--corner-plot", str(plot)])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("worst corners"))
    worst3 = lines[k + 1:k + 4]
    assert len(worst3) == 3 and all(" um" in line for line in worst3)
    # the square centred: its corners at (+-1, +-1) mm, each stopped at (turn +90 deg)
    corners = [line for line in worst3 if line.strip().startswith("corner")]
    assert corners and all("turn +90 deg" in line for line in corners)
    assert all(any(f"({x:.4f}, {y:.4f}) mm" in line for x in (1, -1) for y in (1, -1))
               for line in corners)
    assert plot.stat().st_size > 1000
