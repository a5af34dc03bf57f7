"""RepetitiveControl as an FMU (issue 28 item 1): the FMI 2 and FMI 3 FMUs step the block
the direct backend steps, so the 5-lap paper circle with the repetitive controller in the
Reference role gives the same bits through fmpy as called directly."""

from __future__ import annotations

import numpy as np
import pytest

from fmus import FMU_NAMES
from orchestration.experiments import EXPERIMENTS
from orchestration.learning.repetitive import lap_period
from orchestration.run import run

pytestmark = pytest.mark.integration

RC = "RepetitiveControl"


@pytest.fixture(scope="module")
def circle_run(tmp_path_factory):
    table = EXPERIMENTS[0].reference()  # the paper's circle, 5 laps
    csv = table.to_csv(tmp_path_factory.mktemp("rc") / "circle.csv")
    parameters = {"Reference.table": str(csv), "Reference.lap_period": lap_period(table)}
    direct = run(table, blocks={"Reference": RC}, backend="direct", parameters=parameters)
    return table, parameters, direct


def test_repetitive_control_is_an_fmu() -> None:
    assert RC in FMU_NAMES


@pytest.mark.parametrize(("backend", "folder"), [("fmi", "fmu_dir"), ("fmi3", "fmu3_dir")])
def test_fmu_equals_direct_bit_for_bit_on_the_paper_circle(circle_run, backend, folder,
                                                           request) -> None:
    table, parameters, direct = circle_run
    fmu = run(table, blocks={"Reference": RC}, backend=backend, parameters=parameters,
              fmu_dir=request.getfixturevalue(folder))
    assert direct.complete and fmu.complete
    assert len(fmu.df) == len(table) == 3393
    assert list(fmu.df.columns) == list(direct.df.columns)
    for column in direct.df.columns:
        assert np.array_equal(fmu.df[column].to_numpy(), direct.df[column].to_numpy(),
                              equal_nan=True), column
    # the block learned: from the second lap on it plays a reference that is not the
    # table's (before the first lap's memory, c = 0: the table's own rows)
    played = fmu.df["Reference.q_ref.x"].to_numpy()
    original = table.data["q_ref.x"].to_numpy()
    lap = parameters["Reference.lap_period"] / 1e-4
    assert np.array_equal(played[:int(lap) - 50], original[:int(lap) - 50])
    assert np.abs(played - original).max() > 1e-7
