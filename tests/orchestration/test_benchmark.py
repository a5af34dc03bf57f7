"""``contouring benchmark`` on a tiny test set (1 mm contours at 30 mm/s: ~1,000 steps).

The leaderboard's columns, units and statuses; a per-axis "tuned" file holding Table 1's
own gains gives the default row's numbers exactly (the same runs); the polar controller is
refused off circles as a status; a bad --gains-dir or a file for an unknown block is refused
in one line (exit 2); a benchmark cut short writes leaderboard.partial.csv and exits 130.
"""

from __future__ import annotations

import pandas as pd
import pytest
from click.testing import CliRunner

from components.catalogue import default_parameters, for_role
from orchestration import benchmark as bm
from orchestration.cli import main
from orchestration.tuning import gains as gains_file

TINY = ["benchmark", "--shapes", "circle,rounded-square", "--feeds-mm-s", "30", "--size-mm", "1",
        "--no-paper", "--quick", "--quiet"]


def _gains(path, block, values):
    g = gains_file.GainsFile(
        tune=gains_file.Tune(status="complete", block=block, objective="mean_abs_e_contour_um",
                             objective_value=1.0),
        gains=values,
        constraints={"current_noise": gains_file.Constraint(value=0.1, bound=0.2, unit="A",
                                                            satisfied=True, active=False)})
    return gains_file.write(g, path)


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    gdir = tmp / "gains"
    gdir.mkdir()
    table1 = default_parameters("AccelerationDOB")
    _gains(gdir / "none.toml", "none",
           {f"Controller.{g}.{a}": float(table1[f"{g}.{a}"]) for g in ("Kp", "Kv") for a in "xy"})
    result = CliRunner().invoke(main, [*TINY, "--gains-dir", str(gdir), "--out",
                                               str(tmp / "out")])
    assert result.exit_code == 0, result.output
    return tmp / "out", pd.read_csv(tmp / "out" / "leaderboard.csv")


@pytest.mark.integration
def test_columns_units_and_one_row_per_controller_gains_contour(board):
    out, df = board
    assert list(df.columns) == list(bm.COLUMNS)
    units = pd.read_csv(out / "leaderboard.units.csv")
    assert list(units["column"]) == list(bm.COLUMNS)
    assert dict(zip(units["column"], units["unit"], strict=True))["mean_abs_e_contour_um"] == "um"
    blocks = (*for_role("Contour"), "none")
    assert len(df) == len(blocks) * 2 * 2  # (default, tuned) x (circle, rounded square)
    assert set(df["controller"]) == set(blocks)
    assert (out / "report.md").exists() and (out / "img" / "benchmark_front.png").exists()


@pytest.mark.integration
def test_statuses(board):
    _, df = board
    polar = df[df["controller"] == "PolarContour"].set_index(["gains", "contour"])["status"]
    assert polar["default", "rounded-square"] == bm.NOT_A_CIRCLE
    assert polar["default", "circle"] == bm.COMPLETE
    tuned = df[df["gains"] == "tuned"]
    assert set(tuned.loc[tuned["controller"] != "none", "status"]) == {bm.NOT_TUNED}
    assert set(tuned.loc[tuned["controller"] == "none", "status"]) == {bm.COMPLETE}
    circle = df[(df["contour"] == "circle") & (df["status"] == bm.COMPLETE)]
    assert circle["F_um"].notna().all() and circle["G_um"].notna().all()
    assert df.loc[df["contour"] == "rounded-square", "F_um"].isna().all()


@pytest.mark.integration
def test_tuned_file_with_table_1s_gains_gives_the_default_rows(board):
    _, df = board
    none = df[df["controller"] == "none"].set_index(["contour", "gains"])
    for contour in ("circle", "rounded-square"):
        for col in ("mean_abs_e_contour_um", "max_abs_e_t_um", "current_noise_A", "steps"):
            assert none.loc[(contour, "tuned"), col] == none.loc[(contour, "default"), col]


@pytest.mark.integration
def test_a_bad_gains_dir_is_refused_in_one_line(tmp_path):
    result = CliRunner().invoke(main, [*TINY, "--gains-dir", str(tmp_path / "absent"),
                                               "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and "not a directory" in result.output


@pytest.mark.integration
def test_a_gains_file_for_an_unknown_block_is_refused_in_one_line(tmp_path):
    _gains(tmp_path / "x.toml", "NoSuchContour", {"Contour.k": 1.0})
    result = CliRunner().invoke(main, [*TINY, "--gains-dir", str(tmp_path),
                                               "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and "NoSuchContour" in result.output
    assert not (tmp_path / "o" / "leaderboard.csv").exists()


@pytest.mark.integration
def test_cut_short_keeps_what_is_done_as_partial(tmp_path, monkeypatch):
    calls = []
    real = bm.evaluate

    def second_interrupts(*args, **kwargs):
        calls.append(1)
        if len(calls) > 1:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(bm, "evaluate", second_interrupts)
    args = [a for a in TINY if a != "--quick"]
    args[args.index("--feeds-mm-s") + 1] = "30,60"  # two batches: one per feed
    result = CliRunner().invoke(main, [*args, "--gains-dir", str(tmp_path),
                                               "--out", str(tmp_path / "o")])
    assert result.exit_code == 130, result.output
    assert not (tmp_path / "o" / "leaderboard.csv").exists()
    df = pd.read_csv(tmp_path / "o" / "leaderboard.partial.csv")
    assert set(df["feed_mm_s"]) == {30.0}


def test_ranking_puts_a_block_on_part_of_the_set_apart():
    """Hand-made rows: A runs on a circle and a star (1 and 3 um: mean 2), B on the circle
    only (0.5 um); B's mean is over part of the set, so A ranks first and B apart, with
    its circle mean beside A's (1 um)."""
    import pandas as pd

    def row(ctrl, contour, e):
        r = dict.fromkeys(bm.COLUMNS, float("nan"))
        r.update(controller=ctrl, gains="tuned", contour=contour, feed_mm_s=15.0,
                 plant="nominal", set="held-out", status=bm.COMPLETE,
                 mean_abs_e_contour_um=e, max_abs_e_contour_um=2 * e)
        return r

    df = pd.DataFrame([row("A", "circle", 1.0), row("A", "star", 3.0), row("B", "circle", 0.5),
                       {**row("B", "star", float("nan")), "status": bm.NOT_A_CIRCLE}])
    r = bm.ranking(df)
    assert list(r["controller"]) == ["A", "B"]
    assert list(r["ranked"]) == ["all held-out rows", "apart (part of the set)"]
    assert list(r["held_out_mean_abs_e_contour_um"]) == [2.0, 0.5]
    assert list(r["held_out_circles_mean_abs_e_contour_um"]) == [1.0, 0.5]
