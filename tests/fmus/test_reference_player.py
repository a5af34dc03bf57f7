"""The reference player (components.reference) and its direct slave: no FMU needed."""

from __future__ import annotations

from pathlib import Path

import pytest

from components.catalogue import spec
from components.parameters import ParameterError
from components.reference import ReferenceParams, ReferencePlayer
from components.table import TableFormatError
from components.table import read as read_table
from orchestration.engines.slaves import DirectSlave

HEADER = "t,s,q_ref.x,q_ref.y,v_ref.x,v_ref.y,a_ref.x,a_ref.y"


def write_table(path: Path, n: int = 5, h: float = 1e-4, header: str = HEADER, comment: bool = True) -> Path:
    """Row k holds q = k, v = 10 k, a = 100 k (x) and their negatives (y)."""
    lines = ["# a comment line", ""] if comment else []
    lines.append(header)
    for k in range(n):
        lines.append(f"{k * h!r},0.0,{k}.0,{-k}.0,{10 * k}.0,{-10 * k}.0,{100 * k}.0,{-100 * k}.0")
    path.write_text("\n".join(lines) + "\n")
    return path


def test_look_ahead_and_hold_past_the_end(tmp_path: Path) -> None:
    player = ReferencePlayer(ReferenceParams(table=str(write_table(tmp_path / "r.csv"))))
    assert player.output_values() == [0.0, -0.0, 10.0, -10.0, 200.0, -200.0]
    ys = [player.step_values([], 1e-4) for _ in range(7)]
    # row k: q of k, v of k + 1, a of k + 2, clamped to the last row (4)
    assert [y[0] for y in ys] == [0, 1, 2, 3, 4, 4, 4]
    assert [y[2] for y in ys] == [10, 20, 30, 40, 40, 40, 40]
    assert [y[4] for y in ys] == [200, 300, 400, 400, 400, 400, 400]
    assert player.values_at(-1.0)[0] == 0.0  # before the start: the first row


def test_look_ahead_off(tmp_path: Path) -> None:
    table = str(write_table(tmp_path / "r.csv"))
    player = ReferencePlayer(ReferenceParams(table=table, v_ahead=0, a_ahead=0))
    assert player.step_at(2e-4) == [2.0, -2.0, 20.0, -20.0, 200.0, -200.0]


def test_columns_by_name_in_any_order(tmp_path: Path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("q_ref.x,t,q_ref.y,s,v_ref.x,v_ref.y,a_ref.x,a_ref.y,extra\n"
                    "1,0,2,7,3,4,5,6,x\n1,1,2,8,3,4,5,6,y\n")
    columns = read_table(path)
    assert list(columns) == ["t", "s", "q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y", "a_ref.x", "a_ref.y"]
    assert columns["t"] == [0.0, 1.0] and columns["s"] == [7.0, 8.0]
    assert [columns[c][0] for c in columns][2:] == [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("t,q_ref.x\n0,1\n", "lacks column"),
        (HEADER + "\n0,0,0,0,0,0,0,0\n", "at least 2 rows"),
        (HEADER + "\n0,0,0,0,0,0,0,0\n1e-4,0,nan,0,0,0,0,0\n", "not finite"),
        (HEADER + "\n0,0,0,0,0,0,0,0\n1e-4,0,abc,0,0,0,0,0\n", "expected numbers"),
        (HEADER + "\n0,0,0,0,0,0,0,0\n1e-4,0,0,0,0,0,0,0\n3e-4,0,0,0,0,0,0,0\n", "uniformly spaced"),
        (HEADER + "\n1e-4,0,0,0,0,0,0,0\n2e-4,0,0,0,0,0,0,0\n", "start at 0 s"),
    ],
)
def test_bad_tables_are_refused_with_the_reason(tmp_path: Path, text: str, match: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(TableFormatError, match=match):
        read_table(path)


def test_missing_file_and_empty_table_parameter(tmp_path: Path) -> None:
    with pytest.raises(TableFormatError, match="cannot be read"):
        read_table(tmp_path / "none.csv")
    with pytest.raises(ParameterError, match="'table'"):
        ReferencePlayer(ReferenceParams())
    with pytest.raises(ParameterError, match="v_ahead"):
        ReferenceParams(v_ahead=-1)


def test_direct_slave_of_kind_trajectory_reference(tmp_path: Path) -> None:
    assert spec("TrajectoryReference").sampled
    slave = DirectSlave("Ref", "TrajectoryReference")
    slave.setup({"table": str(write_table(tmp_path / "r.csv"))}, 0.0, 1e-4)
    slave.initialize()
    assert slave.input_names == ()
    assert slave.output_names == ("q_ref.x", "q_ref.y", "v_ref.x", "v_ref.y", "a_ref.x", "a_ref.y")
    slave.set_inputs(())
    slave.do_step(0.0, 1e-4)
    slave.do_step(1e-4, 1e-4)
    assert slave.get_outputs()[:3] == [1.0, -1.0, 20.0]
