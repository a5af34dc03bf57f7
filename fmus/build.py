"""Build the catalogue's pythonfmu FMUs, FMI 2.0 or FMI 3.0: pythonfmu's (or pythonfmu3's)
builder, a content-tagged copy of ``components``, and a completed, reproducible model description.

Both versions come from the block catalogue and the same adapter (:mod:`fmus._adapter`);
only the slave scripts' base class, the bundled runtime (:data:`fmus.vendor.RUNTIMES`) and the builder
differ (:data:`FMI_VERSIONS`).

Steps of :func:`build_fmus`:

1. **Tag** and 2. **Vendor** -- :mod:`fmus.vendor`: the sources that run inside the
   FMUs, their content tag, and their copy as the package ``contouring_fmus_<tag>``.
3. **Build** -- :meth:`pythonfmu.FmuBuilder.build_FMU` (``pythonfmu3``'s for FMI 3.0) per
   slave script, with the vendored
   package (and, for TrajectoryReference, the reference table as ``reference.csv``) as
   project files.
4. **Complete** -- rewrite the model description: ``UnitDefinitions`` for every unit used,
   ``ModelStructure`` with the outputs (no direct feedthrough: ``dependencies=""``) and
   the initial unknowns, ``canHandleVariableCommunicationStepSize="false"`` for the
   fixed-step controllers (the catalogue's ``fixed_step``, ``"true"`` for the others), the
   table's duration (one period per sample) and period as the reference's
   ``DefaultExperiment``, no generation date, and a GUID (FMI 3.0: ``instantiationToken``)
   derived from the content; then
   write the zip with sorted entries and fixed timestamps, so a build from the same
   sources and table is byte-for-byte identical.

Start values other than the catalogue's defaults (``start_values``, e.g. a tuned block's
gains: ``contouring fmus build --gains``) go into the FMU as ``resources/``
:data:`~fmus._adapter.START_FILE`, with where they come from (``origin``); the slave
starts at them (:mod:`fmus._adapter`), the model description declares them in the
codec's exact text (:mod:`components.values`), and the GUID, derived from the content,
differs from the default FMU's.  The sources, hence the tag, are the same: every other
FMU of the build is byte-for-byte the default one.

Only what changed need be built: :func:`stale_fmus` names the FMUs of a directory that
are missing, from other sources, carry other start values than asked (by default: any
but the catalogue's), or (TrajectoryReference) carry another table.
"""

from __future__ import annotations

import importlib
import io
import json
import shutil
import sys
import tempfile
import zipfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Protocol
from xml.etree import ElementTree as ET

from components import table as reference_table
from components.catalogue import spec
from components.common.atomic import atomic_outputs
from components.parameters import describe, flatten, with_values
from components.values import kind_of, to_text
from fmus import DEFAULT_OUTS, FMU_NAMES, PLAYER
from fmus._adapter import START_FILE
from fmus.description import (  # re-exported: the build's API (fmus.native.build, the CLI, tests)
    BUILDERS,
    BuildError,
    complete_model_description,
    content_guid,
    write_zip,
)
from fmus.vendor import (  # re-exported: the build's API (fmus.native.build, tests)
    PACKAGE_PREFIX,
    check_fmi_version,
    fmu_sources,
    source_tag,
    vendor,
)

TABLE_FILE = reference_table.FILE_NAME
DEFAULT_OUT = DEFAULT_OUTS[2]


# -- start values other than the defaults ------------------------------------------------


def start_texts(name: str, values: Mapping[str, object]) -> dict[str, str]:
    """The start values ``values`` (``{"k1": 12.5}``) of FMU ``name``'s parameters as the
    FMU carries them: checked by the block's parameter dataclass, converted to the
    parameter's type, in the text of :mod:`components.values` (a float's exact ``repr``),
    sorted by name.

    Raises
    ------
    BuildError
        For a parameter the block does not have or a value it refuses, naming both.
    """
    try:
        params = with_values(spec(name).defaults(), values)
    except (ValueError, TypeError) as exc:
        raise BuildError(f"start values of {name}: {exc}", parameters=("start_values",)) from None
    types = {p.name: p.type for p in describe(params)}
    held = flatten(params)
    return {key: to_text(held[key], kind_of(types[key])) for key in sorted(values)}


