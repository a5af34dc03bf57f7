"""FMI 3.0 runtime of the FMUs: :class:`CatalogueSlave` over pythonfmu3's ``Fmi3Slave``.

The slave script of an FMI 3.0 FMU is ``class XYStage(CatalogueSlave, Fmi3Slave): ...``
(see :mod:`fmus._adapter`, which declares and steps the block).  ``Fmi3Slave`` is named in
the class statement because pythonfmu3 finds the FMU's class by a pattern on the script's
text (``class <name>(... Fmi3Slave ...):``), not by inheritance.  Ports and Real
parameters are ``Float64`` with the unit of the catalogue, integers ``Int32``.  A refused
step returns ``fmi3Discard`` (an ``Fmi3StepResult``).

Bundled into every FMI 3.0 FMU with :mod:`fmus._adapter` and pythonfmu3 (by its builder).
"""

from __future__ import annotations

from pythonfmu3 import (
    Boolean,
    DefaultExperiment,
    Float64,
    Fmi3Causality,
    Fmi3Slave,
    Fmi3Status,
    Fmi3StepResult,
    Fmi3Variability,
    Int32,
    String,
)

from fmus._adapter import CatalogueBlock, FmiApi

#: pythonfmu3's FMI 3.0 API (the same type mapping as :data:`fmus.portdoc.FMI3_TYPES`).
FMI3 = FmiApi("fmi3", Fmi3Causality, Fmi3Variability,
              {"Real": Float64, "Integer": Int32, "Boolean": Boolean, "String": String},
              Fmi3Status.error, DefaultExperiment, time_variable=True)


class CatalogueSlave(CatalogueBlock, Fmi3Slave):
    """An FMI 3.0 FMU of the block catalogue: subclass it (with ``Fmi3Slave``) as the entry's name."""

    api = FMI3

    def do_step(self, current_time, step_size):
        """The adapter's step as an ``Fmi3StepResult``: pythonfmu3's wrapper reads its
        ``status`` and ``terminateSimulation``, which a bare ``bool`` lacks (two failed
        attribute look-ups, each an exception raised and cleared, on every step)."""
        return _STEPPED if self.adapter.do_step(current_time, step_size) else _DISCARDED


#: The two results of a step: taken, or refused (logged by the adapter).
_STEPPED = Fmi3StepResult(status=Fmi3Status.ok)
_DISCARDED = Fmi3StepResult(status=Fmi3Status.discard)
