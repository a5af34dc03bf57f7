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

from collections.abc import Sequence
from dataclasses import dataclass, fields
from types import SimpleNamespace
from typing import Any

from components.arrays import SCALAR
from components.block import Block, Element, Fault, State, nan_input
from components.parameters import param, validate
from components.ports import AXES, Port, xy


def jacobian(v_ref_x: float, v_ref_y: float) -> tuple[float, float, float, float]:
    """Entries ``(J11, J12, J21, J22)`` of Eq. 15 for a reference velocity [m/s]: the
    normal of :func:`hold_frame` (renewed at any nonzero speed) and its rotation.

    Raises
    ------
    ValueError
        If the reference speed is zero (Eq. 15 is undefined there).
    """
    fresh, _, nx, ny, _ = hold_frame(SCALAR, 5e-324, False, 0.0, 0.0, v_ref_x, v_ref_y)
    if not fresh:
        raise ValueError(
            f"Eq. 15 is undefined for a zero reference velocity ({v_ref_x!r}, {v_ref_y!r})"
        )
    return nx, ny, -ny, nx


def enabled_param() -> Any:
    """The ``enabled`` field of every contour block: false keeps the block in the loop with
    its current off, its estimates recorded (``--no-contour``)."""
    return param(True, "1", "apply the contour current (false: estimate only)")


def v_min_param(held: str = "frame") -> Any:
    """The ``v_min`` field of every contour block that holds its frame (or ``held``) below a
    reference speed, where Eq. 15 is undefined."""
    return param(1.0e-5, "m/s", f"reference speed below which the last {held} is held",
                 positive=True)


def hold_frame(xp: Any, v_min: Any, has_frame: Any, nx: Any, ny: Any, vx: Any,
               vy: Any) -> tuple[Any, Any, Any, Any, Any]:
    """Eq. 15's unit normal and its hold, the frame rule of every block and of the metrics.

    The first row of Eq. 15 (the second is its rotation), the unit normal right of travel,
    :math:`(n_x, n_y) = (\\dot q_y^{ref}, -\\dot q_x^{ref}) / \\|v\\|` (Eq. 7's speed), renewed
    where the reference speed is at least ``v_min``, else the frame ``(nx, ny)`` held so
    far kept.  Returns ``(fresh, has_frame, nx, ny, speed)``.  One step of the hold a
    block does; :func:`orchestration.results.metrics.reference_frame` holds it over a
    series, :func:`jacobian` takes the matrix.  ``xp`` an array namespace (numpy will do).
    """
    speed = xp.hypot(vx, vy)  # Eq. 7
    fresh = speed >= v_min
    if xp.all(fresh):
        return fresh, has_frame | fresh, vy / speed, -vx / speed, speed  # Eq. 15
    safe = xp.where(fresh, speed, 1.0)
    return (fresh, has_frame | fresh, xp.where(fresh, vy / safe, nx),
            xp.where(fresh, -vx / safe, ny), speed)


def frame_errors(nx: Any, ny: Any, e_x: Any, e_y: Any) -> tuple[Any, Any]:
    """Eqs. 24-25: the axis errors ``(e_x, e_y)`` in the path frame of normal ``(nx, ny)``.

    .. math:: [e_n\\; e_t]^T = \\mathbf J\\, [e_x\\; e_y]^T, \\quad
              \\mathbf J = \\begin{bmatrix} n_x & n_y \\\\ -n_y & n_x \\end{bmatrix}
    """
    return nx * e_x + ny * e_y, -ny * e_x + nx * e_y


def frame_to_axes(nx: Any, ny: Any, f_n: Any, f_t: Any) -> tuple[Any, Any]:
    """Eq. 28's :math:`\\mathbf J^T`: a normal and a tangential component back on the axes."""
    return nx * f_n - ny * f_t, ny * f_n + nx * f_t


def frame_state(*held: Port, direction: str = "n",
                meaning: str = "unit normal of Eq. 15 held") -> tuple[Element, ...]:
    """The state every contour block starts with: ``has_frame`` and the direction held
    (``n``, Eq. 15's normal), then the outputs ``held`` of the last step, which the block
    keeps while it has no frame (in the outputs' order, so the native core copies them)."""
    out = [Element("has_frame", "1", "1 once a frame exists, else 0", flag=True),
           Element(direction, "1", meaning, axes=True)]
    return (*out, *held_outputs(held))


def held_outputs(ports: Sequence[Port]) -> tuple[Element, ...]:
    """One element per output (an x/y pair as one per-axis element), held while there is
    no frame."""
    out: list[Element] = []
    for port in ports:
        name, _, axis = port.name.partition(".")
        if axis and axis != AXES[0]:
            continue
        out.append(Element(name, port.unit, f"{name} of the last step (held while there is no "
                           "frame)", axes=bool(axis)))
    return tuple(out)


#: The reference speed of a step (Eq. 7), an element of every block on Eq. 15: the probe
#: of a NaN ``v_ref``, neither memory nor an output.
SPEED = Element("speed", "m/s", "reference speed of the step, Eq. 7", memory=False)


def probe(name: str, unit: str, description: str) -> Element:
    """A value of the step a fault tests, neither memory nor an output."""
    return Element(name, unit, description, memory=False)


