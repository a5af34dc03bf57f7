"""The run description (docs/design.md, "The run description"): one validation for every
entry point, the same refusal everywhere, the table handed over in memory."""

import numpy as np
import pandas as pd
import pytest

from components.common.errors import ContouringError
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.engines.run_description import check_loop, check_settings, describe
from orchestration.interop.ssp import SSPError
from orchestration.interop.ssp_write import export_ssp
from orchestration.run import RunError, run
from orchestration.system import SystemDescriptionError
from trajectory.table import COLUMNS, ReferenceTable


def _line(n: int = 6, h: float = 1e-4) -> ReferenceTable:
    """A straight line along x at 10 mm/s, with v_ref.x and a_ref.x numbered by row so a
    shift by k rows is visible: v_ref.x[k] = 0.01 + k * 1e-3, a_ref.x[k] = k."""
    k = np.arange(n)
    data = pd.DataFrame({"t": k * h, "s": k * 1e-6, "q_ref.x": k * 1e-6, "q_ref.y": 0.0,
                         "v_ref.x": 0.01 + k * 1e-3, "v_ref.y": 0.0,
                         "a_ref.x": k.astype(float), "a_ref.y": 0.0})[list(COLUMNS)]
    return ReferenceTable(data, {"source": "hand-made line (tests)"})


def _refusal(call) -> ContouringError:
    with pytest.raises(ContouringError) as info:
        call()
    return info.value


def test_run_and_run_batch_refuse_a_look_ahead_of_50_alike():
    table = _line()
    by_run = _refusal(lambda: run(table, backend="direct", v_ahead=50))
    by_batch = _refusal(lambda: run_batch(table, [BatchRun()], v_ahead=50))
    # the bound is components.reference.MAX_LOOK_AHEAD = 10 samples, for both
    assert str(by_run) == str(by_batch) == "v_ahead must be a number of samples in 0 .. 10, got 50"
    assert type(by_run) is type(by_batch) is RunError
    assert by_run.parameters == by_batch.parameters == ("v_ahead",)
    # 10 is the bound itself: allowed by both
    assert run(table, backend="direct", v_ahead=10, a_ahead=10).complete
    assert run_batch(table, [BatchRun()], v_ahead=10, a_ahead=10)[0].complete


@pytest.mark.parametrize("settings, name", [
    ({"a_ahead": -0.5}, "a_ahead"), ({"v_ahead": True}, "v_ahead"),
    ({"step_size": 0.0}, "step_size"), ({"step_size": float("nan")}, "step_size"),
    ({"order": "random"}, "order"),
])
def test_every_entry_point_words_a_bad_setting_the_same(settings, name):
    table = _line()
    by_run = _refusal(lambda: run(table, backend="direct", **settings))
    by_batch = _refusal(lambda: run_batch(table, [BatchRun()], **settings))
    by_check = _refusal(lambda: check_settings(**settings))
    assert str(by_run) == str(by_batch) == str(by_check)
    assert by_run.parameters == by_batch.parameters == (name,)


def test_the_description_feeds_the_table_shifted_by_the_look_ahead():
    table = _line()
    d = describe(table, v_ahead=1, a_ahead=2)
    fed = d.fed()
    # row k is v_ref.x of row k + 1 and a_ref.x of row k + 2, the last row held (n = 6)
    np.testing.assert_array_equal(fed["v_ref.x"], 0.01 + np.array([1, 2, 3, 4, 5, 5]) * 1e-3)
    np.testing.assert_array_equal(fed["a_ref.x"], [2.0, 3.0, 4.0, 5.0, 5.0, 5.0])
    np.testing.assert_array_equal(fed["q_ref.x"], np.arange(6) * 1e-6)
    # a half sample interpolates: (a[k] + a[k+1]) / 2
    half = describe(table, v_ahead=0, a_ahead=0.5).fed()
    np.testing.assert_array_equal(half["a_ref.x"], [0.5, 1.5, 2.5, 3.5, 4.5, 5.0])
    assert d.look_ahead == {"v_ahead": 1, "a_ahead": 2, "source": "master"}
    assert d.n_steps == 6 and d.step_size == 1e-4
    # the plant starts at the table's first point; the blocks are the paper's
    assert d.parameters["Plant.q0.x"] == 0.0
    assert d.blocks == {"Reference": None, "Contour": "SlidingModeContour",
                        "Controller": "AccelerationDOB", "Plant": "XYStage"}
    assert describe(table, blocks={"Contour": "none"}).open_inputs == ("Controller.i_c.x",
                                                                      "Controller.i_c.y")


