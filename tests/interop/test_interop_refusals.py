"""A corrupt or incomplete SSP is refused with a message naming the element; its contents
(units, connector units, every input connected) are checked against its FMUs."""

from __future__ import annotations

import math
import re
import tempfile
import zipfile
from pathlib import Path

import pytest
from click.testing import CliRunner
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from lxml import etree

from orchestration.cli import main
from orchestration.engines.container import ContainerError, export_container, run_container
from orchestration.interop import ssp_write as ssp_module
from orchestration.interop.ssp import NS, SSD_NAME, SSPError
from orchestration.interop.ssp_read import read_ssp
from orchestration.interop.ssp_write import export_ssp
from orchestration.interop.units import BASE_UNITS, UnitDefinition, UnitError, convert
from orchestration.results import Results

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


def test_missing_table_is_refused_naming_it(good, tmp_path):
    bad = rewrite(good, tmp_path / "bad.ssp", drop=("resources/reference.csv",))
    with pytest.raises(SSPError, match=r"no resources/reference\.csv.*export-ssp"):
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
    (parameter_of_wrong_type, r"Plant.*ssv:Parameter 'M.x'.*ssv:Boolean.*Real"),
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


def flipped(src, dst):
    """A copy of ``src`` with one byte in the middle (inside a member's data) inverted."""
    data = bytearray(src.read_bytes())
    data[len(data) // 2] ^= 0xFF
    dst.write_bytes(bytes(data))
    return dst


@pytest.mark.parametrize("engine", ["master", "libcosim"])
def test_byte_flipped_ssp_is_one_line_naming_the_file(good, tmp_path, engine):
    bad = flipped(good, tmp_path / "flipped.ssp")
    with pytest.raises(SSPError, match=r"flipped\.ssp.*corrupt"):
        read_ssp(bad, tmp_path / "u")
    result = CliRunner().invoke(main, ["run", "--ssp", str(bad), "--engine", engine])
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "flipped.ssp" in lines[0] and "corrupt" in lines[0], result.output
    assert result.exception is None or isinstance(result.exception, SystemExit)


@pytest.mark.parametrize("command", [["export-ssp"], ["fmus", "container"]])
@pytest.mark.parametrize(("setting", "message"), [
    ("Plant.M.x=-1", r"Plant.*'M\.x' must be > 0"),
    ("Reference.v_ahead=-1", r"Reference.*'v_ahead' must be >= 0"),
])
def test_bad_set_is_refused_before_building_and_leaves_nothing(circle_csv, tmp_path, monkeypatch,
                                                               command, setting, message):
    def no_build(*args, **kwargs):
        raise AssertionError("the FMUs were built before the parameters were checked")

    # the one helper that makes an archive's FMUs, for both the SSP and the container
    monkeypatch.setattr("orchestration.interop.ssp_write.loop_fmus", no_build)
    monkeypatch.setattr("orchestration.engines.container.loop_fmus", no_build)
    out = tmp_path / ("system.ssp" if command == ["export-ssp"] else "loop.fmu")
    result = CliRunner().invoke(main, [*command, "--reference", str(circle_csv), "--out", str(out),
                                       "--set", setting])
    assert result.exit_code == 1, result.output
    assert re.search(message, result.output), result.output
    assert len(result.output.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []  # neither the file nor a temporary


def test_failed_build_leaves_no_partial_archive(circle_csv, tmp_path, monkeypatch):
    """An SSP written halfway (the disk full while packing) leaves no file at all."""
    real_build = ssp_module.loop_fmus

    def build_then_fill_the_disk(*args, **kwargs):
        built = real_build(*args, **kwargs)

        def broken_write(self, filename, arcname=None, *a, **k):
            raise OSError(28, "No space left on device")

        monkeypatch.setattr(zipfile.ZipFile, "write", broken_write)
        return built

    out = tmp_path / "system.ssp"
    monkeypatch.setattr(ssp_module, "loop_fmus", build_then_fill_the_disk)
    with pytest.raises(OSError, match="No space"):
        export_ssp(circle_csv, out)
    assert list(tmp_path.iterdir()) == []


def test_failed_container_leaves_no_fmu(circle_csv, tmp_path, monkeypatch):
    def broken(config, unzipdir, filename):
        filename.write_bytes(b"")  # what a full disk leaves: an empty file
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("orchestration.engines.container.create_container_fmu", broken)
    out = tmp_path / "ContouringLoop.fmu"
    with pytest.raises(OSError, match="No space"):
        export_container(circle_csv, out)
    assert list(tmp_path.iterdir()) == []


def test_byte_flipped_container_is_refused_naming_the_file(container_file, tmp_path):
    bad = flipped(container_file, tmp_path / "flipped.fmu")
    with pytest.raises(ContainerError, match=r"flipped\.fmu.*corrupt"):
        run_container(bad)


def test_container_with_a_value_its_block_refuses_is_refused_before_running(container_file, tmp_path):
    """A tool that set Plant.M.x = -1 in the container: refused by XYStage's own check."""
    bad = tmp_path / "edited.fmu"
    with zipfile.ZipFile(container_file) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "modelDescription.xml":
                root = etree.fromstring(data)
                mass = one(root, "ModelVariables/ScalarVariable[@name='Plant.M.x']/Real")
                mass.set("start", "-1")
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            zout.writestr(item, data)
    with pytest.raises(ContainerError, match=r"Plant.*'M\.x' must be > 0, got -1"):
        run_container(bad)


@pytest.mark.parametrize("command", [["export-ssp"], ["fmus", "container"]])
def test_a_reference_cut_at_a_line_boundary_is_refused_before_building(refused, tmp_path, command,
                                                                        circle_reference_csv):
    csv = circle_reference_csv(0.01)
    lines = csv.read_text().splitlines()
    n = len(lines) - 1  # the samples, as the sidecar counts them
    csv.write_text("\n".join(lines[:51]) + "\n")  # the header and 50 whole rows
    out = tmp_path / ("loop.ssp" if command == ["export-ssp"] else "loop.fmu")
    refused([*command, "--reference", csv, "--out", out], code=1,
            names=[str(csv), f"holds 50 samples but its sidecar says {n}"], absent=[out])


# -- contents checked against the FMUs (issue 21): units, connector units, open inputs ------
# through `contouring run --ssp`; Hypothesis for the reader's units and connections

def mass_in(unit: str, value: str, defined: dict | None = None):
    """An SSD edit: ``Plant.M.x = value unit``, with ``defined`` as that unit's BaseUnit."""
    def edit(root):
        real = one(root, ".//ssd:Component[@name='Plant']//ssv:Parameter[@name='M.x']/ssv:Real")
        real.set("value", value)
        real.set("unit", unit)
        if defined is not None:
            units = one(root, "ssd:Units")
            node = etree.SubElement(units, f"{{{NS['ssc']}}}Unit", name=unit)
            etree.SubElement(node, f"{{{NS['ssc']}}}BaseUnit", {k: str(v) for k, v in defined.items()})
    return edit


def run_ssp_args(ssp, out, *extra):
    return ["run", "--ssp", ssp, "--quiet", "--out", out, *extra]


def test_a_value_in_grams_is_converted_to_kilograms(refused, good, tmp_path):
    ssp = rewrite(good, tmp_path / "g.ssp", mass_in("g", "300", {"kg": 1, "factor": 0.001}))
    contents = read_ssp(ssp, tmp_path / "u")
    plant = next(c for c in contents.system.components if c.name == "Plant")
    assert plant.parameters["M.x"] == pytest.approx(0.3, rel=1e-15)  # 300 g, not 300 kg
    out = tmp_path / "r.csv"
    refused(run_ssp_args(ssp, out), code=0)
    assert Results.read(out).attrs["parameters"]["Plant"]["M.x"] == pytest.approx(0.3, rel=1e-15)


@pytest.mark.parametrize(("edit", "said"), [
    (mass_in("g", "300"), ["'g' is not defined in the SSD's ssd:Units", "M.x"]),
    (mass_in("s", "300"), ["unit 's' (s) cannot be converted to 'kg' (kg)", "M.x"]),
    (mass_in("lb", "1", {"m": 1, "factor": 0.45}), ["'lb' (m) cannot be converted to 'kg'"]),
])
def test_a_value_whose_unit_does_not_convert_is_refused(refused, good, tmp_path, edit, said):
    ssp = rewrite(good, tmp_path / "bad.ssp", edit)
    out = tmp_path / "r.csv"
    refused(run_ssp_args(ssp, out), code=1, names=said, absent=[out])


def connector_in(unit: str):
    def edit(root):
        one(root, ".//ssd:Component[@name='Plant']//ssd:Connector[@name='q.x']/ssc:Real").set("unit", unit)
    return edit


@pytest.mark.parametrize(("unit", "said"), [
    ("s", "connector unit is 's' (s, factor 1), the FMU variable is in 'm' (m, factor 1)"),
    ("bogus", "unit 'bogus' is not defined in the SSD's ssd:Units"),
])
def test_a_connector_unit_other_than_the_fmu_variable_is_refused(refused, good, tmp_path, unit, said):
    ssp = rewrite(good, tmp_path / "bad.ssp", connector_in(unit))
    out = tmp_path / "r.csv"
    refused(run_ssp_args(ssp, out), code=1, names=["Plant", "q.x", said], absent=[out])


def without_current_x(root):
    conn = one(root, ".//ssd:Connection[@startElement='Controller'][@startConnector='i.x']"
                     "[@endElement='Plant'][@endConnector='i.x']")
    conn.getparent().remove(conn)


def test_an_input_left_unconnected_is_refused_naming_it(refused, good, tmp_path):
    ssp = rewrite(good, tmp_path / "open.ssp", without_current_x)
    out = tmp_path / "r.csv"
    refused(run_ssp_args(ssp, out), code=1,
            names=["input(s) Plant.i.x not connected", "--open-input Plant.i.x"], absent=[out])
    # said explicitly, it runs with the input open: no current on x, so no force, and the
    # stage's x stays where it started while y follows the circle
    refused(run_ssp_args(ssp, out, "--open-input", "Plant.i.x"), code=0)
    df = Results.read(out).df
    assert df["q_true.x"].nunique() == 1 and df["q_true.y"].nunique() > 1
    # an open input that does not exist is refused too
    refused(run_ssp_args(ssp, out, "--open-input", "Plant.i.z"), code=1,
            names=["open input(s) ['Plant.i.z']: no such input"])
    # and --open-input without --ssp is a usage error
    refused(["run", "--reference", "x.csv", "--open-input", "Plant.i.x"], code=2,
            names=["--open-input", "--ssp"])


# -- properties ----------------------------------------------------------------------------

SETTINGS = settings(max_examples=25, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
exponents = st.tuples(*(st.integers(-3, 3) for _ in BASE_UNITS))
factors = st.floats(min_value=1e-6, max_value=1e6)


@SETTINGS
@given(value=st.floats(min_value=1e-3, max_value=1e3), factor=factors, kg=st.integers(-2, 2),
       m=st.integers(-2, 2))
def test_any_mass_unit_is_converted_or_refused(good, value, factor, kg, m):
    """Any unit definition for M.x: the value SI-converted when the unit is a mass, else an
    SSPError naming the unit; never another exception, never the raw number."""
    edit = mass_in("u", repr(value), {"kg": kg, "m": m, "factor": repr(factor)})
    with tempfile.TemporaryDirectory() as tmp:
        ssp = rewrite(good, Path(tmp) / "u.ssp", edit)
        if (kg, m) == (1, 0):
            contents = read_ssp(ssp, Path(tmp) / "u")
            plant = next(c for c in contents.system.components if c.name == "Plant")
            assert plant.parameters["M.x"] == pytest.approx(factor * value, rel=1e-12)
        else:
            with pytest.raises(SSPError, match=r"unit 'u' .* cannot be converted to 'kg'"):
                read_ssp(ssp, Path(tmp) / "u")


@given(a=exponents, b=exponents, fa=factors, fb=factors, oa=st.floats(-1e3, 1e3),
       ob=st.floats(-1e3, 1e3), v=st.floats(-1e6, 1e6))
@settings(max_examples=200, deadline=None, database=None)
def test_conversion_round_trips_through_si(a, b, fa, fb, oa, ob, v):
    src, dst = UnitDefinition("a", a, fa, oa), UnitDefinition("b", b, fb, ob)
    if a != b:
        with pytest.raises(UnitError, match="cannot be converted"):
            convert(v, src, dst)
        return
    w = convert(v, src, dst)
    # the same quantity in SI either way
    assert math.isclose(fb * w + ob, fa * v + oa, rel_tol=1e-9, abs_tol=1e-6 * (abs(oa) + abs(ob) + 1))


@SETTINGS
@given(drop=st.sets(st.integers(0, 40), min_size=1, max_size=4))
def test_any_connection_removed_is_named_as_an_unconnected_input(good, drop):
    """Removing any connections: refused, naming every input they fed (and nothing else)."""
    removed = []

    def edit(root):
        conns = root.findall(".//ssd:Connections/ssd:Connection", NS)
        for i in sorted({d % len(conns) for d in drop}):
            c = conns[i]
            removed.append(f"{c.get('endElement')}.{c.get('endConnector')}")
            c.getparent().remove(c)

    with tempfile.TemporaryDirectory() as tmp:
        ssp = rewrite(good, Path(tmp) / "cut.ssp", edit)
        with pytest.raises(SSPError, match="not connected") as info:
            read_ssp(ssp, Path(tmp) / "u")
        named = str(info.value).split("input(s) ")[1].split(" not connected")[0].split(", ")
        assert sorted(named) == sorted(set(removed))
        # named as open, the same archive is read
        read_ssp(ssp, Path(tmp) / "v", open_inputs=removed)
