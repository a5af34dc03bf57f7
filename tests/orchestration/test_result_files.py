"""Result files (issue 13, item 2): the fast CSV writer round-trips bit for bit, and a
``.parquet`` name gives one typed Parquet file carrying units and parameters."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from orchestration.cli import main
from orchestration.results import PARQUET_KEY, Results, write_csv_exact
from trajectory.table import ROUND_TRIP, sidecar_path


def awkward_frame(n: int = 2000) -> pd.DataFrame:
    """Doubles of every magnitude and the cases a decimal printer gets wrong."""
    rng = np.random.default_rng(13)
    cols = {f"c{j}": rng.standard_normal(n) * 10.0 ** rng.integers(-310, 308, n)
            for j in range(6)}
    df = pd.DataFrame(cols)
    specials = [-0.0, 5e-324, 2.2250738585072014e-308, 0.1 + 0.2, 1e-7, 1e22, 2.0**53 + 2,
                np.finfo(float).max, 0.0, 1.0, np.nan, np.inf, -np.inf]
    df.loc[:len(specials) - 1, "c0"] = specials
    df["zeros"] = 0.0  # printed as "0": must come back as float, not int
    return df


def test_csv_round_trip_is_bit_for_bit(tmp_path):
    df = awkward_frame()
    path = tmp_path / "t.csv"
    write_csv_exact(df, path, [f"{c} [m]" for c in df.columns])
    assert path.read_text().splitlines()[0] == ",".join(f"{c} [m]" for c in df.columns)
    back = pd.read_csv(path, dtype=np.float64, **ROUND_TRIP)
    assert list(back.dtypes) == [np.float64] * len(df.columns)
    a, b = df.to_numpy(), back.to_numpy()
    finite = np.isfinite(a)
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    assert np.array_equal(a[finite].view(np.int64), b[finite].view(np.int64))  # -0.0 too
    assert np.array_equal(a[np.isinf(a)], b[np.isinf(a)])


def test_csv_with_a_non_float_column_goes_through_pandas(tmp_path):
    df = pd.DataFrame({"x": [0.1, 0.2], "name": ["a", "b"]})
    path = tmp_path / "m.csv"
    write_csv_exact(df, path, ["x [m]", "name [1]"])
    assert path.read_text() == "x [m],name [1]\n0.1,a\n0.2,b\n"


@pytest.fixture
def reference(circle_reference_csv):
    return circle_reference_csv(0.03)


@pytest.fixture
def result(reference):
    from orchestration.run import run

    return run(reference, backend="direct", parameters={"Plant.M.x": 0.33}, progress=False)


def test_results_csv_and_parquet_read_back_equal(result, tmp_path):
    for name in ("run.csv", "run.parquet"):
        path = result.write(tmp_path / name)
        back = Results.read(path)
        pd.testing.assert_frame_equal(back.df, result.df, check_exact=True)
        assert back.attrs["parameters"]["Plant"]["M.x"] == 0.33
        assert back.units == result.units
    assert not (tmp_path / "run.parquet.json").exists()  # Parquet is one self-contained file


def test_parquet_is_typed_and_carries_units_parameters_and_metrics(result, tmp_path):
    path = result.to_parquet(tmp_path / "run.parquet")
    schema = pq.read_schema(path)
    assert all(str(f.type) == "double" for f in schema)
    assert schema.field("q.x").metadata[b"unit"] == b"m"
    assert schema.field("i.y").metadata[b"unit"] == b"A"
    meta = json.loads(schema.metadata[PARQUET_KEY])
    assert meta["metrics"]["mean_abs_e_n_um"] == pytest.approx(result.metrics["mean_abs_e_n_um"],
                                                               rel=1e-15)
    df = pd.read_parquet(path)  # plain pandas: typed columns and the attrs back
    pd.testing.assert_frame_equal(df, result.df, check_exact=True, check_flags=False)
    assert df.attrs["parameters"]["Plant"]["M.x"] == 0.33
    assert df.attrs["units"]["e_contour"] == "m"
    # the metrics the CSV's sidecar has, in the attrs plain pandas reads (issue 21)
    sidecar = json.loads(sidecar_path(result.to_csv(tmp_path / "run.csv")).read_text())
    assert df.attrs["metrics"] == sidecar["metrics"]


def test_a_non_result_parquet_file_is_refused(tmp_path):
    path = tmp_path / "other.parquet"
    pd.DataFrame({"a": [1.0]}).to_parquet(path)
    with pytest.raises(ValueError, match="not a 'contouring-fmus results' Parquet file"):
        Results.read_parquet(path)


def test_run_out_parquet_from_the_command_line(tmp_path, reference, result):
    out = tmp_path / "r.parquet"
    cli = CliRunner().invoke(main, ["run", "--reference", str(reference), "--backend", "direct",
                                    "--quiet", "--set", "Plant.M.x=0.33", "--out", str(out)])
    assert cli.exit_code == 0, cli.output
    assert f"results: {out}\n" in cli.output
    back = Results.read(out).df
    assert back.attrs.pop("wall_time_s") > 0
    result.df.attrs.pop("wall_time_s")
    pd.testing.assert_frame_equal(back, result.df, check_exact=True)
    assert back.attrs == result.df.attrs
