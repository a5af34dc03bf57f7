"""The axis limits a reference may ask of the stage: the defaults of ``--axis-accel`` and
``--axis-jerk`` (the limited feed profile, :mod:`trajectory.limited`).

Acceleration: the amplifier's force over the moving mass, :math:`K_t i_{max} / M` per axis
(Eq. 18: 4.3 N/A x 3 A / 0.3 kg = 43 m/s2 for x, / 0.9 kg = 14.3 m/s2 for y), times
:data:`ACCEL_MARGIN`: half the current is left to the controllers (the DOB's friction
and disturbance compensation, the contour controller's corrections). Jerk: that
acceleration reached in no less than the DOB's time constant :math:`1/g` (Eq. 22,
g = 1000 rad/s: 1 ms), :math:`J = A g`, so the acceleration reference changes no faster than
the observer follows.
"""

from __future__ import annotations

from components.dob import DOBParams
from components.stage import StageParams

#: Share of the amplifier's acceleration a reference may use.
ACCEL_MARGIN = 0.5


def stage_limits(stage: StageParams | None = None, dob: DOBParams | None = None,
                 margin: float = ACCEL_MARGIN) -> tuple[tuple[float, float], tuple[float, float]]:
    """``((A_x, A_y), (J_x, J_y))`` [m/s2, m/s3] for the given (default: the paper's) stage."""
    stage = stage or StageParams()
    dob = dob or DOBParams()
    accel = tuple(margin * p.Kt * p.i_max / p.M for p in (stage.x, stage.y))
    jerk = tuple(a * dob.g for a in accel)
    return accel, jerk