def frame_faults(inputs: Sequence[Port], *checked: str) -> tuple[Fault, ...]:
    """The faults of a block on Eq. 15: the reference speed (:data:`SPEED`) NaN for a NaN
    ``v_ref``; the elements ``checked`` NaN, once there is a frame, for a NaN among the
    other inputs (named, measured first)."""
    names = list(dict.fromkeys(p.name.partition(".")[0] for p in inputs if
                               not p.name.startswith("v_ref")))
    names.sort(key=lambda n: n.endswith("_ref"))
    which = f"{', '.join(names[:-1])} or {names[-1]}"
    return (nan_input("speed", "v_ref"), *(Fault(name, f"contour controller input is NaN "
                                                 f"({which})", when="has_frame")
                                           for name in checked))


def _reaching(xp: Any, s: Any, alpha: Any, unit: Any) -> Any:
    """The reaching law of Eq. 27, :math:`|s|^\\alpha \\mathrm{sgn}(s)`, of s [m/s] in ``unit``/s.

    Where ``alpha = 1`` and ``unit = 1`` it is the printed law, ``s`` itself:
    :func:`contour_update` calls it only when some run's law is not.
    """
    scaled, powered = unit != 1.0, alpha != 1.0
    if xp.any(scaled):
        s = xp.where(scaled, s / unit, s)
    if xp.any(powered):
        s = xp.where(powered, xp.copysign(xp.abs(s) ** alpha, s), s)
    return s


def contour_update(xp: Any, p: Any, x: Sequence[Any], u: Sequence[Any], h: float
                   ) -> tuple[Any, ...]:
    """Eqs. 15 and 24-28, the law of :class:`SlidingModeContour` (floats, or arrays of N).

    ``p`` holds the :class:`ContourParams` fields and ``printed`` (Eq. 27 is ``s``
    itself: :meth:`SlidingModeContour.constants`); the state ``x`` is the frame held so far
    (``has_frame``, Eq. 15's normal) and the outputs of the last step, kept while there is
    no frame, then the step's reference speed; ``u`` the inputs in ``INPUTS`` order.
    """
    has_frame, nx, ny, i_cx, i_cy, e_n, e_t, s_n, s_t, _ = x
    qrx, qry, vx, vy, qx, qy, vax, vay = u
    _, has_frame, nx, ny, speed = hold_frame(xp, p.v_min, has_frame, nx, ny, vx, vy)
    en, et = frame_errors(nx, ny, qx - qrx, qy - qry)  # Eqs. 19, 24
    ev_n, ev_t = frame_errors(nx, ny, vax - vx, vay - vy)  # Eqs. 20, 25
    sn = p.C11 * en + ev_n  # Eq. 26
    st = p.C22 * et + ev_t
    if xp.all(p.printed):  # Eq. 27 as printed: s itself
        ic_n, ic_t = -p.k1 * sn, -p.k2 * st
    else:
        ic_n = -p.k1 * _reaching(xp, sn, p.alpha, p.length_unit)  # Eq. 27
        ic_t = -p.k2 * _reaching(xp, st, p.alpha, p.length_unit)
    act = has_frame & p.enabled
    jx, jy = frame_to_axes(nx, ny, ic_n, ic_t)  # Eq. 28
    if xp.all(act):
        i_cx, i_cy = jx, jy
    else:
        i_cx, i_cy = xp.where(act, jx, i_cx), xp.where(act, jy, i_cy)
    if not xp.all(has_frame):  # no frame yet: the outputs of the last step are kept
        en, et = xp.where(has_frame, en, e_n), xp.where(has_frame, et, e_t)
        sn, st = xp.where(has_frame, sn, s_n), xp.where(has_frame, st, s_t)
    return has_frame, nx, ny, i_cx, i_cy, en, et, sn, st, speed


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
    enabled: bool = enabled_param()
    v_min: float = v_min_param()

    def __post_init__(self) -> None:
        validate(self)


class SlidingModeContour(Block):
    """Sliding-mode contour controller, Eqs. 24-28, a sampled controller.

    With ``enabled = False`` it still estimates the contour errors (Eq. 24) and the
    sliding variables (Eq. 26) but outputs zero current, so runs with and without the
    contour controller record the same estimate.

    Ports (DESIGN.md): inputs ``q_ref.*``, ``v_ref.*``, ``q.*``, ``v.*``; outputs
    ``i_c.*`` (Eq. 28), ``e_n``, ``e_t`` (Eq. 24), ``s_n``, ``s_t`` (Eq. 26).
    """

    PARAMS = ContourParams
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
    STATE = State((*frame_state(*OUTPUTS), SPEED), outputs=("i_c", "e_n", "e_t", "s_n", "s_t"),
                  faults=frame_faults(INPUTS, "s_n", "s_t"))
    CONSTANTS = (*(f.name for f in fields(ContourParams)), "printed")
    update = staticmethod(contour_update)

    def constants(self, p: ContourParams) -> SimpleNamespace:
        """The parameters and whether Eq. 27 is the printed law (``alpha = 1``, SI ``s``)."""
        return SimpleNamespace(**{f.name: getattr(p, f.name) for f in fields(p)},
                               printed=p.alpha == 1.0 and p.length_unit == 1.0)
