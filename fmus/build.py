"""Build the four FMUs: pythonfmu's builder, a content-tagged copy of ``components``, and a
completed, reproducible model description.

Steps of :func:`build_fmus`:

1. **Tag** -- a 12-hex SHA-256 tag of every source that runs inside the FMUs
   (``components/*.py``, ``fmus/_slave.py`` and the slave scripts).
2. **Vendor** -- copy those sources into a staging directory as the package
   ``contouring_fmus_<tag>`` (``components/`` and ``fmus/_slave.py``) and the slave modules
   ``<Name>_<tag>.py``, rewriting their ``from components...`` / ``from fmus...`` imports.
   pythonfmu imports every slave by module name into the host's one interpreter
   (``sys.modules``); tagged names cannot collide with the project's own ``components``,
   with another FMU, or with a build from other sources.  Every import of the vendored
   code is checked to be standard library, pythonfmu or the package itself.
3. **Build** -- :meth:`pythonfmu.FmuBuilder.build_FMU` per slave script, with the vendored
   package (and, for TrajectoryReference, the reference table as ``reference.csv``) as
   project files.
4. **Complete** -- rewrite the model description: ``UnitDefinitions`` for every unit used,
   ``ModelStructure`` with ``Outputs`` (no direct feedthrough: ``dependencies=""``) and
   ``InitialUnknowns``, ``canHandleVariableCommunicationStepSize="false"`` for the
   fixed-step controllers, the table's duration (one period per sample) and period as the
   reference's ``DefaultExperiment``, no generation date, and a GUID derived from the content; then
   write the zip with sorted entries and fixed timestamps, so a build from the same
   sources and table is byte-for-byte identical.
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import io
import math
import os
import re
import shutil
import sys
import tempfile
import uuid
import zipfile
from collections.abc import Iterable
from importlib import metadata
from pathlib import Path
from xml.etree import ElementTree as ET

import pythonfmu
from pythonfmu import FmuBuilder

import components
from components.reference import read_table
from fmus import FMU_NAMES
from fmus._slave import SAMPLE_PERIOD_PARAMETER

FMUS_DIR = Path(__file__).resolve().parent
COMPONENTS_DIR = Path(components.__file__).resolve().parent
RUNTIME = "_slave.py"
TABLE_FILE = "reference.csv"
DEFAULT_OUT = Path("build") / "fmus"
#: Package-name prefix of the vendored code inside every FMU.
PACKAGE_PREFIX = "contouring_fmus_"
_GUID_NAMESPACE = uuid.UUID("6f1c2a52-3c1e-5b0a-9d55-2a7e0c0b7f10")
_ZIP_DATE = (1980, 1, 1, 0, 0, 0)

#: SI base-unit exponents of the unit symbols the blocks use (FMI 2.0 ``BaseUnit``).
BASE_UNITS: dict[str, dict[str, int]] = {
    "kg": {"kg": 1},
    "m": {"m": 1},
    "s": {"s": 1},
    "A": {"A": 1},
    "K": {"K": 1},
    "mol": {"mol": 1},
    "cd": {"cd": 1},
    "rad": {"rad": 1},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Hz": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
}
_FACTOR = re.compile(r"([A-Za-z]+)\^?(-?\d+)?")


class BuildError(RuntimeError):
    """The FMUs cannot be built; the message names the file and the problem."""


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


# -- sources and vendoring ---------------------------------------------------------------


def _sources() -> dict[str, str]:
    """Vendored path -> text of every source that runs inside the FMUs, sorted."""
    files = {f"components/{p.name}": p for p in sorted(COMPONENTS_DIR.glob("*.py"))}
    files[f"fmus/{RUNTIME}"] = FMUS_DIR / RUNTIME
    for name in FMU_NAMES:
        files[f"{name}.py"] = FMUS_DIR / f"{name}.py"
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise BuildError(f"FMU sources missing: {missing}")
    return {key: files[key].read_text(encoding="utf-8") for key in sorted(files)}


def source_tag(sources: dict[str, str] | None = None) -> str:
    """The 12-hex content tag of the FMU sources (part of every module name in the FMUs)."""
    sources = _sources() if sources is None else sources
    digest = hashlib.sha256()
    for key, text in sources.items():
        digest.update(key.encode() + b"\0" + text.encode() + b"\0")
    return digest.hexdigest()[:12]


_IMPORT = re.compile(r"^(\s*)(from|import)\s+(components|fmus)\b")


def _rewrite(text: str, package: str, where: str) -> str:
    """Point ``from components...``/``from fmus...`` imports at the vendored package."""
    out = []
    for line_no, line in enumerate(text.splitlines(keepends=True), start=1):
        match = _IMPORT.match(line)
        if match:
            if match.group(2) == "import":
                raise BuildError(f"{where}:{line_no}: use 'from {match.group(3)}... import ...' "
                                 f"(a bare import cannot be vendored): {line.strip()}")
            line = f"{match.group(1)}from {package}.{line[match.start(3):]}"
        out.append(line)
    return "".join(out)


def _check_imports(text: str, package: str, where: str) -> None:
    """Every import of vendored code is stdlib, pythonfmu or the vendored package."""
    allowed = set(sys.stdlib_module_names) | {"pythonfmu", package, "__future__"}
    for node in ast.walk(ast.parse(text, filename=where)):
        if isinstance(node, ast.Import):
            names = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            names = [node.module or ""]
        else:
            continue
        for name in names:
            if name.split(".")[0] not in allowed:
                raise BuildError(f"{where}:{node.lineno}: the FMU code may import only the standard "
                                 f"library and pythonfmu, not {name!r}")


def _vendor(stage: Path, sources: dict[str, str], tag: str) -> Path:
    """Write the vendored package and the slave modules into ``stage``; return the package dir."""
    package = PACKAGE_PREFIX + tag
    root = stage / package
    (root / "components").mkdir(parents=True)
    (root / "fmus").mkdir()
    (root / "__init__.py").write_text(
        f'"""contouring-fmus code bundled in the FMUs (source tag {tag})."""\n', encoding="utf-8"
    )
    (root / "fmus" / "__init__.py").write_text('"""The FMU runtime."""\n', encoding="utf-8")
    for key, text in sources.items():
        new = _rewrite(text, package, key)
        _check_imports(new, package, key)
        if "/" in key:
            (root / key).write_text(new, encoding="utf-8")
        else:
            (stage / f"{Path(key).stem}_{tag}.py").write_text(new, encoding="utf-8")
    return root


# -- the default reference table ---------------------------------------------------------


def write_default_reference(path: Path, radius: float = 150e-6, feed: float = 15e-3,
                            ramp: float = 0.01, hold: float = 0.005, period: float = 1e-4) -> Path:
    """Write the default reference table: the circle of the paper's Experiment 1.

    A circle of ``radius`` [m] (150 um, Section 5.1) at the tangential speed ``feed``
    [m/s] (15 mm/s), counter-clockwise from the origin (centre ``(-radius, 0)``, so the stage
    starts on the path at rest), with raised-cosine speed ramps of ``ramp`` [s] at both ends
    and ``hold`` [s] at rest after the lap; columns of ``trajectory.table`` in SI units.
    """
    length = 2.0 * math.pi * radius
    t_end_cruise = length / feed
    total = t_end_cruise + ramp
    n = math.ceil((total + hold) / period) + 1
    lines = ["t,s,q_ref.x,q_ref.y,v_ref.x,v_ref.y,a_ref.x,a_ref.y"]
    w = math.pi / ramp
    for k in range(n):
        t = k * period
        if t < ramp:
            s = 0.5 * feed * (t - math.sin(w * t) / w)
            ds = 0.5 * feed * (1.0 - math.cos(w * t))
            dds = 0.5 * feed * w * math.sin(w * t)
        elif t < t_end_cruise:
            s = 0.5 * feed * ramp + feed * (t - ramp)
            ds, dds = feed, 0.0
        elif t < total:
            tau = t - t_end_cruise
            s = length - 0.5 * feed * ramp + 0.5 * feed * (tau + math.sin(w * tau) / w)
            ds = 0.5 * feed * (1.0 + math.cos(w * tau))
            dds = -0.5 * feed * w * math.sin(w * tau)
        else:
            s, ds, dds = length, 0.0, 0.0
        theta = s / radius
        c, si = math.cos(theta), math.sin(theta)
        row = (
            t, s, radius * (c - 1.0), radius * si, -ds * si, ds * c,
            -dds * si - ds * ds / radius * c, dds * c - ds * ds / radius * si,
        )
        lines.append(",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# -- completing the model description ----------------------------------------------------


def _project_version() -> str:
    try:
        return metadata.version("contouring-fmus")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def _complete_model_description(xml: bytes, tag: str, experiment: dict[str, float] | None) -> ET.Element:
    root = ET.fromstring(xml)
    root.attrib.pop("generationDateAndTime", None)
    root.set("generationTool", f"PythonFMU {pythonfmu.__version__} + contouring-fmus fmus.build")
    root.set("version", f"{_project_version()}+{tag}")
    variables = root.find("ModelVariables")
    units: set[str] = set()
    fixed_step = False
    for var in variables:
        real = var.find("Real")
        if real is not None:
            unit = real.get("unit")
            if not unit:
                raise BuildError(f"{root.get('modelName')}: Real variable {var.get('name')!r} has no unit")
            units.add(unit)
        if var.get("name") == SAMPLE_PERIOD_PARAMETER and var.get("causality") == "parameter":
            fixed_step = True
    cosim = root.find("CoSimulation")
    if fixed_step:
        cosim.set("canHandleVariableCommunicationStepSize", "false")
    unit_defs = ET.Element("UnitDefinitions")
    for unit in sorted(units):
        node = ET.SubElement(unit_defs, "Unit", name=unit)
        ET.SubElement(node, "BaseUnit", {b: str(e) for b, e in sorted(unit_exponents(unit).items())})
    root.insert(list(root).index(cosim) + 1, unit_defs)
    if experiment is not None:
        default = root.find("DefaultExperiment")
        for key, value in experiment.items():
            default.set(key, repr(float(value)))
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = ET.SubElement(structure, "Outputs")
    initial = ET.SubElement(structure, "InitialUnknowns")
    for index, var in enumerate(variables, start=1):
        if var.get("causality") == "output":
            ET.SubElement(outputs, "Unknown", index=str(index), dependencies="")
            if var.get("initial") in (None, "calculated", "approx"):
                ET.SubElement(initial, "Unknown", index=str(index))
    if not len(initial):
        structure.remove(initial)
    return root


def _finalize(raw: Path, dest: Path, tag: str, experiment: dict[str, float] | None) -> Path:
    """Rewrite pythonfmu's FMU ``raw`` into ``dest`` with the completed model description."""
    with zipfile.ZipFile(raw) as zf:
        entries = {info.filename: zf.read(info) for info in zf.infolist() if not info.is_dir()}
    root = _complete_model_description(entries.pop("modelDescription.xml"), tag, experiment)
    content = hashlib.sha256()
    root.set("guid", "{00000000-0000-0000-0000-000000000000}")
    ET.indent(root)
    content.update(ET.tostring(root, encoding="utf-8"))
    for name in sorted(entries):
        content.update(name.encode() + b"\0" + hashlib.sha256(entries[name]).digest())
    root.set("guid", "{" + str(uuid.uuid5(_GUID_NAMESPACE, content.hexdigest())) + "}")
    buffer = io.BytesIO()
    ET.ElementTree(root).write(buffer, encoding="UTF-8", xml_declaration=True)
    entries["modelDescription.xml"] = buffer.getvalue() + b"\n"
    with zipfile.ZipFile(dest, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=_ZIP_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if name.startswith("binaries/") else 0o644) << 16
            zf.writestr(info, entries[name])
    return dest


