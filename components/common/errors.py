"""The root of the library's errors: every one names the parameters its message names.

A library message names parameters by their Python names (``"raise feed or
sample_time"``) and lists them in ``parameters``, for a front end to word the message with
its own flags (``orchestration.cli.common.flagged`` and its table ``FLAGS``). Every error
class of ``components``, ``fmus``, ``trajectory`` and ``orchestration`` derives from
:class:`ContouringError` beside the built-in class callers catch (``ValueError``,
``RuntimeError``), so ``except ContouringError`` catches any of them and ``parameters`` is
always there (``()`` when the message names none).
"""

from __future__ import annotations


class NamesParameters:
    """Mixin of an error (or warning) whose message names parameters by their Python names
    (``"raise feed or sample_time"``) and lists them in ``parameters``, for a front end to
    word the message with its own flags (``orchestration.cli.common.flagged``)."""

    #: the parameters the message names, by their Python names, for a front end to name
    #: its own flags (``orchestration.cli.common.FLAGS``); none unless given
    parameters: tuple[str, ...] = ()

    def __init__(self, message: str = "", parameters: tuple[str, ...] = ()) -> None:
        super().__init__(message)
        self.parameters = tuple(parameters)


class ContouringError(NamesParameters, Exception):
    """Root of every library error; ``parameters`` lists the parameters its message names.

    A library class derives from it and from the built-in class its callers catch::

        class TuneError(ContouringError, ValueError): ...
    """
