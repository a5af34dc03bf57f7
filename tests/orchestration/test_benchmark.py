"""``contouring benchmark`` on a tiny test set (1 mm contours at 30 mm/s: ~1,000 steps), and
its tables on hand-made rows.

The leaderboard's columns, units and statuses; a per-axis "tuned" file holding Table 1's
own gains gives the default row's numbers exactly (the same runs); the polar controller is
refused off circles as a status; a bad --gains-dir or a file for an unknown block is refused
in one line (exit 2); a gains file with NaN: its rows refused, counted, exit 1; Ctrl-C and
SIGTERM sent to the command: every finished row in leaderboard.partial.csv, nothing under a
final name, exit 130 / 143, one line; the --quick report describes what ran.
"""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from components.catalogue import default_parameters, for_role
from orchestration import benchmark as bm
from orchestration.benchmark import cases as bench_cases
from orchestration.benchmark import evaluation as bench_eval
from orchestration.benchmark import tables
from orchestration.cli import main
from tests.conftest import table1_gains_dir, write_gains, write_table1_none

TINY = ["benchmark", "--shapes", "circle,rounded-square", "--feeds-mm-s", "30", "--size-mm", "1",
        "--no-paper", "--quick", "--quiet"]


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bench")
    gdir = table1_gains_dir(tmp)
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
    assert set(df["plant"]) == {"calibrated"}  # --quick: the calibrated stage only
    assert (out / "report.md").exists() and (out / "img" / "benchmark_front.png").exists()
    assert not (out / "leaderboard.partial.csv").exists()  # a finished run removes it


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
        for col in ("mean_abs_e_contour_um", "max_abs_e_t_um", "current_noise_A", "steps",
                    "max_e_contour_s_mm"):
            assert none.loc[(contour, "tuned"), col] == none.loc[(contour, "default"), col]


@pytest.mark.integration
def test_the_row_noise_bound_is_twice_table_1s_paper_loop_on_the_same_row(board):
    _, df = board
    smc = df[(df["controller"] == "SlidingModeContour") & (df["gains"] == "default")]
    for _, r in df[df["status"] == bm.COMPLETE].iterrows():
        ref = smc[smc["contour"] == r["contour"]].iloc[0]
        assert r["current_noise_row_bound_A"] == 2.0 * ref["current_noise_A"]
    assert df["current_noise_bound_A"].isna().all()  # --no-paper: no training rows
    assert not df["noise_above_bound"].any()


@pytest.mark.integration
def test_the_worst_place_lies_on_the_reference_at_the_worst_time(board):
    """The reference point reported is the reference's at the reported time, on the path
    (a 1 mm circle: radius 0.5 mm), its arc length within the lap."""
    _, df = board
    c = df[(df["contour"] == "circle") & (df["status"] == bm.COMPLETE)]
    assert np.allclose(np.hypot(c["max_e_contour_x_mm"], c["max_e_contour_y_mm"]), 0.5,
                       atol=1e-6)
    assert ((c["max_e_contour_along"] >= 0) & (c["max_e_contour_along"] <= 1)).all()
    assert (c["max_e_contour_t_s"] > 0).all()


@pytest.mark.integration
def test_the_quick_report_describes_what_ran(board):
    out, _ = board
    text = (out / "report.md").read_text(encoding="utf-8")
    command = text.split("`")[1]
    assert command.startswith("contouring benchmark --quick ")
    assert "--shapes circle,rounded-square" in command and "--size-mm 1" in command
    assert "| standard | circle | 1 | 30 | 1 | 1 |" in text  # one size, one feed, one plant
    assert "paper-" not in text and "range" not in text  # --no-paper, --quick: no range rows
    assert "nominal stage" not in text and "| nominal |" not in text


