"""Is a ``.fmu`` file a whole FMU archive?  One check for every reader of FMUs.

An empty, truncated, text or byte-flipped ``.fmu`` is refused here with a message naming
the file and what is wrong, before fmpy extracts it (where it would end in a
``BadZipFile`` traceback or, for a flipped byte, a ``Bad CRC-32`` half-way through).
"""

from __future__ import annotations

import zipfile
import zlib
from pathlib import Path

from components.common.errors import ContouringError
from fmus import FMU_NAMES


class FMUFileError(ContouringError, ValueError):
    """A ``.fmu`` file is missing or not a whole FMU archive; the message names the file."""


def check_archive(path: str | Path) -> Path:
    """Check that ``path`` is a zip archive whose every member passes its CRC-32 and that
    holds a ``modelDescription.xml``; return it as a Path.

    Raises
    ------
    FMUFileError
        Naming the file: missing, empty, not a zip archive (truncated or text), a member
        failing its CRC, or no model description.
    """
    path = Path(path)
    if not path.is_file():
        raise FMUFileError(f"{path}: no such FMU file")
    if path.stat().st_size == 0:
        raise FMUFileError(f"{path}: the file is empty, not an FMU archive")
    try:
        with zipfile.ZipFile(path) as zf:
            bad = zf.testzip()  # reads every member: CRC-32 and decompression
            names = set(zf.namelist())
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError) as exc:
        raise FMUFileError(f"{path}: not a whole FMU (zip) archive ({exc})") from exc
    if bad is not None:
        raise FMUFileError(f"{path}: member {bad!r} fails its CRC-32 check (the file is damaged)")
    if "modelDescription.xml" not in names:
        raise FMUFileError(f"{path}: the archive holds no modelDescription.xml")
    return path


def missing_fmus(fmu_dir: str | Path) -> list[str]:
    """The FMUs of :data:`fmus.FMU_NAMES` that ``fmu_dir`` lacks (``"XYStage.fmu"`` ...)."""
    return [f"{n}.fmu" for n in FMU_NAMES if not (Path(fmu_dir) / f"{n}.fmu").is_file()]
