"""The paper's loop as an SSP 1.0 archive: export, validation, reading back, running.

An exported ``system.ssp`` is self-contained::

    system.ssp
    ├── SystemStructure.ssd          the system: elements, connectors, connections,
    │                                parameter values, units, default experiment
    └── resources/
        ├── TrajectoryReference.fmu  carries the reference table (resources/reference.csv)
        ├── SlidingModeContour.fmu
        ├── AccelerationDOB.fmu
        ├── XYStage.fmu
        └── reference.csv.json       the table's sidecar (provenance, for the results)

What the SSD holds, and why in that form:

- one ``ssd:Component`` per block, listed in the declared Gauss-Seidel order
  (Reference, Contour, Controller, Plant; :func:`read_ssp` takes the order from there);
- typed ``ssd:Connector`` s for every input, output and parameter of each FMU
  (``ssc:Real`` with its ``unit``, ``ssc:Integer``, ``ssc:Boolean``, ``ssc:String``);
- the connections of Fig. 4, with the reference signals coming from the Reference
  component (no external inputs: every tool can run the file as it is);
- every parameter value of every component (the system's values, the FMU's start value
  for the rest) in ONE ``ssd:ParameterBinding`` per component with an inline
  ``ssv:ParameterSet``: libcosim applies only the first binding of a component;
- ``ssd:Units`` for every unit used;
- ``ssd:DefaultExperiment`` with ``startTime`` and ``stopTime`` and the communication step
  as libcosim reads it: the annotation ``com.opensimulationplatform`` with
  ``osp:Algorithm/osp:FixedStepAlgorithm baseStepSize`` (libcosim's ``ssp_parser.cpp``;
  SSP 1.0 itself has no step-size attribute).

The archive is validated against the SSP 1.0 schema that fmpy ships
(``fmpy/ssp/schema/SystemStructureDescription.xsd``) when written and when read.

:func:`read_ssp` refuses a corrupt or incomplete archive with an :class:`SSPError`
naming the element (a component whose FMU is missing, a connector the FMU does not have or
of the wrong type, a connection to an unknown connector, a parameter of the wrong type).
:func:`run_ssp` runs an archive with the project's master.
"""

from __future__ import annotations

import atexit
import contextlib
import json
import math
import shutil
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import fmpy
import numpy as np
from fmpy import read_model_description
from fmpy.model_description import ModelDescription
from lxml import etree

from components.catalogue import CATALOGUE, SAMPLE_PERIOD
from components.table import FILE_NAME
from orchestration.master import MasterError, RawResult, simulate
from orchestration.results import Results
from orchestration.slaves import SlaveError
from orchestration.system import Component, Connection, System, SystemDescriptionError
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
#: Name of the component playing the reference table.
REFERENCE_COMPONENT = "Reference"
#: File name of the table inside the TrajectoryReference FMU (``fmus/build.py``).
TABLE_IN_FMU = f"resources/{FILE_NAME}"
TABLE_SIDECAR = f"resources/{FILE_NAME}.json"
SCHEMA = Path(fmpy.__file__).resolve().parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
#: SSP connector / parameter type elements by FMI 2.0 type.
SSP_TYPES = ("Real", "Integer", "Boolean", "String")
_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


class SSPError(ValueError):
    """An SSP cannot be written, read or run; the message names the element and what was expected."""


@dataclass(frozen=True)
class Experiment:
    """The default experiment of an SSP: start and stop time [s], fixed step [s]."""

    start_time: float
    stop_time: float
    step_size: float

    @property
    def n_steps(self) -> int:
        """Number of communication steps from start to stop (the master's step counter)."""
        return round((self.stop_time - self.start_time) / self.step_size)

    @property
    def step_ns(self) -> int:
        """The step in integer nanoseconds (libcosim's time unit)."""
        return round(self.step_size * 1e9)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# -- the system with its reference source --------------------------------------------------


