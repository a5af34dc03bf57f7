"""The linearized loop: sampled stability, the per-axis PD equivalence, the reduction ratio."""

import math

import numpy as np
import pytest

from components import (
    AccelerationDOB,
    AxisParams,
    ContourParams,
    DOBParams,
    LinearMotorAxis,
    SlidingModeContour,
)
from orchestration.engines.master import simulate
from orchestration.experiments.linear_loop import (
    closed_loop_matrix,
    critical_gain,
    loop_parameters,
    pd_equivalent_gains,
    reduction_ratio,
    stability,
)
from orchestration.system import paper_system

H = 1e-4
SIMPLE = {"Controller.dob": False, "Plant.velocity_mode": "ideal"}


def test_sampled_pd_loop_has_the_hand_derived_characteristic_polynomial():
    # ideal velocity, no observer: a = -(Kv v + Kp q) held over h on a double integrator,
    # A = [[1 - Kp h^2/2, h - Kv h^2/2], [-Kp h, 1 - Kv h]]
    loop = loop_parameters(SIMPLE)[0]["x"]
    Kp, Kv = 600.0, 500.0
    A2 = np.array([[1 - Kp * H**2 / 2, H - Kv * H**2 / 2], [-Kp * H, 1 - Kv * H]])
    got = np.sort_complex(np.linalg.eigvals(closed_loop_matrix(loop, 0.0, 700.0)))
    want = np.sort_complex(np.r_[np.linalg.eigvals(A2), 0.0, math.exp(-1000.0 * H)])
    np.testing.assert_allclose(got, want, atol=1e-12)


def test_critical_gain_of_the_sampled_pd_loop():
    # char. polynomial z^2 - T z + D with D = 1 - Kv' h + Kp' h^2 / 2: the first bound
    # reached is 1 + T + D = 4 - 2 Kv' h > 0, so Kv' = Kv + Kt k / M < 2 / h
    loops, _ = loop_parameters(SIMPLE)
    for axis, M in (("x", 0.3), ("y", 0.9)):
        assert critical_gain(loops[axis], 700.0) == pytest.approx(M * (2 / H - 500.0) / 4.3,
                                                                  rel=1e-5)


def test_stability_of_the_readings():
    assert stability({}).stable  # Table 1, SI
    per_mm = stability({"Contour.length_unit": 1e-3})  # 1e4 A.s/m, far above critical
    assert not per_mm.stable and per_mm.spectral_radius > 1
    power = stability({"Contour.alpha": 0.5})
    # secant gain k |s|^-0.5 reaches the critical gain at |s| = (k / k_crit)^2
    assert not power.stable
    assert power.chatter_band == pytest.approx((10.0 / power.critical_gain) ** 2, rel=1e-9)


def test_reduction_ratio_at_the_lap_frequency_of_experiment_1():
    # 150 um at 15 mm/s: 100 rad/s; D0 = M s^2 + Mn Kv s + Mn Kp, D1 adds Kt k (s + C)
    loops, _ = loop_parameters()
    for axis, M in (("x", 0.3), ("y", 0.9)):
        s = 100j
        d0 = M * s**2 + M * 500 * s + M * 600
        d1 = d0 + 4.3 * 10 * (s + 700)
        assert reduction_ratio(loops[axis], 10.0, 700.0, 100.0) == pytest.approx(
            abs(d1) / abs(d0), rel=1e-12)
    assert reduction_ratio(loops["x"], 10.0, 700.0, 100.0) == pytest.approx(2.19, abs=0.005)
    assert reduction_ratio(loops["y"], 10.0, 700.0, 100.0) == pytest.approx(1.18, abs=0.005)


def _circle_run(circle, contour, values):
    ref = circle(150e-6, 15e-3, 0.06, 0.02)
    system = paper_system(contour).with_parameters({"Plant.q0.x": 150e-6, **values})
    res = simulate(system, ref)
    assert res.complete, res.error
    return {c: res.values[:, i] for i, c in enumerate(res.columns)}


def test_contour_controller_equals_raised_eq21_gains(circle):
    # J^T diag(k, k) J = k I: Eqs. 24-28 are the per-axis PD -k (C e_p + e_v), i.e. Kv and
    # Kp raised by Ktn k / Mn and Ktn k C / Mn (Kt = Ktn here), on any plant: friction on
    exact = {"Plant.resolution.x": 0.0, "Plant.resolution.y": 0.0, "Contour.v_min": 1e-300}
    on = _circle_run(circle, True, exact)
    loops, _ = loop_parameters()
    raised = dict(exact)
    for axis in ("x", "y"):
        Kv, Kp = pd_equivalent_gains(loops[axis], 10.0, 700.0)
        raised |= {f"Controller.Kv.{axis}": Kv, f"Controller.Kp.{axis}": Kp}
    off = _circle_run(circle, False, raised)
    for col in ("q_true.x", "q_true.y", "e_n", "e_t"):
        np.testing.assert_allclose(on[col], off[col], rtol=0, atol=1e-13)
    assert np.max(np.abs(on["e_n"])) > 0.1e-6  # friction makes a real error to compare


