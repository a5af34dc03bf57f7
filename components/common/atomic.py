"""Files the user asked for are complete or absent (the one write-then-rename of the project).

Every output of the CLI and of the Python API (results CSV and JSON, Parquet, plots, FMUs,
SSP archives, container FMUs, reference tables) is written through :func:`atomic_output`
(files that belong together, a CSV and its sidecar, the FMUs of one build, through
:func:`atomic_outputs`: all or none): the writer gets a temporary name in the
destination's own folder (so the final rename is atomic on POSIX and Windows), and the
file appears under the name asked for only once the writer has finished without an
exception. On failure the temporary file is removed and the error
propagates; a file that was already there under the final name is left untouched. An
output that holds an incomplete run goes under :func:`partial_path` (``run.partial.csv``).

Before anything runs, :func:`check_outputs` refuses an output that is one of the
command's inputs or another of its outputs (the same file, by device and inode, not only
by spelling: a hard link, a symlink, ``./a`` and ``a`` are caught), and an output that
exists but is not a regular file (a device such as ``/dev/null`` or ``/dev/full``, a FIFO,
a socket): a rename would replace the node itself. :func:`atomic_output` refuses the
latter too, for callers that skip the check.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from components.common.errors import ContouringError

#: What a path given for an output may be: one file, several (a CSV and its sidecar), or none.
Paths = str | Path | Iterable[str | Path] | None


class OutputError(ContouringError, ValueError):
    """An output would destroy an input or another output, or is not a regular file.

    Attributes
    ----------
    parameter : str
        The name of the output as the caller gave it (a parameter ``out``, or a CLI flag
        ``--out``), for the caller to map to its own spelling; ``parameters`` is
        ``(parameter,)``.
    """

    def __init__(self, message: str, parameter: str):
        super().__init__(message, parameters=(parameter,))
        self.parameter = parameter


def partial_path(path: str | Path) -> Path:
    """Where an incomplete run's file goes instead of ``path``: ``run.csv`` -> ``run.partial.csv``.

    A file under the name the user asked for is always a complete run.
    """
    path = Path(path)
    return path.with_name(f"{path.stem}.partial{path.suffix}")


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISDIR, "a directory")):
        if test(mode):
            return name
    return "not a regular file"


def check_writable(path: str | Path, parameter: str = "path") -> None:
    """Refuse an existing ``path`` that is not a regular file (after following symlinks).

    The outputs are written by renaming a finished temporary file over the name: that
    would replace a device node (``/dev/null``, ``/dev/full``), a FIFO or a socket with a
    regular file. Such outputs are refused, never streamed into (``docs/reliability.md``).

    Raises
    ------
    OutputError
    """
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        return
    except OSError:
        return  # unreadable metadata: the write itself will say why
    if not stat.S_ISREG(mode):
        raise OutputError(f"{parameter} {path} is {_kind(mode)}, not a regular file: outputs "
                          f"are written as whole files; give a file name", parameter)


def _identity(path: Path) -> tuple:
    """The same key for two names of one file: (device, inode) when it exists, else the
    absolute path with its folder's symlinks resolved."""
    try:
        st = os.stat(path)
        return ("inode", st.st_dev, st.st_ino)
    except OSError:
        return ("name", os.path.join(os.path.realpath(path.parent), path.name))


def _paths(value: Paths) -> list[Path]:
    if value is None:
        return []
    if isinstance(value, str | os.PathLike):
        return [Path(value)]
    return [Path(v) for v in value if v is not None]