def ssp_system(table: ReferenceTable, contour: bool = True,
               parameters: Mapping[str, Any] | None = None) -> System:
    """The paper's loop with the reference played by a TrajectoryReference component.

    :func:`orchestration.run.build_system` (plant starting at the reference's first
    point) with the component ``Reference`` as its player, first in the execution order.

    Parameters
    ----------
    table : ReferenceTable
    contour : bool
        Contour controller on (off keeps it in the loop with ``enabled = false``).
    parameters : mapping, optional
        ``{"Plant.M.x": 0.35, "Reference.v_ahead": 0}``.  ``Reference.table`` is refused:
        the SSP plays the table its FMU carries.
    """
    from orchestration.run import build_system

    parameters = dict(parameters or {})
    if f"{REFERENCE_COMPONENT}.table" in parameters:
        raise SSPError(f"parameter {REFERENCE_COMPONENT}.table cannot be set: the SSP plays the "
                       f"table its TrajectoryReference FMU carries (give it with --reference)")
    return build_system(table, contour, parameters,
                        Component(REFERENCE_COMPONENT, "TrajectoryReference", {}))


# -- export ----------------------------------------------------------------------------------


def _fmu_name(kind: str) -> str:
    return f"resources/{kind}.fmu"


def _ssv_value(value: Any, fmi_type: str, where: str) -> str:
    """A parameter value as the text of an ``ssv:<Type> value`` attribute."""
    if fmi_type == "Real":
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise SSPError(f"{where}: expected a Real value, got {value!r}") from None
        if isinstance(value, bool) or not math.isfinite(number):
            raise SSPError(f"{where}: Real value {value!r} is not finite")
        return repr(number)
    if fmi_type == "Integer":
        try:
            number = int(value) if isinstance(value, str) else value
        except ValueError:
            number = None
        if isinstance(number, bool) or not isinstance(number, int | np.integer):
            raise SSPError(f"{where}: expected an Integer value, got {value!r}")
        return str(int(number))
    if fmi_type == "Boolean":
        if isinstance(value, str):
            value = {"true": True, "false": False, "1": True, "0": False}.get(value.lower(), value)
        if not isinstance(value, bool | np.bool_):
            raise SSPError(f"{where}: expected a Boolean value, got {value!r}")
        return "true" if value else "false"
    return str(value)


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
    """ONE ParameterBinding with every parameter of the FMU (system value or FMU start)."""
    fmu_params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    unknown = sorted(set(component.parameters) - set(fmu_params))
    if unknown:
        raise SSPError(f"component {component.name!r}: {md.modelName}.fmu has no parameter(s) "
                       f"{unknown}; it has {sorted(fmu_params)}")
    bindings = etree.SubElement(parent, _q("ssd", "ParameterBindings"))
    binding = etree.SubElement(bindings, _q("ssd", "ParameterBinding"))
    values = etree.SubElement(binding, _q("ssd", "ParameterValues"))
    pset = etree.SubElement(values, _q("ssv", "ParameterSet"), version="1.0",
                            name=f"{component.name}.parameters")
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
                     experiment: Experiment, name: str = "ContouringLoop") -> etree._Element:
    """The ``SystemStructure.ssd`` tree of ``system`` (``mds``: model description per kind).

    Raises
    ------
    SSPError
        For a connection to a port the FMU lacks, or a parameter it does not have.
    """
    root = etree.Element(_q("ssd", "SystemStructureDescription"), nsmap=NS, version="1.0",
                         name=name, generationTool="contouring-fmus orchestration.ssp")
    sys_el = etree.SubElement(root, _q("ssd", "System"), name=name,
                              description="Precise XY contouring loop of Fig. 4: reference, "
                                          "sliding-mode contour controller, acceleration "
                                          "controller with DOB, XY stage")
    elements = etree.SubElement(sys_el, _q("ssd", "Elements"))
    by_name = {c.name: c for c in system.components}
    for cname in system.order:
        comp = by_name[cname]
        md = mds[comp.kind]
        el = etree.SubElement(elements, _q("ssd", "Component"), name=comp.name,
                              type="application/x-fmu-sharedlibrary", source=_fmu_name(comp.kind),
                              implementation="CoSimulation")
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
                               startTime=repr(float(experiment.start_time)),
                               stopTime=repr(float(experiment.stop_time)))
    annotations = etree.SubElement(default, _q("ssd", "Annotations"))
    osp = etree.SubElement(annotations, _q("ssc", "Annotation"), type=OSP_ANNOTATION)
    algorithm = etree.SubElement(osp, _q("osp", "Algorithm"))
    etree.SubElement(algorithm, _q("osp", "FixedStepAlgorithm"),
                     baseStepSize=repr(float(experiment.step_size)))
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

    Builds the four FMUs (TrajectoryReference carrying ``reference``), writes and
    validates ``SystemStructure.ssd`` (see the module docstring) and packs both.

    Parameters
    ----------
    reference : ReferenceTable or path
        The reference table (``contouring trajectory`` writes one); sample time = ``step_size``.
    out : path
        The ``.ssp`` file to write (replaced atomically).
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
    SSPError, orchestration.run.RunError, SystemDescriptionError
        For a bad table, parameter or system; nothing is written then.
    """
    from fmus.build import PLAYER, build_fmus
    from orchestration.run import DEFAULT_FMU_DIR, check_reference, ensure_fmus, load_reference

    out = Path(out)
    if out.suffix.lower() != ".ssp":
        raise SSPError(f"SSP file name {str(out)!r} must end in .ssp")
    table = load_reference(reference)
    check_reference(table, step_size)
    system = ssp_system(table, contour, parameters)
    experiment = Experiment(0.0, len(table) * step_size, step_size)
    with tempfile.TemporaryDirectory(prefix="contouring-ssp-") as tmp:
        csv = table.to_csv(Path(tmp) / FILE_NAME)
        # only the player changes with the table: the other FMUs come from the build cache
        fmu_dir = ensure_fmus(DEFAULT_FMU_DIR)
        built = {kind: fmu_dir / f"{kind}.fmu" for kind in CATALOGUE}
        built.update(build_fmus(Path(tmp) / "fmus", csv, names=[PLAYER]))
        mds = {kind: read_model_description(str(path)) for kind, path in built.items()}
        root = system_structure(system, mds, experiment)
        validate_ssd(root)
        ssd = etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.with_name(out.name + ".part")
        with zipfile.ZipFile(partial, "w", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.writestr(SSD_NAME, ssd)
            for comp in system.components:
                name = _fmu_name(comp.kind)
                if name not in zf.namelist():
                    zf.write(built[comp.kind], name)
            zf.write(sidecar_path(csv), TABLE_SIDECAR)
        partial.replace(out)
    return out


# -- reading back ----------------------------------------------------------------------------


def _temp_dir() -> Path:
    path = Path(tempfile.mkdtemp(prefix="contouring-ssp-"))
    atexit.register(shutil.rmtree, path, True)
    return path


def _parse_value(text: str | None, ssv_type: str, where: str) -> Any:
    if text is None:
        raise SSPError(f"{where}: ssv:{ssv_type} has no value attribute")
    try:
        if ssv_type == "Real":
            return float(text)
        if ssv_type == "Integer":
            return int(text)
        if ssv_type == "Boolean":
            return {"true": True, "false": False, "1": True, "0": False}[text.strip()]
    except (ValueError, KeyError):
        raise SSPError(f"{where}: {text!r} is not an ssv:{ssv_type} value") from None
    return text


def _parameter_set(pset: etree._Element, variables: Mapping[str, Any], where: str) -> dict[str, Any]:
    values: dict[str, Any] = {}
    for p in pset.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        here = f"{where}, ssv:Parameter {name!r}"
        var = variables.get(name)
        if var is None or var.causality not in ("parameter", "input"):
            raise SSPError(f"{here}: the FMU has no parameter of that name; it has "
                           f"{sorted(n for n, v in variables.items() if v.causality == 'parameter')}")
        typed = [c for c in p if etree.QName(c).localname in SSP_TYPES]
        if len(typed) != 1:
            raise SSPError(f"{here}: expected one of ssv:{'/'.join(SSP_TYPES)}")
        ssv_type = etree.QName(typed[0]).localname
        if ssv_type != var.type:
            raise SSPError(f"{here}: value is ssv:{ssv_type}, the FMU variable is {var.type}")
        values[name] = _parse_value(typed[0].get("value"), ssv_type, here)
    return values


def _ssv_from(zf: zipfile.ZipFile, source: str, where: str) -> etree._Element:
    try:
        root = etree.fromstring(zf.read(source))
    except KeyError:
        raise SSPError(f"{where}: parameter file {source!r} is not in the archive") from None
    except etree.XMLSyntaxError as exc:
        raise SSPError(f"{where}: parameter file {source!r} is not XML: {exc}") from exc
    if root.tag != _q("ssv", "ParameterSet"):
        raise SSPError(f"{where}: {source!r} is not an ssv:ParameterSet")
    return root


def read_ssp(path: str | Path, unpack_dir: str | Path | None = None
             ) -> tuple[System, dict[str, Path], Experiment]:
    """Read an SSP written by :func:`export_ssp` (or by hand, following its rules).

    Parameters
    ----------
    path : path
        The ``.ssp`` archive.
    unpack_dir : path, optional
        Where to unpack the FMUs (default: a temporary directory removed at exit).

    Returns
    -------
    system : System
        Components in the order of ``ssd:Elements``, kinds from each FMU's ``modelName``,
        parameters from the (single) ParameterBinding, the connections.
    fmus : dict
        Component name -> path of its unpacked ``.fmu``.
    experiment : Experiment
        Start, stop and the fixed step (the ``osp:FixedStepAlgorithm`` annotation).

    Raises
    ------
    SSPError
        Naming the element, for a file that is not an SSP, does not validate, misses an
        FMU, has a connector the FMU lacks or of another type or kind, a connection to an
        unknown connector, a parameter of the wrong type, or no fixed step.
    """
    path = Path(path)
    if not path.is_file():
        raise SSPError(f"SSP file {str(path)!r} does not exist")
    try:
        zf = zipfile.ZipFile(path)
    except zipfile.BadZipFile:
        raise SSPError(f"{str(path)!r} is not an SSP archive (not a zip file)") from None
    with zf:
        try:
            root = etree.fromstring(zf.read(SSD_NAME))
        except KeyError:
            raise SSPError(f"{str(path)!r} has no {SSD_NAME}") from None
        except etree.XMLSyntaxError as exc:
            raise SSPError(f"{SSD_NAME} in {str(path)!r} is not well-formed XML: {exc}") from exc
        validate_ssd(root)
        unpack = Path(unpack_dir) if unpack_dir is not None else _temp_dir()
        components: list[Component] = []
        fmus: dict[str, Path] = {}
        ports: dict[str, dict[str, tuple[str, str]]] = {}
        for el in root.findall("ssd:System/ssd:Elements/*", NS):
            kind_tag = etree.QName(el).localname
            name = el.get("name")
            where = f"ssd:{kind_tag} {name!r}"
            if kind_tag != "Component":
                raise SSPError(f"{where}: only ssd:Component elements (FMUs) are supported")
            source = el.get("source")
            if el.get("type", "application/x-fmu-sharedlibrary") != "application/x-fmu-sharedlibrary":
                raise SSPError(f"{where}: type {el.get('type')!r} is not an FMU")
            target = unpack / source
            try:
                data = zf.read(source)
            except KeyError:
                raise SSPError(f"{where}: its FMU {source!r} is not in the archive") from None
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
            try:
                md = read_model_description(str(target))
            except Exception as exc:  # fmpy raises bare Exception for a broken FMU
                raise SSPError(f"{where}: {source!r} is not a readable FMU: {exc}") from exc
            if md.coSimulation is None:
                raise SSPError(f"{where}: {source!r} has no co-simulation interface")
            kind = md.modelName
            if kind not in CATALOGUE:
                raise SSPError(f"{where}: FMU model {kind!r} is none of the project's blocks "
                               f"{sorted(CATALOGUE)}")
            variables = {v.name: v for v in md.modelVariables}
            ports[name] = {}
            for conn in el.findall("ssd:Connectors/ssd:Connector", NS):
                cname, ckind = conn.get("name"), conn.get("kind")
                here = f"{where}, ssd:Connector {cname!r}"
                var = variables.get(cname)
                if var is None:
                    raise SSPError(f"{here}: {source} has no variable of that name")
                typed = [etree.QName(c).localname for c in conn
                         if etree.QName(c).namespace == NS["ssc"]]
                ctype = typed[0] if typed else None
                if ctype is not None and ctype != var.type:
                    raise SSPError(f"{here}: connector type is ssc:{ctype}, the FMU variable is "
                                   f"{var.type}")
                if ckind in ("input", "output", "parameter") and ckind != var.causality:
                    raise SSPError(f"{here}: connector kind is {ckind!r}, the FMU variable is "
                                   f"{var.causality!r}")
                ports[name][cname] = (ckind, var.type)
            parameters: dict[str, Any] = {}
            bindings = el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
            if len(bindings) > 1:
                raise SSPError(f"{where}: has {len(bindings)} ssd:ParameterBinding elements; libcosim "
                               f"applies only the first, so put all values into one")
            for b in bindings:
                sets = b.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
                if b.get("source") is not None:
                    sets.append(_ssv_from(zf, b.get("source"), where))
                for pset in sets:
                    parameters.update(_parameter_set(pset, variables, f"{where}, ParameterBinding"))
            components.append(Component(name, kind, parameters))
            fmus[name] = target
        if not components:
            raise SSPError(f"{SSD_NAME}: ssd:System has no ssd:Component")
        connections = []
        for c in root.findall("ssd:System/ssd:Connections/ssd:Connection", NS):
            src = (c.get("startElement"), c.get("startConnector"))
            dst = (c.get("endElement"), c.get("endConnector"))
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
                    raise SSPError(f"{here}: connector {el_name}.{port} is an {kind}, expected "
                                   f"an {want}")
                if vtype != "Real":
                    raise SSPError(f"{here}: connector {el_name}.{port} is {vtype}; the loop "
                                   f"connects Real signals only")
            if c.find("ssc:LinearTransformation", NS) is not None or len(c):
                raise SSPError(f"{here}: connection transformations are not supported")
            connections.append(Connection(f"{src[0]}.{src[1]}", f"{dst[0]}.{dst[1]}"))
        experiment = _experiment(root)
    try:
        system = System(tuple(components), tuple(connections), tuple(c.name for c in components))
    except SystemDescriptionError as exc:
        raise SSPError(f"{SSD_NAME}: {exc}") from exc
    return system, fmus, experiment


def _experiment(root: etree._Element) -> Experiment:
    default = root.find("ssd:DefaultExperiment", NS)
    if default is None:
        raise SSPError(f"{SSD_NAME}: no ssd:DefaultExperiment (start, stop and step are needed)")
    if default.get("stopTime") is None:
        raise SSPError(f"{SSD_NAME}: ssd:DefaultExperiment has no stopTime")
    step = default.find(f"ssd:Annotations/ssc:Annotation[@type='{OSP_ANNOTATION}']"
                        f"/osp:Algorithm/osp:FixedStepAlgorithm", NS)
    if step is None or step.get("baseStepSize") is None:
        raise SSPError(f"{SSD_NAME}: ssd:DefaultExperiment has no step size (expected the "
                       f"annotation {OSP_ANNOTATION!r} with osp:Algorithm/osp:FixedStepAlgorithm "
                       f"baseStepSize)")
    exp = Experiment(float(default.get("startTime", "0")), float(default.get("stopTime")),
                     float(step.get("baseStepSize")))
    if not (exp.step_size > 0 and math.isfinite(exp.step_size)):
        raise SSPError(f"osp:FixedStepAlgorithm baseStepSize must be a positive number of "
                       f"seconds, got {exp.step_size!r}")
    if not exp.n_steps >= 1 or abs(exp.n_steps * exp.step_size - (exp.stop_time - exp.start_time)) \
            > 1e-9 * exp.step_size * max(exp.n_steps, 1):
        raise SSPError(f"ssd:DefaultExperiment: stopTime - startTime = "
                       f"{exp.stop_time - exp.start_time!r} s is not a positive whole number of "
                       f"steps of {exp.step_size!r} s")
    return exp


def reference_table(fmus: Mapping[str, Path], system: System, ssp: str | Path | None = None
                    ) -> ReferenceTable:
    """The table the SSP's TrajectoryReference FMU plays (with the sidecar's metadata if any)."""
    players = [c.name for c in system.components if c.kind == "TrajectoryReference"]
    if len(players) != 1:
        raise SSPError(f"the SSP must have one TrajectoryReference component, found {players}")
    fmu = fmus[players[0]]
    try:
        with zipfile.ZipFile(fmu) as zf:
            text = zf.read(TABLE_IN_FMU).decode("utf-8")
    except (KeyError, zipfile.BadZipFile, ValueError) as exc:
        raise SSPError(f"ssd:Component {players[0]!r}: its FMU carries no readable "
                       f"{TABLE_IN_FMU}: {exc}") from exc
    metadata: dict[str, Any] = {}
    if ssp is not None:
        with zipfile.ZipFile(ssp) as zf, contextlib.suppress(KeyError, json.JSONDecodeError):
            metadata = json.loads(zf.read(TABLE_SIDECAR))
    try:
        return ReferenceTable.parse(text, TABLE_IN_FMU, metadata)
    except TableError as exc:
        raise SSPError(f"ssd:Component {players[0]!r}: {TABLE_IN_FMU} is not a reference table: "
                       f"{exc}") from exc


# -- running with the project's master -----------------------------------------------------


def simulate_master(system: System, fmus: Mapping[str, Path], experiment: Experiment,
                    mode: str = "gauss-seidel") -> RawResult:
    """Run an SSP's system with the project's master over the SSP's own FMUs."""
    from orchestration.fmu_slave import fmu_factory

    with tempfile.TemporaryDirectory(prefix="contouring-ssp-fmus-") as tmp:
        by_kind: dict[str, Path] = {}
        for comp in system.components:
            path = Path(fmus[comp.name]).resolve()
            if by_kind.setdefault(comp.kind, path) != path:
                raise SSPError(f"components of kind {comp.kind} use different FMUs "
                               f"({by_kind[comp.kind]}, {path}); the master takes one FMU per kind")
        for kind, path in by_kind.items():
            (Path(tmp) / f"{kind}.fmu").symlink_to(path)
        factory = fmu_factory(tmp)
        try:
            return simulate(system, {}, n_steps=experiment.n_steps, step_size=experiment.step_size,
                            mode=mode, start_time=experiment.start_time, slave_factory=factory)
        except (MasterError, SlaveError) as exc:
            raise SSPError(str(exc)) from exc


