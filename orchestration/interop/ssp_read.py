"""Reading an SSP archive back, checked element by element against its FMUs (:func:`read_ssp`).

The layout it expects is in :mod:`orchestration.interop.ssp`.
"""

from __future__ import annotations

import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.model_description import ModelDescription
from fmpy.ssp import ssd as fmpy_ssd
from lxml import etree

from components.catalogue import CATALOGUE
from components.parameters import ParameterError
from components.values import ValueTextError, to_value
from orchestration.engines.fmu_slave import start_parameters
from orchestration.engines.foreign import TABLE_SIDECAR
from orchestration.interop import (
    ExperimentTimes,
    check_parameters,
    open_archive,
)
from orchestration.interop.ssp import (
    FMU_TYPE,
    NS,
    OPEN_INPUTS_ANNOTATION,
    OSP_ANNOTATION,
    SSD_NAME,
    SSP_TYPES,
    TABLE_IN_SSP,
    SSPError,
    validate_ssd,
)
from orchestration.interop.units import (
    UnitDefinition,
    UnitError,
    convert,
    definition,
    fmu_units,
    same_unit,
    ssd_units,
)
from orchestration.system import Component, Connection, System, SystemDescriptionError
from orchestration.system import open_inputs as unfed_inputs
from trajectory.errors import TableError
from trajectory.table import ReferenceTable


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
    start_values : dict
        Component name -> the block parameters its FMU starts at
        (:func:`orchestration.engines.fmu_slave.start_parameters`): what a parameter the
        binding does not set runs with.
    """

    system: System
    fmus: dict[str, Path]
    times: ExperimentTimes
    table: ReferenceTable
    guids: dict[str, str]
    start_values: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: the temporary unpack directory (removed with this object) when none was given
    _tmp: Any = field(default=None, repr=False, compare=False)


def _typed_value(p: fmpy_ssd.Parameter, var: Any, where: str,
                 units: tuple[Mapping[str, UnitDefinition], Mapping[str, UnitDefinition]]) -> Any:
    """The parameter's value as the FMU variable takes it: typed, and a Real converted from
    the SSD's unit to the FMU's through both unit definitions (``300 g`` -> ``0.3 kg``)."""
    if p.type not in SSP_TYPES:
        raise SSPError(f"{where}: expected one of ssv:{'/'.join(SSP_TYPES)}, got "
                       f"{'no value' if p.type is None else 'ssv:' + p.type}")
    if p.type != var.type:
        raise SSPError(f"{where}: value is ssv:{p.type}, the FMU variable is {var.type}")
    if p.value is None:
        raise SSPError(f"{where}: ssv:{p.type} has no value attribute")
    try:
        value = to_value(p.value, p.type)
    except ValueTextError as exc:
        raise SSPError(f"{where}: {exc}") from None
    if p.type != "Real" or not p.unit or p.unit == var.unit:
        return value
    ssd_defs, fmu_defs = units
    try:
        src = definition(p.unit, ssd_defs, "the SSD's ssd:Units")
        dst = definition(var.unit, fmu_defs, "the FMU's UnitDefinitions")
        return convert(value, src, dst)
    except UnitError as exc:
        raise SSPError(f"{where}: value {p.value} {p.unit} for a variable in "
                       f"{var.unit or 'no unit'}: {exc}") from None


def _parameters(comp: fmpy_ssd.Component, variables: Mapping[str, Any], where: str,
                units: tuple[Mapping[str, UnitDefinition], Mapping[str, UnitDefinition]]
                ) -> dict[str, Any]:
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
        values[p.name] = _typed_value(p, var, here, units)
    return values


def _connector_types(root: etree._Element) -> dict[tuple[str, str], tuple[str | None, str | None]]:
    """(component, connector) -> its ssc type element and unit (fmpy's reader drops both)."""
    types: dict[tuple[str, str], tuple[str | None, str | None]] = {}
    for el in root.findall("ssd:System/ssd:Elements/ssd:Component", NS):
        for conn in el.findall("ssd:Connectors/ssd:Connector", NS):
            typed = [c for c in conn if etree.QName(c).namespace == NS["ssc"]]
            types[(el.get("name"), conn.get("name"))] = (
                (etree.QName(typed[0]).localname, typed[0].get("unit")) if typed else (None, None))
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


def _component(zf: zipfile.ZipFile, comp: Any, unpack: Path, types: Mapping[tuple[str, str], Any],
               ssd_defs: Mapping[str, UnitDefinition]
               ) -> tuple[Component, Path, ModelDescription, dict[str, tuple[str, str]]]:
    """One ``ssd:Component`` checked against its FMU: the component, FMU path, model
    description and ``connector -> (kind, type)``; a connector's unit must be the FMU
    variable's (the same definition, if not the same name)."""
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
    fmu_defs = fmu_units(md)
    ports: dict[str, tuple[str, str]] = {}
    for conn in comp.connectors:
        here = f"{where}, ssd:Connector {conn.name!r}"
        var = variables.get(conn.name)
        if var is None:
            raise SSPError(f"{here}: {comp.source} has no variable of that name")
        ctype, cunit = types.get((comp.name, conn.name), (None, None))
        if ctype is not None and ctype != var.type:
            raise SSPError(f"{here}: connector type is ssc:{ctype}, the FMU variable is {var.type}")
        if ctype == "Real" and cunit is not None and cunit != (var.unit or ""):
            _check_connector_unit(here, cunit, var, ssd_defs, fmu_defs)
        if conn.kind in ("input", "output", "parameter") and conn.kind != var.causality:
            raise SSPError(f"{here}: connector kind is {conn.kind!r}, the FMU variable is "
                           f"{var.causality!r}")
        ports[conn.name] = (conn.kind, var.type)
    return (Component(comp.name, kind, _parameters(comp, variables, where, (ssd_defs, fmu_defs))),
            target, md, ports)


def _check_connector_unit(here: str, unit: str, var: Any, ssd_defs: Mapping[str, UnitDefinition],
                          fmu_defs: Mapping[str, UnitDefinition]) -> None:
    """Refuse a connector unit that is not the FMU variable's: the master connects values
    as they are, so ``s`` for a port in ``m`` (or ``mm``: a factor) would be wrong."""
    try:
        theirs = definition(unit, ssd_defs, "the SSD's ssd:Units")
        ours = definition(var.unit, fmu_defs, "the FMU's UnitDefinitions")
    except UnitError as exc:
        raise SSPError(f"{here}: {exc}") from None
    if not same_unit(theirs, ours):
        raise SSPError(f"{here}: connector unit is {unit!r} ({theirs.dimension()}, factor "
                       f"{theirs.factor:g}), the FMU variable is in {var.unit or 'no unit'!r} "
                       f"({ours.dimension()}, factor {ours.factor:g}); connections carry values "
                       f"unconverted, so the units must agree")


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


def _check_inputs(components: Mapping[str, ModelDescription], connections: tuple[Connection, ...],
                  open_inputs: frozenset[str]) -> None:
    """Refuse an input of a block that no connection feeds, unless ``open_inputs`` names it
    (``"Plant.i.x"``): an open input holds zero, which is rarely what a deleted connection
    meant (the loop then runs open, to a mean e_n of 530 um with no word)."""
    fed = {c.dst for c in connections}
    inputs = {f"{name}.{v.name}" for name, md in components.items()
              for v in md.modelVariables if v.causality == "input"}
    unknown = sorted(open_inputs - inputs)
    if unknown:
        raise SSPError(f"open input(s) {unknown}: no such input; the inputs are {sorted(inputs)}")
    loose = sorted(inputs - fed - open_inputs)
    if loose:
        raise SSPError(f"ssd:Connections: input(s) {', '.join(loose)} not connected; connect "
                       f"{'them' if len(loose) > 1 else 'it'} or, to leave an input open on "
                       f"purpose (it then holds 0), give it as open_inputs {loose[0]}",
                       parameters=("open_inputs",))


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


def read_ssp(path: str | Path, unpack_dir: str | Path | None = None,
             open_inputs: Iterable[str] = ()) -> SSPContents:
    """Read an SSP written by :func:`export_ssp` (or by hand, following its rules).

    Parameters
    ----------
    path : path
        The ``.ssp`` archive.
    unpack_dir : path, optional
        Where to unpack the FMUs and the table (default: a temporary directory, removed
        with the returned object).
    open_inputs : iterable of str, optional
        Inputs (``"Plant.i.x"``) left unconnected on purpose, besides those the SSD
        declares open (:data:`~orchestration.interop.ssp.OPEN_INPUTS_ANNOTATION`, written
        by :func:`export_ssp` for a loop whose contour role is empty); any other input no
        connection feeds is refused.

    Returns
    -------
    SSPContents

    Raises
    ------
    SSPError
        Naming the element, for a file that is not an SSP or fails its CRC check, does not
        validate, misses an FMU or the table, has a connector the FMU lacks or of another
        type, kind or unit, a connection to an unknown connector, an input left unconnected
        (not in ``open_inputs``), a parameter of the wrong type, in a unit that does not
        convert to the FMU's, or outside its block's domain, or no fixed step.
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
        try:
            ssd_defs = ssd_units(root, NS)
        except UnitError as exc:
            raise SSPError(str(exc)) from None
        mds: dict[str, ModelDescription] = {}
        components: list[Component] = []
        fmus: dict[str, Path] = {}
        guids: dict[str, str] = {}
        starts: dict[str, dict[str, Any]] = {}
        ports: dict[str, dict[str, tuple[str, str]]] = {}
        for el in ssd.system.elements:
            if not isinstance(el, fmpy_ssd.Component):
                raise SSPError(f"ssd:Elements: {type(el).__name__} {el.name!r} is not supported; "
                               f"only ssd:Component elements (FMUs)")
            comp, fmus[el.name], md, ports[el.name] = _component(zf, el, unpack, types, ssd_defs)
            mds[el.name] = md
            components.append(comp)
            guids[el.name] = md.guid
            try:
                starts[el.name] = start_parameters(md)
            except ParameterError as exc:
                raise SSPError(f"ssd:Component {el.name!r}: a start value in the "
                               f"modelDescription.xml of its FMU: {exc}") from None
        if not components:
            raise SSPError(f"{SSD_NAME}: ssd:System has no ssd:Component")
        connections = _connections(ssd, root, ports)
        declared = {el.get("name") for el in root.findall(
            f"ssd:DefaultExperiment/ssd:Annotations/ssc:Annotation[@type='{OPEN_INPUTS_ANNOTATION}']"
            f"/cf:OpenInputs/cf:OpenInput", NS)}
        _check_inputs(mds, connections, frozenset(open_inputs) | declared)
        times = _times(root)
        table = _table(zf, unpack, times.n_steps)
    try:
        components, connections = tuple(components), tuple(connections)
        system = System(components, connections, tuple(c.name for c in components),
                        unfed_inputs(components, connections))
    except SystemDescriptionError as exc:
        raise SSPError(f"{SSD_NAME}: {exc}") from exc
    check_parameters(system, SSPError)
    return SSPContents(system, fmus, times, table, guids, starts, tmp)


