"""Does an FMU agree with itself? Its model description against the slave inside it.

A model description edited after the build (a start value changed, a parameter deleted, a
GUID replaced) still validates with fmpy, and a run would silently simulate what the slave
holds, not what the description says. :func:`fmu_problems` checks, for an FMU of the block
catalogue:

- every parameter the block has (:func:`components.catalogue.default_parameters`) is
  declared: the slave needs it, and nobody could set it otherwise;
- every declared start value of a parameter or input is what the slave holds: the FMU is
  instantiated and, in initialization mode, before any value is set, each is read back;
- the GUID (FMI 3.0: instantiation token) is the one of the FMU's content, for FMUs
  :mod:`fmus.build` made (:func:`fmus.description.identity_problem`) and for native ones
  (:func:`fmus.native.build.identity_problem`: also the token their sources compile in).

``contouring fmus validate`` reports the problems, and every run on the user's FMUs
(``--fmu-dir``) refuses an FMU that has any (:func:`check_fmu_dir`).
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import shutil
import tempfile
from collections.abc import Iterable
from pathlib import Path

from fmpy import extract, read_model_description

from components.catalogue import CATALOGUE, SAMPLE_PERIOD, default_parameters
from components.values import ValueTextError, to_value
from fmus.archive import FMUFileError, check_archive
from fmus.description import identity_problem
from fmus.native.build import identity_problem as native_identity_problem
from orchestration.engines.slaves import SlaveError

#: Causalities whose start values the slave must hold as declared.
CHECKED_CAUSALITIES = ("parameter", "input")


def _slave_class(fmi_version: str):
    if fmi_version.startswith("3"):
        from orchestration.engines.fmu3_slave import FMU3Slave

        return FMU3Slave
    from orchestration.engines.fmu_slave import FMUSlave

    return FMUSlave


def _same(declared, held) -> bool:
    if isinstance(held, bytes):
        held = held.decode("utf-8", "replace")
    if isinstance(declared, float) and isinstance(held, float):
        return declared == held or math.isclose(declared, held, rel_tol=1e-12, abs_tol=0.0)
    return declared == held


def _start_problems(path: Path, md) -> list[str]:
    """Each declared start value the instantiated slave does not hold."""
    declared = [v for v in md.modelVariables
                if v.causality in CHECKED_CAUSALITIES and v.start is not None]
    if not declared:
        return []
    cls = _slave_class(md.fmiVersion)
    tmp = Path(tempfile.mkdtemp(prefix="contouring-fmu-check-"))
    slave = None
    try:
        unzip = Path(extract(str(path), unzipdir=str(tmp / "fmu")))
        slave = cls("check", md.modelName, unzip, md)
        slave.setup({}, 0.0, SAMPLE_PERIOD)  # instantiate; no value set
        slave._enter_initialization()
        problems = []
        for v in declared:
            setter, kind = cls.PARAMETER_SETTERS.get(v.type, (None, None))
            if setter is None:
                continue
            try:
                want = to_value(v.start, kind)
            except ValueTextError as exc:
                problems.append(f"start of {v.name!r}: {exc}")
                continue
            held = getattr(slave.fmu, "g" + setter[1:])([v.valueReference])[0]
            if not _same(want, held):
                problems.append(f"modelDescription.xml declares start {v.start} for {v.name!r}, "
                                f"the slave holds {held!r}")
        return problems
    except SlaveError as exc:
        return [f"cannot instantiate it to compare its start values: {exc}"]
    except Exception as exc:  # fmpy raises bare Exceptions on what it cannot load or call
        return [f"cannot instantiate it to compare its start values: {exc}"]
    finally:
        if slave is not None:
            with contextlib.suppress(SlaveError):
                slave.terminate()
        shutil.rmtree(tmp, ignore_errors=True)


@functools.lru_cache(maxsize=64)
def _cached(path: str, _mtime_ns: int, _size: int) -> tuple[str, ...]:
    path_ = Path(path)
    try:
        md = read_model_description(path)
    except Exception as exc:  # fmpy raises bare Exceptions for an invalid description
        return (f"no readable model description: {exc}",)
    problems = []
    if md.modelName in CATALOGUE:
        declared = {v.name for v in md.modelVariables if v.causality == "parameter"}
        missing = [p for p in default_parameters(md.modelName) if p not in declared]
        problems += [f"parameter {p!r}, which the {md.modelName} slave needs, is not declared in "
                     f"modelDescription.xml" for p in missing]
    identity = identity_problem(path_) or native_identity_problem(path_)
    if identity:
        problems.append(identity)
    problems += _start_problems(path_, md)
    return tuple(problems)


def fmu_problems(path: str | Path) -> list[str]:
    """What the model description of the FMU ``path`` says that its slave does not (see
    the module docstring); empty when they agree. Remembered per file version (path,
    modification time and size), so a series of runs checks each FMU once."""
    st = os.stat(path)
    return list(_cached(str(Path(path).resolve()), st.st_mtime_ns, st.st_size))


def check_fmu(path: str | Path, name: str | None = None) -> None:
    """Refuse the FMU ``path`` if it is damaged or its model description and slave disagree
    (:func:`fmu_problems`), naming it (as ``name``, default its path) and the first problems.

    Raises
    ------
    SlaveError
    """
    try:
        check_archive(path)  # a damaged archive first, as the factory words it
    except FMUFileError as exc:
        raise SlaveError(str(exc)) from exc
    problems = fmu_problems(path)
    if problems:
        more = f" (and {len(problems) - 2} more)" if len(problems) > 2 else ""
        raise SlaveError(f"{name or path}: the FMU disagrees with itself: {'; '.join(problems[:2])}"
                         f"{more}; rebuild it (contouring fmus build) or check it with "
                         f"contouring fmus validate")


def check_fmu_dir(fmu_dir: str | Path, kinds: Iterable[str]) -> None:
    """:func:`check_fmu` for the user's FMUs of ``kinds`` in ``fmu_dir`` (a missing one is
    left to the FMU factory to name).

    Raises
    ------
    SlaveError
    """
    for kind in sorted(set(kinds)):
        path = Path(fmu_dir) / f"{kind}.fmu"
        if path.is_file():
            check_fmu(path)