ENGINES = ("master", "libcosim")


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
        columns are the table the TrajectoryReference FMU carries.
    """
    if engine not in ENGINES:
        raise SSPError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    system, fmus, experiment = read_ssp(path)
    table = reference_table(fmus, system, path)
    if engine == "libcosim":
        from orchestration.libcosim import simulate_libcosim

        if order not in (None, "jacobi"):
            raise SSPError(f"libcosim's fixed-step algorithm is Jacobi; order {order!r} is not "
                           f"available with --engine libcosim")
        raw = simulate_libcosim(path, system, fmus, experiment)
        backend = "libcosim"
    else:
        raw = simulate_master(system, fmus, experiment, order or "gauss-seidel")
        backend = "fmi"
    return player_results(raw, table, system, backend=backend, guids=_guids(fmus), label=label,
                          engine=engine, ssp=str(path))


def player_results(raw: RawResult, table: ReferenceTable, system: System, *, backend: str,
                   guids: Mapping[str, str], label: str | None, **attrs: str) -> Results:
    """:func:`orchestration.run.to_results` of a run whose TrajectoryReference component
    played ``table``: the look-ahead is that component's, ``attrs`` go into the attrs."""
    from orchestration.run import to_results

    reference = next(c for c in system.components if c.kind == "TrajectoryReference")
    res = to_results(raw, table, system, backend=backend, guids=guids,
                     look_ahead={k: reference.parameters.get(k) for k in ("v_ahead", "a_ahead")},
                     label=label)
    res.attrs.update(attrs)
    return res


def _guids(fmus: Mapping[str, Path]) -> dict[str, str]:
    return {name: read_model_description(str(path)).guid for name, path in fmus.items()}
