"""The paper's loop as an SSP 1.0 archive: export, validation, reading back, running.

An exported ``system.ssp`` is self-contained::

    system.ssp
    ├── SystemStructure.ssd          the system: elements, connectors, connections,
    │                                parameter values, units, default experiment
    └── resources/
        ├── TrajectoryReference.fmu  plays the reference table (its own resources/reference.csv)
        ├── SlidingModeContour.fmu
        ├── AccelerationDOB.fmu
        ├── XYStage.fmu
        ├── reference.csv            the same table, carried beside the FMUs for the results
        └── reference.csv.json       its sidecar (provenance, sample count)

What the SSD holds, and why in that form:

- one ``ssd:Component`` per block, listed in the declared Gauss-Seidel order
  (Reference, Contour, Controller, Plant; :func:`read_ssp` takes the order from there);
- typed ``ssd:Connector`` s for every input, output and parameter of each FMU
  (``ssc:Real`` with its ``unit``, ``ssc:Integer``, ``ssc:Boolean``, ``ssc:String``);
- the connections of Fig. 4, with the reference signals coming from the Reference
  component (no external inputs: every tool can run the file as it is);
- every parameter value of every component (the system's values, the FMU's start value
  for the rest) in ONE ``ssd:ParameterBinding`` per component with an inline
  ``ssv:ParameterSet``, and every component's set has the same name,
  :data:`PARAMETER_SET`: libcosim applies the first binding of each component (its default
  set), engines that apply a parameter set by name find every component's values under
  that one name;
- ``ssd:Units`` for every unit used;
- ``ssd:DefaultExperiment`` with ``startTime`` and ``stopTime`` and the communication step
  as libcosim reads it: the annotation ``com.opensimulationplatform`` with
  ``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize`` (libcosim's ``ssp_parser.cpp``;
  SSP 1.0 itself has no step-size attribute).  ``stopTime`` is the TrajectoryReference
  FMU's own default stop time: a tool that takes it from the FMU runs as many steps.

The archive is validated against the SSP 1.0 schema that fmpy ships
(``fmpy/ssp/schema/SystemStructureDescription.xsd``) when written and when read, and read
with fmpy's reader (:func:`fmpy.ssp.ssd.read_ssd`), plus what that reader leaves out: the
connector types, the default experiment with libcosim's step annotation, connection
transformations.  :func:`read_ssp` refuses a corrupt or incomplete archive with an
:class:`SSPError` naming the element (a member failing its CRC, a component whose FMU is
missing, a connector the FMU does not have or of the wrong type, a connection to an
unknown connector, a parameter of the wrong type or outside its block's domain).
:func:`run_ssp` runs an archive with the project's master or libcosim.
"""

from __future__ import annotations

import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import fmpy
from fmpy import read_model_description
from fmpy.model_description import ModelDescription
from fmpy.ssp import ssd as fmpy_ssd
from lxml import etree

from components.catalogue import CATALOGUE, SAMPLE_PERIOD
from components.table import FILE_NAME
from components.values import KINDS, ValueTextError, to_text, to_value
from fmus.build import PLAYER, build_fmus
from orchestration.atomic import atomic_output
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.engines.libcosim import simulate_libcosim
from orchestration.engines.master import MasterError, RawResult, simulate
from orchestration.engines.slaves import SlaveError
from orchestration.interop import (
    ExperimentTimes,
    InteropError,
    check_parameters,
    open_archive,
    player_results,
)
from orchestration.results import Results
from orchestration.run import DEFAULT_FMU_DIR, build_system, check_reference, ensure_fmus, load_reference
from orchestration.system import ENGINES, Component, Connection, System, SystemDescriptionError
from trajectory.errors import TableError
from trajectory.table import ReferenceTable, sidecar_path

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
#: The annotation type libcosim reads the fixed step size from.
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_NAME = "SystemStructure.ssd"
SYSTEM_NAME = "ContouringLoop"
#: The name of the one parameter set every component's values are in.
PARAMETER_SET = "parameters"
#: Name of the component playing the reference table.
REFERENCE_COMPONENT = "Reference"
#: The reference table the archive carries beside the FMUs, and its sidecar.
TABLE_IN_SSP = f"resources/{FILE_NAME}"
TABLE_SIDECAR = f"resources/{FILE_NAME}.json"
SCHEMA = Path(fmpy.__file__).resolve().parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
#: SSP connector / parameter type elements by FMI 2.0 type.
SSP_TYPES = tuple(KINDS)
FMU_TYPE = "application/x-fmu-sharedlibrary"
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class SSPError(InteropError):
    """An SSP cannot be written, read or run; the message names the element and what was expected."""


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# -- the system with its reference source --------------------------------------------------


