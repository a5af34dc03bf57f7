"""The FMI behaviour of the native FMUs through fmpy, FMI 2.0 and 3.0: the state machine, a
wrong GUID / token, refused steps (size, NaN input), parameters outside their declared range,
reset, the FMU state."""

from __future__ import annotations

import math

import pytest

from tests.native.conftest import DISCARD, ERROR, Instance, refused

pytestmark = pytest.mark.integration


@pytest.fixture(params=[2, 3])
def version(request):
    return request.param


def test_a_wrong_guid_or_token_is_refused_at_instantiate(native_dirs, tmp_path, version):
    with pytest.raises(Exception, match=r"[Ii]nstantiat"):
        Instance(native_dirs[version], "XYStage", tmp_path, version,
                 token="{12345678-0000-0000-0000-000000000000}")


def test_a_call_in_the_wrong_state_is_an_error_saying_why(native_dirs, tmp_path, version):
    fmu = Instance(native_dirs[version], "XYStage", tmp_path, version)
    refused(lambda: fmu.fmu.doStep(0.0, 1e-4), ERROR)
    assert any("DoStep is not allowed in instantiated" in m for m in fmu.log)
    fmu.init()
    refused(lambda: fmu.fmu.exitInitializationMode(), ERROR)
    assert any("ExitInitializationMode is not allowed in step mode" in m for m in fmu.log)
    fmu.fmu.terminate()
    refused(lambda: fmu.fmu.doStep(0.0, 1e-4), ERROR)
    assert any("not allowed in terminated" in m for m in fmu.log)
    fmu.fmu.freeInstance()


def test_a_parameter_outside_its_range_is_refused_at_set_with_the_range(native_dirs, tmp_path,
                                                                       version):
    fmu = Instance(native_dirs[version], "XYStage", tmp_path, version)
    refused(lambda: fmu.set(M__x=-0.3), ERROR)  # positive: (0, inf)
    assert any("'M.x' must be in (0, inf), got -0.3" in m for m in fmu.log)
    refused(lambda: fmu.set(sigma1__y=float("nan")), ERROR)  # nonnegative: [0, inf)
    assert any("'sigma1.y' must be in [0, inf), got nan" in m for m in fmu.log)
    refused(lambda: fmu.set(velocity_mode="fast"), ERROR)
    assert any("'velocity_mode' must be one of" in m and "'fast'" in m for m in fmu.log)
    fmu.set(M__x=0.35)  # in range: taken
    fmu.init()
    refused(lambda: fmu.set(M__x=0.4), ERROR)
    assert any("'M.x' has variability 'fixed'" in m for m in fmu.log)
    get = fmu.fmu.getReal if version == 2 else fmu.fmu.getFloat64
    assert get([fmu.vr["M.x"]]) == [0.35]
    fmu.fmu.freeInstance()


def test_a_step_size_not_the_sample_period_is_refused(native_dirs, tmp_path, version):
    fmu = Instance(native_dirs[version], "AccelerationDOB", tmp_path, version)
    fmu.init()
    refused(lambda: fmu.fmu.doStep(0.0, 2e-4), DISCARD)
    assert any("h = 0.0002 s refused" in m and "sample period 0.0001 s" in m for m in fmu.log)
    fmu.step(0.0)  # the step at its sample period is taken
    fmu.fmu.freeInstance()
    stage = Instance(native_dirs[version], "XYStage", tmp_path, version)
    stage.init()
    for h in (0.0, -1e-4, float("inf")):
        refused(lambda h=h: stage.fmu.doStep(0.0, h), DISCARD)
    assert any("h = -0.0001 s refused" in m and "positive" in m for m in stage.log)
    stage.fmu.freeInstance()


