"""The port view of a block (DESIGN.md, "Ports"): what the FMUs and direct slaves share.

Each block lists its inputs and outputs as :class:`Port` tuples in a fixed order and
implements

- ``output_values()`` -- the outputs now (before the first step: the initial outputs);
- ``step_values(u, h)`` -- take the inputs ``u`` (in ``INPUTS`` order) at time t, advance
  one sample period ``h`` and return the outputs (in ``OUTPUTS`` order).

For the plant the returned outputs are the state at t + h (continuous dynamics
integrated over the step).  For the two controllers they are computed from the inputs
at t and held over the step (sampled controllers, zero-order hold).
"""

from __future__ import annotations

from dataclasses import dataclass

#: The stage's axes, in port order (``q.x``, ``q.y``): the one place they are named.
AXES = ("x", "y")


@dataclass(frozen=True)
class Port:
    """One scalar port: structured name (``"q.x"``), SI unit and description."""

    name: str
    unit: str
    description: str


def xy(name: str, unit: str, description: str) -> tuple[Port, Port]:
    """The x and y ports of a two-axis signal."""
    x, y = (Port(f"{name}.{a}", unit, f"{description} ({a} axis)") for a in AXES)
    return x, y
