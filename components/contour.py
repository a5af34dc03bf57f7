"""Contour transform (Eq. 15) and sliding-mode contour controller (Eqs. 24-28).

The Jacobian of Eq. 15 is built from the reference velocity alone:

.. math::

    \\mathbf J = \\frac{1}{\\|v\\|}
    \\begin{bmatrix} \\dot q_y^{ref} & -\\dot q_x^{ref} \\\\
                     \\dot q_x^{ref} & \\dot q_y^{ref} \\end{bmatrix},
    \\qquad \\|v\\| = \\sqrt{(\\dot q_x^{ref})^2 + (\\dot q_y^{ref})^2} \\quad \\text{(Eq. 7)}

Its first row is the unit normal to the path (pointing to the right of the direction of
travel: outward on a counter-clockwise contour), its second row the unit tangent; J is a
rotation, so :math:`\\mathbf J^{-1} = \\mathbf J^T`.  The tracking errors are mapped into
this frame (Eqs. 24-25), a sliding surface is formed (Eq. 26), the control is
:math:`-\\mathrm{diag}(k_1, k_2)\\, |s|^\\alpha \\mathrm{sgn}(s)` (Eq. 27, and
:math:`[k_1\\; k_2]` acts as a diagonal gain) and mapped back to the axes with
:math:`\\mathbf J^T` (Eq. 28).

Two readings of Eq. 27 are parameters (``docs/paper-notes.md``):

- ``alpha``: the printed law is :math:`|s|\\mathrm{sgn}(s)`, which is :math:`s` itself;
  ``alpha = 1`` (default) reads it literally (a linear law), ``alpha < 1`` as the
  power-rate reaching law :math:`|s|^\\alpha \\mathrm{sgn}(s)` whose exponent may have been
  lost in typesetting;
- ``length_unit``: Table 1 gives k1, k2 without a length unit.  The sliding variable is
  expressed in ``length_unit``/s before the reaching law (``1`` m: SI, the default;
  ``0.001``: k1, k2 in A per mm/s, 1000 times the SI gain at ``alpha = 1``).  C11 and
  C22 are 1/s in every unit.

Eq. 15 is undefined where the reference speed vanishes (start and end of a motion).
Below ``v_min`` the controller *holds the last valid frame*; before any valid frame
exists (the stage has not started) it has no frame and outputs zero current and zero
errors.  Holding is continuous in time, needs no knowledge of the path, and is what the
frame converges to as the speed goes to zero along a smooth path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from components.parameters import SignalError, check_step, param, validate
from components.ports import Port, xy


def jacobian(v_ref_x: float, v_ref_y: float) -> tuple[float, float, float, float]:
    """Entries ``(J11, J12, J21, J22)`` of Eq. 15 for a reference velocity [m/s].

    Raises
    ------
    ValueError
        If the reference speed is zero (Eq. 15 is undefined there).
    """
    speed = math.hypot(v_ref_x, v_ref_y)  # Eq. 7
    if not speed > 0.0:
        raise ValueError(
            f"Eq. 15 is undefined for a zero reference velocity ({v_ref_x!r}, {v_ref_y!r})"
        )
    nx, ny = _unit_normal(v_ref_x, v_ref_y, speed)
    return nx, ny, -ny, nx


def _unit_normal(v_ref_x: float, v_ref_y: float, speed: float) -> tuple[float, float]:
    """First row of Eq. 15 (the second is its rotation): the unit normal right of travel."""
    return v_ref_y / speed, -v_ref_x / speed


def _reaching(s: float, alpha: float, unit: float) -> float:
    """The reaching law of Eq. 27, :math:`|s|^\\alpha \\mathrm{sgn}(s)`, of s [m/s] in ``unit``/s."""
    if unit != 1.0:
        s = s / unit
    if alpha == 1.0:
        return s
    return math.copysign(abs(s) ** alpha, s)


@dataclass(frozen=True)
class ContourParams:
    """Sliding-mode contour controller parameters (Table 1)."""

    C11: float = param(700.0, "1/s", "sliding surface gain, normal direction (Eq. 26)",
                       nonnegative=True)
    C22: float = param(700.0, "1/s", "sliding surface gain, tangential direction (Eq. 26)",
                       nonnegative=True)
    k1: float = param(10.0, "A.s/m", "control gain, normal direction (Eq. 27)", nonnegative=True)
    k2: float = param(10.0, "A.s/m", "control gain, tangential direction (Eq. 27)",
                      nonnegative=True)
    alpha: float = param(1.0, "1", "exponent of the reaching law |s|^alpha sgn(s), Eq. 27 "
                         "(1: the printed law, linear)", positive=True)
    length_unit: float = param(1.0, "m", "length unit of s in Eq. 27, so k1, k2 are in A per "
                               "(length_unit/s)^alpha (1: SI, 0.001: A per mm/s)",
                               positive=True)
    enabled: bool = param(True, "1", "apply the contour current (false: estimate only)")
    v_min: float = param(1.0e-5, "m/s", "reference speed below which the last frame is held",
                         positive=True)

    def __post_init__(self) -> None:
        validate(self)


class SlidingModeContour:
    """Sliding-mode contour controller, Eqs. 24-28, a sampled controller.

    With ``enabled = False`` it still estimates the contour errors (Eq. 24) and the
    sliding variables (Eq. 26) but outputs zero current, so runs with and without the
    contour controller record the same estimate.

    Ports (DESIGN.md): inputs ``q_ref.*``, ``v_ref.*``, ``q.*``, ``v.*``; outputs
    ``i_c.*`` (Eq. 28), ``e_n``, ``e_t`` (Eq. 24), ``s_n``, ``s_t`` (Eq. 26).
    """

    INPUTS: tuple[Port, ...] = (
        *xy("q_ref", "m", "reference position"),
        *xy("v_ref", "m/s", "reference velocity"),
        *xy("q", "m", "measured position"),
        *xy("v", "m/s", "measured velocity"),
    )
    OUTPUTS: tuple[Port, ...] = (
        *xy("i_c", "A", "contour correction current, Eq. 28"),
        Port("e_n", "m", "contour error estimate along the path normal, Eq. 24"),
        Port("e_t", "m", "tracking error estimate along the path tangent, Eq. 24"),
        Port("s_n", "m/s", "sliding variable, normal direction, Eq. 26"),
        Port("s_t", "m/s", "sliding variable, tangential direction, Eq. 26"),
    )

    def __init__(self, params: ContourParams | None = None) -> None:
        self.params = params if params is not None else ContourParams()
        self.reset()

    def reset(self) -> None:
        """No frame yet, zero outputs."""
        self.frame: tuple[float, float] | None = None  # unit normal (nx, ny)
        self.i_c = (0.0, 0.0)
        self.e_n = self.e_t = self.s_n = self.s_t = 0.0

    def step(
        self,
        q_ref: tuple[float, float],
        v_ref: tuple[float, float],
        q: tuple[float, float],
        v: tuple[float, float],
        h: float,
    ) -> tuple[float, float]:
        """Contour current ``(i_cx, i_cy)`` [A] for the inputs at t (held over ``h``)."""
        if not h > 0.0:
            check_step(h)
        p = self.params
        vx, vy = v_ref
        speed = math.hypot(vx, vy)
        if speed >= p.v_min:
            self.frame = _unit_normal(vx, vy, speed)  # Eq. 15
        elif speed != speed:
            raise SignalError("input 'v_ref' is NaN")
        if self.frame is None:
            return self.i_c
        nx, ny = self.frame  # J = [[nx, ny], [-ny, nx]]
        ex = q[0] - q_ref[0]  # Eq. 19
        ey = q[1] - q_ref[1]
        evx = v[0] - vx  # Eq. 20
        evy = v[1] - vy
        e_n = nx * ex + ny * ey  # Eq. 24
        e_t = -ny * ex + nx * ey
        ev_n = nx * evx + ny * evy  # Eq. 25
        ev_t = -ny * evx + nx * evy
        s_n = p.C11 * e_n + ev_n  # Eq. 26
        s_t = p.C22 * e_t + ev_t
        if s_n != s_n or s_t != s_t:
            raise SignalError("contour controller input is NaN (q, v or q_ref)")
        if p.enabled:
            ic_n = -p.k1 * _reaching(s_n, p.alpha, p.length_unit)  # Eq. 27
            ic_t = -p.k2 * _reaching(s_t, p.alpha, p.length_unit)
            self.i_c = (nx * ic_n - ny * ic_t, ny * ic_n + nx * ic_t)  # Eq. 28, J^T
        self.e_n, self.e_t, self.s_n, self.s_t = e_n, e_t, s_n, s_t
        return self.i_c

    def output_values(self) -> list[float]:
        """Outputs in :attr:`OUTPUTS` order."""
        return [self.i_c[0], self.i_c[1], self.e_n, self.e_t, self.s_n, self.s_t]

    def step_values(self, u: list[float], h: float) -> list[float]:
        """Port view: inputs in :attr:`INPUTS` order, outputs held over the step."""
        self.step((u[0], u[1]), (u[2], u[3]), (u[4], u[5]), (u[6], u[7]), h)
        return self.output_values()
