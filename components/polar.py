"""Polar contour controller after the paper's ref. [11] (Chen, Liu and Ting), circles only.

In polar coordinates about the centre :math:`c = (c_x, c_y)` of a circular contour of
radius :math:`R` the contour error is, to first order in :math:`e/R`, the radial error

.. math::

    e_r = r - R, \\qquad r = \\|q - c\\|, \\qquad
    \\dot e_r = \\dot r = u_r \\cdot \\dot q, \\qquad u_r = \\frac{q - c}{r},

linear in the radial position, so its dynamics are those of the radial axis.  A PID acts
on it and pushes along the radial direction:

.. math::

    u = K_p e_r + K_i I + K_d \\dot e_r \\quad (I_k = I_{k-1} + h\\, e_{r,k},
    \\text{ backward Euler}), \\qquad i_c = -u\\, u_r.

Signs: :math:`e_r > 0` outside the circle (the paper's :math:`e_n` on a counter-clockwise
circle, :math:`-e_n` on a clockwise one), whatever the sense of travel; the correction
pulls a stage outside the circle inwards.  Unlike the other contour blocks its frame is the
stage's own radial direction, not the reference velocity's, so it needs no reference
input at all: the block reads ``q.*`` and ``v.*``, and the rate :math:`\\dot r` is the
exact derivative of :math:`r` (the circle's reference has :math:`\\dot r_{ref} = 0`).  At the
centre (:math:`r = 0`) the direction is undefined: the last one is held (none before:
zero outputs, nothing integrated).

The block is right only for a reference that *is* this circle:
:func:`check_circle_reference` refuses any other path, naming what is wrong;
:func:`check_reference` is it in the form of a catalogue entry's pre-run check of the
reference (``check_reference(columns, params)``), which the loop calls before any run.

Defaults (``docs/controllers.md``): the circle of Experiment 1 (centre at the origin,
where the trajectory pipeline puts the shape's centre, :math:`R = 150` um); the PID of the
cross-coupled block (the normal-direction rule of Table 1's loop).  No anti-windup (the
reason is the cross-coupled block's, :mod:`components.crosscoupled`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from components.arrays import where_all
from components.block import Block, Element, State, nan_input
from components.contour import enabled_param, frame_state, held_outputs, probe
from components.crosscoupled import DEFAULT_KD, DEFAULT_KI, DEFAULT_KP, pid_gain, pid_step
from components.parameters import ParameterError, param, validate
from components.ports import Port, xy


def polar_step(xp: Any, p: Any, h: Any, has_frame: Any, ux: Any, uy: Any, integral: Any,
               qx: Any, qy: Any, vax: Any, vay: Any, i_cx: Any, i_cy: Any,
               e_r: Any) -> tuple[Any, ...]:
    """One sample of the polar law in the array namespace ``xp``.

    ``p`` holds the :class:`PolarParams` fields; ``has_frame, ux, uy`` the radial unit held
    so far, ``integral`` the PID sum [m.s], ``i_c*, e_r`` the outputs of the last step,
    kept while there is no direction.  Returns ``(has_frame, ux, uy, integral, i_cx, i_cy,
    e_r, r, rate)``; the caller checks ``r`` and ``rate`` for NaN.
    """
    dx = qx - p.centre_x
    dy = qy - p.centre_y
    r = xp.hypot(dx, dy)
    fresh = r > 0.0
    safe = where_all(xp, fresh, r, 1.0)
    ux, uy = where_all(xp, fresh, dx / safe, ux), where_all(xp, fresh, dy / safe, uy)
    has_frame = has_frame | fresh
    e = r - p.R
    rate = ux * vax + uy * vay  # dr/dt
    u, summed = pid_step(xp, p.Kp, p.Ki, p.Kd, integral, e, rate, h)
    act = has_frame & p.enabled
    i_cx, i_cy = where_all(xp, act, -u * ux, i_cx), where_all(xp, act, -u * uy, i_cy)
    # no direction yet: nothing integrated, the outputs of the last step kept
    integral, e_r = where_all(xp, has_frame, summed, integral), where_all(xp, has_frame, e, e_r)
    return has_frame, ux, uy, integral, i_cx, i_cy, e_r, r, rate


@dataclass(frozen=True)
class PolarParams:
    """Polar controller parameters: the circle and the PID (defaults: ``docs/controllers.md``)."""

    centre_x: float = param(0.0, "m", "x of the circle's centre")
    centre_y: float = param(0.0, "m", "y of the circle's centre")
    R: float = param(150e-6, "m", "radius of the circle (Experiment 1: 150 um)", positive=True)
    Kp: float = pid_gain(DEFAULT_KP, "proportional", "the radial error r - R")
    Ki: float = pid_gain(DEFAULT_KI, "integral", "the radial error r - R")
    Kd: float = pid_gain(DEFAULT_KD, "derivative", "the radial error r - R")
    tolerance: float = param(0.1e-6, "m", "largest distance of the reference path from the "
                             "circle that check_circle_reference accepts", positive=True)
    enabled: bool = enabled_param()

    def __post_init__(self) -> None:
        validate(self)


class NotACircleError(ParameterError):
    """The reference path is not the circle a :class:`PolarContour` is given."""


def check_circle_reference(q_ref_x: Sequence[float], q_ref_y: Sequence[float],
                           params: PolarParams | None = None, name: str = "Contour") -> None:
    """Refuse a reference path that is not the circle of ``params`` within its tolerance.

    Every sample :math:`q_{ref,k}` must satisfy :math:`|\\,\\|q_{ref,k} - c\\| - R\\,| \\le`
    ``tolerance``.  ``q_ref_x``, ``q_ref_y`` are sequences (lists, numpy arrays) of the
    path [m]; ``name`` is the component the message names (its parameters ``name.R``,
    ``name.centre_x``, ...).

    Raises
    ------
    NotACircleError
        Naming the worst sample, its distance from the centre, the circle expected, and
        the circle that fits the path's extent (so a wrong centre or radius shows).
    """
    p = params if params is not None else PolarParams()
    xs, ys = list(q_ref_x), list(q_ref_y)
    if len(xs) != len(ys) or not xs:
        raise NotACircleError(f"{name}: the reference path needs as many q_ref.x as q_ref.y "
                              f"samples, at least one; got {len(xs)} and {len(ys)}")
    worst, k_worst, r_worst = -1.0, 0, 0.0
    for k, (x, y) in enumerate(zip(xs, ys, strict=True)):
        r = math.hypot(x - p.centre_x, y - p.centre_y)
        off = abs(r - p.R)
        if not off <= worst:  # NaN counts as worst
            worst, k_worst, r_worst = off, k, r
            if off != off:
                break
    if worst <= p.tolerance:
        return
    cx, cy = (max(xs) + min(xs)) / 2, (max(ys) + min(ys)) / 2
    radius = max(max(xs) - min(xs), max(ys) - min(ys)) / 2
    raise NotACircleError(
        f"the block only follows the circle of radius {name}.R = "
        f"{p.R * 1e6:.6g} um about ({name}.centre_x, {name}.centre_y) = "
        f"({p.centre_x * 1e6:.6g}, {p.centre_y * 1e6:.6g}) um, within {name}.tolerance = "
        f"{p.tolerance * 1e6:.6g} um; the reference's sample {k_worst} at "
        f"({xs[k_worst] * 1e6:.6g}, {ys[k_worst] * 1e6:.6g}) um is {r_worst * 1e6:.6g} um from "
        f"that centre, {worst * 1e6:.4g} um off the circle (the path's extent is centred at "
        f"({cx * 1e6:.3g}, {cy * 1e6:.3g}) um, half-width {radius * 1e6:.4g} um): give the "
        f"circle's centre and radius, or use a contour controller for general paths")


def check_reference(columns: Any, params: PolarParams) -> None:
    """The block's pre-run check of a reference path (the hook of a catalogue entry):
    :func:`check_circle_reference` of ``columns["q_ref.x"]``, ``columns["q_ref.y"]`` (the
    table's columns by name), the component named ``Contour`` as the loop names it."""
    check_circle_reference(columns["q_ref.x"], columns["q_ref.y"], params)


def polar_update(xp: Any, p: Any, x: Sequence[Any], u: Sequence[Any], h: float
                 ) -> tuple[Any, ...]:
    """The law of :class:`PolarContour`: :func:`polar_step` over the state ``(has_frame,
    u_r.x, u_r.y, integral, i_c.x, i_c.y, e_r, r, rate)``."""
    return polar_step(xp, p, h, *x[:4], *u, *x[4:7])


class PolarContour(Block):
    """Polar contour controller ([11]) about a given circle, a sampled controller.

    Ports: inputs ``q.*``, ``v.*``; outputs ``i_c.*`` and ``e_r`` = r - R, positive
    outside the circle (module docstring).
    """

    PARAMS = PolarParams
    INPUTS: tuple[Port, ...] = (
        *xy("q", "m", "measured position"),
        *xy("v", "m/s", "measured velocity"),
    )
    OUTPUTS: tuple[Port, ...] = (
        *xy("i_c", "A", "radial correction current -u (q - c) / r"),
        Port("e_r", "m", "radial error r - R (positive outside the circle; e_n of Eq. 24 on "
             "a counter-clockwise circle)"),
    )
    STATE = State((*frame_state(direction="u_r", meaning="radial unit vector held")[:2],
                   Element("integral", "m.s", "the PID's sum of e_r"), *held_outputs(OUTPUTS),
                   probe("r", "m", "distance from the centre"), probe("rate", "m/s", "dr/dt")),
                  outputs=("i_c", "e_r"),
                  faults=(nan_input("r", "q"), nan_input("rate", "v", when="has_frame")))
    update = staticmethod(polar_update)