def test_a_nan_or_infinite_input_is_refused_naming_it(native_dirs, tmp_path, version):
    fmu = Instance(native_dirs[version], "XYStage", tmp_path, version)
    fmu.init()
    before = fmu.run(3)[-1]
    fmu.set(i__y=float("nan"))
    refused(lambda: fmu.fmu.doStep(3e-4, 1e-4), DISCARD)
    assert any("input 'i.y' is nan" in m and "the step was not taken" in m for m in fmu.log)
    fmu.set(i__y=float("inf"))
    refused(lambda: fmu.fmu.doStep(3e-4, 1e-4), DISCARD)
    assert any("input 'i.y' is inf" in m for m in fmu.log)
    get = fmu.fmu.getReal if version == 2 else fmu.fmu.getFloat64
    assert list(get(fmu.outputs)) == before  # not stepped
    fmu.fmu.freeInstance()


def test_reset_gives_the_same_run_again(native_dirs, tmp_path, version):
    fmu = Instance(native_dirs[version], "XYStage", tmp_path, version)
    fmu.set(M__x=0.5)
    fmu.init()
    first = fmu.run(200)
    fmu.fmu.reset()
    fmu.init()  # the start values again (M.x back to its start)
    default = fmu.run(200)
    fmu.fmu.reset()
    fmu.set(M__x=0.5)
    fmu.init()
    assert fmu.run(200) == first
    assert default != first
    fmu.fmu.freeInstance()


def test_the_fmu_state_gets_restores_and_serializes(native_dirs, tmp_path, version):
    fmu = Instance(native_dirs[version], "XYStage", tmp_path, version)
    fmu.init()
    fmu.run(100)
    calls = fmu.state_calls()
    state = calls.get()
    data = calls.save(state)
    ahead = fmu.run(150, start=100)
    calls.put(state)
    assert fmu.run(150, start=100) == ahead
    again = calls.load(data)
    calls.put(again)
    assert fmu.run(150, start=100) == ahead
    calls.free(state)
    calls.free(again)
    fmu.fmu.freeInstance()


def _odd_table(path):
    """A table as a spreadsheet may write one: a byte-order mark, a comment, the columns in
    another order with their units, times built by repeated addition (replaced by k Ts)."""
    t, lines = 0.0, ["\ufeff# written by hand", "a_ref.y [m/s2],t [s],q_ref.x [m],s [m],q_ref.y [m],"
                     "v_ref.x [m/s],v_ref.y [m/s],a_ref.x [m/s2],note"]
    for k in range(200):
        w = 0.1 * k
        lines.append(f"{-math.sin(w)!r},{t!r},{1e-3 * math.cos(w)!r},{1e-6 * k!r},"
                     f"{1e-3 * math.sin(w)!r},{-0.1 * math.sin(w)!r},{0.1 * math.cos(w)!r},"
                     f"{-math.cos(w)!r},x")
        t += 1e-4
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_the_player_plays_a_table_given_as_its_parameter_as_python_does(native_dirs, tmp_path,
                                                                       version):
    from components.reference import ReferenceParams, ReferencePlayer

    path = _odd_table(tmp_path / "odd.csv")
    python = ReferencePlayer(ReferenceParams(table=str(path), v_ahead=0.5, a_ahead=2.5))
    fmu = Instance(native_dirs[version], "TrajectoryReference", tmp_path, version)
    fmu.set(table=str(path), v_ahead=0.5, a_ahead=2.5)
    fmu.init()
    for k in (0, 1, 2, 57, 198, 199, 250):  # the last row held past the end
        assert fmu.step(k * 1e-4) == python.step_at(k * 1e-4), k
    fmu.fmu.freeInstance()
    refuse = Instance(native_dirs[version], "TrajectoryReference", tmp_path, version)
    refuse.set(v_ahead=11.0)  # in its declared range [0, inf), beyond the player's 10 samples
    if version == 2:
        refuse.fmu.setupExperiment(startTime=0.0)
    refuse.fmu.enterInitializationMode()
    refused(refuse.fmu.exitInitializationMode, ERROR)
    assert any("'v_ahead' must be at most 10 samples" in m for m in refuse.log)
