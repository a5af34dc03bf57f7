"""The two-axis linear-motor stage, Eq. 18 of the paper, with its measurement chain.

Per axis (the axes are independent, ``M`` and ``K_t`` diagonal):

.. math::

    M \\ddot q + F_l(q, \\dot q, t) = K_t\\, \\mathrm{sat}_{i_{max}}(i)

with the disturbance

.. math::

    F_l = F_{LuGre}(\\dot q) + A_r \\sin(2\\pi q / p_r + \\varphi_r) + F_b

(LuGre friction of the crossed-roller guide, :mod:`components.friction`; force ripple of
amplitude ``A_r`` over the magnet pitch ``p_r``; a constant bias force ``F_b`` such as
cable drag).  ``M`` and ``K_t`` are the *actual* values, which may differ from the nominal
``M_n``, ``K_tn`` the controller uses.

Integration: the amplifier current is constant over a sample (zero-order hold).  With no
disturbance the axis is a double integrator under constant force and is advanced
*exactly* in one step (``q += (v + a h / 2) h``, ``v += a h``).  With a disturbance the
step is split into ``n_substeps`` equal sub-steps; in each, the disturbance is evaluated
at the mid-sub-step state predicted from the last acceleration (the LuGre bristle state
advanced exactly at that frozen velocity), and the mechanics with the same
constant-acceleration update: second order in the sub-step.  Fixed sub-steps keep the
cost per 1e-4 s step bounded and deterministic, which a co-simulation slave needs; the
default of 4 sub-steps (25 us) resolves the 130 Hz pre-sliding resonance with about 300
sub-steps per period and stays within 7 nm of 40 sub-steps (a test checks 10 nm).

Measurement, as the control board sees it:

- position: an incremental encoder, quantized to ``resolution`` (0.1 um in the paper);
  ``resolution = 0`` gives the true position;
- velocity: ``velocity_mode = "filtered"`` differentiates the encoder position over one
  sample and smooths it with a first-order low-pass of cut-off ``velocity_cutoff``
  (discretized exactly for a held input); ``"ideal"`` gives the true velocity.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from components.block import Block, Element, Fault, State, nan_input
from components.common.errors import ContouringError
from components.friction import lugre_advance
from components.parameters import ParameterError, param, validate
from components.ports import AXES, Port, xy

TWO_PI = 2.0 * math.pi

#: Physical (uncalibrated) friction of the crossed-roller guide: Coulomb and breakaway
#: force [N] of a preloaded MX80L-like guide (``docs/paper-notes.md``).
NOMINAL_FC = 0.3
NOMINAL_FS = 0.36
#: The one calibration of the reproduction (``docs/reproduction.md``): the friction level
#: that makes the acceleration-controller-only circle of Experiment 1 give the paper's
#: mean abs e_n = 2.511 um with the default reading of the paper
#: (``orchestration.experiments.calibrate``; a test re-runs the fit).  The defaults of
#: :class:`AxisParams` are the calibrated stage; :meth:`StageParams.nominal` is the
#: physics before the fit.
CALIBRATED_FRICTION_SCALE = 2.535


class TravelLimitError(ContouringError, RuntimeError):
    """The stage left its travel range: a real stage would hit its end stops."""


@dataclass(frozen=True)
class AxisParams:
    """Parameters of one linear-motor axis (mechanics, disturbance, amplifier, encoder).

    Defaults describe the paper's Parker MX80L-like stage, calibrated: Table 1 mass and
    motor constant; LuGre friction of a preloaded crossed-roller guide (physical level
    Coulomb 0.3 N, a 20 % higher breakaway, 1.5 um pre-sliding, small viscous term),
    its Coulomb and breakaway forces scaled by :data:`CALIBRATED_FRICTION_SCALE` (0.76 N
    and 0.91 N: the level fitted to the paper's Experiment 1); an ironless motor, so no
    cogging and ripple off; a +/-3 A amplifier; a 0.1 um encoder; 25 mm travel.
    """

    M: float = param(0.3, "kg", "actual moving mass", positive=True)
    Kt: float = param(4.3, "N/A", "actual motor force constant", positive=True)
    i_max: float = param(3.0, "A", "amplifier current limit (symmetric)", positive=True)
    friction: bool = param(True, "1", "LuGre friction on (true) or off")
    Fc: float = param(round(NOMINAL_FC * CALIBRATED_FRICTION_SCALE, 9), "N",
                      "Coulomb friction force (calibrated; physical level 0.3 N)",
                      nonnegative=True)
    Fs: float = param(round(NOMINAL_FS * CALIBRATED_FRICTION_SCALE, 9), "N",
                      "static (breakaway) friction force (calibrated; physical level 0.36 N)",
                      nonnegative=True)
    vs: float = param(1.0e-3, "m/s", "Stribeck velocity", positive=True)
    sigma0: float = param(2.0e5, "N/m", "LuGre bristle (pre-sliding) stiffness", positive=True)
    sigma1: float = param(150.0, "N.s/m", "LuGre bristle damping", nonnegative=True)
    sigma2: float = param(2.0, "N.s/m", "viscous friction coefficient", nonnegative=True)
    ripple_amplitude: float = param(0.0, "N", "force ripple amplitude (0: off)", nonnegative=True)
    ripple_pitch: float = param(0.012, "m", "force ripple period (magnet pitch)", positive=True)
    ripple_phase: float = param(0.0, "rad", "force ripple phase")
    F_bias: float = param(0.0, "N", "constant disturbance force (cable drag, tilt)")
    resolution: float = param(1.0e-7, "m", "encoder resolution (0: ideal)", nonnegative=True)
    q0: float = param(0.0, "m", "initial position")
    travel: float = param(0.0125, "m", "half travel range: |q| beyond it is an error", positive=True)

    def __post_init__(self) -> None:
        validate(self)

    @property
    def disturbed(self) -> bool:
        """True when any disturbance term acts."""
        return self.friction or self.ripple_amplitude > 0.0 or self.F_bias != 0.0


VELOCITY_MODES = ("filtered", "ideal")


@dataclass(frozen=True)
class StageParams:
    """Parameters of the XY stage: one :class:`AxisParams` per axis and the shared settings."""

    x: AxisParams = field(default_factory=lambda: AxisParams(M=0.3))
    y: AxisParams = field(default_factory=lambda: AxisParams(M=0.9))
    velocity_mode: str = param(
        "filtered", "1", "velocity measurement: filtered encoder difference or ideal",
        choices=VELOCITY_MODES,
    )
    velocity_cutoff: float = param(
        2000.0, "Hz", "cut-off of the velocity filter (filtered mode)", positive=True
    )
    n_substeps: int = param(4, "1", "integration sub-steps per step when disturbed", positive=True)

    def __post_init__(self) -> None:
        for axis in AXES:
            if not isinstance(getattr(self, axis), AxisParams):
                raise ParameterError(f"parameter {axis!r} must be AxisParams")
        validate(self)

    @classmethod
    def nominal(cls, **changes: object) -> StageParams:
        """The uncalibrated physical stage: friction at its physical level (Fc 0.3 N, Fs 0.36 N).

        The defaults are the calibrated stage (:data:`CALIBRATED_FRICTION_SCALE`); this is
        the same stage before the one fit of the reproduction (``contouring run --plant
        nominal``).
        """
        base = cls()
        level = {"Fc": NOMINAL_FC, "Fs": NOMINAL_FS}
        return dataclasses.replace(
            base, **{a: dataclasses.replace(getattr(base, a), **level) for a in AXES}, **changes)

    @classmethod
    def ideal(cls, **changes: object) -> StageParams:
        """The ideal plant: no disturbance, no quantization, true velocity (Eq. 18 with F_l=0)."""
        off = {"friction": False, "ripple_amplitude": 0.0, "F_bias": 0.0, "resolution": 0.0}
        base = cls()
        return dataclasses.replace(
            base, **{a: dataclasses.replace(getattr(base, a), **off) for a in AXES},
            velocity_mode="ideal", **changes)


class AxisConstants:
    """What one axis's step needs, derived once from :class:`AxisParams` (SI).

    Floats for one axis; :mod:`orchestration.engines.batch` stacks the fields of N of them into
    arrays, so a batch uses the very constants the scalar axes compute.
    """

    FIELDS = ("Kt", "inv_m", "i_max", "friction", "Fc", "dF", "inv_vs2", "s0", "s1", "s2",
              "ripple", "pitch", "phase", "F_bias", "quantized", "res_safe", "travel",
              "ideal", "alpha", "n", "disturbed")

    def __init__(self, p: AxisParams, velocity_mode: str, n_substeps: int) -> None:
        self.Kt = p.Kt
        self.inv_m = 1.0 / p.M
        self.i_max = p.i_max
        self.friction = p.friction
        self.Fc = p.Fc
        self.dF = p.Fs - p.Fc
        self.inv_vs2 = 1.0 / (p.vs * p.vs)
        self.s0, self.s1, self.s2 = p.sigma0, p.sigma1, p.sigma2
        self.ripple, self.pitch, self.phase = p.ripple_amplitude, p.ripple_pitch, p.ripple_phase
        self.F_bias = p.F_bias
        self.quantized = p.resolution != 0.0
        self.res_safe = p.resolution if self.quantized else 1.0
        self.travel = p.travel
        self.ideal = velocity_mode == "ideal"
        self.alpha = 0.0  # the velocity filter's, set with the step (XYStage.on_step)
        self.disturbed = p.disturbed
        self.n = n_substeps if self.disturbed else 1
        self.n_max = self.n
        self.q0 = p.q0
        axis_flags(self, bool, bool, int)


def axis_flags(c: Any, any_: Any, all_: Any, min_: Any) -> None:
    """Set on ``c`` the flags :func:`axis_step` branches on once for all runs.

    ``any_``, ``all_``, ``min_`` are the namespace's (``bool, bool, int`` for one axis of
    floats, ``numpy.any, numpy.all, numpy.min`` for a batch).
    """
    c.any_friction = bool(any_(c.friction))
    c.all_friction = bool(all_(c.friction))
    c.any_ripple = bool(any_(c.ripple > 0.0))
    c.all_quantized = bool(all_(c.quantized))
    c.any_ideal = bool(any_(c.ideal))
    c.n_min = int(min_(c.n))


def axis_step(xp: Any, c: Any, x: Sequence[Any], u: Sequence[Any], h: float
              ) -> tuple[tuple[Any, ...], tuple[Any, ...]]:
    """One sample of Eq. 18 for one axis (or N axes): the stage's law
    (:class:`components.block.Block`, one axis) in the array namespace ``xp``.

    ``c`` holds :class:`AxisConstants` (floats, or arrays of N runs); the state ``x`` is
    the true position and velocity ``q, v``, the last sub-step acceleration ``a``, the
    LuGre bristle state ``z``, the measured ``q_meas, v_meas`` and the step's outputs
    ``F_dis, i_applied`` (not read); ``u = (i,)`` the held current (not NaN: the clamp would
    keep it; the adapters refuse it first).  The integration is the module docstring's:
    ``c.n`` sub-steps (``c.n_max`` the largest ``c.n`` of a batch; a run's sub-steps beyond
    its own ``c.n`` leave it unchanged), the disturbance at the predicted mid-sub-step
    state.  Returns the state after the step (its ``q`` the travel fault's probe).
    """
    q, v, a, z, q_meas, v_meas, _, _ = x
    i = u[0]
    n_max = c.n_max
    if xp.any((i > c.i_max) | (i < -c.i_max)):  # the amplifier's limit
        i = xp.where(i > c.i_max, c.i_max, xp.where(i < -c.i_max, -c.i_max, i))
    force = c.Kt * i
    dt = h / c.n
    F_sum = 0.0
    # what every sub-step reads, read once (the loop runs n_max times an axis and step)
    n_min, F_bias, inv_m = c.n_min, c.F_bias, c.inv_m
    any_friction, all_friction, any_ripple = c.any_friction, c.all_friction, c.any_ripple
    Fc, dF, inv_vs2, s0, s1, s2 = c.Fc, c.dF, c.inv_vs2, c.s0, c.s1, c.s2
    for j in range(n_max):
        every = j < n_min  # every run takes this sub-step
        # disturbance at the predicted mid-sub-step state: second order in dt (an axis
        # with no disturbance has F_bias = 0 and the terms below off: F_l = 0)
        F_l = F_bias
        if any_friction:
            z_new, F_f = lugre_advance(xp, z, v + 0.5 * a * dt, dt, Fc, dF, inv_vs2, s0, s1, s2)
            if every and all_friction:
                F_l, z = F_l + F_f, z_new
            else:
                F_l = F_l + xp.where(c.friction, F_f, 0.0)
                z = xp.where((j < c.n) & c.friction, z_new, z)
        if any_ripple:
            F_l = F_l + xp.where(c.ripple > 0.0, c.ripple * xp.sin(
                TWO_PI * (q + 0.5 * v * dt) / c.pitch + c.phase), 0.0)
        a_new = (force - F_l) * inv_m
        q_next, v_next = q + (v + 0.5 * a_new * dt) * dt, v + a_new * dt
        if every:
            F_sum, q, v, a = F_sum + F_l, q_next, v_next, a_new
        else:
            active = j < c.n
            F_sum = xp.where(active, F_sum + F_l, F_sum)
            q, v, a = (xp.where(active, q_next, q), xp.where(active, v_next, v),
                       xp.where(active, a_new, a))
    if c.all_quantized:
        q_new = xp.rint(q / c.res_safe) * c.res_safe
    else:
        q_new = xp.where(c.quantized, xp.rint(q / c.res_safe) * c.res_safe, q)
    v_new = v_meas + c.alpha * ((q_new - q_meas) / h - v_meas)
    if c.any_ideal:
        v_new = xp.where(c.ideal, v, v_new)
    return q, v, a, z, q_new, v_new, F_sum / c.n, i


def check_travel(columns: Any, params: StageParams) -> None:
    """The stage's pre-run check of a reference path: it stays inside the travel.

    ``columns`` maps the table's column names to their values (``q_ref.x`` [m]); the stage
    would stop at its end stops part-way through the run, better to say so before.

    Raises
    ------
    ParameterError
        Naming the axis, the span of the reference and the parameter ``travel.<axis>``.
    """
    for axis in AXES:
        q = columns[f"q_ref.{axis}"]
        travel = getattr(params, axis).travel
        # an array's own min/max where it has them (a batch checks thousands of stages)
        lo, hi = (float(q.min()), float(q.max())) if hasattr(q, "min") else (min(q), max(q))
        if lo < -travel or hi > travel:
            raise ParameterError(
                f"the reference's {axis} spans {lo * 1e3:.4g} .. {hi * 1e3:.4g} mm, beyond the "
                f"travel +/-{travel * 1e3:.4g} mm of parameter travel.{axis}")


def travel_message(axis: str, q: float, travel: float) -> str:
    """Why a run stops when axis ``axis`` is at ``q`` [m], beyond its half travel [m]."""
    return (f"q_true.{axis} = {q * 1e3:.4f} mm is outside the travel range "
            f"+/-{travel * 1e3:.4f} mm (parameter travel.{axis})")


class XYStage(Block):
    """The XY stage of Eq. 18: two independent linear-motor axes, one law (:func:`axis_step`).

    Ports (DESIGN.md): input ``i.*`` [A]; outputs the measured ``q.*`` [m] and ``v.*``
    [m/s], the true ``q_true.*``, ``v_true.*``, the disturbance force ``F_dis.*`` [N]
    (mean over the step) and the current applied ``i_applied.*`` [A] (the input limited
    to +/- ``i_max``).  Outputs after a step are the state at the end of the step.
    """

    PARAMS = StageParams
    INPUTS: tuple[Port, ...] = xy("i", "A", "reference current to the amplifier")
    OUTPUTS: tuple[Port, ...] = (
        *xy("q", "m", "measured (encoder) position"),
        *xy("v", "m/s", "measured velocity as the control board computes it"),
        *xy("q_true", "m", "true position"),
        *xy("v_true", "m/s", "true velocity"),
        *xy("F_dis", "N", "disturbance force F_l applied, mean over the step"),
        *xy("i_applied", "A",
            "current the amplifier applied over the step: the input limited to +/-i_max"),
    )
    STATE = State(
        (Element("q", "m", "true position", axes=True),
         Element("v", "m/s", "true velocity", axes=True),
         Element("a", "m/s2", "acceleration of the last sub-step", axes=True),
         Element("z", "m", "LuGre bristle deflection", axes=True),
         Element("q_meas", "m", "encoder position", axes=True),
         Element("v_meas", "m/s", "measured (filtered) velocity", axes=True),
         Element("F_dis", "N", "disturbance force, mean over the step", axes=True, memory=False),
         Element("i_applied", "A", "current applied over the step", axes=True, memory=False)),
        outputs=("q_meas", "v_meas", "q", "v", "F_dis", "i_applied"),
        faults=(nan_input(0, "i.{axis}", on_input=True),
                Fault("q", lambda axis, x, c: travel_message(axis, x[0], c.travel),
                      within="travel", error=TravelLimitError)),
        per_axis=True)
    CONSTANTS = AxisConstants.FIELDS
    update = staticmethod(axis_step)

    def constants(self, p: StageParams) -> list[AxisConstants]:
        """Each axis's :class:`AxisConstants` (the filter's ``alpha`` set with the step)."""
        self._wc = TWO_PI * p.velocity_cutoff
        return [AxisConstants(getattr(p, axis), p.velocity_mode, p.n_substeps) for axis in AXES]

    def on_step(self, h: float) -> None:
        alpha = 1.0 - math.exp(-self._wc * h)  # the velocity filter, exact for a held input
        for c in self.c:
            c.alpha = alpha

    def start(self, c: AxisConstants) -> tuple[float, ...]:
        """At rest at ``q0``, relaxed bristles; the encoder reads ``q0`` quantized."""
        q_meas = round(c.q0 / c.res_safe) * c.res_safe if c.quantized else c.q0
        return (c.q0, 0.0, 0.0, 0.0, q_meas, 0.0, 0.0, 0.0)

    @staticmethod
    def stacked(xp: Any, c: Any) -> None:
        axis_flags(c, xp.any, xp.all, xp.min)
        c.n_max = int(xp.max(c.n))


class LinearMotorAxis:
    """One axis of the stage alone (hand checks): :class:`XYStage` stepped on axis ``name``.

    ``step(i, h)`` steps it; its state reads and sets by name (``axis.q``, ``axis.v_meas``).
    """

    def __init__(self, params: AxisParams, velocity_mode: str = "filtered",
                 velocity_cutoff: float = 2000.0, n_substeps: int = 4, name: str = AXES[0]) -> None:
        object.__setattr__(self, "_stage", XYStage(StageParams(
            **dict.fromkeys(AXES, params), velocity_mode=velocity_mode,
            velocity_cutoff=velocity_cutoff, n_substeps=n_substeps)))
        object.__setattr__(self, "params", params)
        object.__setattr__(self, "name", name)

    def step(self, i: float, h: float) -> None:
        """Apply the current ``i`` [A] (held) for one sample period ``h`` [s]."""
        self._stage.step_values([i if axis == self.name else 0.0 for axis in AXES], h)

    def __getattr__(self, name: str) -> Any:
        try:
            return self._stage.state[f"{name}.{self.name}"]
        except KeyError:
            raise AttributeError(name) from None

    def __setattr__(self, name: str, value: float) -> None:
        self._stage.set_state(**{f"{name}_{self.name}": value})  # StateError: no such element
