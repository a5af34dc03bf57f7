"""Ctrl-C and SIGTERM, one way: a run cut short by either is an interruption.

A terminal's Ctrl-C sends SIGINT; a container runtime, a batch scheduler or ``kill`` send
SIGTERM first. Both end a run the same way (:func:`deferred`: the master stops between
two steps and returns what it recorded, so a partial file is written), and outside a run
both raise :class:`KeyboardInterrupt` (:func:`terminate_as_interrupt`, installed by the
``contouring`` command), so every ``finally`` runs: clusters are closed (no leaked
semaphores), temporary files removed.

The exit status is 128 + the signal number, as a shell reports it: 130 for Ctrl-C, 143 for
SIGTERM (:func:`exit_status`).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Callable, Iterator

#: The signals that interrupt a run.
SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: How the error of a run stopped by Ctrl-C (SIGINT) begins.
INTERRUPTED = "interrupted by the user (Ctrl-C)"
#: How the error of a run stopped by SIGTERM begins.
TERMINATED = "interrupted by SIGTERM"
_MESSAGES = {signal.SIGINT: INTERRUPTED, signal.SIGTERM: TERMINATED}
#: The last interrupting signal this process received (SIGINT when none was recorded:
#: a KeyboardInterrupt raised by Python's own handler).
_last = [signal.SIGINT]


def message(signum: int) -> str:
    """The start of the error of a run stopped by ``signum``."""
    return _MESSAGES.get(signum, f"interrupted by signal {signum}")


def is_interruption(error: str | None) -> bool:
    """Whether a run's ``error`` says it was stopped by Ctrl-C or SIGTERM."""
    return bool(error) and error.startswith(tuple(_MESSAGES.values()))


def exit_status(error: str | None = None) -> int:
    """128 + the signal that stopped the run (from its ``error``, else the last received)."""
    for signum, text in _MESSAGES.items():
        if error and error.startswith(text):
            return 128 + signum
    return 128 + _last[0]


def last_signal() -> int:
    """The last of :data:`SIGNALS` received (SIGINT if none was recorded)."""
    return _last[0]


@contextlib.contextmanager
def deferred() -> Iterator[Callable[[], int]]:
    """Hold Ctrl-C and SIGTERM until the caller looks: yields a function returning the
    signal received so far (0 for none).

    The master checks it between two steps, so the signal never reaches Python code
    inside an FMU (pythonfmu would report it as an FMU fatal error). Outside the main
    thread (a sweep worker) signals cannot be caught and it never fires.
    """
    hit = [0]
    if threading.current_thread() is not threading.main_thread():
        yield lambda: 0
        return

    def handler(signum, frame):
        hit[0] = signum
        _last[0] = signum

    previous = {s: signal.signal(s, handler) for s in SIGNALS}
    try:
        yield lambda: hit[0]
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _raise(signum, frame):
    _last[0] = signum
    raise KeyboardInterrupt(message(signum))


@contextlib.contextmanager
def terminate_as_interrupt() -> Iterator[None]:
    """Within the block SIGTERM raises :class:`KeyboardInterrupt`, as Ctrl-C does (main
    thread only; a no-op elsewhere); the previous handler is restored after."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _last[0] = signal.SIGINT
    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
