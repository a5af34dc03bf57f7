"""The parts of fmpy the interoperability code relies on beyond its documented API.

``pyproject.toml`` allows the fmpy versions these tests passed with.  When one fails on a
new fmpy, the code named in the test's docstring has to change before the range widens.
"""

from __future__ import annotations

import json
import zipfile

import pytest
from fmpy import read_model_description
from fmpy.container_fmu import write_configuration
from fmpy.container_fmu.config import Component as ContainerComponent
from fmpy.container_fmu.config import Configuration
from fmpy.container_fmu.config import Connection as ContainerConnection
from fmpy.model_description import CoSimulation, ModelDescription
from fmpy.ssp.ssd import read_ssd

from components.roles import ROLE_NAMES
from orchestration.engines.container import CONTAINER_CONFIG
from orchestration.interop.ssp import PARAMETER_SET
from orchestration.interop.ssp_read import read_ssp

pytestmark = pytest.mark.integration


def test_container_json_has_what_read_container_reads(container_file):
    """``orchestration.engines.container.read_container`` reads fmpy's private container.json."""
    with zipfile.ZipFile(container_file) as zf:
        config = json.loads(zf.read(CONTAINER_CONFIG))
        names = set(zf.namelist())
    assert [c["name"] for c in config["components"]] == list(ROLE_NAMES)  # every role filled
    for c in config["components"]:
        assert f"resources/{c['path']}/modelDescription.xml" in names
    assert len(config["connections"]) == 22  # Fig. 4, one entry per connection
    for c in config["connections"]:
        assert {"srcComponent", "dstComponent", "srcValueReferences", "dstValueReferences",
                "variableType"} <= set(c)
        assert len(c["srcValueReferences"]) == len(c["dstValueReferences"]) == 1
        # what the container binary expects; fmpy itself would write "Real" (next test)
        assert c["variableType"] == "Float64"


def test_fmpy_still_writes_fmi2_connection_types(ssp_files, tmp_path):
    """The workaround ``orchestration.engines.container._as_float64`` is needed while fmpy maps the
    container's variables from ``Real`` to ``Float64`` but copies a connection's type as it is."""
    contents = read_ssp(ssp_files[True], tmp_path / "unpacked")
    comps = {}
    for name in ("Contour", "Controller"):
        path = contents.fmus[name]
        comps[name] = ContainerComponent(name=name, filename=path,
                                         modelDescription=read_model_description(str(path)))
    src = next(v for v in comps["Contour"].modelDescription.modelVariables if v.name == "i_c.x")
    dst = next(v for v in comps["Controller"].modelDescription.modelVariables if v.name == "i_c.x")
    md = ModelDescription(fmiVersion="2.0", modelName="probe", instantiationToken="{0}",
                          coSimulation=CoSimulation(modelIdentifier="container_fmu",
                                                    fixedInternalStepSize=1e-4))
    config = Configuration(parallelDoStep=False, modelDescription=md,
                           components=list(comps.values()),
                           connections=[ContainerConnection(comps["Contour"], [src],
                                                            comps["Controller"], [dst])],
                           variableMappings={src: [(comps["Contour"], src)]})
    write_configuration(config, tmp_path / "container.json")
    written = json.loads((tmp_path / "container.json").read_text())
    assert written["variables"][0]["variableType"] == "Float64"
    assert written["connections"][0]["variableType"] == "Real"


def test_read_ssd_gives_what_read_ssp_uses(ssp_files):
    """``orchestration.interop.ssp_read.read_ssp`` takes elements, connectors, bindings and connections
    from fmpy's reader, and reads the connector types and the default experiment itself."""
    ssd = read_ssd(str(ssp_files[True]), validate=True)
    plant = next(e for e in ssd.system.elements if e.name == "Plant")
    assert (plant.source, plant.type) == ("resources/XYStage.fmu", "application/x-fmu-sharedlibrary")
    q = next(c for c in plant.connectors if c.name == "q.x")
    assert q.kind == "output" and not hasattr(q, "type")  # hence _connector_types
    (binding,) = plant.parameterBindings
    assert binding.parameterMapping == []
    (pset,) = binding.parameterValues
    mass = next(p for p in pset.parameters if p.name == "M.x")
    assert (pset.name, mass.type, mass.unit) == (PARAMETER_SET, "Real", "kg")
    assert isinstance(mass.value, str)  # the text: decoded by components.values
    conn = ssd.system.connections[0]
    assert {"startElement", "startConnector", "endElement", "endConnector"} <= set(vars(conn))
    assert getattr(ssd, "defaultExperiment", None) is None  # hence _times
