"""The pyarrow reader of a plain reference table gives the standard-library core's doubles,
and leaves every other file to the core (its messages unchanged)."""

from __future__ import annotations

import numpy as np
import pytest

from components import table as core
from trajectory.table import ReferenceTable, TableError, _fast_columns


@pytest.fixture
def table_csv(circle_reference_csv):
    return circle_reference_csv(0.05)


def test_fast_read_equals_the_core_bit_for_bit(table_csv):
    fast, slow = _fast_columns(table_csv), core.read(table_csv)
    assert fast is not None and list(fast) == list(slow)
    for name, values in slow.items():
        assert np.array_equal(fast[name].view(np.int64), np.array(values).view(np.int64)), name


@pytest.mark.parametrize("edit", [
    lambda text: text.replace("\n", "\n# a comment\n", 1),     # comment line
    lambda text: text.replace("\n", "\n\n", 1),                # blank line
    lambda text: text.replace("\n", "\r\n"),                   # Windows line ends
    lambda text: text.rstrip("\n").rsplit("\n", 1)[0] + "\n" + ",".join(["1_0"] * 8) + "\n",
])
def test_other_files_are_left_to_the_core(table_csv, edit):
    table_csv.write_text(edit(table_csv.read_text()))
    assert _fast_columns(table_csv) is None


@pytest.mark.parametrize("cell", ["nan", "", "abc", "inf"])
def test_a_bad_cell_gets_the_cores_message(table_csv, cell):
    lines = table_csv.read_text().splitlines()
    row = lines[5].split(",")
    row[3] = cell
    lines[5] = ",".join(row)
    table_csv.write_text("\n".join(lines) + "\n")
    assert _fast_columns(table_csv) is None
    with pytest.raises(TableError, match="data row 6") as caught:
        ReferenceTable.read_data(table_csv)
    with pytest.raises(core.TableFormatError) as direct:
        core.read(table_csv)
    assert str(caught.value) == str(direct.value)


def test_a_broken_time_grid_is_refused_by_the_core_rule(table_csv):
    lines = table_csv.read_text().splitlines()
    row = lines[10].split(",")
    row[0] = repr(float(row[0]) + 3e-5)
    lines[10] = ",".join(row)
    table_csv.write_text("\n".join(lines) + "\n")
    with pytest.raises(TableError, match="uniformly spaced"):
        ReferenceTable.read_data(table_csv)
