"""The whole loop as ONE co-simulation FMU: fmpy's container FMU over the loop's FMUs.

:func:`export_container` describes the run (:func:`orchestration.engines.run_description.describe`,
TrajectoryReference playing the table, then the blocks of the other roles), takes the loop's
FMUs (:func:`orchestration.engines.cache.loop_fmus`, the SSP export's too), then packs
its FMUs and connections with :func:`fmpy.container_fmu.cli.create_container_fmu`
(:func:`build_container`: from the system and its FMUs, no SSP written and read back).
The container

- exposes every output of every component as an output ``<Component>.<port>``
  (``Plant.q.x``, ``Contour.e_n``), with its unit;
- exposes every parameter as a parameter ``<Component>.<name>`` whose start value is the
  system's value (the container sets it on the nested FMU when it is instantiated);
- steps with a fixed internal step of 1e-4 s (``doStep`` accepts whole multiples):
  each nested FMU steps from the previous step's outputs, then the container moves the
  outputs along the connections -- the master's ``"jacobi"`` mode, at the master's time
  points ``t_k = t_0 + k h`` with the same ``h`` (fmpy's container counts steps).

:func:`run_container` runs it with :func:`fmpy.simulate_fmu` and returns the tidy
results of :func:`orchestration.run.to_results`.

The nested FMUs are pythonfmu FMUs: the host needs Python 3 (any host that runs them
singly, see ``docs/interoperability.md``).

FMI 3.0 (``fmi_version=3``): the container is an FMI 3.0 co-simulation FMU over the FMI
3.0 FMUs (fmpy's container binary loads each nested FMU by its ``fmiMajorVersion``), the
same system and parameters.
"""

from __future__ import annotations

import json
import shutil
import tempfile
import time
import uuid
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import attrs
import numpy as np
from fmpy import read_model_description, simulate_fmu
from fmpy.container_fmu.cli import create_container_fmu
from fmpy.container_fmu.config import Component as ContainerComponent
from fmpy.container_fmu.config import Configuration
from fmpy.container_fmu.config import Connection as ContainerConnection
from fmpy.model_description import (
    CoSimulation,
    DefaultExperiment,
    ModelDescription,
    ModelVariable,
    Unknown,
)

from components.catalogue import CATALOGUE, SAMPLE_PERIOD, spec
from components.common.atomic import atomic_output
from components.roles import REFERENCE
from components.table import FILE_NAME
from components.values import ValueTextError, kind_of_fmi_type, to_text, to_value
from orchestration.engines.cache import loop_fmus
from orchestration.engines.foreign import (
    FOREIGN_MODE,
    SYSTEM_NAME,
    TABLE_IN_ARCHIVE,
    TABLE_SIDECAR,
    ExperimentTimes,
    InteropError,
    check_parameters,
    open_archive,
    player_results,
)
from orchestration.engines.master import record
from orchestration.engines.run_description import PLAYER_SOURCE, describe
from orchestration.results import Results
from orchestration.system import Component, Connection, System, open_inputs
from trajectory.errors import TableError
from trajectory.table import ReferenceTable, sidecar_path

MODEL_NAME = SYSTEM_NAME
#: fmpy's (private) description of the nested FMUs and connections inside a container FMU.
CONTAINER_CONFIG = "resources/container.json"
#: Namespace of the container's GUID (derived from the nested GUIDs and the variables).
_GUID_NAMESPACE = uuid.UUID("0b5f7c1e-2d4a-5e8f-9a31-6c7d8e9fa0b1")


class ContainerError(InteropError):
    """The container FMU cannot be built, read or run; the message says what and where."""


def _as_float64(var: ModelVariable) -> ModelVariable:
    if var.type not in ("Real", "Float64"):
        raise ContainerError(f"variable {var.name!r} is {var.type}; the loop connects Real signals only")
    return attrs.evolve(var, type="Float64")


