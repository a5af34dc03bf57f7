"""``contouring benchmark --learn``: the learning rows beside an unchanged leaderboard."""

from __future__ import annotations

import csv
import math

import pandas as pd
import pytest
from click.testing import CliRunner

from orchestration.benchmark import cases as bench_cases
from orchestration.benchmark import learning as bl
from orchestration.benchmark.evaluation import TUNED, Entry
from orchestration.cli import main
from tests.conftest import table1_gains_dir

TINY = ["benchmark", "--shapes", "circle", "--feeds-mm-s", "30", "--size-mm", "1",
        "--no-paper", "--quick", "--quiet"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("learnbench")
    gdir = table1_gains_dir(tmp)
    plain = CliRunner().invoke(main, [*TINY, "--gains-dir", str(gdir), "--out", str(tmp / "a")])
    assert plain.exit_code == 0, plain.output
    learn = CliRunner().invoke(main, [*TINY, "--gains-dir", str(gdir), "--out", str(tmp / "b"),
                                      "--learn", "IterativeLearning", "--learn-trials", "2"])
    assert learn.exit_code == 0, learn.output
    return tmp / "a", tmp / "b"


@pytest.mark.integration
def test_the_leaderboard_is_bit_for_bit_the_same_with_learn(runs):
    """Every cell's text the same, but the measured wall time per step (step_cost_us)."""
    a, b = runs

    def cells(path):
        with path.open(newline="") as f:
            rows = list(csv.reader(f))
        cost = rows[0].index("step_cost_us")
        return [[c for i, c in enumerate(r) if i != cost] for r in rows]

    assert cells(a / "leaderboard.csv") == cells(b / "leaderboard.csv")
    assert (a / "leaderboard.units.csv").read_bytes() == (b / "leaderboard.units.csv").read_bytes()
    assert not (a / bl.LEARNING).exists()


@pytest.mark.integration
def test_the_learning_rows(runs):
    _, b = runs
    df = pd.read_csv(b / bl.LEARNING)
    board = pd.read_csv(b / "leaderboard.csv")
    # one tuned entry (the per-axis loop, none.toml) x one case on the calibrated stage
    assert list(df[["learn", "controller", "contour", "plant", "status"]].itertuples(
        index=False, name=None)) == [("IterativeLearning", "none", "circle", "calibrated",
                                      "complete")]
    row = df.iloc[0]
    assert row["after_1_um"] < 0.5 * row["e_plain_um"]  # gamma_1 = 1 on T(1) = I
    assert row["last_um"] == row["after_1_um"] or row["last_um"] < row["after_1_um"] + bl.DELTA
    assert math.isnan(row["after_5_um"]) and math.isnan(row["after_20_um"])  # 2 trials only
    tuned = board[(board["controller"] == "none") & (board["gains"] == "tuned")].iloc[0]
    assert row["e_plain_um"] == pytest.approx(tuned["mean_abs_e_contour_um"], rel=1e-6)
    assert row["best_feedback_um"] == tuned["mean_abs_e_contour_um"]
    assert row["below_best_feedback"] == pytest.approx(row["best_feedback_um"] / row["last_um"])
    assert row["current_noise_row_bound_A"] == tuned["current_noise_row_bound_A"]
    assert (b / bl.LEARNING_REPORT).is_file() and (b / bl.LEARNING_UNITS).is_file()


def test_unknown_or_repetitive_learn_refused_by_name(tmp_path):
    res = CliRunner().invoke(main, [*TINY, "--out", str(tmp_path / "o"), "--learn",
                                    "RepetitiveControl"])
    assert res.exit_code == 2
    assert "--learn: unknown RepetitiveControl" in res.output and "one lap" in res.output
    assert not (tmp_path / "o").exists()


def test_the_learning_set_and_entries():
    circle = bench_cases.Case("circle", 30.0, None)
    slow = bench_cases.Case("circle", 5.0, None)
    paper = bench_cases.Case("paper-circle", 15.0, None, family="paper", training=True)
    got = bl.learning_cases([slow, circle], [paper], corners=True)
    assert [(c.feed_mm_s, c.plants) for c in got] == [
        (30.0, ("calibrated",)), (15.0, bench_cases.PLANT_VARIANTS)]
    assert bl.learning_cases([circle], [paper], corners=False)[1].plants == ("calibrated",)
    todo = [Entry(None, "default", {}), Entry(None, TUNED, {"k": 1.0}), Entry("X", TUNED, None)]
    entries = bl.learning_entries(todo, ("IterativeLearning", "CrossCoupledILC"))
    assert [(e.learn, e.entry.block) for e in entries] == [("IterativeLearning", None),
                                                           ("CrossCoupledILC", None)]


def test_frame_picks_the_best_tuned_feedback_of_the_row_by_hand():
    key = {"family": "standard", "contour": "circle", "size_mm": 10.0, "feed_mm_s": 30.0,
           "plant": "calibrated"}
    board = pd.DataFrame([
        {**key, "controller": "none", "gains": "tuned", "status": "complete",
         "mean_abs_e_contour_um": 0.04, "current_noise_row_bound_A": 0.12},
        {**key, "controller": "SlidingModeContour", "gains": "tuned", "status": "complete",
         "mean_abs_e_contour_um": 0.05, "current_noise_row_bound_A": 0.12},
        {**key, "controller": "SlidingModeContour", "gains": "default", "status": "complete",
         "mean_abs_e_contour_um": 0.01, "current_noise_row_bound_A": 0.12}])
    row = dict.fromkeys(bl.COLUMNS, math.nan)
    row.update(key, learn="IterativeLearning", controller="SlidingModeContour", gains="tuned",
               last_um=0.008, current_noise_last_A=0.13, status="complete")
    df = bl.frame([row], board)
    assert df["best_feedback"].iloc[0] == "none"  # the default row is not tuned feedback
    assert df["best_feedback_um"].iloc[0] == 0.04
    assert df["below_best_feedback"].iloc[0] == pytest.approx(5.0)
    assert not df["noise_within_row_bound"].iloc[0]  # 0.13 A > 0.12 A