@pytest.mark.parametrize("axis", ["x", "y"])
def test_lap_frequency_disturbance_is_reduced_by_the_analytic_ratio(axis):
    # a force F sin(w t) on one axis, the stage travelling along the other (so that axis
    # is the path normal); no observer, ideal velocity: the error amplitude is F / |D(jw)|
    w, V, F, n = 100.0, 15e-3, 0.01, 4000
    other = "y" if axis == "x" else "x"
    amplitude = {}
    for enabled in (False, True):
        plant = {a: LinearMotorAxis(AxisParams(M=0.3 if a == "x" else 0.9, friction=False,
                                               resolution=0.0, travel=10.0),
                                    velocity_mode="ideal", name=a) for a in ("x", "y")}
        dob = AccelerationDOB(DOBParams(dob=False))
        contour = SlidingModeContour(ContourParams(enabled=enabled))
        t = np.arange(n) * H
        err = np.zeros(n)
        for k in range(n):
            q_ref = {axis: 0.0, other: V * t[k]}
            v_ref = {axis: 0.0, other: V}
            qr, vr = (q_ref["x"], q_ref["y"]), (v_ref["x"], v_ref["y"])
            q, v = (plant["x"].q, plant["y"].q), (plant["x"].v, plant["y"].v)
            i_c = contour.step(qr, vr, q, v, H)
            i = dict(zip(("x", "y"), dob.step(qr, vr, (0.0, 0.0), q, v, i_c, H), strict=True))
            # the disturbance force as a current, mean over the sample
            i[axis] += F / 4.3 * (math.cos(w * t[k]) - math.cos(w * (t[k] + H))) / (w * H)
            for a in ("x", "y"):
                plant[a].step(i[a], H)
            err[k] = plant[axis].q
        keep = t > 0.1  # after the fast transient; slow mode fitted as a quadratic
        tk = t[keep] + H
        basis = np.column_stack([np.sin(w * tk), np.cos(w * tk), np.ones_like(tk), tk, tk**2])
        coef = np.linalg.lstsq(basis, err[keep], rcond=None)[0]
        amplitude[enabled] = math.hypot(coef[0], coef[1])
    loops, _ = loop_parameters()
    want = reduction_ratio(loops[axis], 10.0, 700.0, w)
    assert amplitude[False] / amplitude[True] == pytest.approx(float(want), rel=0.01)


@pytest.mark.parametrize("discretization", ["zoh", "continuous"])
@pytest.mark.parametrize("feedback", ["parallel", "cascaded"])
@pytest.mark.parametrize("velocity_mode", ["filtered", "ideal"])
@pytest.mark.parametrize("dob", [True, False])
def test_the_matrix_is_one_step_of_the_blocks_for_every_option(discretization, feedback,
                                                                velocity_mode, dob):
    # the state (q, v, v_meas, w) stepped by the blocks themselves (stage without friction
    # and quantization, controller with its observer started) equals A x for any x
    values = {"Controller.discretization": discretization, "Controller.feedback": feedback,
              "Controller.dob": dob, "Plant.velocity_mode": velocity_mode}
    loop = loop_parameters(values)[0]["x"]
    A = closed_loop_matrix(loop, 0.0, 700.0)
    rng = np.random.default_rng(17)
    for x0 in rng.normal(size=(3, 4)) * np.array([1e-5, 1e-3, 1e-3, 0.1]):
        q, v, vf, w = x0
        axis = LinearMotorAxis(AxisParams(friction=False, resolution=0.0, travel=10.0),
                               velocity_mode=velocity_mode, name="x")
        axis.q, axis.q_meas, axis.v = q, q, v
        axis.v_meas = v if velocity_mode == "ideal" else vf
        ctrl = AccelerationDOB(DOBParams(discretization=discretization, feedback=feedback,
                                         dob=dob))
        ctrl.set_state(w_x=w, started=True)
        zero = (0.0, 0.0)
        i_x, _ = ctrl.step(zero, zero, zero, (axis.q_meas, 0.0), (axis.v_meas, 0.0), zero, H)
        axis.step(i_x, H)
        got = np.array([axis.q, axis.v, axis.v_meas if velocity_mode == "filtered" else
                        (A @ x0)[2], ctrl.state["w.x"]])
        # (q1 - q) / h of the encoder velocity cancels digits: 1e-9 relative
        np.testing.assert_allclose(got, A @ x0, rtol=1e-9, atol=1e-18)