def check_outputs(inputs: Mapping[str, Paths], outputs: Mapping[str, Paths],
                  folders: Mapping[str, str | Path | None] | None = None) -> None:
    """Refuse, before anything runs, outputs that would destroy an input or each other.

    Parameters
    ----------
    inputs : mapping
        ``{name: path or paths}`` of what the command reads (a reference table *and* its
        sidecar, an image, a sweep file); ``None`` values are skipped.
    outputs : mapping
        ``{name: path or paths}`` of every file the command may write under that name
        (a CSV, its sidecar, their ``.partial`` names); ``None`` values are skipped.
    folders : mapping, optional
        ``{name: folder}`` of output folders: one that exists must be a directory.

    Raises
    ------
    OutputError
        Its ``parameter`` is the output's name: for an output that is the same file as an
        input (``out ref.csv is the input reference``), as another output, or an existing
        path that is not a regular file (:func:`check_writable`), or an output folder
        that is not a directory.
    """
    for name, folder in (folders or {}).items():
        if folder is not None and os.path.exists(folder) and not os.path.isdir(folder):
            mode = os.stat(folder).st_mode
            raise OutputError(f"{name} {folder} is {_kind(mode) if not stat.S_ISREG(mode) else 'a file'}, "
                              f"not a folder", name)
    seen: dict[tuple, tuple[str, Path, bool]] = {}
    for name, value in inputs.items():
        for path in _paths(value):
            seen.setdefault(_identity(path), (name, path, True))
    for name, value in outputs.items():
        for path in _paths(value):
            check_writable(path, name)
            key = _identity(path)
            other = seen.get(key)
            if other is not None and other[0] != name:
                other_name, other_path, is_input = other
                what = "the input" if is_input else "also the output"
                same = "" if str(other_path) == str(path) else f" ({other_path})"
                raise OutputError(f"{name} {path} is {what} {other_name}{same}: it would be "
                                  f"overwritten; give another file name", name)
            seen.setdefault(key, (name, path, False))


@contextmanager
def atomic_output(path: str | Path, mode: int = 0o644) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it to ``path`` when the block succeeds
    (the one-file case of :func:`atomic_outputs`: the same ``mode`` and refusals).

    Examples
    --------
    >>> with atomic_output("run.csv") as tmp:          # doctest: +SKIP
    ...     df.to_csv(tmp)
    """
    with atomic_outputs([path], mode) as (tmp,):
        yield tmp


@contextmanager
def atomic_outputs(paths: Iterable[str | Path], mode: int = 0o644) -> Iterator[list[Path]]:
    """Yield one temporary path beside each of ``paths``; when the block succeeds, move
    them all into place (in order), else remove them all: the files that belong together
    (a CSV and its sidecar, the FMUs of one build) appear together or not at all.

    Parameters
    ----------
    paths
        The files the user asked for. Their folders are created if missing.
    mode
        Permission bits of the finished files (``mkstemp`` would leave 0600).

    Raises
    ------
    OutputError
        If one of ``paths`` exists and is not a regular file (:func:`check_writable`).
    """
    paths = [Path(p) for p in paths]
    for path in paths:
        check_writable(path)
    staged: list[tuple[Path, Path]] = []
    try:
        for path in paths:
            path.parent.mkdir(parents=True, exist_ok=True)
            try:
                handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp",
                                                dir=path.parent)
            except OSError as exc:
                raise _as_user_path(exc, path) from exc
            os.close(handle)
            staged.append((Path(name), path))
        try:
            yield [tmp for tmp, _ in staged]
            for tmp, _ in staged:
                os.chmod(tmp, mode)
            for tmp, path in staged:
                os.replace(tmp, path)
        except OSError as exc:
            for tmp, path in staged:
                if exc.filename is None or str(exc.filename) in (str(tmp), str(path.parent)):
                    raise _as_user_path(exc, path) from exc
            raise
    finally:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)


def _as_user_path(exc: OSError, path: Path) -> OSError:
    """``exc`` naming the file the user asked for, not its temporary name
    (``[Errno 13] ... '.L.fmu.u9gc16da.tmp'`` would name a file they never heard of)."""
    named = type(exc)(exc.errno, exc.strerror or str(exc), str(path)) if exc.errno else \
        OSError(f"{path}: {exc}")
    return named
