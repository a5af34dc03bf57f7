"""Property: whatever bad SSD or SSP the reader is given, it raises only :class:`SSPError`.

Hypothesis edits the exported SSD (removes elements and attributes, gives attributes and
texts arbitrary values), flips bytes of the archive, and makes archives from scratch.  The
reader may accept an edit that is still a valid SSP (a changed description); anything
else must be an :class:`SSPError` -- never a ``KeyError``, ``AttributeError``,
``zlib.error`` or fmpy's bare ``Exception``.
"""

from __future__ import annotations

import io
import tempfile
import zipfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

from orchestration.interop.ssp import SSD_NAME, SSPError
from orchestration.interop.ssp_read import SSPContents, read_ssp

pytestmark = pytest.mark.integration

SETTINGS = settings(max_examples=40, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
#: Texts an attribute or a value may be replaced with: numbers, names, odd and empty ones.
TEXTS = st.one_of(st.sampled_from(["", "0", "-1", "1e400", "NaN", "INF", "true", "x", "../x",
                                   "resources/none.fmu", "Plant", "q.x", "Real", "input"]),
                  st.text(max_size=12))


@pytest.fixture(scope="module")
def good_bytes(ssp_files):
    return ssp_files[True].read_bytes()


def read_or_refuse(data: bytes) -> SSPContents | None:
    """Read ``data`` as an SSP: its contents, or None when refused with an SSPError."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "edited.ssp"
        path.write_bytes(data)
        try:
            return read_ssp(path, Path(tmp) / "unpacked")
        except SSPError as exc:
            assert str(exc), "an SSPError must say what is wrong"
            return None


def with_ssd(good: bytes, ssd: bytes) -> bytes:
    """The archive ``good`` with its SSD replaced by ``ssd``."""
    with tempfile.TemporaryDirectory() as tmp:
        src, dst = Path(tmp) / "good.ssp", Path(tmp) / "bad.ssp"
        src.write_bytes(good)
        with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
            for item in zin.infolist():
                zout.writestr(item, ssd if item.filename == SSD_NAME else zin.read(item))
        return dst.read_bytes()


edits = st.lists(st.tuples(st.sampled_from(["drop-element", "set-attribute", "drop-attribute",
                                            "set-text"]),
                           st.integers(min_value=0), st.integers(min_value=0), TEXTS),
                 min_size=1, max_size=3)


@SETTINGS
@given(edits=edits)
def test_edited_ssd_raises_only_ssp_errors(good_bytes, edits):
    with zipfile.ZipFile(io.BytesIO(good_bytes)) as zf:
        root = etree.fromstring(zf.read(SSD_NAME))
    for action, i, j, text in edits:
        nodes = list(root.iter())
        node = nodes[i % len(nodes)]
        if action == "drop-element" and node is not root:
            node.getparent().remove(node)
        elif action in ("set-attribute", "drop-attribute") and node.attrib:
            name = sorted(node.attrib)[j % len(node.attrib)]
            if action == "set-attribute":
                node.set(name, "".join(c for c in text if c.isprintable()))
            else:
                del node.attrib[name]
        elif action == "set-text":
            node.text = "".join(c for c in text if c.isprintable())
    read_or_refuse(with_ssd(good_bytes, etree.tostring(root)))


@SETTINGS
@given(flips=st.lists(st.tuples(st.floats(min_value=0, max_value=1, exclude_max=True),
                                st.integers(min_value=1, max_value=255)), min_size=1, max_size=4))
def test_flipped_bytes_raise_only_ssp_errors(good_bytes, flips):
    data = bytearray(good_bytes)
    for where, mask in flips:
        data[int(where * len(data))] ^= mask
    read_or_refuse(bytes(data))


@SETTINGS
@given(members=st.dictionaries(st.sampled_from([SSD_NAME, "resources/XYStage.fmu",
                                                "resources/reference.csv", "other"]),
                               st.one_of(st.binary(max_size=64),
                                         st.sampled_from([b"<a/>", b"<?xml version='1.0'?>",
                                                          b"\xff\xfe"])),
                               max_size=4),
       garbage=st.binary(max_size=64))
def test_archives_from_scratch_raise_only_ssp_errors(members, garbage):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "made.ssp"
        with zipfile.ZipFile(path, "w") as zf:
            for name, data in members.items():
                zf.writestr(name, data)
        assert read_or_refuse(path.read_bytes()) is None
    assert read_or_refuse(garbage) is None
