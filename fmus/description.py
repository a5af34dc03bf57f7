"""The model description of an FMU this project builds, and the identity of its archive.

What :mod:`fmus.build` writes into pythonfmu's FMU (and :mod:`fmus.native.build` takes
over for the native FMUs): the SI unit of every real variable as ``UnitDefinitions``
(:func:`unit_exponents`, the unit grammar), outputs without direct feedthrough and as
initial unknowns, start values in their exact text; then the archive written reproducibly
(:func:`write_zip`) with a GUID (FMI 3.0: instantiation token) derived from its content
(:func:`content_guid`), which :func:`identity_problem` checks again.
"""

from __future__ import annotations

import hashlib
import re
import uuid
import zipfile
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from xml.etree import ElementTree as ET

import pythonfmu
import pythonfmu3

from components.catalogue import spec
from components.common.errors import ContouringError
from components.common.units import SYMBOLS

_GUID_NAMESPACE = uuid.UUID("6f1c2a52-3c1e-5b0a-9d55-2a7e0c0b7f10")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

#: SI base-unit exponents of the unit symbols the blocks use (FMI 2.0 ``BaseUnit``).
BASE_UNITS: dict[str, dict[str, int]] = SYMBOLS
_FACTOR = re.compile(r"([A-Za-z]+)\^?(-?\d+)?")


class BuildError(ContouringError, RuntimeError):
    """The FMUs cannot be built; the message names the file and the problem, and
    ``parameters`` the parameters it names (Python names, for a front end's flags)."""


def unit_exponents(unit: str) -> dict[str, int]:
    """SI base-unit exponents of a unit string such as ``"m/s2"``, ``"N.s/m"`` or ``"1"``.

    Raises
    ------
    BuildError
        For a symbol not in :data:`BASE_UNITS`.
    """
    exponents: dict[str, int] = {}
    numerator, _, denominator = unit.partition("/")
    for part, sign in ((numerator, 1), (denominator, -1)):
        for factor in filter(None, part.split(".")):
            if factor == "1":
                continue
            match = _FACTOR.fullmatch(factor)
            if match is None or match.group(1) not in BASE_UNITS:
                raise BuildError(f"unit {unit!r}: unknown symbol {factor!r}; known: {sorted(BASE_UNITS)}")
            power = sign * int(match.group(2) or 1)
            for base, e in BASE_UNITS[match.group(1)].items():
                exponents[base] = exponents.get(base, 0) + power * e
    return {b: e for b, e in exponents.items() if e != 0}


# -- completing the model description ----------------------------------------------------


def _project_version() -> str:
    try:
        return metadata.version("contouring-fmus")
    except metadata.PackageNotFoundError:
        return "0+unknown"


#: Per FMI version: the builder module, its name in ``generationTool``, the model
#: description's identity attribute.
BUILDERS = {2: (pythonfmu, "PythonFMU", "guid"), 3: (pythonfmu3, "PythonFMU3", "instantiationToken")}


def _real_units(variables: ET.Element, fmi_version: int) -> dict[str, str]:
    """Name -> unit of every real variable (FMI 2.0 ``<Real>`` child, FMI 3.0 ``<Float64>``)."""
    units = {}
    for var in variables:
        real = var.find("Real") if fmi_version == 2 else (var if var.tag == "Float64" else None)
        if real is not None:
            units[var.get("name")] = real.get("unit")
    return units


def _model_structure(structure: ET.Element, variables: ET.Element, fmi_version: int) -> None:
    """Outputs with ``dependencies=""`` (no direct feedthrough); outputs as initial unknowns.

    FMI 2.0 names a variable by its 1-based index in ``ModelVariables`` (``Outputs`` and
    ``InitialUnknowns`` of ``Unknown``), FMI 3.0 by its ``valueReference`` (``Output`` and
    ``InitialUnknown`` elements).
    """
    for child in list(structure):
        structure.remove(child)
    outputs = [(index, var) for index, var in enumerate(variables, start=1)
               if var.get("causality") == "output"]
    initial = [(index, var) for index, var in outputs
               if var.get("initial") in (None, "calculated", "approx")]
    if fmi_version == 2:
        ET.SubElement(structure, "Outputs").extend(
            ET.Element("Unknown", index=str(i), dependencies="") for i, _ in outputs)
        if initial:
            ET.SubElement(structure, "InitialUnknowns").extend(
                ET.Element("Unknown", index=str(i)) for i, _ in initial)
        return
    for _, var in outputs:
        ET.SubElement(structure, "Output", valueReference=var.get("valueReference"), dependencies="")
    for _, var in initial:
        ET.SubElement(structure, "InitialUnknown", valueReference=var.get("valueReference"))


