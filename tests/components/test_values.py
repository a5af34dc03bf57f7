"""The one value codec: XML Schema spellings in, shortest round-trip texts out."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from components.parameters import ParameterError, convert
from components.values import KINDS, ValueTextError, kind_of, to_text, to_value


@pytest.mark.parametrize(("text", "kind", "value"), [
    ("0.35", "Real", 0.35), (" 1e-4 ", "Real", 1e-4), ("-2.", "Real", -2.0), (".5", "Real", 0.5),
    ("INF", "Real", math.inf), ("-INF", "Real", -math.inf),
    ("4", "Integer", 4), ("-2", "Integer", -2), ("+7", "Integer", 7),
    ("true", "Boolean", True), ("false", "Boolean", False), ("1", "Boolean", True),
    ("0", "Boolean", False), ("True", "Boolean", True), ("FALSE", "Boolean", False),
    ("derivative", "String", "derivative"), ("", "String", ""), (" a b ", "String", " a b "),
])
def test_xml_schema_spellings_are_read(text, kind, value):
    assert to_value(text, kind) == value
    assert type(to_value(text, kind)) is KINDS[kind]


def test_nan_is_read():
    assert math.isnan(to_value("NaN", "Real"))


@pytest.mark.parametrize(("value", "kind"), [
    ("yes", "Boolean"), ("on", "Boolean"), ("no", "Boolean"), ("off", "Boolean"), ("2", "Boolean"),
    ("4.0", "Integer"), ("4e0", "Integer"), ("four", "Integer"), ("1_000", "Real"), ("inf", "Real"),
    ("0x10", "Real"), ("", "Real"), (True, "Real"), (True, "Integer"), (2.5, "Integer"),
    (0.5, "Boolean"), (3, "String"), (None, "Real"), ("1", "Float64"),
])
def test_other_spellings_and_types_are_refused(value, kind):
    with pytest.raises(ValueTextError, match=kind if kind in KINDS else "kind"):
        to_value(value, kind)


@pytest.mark.parametrize(("value", "kind", "text"), [
    (0.35, "Real", "0.35"), (1e-4, "Real", "0.0001"), (4, "Real", "4.0"), (math.inf, "Real", "INF"),
    (-math.inf, "Real", "-INF"), (math.nan, "Real", "NaN"), (np.float64(0.1), "Real", "0.1"),
    (4, "Integer", "4"), (4.0, "Integer", "4"), (np.int64(-3), "Integer", "-3"),
    (True, "Boolean", "true"), (np.bool_(False), "Boolean", "false"), (1, "Boolean", "true"),
    ("velocity", "String", "velocity"),
])
def test_values_are_written(value, kind, text):
    assert to_text(value, kind) == text


@given(st.one_of(
    st.tuples(st.floats(allow_nan=False), st.just("Real")),
    st.tuples(st.integers(min_value=-2**31, max_value=2**31 - 1), st.just("Integer")),
    st.tuples(st.booleans(), st.just("Boolean")),
    st.tuples(st.text(), st.just("String")),
))
def test_text_round_trip_is_exact(value_kind):
    value, kind = value_kind
    text = to_text(value, kind)
    assert to_value(text, kind) == value
    assert to_text(to_value(text, kind), kind) == text


def test_kind_of_python_types():
    assert [kind_of(t) for t in (float, int, bool, str)] == ["Real", "Integer", "Boolean", "String"]
    with pytest.raises(ValueTextError, match="tuple"):
        kind_of(tuple)


def test_convert_uses_the_codec_and_names_the_parameter():
    assert convert("enabled", "false", bool) is False
    assert convert("n_substeps", "4", int) == 4
    with pytest.raises(ParameterError, match=r"'enabled' expects a bool.*true, false, 1 or 0.*'yes'"):
        convert("enabled", "yes", bool)
