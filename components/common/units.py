"""The SI units of the FMI and SSP unit definitions, written once.

FMI 2.0 (``BaseUnit``) and SSP 1.0 (``ssc:BaseUnit``) define a unit by the exponents of
the SI base units :data:`BASE_UNITS` (and a factor and offset); :data:`SYMBOLS` gives
those exponents for each unit symbol the blocks' ports and parameters use.
"""

from __future__ import annotations

#: The SI base units of both standards, in their order (``rad`` is a base unit there).
BASE_UNITS: tuple[str, ...] = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")

#: SI base-unit exponents of the unit symbols the blocks use: each base unit, and the
#: derived units N, Hz, V and W.
SYMBOLS: dict[str, dict[str, int]] = {
    **{base: {base: 1} for base in BASE_UNITS},
    "N": {"kg": 1, "m": 1, "s": -2},
    "Hz": {"s": -1},
    "V": {"kg": 1, "m": 2, "s": -3, "A": -1},
    "W": {"kg": 1, "m": 2, "s": -3},
}
