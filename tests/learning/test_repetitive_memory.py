"""The blocks that play a table take it in memory (issue 26 item 4, "no round trips"):
RepetitiveControl built from the table's columns is the block that reads its CSV, bit for
bit; the direct backend and :func:`~orchestration.learning.repetitive.run_repetitive` write
and read no file for it, and a batch of runs makes the table's columns once."""

from __future__ import annotations

import numpy as np
import pytest

import components.table
from components.catalogue import CATALOGUE, NAMES
from components.learning import RepetitiveControl, RepetitiveParams
from components.reference import ReferenceParams, ReferencePlayer
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.engines.slaves import memory_columns
from orchestration.experiments import EXPERIMENTS
from orchestration.learning.repetitive import lap_period, run_repetitive
from orchestration.run import run
from trajectory.table import ReferenceTable

RC = {"Reference": "RepetitiveControl"}


@pytest.fixture(scope="module")
def circle(tmp_path_factory):
    """The paper's circle, two laps, and its table's CSV."""
    table = EXPERIMENTS[0].reference(laps=2)
    return table, str(table.to_csv(tmp_path_factory.mktemp("rc-memory") / "circle.csv"))


def _forbid_files(monkeypatch) -> None:
    """From now on, writing a reference table or reading one as a file fails the test."""
    def refuse(*args, **kwargs):
        raise AssertionError("a reference table file was written or read")

    monkeypatch.setattr(ReferenceTable, "to_csv", refuse)
    monkeypatch.setattr(components.table, "read", refuse)


def _bits(values) -> list[int]:
    return np.asarray(values, dtype=float).view(np.uint64).tolist()


def test_the_blocks_that_play_a_table_are_the_catalogues_and_the_native_builds() -> None:
    from fmus.native.build import TABLE_LAWS

    players = {n for n in NAMES if CATALOGUE[n].plays_table}
    assert players == {"TrajectoryReference", "RepetitiveControl"} == set(TABLE_LAWS)


def test_repetitive_control_from_columns_equals_it_from_the_csv(circle) -> None:
    table, csv = circle
    params = RepetitiveParams(table=csv, lap_period=lap_period(table), lead=1)
    read, handed = RepetitiveControl(params), RepetitiveControl(params, memory_columns(table))
    assert _bits(read.output_values()) == _bits(handed.output_values())
    rng = np.random.default_rng(7)
    q = rng.normal(0.0, 1e-6, (len(table) + 50, 2))  # past the end: the last row held
    for u in q:
        assert _bits(read.step_values(list(u), 1e-4)) == _bits(handed.step_values(list(u), 1e-4))


def test_the_player_from_columns_equals_it_from_the_csv(circle) -> None:
    table, csv = circle
    params = ReferenceParams(table=csv, v_ahead=1.5)
    read, handed = ReferencePlayer(params), ReferencePlayer(params, memory_columns(table))
    assert _bits(read.fed) == _bits(handed.fed)  # the columns played, the look-ahead applied


def test_a_block_with_no_table_and_no_columns_is_refused() -> None:
    from components.parameters import ParameterError

    for block, params in ((RepetitiveControl, RepetitiveParams()),
                          (ReferencePlayer, ReferenceParams())):
        with pytest.raises(ParameterError, match="must name a reference table"):
            block(params)


@pytest.mark.integration
def test_the_direct_backend_plays_the_table_in_memory(circle, monkeypatch) -> None:
    table, csv = circle
    given = {"Reference.lap_period": lap_period(table)}
    from_file = run(table, backend="direct", blocks=RC, parameters={**given, "Reference.table": csv})
    _forbid_files(monkeypatch)
    in_memory = run(table, backend="direct", blocks=RC, parameters=given)
    assert from_file.df.columns.equals(in_memory.df.columns)
    for column in from_file.df.columns:
        if from_file.df[column].dtype == float:
            assert _bits(from_file.df[column]) == _bits(in_memory.df[column]), column
    assert in_memory.attrs["parameters"]["Reference"]["table"] == ""
    res, laps = run_repetitive(table, lead=1)  # no temporary file either
    assert len(laps) == 3 and res.complete


@pytest.mark.integration
@pytest.mark.parametrize("core", ["python", "auto"])
def test_a_batch_makes_the_table_columns_once_for_its_runs(circle, monkeypatch, core) -> None:
    from fmus.native.core import CORE_ENV, compiler
    from fmus.native.core.tables import NativeRepetitive

    if core == "auto" and compiler() is None:
        pytest.skip("no C compiler found: the native core cannot be built")
    table, _ = circle
    _forbid_files(monkeypatch)
    monkeypatch.setenv(CORE_ENV, core)  # the Python block, or its C on the core
    handed = []
    block = RepetitiveControl if core == "python" else NativeRepetitive
    made = block.__init__

    def counted(self, *args):
        handed.append(args[-1])  # the columns, the last argument of either
        made(self, *args)

    monkeypatch.setattr(block, "__init__", counted)
    given = {"Reference.lap_period": lap_period(table)}
    runs = [BatchRun(True, {**given, "Reference.gain": g}, RC) for g in (0.5, 0.75, 1.0)]
    outcomes = run_batch(table, runs)
    assert all(o.refused is None and o.complete for o in outcomes)
    assert len(handed) == 3 and handed[0] is not None
    assert all(c is handed[0] for c in handed)  # one set of columns for every run


@pytest.mark.integration
def test_a_sweeps_and_a_tunes_learning_runs_play_their_table_in_memory(circle, monkeypatch) -> None:
    from orchestration.sweep import parse_sweep
    from orchestration.sweep.worker import ReferenceOutcome, run_point, run_points
    from orchestration.tuning.tune import Problem

    table, _ = circle
    sweep = parse_sweep({"sweep": {"name": "t", "backend": "direct", "learn": RC["Reference"]},
                         "base": [{"experiment": "circle"}]})
    reference = ReferenceOutcome(table)
    _forbid_files(monkeypatch)
    direct = [run_point(p, reference, "direct", sweep.order, sweep.step_size, None, False)[0]
              for p in sweep.points]
    batch = [row for row, _ in run_points(list(sweep.points), reference, sweep.order,
                                          sweep.step_size, False)]
    assert [r["status"] for r in direct + batch] == ["ok"] * 4, direct + batch
    problem = Problem(None, [("circle", table)], learn=RC["Reference"])
    problem.play()
    assert problem.played["circle"]["Reference.table"] == ""
    assert problem.played["circle"]["Reference.lap_period"] == lap_period(table)
