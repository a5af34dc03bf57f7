"""Writing the paper's loop as an SSP 1.0 archive (:func:`export_ssp`); the layout and what the
SSD holds are in :mod:`orchestration.interop.ssp`."""

from __future__ import annotations

import tempfile
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.model_description import ModelDescription
from lxml import etree

from components.catalogue import SAMPLE_PERIOD
from components.common.atomic import atomic_output
from components.common.units import BASE_UNITS
from components.roles import REFERENCE
from components.table import FILE_NAME
from components.values import ValueTextError, to_text
from orchestration.engines.cache import loop_fmus
from orchestration.engines.foreign import SYSTEM_NAME, TABLE_SIDECAR
from orchestration.engines.run_description import PLAYER_SOURCE, describe
from orchestration.interop import (
    ExperimentTimes,
)
from orchestration.interop.ssp import (
    FMU_TYPE,
    NS,
    OPEN_INPUTS_ANNOTATION,
    OSP_ANNOTATION,
    PARAMETER_SET,
    SSD_NAME,
    SSP_TYPES,
    TABLE_IN_SSP,
    SSPError,
    _q,
    validate_ssd,
)
from orchestration.system import Component, System
from trajectory.table import ReferenceTable, sidecar_path

# -- export ----------------------------------------------------------------------------------


def _fmu_name(kind: str) -> str:
    return f"resources/{kind}.fmu"


def _ssv_value(value: Any, fmi_type: str, where: str) -> str:
    """A parameter value as the text of an ``ssv:<Type> value`` attribute (finite Reals)."""
    try:
        text = to_text(value, fmi_type)
    except ValueTextError as exc:
        raise SSPError(f"{where}: {exc}") from None
    if text in ("INF", "-INF", "NaN") and fmi_type == "Real":
        raise SSPError(f"{where}: Real value {value!r} is not finite")
    return text


def _connectors(parent: etree._Element, md: ModelDescription) -> None:
    node = etree.SubElement(parent, _q("ssd", "Connectors"))
    for v in md.modelVariables:
        if v.causality not in ("input", "output", "parameter"):
            continue
        if v.type not in SSP_TYPES:
            raise SSPError(f"{md.modelName}: variable {v.name!r} has type {v.type}; "
                           f"an SSP connector takes {list(SSP_TYPES)}")
        conn = etree.SubElement(node, _q("ssd", "Connector"), name=v.name, kind=v.causality)
        if v.description:
            conn.set("description", v.description)
        typed = etree.SubElement(conn, _q("ssc", v.type))
        if v.type == "Real" and v.unit:
            typed.set("unit", v.unit)


def _binding(parent: etree._Element, component: Component, md: ModelDescription) -> None:
    """ONE ParameterBinding with every parameter of the FMU (system value or FMU start),
    in the system-wide set :data:`PARAMETER_SET`."""
    fmu_params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    unknown = sorted(set(component.parameters) - set(fmu_params))
    if unknown:
        raise SSPError(f"component {component.name!r}: {md.modelName}.fmu has no parameter(s) "
                       f"{unknown}; it has {sorted(fmu_params)}")
    bindings = etree.SubElement(parent, _q("ssd", "ParameterBindings"))
    binding = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
    values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
    pset = etree.SubElement(values, _q("ssv", "ParameterSet"), version="1.0", name=PARAMETER_SET)
    params = etree.SubElement(pset, _q("ssv", "Parameters"))
    for name, var in fmu_params.items():
        value = component.parameters.get(name, var.start)
        if value is None:
            raise SSPError(f"component {component.name!r}: parameter {name!r} has no value "
                           f"and the FMU gives no start value")
        where = f"parameter {component.name}.{name}"
        p = etree.SubElement(params, _q("ssv", "Parameter"), name=name)
        typed = etree.SubElement(p, _q("ssv", var.type), value=_ssv_value(value, var.type, where))
        if var.type == "Real" and var.unit:
            typed.set("unit", var.unit)


def _units(root: etree._Element, mds: Mapping[str, ModelDescription]) -> None:
    units: dict[str, Any] = {}
    for md in mds.values():
        for unit in md.unitDefinitions:
            units.setdefault(unit.name, unit)
        for v in md.modelVariables:
            if v.type == "Real" and v.unit and v.unit not in units:
                raise SSPError(f"{md.modelName}: unit {v.unit!r} of {v.name!r} is not in its "
                               f"UnitDefinitions")
    node = etree.SubElement(root, _q("ssd", "Units"))
    for name in sorted(units):
        base = units[name].baseUnit
        unit = etree.SubElement(node, _q("ssc", "Unit"), name=name)
        attrs = {b: str(getattr(base, b)) for b in BASE_UNITS if base is not None and getattr(base, b)}
        if base is not None and base.factor != 1.0:
            attrs["factor"] = repr(float(base.factor))
        if base is not None and base.offset != 0.0:
            attrs["offset"] = repr(float(base.offset))
        etree.SubElement(unit, _q("ssc", "BaseUnit"), attrs)


