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
from dataclasses import dataclass, field

from components.friction import LuGreFriction
from components.parameters import ParameterError, SignalError, check_step, param, validate
from components.ports import Port, xy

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


class TravelLimitError(RuntimeError):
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
        for axis in ("x", "y"):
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
            base,
            x=dataclasses.replace(base.x, **level),
            y=dataclasses.replace(base.y, **level),
            **changes,
        )

    @classmethod
    def ideal(cls, **changes: object) -> StageParams:
        """The ideal plant: no disturbance, no quantization, true velocity (Eq. 18 with F_l=0)."""
        off = {"friction": False, "ripple_amplitude": 0.0, "F_bias": 0.0, "resolution": 0.0}
        base = cls()
        return dataclasses.replace(
            base,
            x=dataclasses.replace(base.x, **off),
            y=dataclasses.replace(base.y, **off),
            velocity_mode="ideal",
            **changes,
        )


class LinearMotorAxis:
    """One axis of Eq. 18 with its amplifier limit, encoder and velocity measurement.

    Parameters
    ----------
    params : AxisParams
    velocity_mode : {"filtered", "ideal"}
    velocity_cutoff : float
        Velocity filter cut-off [Hz].
    n_substeps : int
        Sub-steps per step when a disturbance acts.
    name : str
        Axis name, used in error messages.
    """

    def __init__(
        self,
        params: AxisParams,
        velocity_mode: str = "filtered",
        velocity_cutoff: float = 2000.0,
        n_substeps: int = 4,
        name: str = "x",
    ) -> None:
        self.params = params
        self.name = name
        self._ideal_velocity = velocity_mode == "ideal"
        self._wc = TWO_PI * velocity_cutoff
        self._disturbed = params.disturbed
        self._n = n_substeps if self._disturbed else 1
        self._friction = (
            LuGreFriction(params.Fc, params.Fs, params.vs, params.sigma0, params.sigma1, params.sigma2)
            if params.friction
            else None
        )
        self._h = None
        self._alpha = 0.0
        self.reset()

    def reset(self) -> None:
        """Back to rest at ``q0`` with relaxed friction bristles."""
        self.q = self.params.q0
        self.v = 0.0
        self.F_dis = 0.0
        self.i_applied = 0.0
        self._a_prev = 0.0
        if self._friction is not None:
            self._friction.reset()
        self.q_meas = self._quantize(self.q)
        self.v_meas = 0.0

    def _quantize(self, q: float) -> float:
        res = self.params.resolution
        return q if res == 0.0 else round(q / res) * res

    def disturbance(self, q: float, v: float, dt: float) -> float:
        """Mean ``F_l`` [N] over a sub-step of length ``dt`` around (q, v); advances friction."""
        p = self.params
        F = p.F_bias
        if self._friction is not None:
            F += self._friction.advance(v, dt)
        if p.ripple_amplitude > 0.0:
            F += p.ripple_amplitude * math.sin(TWO_PI * q / p.ripple_pitch + p.ripple_phase)
        return F

    def step(self, i: float, h: float) -> None:
        """Apply the current ``i`` [A] (held) for one sample period ``h`` [s]."""
        if h != self._h:
            self._h = check_step(h)
            self._alpha = 1.0 - math.exp(-self._wc * h)
        p = self.params
        i_max = p.i_max
        if not -i_max <= i <= i_max:
            if i != i:  # NaN
                raise SignalError(f"input 'i.{self.name}' is NaN")
            i = i_max if i > 0.0 else -i_max
        self.i_applied = i
        force = p.Kt * i
        inv_m = 1.0 / p.M
        q = self.q
        v = self.v
        n = self._n
        dt = h / n
        F_sum = 0.0
        a = self._a_prev
        for _ in range(n):
            if self._disturbed:
                # disturbance at the predicted mid-sub-step state: second order in dt
                v_mid = v + 0.5 * a * dt
                F_l = self.disturbance(q + 0.5 * v * dt, v_mid, dt)
            else:
                F_l = 0.0
            F_sum += F_l
            a = (force - F_l) * inv_m
            q += (v + 0.5 * a * dt) * dt
            v += a * dt
        self._a_prev = a
        self.F_dis = F_sum / n
        if not -p.travel <= q <= p.travel:
            raise TravelLimitError(
                f"q_true.{self.name} = {q * 1e3:.4f} mm is outside the travel range "
                f"+/-{p.travel * 1e3:.4f} mm (parameter travel.{self.name})"
            )
        self.q = q
        self.v = v
        q_meas = self._quantize(q)
        if self._ideal_velocity:
            self.v_meas = v
        else:
            raw = (q_meas - self.q_meas) / h
            self.v_meas += self._alpha * (raw - self.v_meas)
        self.q_meas = q_meas


class XYStage:
    """The XY stage of Eq. 18: two independent :class:`LinearMotorAxis`.

    Ports (DESIGN.md): input ``i.*`` [A]; outputs the measured ``q.*`` [m] and ``v.*``
    [m/s], the true ``q_true.*``, ``v_true.*``, the disturbance force ``F_dis.*`` [N]
    (mean over the step) and the current applied ``i_applied.*`` [A] (the input limited
    to +/- ``i_max``).  Outputs after a step are the state at the end of the step.
    """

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

    def __init__(self, params: StageParams | None = None) -> None:
        self.params = params if params is not None else StageParams()
        p = self.params
        self.x = LinearMotorAxis(p.x, p.velocity_mode, p.velocity_cutoff, p.n_substeps, "x")
        self.y = LinearMotorAxis(p.y, p.velocity_mode, p.velocity_cutoff, p.n_substeps, "y")

    def reset(self) -> None:
        """Both axes at rest at their initial positions."""
        self.x.reset()
        self.y.reset()

    def step(self, i_x: float, i_y: float, h: float) -> None:
        """Apply the currents ``i_x``, ``i_y`` [A] for one sample period ``h`` [s]."""
        self.x.step(i_x, h)
        self.y.step(i_y, h)

    def output_values(self) -> list[float]:
        """Outputs in :attr:`OUTPUTS` order."""
        x, y = self.x, self.y
        return [x.q_meas, y.q_meas, x.v_meas, y.v_meas, x.q, y.q, x.v, y.v, x.F_dis, y.F_dis,
                x.i_applied, y.i_applied]

    def step_values(self, u: list[float], h: float) -> list[float]:
        """Port view: inputs ``[i.x, i.y]``, outputs at the end of the step."""
        self.step(u[0], u[1], h)
        return self.output_values()
