"""Fixtures of the component tests: the paper's loop on a straight line, by hand."""

import math

import numpy as np
import pytest

from components import AccelerationDOB, AxisParams, DOBAxisParams, DOBParams, LinearMotorAxis

H = 1e-4


def line(angle, t=0.0, speed=0.015):
    """A straight reference at ``angle`` [rad]: position at t, velocity, left unit normal."""
    c, s = math.cos(angle), math.sin(angle)
    return (speed * t * c, speed * t * s), (speed * c, speed * s), (-s, c)


def line_error_amplitude(block, angle, direction="normal", w=100.0, force=0.01, n=4000, M=0.3,
                         speed=0.015):
    """Amplitude [m] of the error along one direction of a straight line at ``angle``.

    The paper's loop without observer, ideal velocity, no friction, equal masses ``M`` on
    both axes (so each direction of the line is a scalar loop at any angle); a force
    ``force sin(w t)`` [N] along ``direction`` (``"normal"``: the left normal,
    ``"tangent"``: the direction of travel), applied as its mean over each sample.
    ``block`` is a contour block, stepped through its port view (``step_values``), or None
    (the acceleration controller alone).  The fit after 0.1 s takes the slow mode of the
    acceleration-only loop (its -1.2 rad/s pole) as a quadratic.
    """
    plant = {a: LinearMotorAxis(AxisParams(M=M, friction=False, resolution=0.0, travel=10.0),
                                velocity_mode="ideal", name=a) for a in ("x", "y")}
    dob = AccelerationDOB(DOBParams(x=DOBAxisParams(Mn=M), y=DOBAxisParams(Mn=M), dob=False))
    t = np.arange(n) * H
    err = np.zeros(n)
    for k in range(n):
        q_ref, v_ref, left = line(angle, t[k], speed)
        d = left if direction == "normal" else (left[1], -left[0])
        q, v = (plant["x"].q, plant["y"].q), (plant["x"].v, plant["y"].v)
        i_c = (0.0, 0.0)
        if block is not None:
            signals = {"q_ref.x": q_ref[0], "q_ref.y": q_ref[1], "v_ref.x": v_ref[0],
                       "v_ref.y": v_ref[1], "a_ref.x": 0.0, "a_ref.y": 0.0, "q.x": q[0],
                       "q.y": q[1], "v.x": v[0], "v.y": v[1]}
            out = block.step_values([signals[p.name] for p in block.INPUTS], H)
            i_c = (out[0], out[1])
        i = dob.step(q_ref, v_ref, (0.0, 0.0), q, v, i_c, H)
        mean = force / 4.3 * (math.cos(w * t[k]) - math.cos(w * (t[k] + H))) / (w * H)
        for j, a in enumerate(("x", "y")):
            plant[a].step(i[j] + mean * d[j], H)
        q_next, _, _ = line(angle, t[k] + H, speed)
        err[k] = (plant["x"].q - q_next[0]) * d[0] + (plant["y"].q - q_next[1]) * d[1]
    keep = t > 0.1
    tk = t[keep] + H
    basis = np.column_stack([np.sin(w * tk), np.cos(w * tk), np.ones_like(tk), tk, tk**2])
    coef = np.linalg.lstsq(basis, err[keep], rcond=None)[0]
    return math.hypot(coef[0], coef[1])


@pytest.fixture
def line_loop():
    """Factory for :func:`line_error_amplitude`."""
    return line_error_amplitude