@pytest.mark.integration
def test_a_bad_gains_dir_is_refused_in_one_line(tmp_path):
    result = CliRunner().invoke(main, [*TINY, "--gains-dir", str(tmp_path / "absent"),
                                               "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and "not a directory" in result.output
    assert "--gains-dir" in result.output


def test_a_gains_dir_with_no_gains_files_is_said_at_the_start(tmp_path):
    """A folder with no tuned gains benchmarks every block as not tuned (a whole run): said
    before the run (here the bad --shapes after it stops the command at once)."""
    (tmp_path / "empty").mkdir()
    result = CliRunner().invoke(main, ["benchmark", "--gains-dir", str(tmp_path / "empty"),
                                       "--shapes", "nosuch", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert (f"note: no gains files (contouring tune --out) in --gains-dir {tmp_path / 'empty'}: "
            "every block is benchmarked as not tuned") in result.output
    assert "--shapes: unknown nosuch" in result.output


@pytest.mark.integration
def test_a_gains_file_for_an_unknown_block_is_refused_in_one_line(tmp_path):
    write_gains(tmp_path / "x.toml", "NoSuchContour", {"Contour.k": 1.0})
    result = CliRunner().invoke(main, [*TINY, "--gains-dir", str(tmp_path),
                                               "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert result.output.strip().count("\n") == 0 and "NoSuchContour" in result.output
    assert not (tmp_path / "o" / "leaderboard.csv").exists()


def test_an_output_that_is_a_gains_file_is_refused_before_any_work(tmp_path):
    gdir = tmp_path / "gains"
    gdir.mkdir()
    toml = write_table1_none(gdir / "none.toml")
    before = Path(toml).read_bytes()
    out = tmp_path / "o"
    out.mkdir()
    (out / "leaderboard.csv").symlink_to(toml)
    result = CliRunner().invoke(main, [*TINY, "--gains-dir", str(gdir), "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert "--out" in result.output and "--gains-dir" in result.output
    assert Path(toml).read_bytes() == before and not (out / "report.md").exists()


@pytest.mark.integration
def test_a_gains_file_with_nan_is_refused_counted_and_fails(tmp_path):
    table1 = default_parameters("AccelerationDOB")
    gains = {f"Controller.{g}.{a}": float(table1[f"{g}.{a}"]) for g in ("Kp", "Kv") for a in "xy"}
    path = write_gains(tmp_path / "none.toml", "none", gains)
    text = Path(path).read_text(encoding="utf-8")
    Path(path).write_text(text.replace(f'"Controller.Kp.x" = {gains["Controller.Kp.x"]!r}',
                                       '"Controller.Kp.x" = nan'), encoding="utf-8")
    args = [*TINY[:2], "circle", *TINY[3:]]
    result = CliRunner().invoke(main, [*args, "--gains-dir", str(tmp_path),
                                               "--out", str(tmp_path / "o")])
    if result.exit_code == 2:  # the gains file refused when read (a stricter reader)
        assert "nan" in result.output.lower() and "Traceback" not in result.output
        return
    assert result.exit_code == 1, result.output
    assert "(0 with errors, 1 refused)" in result.output
    assert "Kp.x" in result.output and "Traceback" not in result.output
    df = pd.read_csv(tmp_path / "o" / "leaderboard.csv")
    row = df[(df["controller"] == "none") & (df["gains"] == "tuned")].iloc[0]
    assert row["status"].startswith("refused: ") and "Kp.x" in row["status"]


def _interrupted(tmp_path: Path, signum: int) -> tuple[subprocess.CompletedProcess, Path]:
    """The command run from ``tmp_path`` (no --gains-dir: the project's tuned gains found from
    the package), two batches (a 1 mm circle at 30 mm/s, then at 0.5 mm/s), ``signum`` sent
    once the first batch's rows are in leaderboard.partial.csv."""
    out = tmp_path / "o"
    exe = Path(sys.executable).with_name("contouring")
    proc = subprocess.Popen([str(exe), "benchmark", "--shapes", "circle", "--feeds-mm-s",
                             "30,0.5", "--size-mm", "1", "--no-paper", "--quick", "--quiet",
                             "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    partial = out / "leaderboard.partial.csv"
    deadline = time.monotonic() + 240
    while not partial.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), out


@pytest.mark.integration
@pytest.mark.parametrize(("signum", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_an_interrupted_benchmark_keeps_every_finished_row_and_no_final_name(
        tmp_path, signum, status):
    done, out = _interrupted(tmp_path, signum)
    assert done.returncode == status, done.stderr
    assert "Traceback" not in done.stderr + done.stdout
    assert done.stderr.strip().splitlines()[-1].startswith("Error: interrupted")
    df = pd.read_csv(out / "leaderboard.partial.csv")
    assert set(df["feed_mm_s"]) == {30.0}  # the first batch, every row of it
    variants = list((bm.default_gains_dir() / "variants").glob("*-tied.toml"))  # tied entries
    assert len(df) == 2 * len((*for_role("Contour"), "none")) + len(variants)
    assert (df.loc[df["gains"] == "tuned", "status"] != bm.NOT_TUNED).all()  # found from any folder
    assert (out / "leaderboard.units.partial.csv").exists()
    left = {p.name for p in out.rglob("*") if p.is_file()}
    assert left == {"leaderboard.partial.csv", "leaderboard.units.partial.csv"}


def test_the_default_gains_are_found_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    d = bm.default_gains_dir()
    assert d.is_absolute() and any(d.glob("*.toml"))
    assert set(bm.read_gains_dir(d, bm.benchmarked_blocks())) == set(bm.benchmarked_blocks())
    assert set(bm.read_special(d)) == {"SlidingModeContour"}  # variants/SlidingModeContour-tied


def _row(ctrl, contour, e, gains="tuned", plant="calibrated", feed=15.0, size=10.0, **kw):
    r = dict.fromkeys(bm.COLUMNS, float("nan"))
    r.update(controller=ctrl, gains=gains, family="standard", contour=contour, feed_mm_s=feed,
             size_mm=size, plant=plant, set="held-out", status=bm.COMPLETE,
             mean_abs_e_contour_um=e, max_abs_e_contour_um=2 * e, noise_above_bound=False)
    r.update(kw)
    return r


def test_ranking_puts_a_block_on_part_of_the_set_apart():
    """Hand-made rows: A runs on a circle and a star (1 and 3 um: mean 2), B on the circle
    only (0.5 um); B's mean is over part of the set, so A ranks first and B apart, with
    its circle mean beside A's (1 um)."""
    df = pd.DataFrame([_row("A", "circle", 1.0), _row("A", "star", 3.0), _row("B", "circle", 0.5),
                       {**_row("B", "star", float("nan")), "status": bm.NOT_A_CIRCLE}])
    r = bm.ranking(df)
    assert list(r["controller"]) == ["A", "B"]
    assert list(r["ranked"]) == ["all held-out rows", "apart (part of the set)"]
    assert list(r["held_out_mean_abs_e_contour_um"]) == [2.0, 0.5]
    assert list(r["held_out_circles_mean_abs_e_contour_um"]) == [1.0, 0.5]


def test_ratios_and_their_spread_by_hand():
    """The tuned per-axis loop at 4 um on three rows, A tuned at 1, 2, 4 um: improvements 4, 2,
    1; median 2, worst 1, p10 = 1 + 0.2 (2 - 1) = 1.2, p90 = 2 + 0.8 (4 - 2) = 3.6 (linear
    interpolation between order statistics).  Against Table 1 (A default at 3 um): 3, 1.5,
    0.75.  By feed: the 15 mm/s rows (two) apart from the 30 mm/s one."""
    rows = []
    for contour, e, feed in (("circle", 1.0, 15.0), ("star", 2.0, 15.0), ("slot", 4.0, 30.0)):
        rows += [_row("none", contour, 4.0, feed=feed), _row("A", contour, e, feed=feed),
                 _row("A", contour, 3.0, gains="default", feed=feed)]
    r = bm.ratios(pd.DataFrame(rows))
    s = bm.spreads(r).set_index(["controller", "gains", "reference"])
    a = s.loc[("A", "tuned", "per-axis tuned")]
    assert (a["median"], a["worst"], a["rows"]) == (2.0, 1.0, 3)
    assert math.isclose(a["p10"], 1.2) and math.isclose(a["p90"], 3.6)
    t1 = s.loc[("A", "tuned", "Table 1")]
    assert (t1["median"], t1["worst"]) == (1.5, 0.75)
    assert ("A", "default", "Table 1") not in s.index  # an entry against itself
    assert ("none", "tuned", "per-axis tuned") not in s.index
    feed = tables.by(r, "feed_mm_s", "per-axis tuned")
    assert feed.loc["A tuned", "30"] == "1 [1, 1] 1"
    assert feed.loc["A tuned", "15"] == "3 [2.2, 3.8] 2"


def test_noise_bound_and_flag_on_hand_made_rows():
    """Table 1's paper loop at 0.03 and 0.04 A on the two training runs: (c)'s bound is
    2 sqrt((0.03^2 + 0.04^2) / 2) = 0.070711 A for an entry that completes both, 0.06 A for
    one that completes only the first (the polar controller); on a held-out row where that
    loop has 0.05 A, the row bound is 0.1 A.  0.08 A there is above the training bound, not
    the row bound; 0.065 A is above 0.06 A but not 0.0707 A."""
    t = {"set": "training"}
    rows = [_row("SlidingModeContour", "paper-circle", 1.0, gains="default", current_noise_A=0.03, **t),
            _row("SlidingModeContour", "paper-freeform", 1.0, gains="default", current_noise_A=0.04,
                 **t),
            _row("SlidingModeContour", "star", 1.0, gains="default", current_noise_A=0.05),
            _row("none", "paper-circle", 1.0, current_noise_A=0.1, **t),
            _row("none", "paper-freeform", 1.0, current_noise_A=0.1, **t),
            _row("none", "star", 1.0, current_noise_A=0.08),
            _row("P", "paper-circle", 1.0, current_noise_A=0.05, **t),
            _row("P", "star", 1.0, current_noise_A=0.065),
            _row("Q", "star", 1.0, current_noise_A=0.065)]
    df = bench_eval.frame(rows).set_index(["controller", "contour"])
    assert math.isclose(df.loc[("none", "star"), "current_noise_bound_A"], 0.0707106781)
    assert math.isclose(df.loc[("P", "star"), "current_noise_bound_A"], 0.06)
    assert math.isnan(df.loc[("Q", "star"), "current_noise_bound_A"])  # no training rows
    assert df.loc[("none", "star"), "current_noise_row_bound_A"] == 0.1
    assert bool(df.loc[("none", "star"), "noise_above_bound"])
    assert bool(df.loc[("P", "star"), "noise_above_bound"])
    assert not bool(df.loc[("Q", "star"), "noise_above_bound"])
    n = tables.noise_summary(df.reset_index()).set_index("controller")
    assert n.loc["none", "above_bound"] == 1 and n.loc["none", "above_row_bound"] == 0
    assert math.isclose(n.loc["none", "worst_noise_over_bound"], 0.08 / 0.0707106781)


def test_worst_place_on_a_straight_line():
    """A reference along x at 1 mm/s (10 kHz), the stage on it but 3 um off at step 41: the
    largest |e_contour| is there, at the reference's row 42 (t = 4.2 ms, s = 4.2 um)."""
    from orchestration.results.metrics import PathDistance
    from trajectory.table import ReferenceTable

    n = 101
    t = np.arange(n) * 1e-4
    x = 1e-3 * t
    data = pd.DataFrame({"t": t, "s": x, "q_ref.x": x, "q_ref.y": 0.0 * t, "v_ref.x": 1e-3,
                         "v_ref.y": 0.0, "a_ref.x": 0.0, "a_ref.y": 0.0})
    table = ReferenceTable(data, {})
    qx, qy = x[1:].copy(), np.zeros(n - 1)
    qy[41] = 3e-6
    place = bench_eval.worst_place({bench_eval.POSITION[0]: qx, bench_eval.POSITION[1]: qy},
                                   table, PathDistance(x, 0.0 * x))
    assert math.isclose(place["max_e_contour_t_s"], 42e-4)
    assert math.isclose(place["max_e_contour_s_mm"], 42e-4)
    assert math.isclose(place["max_e_contour_along"], 0.42)
    assert math.isclose(place["max_e_contour_x_mm"], 42e-4)


def test_slot_geometry_by_hand():
    """A 10 x 1 mm slot: two lines of 9 mm and two half circles of 0.5 mm: length 18 + pi mm,
    extent 10 mm."""
    path = bench_cases.slot_path(10e-3, 1e-3)
    assert math.isclose(path.length, 18e-3 + math.pi * 1e-3, rel_tol=1e-12)
    assert math.isclose(path.extent(), 10e-3, rel_tol=1e-12)


def test_the_range_family_spans_what_users_run():
    sizes = [s for _, _, s, _ in bench_cases.RANGE_STANDARD]
    feeds = [f for _, _, _, f in bench_cases.RANGE_STANDARD] + list(bench_cases.SLOT_FEEDS_MM_S)
    assert min(sizes) <= 1.0 and max(sizes) >= 24.0 and max(sizes) < 25.0  # the travel
    assert min(feeds) <= 4.0 and max(feeds) >= 50.0
    names = {n for n, *_ in bench_cases.RANGE_STANDARD}
    assert {"ellipse-thin", "star-sharp"} <= names
    assert any(image.endswith(".png") for _, image, *_ in bench_cases.RANGE_IMAGES)


def test_length_groups_cost_least_by_hand():
    """Lengths 1000, 1400, 1600, 3000, 10000 (one run each).  No per-step overhead: every
    case alone (17,000 run-steps, against 50,000 as one batch).  A huge overhead: one batch
    (its longest stepped once).  A huge overhead and at most 20,000 run-steps a batch: the
    10,000 can take one more case; {3000, 10000} + {1000, 1400, 1600} steps 11,600 times,
    {10000} + the four others 13,000 times."""
    class T:
        def __init__(self, n):
            self.n = n

        def __len__(self):
            return self.n

    cases = [bm.Case("c", 1.0, T(n), plants=("calibrated",))
             for n in (1000, 3000, 1400, 10000, 1600)]

    def lengths(groups):
        return [[len(c.table) for c in g] for g in groups]

    assert lengths(bm.length_groups(cases, overhead=0)) == [[1000], [1400], [1600], [3000],
                                                             [10000]]
    assert lengths(bm.length_groups(cases, overhead=1e9)) == [[1000, 1400, 1600, 3000, 10000]]
    assert lengths(bm.length_groups(cases, overhead=1e9, max_run_steps=20000)) == [
        [1000, 1400, 1600], [3000, 10000]]
