"""The sources that run inside the pythonfmu FMUs, their content tag and their vendoring
(steps 1 and 2 of :func:`fmus.build.build_fmus`).

1. **Tag** -- a 12-hex SHA-256 tag of every source that runs inside the FMUs
   (``components/**/*.py``, its sub-package ``common`` too; the runtime of the FMI version
   and the slave scripts, which :func:`slave_script` writes from the block catalogue: one
   class per entry).
2. **Vendor** -- copy those sources into a staging directory as the package
   ``contouring_fmus_<tag>`` (``components/`` and the runtime) and the slave modules
   ``<Name>_<tag>.py``, rewriting their ``from components...`` / ``from fmus...`` imports.
   pythonfmu imports every slave by module name into the host's one interpreter
   (``sys.modules``); tagged names cannot collide with the project's own ``components``,
   with another FMU, or with a build from other sources.  Every import of the vendored code
   is checked to be standard library, pythonfmu (pythonfmu3) or the package itself.
"""

from __future__ import annotations

import ast
import hashlib
import re
import sys
from pathlib import Path

import components
from components.catalogue import spec
from fmus import FMI_VERSIONS, FMU_NAMES
from fmus.description import BuildError

FMUS_DIR = Path(__file__).resolve().parent
COMPONENTS_DIR = Path(components.__file__).resolve().parent
#: The runtime modules of ``fmus/`` bundled into the FMUs of each FMI version.
RUNTIMES = {2: ("_adapter.py", "_slave.py"), 3: ("_adapter.py", "_slave3.py")}
#: Package-name prefix of the vendored code inside every FMU.
PACKAGE_PREFIX = "contouring_fmus_"


def check_fmi_version(fmi_version: object) -> int:
    """``fmi_version`` as 2 or 3.

    Raises
    ------
    BuildError
        For any other value, naming the versions the build makes.
    """
    if isinstance(fmi_version, bool) or fmi_version not in FMI_VERSIONS:
        raise BuildError(f"fmi_version must be one of {list(FMI_VERSIONS)}, got {fmi_version!r}")
    return int(fmi_version)


def slave_script(name: str, fmi_version: int = 2) -> str:
    """The slave script of FMU ``name``: one class named after its catalogue entry.

    FMI 3.0 names ``Fmi3Slave`` among the bases: pythonfmu3 finds the class by that text.
    """
    spec(name)  # refuses a name the catalogue does not know
    if check_fmi_version(fmi_version) == 2:
        imports, bases = "from fmus._slave import CatalogueSlave\n", "CatalogueSlave"
    else:
        imports = "from pythonfmu3 import Fmi3Slave\n\nfrom fmus._slave3 import CatalogueSlave\n"
        bases = "CatalogueSlave, Fmi3Slave"
    return (f'"""The {name} FMU (FMI {fmi_version}.0): components.catalogue entry {name!r} '
            f'(written by fmus.build)."""\n\n'
            f"{imports}\n\n"
            f"class {name}({bases}):\n"
            f'    """{name}: declared by the block catalogue."""\n')


def fmu_sources(fmi_version: int = 2) -> dict[str, str]:
    """Vendored path -> text of every source that runs inside the FMUs, sorted."""
    files = {f"components/{p.relative_to(COMPONENTS_DIR).as_posix()}": p
             for p in sorted(COMPONENTS_DIR.rglob("*.py"))}
    for runtime in RUNTIMES[check_fmi_version(fmi_version)]:
        files[f"fmus/{runtime}"] = FMUS_DIR / runtime
    missing = [str(p) for p in files.values() if not p.is_file()]
    if missing:
        raise BuildError(f"FMU sources missing: {missing}")
    texts = {key: path.read_text(encoding="utf-8") for key, path in files.items()}
    texts.update({f"{name}.py": slave_script(name, fmi_version) for name in FMU_NAMES})
    return dict(sorted(texts.items()))


def source_tag(sources: dict[str, str] | None = None, fmi_version: int = 2) -> str:
    """The 12-hex content tag of the FMU sources (part of every module name in the FMUs).

    The sources of the two FMI versions differ (runtime, slave scripts), so do their tags.
    """
    sources = fmu_sources(fmi_version) if sources is None else sources
    digest = hashlib.sha256()
    for key, text in sources.items():
        digest.update(key.encode() + b"\0" + text.encode() + b"\0")
    return digest.hexdigest()[:12]


_IMPORT = re.compile(r"^(\s*)(from|import)\s+(components|fmus)\b")


def _rewrite_imports(text: str, package: str, where: str) -> str:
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


def _check_imports(text: str, package: str, where: str, builder: str) -> None:
    """Every import of vendored code is stdlib, the ``builder`` (pythonfmu) or the vendored package."""
    allowed = set(sys.stdlib_module_names) | {builder, package, "__future__"}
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
                                 f"library and {builder}, not {name!r}")


def vendor(stage: Path, sources: dict[str, str], tag: str, builder: str = "pythonfmu") -> Path:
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
        new = _rewrite_imports(text, package, key)
        _check_imports(new, package, key, builder)
        if "/" in key:
            (root / key).parent.mkdir(parents=True, exist_ok=True)  # components/common/
            (root / key).write_text(new, encoding="utf-8")
        else:
            (stage / f"{Path(key).stem}_{tag}.py").write_text(new, encoding="utf-8")
    return root


__all__ = ["COMPONENTS_DIR", "FMUS_DIR", "PACKAGE_PREFIX", "RUNTIMES", "check_fmi_version", "fmu_sources",
           "slave_script", "source_tag", "vendor"]