def build_container(system: System, fmus: Mapping[str, Path], table: ReferenceTable,
                    experiment: ExperimentTimes, out: str | Path, fmi_version: int = 2,
                    mds: Mapping[str, ModelDescription] | None = None) -> Path:
    """Pack a system and its FMUs (component -> ``.fmu`` of FMI version ``fmi_version``)
    with the reference table into one container FMU ``out`` (complete or not at all).

    ``mds`` are the FMUs' model descriptions by block kind when the caller has read them
    (else each is read from its FMU)."""
    out = Path(out)
    if out.suffix.lower() != ".fmu":
        raise ContainerError(f"container file name {str(out)!r} must end in .fmu")
    comps: dict[str, ContainerComponent] = {}
    variables: dict[str, dict[str, ModelVariable]] = {}
    with tempfile.TemporaryDirectory(prefix="contouring-container-") as tmp:
        stage = Path(tmp) / "fmus"
        stage.mkdir()
        for name in system.order:
            # the container unpacks each nested FMU into resources/<file stem>
            path = stage / f"{name}.fmu"
            shutil.copyfile(fmus[name], path)
            kind = system.component(name).kind
            md = mds[kind] if mds is not None else read_model_description(str(path))
            comps[name] = ContainerComponent(name=name, filename=path, modelDescription=md)
            variables[name] = {v.name: v for v in md.modelVariables}
        mvars = [ModelVariable(type="Real" if fmi_version == 2 else "Float64",
                               variability="continuous", causality="independent",
                               name="time", description="simulation time")]
        mappings: dict[ModelVariable, list] = {}
        outputs: list[Unknown] = []
        units: dict[str, Any] = {}
        for name in system.order:
            comp = system.component(name)
            for var in comps[name].modelDescription.modelVariables:
                if var.causality == "output":
                    cvar = ModelVariable(type=var.type, variability=var.variability or "continuous",
                                         causality="output", name=f"{name}.{var.name}",
                                         description=var.description, initial="calculated")
                elif var.causality == "parameter":
                    value = comp.parameters.get(var.name, var.start)
                    cvar = ModelVariable(type=var.type, variability="fixed", causality="parameter",
                                         name=f"{name}.{var.name}", description=var.description,
                                         initial="exact", start=to_text(value, kind_of_fmi_type(var.type)))
                else:
                    continue
                if var.type == "Real" and var.unit:
                    cvar.unit = var.unit
                mvars.append(cvar)
                mappings[cvar] = [(comps[name], var)]
                if cvar.causality == "output":  # no direct feedthrough: the container has no inputs
                    outputs.append(Unknown(variable=cvar, dependencies=[]))
            for unit in comps[name].modelDescription.unitDefinitions:
                units.setdefault(unit.name, unit)
        connections = []
        for c in system.connections:
            (s_el, _, s_port), (d_el, _, d_port) = c.src.partition("."), c.dst.partition(".")
            try:
                src, dst = variables[s_el][s_port], variables[d_el][d_port]
                # fmpy 0.3.32 writes a connection's FMI 2 type ("Real") where its container
                # binary expects the FMI 3 name ("Float64"); it maps the variables' types but
                # not the connections', so the connectors are given under the FMI 3 name
                connections.append(ContainerConnection(
                    comps[s_el], [_as_float64(src)], comps[d_el], [_as_float64(dst)]))
            except KeyError:
                raise ContainerError(f"connection {c.src} -> {c.dst}: no such component or "
                                     f"variable in the FMUs") from None
        token = "{" + str(uuid.uuid5(_GUID_NAMESPACE, "|".join(
            [*(comps[n].modelDescription.guid for n in system.order),
             *(f"{v.name}={v.start}" for v in mvars)]))) + "}"
        md = ModelDescription(
            fmiVersion=f"{fmi_version}.0", modelName=MODEL_NAME, instantiationToken=token,
            description="The contouring loop of Fig. 4 (reference, sliding-mode contour "
                        "controller, acceleration controller with DOB, XY stage) as one FMU: "
                        "fmpy container, Jacobi steps of 1e-4 s",
            generationTool="contouring-fmus orchestration.engines.container (fmpy container FMU)",
            variableNamingConvention="structured",
            coSimulation=CoSimulation(modelIdentifier="container_fmu",
                                      fixedInternalStepSize=experiment.step_size,
                                      canHandleVariableCommunicationStepSize=True),
            defaultExperiment=DefaultExperiment(startTime=repr(experiment.start_time),
                                                stopTime=repr(experiment.stop_time),
                                                stepSize=repr(experiment.step_size)),
            unitDefinitions=[units[u] for u in sorted(units)],
            modelVariables=mvars,
            outputs=outputs,
            initialUnknowns=[Unknown(variable=u.variable) for u in outputs],
        )
        config = Configuration(parallelDoStep=False, modelDescription=md,
                               components=[comps[n] for n in system.order],
                               connections=connections, variableMappings=mappings)
        unzip = Path(tmp) / "container"
        unzip.mkdir()
        built = Path(tmp) / "container.fmu"
        create_container_fmu(config, unzip, built)  # renames its zip into place: same folder
        if fmi_version == 3:
            _string_starts_as_elements(built)
        table_csv = table.to_csv(Path(tmp) / FILE_NAME)
        # the table beside the nested FMUs, for the results (as in the SSP)
        with zipfile.ZipFile(built, "a", compression=zipfile.ZIP_DEFLATED) as zf:
            zf.write(table_csv, TABLE_IN_ARCHIVE)
            zf.write(sidecar_path(table_csv), TABLE_SIDECAR)
        with atomic_output(out) as partial:
            shutil.copyfile(built, partial)
    return out