def _start_file(texts: Mapping[str, str], origin: Mapping[str, object] | None) -> bytes:
    """The :data:`~fmus._adapter.START_FILE` of an FMU: its start value texts and their
    origin (anything JSON cannot hold written as its ``str``), reproducibly."""
    data = {"start": dict(texts), "origin": dict(origin or {})}
    return (json.dumps(data, indent=2, sort_keys=True, ensure_ascii=False, default=str)
            + "\n").encode("utf-8")


def _carried_start(zf: zipfile.ZipFile) -> dict[str, str] | None:
    """The start value texts an FMU carries (``{}``: the defaults); None if unreadable."""
    try:
        data = zf.read(f"resources/{START_FILE}")
    except KeyError:
        return {}
    try:
        start = json.loads(data)["start"]
    except (ValueError, KeyError, TypeError):
        return None
    return start if isinstance(start, dict) else None


# -- completing the model description ----------------------------------------------------


def _finalize(raw: Path, dest: Path, tag: str, experiment: dict[str, float] | None,
              fmi_version: int = 2, start: Mapping[str, str] | None = None) -> Path:
    """Rewrite pythonfmu's FMU ``raw`` into ``dest`` with the completed model description."""
    with zipfile.ZipFile(raw) as zf:
        entries = {info.filename: zf.read(info) for info in zf.infolist() if not info.is_dir()}
    root = complete_model_description(entries.pop("modelDescription.xml"), tag, experiment,
                                       fmi_version, start)
    identity = BUILDERS[fmi_version][2]
    ET.indent(root)
    root.set(identity, content_guid(root, entries, identity))
    buffer = io.BytesIO()
    ET.ElementTree(root).write(buffer, encoding="UTF-8", xml_declaration=True)
    entries["modelDescription.xml"] = buffer.getvalue() + b"\n"
    return write_zip(dest, entries)


def install(built: dict[str, Path], out_dir: Path, overwrite: bool) -> dict[str, Path]:
    """Move the FMUs ``built`` into ``out_dir`` (created), all or nothing
    (:func:`_install_all`); with ``overwrite`` False an FMU there that differs is refused
    before anything is written (an identical one is left as it is).

    Raises
    ------
    BuildError
    """
    differ = [out_dir / p.name for p in built.values()
              if (out_dir / p.name).exists() and (out_dir / p.name).read_bytes() != p.read_bytes()]
    if differ and not overwrite:
        raise BuildError(f"{', '.join(map(str, differ))} already exist(s) and differ(s) from "
                         f"this build; give overwrite to replace them, or another out_dir",
                         parameters=("overwrite", "out_dir"))
    out_dir.mkdir(parents=True, exist_ok=True)
    return _install_all(built, out_dir)


def _install_all(built: dict[str, Path], out_dir: Path) -> dict[str, Path]:
    """Copy every built FMU into ``out_dir``, all or nothing: each is copied to a temporary
    name there first (mode 0644), and only when all copies are whole are they renamed into
    place. A full disk on the fourth leaves the folder as it was: no FMU replaced, no
    ``.tmp`` left."""
    odd = [str(out_dir / p.name) for p in built.values()
           if (out_dir / p.name).exists() and not (out_dir / p.name).is_file()]
    if odd:  # a rename would replace a device or FIFO node with the FMU
        raise BuildError(f"{', '.join(odd)} exist(s) and are not regular files; give another out_dir",
                         parameters=("out_dir",))
    dests = {name: out_dir / path.name for name, path in built.items()}
    with atomic_outputs(dests.values()) as tmps:
        for path, tmp in zip(built.values(), tmps, strict=True):
            shutil.copyfile(path, tmp)
    return dests


# -- the build ---------------------------------------------------------------------------


