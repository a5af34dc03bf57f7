"""FMI 2.0 runtime of the FMUs: :class:`CatalogueSlave` over pythonfmu's ``Fmi2Slave``.

The slave script of an FMI 2.0 FMU is ``class XYStage(CatalogueSlave): ...`` (see
:mod:`fmus._adapter`, which declares and steps the block).  pythonfmu (>= 0.7) takes the
FMU's class from the script as the ``Fmi2Slave`` subclass with the longest method
resolution order, which is the named class, not :class:`CatalogueSlave` imported beside it.
A refused step returns ``False``: ``fmi2Discard``.

Bundled into every FMI 2.0 FMU with :mod:`fmus._adapter` and pythonfmu (by its builder).
"""

from __future__ import annotations

from pythonfmu import (
    Boolean,
    DefaultExperiment,
    Fmi2Causality,
    Fmi2Slave,
    Fmi2Variability,
    Integer,
    Real,
    String,
)
from pythonfmu.enums import Fmi2Status

from fmus._adapter import CatalogueBlock, FmiApi


class UnitReal(Real):
    """A pythonfmu :class:`~pythonfmu.Real` that writes its SI ``unit`` into the XML."""

    def __init__(self, name: str, unit: str, **kwargs: object) -> None:
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        node.find("Real").set("unit", self.unit)
        return node


#: pythonfmu's FMI 2.0 API.
FMI2 = FmiApi("fmi2", Fmi2Causality, Fmi2Variability,
              {"Real": UnitReal, "Integer": Integer, "Boolean": Boolean, "String": String},
              Fmi2Status.error, DefaultExperiment)


class CatalogueSlave(CatalogueBlock, Fmi2Slave):
    """An FMI 2.0 FMU of the block catalogue: subclass it with the class named after the entry."""

    api = FMI2
