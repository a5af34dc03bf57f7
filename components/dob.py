"""Acceleration controller with disturbance observer, Eqs. 19-23 and 29 of the paper.

Per axis, with the tracking errors of Eqs. 19-20,
:math:`\\varepsilon_p = q_a - q_{ref}` and :math:`\\varepsilon_v = \\dot q_a - \\dot q_{ref}`,
the desired acceleration of Eq. 21 is read in one of two ways (``feedback``), since the
printed equation repeats :math:`\\varepsilon_p` and has the wrong sign for feedback
(see ``docs/paper-notes.md``):

.. math::

    \\text{cascaded:}\\quad \\ddot q_{des} = \\ddot q_{ref} - K_v(\\varepsilon_v + K_p \\varepsilon_p)
    \\qquad
    \\text{parallel:}\\quad \\ddot q_{des} = \\ddot q_{ref} - K_v \\varepsilon_v - K_p \\varepsilon_p

The disturbance observer of Eq. 22,

.. math::

    \\hat i_{dis} = \\frac{g}{s+g}\\left(i_{tot} - \\frac{M_n}{K_{tn}} s \\dot q_a\\right),

is implemented in its *velocity form*, which needs no differentiation of the velocity:
with :math:`c = M_n/K_{tn}` and an observer gain :math:`L`,

.. math::

    \\hat i_{dis,k} = w_k - L c\\, \\dot q_{a,k}, \\qquad
    w_{k+1} = e^{-gh} w_k + (1 - e^{-gh})\\,(i_{tot,k} + L c\\, \\dot q_{a,k}).

``discretization = "zoh"`` (default) takes :math:`L = (1 - e^{-gh})/h`: this is exactly the
first-order filter :math:`e^{-gh}` applied to the ZOH-consistent raw estimate
:math:`i_{tot,k-1} - c(\\dot q_{a,k} - \\dot q_{a,k-1})/h`, which equals the true
disturbance current for a plant driven by a held current (nominal mass, true velocity).
``discretization = "continuous"`` takes :math:`L = g`, the continuous gain with the filter
discretized exactly: it leaves an estimation error proportional to the acceleration,
:math:`\\approx (g h / 2) c \\ddot q_a` (5 % of the inertial current at :math:`g h = 0.1`).

The control current is Eq. 23, :math:`i_a = c\\, \\ddot q_{des} + \\hat i_{dis}` (the printed
:math:`\\tilde i_{dis}` is the estimate of Eq. 22), and the output is Eq. 29,
:math:`i_{tot} = i_a + i_c`, the contour controller's current added.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from components.block import Block, Element, Fault, State
from components.parameters import ParameterError, param, validate
from components.ports import AXES, Port, xy

FEEDBACK_FORMS = ("parallel", "cascaded")
DISCRETIZATIONS = ("zoh", "continuous")


@dataclass(frozen=True)
class DOBAxisParams:
    """Nominal plant and gains of one axis (Table 1)."""

    Mn: float = param(0.3, "kg", "nominal moving mass", positive=True)
    Ktn: float = param(4.3, "N/A", "nominal motor force constant", positive=True)
    Kp: float = param(600.0, "1/s2", "position gain of Eq. 21 (1/s2 parallel, 1/s cascaded)",
                      nonnegative=True)
    Kv: float = param(500.0, "1/s", "velocity gain of Eq. 21", nonnegative=True)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class DOBParams:
    """Parameters of the acceleration controller with disturbance observer."""

    x: DOBAxisParams = field(default_factory=lambda: DOBAxisParams(Mn=0.3))
    y: DOBAxisParams = field(default_factory=lambda: DOBAxisParams(Mn=0.9))
    g: float = param(1000.0, "rad/s", "DOB filter gain (cut-off) of Eq. 22", positive=True)
    feedback: str = param("parallel", "1", "reading of Eq. 21", choices=FEEDBACK_FORMS)
    discretization: str = param("zoh", "1", "DOB discretization", choices=DISCRETIZATIONS)
    dob: bool = param(True, "1", "disturbance compensation on (true) or off")

    def __post_init__(self) -> None:
        for axis in AXES:
            if not isinstance(getattr(self, axis), DOBAxisParams):
                raise ParameterError(f"parameter {axis!r} must be DOBAxisParams")
        validate(self)


#: The attributes of ``c`` that :func:`dob_axis_step` reads (one axis's constants, besides
#: the step's ``decay`` and ``L``).
DOB_AXIS_FIELDS = ("c", "Kp", "Kv", "cascaded", "dob")


def dob_axis_step(xp: Any, c: Any, x: Sequence[Any], u: Sequence[Any], h: float
                  ) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """Eqs. 19-23 and 29 for one axis (or N axes): the controller's law
    (:class:`components.block.Block`, one axis) in the array namespace ``xp``.

    ``c`` holds ``c = M_n / K_tn``, ``Kp``, ``Kv``, the flags ``cascaded`` (the reading
    of Eq. 21) and ``dob``, and the observer's coefficients ``decay``, ``L`` of the step
    (floats and bools, or arrays of N runs); the state ``x`` is the observer's ``w`` (taken
    as ``L c v`` while ``started`` is false: the observer starts with a zero estimate), the
    outputs ``i, i_dis_hat`` (not read) and ``started``; ``u`` the axis's inputs ``(q_ref,
    v_ref, a_ref, q, v, i_c)``.  Returns the state after the step (its ``i`` the NaN
    fault's probe).
    """
    w, _, _, started = x
    q_ref, v_ref, a_ref, q, v, i_c = u
    decay, L = c.decay, c.L
    e_p = q - q_ref  # Eq. 19
    e_v = v - v_ref  # Eq. 20
    if not xp.any(c.cascaded):  # Eq. 21, one reading or the other, or each run its own
        a_des = a_ref - c.Kv * e_v - c.Kp * e_p
    elif xp.all(c.cascaded):
        a_des = a_ref - c.Kv * (e_v + c.Kp * e_p)
    else:
        a_des = xp.where(c.cascaded, a_ref - c.Kv * (e_v + c.Kp * e_p),
                         a_ref - c.Kv * e_v - c.Kp * e_p)
    Lcv = L * c.c * v
    if not xp.all(started):
        w = xp.where(started, w, Lcv)
    i_dis_hat = w - Lcv if xp.all(c.dob) else xp.where(c.dob, w - Lcv, 0.0)  # Eq. 22
    i = c.c * a_des + i_dis_hat + i_c  # Eqs. 23 and 29
    return decay * w + (1.0 - decay) * (i + Lcv), i, i_dis_hat, True


class _AxisConstants:
    """One axis's constants of :func:`dob_axis_step` (:data:`DOB_AXIS_FIELDS`) and the
    observer's coefficients of the step (``decay``, ``L``: :func:`observer_coefficients`)."""

    def __init__(self, p: DOBAxisParams, owner: DOBParams) -> None:
        self.c = p.Mn / p.Ktn
        self.Kp = p.Kp
        self.Kv = p.Kv
        self.cascaded = owner.feedback == "cascaded"
        self.dob = owner.dob
        self.decay = self.L = 0.0


def observer_coefficients(p: DOBParams, h: float) -> tuple[float, float]:
    """The observer's ``(e^{-g h}, L)`` for a step ``h`` [s] (module docstring, Eq. 22)."""
    decay = math.exp(-p.g * h)
    return decay, (1.0 - decay) / h if p.discretization == "zoh" else p.g


class AccelerationDOB(Block):
    """Acceleration controller with disturbance observer for both axes (Eqs. 19-23, 29).

    A sampled controller: a step computes the current from the inputs at time t; it is
    held over the step.  Its state: the observer ``w`` of each axis and whether it has
    started (before the first step the observer starts from a zero estimate).

    Ports (DESIGN.md): inputs ``q_ref.*``, ``v_ref.*``, ``a_ref.*``, ``q.*``, ``v.*``,
    ``i_c.*``; outputs ``i.*`` (Eq. 29) and ``i_dis_hat.*`` (Eq. 22).
    """

    PARAMS = DOBParams
    INPUTS: tuple[Port, ...] = (
        *xy("q_ref", "m", "reference position"),
        *xy("v_ref", "m/s", "reference velocity"),
        *xy("a_ref", "m/s2", "reference acceleration"),
        *xy("q", "m", "measured position"),
        *xy("v", "m/s", "measured velocity"),
        *xy("i_c", "A", "contour controller current, Eq. 28"),
    )
    OUTPUTS: tuple[Port, ...] = (
        *xy("i", "A", "total reference current i_a + i_c, Eq. 29"),
        *xy("i_dis_hat", "A", "estimated disturbance current, Eq. 22"),
    )
    STATE = State(
        (Element("w", "A", "observer state w of Eq. 22's velocity form", axes=True),
         Element("i", "A", "total reference current, Eq. 29", axes=True, memory=False),
         Element("i_dis_hat", "A", "estimated disturbance current, Eq. 22", axes=True,
                 memory=False),
         Element("started", "1", "1 after the first step (before it w starts as L c v: a zero "
                 "estimate)", flag=True)),
        outputs=("i", "i_dis_hat"),
        faults=(Fault("i", "output 'i.{axis}' is NaN: check the inputs"),),
        per_axis=True)
    CONSTANTS = (*DOB_AXIS_FIELDS, "decay", "L")
    update = staticmethod(dob_axis_step)

    def constants(self, p: DOBParams) -> list[_AxisConstants]:
        return [_AxisConstants(getattr(p, axis), p) for axis in AXES]

    def on_step(self, h: float) -> None:
        decay, L = observer_coefficients(self.params, h)
        for c in self.c:
            c.decay, c.L = decay, L