def stale_fmus(fmu_dir: str | Path, reference: str | Path | None = None,
               fmi_version: int = 2,
               start_values: Mapping[str, Mapping[str, object]] | None = None) -> tuple[str, ...]:
    """The FMUs of ``fmu_dir`` a build must (re)make, in build order.

    An FMU is current if it exists and carries its code under
    ``resources/contouring_fmus_<tag>/`` with the tag of these sources and this FMI
    version (:func:`source_tag`) -- or is a native FMU of this FMI version whose C sources
    are these (:func:`fmus.native.build.native_current`) --, and exactly the start values
    ``start_values`` gives it
    (FMU name -> ``{parameter: value}``, as :func:`build_fmus` takes them; an FMU not
    named there must carry the catalogue's defaults: an FMU built with tuned gains is
    stale for a run of the defaults, and the other way round); the TrajectoryReference
    FMU, when ``reference`` is given, only if it also carries exactly that table.  A
    stale FMU is rebuilt, never run.
    """
    marker = f"resources/{PACKAGE_PREFIX}{source_tag(fmi_version=fmi_version)}/"
    table = None if reference is None else Path(reference).read_bytes()
    wanted = {name: start_texts(name, values) for name, values in (start_values or {}).items()}

    def current(name: str) -> bool:
        from fmus.native.build import native_current

        try:
            with zipfile.ZipFile(Path(fmu_dir) / f"{name}.fmu") as zf:
                native = native_current(zf, name, fmi_version)  # None: not a native FMU
                if native is None and not any(n.startswith(marker) for n in zf.namelist()):
                    return False
                if native is False:
                    return False
                if _carried_start(zf) != wanted.get(name, {}):
                    return False
                # the player plays its table; another block's carried table is only its
                # default (a run gives it its table as the parameter)
                return table is None or name != PLAYER or zf.read(f"resources/{TABLE_FILE}") == table
        except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
            return False

    # a folder of native FMUs holds the blocks with a C law (fmus.native.build.native_blocks:
    # the core's laws and the table blocks' C files, today every FMU): a block without one
    # would be no native build's to make, so it is not stale there
    return tuple(name for name in _made_by(fmu_dir) if not current(name))


def _made_by(fmu_dir: str | Path) -> tuple[str, ...]:
    """The FMUs a build of ``fmu_dir``'s kind makes: every one, or for a folder of native
    FMUs (its generator the native build's) the blocks with a C law
    (:func:`fmus.native.build.native_blocks`)."""
    from fmus.native.build import GENERATOR, native_blocks

    for path in sorted(Path(fmu_dir).glob("*.fmu")):
        try:
            with zipfile.ZipFile(path) as zf:
                native = ET.fromstring(zf.read("modelDescription.xml")).get("generationTool")
        except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
            continue
        if native == GENERATOR:
            return tuple(n for n in FMU_NAMES if n in native_blocks())
    return FMU_NAMES


class Table(Protocol):
    """A reference table held in memory (:class:`trajectory.table.ReferenceTable`): it
    writes itself as the CSV of :mod:`components.table`."""

    def to_csv(self, path: Path) -> Path:
        """Write the table at ``path``."""


def _carried_table(reference: str | Path | Table, dest: Path) -> None:
    """The table the player carries, at ``dest``: a table written there once, a CSV file
    copied."""
    dest.parent.mkdir(parents=True, exist_ok=True)
    if hasattr(reference, "to_csv"):
        reference.to_csv(dest)
    else:
        shutil.copyfile(reference, dest)


