"""The blocks that play a table take it in memory (issue 26 item 4, "no round trips"):
RepetitiveControl built from the table's columns is the block that reads its CSV, bit for
bit."""

from __future__ import annotations

import numpy as np
import pytest

from components.catalogue import CATALOGUE, NAMES
from components.learning import RepetitiveControl, RepetitiveParams
from components.reference import ReferenceParams, ReferencePlayer
from orchestration.experiments import EXPERIMENTS
from orchestration.learning.repetitive import lap_period


@pytest.fixture(scope="module")
def circle(tmp_path_factory):
    """The paper's circle, two laps, and its table's CSV."""
    table = EXPERIMENTS[0].reference(laps=2)
    return table, str(table.to_csv(tmp_path_factory.mktemp("rc-memory") / "circle.csv"))


def played_columns(table) -> dict[str, list[float]]:
    return {name: table.data[name].tolist() for name in table.data.columns}


def _bits(values) -> list[int]:
    return np.asarray(values, dtype=float).view(np.uint64).tolist()


def test_the_blocks_that_play_a_table_are_the_catalogues_and_the_native_builds() -> None:
    from fmus.native.build import TABLE_LAWS

    players = {n for n in NAMES if CATALOGUE[n].plays_table}
    assert players == {"TrajectoryReference", "RepetitiveControl"} == set(TABLE_LAWS)


def test_repetitive_control_from_columns_equals_it_from_the_csv(circle) -> None:
    table, csv = circle
    params = RepetitiveParams(table=csv, lap_period=lap_period(table), lead=1)
    read, handed = RepetitiveControl(params), RepetitiveControl(params, played_columns(table))
    assert _bits(read.output_values()) == _bits(handed.output_values())
    rng = np.random.default_rng(7)
    q = rng.normal(0.0, 1e-6, (len(table) + 50, 2))  # past the end: the last row held
    for u in q:
        assert _bits(read.step_values(list(u), 1e-4)) == _bits(handed.step_values(list(u), 1e-4))


def test_the_player_from_columns_equals_it_from_the_csv(circle) -> None:
    table, csv = circle
    params = ReferenceParams(table=csv, v_ahead=1.5)
    read, handed = ReferencePlayer(params), ReferencePlayer(params, played_columns(table))
    assert _bits(read.rows) == _bits(handed.rows)


def test_a_block_with_no_table_and_no_columns_is_refused() -> None:
    from components.parameters import ParameterError

    for block, params in ((RepetitiveControl, RepetitiveParams()),
                          (ReferencePlayer, ReferenceParams())):
        with pytest.raises(ParameterError, match="must name a reference table"):
            block(params)
