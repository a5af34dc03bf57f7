"""A corrupt or incomplete SSP is refused with a message naming the element."""

from __future__ import annotations

import zipfile

import pytest
from click.testing import CliRunner
from lxml import etree

from orchestration.cli import main
from orchestration.ssp import NS, SSD_NAME, SSPError, read_ssp

pytestmark = pytest.mark.integration


def rewrite(src, dst, edit_ssd=None, drop=()):
    """A copy of the SSP ``src`` with its SSD edited by ``edit_ssd(root)`` and members dropped."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if item.filename in drop:
                continue
            data = zin.read(item)
            if item.filename == SSD_NAME and edit_ssd is not None:
                root = etree.fromstring(data)
                edit_ssd(root)
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(item, data)
    return dst


def one(root, path):
    found = root.find(path, NS)
    assert found is not None, path
    return found


@pytest.fixture
def good(ssp_files):
    return ssp_files[True]


def test_missing_fmu(good, tmp_path):
    bad = rewrite(good, tmp_path / "bad.ssp", drop=("resources/XYStage.fmu",))
    with pytest.raises(SSPError, match=r"ssd:Component 'Plant'.*resources/XYStage.fmu.*not in the archive"):
        read_ssp(bad, tmp_path / "u")


def unknown_connector(root):
    one(root, ".//ssd:Component[@name='Plant']//ssd:Connector[@name='q.x']").set("name", "q.z")


def connector_of_wrong_type(root):
    real = one(root, ".//ssd:Component[@name='Controller']//ssd:Connector[@name='i.x']/ssc:Real")
    real.tag = f"{{{NS['ssc']}}}Boolean"
    real.attrib.pop("unit")


def parameter_of_wrong_type(root):
    real = one(root, ".//ssd:Component[@name='Plant']//ssv:Parameter[@name='M.x']/ssv:Real")
    real.tag = f"{{{NS['ssv']}}}Boolean"
    real.set("value", "true")
    real.attrib.pop("unit")


def connection_to_unknown_connector(root):
    conn = one(root, ".//ssd:Connection[@endElement='Plant'][@endConnector='i.x']")
    conn.set("endConnector", "current.x")


def no_step_size(root):
    default = one(root, "ssd:DefaultExperiment")
    default.remove(one(default, "ssd:Annotations"))


def schema_violation(root):
    one(root, ".//ssd:Connection").attrib.pop("startConnector")


EDITS = [
    (unknown_connector, r"ssd:Component 'Plant', ssd:Connector 'q.z'.*no variable"),
    (connector_of_wrong_type, r"ssd:Connector 'i.x'.*ssc:Boolean.*Real"),
    (parameter_of_wrong_type, r"'Plant'.*ssv:Parameter 'M.x'.*ssv:Boolean.*Real"),
    (connection_to_unknown_connector, r"ssd:Connection Controller.i.x -> Plant.current.x.*no connector"),
    (no_step_size, r"ssd:DefaultExperiment has no step size.*FixedStepAlgorithm"),
    (schema_violation, r"does not validate.*startConnector"),
]


@pytest.mark.parametrize(("edit", "message"), EDITS, ids=[edit.__name__ for edit, _ in EDITS])
def test_edited_ssd_is_refused(good, tmp_path, edit, message):
    bad = rewrite(good, tmp_path / "bad.ssp", edit)
    with pytest.raises(SSPError, match=message):
        read_ssp(bad, tmp_path / "u")


def test_cli_refuses_with_a_message_not_a_traceback(good, tmp_path):
    bad = rewrite(good, tmp_path / "bad.ssp", drop=("resources/AccelerationDOB.fmu",))
    for engine in ("master", "libcosim"):
        result = CliRunner().invoke(main, ["run", "--ssp", str(bad), "--engine", engine])
        assert result.exit_code == 1
        assert "ssd:Component 'Controller'" in result.output
        assert "Traceback" not in result.output