def _declare_start(variables: ET.Element, texts: Mapping[str, str], fmi_version: int) -> None:
    """Write each start value of ``texts`` in its exact text (pythonfmu writes a Real's with
    16 digits, which does not always give the float back)."""
    left = dict(texts)
    for var in variables:
        name = var.get("name")
        if name in left:
            typed = var if fmi_version == 3 else next(iter(var))  # FMI 2.0: <Real start=...>
            typed.set("start", left.pop(name))
    if left:
        raise BuildError(f"start values of {sorted(left)}: no such variable in the model description")


def complete_model_description(xml: bytes, tag: str, experiment: dict[str, float] | None,
                                fmi_version: int = 2,
                                start: Mapping[str, str] | None = None) -> ET.Element:
    root = ET.fromstring(xml)
    builder, tool, _ = BUILDERS[fmi_version]
    root.attrib.pop("generationDateAndTime", None)
    root.set("generationTool", f"{tool} {builder.__version__} + contouring-fmus fmus.build")
    root.set("version", f"{_project_version()}+{tag}")
    variables = root.find("ModelVariables")
    units = _real_units(variables, fmi_version)
    missing = [name for name, unit in units.items() if not unit]
    if missing:
        raise BuildError(f"{root.get('modelName')}: real variables without a unit: {missing}")
    if start:
        _declare_start(variables, start, fmi_version)
    cosim = root.find("CoSimulation")
    # pythonfmu3 0.3 writes "false" for every FMU: say it for each
    cosim.set("canHandleVariableCommunicationStepSize",
              "false" if spec(root.get("modelName")).fixed_step else "true")
    unit_defs = ET.Element("UnitDefinitions")
    for unit in sorted(set(units.values())):
        node = ET.SubElement(unit_defs, "Unit", name=unit)
        ET.SubElement(node, "BaseUnit", {b: str(e) for b, e in sorted(unit_exponents(unit).items())})
    root.insert(list(root).index(cosim) + 1, unit_defs)
    if experiment is not None:
        default = root.find("DefaultExperiment")
        for key, value in experiment.items():
            default.set(key, repr(float(value)))
    _model_structure(root.find("ModelStructure"), variables, fmi_version)
    return root


# -- the archive and its identity --------------------------------------------------------


def write_zip(dest: Path, entries: Mapping[str, bytes]) -> Path:
    """Write the FMU archive ``dest`` reproducibly: sorted entries, fixed timestamps, the
    binaries executable (the pythonfmu and the native builds alike)."""
    with zipfile.ZipFile(dest, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            zf.writestr(info, entries[name])
    return dest


def content_guid(root: ET.Element, entries: dict[str, bytes], identity: str) -> str:
    """The GUID (FMI 3.0: instantiation token) of a build: a UUID of the model description
    (with a zero GUID) and every other file of the FMU. ``root`` is left unchanged."""
    declared = root.get(identity)
    root.set(identity, "{00000000-0000-0000-0000-000000000000}")
    content = hashlib.sha256()
    content.update(ET.tostring(root, encoding="utf-8"))
    for name in sorted(entries):
        content.update(name.encode() + b"\0" + hashlib.sha256(entries[name]).digest())
    if declared is not None:
        root.set(identity, declared)
    return "{" + str(uuid.uuid5(_GUID_NAMESPACE, content.hexdigest())) + "}"


def fmu_parts(path: str | Path) -> tuple[dict[str, bytes], ET.Element | None, str]:
    """The files of the FMU ``path`` but its model description, the description's root
    (None when it is missing or unreadable) and the name of its identity attribute
    (``guid``, FMI 3.0 ``instantiationToken``)."""
    with zipfile.ZipFile(path) as zf:
        entries = {info.filename: zf.read(info) for info in zf.infolist() if not info.is_dir()}
    try:
        root = ET.fromstring(entries.pop("modelDescription.xml"))
    except (KeyError, ET.ParseError):
        return entries, None, "guid"
    return entries, root, "instantiationToken" if root.get("fmiVersion", "").startswith("3") else "guid"


def identity_problem(path: str | Path) -> str | None:
    """Whether the GUID of an FMU this module built is still the one of its content.

    The GUID is derived from everything in the FMU (:func:`content_guid`), so an edited
    model description or slave no longer has it, and a GUID edited by hand is not that of
    the slave it goes with. None when they agree, or the FMU was not built here (its
    ``generationTool`` does not say so: nothing to compare with).
    """
    entries, root, identity = fmu_parts(path)
    if root is None:
        return "no readable modelDescription.xml"
    if "contouring-fmus fmus.build" not in (root.get("generationTool") or ""):
        return None
    ET.indent(root)
    expected = content_guid(root, entries, identity)
    if root.get(identity) != expected:
        return (f"its {identity} {root.get(identity)} is not the one of its content ({expected}): "
                f"the model description or the slave was edited after the build")
    return None