def ssp_system(table: ReferenceTable, contour: bool = True,
               parameters: Mapping[str, Any] | None = None) -> System:
    """The paper's loop with the reference played by a TrajectoryReference component.

    :func:`orchestration.run.build_system` (plant starting at the reference's first
    point) with the component ``Reference`` as its player, first in the execution order.
    Every value is checked by its block's own parameter checks.

    Parameters
    ----------
    table : ReferenceTable
    contour : bool
        Contour controller on (off keeps it in the loop with ``enabled = false``).
    parameters : mapping, optional
        ``{"Plant.M.x": 0.35, "Reference.v_ahead": 0}``.  ``Reference.table`` is refused:
        the SSP plays the table its FMU carries.

    Raises
    ------
    SSPError, SystemDescriptionError
        For ``Reference.table``, an unknown parameter, or a value its block refuses.
    """
    parameters = dict(parameters or {})
    if f"{REFERENCE_COMPONENT}.table" in parameters:
        raise SSPError(f"parameter {REFERENCE_COMPONENT}.table cannot be set: the SSP plays the "
                       f"table its TrajectoryReference FMU carries (give it with --reference)")
    system = build_system(table, contour, parameters,
                          Component(REFERENCE_COMPONENT, "TrajectoryReference", {}))
    check_parameters(system, SSPError)
    return system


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
        attrs = {b: str(getattr(base, b)) for b in _BASE_UNITS if base is not None and getattr(base, b)}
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
                               f"(an SSP has no external reference feeder; use ssp_system)")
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
    return root


def validate_ssd(root: etree._Element) -> None:
    """Validate an SSD tree against fmpy's SSP 1.0 schema.

    Raises
    ------
    SSPError
        Naming each schema violation with its line and element.
    """
    schema = etree.XMLSchema(file=str(SCHEMA))
    if not schema.validate(root):
        problems = "; ".join(f"line {e.line}: {e.message}" for e in schema.error_log)
        raise SSPError(f"{SSD_NAME} does not validate against the SSP 1.0 schema: {problems}")


