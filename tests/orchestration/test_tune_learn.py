"""``contouring tune --learn`` (issue 28 item 1): the candidates' loop with a learning block
in the Reference role; its (a) simulated at the corners (the loop learns over laps: no
linearization), the gains file recording the block; no --learn is the tune it was."""

from __future__ import annotations

import tomllib

import pytest
from click.testing import CliRunner

from components.roles import CONTOUR, REFERENCE
from orchestration.cli import main
from orchestration.tuning.tune import Problem

RC = "RepetitiveControl"


def test_the_problems_loop_takes_the_learning_block_only_when_asked() -> None:
    assert Problem(None, []).blocks == {CONTOUR: "none"}
    assert Problem("SlidingModeContour", [], learn=RC).blocks == {
        REFERENCE: RC, CONTOUR: "SlidingModeContour"}


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tune-learn")
    out = {}
    for laps in (1, 2):
        out[laps] = folder / f"laps{laps}.csv"
        res = CliRunner().invoke(main, ["trajectory", "--standard", "circle:radius=0.15",
                                        "--feed-mm-s", "15", "--laps", str(laps), "--out",
                                        str(out[laps])])
        assert res.exit_code == 0, res.output
    return out


@pytest.mark.integration
def test_tune_learn_evaluates_the_learning_loop(references, tmp_path) -> None:
    files = {}
    for name, extra in (("plain", []), ("rc", ["--learn", RC])):
        files[name] = tmp_path / f"{name}.toml"
        res = CliRunner().invoke(main, ["tune", "--contour", "none", "--train",
                                        str(references[2]), "--budget", "1", "--population",
                                        "2", "--quiet", "--out", str(files[name]), *extra])
        assert res.exit_code == 0, res.output
    plain, learned = (tomllib.loads(files[n].read_text()) for n in ("plain", "rc"))
    assert learned["provenance"]["learn"] == RC and "learn" not in plain["provenance"]
    # the same start point (the defaults): the learning loop's error is below the plain one's
    # (measured: 2.588 -> 1.601 um on two laps)
    objective = [g["tune"]["objective_value"] for g in (plain, learned)]
    assert objective[1] < 0.7 * objective[0]
    # (a) by simulation at the corners for the learning loop, by linearization without it
    assert "corner_position_error" in learned["constraints"]
    assert "corner_position_error" not in plain["constraints"]


def test_tune_learn_refuses_a_reference_that_is_not_periodic(references, tmp_path) -> None:
    res = CliRunner().invoke(main, ["tune", "--contour", "none", "--train", str(references[1]),
                                    "--budget", "1", "--learn", RC, "--out",
                                    str(tmp_path / "g.toml")])
    assert res.exit_code == 2 and "not periodic: it is 1 lap" in res.output
