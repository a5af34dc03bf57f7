"""Build native FMUs (FMI 2.0 or 3.0 co-simulation): the C core of a block behind one shared
FMI layer, compiled with the system C compiler -- no Python in the FMU or its host.

A native FMU has the model description of the pythonfmu FMU of the same block, taken from
:func:`fmus.build.build_fmus` (names, units, causality, variability, start values,
descriptions, default experiment, model structure: nothing is written twice), with what
differs for native code: the ``generationTool``, ``needsExecutionTool="false"``, the FMU
state offered (``canGetAndSetFMUstate``, ``canSerializeFMUstate``: the block's memory x with
the inputs, outputs and time), the FMI 2.0 ``SourceFiles`` (FMI 3.0:
``sources/buildDescription.xml``) and its own GUID / instantiation token.

The FMU (the Reference-FMUs pattern):

- ``sources/``: the shared FMI layer (``fmus/native/fmi``: ``model.h``, ``instance.c``,
  ``state.c``, ``fmi2.c`` or ``fmi3.c``; for a block that plays a table its C file, :data:`TABLE_LAWS`:
  ``player.c`` for TrajectoryReference, ``repetitive.c`` for RepetitiveControl, with the
  table reader ``table.c``), else the block's C
  law and the core's shared files (``fmus/native/core``), its layout header
  ``<Block>_layout.h`` (:mod:`fmus.native.layout`) and the two generated files of the
  model: ``config.h`` (name, token) and ``model.c`` (the variable table by value reference,
  this FMU's start values);
- ``binaries/linux64/`` (FMI 3.0: ``x86_64-linux/``) built from those sources with the
  system C compiler and :data:`CFLAGS`; ``binaries/win64/`` (``x86_64-windows/``) too when
  :data:`MINGW` is installed;
- ``resources/``: what the pythonfmu FMU carries there besides Python (the reference
  table, the start values' origin).

The token is a UUID of the model description (with a zero token) and every file of
``sources/`` but ``config.h`` (which holds it) and ``resources/``: the content, not the
binary (compiled from it, and rebuilt by ``fmpy compile``).  :func:`identity_problem` checks
it.  The archive is reproducible (:func:`fmus.description.write_zip`).
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from collections.abc import Iterable, Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from xml.etree import ElementTree as ET

from components.catalogue import CATALOGUE, NAMES
from fmus._adapter import START_FILE
from fmus.build import PLAYER, TABLE_FILE, Table, build_fmus, check_fmi_version, install
from fmus.description import BuildError, _project_version, fmu_parts, write_zip
from fmus.native import layout as block_layout
from fmus.native.model_c import model_c

NATIVE_DIR = Path(__file__).resolve().parent
CORE_DIR = NATIVE_DIR / "core"
FMI_DIR = NATIVE_DIR / "fmi"
#: The compiler flags of every native build (the core's bit-for-bit rule: no contraction).
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-ffp-contract=off", "-O2")
#: The cross compiler for ``binaries/win64`` (built only when it is installed).
MINGW = "x86_64-w64-mingw32-gcc"
#: ``generationTool`` of a native FMU (what :func:`identity_problem` recognises).
GENERATOR = "contouring-fmus fmus.native.build"
#: binaries folder per FMI version: (Linux, Windows).
PLATFORMS = {2: ("linux64", "win64"), 3: ("x86_64-linux", "x86_64-windows")}
_IDENTITY = {2: "guid", 3: "instantiationToken"}
_TOKEN_NAMESPACE = uuid.UUID("0d7e3c1a-94b2-5f1e-8a7c-3b6f2d9e4c21")
#: What a native FMU takes from the pythonfmu FMU's resources/ (the rest is Python).
_RESOURCES = (f"resources/{TABLE_FILE}", f"resources/{START_FILE}")
_ZERO = "{00000000-0000-0000-0000-000000000000}"


def fmi_headers() -> Path:
    """fmpy's FMI 2.0 and 3.0 headers (``fmpy/c-code``): the standard's, not a copy."""
    import fmpy

    return Path(fmpy.__file__).resolve().parent / "c-code"


_INFO = re.compile(r"^CORE_BLOCK_INFO\((\w+)\)", re.M)  # block.h's macro
_INCLUDE = re.compile(r'^#include "([^"]+)"', re.M)


def _block_sources() -> dict[str, str]:
    """Block name -> the core's C file that defines its ``<Block>_info`` (with
    ``CORE_BLOCK_INFO(<Block>)``)."""
    found = {}
    for path in sorted(CORE_DIR.glob("*.c")):
        for name in _INFO.findall(path.read_text(encoding="utf-8")):
            found.setdefault(name, path.name)
    return found


#: The blocks that play a table, and the stem of their C file in ``fmus/native/fmi`` (the
#: ModelDesc hooks of ``model.h``: :func:`fmus.native.model_c.table_hooks`) in place of a law
#: of the core.
TABLE_LAWS = {PLAYER: "player", "RepetitiveControl": "repetitive"}


def native_blocks() -> tuple[str, ...]:
    """The catalogue blocks a native FMU can be built of, in catalogue order: the blocks that
    play a table (:data:`TABLE_LAWS`) and every block whose C law the core has (a
    ``CORE_BLOCK_INFO(<Block>)`` in ``fmus/native/core``)."""
    laws = _block_sources()
    return tuple(n for n in NAMES if n in TABLE_LAWS or n in laws)


def _generated(include: str) -> str | None:
    """The text of a header :mod:`fmus.native.layout` generates, else None."""
    if include == block_layout.KINDS_HEADER:
        return block_layout.kinds_header()
    if include.endswith("_layout.h") and include.removesuffix("_layout.h") in CATALOGUE:
        return block_layout.header(block_layout.layout(include.removesuffix("_layout.h")))
    return None


def _closure(roots: Iterable[tuple[str, bytes]]) -> dict[str, bytes]:
    """``roots`` and every local file they include, transitively: the core's headers with
    the source of each (``crosscoupled.h`` brings ``crosscoupled.c``), the generated layout
    headers.  The core's registry (``core.c``) is no block's: it is never reached."""
    files: dict[str, bytes] = {}
    todo = list(roots)
    while todo:
        name, data = todo.pop()
        if name in files:
            continue
        files[name] = data
        for include in _INCLUDE.findall(data.decode("utf-8")):
            text = _generated(include)
            if text is not None:
                todo.append((include, text.encode()))
                continue
            for candidate in (CORE_DIR / include, FMI_DIR / include):
                if candidate.is_file():
                    todo.append((include, candidate.read_bytes()))
                    source = candidate.with_suffix(".c")
                    if include.endswith(".h") and source.is_file():
                        todo.append((source.name, source.read_bytes()))
                    break
    return files


def _sources(name: str, fmi_version: int, root: ET.Element) -> dict[str, bytes]:
    """``sources/`` of a native FMU but ``config.h``: the layer, the law, layouts, model.c."""
    table_law = TABLE_LAWS.get(name)
    layer = ["instance.c", "state.c", f"fmi{fmi_version}.c"] + ([f"{table_law}.c"] if table_law else [])
    roots = [(f, (FMI_DIR / f).read_bytes()) for f in layer]
    if table_law is None:
        law = _block_sources()[name]
        roots.append((law, (CORE_DIR / law).read_bytes()))
    lay = block_layout.layout(name)
    roots.append(("model.c", model_c(lay, root, fmi_version, table_law).encode()))
    files = _closure(roots)
    files.pop("config.h", None)  # written with the token
    return dict(sorted(files.items()))


def config_h(name: str, token: str) -> str:
    """``config.h`` of a model: its name, identifier and token."""
    return (f"/* config.h of {name}: generated by fmus/native/build.py -- do not edit. */\n"
            f"#ifndef CONFIG_H\n#define CONFIG_H\n\n"
            f'#define MODEL_NAME "{name}"\n#define MODEL_IDENTIFIER {name}\n'
            f'#define INSTANTIATION_TOKEN "{token}"\n\n#endif\n')


def build_description(name: str, sources: Iterable[str]) -> bytes:
    """``sources/buildDescription.xml`` (FMI 3.0): one source file set, C99, no contraction."""
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=name)
    files = ET.SubElement(config, "SourceFileSet", language="C99",
                          compilerOptions="-ffp-contract=off")
    for source in sources:
        ET.SubElement(files, "SourceFile", name=source)
    ET.SubElement(config, "Library", name="m", external="true",
                  description="the C math library (-lm)")
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True) + b"\n"


def _c_sources(sources: Mapping[str, bytes]) -> list[str]:
    return sorted(n for n in sources if n.endswith(".c"))


def native_token(root: ET.Element, entries: Mapping[str, bytes], identity: str) -> str:
    """The GUID / instantiation token of a native FMU: a UUID of its model description (with
    a zero token) and its ``sources/`` (but ``config.h``) and ``resources/``; ``root`` is
    left unchanged."""
    declared = root.get(identity)
    root.set(identity, _ZERO)
    digest = hashlib.sha256(ET.tostring(root, encoding="utf-8"))
    for name in sorted(entries):
        if name.startswith(("sources/", "resources/")) and name != "sources/config.h":
            digest.update(name.encode() + b"\0" + hashlib.sha256(entries[name]).digest())
    if declared is not None:
        root.set(identity, declared)
    return "{" + str(uuid.uuid5(_TOKEN_NAMESPACE, digest.hexdigest())) + "}"


def _native_description(root: ET.Element, name: str, fmi_version: int,
                        sources: Mapping[str, bytes]) -> None:
    """The pythonfmu FMU's model description made the native FMU's (in place)."""
    root.set("generationTool", GENERATOR)
    root.set("version", f"{_project_version()}+native")
    cosim = root.find("CoSimulation")
    cosim.set("needsExecutionTool", "false")
    cosim.set("canBeInstantiatedOnlyOncePerProcess", "false")
    state = "canGetAndSetFMUstate" if fmi_version == 2 else "canGetAndSetFMUState"
    cosim.set(state, "true")
    cosim.set(state.replace("GetAndSet", "Serialize"), "true")
    if fmi_version == 2:
        files = ET.SubElement(cosim, "SourceFiles")
        for source in _c_sources(sources):
            ET.SubElement(files, "File", name=source)


def compile_binary(source_dir: Path, name: str, dest: Path, compiler: str = "cc") -> Path:
    """Compile the FMU's sources in ``source_dir`` into the shared library ``dest``.

    Raises
    ------
    BuildError
        When there is no compiler or it refuses the sources (its messages quoted).
    """
    windows = "mingw" in compiler
    flags = [*CFLAGS, "-shared", f"-I{source_dir}", f"-I{fmi_headers()}"]
    if not windows:
        flags.append("-fPIC")
    sources = sorted(str(p) for p in source_dir.glob("*.c"))
    dest.parent.mkdir(parents=True, exist_ok=True)
    command = [compiler, *flags, *sources, "-o", str(dest), "-lm"]
    try:
        done = subprocess.run(command, capture_output=True, text=True, check=False)
    except OSError as exc:
        raise BuildError(f"cannot run the C compiler {compiler!r} for the native {name} FMU: "
                         f"{exc}; install one (Debian: apt-get install gcc)") from None
    if done.returncode != 0:
        raise BuildError(f"the C compiler refused the native {name} FMU's sources: "
                         f"{(done.stderr or done.stdout).strip()[:2000]}")
    return dest


def c_compiler() -> str:
    """The system C compiler: ``$CC``, else ``cc``."""
    return os.environ.get("CC") or "cc"


def _native_fmu(name: str, python_fmu: Path, fmi_version: int, work: Path) -> Path:
    """The native FMU of ``name`` from its pythonfmu build ``python_fmu``: written to ``work``."""
    with zipfile.ZipFile(python_fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        resources = {n: zf.read(n) for n in zf.namelist() if n in _RESOURCES}
    sources = _sources(name, fmi_version, root)
    _native_description(root, name, fmi_version, sources)
    entries = {f"sources/{n}": text for n, text in sources.items()}
    if fmi_version == 3:
        entries["sources/buildDescription.xml"] = build_description(name, _c_sources(sources))
    entries.update(resources)
    identity = _IDENTITY[fmi_version]
    ET.indent(root)
    token = native_token(root, entries, identity)
    root.set(identity, token)
    entries["sources/config.h"] = config_h(name, token).encode()
    source_dir = work / name / "sources"
    source_dir.mkdir(parents=True)
    for entry, data in entries.items():
        if entry.startswith("sources/"):
            (source_dir / entry.removeprefix("sources/")).write_bytes(data)
    linux, windows = PLATFORMS[fmi_version]
    binary = compile_binary(source_dir, name, work / name / f"{name}.so", c_compiler())
    entries[f"binaries/{linux}/{name}.so"] = binary.read_bytes()
    if shutil.which(MINGW):
        dll = compile_binary(source_dir, name, work / name / f"{name}.dll", MINGW)
        entries[f"binaries/{windows}/{name}.dll"] = dll.read_bytes()
    buffer = io.BytesIO()
    ET.ElementTree(root).write(buffer, encoding="UTF-8", xml_declaration=True)
    entries["modelDescription.xml"] = buffer.getvalue() + b"\n"
    return write_zip(work / f"{name}.fmu", entries)


def identity_problem(path: str | Path) -> str | None:
    """Whether the token of a native FMU is still the one of its content (the model
    description, ``sources/`` and ``resources/``) and the one its ``config.h`` compiles in;
    None when they agree, or the FMU was not built here."""
    entries, root, identity = fmu_parts(path)
    if root is None:
        return "no readable modelDescription.xml"
    if root.get("generationTool") != GENERATOR:
        return None
    ET.indent(root)
    expected = native_token(root, entries, identity)
    declared = root.get(identity)
    if declared != expected:
        return (f"its {identity} {declared} is not the one of its content ({expected}): the model "
                f"description or the sources were edited after the build")
    if f'"{declared}"'.encode() not in entries.get("sources/config.h", b""):
        return f"its sources/config.h does not compile in its {identity} {declared}"
    return None


def native_current(zf: zipfile.ZipFile, name: str, fmi_version: int) -> bool | None:
    """Whether the FMU open in ``zf`` is a native FMU of block ``name`` and FMI version
    ``fmi_version`` whose ``sources/`` are what a build from the sources here writes (its
    ``model.c`` from its own model description); None when it is no native FMU. Its start
    values and table are :func:`fmus.build.stale_fmus`'s to compare."""
    root = ET.fromstring(zf.read("modelDescription.xml"))
    if root.get("generationTool") != GENERATOR:
        return None
    if root.get("fmiVersion") != f"{fmi_version}.0" or name not in native_blocks():
        return False
    names = set(zf.namelist())
    expected = _sources(name, fmi_version, root)
    return all(f"sources/{f}" in names and zf.read(f"sources/{f}") == data
               for f, data in expected.items())