def _install(built: Path, dest: Path) -> Path:
    """Copy ``built`` to ``dest`` through a temporary name in ``dest``'s folder, renamed when
    whole (a full disk leaves no truncated ``.fmu`` and no ``.tmp``); mode 0644."""
    handle, name = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    os.close(handle)
    tmp = Path(name)
    try:
        shutil.copyfile(built, tmp)
        os.chmod(tmp, 0o644)
        os.replace(tmp, dest)
    finally:
        tmp.unlink(missing_ok=True)
    return dest


# -- the build ---------------------------------------------------------------------------


def build_fmus(out_dir: str | Path = DEFAULT_OUT, reference: str | Path | None = None,
               overwrite: bool = True) -> dict[str, Path]:
    """Build XYStage, AccelerationDOB, SlidingModeContour and TrajectoryReference.

    All four are built in a temporary folder first and only then moved into ``out_dir``,
    each through a temporary name renamed when whole.

    Parameters
    ----------
    out_dir : str or Path
        Directory for the ``.fmu`` files (created).
    overwrite : bool
        Replace existing FMUs of these names that differ from the new build; with False
        such an FMU (a user's, another table's, other sources') is refused with
        :class:`BuildError` before anything is written.  An identical one is left as is.
    reference : str or Path, optional
        Reference table CSV (``trajectory.table`` format) that TrajectoryReference
        carries in ``resources/reference.csv``.  Default: the circle of Experiment 1
        (:func:`write_default_reference`).

    Returns
    -------
    dict
        FMU name -> path of the built ``.fmu``.

    Raises
    ------
    BuildError
        If a source is missing or imports something the FMU cannot carry, or (with
        ``overwrite=False``) an FMU in ``out_dir`` would be replaced.
    components.reference.TableFormatError
        If ``reference`` is not a playable table.
    """
    out_dir = Path(out_dir)
    sources = _sources()
    tag = source_tag(sources)
    built: dict[str, Path] = {}
    with tempfile.TemporaryDirectory(prefix="contouring-fmus-build-") as tmp:
        stage = Path(tmp) / "stage"
        stage.mkdir()
        package_dir = _vendor(stage, sources, tag)
        table_dir = Path(tmp) / "table"
        table_dir.mkdir()
        table = table_dir / TABLE_FILE
        if reference is None:
            write_default_reference(table)
        else:
            shutil.copyfile(reference, table)
        times, _ = read_table(table)
        # the period to 12 digits: the table's times are k * h to round-off, and n * h is
        # then the stop time a run of n steps reaches (the last sample is held one step)
        period = float(f"{(times[-1] - times[0]) / (len(times) - 1):.12g}")
        reference_experiment = {
            "startTime": times[0], "stopTime": times[0] + len(times) * period, "stepSize": period,
        }
        raw_dir = Path(tmp) / "raw"
        raw_dir.mkdir()
        done_dir = Path(tmp) / "done"
        done_dir.mkdir()
        modules = [f"{name}_{tag}" for name in FMU_NAMES]
        saved_path = list(sys.path)
        saved_bytecode = sys.dont_write_bytecode
        sys.dont_write_bytecode = True
        try:
            for name, module in zip(FMU_NAMES, modules, strict=True):
                is_reference = name == "TrajectoryReference"
                project_files: Iterable[Path] = [package_dir, table] if is_reference else [package_dir]
                raw = FmuBuilder.build_FMU(
                    stage / f"{module}.py", dest=raw_dir / f"{name}.fmu", project_files=project_files,
                )
                built[name] = _finalize(
                    Path(raw), done_dir / f"{name}.fmu", tag,
                    reference_experiment if is_reference else None,
                )
        finally:
            sys.path[:] = saved_path
            sys.dont_write_bytecode = saved_bytecode
            package = PACKAGE_PREFIX + tag
            for key in [k for k in sys.modules if k in modules or k.split(".")[0] == package]:
                del sys.modules[key]
            importlib.invalidate_caches()
        differ = [out_dir / p.name for p in built.values()
                  if (out_dir / p.name).exists() and (out_dir / p.name).read_bytes() != p.read_bytes()]
        if differ and not overwrite:
            raise BuildError(f"{', '.join(map(str, differ))} already exist(s) and differ(s) from "
                             f"this build; give --overwrite to replace, or another --out")
        out_dir.mkdir(parents=True, exist_ok=True)
        return {name: _install(path, out_dir / path.name) for name, path in built.items()}
