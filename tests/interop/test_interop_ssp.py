"""The exported SSP: schema-valid, complete, and run by the project's master like ``run``."""

from __future__ import annotations

import tomllib
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy.ssp.ssd import read_ssd
from lxml import etree

from components.catalogue import default_parameters
from components.roles import ROLE_NAMES
from orchestration.engines.cache import build_paper_fmus, start_values
from orchestration.interop.ssp import NS, PARAMETER_SET, SSD_NAME
from orchestration.interop.ssp_read import read_ssp
from orchestration.interop.ssp_run import run_ssp
from orchestration.run import run
from orchestration.system import paper_system
from orchestration.tuning.gains import origin, parameters_for

pytestmark = pytest.mark.integration


def ssd_tree(path):
    with zipfile.ZipFile(path) as zf:
        return etree.fromstring(zf.read(SSD_NAME))


def test_ssp_validates_against_fmpy_schema(ssp_file):
    ssd = read_ssd(str(ssp_file), validate=True)  # fmpy's reader with its SSP 1.0 schema
    # the paper's loop with its player fills every role, in the roles' order
    assert [e.name for e in ssd.system.elements] == list(ROLE_NAMES)
    assert {u.name for u in ssd.units} >= {"m", "m/s", "m/s2", "A", "N"}


def test_ssp_is_complete(ssp_file, contour):
    root = ssd_tree(ssp_file)
    contents = read_ssp(ssp_file)
    system, fmus, experiment = contents.system, contents.fmus, contents.times
    # the step as libcosim reads it, start and stop
    assert experiment.step_size == 1e-4 and experiment.step_ns == 100_000
    assert experiment.start_time == 0.0 and experiment.n_steps == 500
    # Fig. 4 connections: the paper system's, with the reference from the Reference FMU
    expected = {(c.src.replace("feed.", "Reference."), c.dst)
                for c in paper_system().connections}
    assert {(c.src, c.dst) for c in system.connections} == expected
    for el in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        # ONE binding with every parameter of the FMU (libcosim applies the first only)
        assert len(el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)) == 1
        from fmpy import read_model_description

        md = read_model_description(str(fmus[el.get("name")]))
        fmu_params = {v.name for v in md.modelVariables if v.causality == "parameter"}
        bound = {p.get("name") for p in el.iter(f"{{{NS['ssv']}}}Parameter")}
        assert bound == fmu_params
    q = root.find("ssd:System/ssd:Elements/ssd:Component[@name='Plant']/ssd:Connectors/"
                  "ssd:Connector[@name='q.x']/ssc:Real", NS)
    assert q.get("unit") == "m"
    enabled = root.find(".//ssd:Component[@name='Contour']//ssv:Parameter[@name='enabled']/ssv:Boolean", NS)
    assert enabled.get("value") == ("true" if contour else "false")
    assert system.component("Contour").parameters["enabled"] is contour


def test_master_runs_ssp_as_run_does(ssp_file, circle_csv, contour):
    """Gauss-Seidel over the SSP's FMUs = ``run`` with the reference fed by the master."""
    via_ssp = run_ssp(ssp_file, engine="master", order="gauss-seidel")
    direct = run(circle_csv, contour=contour, backend="fmi", order="gauss-seidel")
    assert via_ssp.complete and via_ssp.attrs["engine"] == "master"
    assert list(via_ssp.df.columns) == list(direct.df.columns)
    np.testing.assert_array_equal(via_ssp.df.to_numpy(), direct.df.to_numpy())
    assert set(via_ssp.attrs) >= set(direct.attrs)
    assert via_ssp.attrs["parameters"]["Plant"]["q0.x"] == direct.attrs["parameters"]["Plant"]["q0.x"]


def test_one_parameter_set_carries_every_value(ssp_file, contour):
    """fmpy's reader sees ONE set name for the whole system, holding every FMU parameter."""
    from fmpy import read_model_description

    ssd = read_ssd(str(ssp_file), validate=True)
    contents = read_ssp(ssp_file)
    by_set: dict[str, dict[str, str]] = {}
    for el in ssd.system.elements:
        (binding,) = el.parameterBindings  # libcosim applies the first binding only
        (pset,) = binding.parameterValues
        by_set.setdefault(pset.name, {}).update({f"{el.name}.{p.name}": p.value for p in pset.parameters})
    assert list(by_set) == [PARAMETER_SET]
    expected = {f"{name}.{v.name}" for name, path in contents.fmus.items()
                for v in read_model_description(str(path)).modelVariables if v.causality == "parameter"}
    assert set(by_set[PARAMETER_SET]) == expected
    assert by_set[PARAMETER_SET]["Contour.enabled"] == ("true" if contour else "false")


def test_reference_fmu_and_ssp_agree_on_the_stop_time(ssp_file):
    """500 samples of 1e-4 s: 500 steps, 0.05 s, whether a tool reads the SSD or the FMU."""
    from fmpy import read_model_description

    contents = read_ssp(ssp_file)
    player = read_model_description(str(contents.fmus["Reference"])).defaultExperiment
    assert float(player.stopTime) == contents.times.stop_time == 0.05
    assert round(float(player.stopTime) / float(player.stepSize)) == len(contents.table) == 500


@pytest.mark.parametrize("engine", ["master", "libcosim"])
def test_a_tuned_fmu_in_an_ssp_records_its_start_values_where_the_binding_sets_none(
        ssp_files, tmp_path, engine):
    """An SSP whose Contour FMU starts at the gains of a gains file and whose binding leaves
    those gains out: the results record the gains (the FMU's start values), not the
    catalogue's defaults, and every value the binding sets as set."""
    if engine == "libcosim":
        pytest.importorskip("libcosimpy", reason="libcosimpy not installed (extra 'libcosim')")
    smc = Path(__file__).resolve().parents[2] / "orchestration" / "data" / "gains" / "SlidingModeContour.toml"
    gains = {k.partition(".")[2]: v for k, v in tomllib.loads(smc.read_text())["gains"].items()}
    fmu = build_paper_fmus(tmp_path / "tuned", ["SlidingModeContour"], origin=origin(smc),
                           start_values=start_values(parameters_for(smc, "SlidingModeContour"))
                           )["SlidingModeContour"]

    def leave_out_the_gains(root):
        params = root.find(".//ssd:Component[@name='Contour']//ssv:Parameters", NS)
        for p in [p for p in params if p.get("name") in gains]:
            params.remove(p)

    tuned = tmp_path / "tuned.ssp"
    with zipfile.ZipFile(ssp_files[True]) as zin, zipfile.ZipFile(tuned, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == SSD_NAME:
                root = etree.fromstring(data)
                leave_out_the_gains(root)
                data = etree.tostring(root, xml_declaration=True, encoding="UTF-8")
            elif item.filename == "resources/SlidingModeContour.fmu":
                data = fmu.read_bytes()
            zout.writestr(item, data)
    res = run_ssp(tuned, engine=engine)
    assert res.complete, res.error
    recorded, sources = res.attrs["parameters"]["Contour"], res.attrs["parameter_sources"]["Contour"]
    defaults = default_parameters("SlidingModeContour")
    for parameter, value in defaults.items():
        assert recorded[parameter] == gains.get(parameter, value), parameter
        assert sources[parameter] == ("fmu start value" if parameter in gains else "set"), parameter
    assert set(res.attrs["parameter_sources"]["Plant"].values()) == {"set"}