def export_ssp(
    reference: ReferenceTable | str | Path,
    out: str | Path,
    *,
    contour: bool = True,
    parameters: Mapping[str, Any] | None = None,
    step_size: float = SAMPLE_PERIOD,
) -> Path:
    """Write the paper's loop as a self-contained SSP 1.0 archive.

    Checks the table and every parameter value first, then builds the four FMUs
    (TrajectoryReference carrying ``reference``), writes and validates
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
    step_size : float
        Communication step [s] (1e-4 s, the 10 kHz loop).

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
    table = load_reference(reference)
    check_reference(table, step_size)
    system = ssp_system(table, contour, parameters)
    with tempfile.TemporaryDirectory(prefix="contouring-ssp-") as tmp:
        csv = table.to_csv(Path(tmp) / FILE_NAME)
        # only the player changes with the table: the other FMUs come from the build cache
        fmu_dir = ensure_fmus(DEFAULT_FMU_DIR)
        built = {kind: fmu_dir / f"{kind}.fmu" for kind in CATALOGUE}
        built.update(build_fmus(Path(tmp) / "fmus", csv, names=[PLAYER]))
        mds = {kind: read_model_description(str(path)) for kind, path in built.items()}
        # the player's own stop time (one step per sample), so the FMU and the SSP agree
        times = ExperimentTimes(0.0, float(mds["TrajectoryReference"].defaultExperiment.stopTime),
                                step_size)
        root = system_structure(system, mds, times)
        validate_ssd(root)
        ssd = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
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


# -- reading back ----------------------------------------------------------------------------


@dataclass(frozen=True)
class SSPContents:
    """What :func:`read_ssp` reads from an archive.

    Attributes
    ----------
    system : System
        Components in the order of ``ssd:Elements``, kinds from each FMU's ``modelName``,
        parameters from the (single) ParameterBinding, the connections.
    fmus : dict
        Component name -> path of its unpacked ``.fmu``.
    times : ExperimentTimes
        Start, stop and the fixed step (the ``osp:FixedStepAlgorithm`` annotation).
    table : ReferenceTable
        The reference table the archive carries beside the FMUs (the results' path).
    guids : dict
        Component name -> GUID of its FMU.
    """

    system: System
    fmus: dict[str, Path]
    times: ExperimentTimes
    table: ReferenceTable
    guids: dict[str, str]
    #: the temporary unpack directory (removed with this object) when none was given
    _tmp: Any = field(default=None, repr=False, compare=False)


def _typed_value(p: fmpy_ssd.Parameter, var: Any, where: str) -> Any:
    if p.type not in SSP_TYPES:
        raise SSPError(f"{where}: expected one of ssv:{'/'.join(SSP_TYPES)}, got "
                       f"{'no value' if p.type is None else 'ssv:' + p.type}")
    if p.type != var.type:
        raise SSPError(f"{where}: value is ssv:{p.type}, the FMU variable is {var.type}")
    if p.value is None:
        raise SSPError(f"{where}: ssv:{p.type} has no value attribute")
    try:
        return to_value(p.value, p.type)
    except ValueTextError as exc:
        raise SSPError(f"{where}: {exc}") from None


def _parameters(comp: fmpy_ssd.Component, variables: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The values of the component's one binding and one parameter set."""
    bindings = comp.parameterBindings
    if len(bindings) > 1:
        raise SSPError(f"{where}: has {len(bindings)} ssd:ParameterBinding elements; libcosim "
                       f"applies only the first, so put all values into one")
    if not bindings:
        return {}
    if bindings[0].parameterMapping:
        raise SSPError(f"{where}: ssd:ParameterMapping is not supported (give the values "
                       f"under the FMU's own parameter names)")
    sets = bindings[0].parameterValues
    if len(sets) > 1:
        raise SSPError(f"{where}: its ParameterBinding has {len(sets)} parameter sets "
                       f"({[s.name for s in sets]}); libcosim applies only the first, so put "
                       f"all values into one")
    values: dict[str, Any] = {}
    for p in sets[0].parameters if sets else ():
        here = f"{where}, ssv:Parameter {p.name!r}"
        var = variables.get(p.name)
        if var is None or var.causality not in ("parameter", "input"):
            raise SSPError(f"{here}: the FMU has no parameter of that name; it has "
                           f"{sorted(n for n, v in variables.items() if v.causality == 'parameter')}")
        values[p.name] = _typed_value(p, var, here)
    return values


def _connector_types(root: etree._Element) -> dict[tuple[str, str], str | None]:
    """(component, connector) -> its ssc type element (fmpy's reader drops the types)."""
    types: dict[tuple[str, str], str | None] = {}
    for el in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        for conn in el.findall("ssd:Connectors/ssd:Connector", NS):
            typed = [etree.QName(c).localname for c in conn if etree.QName(c).namespace == NS["ssc"]]
            types[(el.get("name"), conn.get("name"))] = typed[0] if typed else None
    return types


def _unpack(zf: zipfile.ZipFile, member: str, unpack: Path, where: str) -> Path:
    """Extract ``member`` under ``unpack`` (refusing a path that leaves it)."""
    target = (unpack / member).resolve()
    if not target.is_relative_to(unpack.resolve()):
        raise SSPError(f"{where} {member!r} points outside the archive")
    try:
        data = zf.read(member)
    except KeyError:
        raise SSPError(f"{where} {member!r} is not in the archive") from None
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_bytes(data)
    return target


def _component(zf: zipfile.ZipFile, comp: Any, unpack: Path, types: Mapping[tuple[str, str], Any]
               ) -> tuple[Component, Path, ModelDescription, dict[str, tuple[str, str]]]:
    """One ``ssd:Component`` checked against its FMU: the component, FMU path, model
    description and ``connector -> (kind, type)``."""
    where = f"ssd:Component {comp.name!r}"
    if comp.type not in (None, FMU_TYPE):
        raise SSPError(f"{where}: type {comp.type!r} is not an FMU")
    target = _unpack(zf, comp.source, unpack, f"{where}: its FMU")
    try:
        md = read_model_description(str(target))
    except Exception as exc:  # fmpy raises bare Exception for a broken FMU
        raise SSPError(f"{where}: {comp.source!r} is not a readable FMU: {exc}") from exc
    if md.coSimulation is None:
        raise SSPError(f"{where}: {comp.source!r} has no co-simulation interface")
    kind = md.modelName
    if kind not in CATALOGUE:
        raise SSPError(f"{where}: FMU model {kind!r} is none of the project's blocks {sorted(CATALOGUE)}")
    variables = {v.name: v for v in md.modelVariables}
    ports: dict[str, tuple[str, str]] = {}
    for conn in comp.connectors:
        here = f"{where}, ssd:Connector {conn.name!r}"
        var = variables.get(conn.name)
        if var is None:
            raise SSPError(f"{here}: {comp.source} has no variable of that name")
        ctype = types.get((comp.name, conn.name))
        if ctype is not None and ctype != var.type:
            raise SSPError(f"{here}: connector type is ssc:{ctype}, the FMU variable is {var.type}")
        if conn.kind in ("input", "output", "parameter") and conn.kind != var.causality:
            raise SSPError(f"{here}: connector kind is {conn.kind!r}, the FMU variable is "
                           f"{var.causality!r}")
        ports[conn.name] = (conn.kind, var.type)
    return Component(comp.name, kind, _parameters(comp, variables, where)), target, md, ports


def _connections(ssd: Any, root: etree._Element, ports: Mapping[str, Mapping[str, tuple[str, str]]]
                 ) -> tuple[Connection, ...]:
    for c in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
        if len(c):
            raise SSPError(f"ssd:Connection {c.get('startElement')}.{c.get('startConnector')} -> "
                           f"{c.get('endElement')}.{c.get('endConnector')}: connection "
                           f"transformations are not supported")
    connections = []
    for c in ssd.system.connections:
        src, dst = (c.startElement, c.startConnector), (c.endElement, c.endConnector)
        here = f"ssd:Connection {src[0]}.{src[1]} -> {dst[0]}.{dst[1]}"
        for (el_name, port), want in ((src, "output"), (dst, "input")):
            if el_name is None:
                raise SSPError(f"{here}: connections to the system's own connectors are "
                               f"not supported (give startElement and endElement)")
            if el_name not in ports:
                raise SSPError(f"{here}: no component {el_name!r}; components: {list(ports)}")
            if port not in ports[el_name]:
                raise SSPError(f"{here}: component {el_name!r} has no connector {port!r}")
            kind, vtype = ports[el_name][port]
            if kind != want:
                raise SSPError(f"{here}: connector {el_name}.{port} is an {kind}, expected an {want}")
            if vtype != "Real":
                raise SSPError(f"{here}: connector {el_name}.{port} is {vtype}; the loop "
                               f"connects Real signals only")
        connections.append(Connection(f"{src[0]}.{src[1]}", f"{dst[0]}.{dst[1]}"))
    return tuple(connections)


def _time(element: etree._Element, attribute: str, default: str | None = None) -> float:
    text = element.get(attribute, default)
    if text is None:
        raise SSPError(f"{SSD_NAME}: {etree.QName(element).localname} has no {attribute}")
    try:
        return to_value(text, "Real")
    except ValueTextError as exc:
        raise SSPError(f"{SSD_NAME}: {etree.QName(element).localname} {attribute}: {exc}") from None


def _times(root: etree._Element) -> ExperimentTimes:
    default = root.find("ssd:DefaultExperiment", NS)
    if default is None:
        raise SSPError(f"{SSD_NAME}: no ssd:DefaultExperiment (start, stop and step are needed)")
    step = default.find(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']"
                        f"/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    if step is None or step.get("baseStepSize") is None:
        raise SSPError(f"{SSD_NAME}: ssd:DefaultExperiment has no step size (expected the "
                       f"annotation {OSP_ANNOTATION!r} with osp:Algorithm/osp:FixedStepAlgorithm "
                       f"baseStepSize)")
    exp = ExperimentTimes(_time(default, "startTime", "0"), _time(default, "stopTime"),
                          _time(step, "baseStepSize"))
    if not (exp.step_size > 0 and exp.step_size < float("inf")):
        raise SSPError(f"osp:FixedStepAlgorithm baseStepSize must be a positive number of "
                       f"seconds, got {exp.step_size!r}")
    span = exp.stop_time - exp.start_time
    if not span == span or span == float("inf") or not exp.n_steps >= 1 \
            or abs(exp.n_steps * exp.step_size - span) > 1e-9 * exp.step_size * exp.n_steps:
        raise SSPError(f"ssd:DefaultExperiment: stopTime - startTime = {span!r} s is not a "
                       f"positive whole number of steps of {exp.step_size!r} s")
    return exp


def _table(zf: zipfile.ZipFile, unpack: Path, n_steps: int) -> ReferenceTable:
    where = "the reference table"
    missing = [m for m in (TABLE_IN_SSP, TABLE_SIDECAR) if m not in zf.namelist()]
    if missing:
        raise SSPError(f"the archive has no {' and no '.join(missing)}: the reference table the "
                       f"results are measured against travels beside the FMUs (export the SSP "
                       f"with `contouring export-ssp`)")
    csv = _unpack(zf, TABLE_IN_SSP, unpack, where)
    _unpack(zf, TABLE_SIDECAR, unpack, where)
    try:
        table = ReferenceTable.read_csv(csv)
    except TableError as exc:
        raise SSPError(f"{TABLE_IN_SSP} is not a reference table: {exc}") from exc
    if len(table) < n_steps:
        raise SSPError(f"{TABLE_IN_SSP} has {len(table)} samples, fewer than the "
                       f"{n_steps} steps of ssd:DefaultExperiment")
    return table


def read_ssp(path: str | Path, unpack_dir: str | Path | None = None) -> SSPContents:
    """Read an SSP written by :func:`export_ssp` (or by hand, following its rules).

    Parameters
    ----------
    path : path
        The ``.ssp`` archive.
    unpack_dir : path, optional
        Where to unpack the FMUs and the table (default: a temporary directory, removed
        with the returned object).

    Returns
    -------
    SSPContents

    Raises
    ------
    SSPError
        Naming the element, for a file that is not an SSP or fails its CRC check, does not
        validate, misses an FMU or the table, has a connector the FMU lacks or of another
        type or kind, a connection to an unknown connector, a parameter of the wrong type
        or outside its block's domain, or no fixed step.
    """
    path = Path(path)
    tmp = None
    if unpack_dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="contouring-ssp-")
        unpack_dir = tmp.name
    unpack = Path(unpack_dir)
    with open_archive(path, "SSP", SSPError) as zf:
        try:
            root = etree.fromstring(zf.read(SSD_NAME))
        except KeyError:
            raise SSPError(f"{str(path)!r} has no {SSD_NAME}") from None
        except etree.XMLSyntaxError as exc:
            raise SSPError(f"{SSD_NAME} in {str(path)!r} is not well-formed XML: {exc}") from exc
        validate_ssd(root)
        try:
            ssd = fmpy_ssd.read_ssd(str(path), validate=False)
        except Exception as exc:  # fmpy raises bare Exception (and KeyError...) for what it cannot read
            raise SSPError(f"fmpy cannot read {SSD_NAME} of {str(path)!r}: {exc}") from exc
        types = _connector_types(root)
        components: list[Component] = []
        fmus: dict[str, Path] = {}
        guids: dict[str, str] = {}
        ports: dict[str, dict[str, tuple[str, str]]] = {}
        for el in ssd.system.elements:
            if not isinstance(el, fmpy_ssd.Component):
                raise SSPError(f"ssd:Elements: {type(el).__name__} {el.name!r} is not supported; "
                               f"only ssd:Component elements (FMUs)")
            comp, fmus[el.name], md, ports[el.name] = _component(zf, el, unpack, types)
            components.append(comp)
            guids[el.name] = md.guid
        if not components:
            raise SSPError(f"{SSD_NAME}: ssd:System has no ssd:Component")
        connections = _connections(ssd, root, ports)
        times = _times(root)
        table = _table(zf, unpack, times.n_steps)
    try:
        system = System(tuple(components), tuple(connections), tuple(c.name for c in components))
    except SystemDescriptionError as exc:
        raise SSPError(f"{SSD_NAME}: {exc}") from exc
    check_parameters(system, SSPError)
    return SSPContents(system, fmus, times, table, guids, tmp)


# -- running -------------------------------------------------------------------------------


def simulate_master(contents: SSPContents, mode: str = "gauss-seidel") -> RawResult:
    """Run an SSP's system with the project's master over the SSP's own FMUs."""
    system = contents.system
    with tempfile.TemporaryDirectory(prefix="contouring-ssp-fmus-") as tmp:
        by_kind: dict[str, Path] = {}
        for comp in system.components:
            path = Path(contents.fmus[comp.name]).resolve()
            if by_kind.setdefault(comp.kind, path) != path:
                raise SSPError(f"components of kind {comp.kind} use different FMUs "
                               f"({by_kind[comp.kind]}, {path}); the master takes one FMU per kind")
        for kind, path in by_kind.items():
            (Path(tmp) / f"{kind}.fmu").symlink_to(path)
        factory = fmu_factory(tmp)
        times = contents.times
        try:
            return simulate(system, {}, n_steps=times.n_steps, step_size=times.step_size,
                            mode=mode, start_time=times.start_time, slave_factory=factory)
        except (MasterError, SlaveError) as exc:
            raise SSPError(str(exc)) from exc


def run_ssp(path: str | Path, *, engine: str = "master", order: str | None = None,
            label: str | None = None) -> Results:
    """Run an SSP archive and return the same tidy results as :func:`orchestration.run.run`.

    Parameters
    ----------
    path : path
        The ``.ssp`` file (:func:`export_ssp` writes one).
    engine : {"master", "libcosim"}
        The project's master over the SSP's FMUs, or libcosim (``libcosimpy``; its
        fixed-step algorithm is Jacobi).
    order : {"gauss-seidel", "jacobi"}, optional
        Execution mode of the master (default Gauss-Seidel, the paper's zero-delay loop);
        libcosim runs Jacobi only and refuses ``"gauss-seidel"``.
    label : str, optional
        Stored in the results' attrs.

    Returns
    -------
    Results
        ``attrs["engine"]`` names the engine, ``attrs["ssp"]`` the file; the reference
        columns are the table the archive carries.
    """
    if engine not in ENGINES:
        raise SSPError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    if engine == "libcosim" and order not in (None, "jacobi"):
        raise SSPError(f"libcosim's fixed-step algorithm is Jacobi; order {order!r} is not "
                       f"available with --engine libcosim")
    contents = read_ssp(path)
    if engine == "libcosim":
        raw = simulate_libcosim(path, contents.system, contents.fmus, contents.times)
        backend = "libcosim"
    else:
        raw = simulate_master(contents, order or "gauss-seidel")
        backend = "fmi"
    raw.guids = dict(contents.guids)
    return player_results(raw, contents.table, contents.system, backend=backend, label=label,
                          engine=engine, ssp=str(path))


def simulate_ssp_parameters(contents: SSPContents) -> fmpy_ssd.ParameterSet:
    """The SSP's parameter values as fmpy's ``simulate_ssp`` takes them (``parameter_set=``).

    ``fmpy.ssp.simulation.simulate_ssp`` ignores the SSD's ParameterBindings; it applies a
    set named ``<Component>.<parameter>`` and cannot set String variables, so those keep
    their FMU defaults (``docs/interoperability.md``).
    """
    values = fmpy_ssd.ParameterSet(name=PARAMETER_SET)
    for comp in contents.system.components:
        for name, value in comp.parameters.items():
            if not isinstance(value, str):
                values.parameters.append(fmpy_ssd.Parameter(name=f"{comp.name}.{name}", value=value))
    return values