def _string_starts_as_elements(path: Path) -> None:
    """FMI 3.0 gives a String's start as a ``<Start value=...>`` element; fmpy 0.3.32's
    writer puts it in a ``start`` attribute, which the FMI 3.0 schema refuses."""
    with zipfile.ZipFile(path) as zf:
        entries = [(info, zf.read(info)) for info in zf.infolist()]
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for info, data in entries:
            if info.filename == "modelDescription.xml":
                root = ElementTree.fromstring(data)
                for var in root.iter("String"):
                    if "start" in var.attrib:
                        ElementTree.SubElement(var, "Start", value=var.attrib.pop("start"))
                data = ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)
            zf.writestr(info, data)


def export_container(reference: ReferenceTable | str | Path, out: str | Path, *,
                     contour: bool = True, parameters: Mapping[str, Any] | None = None,
                     step_size: float = SAMPLE_PERIOD, fmi_version: int = 2,
                     blocks: Mapping[str, str | None] | None = None, native: bool = False) -> Path:
    """Write the loop as one container FMU (see the module docstring).

    Parameters are those of :func:`orchestration.interop.ssp_write.export_ssp`: the run
    description, the FMUs (:func:`orchestration.engines.cache.loop_fmus`: the player built
    with the table, the other blocks' FMUs from the FMU cache, built if stale) and every
    parameter value are the same as in the SSP.  ``fmi_version=3`` packs the FMI 3.0 FMUs
    into an FMI 3.0 container; ``native`` the native FMUs
    (:func:`fmus.native.build.build_native_fmus`, the player too).
    """
    if fmi_version not in (2, 3):
        raise ContainerError(f"fmi_version must be 2 or 3, got {fmi_version!r}",
                             parameters=("fmi_version",))
    description = describe(reference, contour=contour, blocks=blocks, parameters=parameters,
                           step_size=step_size, v_ahead=None, a_ahead=None,
                           source=PLAYER_SOURCE, archive=ContainerError)
    system, table = description.system, description.table
    with tempfile.TemporaryDirectory(prefix="contouring-container-") as tmp:
        built = loop_fmus(system, table, Path(tmp) / "fmus", fmi_version, native)
        fmus = {c.name: built[c.kind] for c in system.components}
        mds = {kind: read_model_description(str(path)) for kind, path in built.items()}
        # the player's own stop time (one step per sample), as the SSP takes it
        stop = float(mds[system.component(REFERENCE).kind].defaultExperiment.stopTime)
        return build_container(system, fmus, table, ExperimentTimes(0.0, stop, step_size), out,
                               fmi_version, mds)


def read_container(path: str | Path) -> tuple[System, ReferenceTable, ExperimentTimes, dict[str, str]]:
    """The system, reference table, experiment times and nested GUIDs of a container FMU.

    Raises
    ------
    ContainerError
        Naming the file, for one that is missing, corrupt (CRC), or not a container FMU of
        this project (no or another ``container.json``, nested FMUs that are not the
        project's blocks, no reference table beside them), or a parameter start value
        its block refuses.
    """
    path = Path(path)
    with open_archive(path, "container FMU", ContainerError) as zf, \
            tempfile.TemporaryDirectory(prefix="contouring-container-") as tmp:
        try:
            config = json.loads(zf.read(CONTAINER_CONFIG))
        except KeyError:
            raise ContainerError(f"{str(path)!r} is not a container FMU (no "
                                 f"{CONTAINER_CONFIG})") from None
        except ValueError as exc:  # not JSON, not UTF-8
            raise ContainerError(f"{CONTAINER_CONFIG} of {str(path)!r} is not JSON: {exc}") from None
        zf.extractall(tmp)
        try:
            return _read_unpacked(Path(tmp), config)
        except InteropError:
            raise
        except Exception as exc:  # a foreign container.json (KeyError...), fmpy's bare Exception
            raise ContainerError(f"{str(path)!r} is not a container FMU of this project: "
                                 f"{type(exc).__name__}: {exc}") from exc