def test_a_player_plays_the_look_ahead_of_its_parameters():
    table = _line()
    given = describe(table, source="player", v_ahead=0, a_ahead=0.5)
    assert given.fed() == {}
    assert given.system.order[0] == "Reference"
    assert given.look_ahead == {"v_ahead": 0, "a_ahead": 0.5, "source": "player"}
    # an archive's player: the block's defaults (1, 2), or what the parameters set
    assert describe(table, source="player", v_ahead=None, a_ahead=None).look_ahead[
        "a_ahead"] == 2.0
    set_ = describe(table, source="player", v_ahead=None, a_ahead=None,
                    parameters={"Reference.v_ahead": 3})
    assert (set_.v_ahead, set_.a_ahead) == (3.0, 2.0)


def test_the_master_needs_the_look_ahead_given():
    err = _refusal(lambda: describe(_line(), v_ahead=None))
    assert isinstance(err, RunError) and err.parameters == ("v_ahead", "a_ahead")


def test_the_batch_refuses_a_run_alone_as_run_raises_it():
    table = _line()
    bad = {"Plant.M.x": -1.0}
    with pytest.raises(RunError) as alone:
        run(table, backend="direct", parameters=bad)
    outs = run_batch(table, [BatchRun(), BatchRun(parameters=bad), BatchRun(blocks={"Nope": "x"})])
    assert outs[0].complete
    assert type(outs[1].refused) is RunError and str(outs[1].refused) == str(alone.value)
    assert isinstance(outs[2].refused, SystemDescriptionError)


def test_a_sweep_checks_the_loop_before_its_tables_exist():
    system = check_loop(True, {"Contour": "CrossCoupledContour"}, {"Plant.M.x": 0.5})
    assert system.component("Plant").parameters["M.x"] == 0.5
    assert system.blocks["Contour"] == "CrossCoupledContour"
    with pytest.raises(RunError, match=r"Plant \(XYStage\)"):
        check_loop(True, None, {"Plant.M.x": -1.0})


def test_an_archive_refuses_the_look_ahead_beyond_the_bound_before_building(tmp_path):
    # the player's own check, with the same bound of 10 samples, before any FMU is built
    out = tmp_path / "loop.ssp"
    with pytest.raises(SSPError, match=r"Reference \(TrajectoryReference\).*'v_ahead' must be at "
                                       r"most 10 samples, got 50"):
        export_ssp(_line(), out, parameters={"Reference.v_ahead": 50})
    with pytest.raises(SSPError, match=r"Reference\.table cannot be set") as info:
        export_ssp(_line(), out, parameters={"Reference.table": "x.csv"})
    assert info.value.parameters == ("reference",)
    assert not out.exists()


def test_the_direct_player_takes_the_table_in_memory(monkeypatch, circle):
    from test_run import table_from

    table = table_from(circle(150e-6, 0.015, 0.03, ramp=0.02))
    fed = run(table, backend="direct", v_ahead=1, a_ahead=2)

    def no_file(*args, **kwargs):
        raise AssertionError("the table was written to a file")

    monkeypatch.setattr(ReferenceTable, "to_csv", no_file)
    played = run(table, backend="direct", reference_source="player", v_ahead=1, a_ahead=2)
    assert played.df.attrs["look_ahead"]["source"] == "player"
    for col in ("q.x", "q.y", "i.x", "e_n"):
        np.testing.assert_array_equal(played.df[col].to_numpy(), fed.df[col].to_numpy())


def test_the_tune_refuses_a_look_ahead_of_50_as_run_does():
    from orchestration.tuning.tune import Problem

    by_run = _refusal(lambda: run(_line(), backend="direct", a_ahead=50))
    by_tune = _refusal(lambda: Problem("SlidingModeContour", [("line", _line())], a_ahead=50))
    assert str(by_tune) == str(by_run) == "a_ahead must be a number of samples in 0 .. 10, got 50"
    assert by_tune.parameters == ("a_ahead",)
