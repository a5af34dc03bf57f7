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

from components.arrays import SCALAR, stack
from components.parameters import ParameterError, SignalError, check_step, param, validate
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


#: The attributes of ``c`` that :func:`dob_axis_step` reads (one axis's constants).
DOB_AXIS_FIELDS = ("c", "Kp", "Kv", "cascaded", "dob")


def dob_axis_step(xp: Any, c: Any, w: Any, started: Any, q_ref: Any, v_ref: Any, a_ref: Any,
                  q: Any, v: Any, i_c: Any, decay: Any, L: Any) -> tuple[Any, Any, Any]:
    """Eqs. 19-23 and 29 for one axis (or N axes) in the array namespace ``xp``.

    ``c`` holds ``c = M_n / K_tn``, ``Kp``, ``Kv`` and the flags ``cascaded`` (the reading
    of Eq. 21) and ``dob`` (floats and bools, or arrays of N runs); ``w`` is the
    observer's state, taken as ``L c v`` when ``started`` is false (the observer starts
    with a zero estimate).  Returns ``(i, i_dis_hat, w_next)``; the caller checks ``i``
    for NaN.
    """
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
    return i, i_dis_hat, decay * w + (1.0 - decay) * (i + Lcv)


class _AxisDOB:
    """Eqs. 19-23 and 29 for one axis (state: the observer's ``w``): :func:`dob_axis_step`
    with floats (it holds :data:`DOB_AXIS_FIELDS`)."""

    def __init__(self, p: DOBAxisParams, owner: DOBParams, name: str) -> None:
        self.name = name
        self.c = p.Mn / p.Ktn
        self.Kp = p.Kp
        self.Kv = p.Kv
        self.cascaded = owner.feedback == "cascaded"
        self.dob = owner.dob
        self.reset()

    def reset(self) -> None:
        self.w = None
        self.i = 0.0
        self.i_dis_hat = 0.0

    def step(
        self, q_ref: float, v_ref: float, a_ref: float, q: float, v: float, i_c: float,
        decay: float, L: float,
    ) -> float:
        w = self.w
        i, i_dis_hat, w_next = dob_axis_step(SCALAR, self, 0.0 if w is None else w,
                                             w is not None, q_ref, v_ref, a_ref, q, v, i_c,
                                             decay, L)
        if i != i:
            raise SignalError(f"output 'i.{self.name}' is NaN: check the inputs")
        self.w = w_next
        self.i = i
        self.i_dis_hat = i_dis_hat
        return i


def observer_coefficients(p: DOBParams, h: float) -> tuple[float, float]:
    """The observer's ``(e^{-g h}, L)`` for a step ``h`` [s] (module docstring, Eq. 22)."""
    decay = math.exp(-p.g * h)
    return decay, (1.0 - decay) / h if p.discretization == "zoh" else p.g


class AccelerationDOB:
    """Acceleration controller with disturbance observer for both axes (Eqs. 19-23, 29).

    A sampled controller: :meth:`step` computes the current from the inputs at time t;
    it is held over the step.

    Ports (DESIGN.md): inputs ``q_ref.*``, ``v_ref.*``, ``a_ref.*``, ``q.*``, ``v.*``,
    ``i_c.*``; outputs ``i.*`` (Eq. 29) and ``i_dis_hat.*`` (Eq. 22).
    """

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

    def __init__(self, params: DOBParams | None = None) -> None:
        self.params = params if params is not None else DOBParams()
        self.x = _AxisDOB(self.params.x, self.params, "x")
        self.y = _AxisDOB(self.params.y, self.params, "y")
        self._h = None
        self._decay = 0.0
        self._L = 0.0

    def reset(self) -> None:
        """Zero output, observer re-armed (its first step starts from a zero estimate)."""
        self.x.reset()
        self.y.reset()

    def _coefficients(self, h: float) -> None:
        self._h = check_step(h)
        self._decay, self._L = observer_coefficients(self.params, h)

    def step(
        self,
        q_ref: tuple[float, float],
        v_ref: tuple[float, float],
        a_ref: tuple[float, float],
        q: tuple[float, float],
        v: tuple[float, float],
        i_c: tuple[float, float],
        h: float,
    ) -> tuple[float, float]:
        """Currents ``(i_x, i_y)`` [A] for the inputs at t; advances the observer by ``h``."""
        self.step_values((*q_ref, *v_ref, *a_ref, *q, *v, *i_c), h)
        return self.x.i, self.y.i

    def output_values(self) -> list[float]:
        """Outputs in :attr:`OUTPUTS` order."""
        return [self.x.i, self.y.i, self.x.i_dis_hat, self.y.i_dis_hat]

    def step_values(self, u: Sequence[float], h: float) -> list[float]:
        """Port view: inputs in :attr:`INPUTS` order, outputs held over the step."""
        if h != self._h:
            self._coefficients(h)
        d, L = self._decay, self._L
        self.x.step(u[0], u[2], u[4], u[6], u[8], u[10], d, L)
        self.y.step(u[1], u[3], u[5], u[7], u[9], u[11], d, L)
        return self.output_values()

    # the array protocol (components.arrays): N controllers, both axes in one
    # :func:`dob_axis_step`

    @staticmethod
    def array_state(xp: Any, blocks: Any, h: float) -> Any:
        """The state of N controllers (``blocks``, scalar, reset): the stacked
        :data:`DOB_AXIS_FIELDS` and the observer ``w``, each of shape ``(2, N)`` (row 0 the
        x axis, row 1 the y axis), and the observer's coefficients (N)."""
        n = len(blocks)
        coeff = [observer_coefficients(b.params, h) for b in blocks]
        c = stack(xp, [[getattr(b, name) for b in blocks] for name in AXES], DOB_AXIS_FIELDS)
        c.w, c.i, c.i_dis_hat = (xp.zeros((len(AXES), n)) for _ in range(3))
        return {"axes": c, "started": False, "decay": xp.asarray([d for d, _ in coeff]),
                "L": xp.asarray([L for _, L in coeff])}

    @staticmethod
    def array_outputs(xp: Any, state: Any) -> list[Any]:
        c = state["axes"]
        return [c.i[0], c.i[1], c.i_dis_hat[0], c.i_dis_hat[1]]

    @staticmethod
    def array_step(xp: Any, state: Any, u: Any, h: float) -> tuple[list[Any], list[Any]]:
        c = state["axes"]
        # the inputs in INPUTS order, x and y of each signal: (signal, axis, run)
        q_ref, v_ref, a_ref, q, v, i_c = xp.asarray(u).reshape(len(u) // 2, len(AXES), -1)
        c.i, c.i_dis_hat, c.w = dob_axis_step(xp, c, c.w, state["started"], q_ref, v_ref,
                                              a_ref, q, v, i_c, state["decay"], state["L"])
        bad = xp.isnan(c.i)
        faults = [(bad[a], lambda r, name=name: f"output 'i.{name}' is NaN: check the inputs")
                  for a, name in enumerate(AXES)]
        state["started"] = True
        return AccelerationDOB.array_outputs(xp, state), faults