def _read_unpacked(tmp: Path, config: dict[str, Any]
                   ) -> tuple[System, ReferenceTable, ExperimentTimes, dict[str, str]]:
    md = read_model_description(str(tmp))
    by_vr, guids, kinds = {}, {}, {}
    for i, c in enumerate(config["components"]):
        nested = read_model_description(str(tmp / "resources" / c["path"]))
        kind = nested.modelName
        if kind not in CATALOGUE:
            raise ContainerError(f"nested FMU {c['name']!r} is {kind!r}, none of {sorted(CATALOGUE)}")
        kinds[c["name"]] = kind
        guids[c["name"]] = nested.guid
        by_vr.update({(i, v.valueReference): v.name for v in nested.modelVariables})
    try:
        table = ReferenceTable.read_csv(tmp / TABLE_IN_ARCHIVE)
    except TableError as exc:
        raise ContainerError(f"no readable reference table beside the nested FMUs ({exc}); "
                             f"build the container with `contouring fmus container`") from exc
    params: dict[str, dict[str, Any]] = {c["name"]: {} for c in config["components"]}
    for var in md.modelVariables:
        if var.causality == "parameter":
            comp, _, pname = var.name.partition(".")
            try:
                params[comp][pname] = to_value(var.start, kind_of_fmi_type(var.type))
            except ValueTextError as exc:
                raise ContainerError(f"container parameter {var.name!r}: {exc}") from None
    names = [c["name"] for c in config["components"]]
    components = tuple(Component(n, kinds[n], params[n]) for n in names)
    connections = tuple(
        Connection(f"{names[c['srcComponent']]}.{by_vr[(c['srcComponent'], s)]}",
                   f"{names[c['dstComponent']]}.{by_vr[(c['dstComponent'], d)]}")
        for c in config["connections"]
        for s, d in zip(c["srcValueReferences"], c["dstValueReferences"], strict=True)
    )
    de = md.defaultExperiment
    experiment = ExperimentTimes(float(de.startTime or 0.0), float(de.stopTime), float(de.stepSize))
    system = System(components, connections, tuple(names), open_inputs(components, connections))
    check_parameters(system, ContainerError)
    return system, table, experiment, guids


def run_container(path: str | Path, label: str | None = None) -> Results:
    """Run a container FMU with :func:`fmpy.simulate_fmu`, one output row per 1e-4 s step.

    Returns
    -------
    Results
        The same DataFrame and attrs as :func:`orchestration.run.run` (``backend =
        "fmpy-container"``, ``execution_mode = "jacobi"``).
    """
    system, table, experiment, guids = read_container(path)
    keys = [f"{name}.{port.name}" for name in system.order
            for port in spec(system.component(name).kind).outputs]
    sampled = [spec(system.component(k.partition('.')[0]).kind).sampled for k in keys]
    error = None
    t_wall = time.perf_counter()
    try:
        result = simulate_fmu(str(path), start_time=experiment.start_time,
                              stop_time=experiment.stop_time, output_interval=experiment.step_size,
                              output=keys, validate=False)
    except Exception as exc:  # fmpy raises bare Exception / FMICallException for a failed FMU
        raise ContainerError(f"the container FMU {str(path)!r} failed: {exc}") from exc
    wall = time.perf_counter() - t_wall
    rec = np.column_stack([result[k] for k in keys])
    if len(rec) != experiment.n_steps + 1:
        error = f"fmpy recorded {len(rec) - 1} of {experiment.n_steps} steps"
    raw = record(keys, rec, sampled, start_time=experiment.start_time,
                 step_size=experiment.step_size, mode=FOREIGN_MODE, wall_time=wall, error=error)
    raw.guids = guids
    return player_results(raw, table, system, backend="fmpy-container", label=label,
                          engine="fmpy-container", container=str(path))
