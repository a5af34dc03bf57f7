"""What the foreign engines and the interoperability modules share: their errors, the
experiment times, archives, results.  It lives with the engines (which import nothing of
:mod:`orchestration.interop`); :mod:`orchestration.interop` re-exports it.

:mod:`orchestration.interop.ssp` with its ``ssp_write``, ``ssp_read`` and ``ssp_run`` (SSP export,
reading, the master over an SSP),
:mod:`orchestration.engines.libcosim` (libcosim over an SSP) and :mod:`orchestration.engines.container`
(fmpy's container FMU) all depend on this module and it on none of them, so none of the
three has to import another for an error type or the times:

- :class:`InteropError`, the base of :class:`~orchestration.interop.ssp.SSPError`,
  :class:`~orchestration.engines.libcosim.LibcosimError` and
  :class:`~orchestration.engines.container.ContainerError` (the CLI catches this one);
- :class:`ExperimentTimes`, the start, stop and fixed step of an archive;
- :func:`open_archive`, a zip archive opened only when its every member passes its CRC;
- :func:`check_parameters`, the blocks' own parameter checks before anything is built;
- :func:`player_results`, the tidy results of a run whose reference was played by a
  TrajectoryReference component, with the table the archive carries beside its FMUs.
"""

from __future__ import annotations

import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

from components.catalogue import spec
from components.common.errors import ContouringError
from components.parameters import ParameterError
from components.table import FILE_NAME
from orchestration.engines import slaves
from orchestration.engines.master import RawResult
from orchestration.engines.run_description import LOOK_AHEAD
from orchestration.results import Results, to_results
from orchestration.system import JACOBI, System
from trajectory.table import ReferenceTable

#: The execution mode of every foreign engine here (libcosim's fixed-step algorithm, fmpy's
#: container): each slave steps from the previous step's outputs (the master's "jacobi").
FOREIGN_MODE = JACOBI
#: The name of the loop as one system (the SSP's system, the container FMU's model).
SYSTEM_NAME = "ContouringLoop"
#: The reference table an archive (SSP, container FMU) carries beside the FMUs, and its sidecar.
TABLE_IN_ARCHIVE = f"resources/{FILE_NAME}"
TABLE_SIDECAR = f"resources/{FILE_NAME}.json"


class InteropError(ContouringError, ValueError):
    """An SSP, container FMU or foreign engine cannot be written, read or run.

    The message names the file or element and what was expected; ``parameters`` the
    parameters it names (Python names, for a front end's flags).
    """


@dataclass(frozen=True)
class ExperimentTimes:
    """The default experiment of an archive: start and stop time [s], fixed step [s]."""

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


def open_archive(path: str | Path, what: str, error: type[InteropError]) -> zipfile.ZipFile:
    """Open the zip archive ``path`` after checking that it exists and every CRC holds.

    Parameters
    ----------
    path : path
    what : str
        What the file should be, for the messages (``"SSP"``, ``"container FMU"``).
    error : type
        The :class:`InteropError` subclass to raise.

    Raises
    ------
    InteropError
        ``error``, naming the file: missing, not a zip archive, or a member whose data
        fails its CRC (a byte flipped in transfer, a truncated download).
    """
    path = Path(path)
    if not path.is_file():
        raise error(f"{what} file {str(path)!r} does not exist")
    try:
        zf = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, OSError) as exc:
        raise error(f"{str(path)!r} is not a {what} archive (not a readable zip file: {exc})") from None
    try:
        bad = zf.testzip()
    except (zipfile.BadZipFile, zlib.error, OSError, EOFError, ValueError) as exc:
        zf.close()
        raise error(f"{what} {str(path)!r} is corrupt: {exc}") from None
    if bad is not None:
        zf.close()
        raise error(f"{what} {str(path)!r} is corrupt: member {bad!r} fails its CRC check "
                    f"(copy or download the file again)")
    return zf


def check_parameters(system: System, error: type[InteropError]) -> None:
    """:func:`orchestration.engines.slaves.check_parameters`, its error raised as ``error``.

    The same checks the direct backend applies when it builds a block, so a value the
    blocks refuse (``Plant.M.x = -1``, ``Reference.v_ahead = -1``) is refused before an
    archive is built or a run starts, never at an FMU's initialization.

    Raises
    ------
    InteropError
        ``error``, naming the component and the parameter.
    """
    try:
        slaves.check_parameters(system.components)
    except ParameterError as exc:
        raise error(str(exc)) from exc


def player_results(raw: RawResult, table: ReferenceTable, system: System, *, backend: str,
                   label: str | None, **attrs: str) -> Results:
    """:func:`orchestration.run.to_results` of a run whose Reference component (the
    TrajectoryReference or RepetitiveControl FMU) played ``table``: the look-ahead is that
    component's, the GUIDs those the engine recorded in ``raw.guids``, ``attrs`` go into
    the attrs."""
    reference = next(c for c in system.components if spec(c.kind).plays_table)
    res = to_results(raw, table, system, backend=backend,
                     look_ahead={k: reference.parameters.get(k) for k in LOOK_AHEAD},
                     label=label)
    res.attrs.update(attrs)
    return res
