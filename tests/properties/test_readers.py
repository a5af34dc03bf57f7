"""Generated bad input to the readers raises only the project's own errors.

Hypothesis feeds the reference-table reader, the sweep-file reader and the ``--set``
parser with damaged and arbitrary input. Each either accepts it or raises the error type
it documents (which the CLI turns into a one-line message); never a foreign exception
(``KeyError``, ``AttributeError``, ``UnicodeDecodeError``, ...) that would surface as a
traceback.
"""

from __future__ import annotations

import contextlib
import json
import tempfile
import tomllib
from pathlib import Path

import click
import numpy as np
import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from components.parameters import ParameterError
from orchestration.cli.common import parse_sets
from orchestration.sweep import SweepError, load_sweep, parse_sweep
from orchestration.sweep.schema import TRAJECTORY_FIELDS
from orchestration.system import SystemDescriptionError, paper_system
from trajectory.table import COLUMNS, SIDECAR_FIELDS, ReferenceTable, TableError, sidecar_path

SETTINGS = settings(max_examples=150, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.too_slow])

# -- the reference table ---------------------------------------------------------------


def _good_table(path: Path) -> tuple[bytes, bytes]:
    """A small valid table written by the project itself: (CSV bytes, sidecar bytes)."""
    t = np.arange(5) * 1e-4
    data = pd.DataFrame({c: (t if c == "t" else np.linspace(0.0, 1e-3, 5)) for c in COLUMNS})
    ReferenceTable(data, {"parameters": {"feed": 0.01}}).to_csv(path)
    return path.read_bytes(), sidecar_path(path).read_bytes()


def _read(csv_bytes: bytes, side_bytes: bytes | None) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "ref.csv"
        path.write_bytes(csv_bytes)
        if side_bytes is not None:
            sidecar_path(path).write_bytes(side_bytes)
        with contextlib.suppress(TableError):
            ReferenceTable.read_csv(path)


@pytest.fixture(scope="module")
def good_table(tmp_path_factory) -> tuple[bytes, bytes]:
    return _good_table(tmp_path_factory.mktemp("table") / "ref.csv")


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12)


@SETTINGS
@given(data=st.data())
def test_a_damaged_table_csv_raises_only_table_errors(good_table, data):
    csv_bytes, side = good_table
    kind = data.draw(st.sampled_from(["cut", "flip", "junk"]))
    if kind == "cut":
        csv_bytes = csv_bytes[: data.draw(st.integers(0, len(csv_bytes)))]
    elif kind == "flip":
        i = data.draw(st.integers(0, len(csv_bytes) - 1))
        csv_bytes = csv_bytes[:i] + bytes([data.draw(st.integers(0, 255))]) + csv_bytes[i + 1:]
    else:
        csv_bytes = data.draw(st.binary(max_size=200))
    _read(csv_bytes, side)


@SETTINGS
@given(data=st.data())
def test_a_damaged_sidecar_raises_only_table_errors(good_table, data):
    csv_bytes, side = good_table
    kind = data.draw(st.sampled_from(["missing", "bytes", "json", "field"]))
    if kind == "missing":
        side = None
    elif kind == "bytes":
        side = data.draw(st.binary(max_size=200))
    elif kind == "json":
        side = json.dumps(data.draw(json_values)).encode()
    else:  # one field of the good sidecar replaced by any JSON value
        meta = json.loads(side)
        meta[data.draw(st.sampled_from(sorted(meta)))] = data.draw(json_values)
        side = json.dumps(meta).encode()
    _read(csv_bytes, side)


@SETTINGS
@given(field=st.sampled_from(SIDECAR_FIELDS), value=json_values)
def test_each_sidecar_field_is_type_checked_naming_field_and_type(good_table, field, value):
    """Any JSON value in any field the reader relies on: read, or refused naming the field and
    the JSON type expected; never a foreign exception, never a garbled message."""
    csv_bytes, side = good_table
    meta = json.loads(side)
    path, types, expected = field
    node = meta
    for key in path[:-1]:
        node = node.setdefault(key, {})
    node[path[-1]] = value
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "ref.csv"
        csv.write_bytes(csv_bytes)
        sidecar_path(csv).write_text(json.dumps(meta))
        wrong = isinstance(value, bool) or not isinstance(value, types)
        try:
            ReferenceTable.read_csv(csv)
        except TableError as exc:
            if wrong:
                assert f"{'.'.join(path)} must be {expected}, got " in str(exc), str(exc)
        else:
            assert not wrong, (path, value)


# -- the sweep file --------------------------------------------------------------------

SWEEP_KEYS = ["name", "description", "controllers", "backend", "order", "feedback", "combine",
              "samples", "seed", "timeseries", "step_size"]
AXIS_KEYS = ["parameters", "values", "factors", "start", "stop", "num", "step", "spacing",
             "uniform", "loguniform"]
PARAMETERS = ["Plant.M.x", "Contour.k1", "Controller.Kp.x", "Contour.enabled", "Plant.n_substeps",
              "feed", "trajectory.size", "laps", "Plant.Nope", "Nope.x"]
small = st.none() | st.booleans() | st.integers(-3, 12) | st.floats(-1e3, 1e3) | st.floats() \
    | st.sampled_from(["circle", "freeform", "fmi", "direct", "grid", "log", "acceleration", ""])
values = small | st.lists(small, max_size=4)


