"""Files the user asked for are complete or absent.

Every output of the CLI and of the Python API (results CSV and JSON, Parquet, plots, FMUs,
SSP archives, container FMUs) is written through :func:`atomic_output`: the writer gets a
temporary name in the destination's own folder (so the final rename is atomic on POSIX
and Windows), and the file appears under the name asked for only once the writer has
finished without an exception. On failure the temporary file is removed and the error
propagates; a file that was already there under the final name is left untouched.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


@contextmanager
def atomic_output(path: str | Path, mode: int = 0o644) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it to ``path`` when the block succeeds.

    Parameters
    ----------
    path
        The file the user asked for. Its folder is created if missing.
    mode
        Permission bits of the finished file (``mkstemp`` would leave 0600).

    Examples
    --------
    >>> with atomic_output("run.csv") as tmp:          # doctest: +SKIP
    ...     df.to_csv(tmp)
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