def build_fmus(out_dir: str | Path | None = None, reference: str | Path | Table | None = None,
               names: Iterable[str] | None = None, overwrite: bool = True,
               fmi_version: int = 2,
               start_values: Mapping[str, Mapping[str, object]] | None = None,
               origin: Mapping[str, object] | None = None) -> dict[str, Path]:
    """Build the FMUs of the block catalogue (all four, or ``names``), FMI 2.0 or 3.0.

    All are built in a temporary folder first and only then moved into ``out_dir``,
    each through a temporary name renamed when whole.

    Parameters
    ----------
    out_dir : str or Path, optional
        Directory for the ``.fmu`` files (created); default :data:`DEFAULT_OUTS` of the
        FMI version.
    overwrite : bool
        Replace existing FMUs of these names that differ from the new build; with False
        such an FMU (a user's, another table's, other sources') is refused with
        :class:`BuildError` before anything is written.  An identical one is left as is.
    reference : table, str or Path, optional
        The reference table TrajectoryReference carries in ``resources/reference.csv``:
        a table in memory (:class:`Table`: a ``ReferenceTable``, written once into the
        build) or a CSV file (format of :mod:`components.table`); required when
        TrajectoryReference is built (``fmus`` makes no trajectory: the caller passes the
        table).
    names : iterable of str, optional
        The FMUs to build (:data:`fmus.FMU_NAMES` by default; e.g. the result of
        :func:`stale_fmus`).
    fmi_version : {2, 3}
        FMI 2.0 co-simulation FMUs (pythonfmu) or FMI 3.0 ones (pythonfmu3): the same
        ports, units, parameters, step rules and errors.
    start_values : mapping, optional
        FMU name -> ``{parameter: value}``: start values other than the catalogue's
        defaults (``{"SlidingModeContour": {"k1": 12.5}}``), each FMU named built; every
        other FMU (and parameter) keeps its defaults.  The FMU carries them in
        ``resources/`` :data:`~fmus._adapter.START_FILE` and declares them as the start
        values of its model description.
    origin : mapping, optional
        Where the start values come from (a gains file: its name, SHA-256, tune and
        provenance), written beside them in each FMU that has any; JSON values.

    Returns
    -------
    dict
        FMU name -> path of the built ``.fmu``.

    Raises
    ------
    BuildError
        If a source is missing or imports something the FMU cannot carry, a name is not
        in the catalogue, TrajectoryReference is to be built without a table, (with
        ``overwrite=False``) an FMU in ``out_dir`` would be replaced, ``fmi_version``
        is neither 2 nor 3, or a start value is for an FMU not built, a parameter the
        block does not have, or a value it refuses.
    components.table.TableFormatError
        If ``reference`` is not a playable table.
    """
    fmi_version = check_fmi_version(fmi_version)
    out_dir = Path(DEFAULT_OUTS[fmi_version] if out_dir is None else out_dir)
    names = FMU_NAMES if names is None else tuple(names)
    unknown = [n for n in names if n not in FMU_NAMES]
    if unknown:
        raise BuildError(f"no FMU called {unknown}; the catalogue has {list(FMU_NAMES)}")
    names = tuple(n for n in FMU_NAMES if n in names)
    not_built = sorted(set(start_values or {}) - set(names))
    if not_built:
        raise BuildError(f"start values for {not_built}, which this build does not make "
                         f"(it builds {list(names)})", parameters=("start_values", "names"))
    start = {name: texts for name, values in (start_values or {}).items()
             if (texts := start_texts(name, values))}
    if PLAYER in names and reference is None:
        raise BuildError(f"{PLAYER} carries a reference table: pass one (reference=...)")
    sources = fmu_sources(fmi_version)
    tag = source_tag(sources)
    builder = BUILDERS[fmi_version][0]
    built: dict[str, Path] = {}
    with tempfile.TemporaryDirectory(prefix="contouring-fmus-build-") as tmp:
        table = Path(tmp) / "table" / TABLE_FILE
        reference_experiment = None
        if reference is not None:  # the player and any block that plays it carry the table
            _carried_table(reference, table)
            times = reference_table.read(table)["t"]
            # the period to 12 digits: the table's times are k * h to round-off, and n * h
            # is then the stop time a run of n steps reaches (the last sample held one step)
            period = float(f"{times[-1] / (len(times) - 1):.12g}")
            reference_experiment = {"startTime": 0.0, "stopTime": len(times) * period,
                                    "stepSize": period}
        stage = Path(tmp) / "stage"
        stage.mkdir()
        package_dir = vendor(stage, sources, tag, builder.__name__)
        for name, texts in start.items():
            (Path(tmp) / "start" / name).mkdir(parents=True)
            (Path(tmp) / "start" / name / START_FILE).write_bytes(_start_file(texts, origin))
        raw_dir = Path(tmp) / "raw"
        raw_dir.mkdir()
        done_dir = Path(tmp) / "done"
        done_dir.mkdir()
        modules = [f"{name}_{tag}" for name in names]
        saved_path = list(sys.path)
        saved_bytecode = sys.dont_write_bytecode
        sys.dont_write_bytecode = True
        try:
            for name, module in zip(names, modules, strict=True):
                # the player, and any block that plays a table (RepetitiveControl), carry it
                is_reference = spec(name).plays_table and reference is not None
                project_files: list[Path] = [package_dir, table] if is_reference else [package_dir]
                if name in start:
                    project_files.append(Path(tmp) / "start" / name / START_FILE)
                raw = builder.FmuBuilder.build_FMU(
                    stage / f"{module}.py", dest=raw_dir / f"{name}.fmu", project_files=project_files,
                )
                built[name] = _finalize(
                    Path(raw), done_dir / f"{name}.fmu", tag,
                    reference_experiment if is_reference else None, fmi_version, start.get(name),
                )
        finally:
            sys.path[:] = saved_path
            sys.dont_write_bytecode = saved_bytecode
            package = PACKAGE_PREFIX + tag
            for key in [k for k in sys.modules if k in modules or k.split(".")[0] == package]:
                del sys.modules[key]
            importlib.invalidate_caches()
        return install(built, out_dir, overwrite)
