"""Unit definitions of an SSD (``ssd:Units``) and of an FMU (``UnitDefinitions``), and values
converted between them.

Both standards define a unit by its SI base-unit exponents and a factor and offset:
:math:`v_{SI} = f\\,v + o` (SSP 1.0 ``ssc:BaseUnit``, FMI 2.0 ``BaseUnit``). A value given
in one unit reaches an FMU variable in another as :math:`(f_1 v + o_1 - o_2) / f_2`, and
only when the exponents agree (``g`` to ``kg``: ``300 g`` is ``0.3 kg``; ``s`` to ``m``:
refused). :func:`convert` does that; :func:`same_unit` tells whether two definitions are
one unit (a connector declared in ``mm`` for an FMU port in ``m`` would need a conversion
the master does not make, so it is refused).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from lxml import etree

from components.common.errors import ContouringError
from components.common.units import BASE_UNITS


class UnitError(ContouringError, ValueError):
    """A unit is undefined, malformed, or cannot be converted to another."""


@dataclass(frozen=True)
class UnitDefinition:
    """One unit: its name, SI base-unit exponents (:data:`BASE_UNITS` order), factor, offset."""

    name: str
    exponents: tuple[int, ...] = (0,) * len(BASE_UNITS)
    factor: float = 1.0
    offset: float = 0.0

    def dimension(self) -> str:
        """The exponents as text (``kg.m.s-2``; ``1`` for none)."""
        parts = [b if e == 1 else f"{b}{e}" for b, e in zip(BASE_UNITS, self.exponents, strict=True) if e]
        return ".".join(parts) or "1"


#: A variable without a unit: dimensionless, factor 1.
DIMENSIONLESS = UnitDefinition("")


def ssd_units(root: etree._Element, ns: Mapping[str, str]) -> dict[str, UnitDefinition]:
    """The ``ssd:Units`` of an SSD tree, by name.

    Raises
    ------
    UnitError
        For an exponent that is not a whole number, or a factor or offset that is not a
        finite number (factor non-zero).
    """
    units = {}
    for unit in root.findall("ssd:Units/ssc:Unit", ns):
        name = unit.get("name") or ""
        base = unit.find("ssc:BaseUnit", ns)
        attrs = dict(base.attrib) if base is not None else {}
        try:
            exponents = tuple(int(attrs.get(b, "0")) for b in BASE_UNITS)
            factor, offset = float(attrs.get("factor", "1")), float(attrs.get("offset", "0"))
        except ValueError as exc:
            raise UnitError(f"ssd:Units: unit {name!r}: {exc}") from None
        if not (math.isfinite(factor) and factor != 0 and math.isfinite(offset)):
            raise UnitError(f"ssd:Units: unit {name!r}: factor {factor!r} and offset {offset!r} "
                            f"must be finite, the factor non-zero")
        units[name] = UnitDefinition(name, exponents, factor, offset)
    return units


def fmu_units(md: Any) -> dict[str, UnitDefinition]:
    """The ``UnitDefinitions`` of an fmpy model description, by name."""
    units = {}
    for unit in md.unitDefinitions:
        base = unit.baseUnit
        if base is None:
            units[unit.name] = UnitDefinition(unit.name)
            continue
        units[unit.name] = UnitDefinition(unit.name, tuple(int(getattr(base, b) or 0) for b in BASE_UNITS),
                                          float(base.factor), float(base.offset))
    return units


def definition(name: str | None, units: Mapping[str, UnitDefinition], where: str) -> UnitDefinition:
    """The definition of unit ``name`` in ``units`` (none or empty: dimensionless).

    Raises
    ------
    UnitError
        When ``name`` is not defined there (``where`` says where it should be).
    """
    if not name:
        return DIMENSIONLESS
    if name not in units:
        raise UnitError(f"unit {name!r} is not defined in {where}")
    return units[name]


def same_unit(a: UnitDefinition, b: UnitDefinition) -> bool:
    """Whether ``a`` and ``b`` are one unit (same exponents, factor and offset)."""
    return a.exponents == b.exponents and math.isclose(a.factor, b.factor, rel_tol=1e-12) \
        and math.isclose(a.offset, b.offset, rel_tol=1e-12, abs_tol=1e-300)


def convert(value: float, src: UnitDefinition, dst: UnitDefinition) -> float:
    """``value`` in unit ``src`` expressed in unit ``dst``: :math:`(f_s v + o_s - o_d) / f_d`.

    Raises
    ------
    UnitError
        When the units measure different things (their exponents differ).
    """
    if src.exponents != dst.exponents:
        raise UnitError(f"unit {src.name or '1'!r} ({src.dimension()}) cannot be converted to "
                        f"{dst.name or '1'!r} ({dst.dimension()})")
    if same_unit(src, dst):
        return value
    return (src.factor * value + src.offset - dst.offset) / dst.factor
