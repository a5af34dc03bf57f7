"""The block catalogue and the reference-table core: one place for each fact."""

from __future__ import annotations

from pathlib import Path

import pytest

from components import table
from components.catalogue import (
    CATALOGUE,
    NAMES,
    SAMPLE_PERIOD,
    UnknownBlockError,
    default_parameters,
    spec,
    variables,
)
from components.dob import AccelerationDOB
from components.reference import ReferencePlayer

ROOT = Path(__file__).resolve().parents[2]


def test_one_entry_per_block_with_its_timing() -> None:
    # the paper's four blocks are there; further blocks may be (none is pinned by count)
    paper = {"XYStage": (False, False), "AccelerationDOB": (True, True),
             "SlidingModeContour": (True, True), "TrajectoryReference": (True, False)}
    assert set(paper) <= set(NAMES) and len(set(NAMES)) == len(NAMES)
    for name, (sampled, fixed_step) in paper.items():
        assert (CATALOGUE[name].sampled, CATALOGUE[name].fixed_step) == (sampled, fixed_step)
    # a controller samples; only the plant is continuous; only the player without inputs is
    # timed (the repetitive controller, a player with a lap memory, steps by its counter)
    for name in NAMES:
        entry = CATALOGUE[name]
        assert entry.sampled == (entry.roles != ("Plant",))
        assert entry.timed == (entry.roles == ("Reference",) and not entry.inputs)
    assert spec("AccelerationDOB").block is AccelerationDOB
    with pytest.raises(UnknownBlockError, match=r"'Stage'; known: \['AccelerationDOB'"):
        spec("Stage")


def test_variables_are_ports_then_parameters() -> None:
    dob = variables(spec("AccelerationDOB"))
    assert [v.causality for v in dob].count("input") == 12
    assert [v.name for v in dob if v.causality == "output"] == ["i.x", "i.y", "i_dis_hat.x", "i_dis_hat.y"]
    last = dob[-1]
    assert (last.name, last.unit, last.start, last.start_text) == ("sample_period", "s", 1e-4, "0.0001")
    assert default_parameters("AccelerationDOB")["Kp.x"] == 600
    assert "sample_period" not in default_parameters("AccelerationDOB")  # an FMU-only parameter
    stage = {v.name: v for v in variables(spec("XYStage"))}
    assert stage["friction.x"].start_text == "true" and stage["friction.x"].unit == ""
    assert stage["velocity_mode"].description.endswith("(one of: filtered, ideal)")
    assert "sample_period" not in stage


def test_the_reference_signals_are_named_and_united_once() -> None:
    assert tuple(p.name for p in ReferencePlayer.OUTPUTS) == table.SIGNALS
    assert all(p.unit == table.UNITS[p.name] for p in ReferencePlayer.OUTPUTS)
    # the controller's reference inputs use the same names and units
    dob_inputs = {p.name: p.unit for p in AccelerationDOB.INPUTS}
    assert {s: dob_inputs[s] for s in table.SIGNALS} == {s: table.UNITS[s] for s in table.SIGNALS}
    assert table.UNITS["a_ref.x"] == "m/s2"
    assert table.current_units({"a_ref.x": "m/s^2", "t": "s"}) == {"a_ref.x": "m/s2", "t": "s"}
    assert SAMPLE_PERIOD == table.SAMPLE_PERIOD == 1e-4


def test_shift_by_hand() -> None:
    column = [0.0, 10.0, 20.0, 30.0]
    assert table.shift(column, 0) == column
    assert table.shift(column, 1) == [10.0, 20.0, 30.0, 30.0]  # the last row held
    assert table.shift(column, 2) == [20.0, 30.0, 30.0, 30.0]
    assert table.shift(column, 0.5) == [5.0, 15.0, 25.0, 30.0]
    assert table.shift(column, 1.25) == [12.5, 22.5, 30.0, 30.0]
    for bad in (-1, float("nan"), float("inf"), True):
        with pytest.raises(table.TableFormatError, match="look-ahead"):
            table.shift(column, bad)


def test_check_times_one_rule() -> None:
    assert table.check_times([0.0, 1e-4, 2e-4, 0.00030000000000000003], "t") == pytest.approx(1e-4)
    for times, match in (([0.0], "at least 2"), ([1e-4, 2e-4], "start at 0"), ([0.0, 0.0], "increase"),
                         ([0.0, 1e-4, 2.1e-4, 3e-4], "sample 2 is at 0.00021")):
        with pytest.raises(table.TableFormatError, match=match):
            table.check_times(times, "t")
