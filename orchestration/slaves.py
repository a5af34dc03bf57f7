"""Slaves the master steps: the slave protocol of DESIGN.md and its direct backend.

A slave has named, ordered inputs and outputs and the call order

``setup(parameters, start_time, step_size)`` -> ``initialize()`` ->
(``set_inputs(values)`` -> ``do_step(t, h)`` -> ``get_outputs()``)* -> ``terminate()``

(the vocabulary of libcosim: an *execution* steps *slaves*; FMI 2.0 co-simulation
has the same order).  Values are plain sequences of floats in port order, so the
master moves them by index and an FMU slave can pass them to FMI in one call.

This module holds the protocol and the *direct* backend: the ``components`` block
called in-process.  The FMU backend (:mod:`orchestration.fmu_slave`) implements the same
protocol over ``fmpy.fmi2.FMU2Slave``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Protocol

from components.catalogue import UnknownBlockError, default_parameters, spec
from components.parameters import with_values

__all__ = ["DirectSlave", "Slave", "SlaveError", "UnknownBlockError", "default_parameters"]


class SlaveError(RuntimeError):
    """A slave failed during a step; the message names the slave, variable and time."""


class Slave(Protocol):
    """What the master needs of a slave (see the module docstring for the call order)."""

    name: str
    kind: str
    input_names: tuple[str, ...]
    output_names: tuple[str, ...]
    sampled: bool

    def setup(self, parameters: Mapping[str, Any], start_time: float, step_size: float) -> None:
        """Apply parameter values (flat names) before initialization."""

    def initialize(self) -> None:
        """Leave initialization: the initial outputs are available."""

    def set_inputs(self, values: Sequence[float]) -> None:
        """Inputs in ``input_names`` order for the coming step."""

    def do_step(self, t: float, h: float) -> None:
        """Advance from ``t`` to ``t + h``."""

    def get_outputs(self) -> Sequence[float]:
        """Outputs in ``output_names`` order."""

    def terminate(self) -> None:
        """Release resources."""


class DirectSlave:
    """A ``components`` block as a slave, called in-process (no FMI).

    Parameters
    ----------
    name : str
        Instance name in the system (``"Plant"``).
    kind : str
        Block kind, a name of the block catalogue (``"XYStage"``,
        :mod:`components.catalogue`).
    """

    def __init__(self, name: str, kind: str) -> None:
        self.name = name
        self.kind = kind
        self.spec = block = spec(kind)
        self.sampled = block.sampled
        self.input_names = tuple(p.name for p in block.inputs)
        self.output_names = tuple(p.name for p in block.outputs)
        self.block = None
        self._u: Sequence[float] = (0.0,) * len(self.input_names)
        self._y: Sequence[float] = ()

    def setup(self, parameters: Mapping[str, Any], start_time: float, step_size: float) -> None:
        self.block = self.spec.block(with_values(self.spec.defaults(), parameters))

    def initialize(self) -> None:
        self._y = self.block.output_values()

    def set_inputs(self, values: Sequence[float]) -> None:
        self._u = values

    def do_step(self, t: float, h: float) -> None:
        try:
            self._y = self.block.step_values(self._u, h)
        except (ValueError, RuntimeError) as exc:
            raise SlaveError(f"{self.name} ({self.kind}) at t = {t:.6f} s: {exc}") from exc

    def get_outputs(self) -> Sequence[float]:
        return self._y

    def terminate(self) -> None:
        self.block = None
