"""The reference table: layout, look-ahead columns, exact CSV round trip."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from trajectory import COLUMNS, ReferenceTable, TableError, generate, sidecar_path


@pytest.fixture(scope="module")
def table(draw):
    image = draw.coverage_disk((120, 120), (60.2, 59.7), 40.0)
    return generate(image, size=0.3e-3, feed=0.015, harmonics=8).table


def test_columns_units_and_metadata(table):
    assert tuple(table.data.columns) == COLUMNS
    assert table.data.attrs["units"]["a_ref.x"] == "m/s2"  # the FMU ports' spelling
    meta = table.metadata
    assert meta["units"]["q_ref.y"] == "m"
    assert meta["parameters"]["feed"] == 0.015
    assert meta["efd"]["pixel"]["harmonics"] == 8
    assert len(meta["efd"]["scaled"]["a"]) == 8
    assert table.sample_time == pytest.approx(1e-4)
    np.testing.assert_array_equal(table.data["t"], np.arange(len(table)) * 1e-4)


def test_csv_round_trip_is_exact(table, tmp_path):
    path = table.to_csv(tmp_path / "sub" / "ref.csv")
    assert sidecar_path(path) == tmp_path / "sub" / "ref.csv.json"
    again = ReferenceTable.read_csv(path)
    assert again.data.equals(table.data)
    assert again.metadata == json.loads(json.dumps(table.metadata))
    assert again.equals(table)
    assert sorted(p.name for p in path.parent.iterdir()) == ["ref.csv", "ref.csv.json"]


def test_shifted_look_ahead(table):
    d = table.data
    shifted = table.shifted()  # the paper's 1 and 2 samples
    last = len(d) - 1
    np.testing.assert_array_equal(shifted["q_ref.x"], d["q_ref.x"])
    np.testing.assert_array_equal(shifted["v_ref.x"].iloc[:-1], d["v_ref.x"].iloc[1:])
    np.testing.assert_array_equal(shifted["a_ref.y"].iloc[:-2], d["a_ref.y"].iloc[2:])
    # Past the end the last row is held.
    assert shifted["v_ref.y"].iloc[-1] == d["v_ref.y"].iloc[last]
    assert shifted["a_ref.x"].iloc[-2] == shifted["a_ref.x"].iloc[-1] == d["a_ref.x"].iloc[last]
    assert shifted.attrs["look_ahead"] == {"v_ahead": 1, "a_ahead": 2}
    assert table.shifted(0, 0).equals(d)
    five = table.shifted(v_ahead=5, a_ahead=0)
    np.testing.assert_array_equal(five["v_ref.x"].iloc[:-5], d["v_ref.x"].iloc[5:])
    with pytest.raises(ValueError, match="v_ahead"):
        table.shifted(v_ahead=-1)


def test_layout_is_checked():
    good = pd.DataFrame(np.zeros((3, len(COLUMNS))), columns=list(COLUMNS))
    good["t"] = [0.0, 1e-4, 2e-4]
    ReferenceTable(good)
    with pytest.raises(TableError, match="columns"):
        ReferenceTable(good.drop(columns=["s"]))
    uneven = good.copy()
    uneven["t"] = [0.0, 1e-4, 3e-4]
    with pytest.raises(TableError, match="uniformly spaced"):
        ReferenceTable(uneven)
    late = good.copy()
    late["t"] = [1e-4, 2e-4, 3e-4]
    with pytest.raises(TableError, match="start at 0 s"):
        ReferenceTable(late)
    bad = good.copy()
    bad.loc[1, "q_ref.x"] = np.nan
    with pytest.raises(TableError, match="NaN"):
        ReferenceTable(bad)


def test_reading_needs_the_sidecar(table, tmp_path):
    path = table.to_csv(tmp_path / "ref.csv")
    sidecar_path(path).unlink()
    with pytest.raises(TableError, match="does not exist"):
        ReferenceTable.read_csv(path)


def test_fractional_look_ahead_interpolates(table):
    d = table.data
    half = table.shifted(v_ahead=0, a_ahead=0.5)
    a = d["a_ref.x"].to_numpy()
    np.testing.assert_allclose(half["a_ref.x"].iloc[:-1], 0.5 * (a[:-1] + a[1:]), rtol=1e-15)
    assert half["a_ref.x"].iloc[-1] == a[-1]
    np.testing.assert_array_equal(half["v_ref.x"], d["v_ref.x"])
    assert half.attrs["look_ahead"] == {"v_ahead": 0, "a_ahead": 0.5}
    with pytest.raises(ValueError, match="a_ahead"):
        table.shifted(a_ahead=float("nan"))


def test_tables_written_with_the_old_unit_spelling_are_read(table, tmp_path):
    path = table.to_csv(tmp_path / "old.csv")
    side = sidecar_path(path)
    meta = json.loads(side.read_text())
    meta["units"] = {k: v.replace("m/s2", "m/s^2") for k, v in meta["units"].items()}
    side.write_text(json.dumps(meta))
    again = ReferenceTable.read_csv(path)
    assert again.data.equals(table.data)
    assert again.metadata["units"]["a_ref.y"] == "m/s2"  # read back in the current spelling
    meta["units"]["a_ref.y"] = "mm/s^2"
    side.write_text(json.dumps(meta))
    with pytest.raises(TableError, match="units"):
        ReferenceTable.read_csv(path)


def test_the_table_and_the_player_feed_the_same_look_ahead(table, tmp_path):
    from components.reference import ReferenceParams, ReferencePlayer

    path = table.to_csv(tmp_path / "ref.csv")
    fed = table.shifted(v_ahead=1, a_ahead=2.5)
    player = ReferencePlayer(ReferenceParams(table=str(path), v_ahead=1, a_ahead=2.5))
    signals = [c for c in COLUMNS if c not in ("t", "s")]
    for k in (0, 1, len(table) // 2, len(table) - 3, len(table) - 1):
        assert player.values_at(k * table.sample_time) == fed.loc[k, signals].tolist()
