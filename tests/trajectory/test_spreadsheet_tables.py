"""Reference tables as spreadsheets and simulators save them (issue 21, case 6): a byte-order
mark is read, ``;`` with decimal commas is named as such in one line, the sidecar's fields
are type-checked naming the type, its sample time is checked against the table, and a time
column built by repeated addition is read as ``k Ts``. Each case through ``contouring run``."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from orchestration.results import Results
from trajectory.table import COLUMNS, UNITS, ReferenceTable, TableError, sidecar_path


@pytest.fixture
def ref_csv(circle_reference_csv):
    return circle_reference_csv(0.01)  # 100 samples at 1e-4 s


def run_args(ref, *extra):
    return ["run", "--reference", ref, "--backend", "direct", "--quiet", *extra]


def test_a_byte_order_mark_is_read(refused, ref_csv, tmp_path):
    expected = ReferenceTable.read_csv(ref_csv).data
    ref_csv.write_bytes(b"\xef\xbb\xbf" + ref_csv.read_bytes())
    assert ReferenceTable.read_csv(ref_csv).data.equals(expected)  # the fast reader
    # and the standard-library core (a comment line sends the file there)
    ref_csv.write_bytes(b"\xef\xbb\xbf# exported\n" + ref_csv.read_bytes()[3:])
    assert ReferenceTable.read_csv(ref_csv).data.equals(expected)
    out = tmp_path / "r.csv"
    refused(run_args(ref_csv, "--out", out), code=0)
    assert len(Results.read(out).df) == 100


def _as_spreadsheet(path, decimal_comma: bool) -> None:
    """Re-save a table as a spreadsheet in a decimal-comma locale does: ``;`` separators."""
    lines = path.read_text().splitlines()
    body = [line.replace(",", ";") for line in lines]
    if decimal_comma:
        body = [body[0]] + [line.replace(".", ",") for line in body[1:]]
    path.write_text("\n".join(body) + "\n")


@pytest.mark.parametrize(("decimal_comma", "said"), [
    (True, "the table is semicolon-separated with decimal commas: expected commas between "
           "values and points for decimals"),
    (False, "the table is semicolon-separated: expected commas between values"),
])
def test_semicolons_and_decimal_commas_are_named_in_one_line(refused, ref_csv, tmp_path,
                                                             decimal_comma, said):
    _as_spreadsheet(ref_csv, decimal_comma)
    before = ref_csv.read_bytes()
    out = tmp_path / "r.csv"
    result = refused(run_args(ref_csv, "--out", out), code=1, names=[str(ref_csv), said],
                     absent=[out])
    assert "column t is in" not in result.stderr  # the garbled message it was
    assert ref_csv.read_bytes() == before


def _edit_sidecar(path, **changes) -> None:
    side = sidecar_path(path)
    meta = json.loads(side.read_text())
    for key, value in changes.items():
        node = meta
        *parents, last = key.split("__")
        for parent in parents:
            node = node.setdefault(parent, {})
        node[last] = value
    side.write_text(json.dumps(meta))


@pytest.mark.parametrize(("field", "value", "said"), [
    ("n_samples", "100", 'n_samples must be an integer, got a string "100"'),
    ("n_samples", 100.0, "n_samples must be an integer, got a number 100.0"),
    ("n_samples", True, "n_samples must be an integer, got true"),
    ("format_version", "1", 'format_version must be an integer, got a string "1"'),
    ("units", ["m"], 'units must be an object, got an array ["m"]'),
    ("spline__sample_time_s", "1e-4", 'spline.sample_time_s must be a number, got a string "1e-4"'),
])
def test_a_sidecar_field_of_the_wrong_type_says_the_type(refused, ref_csv, tmp_path, field, value,
                                                         said):
    _edit_sidecar(ref_csv, **{field: value})
    out = tmp_path / "r.csv"
    refused(run_args(ref_csv, "--out", out), code=1, names=[str(sidecar_path(ref_csv)), said],
            absent=[out])


def test_a_sidecar_sample_time_contradicting_the_table_is_refused(refused, ref_csv, tmp_path):
    _edit_sidecar(ref_csv, spline__sample_time_s=2e-4)
    out = tmp_path / "r.csv"
    refused(run_args(ref_csv, "--out", out), code=1,
            names=["sampled every 0.0001 s", "spline.sample_time_s = 0.0002 s"], absent=[out])
    _edit_sidecar(ref_csv, spline__sample_time_s=1e-4)  # agreeing: runs
    refused(run_args(ref_csv, "--out", out), code=0)


def _table_with_times(path, t: np.ndarray) -> None:
    n = len(t)
    r, w = 1e-4, 2 * np.pi
    k = np.arange(n) * 1e-4  # the values come from the exact grid; only t is accumulated
    data = pd.DataFrame({"t": t, "s": r * w * k, "q_ref.x": r * np.cos(w * k), "q_ref.y": r * np.sin(w * k),
                         "v_ref.x": -r * w * np.sin(w * k), "v_ref.y": r * w * np.cos(w * k),
                         "a_ref.x": -r * w * w * np.cos(w * k), "a_ref.y": -r * w * w * np.sin(w * k)})
    data.to_csv(path, index=False, header=[f"{c} [{UNITS[c]}]" for c in COLUMNS],
                float_format="%.17g")
    sidecar_path(path).write_text(json.dumps({"format": "contouring-fmus reference table",
                                              "units": UNITS, "n_samples": n}))


def test_a_time_column_built_by_repeated_addition_is_read_as_k_ts(refused, tmp_path):
    # 50 511 rows (5 s) of t += 1e-4: the last deviates by about 4e-8 Ts from k Ts, which the
    # 1e-9 Ts rule refused at sample 2773 with Ts = 0.00010000000000003103 s
    t = np.cumsum(np.full(50_511, 1e-4)) - 1e-4
    t[0] = 0.0
    deviation = np.abs(t - np.arange(len(t)) * 1e-4).max() / 1e-4
    assert 1e-9 < deviation < 1e-6
    path = tmp_path / "sim.csv"
    _table_with_times(path, t)
    table = ReferenceTable.read_csv(path)
    assert table.sample_time == 1e-4
    assert np.array_equal(table.data["t"].to_numpy(), np.arange(len(t)) * 1e-4)
    out = tmp_path / "r.csv"
    refused(run_args(path, "--out", out), code=0)


def test_a_time_column_beyond_the_tolerance_is_refused_naming_the_sample(refused, tmp_path):
    t = np.arange(1000) * 1e-4
    t[417] += 1e-4 * 1e-5  # ten times the 1e-6 Ts allowed
    path = tmp_path / "slip.csv"
    _table_with_times(path, t)
    with pytest.raises(TableError, match=r"within 1e-06 Ts.*sample 417 is at"):
        ReferenceTable.read_csv(path)
    refused(run_args(path, "--out", tmp_path / "r.csv"), code=1, names=["sample 417", "uniformly"])