def build_native_fmus(out_dir: str | Path, reference: str | Path | Table | None = None,
                      names: Iterable[str] | None = None, overwrite: bool = True,
                      fmi_version: int = 2,
                      start_values: Mapping[str, Mapping[str, object]] | None = None,
                      origin: Mapping[str, object] | None = None) -> dict[str, Path]:
    """Build the native FMUs of the blocks ``names`` (default: :func:`native_blocks`).

    The parameters are those of :func:`fmus.build.build_fmus` (whose pythonfmu build gives
    each native FMU its model description and resources); all FMUs are built in a
    temporary folder and only then moved into ``out_dir``, all or nothing.

    Raises
    ------
    BuildError
        As :func:`fmus.build.build_fmus`; also for a block the core has no C law of yet
        (naming the blocks it has), no C compiler, or sources the compiler refuses.
    """
    fmi_version = check_fmi_version(fmi_version)
    available = native_blocks()
    names = available if names is None else tuple(names)
    unknown = [n for n in names if n not in CATALOGUE]
    if unknown:
        raise BuildError(f"no FMU called {unknown}; the catalogue has {list(NAMES)}")
    missing = [n for n in names if n not in available]
    if missing:
        raise BuildError(f"no C law yet for {missing} (fmus/native/core); native FMUs can be built "
                         f"of {list(available)}", parameters=("names",))
    names = tuple(n for n in NAMES if n in names)
    out_dir = Path(out_dir)
    with tempfile.TemporaryDirectory(prefix="contouring-native-build-") as tmp:
        python_fmus = build_fmus(Path(tmp) / "python", reference, names, fmi_version=fmi_version,
                                 start_values=start_values, origin=origin)
        work = Path(tmp) / "native"
        work.mkdir()
        # the compilers run in parallel (a compilation is most of a native FMU's build)
        with ThreadPoolExecutor(max_workers=os.cpu_count() or 2) as pool:
            futures = {n: pool.submit(_native_fmu, n, python_fmus[n], fmi_version, work)
                       for n in names}
            built = {n: future.result() for n, future in futures.items()}
        return install(built, out_dir, overwrite)