def system_structure(system: System, mds: Mapping[str, ModelDescription],
                     times: ExperimentTimes, name: str = SYSTEM_NAME) -> etree._Element:
    """The ``SystemStructure.ssd`` tree of ``system`` (``mds``: model description per kind).

    Raises
    ------
    SSPError
        For a connection to a port the FMU lacks, or a parameter it does not have.
    """
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=NS, version="1.0",
                         name=name, generationTool="contouring-fmus orchestration.interop.ssp")
    sys_el = etree.SubElement(root, _q("ssd", "System"), name=name,
                              description="Precise XY contouring loop of Fig. 4: reference, "
                                          "sliding-mode contour controller, acceleration "
                                          "controller with DOB, XY stage")
    elements = etree.SubElement(sys_el, _q("ssd", "Elements"))
    by_name = {c.name: c for c in system.components}
    for cname in system.order:
        comp = by_name[cname]
        md = mds[comp.kind]
        el = etree.SubElement(elements, _q("ssd", "Component"), name=comp.name, type=FMU_TYPE,
                              source=_fmu_name(comp.kind), implementation="CoSimulation")
        _connectors(el, md)
        _binding(el, comp, md)
    conns = etree.SubElement(sys_el, _q("ssd", "Connections"))
    for c in system.connections:
        (src_el, _, src_port), (dst_el, _, dst_port) = c.src.partition("."), c.dst.partition(".")
        for el_name, port, causality in ((src_el, src_port, "output"), (dst_el, dst_port, "input")):
            if el_name not in by_name:
                raise SSPError(f"connection {c.src} -> {c.dst}: no component {el_name!r} "
                               f"(an SSP has no external reference feeder: describe the run "
                                               f"with source='player')")
            md = mds[by_name[el_name].kind]
            if not any(v.name == port and v.causality == causality for v in md.modelVariables):
                raise SSPError(f"connection {c.src} -> {c.dst}: {md.modelName} has no {causality} "
                               f"{port!r}")
        etree.SubElement(conns, _q("ssd", "Connection"), startElement=src_el, startConnector=src_port,
                         endElement=dst_el, endConnector=dst_port)
    _units(root, {c.kind: mds[c.kind] for c in system.components})
    default = etree.SubElement(root, _q("ssd", "DefaultExperiment"),
                               startTime=repr(float(times.start_time)),
                               stopTime=repr(float(times.stop_time)))
    annotations = etree.SubElement(default, _q("ssd", "Annotations"))
    osp = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
    algorithm = etree.SubElement(osp, _q("osp", "Algorithm"))
    etree.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"),
                     baseStepSize=repr(float(times.step_size)))
    if system.open:  # declared open, so a reader knows the missing connections are meant
        annotation = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OPEN_INPUTS_ANNOTATION)
        declared = etree.SubElement(annotation, _q("cf", "OpenInputs"))  # one element: the schema's
        for name in system.open:
            etree.SubElement(declared, _q("cf", "OpenInput"), name=name)
    return root


def export_ssp(
    reference: ReferenceTable | str | Path,
    out: str | Path,
    *,
    contour: bool = True,
    parameters: Mapping[str, Any] | None = None,
    step_size: float = SAMPLE_PERIOD,
    blocks: Mapping[str, str | None] | None = None,
    native: bool = False,
) -> Path:
    """Write the paper's loop as a self-contained SSP 1.0 archive.

    Describes the run first (:func:`orchestration.engines.run_description.describe`, the
    reference played by a TrajectoryReference component: the table, every parameter
    value, the blocks' path checks), then takes the loop's FMUs
    (:func:`orchestration.engines.cache.loop_fmus`: the player built carrying
    ``reference``), writes and validates
    ``SystemStructure.ssd`` (see the module docstring) and packs them with the table.

    Parameters
    ----------
    reference : ReferenceTable or path
        The reference table (``contouring trajectory`` writes one, read with its sidecar);
        sample time = ``step_size``.
    out : path
        The ``.ssp`` file to write (complete or not at all: written under a temporary name
        and renamed).
    contour : bool
        Contour controller on; off keeps it in the loop with ``enabled = false``.
    parameters : mapping, optional
        ``{"Plant.M.x": 0.35, "Contour.k1": 5, "Reference.v_ahead": 0}``.
    blocks : mapping, optional
        The block of a role (``{"Contour": "none"}``): the SSP holds the blocks chosen.
    step_size : float
        Communication step [s] (1e-4 s, the 10 kHz loop).
    native : bool
        Pack native FMUs (:func:`fmus.native.build.build_native_fmus`: C, no Python in the
        FMUs or the host) instead of the pythonfmu ones: the same model descriptions, so
        the same SSP.

    Returns
    -------
    Path
        ``out``.

    Raises
    ------
    SSPError, orchestration.run.RunError, SystemDescriptionError, TableError
        For a bad table, parameter or system; nothing is built or written then.
    """
    out = Path(out)
    if out.suffix.lower() != ".ssp":
        raise SSPError(f"SSP file name {str(out)!r} must end in .ssp")
    description = describe(reference, contour=contour, blocks=blocks, parameters=parameters,
                           step_size=step_size, v_ahead=None, a_ahead=None,
                           source=PLAYER_SOURCE, archive=SSPError)
    system, table = description.system, description.table
    with tempfile.TemporaryDirectory(prefix="contouring-ssp-") as tmp:
        built = loop_fmus(system, table, Path(tmp) / "fmus", native=native)
        mds = {kind: read_model_description(str(path)) for kind, path in built.items()}
        # the player's own stop time (one step per sample), so the FMU and the SSP agree
        player = mds[system.component(REFERENCE).kind]
        times = ExperimentTimes(0.0, float(player.defaultExperiment.stopTime), step_size)
        root = system_structure(system, mds, times)
        validate_ssd(root)
        ssd = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
        csv = table.to_csv(Path(tmp) / FILE_NAME)  # the SSP's copy of the table, and its sidecar
        with atomic_output(out) as partial, \
                zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(SSD_NAME, ssd)
            for comp in system.components:
                name = _fmu_name(comp.kind)
                if name not in zf.namelist():
                    zf.write(built[comp.kind], name)
            zf.write(csv, TABLE_IN_SSP)
            zf.write(sidecar_path(csv), TABLE_SIDECAR)
    return out