def _table_of(keys: list[str], value) -> st.SearchStrategy:
    return st.dictionaries(st.sampled_from(keys) | st.text(max_size=6), value, max_size=5)


axis = values | st.dictionaries(st.sampled_from(AXIS_KEYS), values | st.lists(
    st.sampled_from(PARAMETERS), max_size=3), max_size=4)
sweep_data = st.fixed_dictionaries({}, optional={
    "sweep": _table_of(SWEEP_KEYS, values),
    "base": st.lists(_table_of(["experiment", "image", "reference", "name", *TRAJECTORY_FIELDS],
                               values), max_size=2) | values,
    "trajectory": _table_of(list(TRAJECTORY_FIELDS), values) | values,
    "parameters": _table_of(PARAMETERS, values) | values,
    "vary": st.dictionaries(st.sampled_from(PARAMETERS) | st.text(max_size=6), axis, max_size=3)
    | values,
    "extra": values,
})


@SETTINGS
@given(data=sweep_data)
def test_any_sweep_data_raises_only_sweep_errors(data, tmp_path_factory):
    try:
        sweep = parse_sweep(data, base_dir=tmp_path_factory.getbasetemp())
    except SweepError:
        return
    assert sweep.points


VALID = {"sweep": {"name": "t", "backend": "direct", "samples": 2, "seed": 1},
         "base": [{"experiment": "circle", "laps": 1}],
         "trajectory": {"harmonics": 10},
         "parameters": {"Contour.k1": 10.0},
         "vary": {"feed": [0.01, 0.02], "Plant.M.x": {"start": 0.3, "stop": 0.6, "num": 2},
                  "mass": {"parameters": ["Plant.M.x", "Plant.M.y"], "factors": [0.5, 1.0]},
                  "Contour.C11": {"uniform": [300.0, 1200.0]}}}


def _paths(data, prefix=()):
    """Every (path, value) of nested dicts and lists."""
    yield prefix, data
    items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(data, list) else ()
    for k, v in items:
        yield from _paths(v, (*prefix, k))


@SETTINGS
@given(data=st.data())
def test_a_valid_sweep_with_one_entry_damaged_raises_only_sweep_errors(data):
    import copy

    sweep = copy.deepcopy(VALID)
    del sweep["vary"]["mass"]  # mass and Plant.M.x both move Plant.M.x: one of them at a time
    if data.draw(st.booleans()):
        sweep["vary"]["mass"] = copy.deepcopy(VALID["vary"]["mass"])
        del sweep["vary"]["Plant.M.x"]
    path, _ = data.draw(st.sampled_from([p for p in _paths(sweep) if p[0]]))
    parent = sweep
    for k in path[:-1]:
        parent = parent[k]
    if data.draw(st.booleans()):
        parent[path[-1]] = data.draw(values | axis)
    elif isinstance(parent, dict):
        parent[data.draw(st.sampled_from([*SWEEP_KEYS, *AXIS_KEYS, *PARAMETERS]))] = data.draw(values)
    with contextlib.suppress(SweepError):
        parse_sweep(sweep)


@SETTINGS
@given(text=st.text(max_size=300) | st.binary(max_size=300))
def test_any_sweep_file_raises_only_sweep_errors(text, tmp_path_factory):
    _load(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"), tmp_path_factory)


def _load(content: bytes, tmp_path_factory) -> None:
    path = Path(tempfile.mkdtemp(dir=tmp_path_factory.getbasetemp())) / "s.toml"
    path.write_bytes(content)
    with contextlib.suppress(SweepError):
        load_sweep(path)


@SETTINGS
@given(data=sweep_data)
def test_any_sweep_file_written_as_toml_raises_only_sweep_errors(data, tmp_path_factory):
    text = _toml(data)
    if text is None:
        return
    tomllib.loads(text)  # the strategy writes valid TOML; the reader gets it through the file
    _load(text.encode("utf-8"), tmp_path_factory)


def _toml(data: dict) -> str | None:
    """``data`` as TOML (only the forms the strategy makes; None where TOML has no form)."""
    def key(k):  # a TOML basic string: JSON's escapes, and DEL escaped too
        return json.dumps(k, ensure_ascii=False).replace("\x7f", "\\u007f")

    def value(v):
        if v is None:
            raise ValueError
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(v), repr(v))
        if isinstance(v, int):
            return str(v)
        if isinstance(v, str):
            return key(v)
        if isinstance(v, list):
            return "[" + ", ".join(value(x) for x in v) + "]"
        return "{" + ", ".join(f"{key(k)} = {value(x)}" for k, x in v.items()) + "}"

    try:
        return "\n".join(f"{key(k)} = {value(v)}" for k, v in data.items()) + "\n"
    except ValueError:
        return None


# -- the --set parser ------------------------------------------------------------------

set_items = st.lists(
    st.text(max_size=30)
    | st.builds(lambda k, v: f"{k}={v}", st.sampled_from(PARAMETERS) | st.text(max_size=12),
                st.text(max_size=12) | st.sampled_from(["1e30", "-1", "nan", "true", "0.3", "x"])),
    max_size=4)


@SETTINGS
@given(items=set_items)
def test_any_set_option_raises_only_usage_or_parameter_errors(items):
    try:
        values = parse_sets(tuple(items))
        paper_system().with_parameters(values)
    except (click.BadParameter, SystemDescriptionError, ParameterError):
        pass
