"""docs/tuning.md Changes 4: a state element that feeds nothing but itself is not a pole of
the loop.  The reduction of LinearLoop on a hand-built loop, on the cross-coupled
controller's loop linearized through the blocks (its integrator at Ki = 0 against the
hand-derived per-axis loop), unchanged numbers for the loops that have no such element,
and the gains file's ``unused_states``."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestration.experiments.linear_loop import closed_loop_matrix, loop_parameters
from orchestration.tuning import constraints as limits
from orchestration.tuning.linearize import LinearLoop, linearize

H = 1e-4
CCC = {"Contour": "CrossCoupledContour"}
INTEGRATOR = "Contour.integral"
PD = {"Controller.dob": False, "Plant.velocity_mode": "ideal"}


def _hand_loop() -> LinearLoop:
    """Five elements: s0, s1 the live loop (read by C); s2 an integrator of s0 that reads
    s3; s3 a drifting memory (pole 1.2) read only by s2; s4 overwritten by a step (its
    column all zero).  Removed: s2 and s4 in the first pass, s3 in the second (its column
    is zero apart from its diagonal once s2 is gone)."""
    A = np.array([[0.5, 0.2, 0.0, 0.0, 0.0],
                  [0.1, 0.3, 0.0, 0.0, 0.0],
                  [0.3, 0.0, 1.0, 0.7, 0.0],
                  [0.2, 0.0, 0.0, 1.2, 0.0],
                  [0.0, 0.9, 0.0, 0.0, 0.0]])
    B = np.array([[1.0, 0.0], [0.0, 0.5], [0.2, 0.1], [0.0, 1.0], [0.3, 0.3]])
    C = np.array([[1.0, 0.5, 0.0, 0.0, 0.0], [0.0, 2.0, 0.0, 0.0, 0.0]])
    D = np.array([[0.1, 0.0], [0.0, -0.2]])
    return LinearLoop(A, B, C, D, H, ("s0", "s1", "s2", "s3", "s4"))


def test_a_hand_built_loop_drops_what_feeds_only_itself():
    loop = _hand_loop()
    assert loop.kept.tolist() == [True, True, False, False, False]
    assert loop.reduced.labels == ("s0", "s1")
    # the rest, [[0.5, 0.2], [0.1, 0.3]]: trace 0.8, determinant 0.13, lambda = 0.4 +- sqrt(0.03)
    assert loop.spectral_radius == pytest.approx(0.4 + math.sqrt(0.03), rel=1e-12)
    assert loop.full_spectral_radius == pytest.approx(1.2, rel=1e-12)  # s3's own pole
    # the memories are listed with their own poles; the overwritten s4 (pole 0) is not
    assert loop.unused_states == {"s2": 1.0, "s3": 1.2}
    # the transfer is that of the whole loop: I + D + C (zI - A)^-1 B with every element
    omega = np.array([10.0, 300.0, 5e3, 3e4])
    z = np.exp(1j * omega * H)
    full = [np.eye(2) + loop.D + loop.C @ np.linalg.solve(zk * np.eye(5) - loop.A, loop.B)
            for zk in z]
    np.testing.assert_allclose(limits.input_sensitivity(loop, omega), full, rtol=1e-12)


def test_elements_that_read_each_other_are_kept():
    """The rule looks at one column at a time: two elements that feed each other and
    nothing else each have a nonzero off-diagonal entry, so neither is removed."""
    A = np.array([[0.5, 0.0, 0.0], [0.0, 0.9, 0.4], [0.0, 0.3, 0.2]])
    loop = LinearLoop(A, np.ones((3, 2)), np.array([[1.0, 0, 0], [0, 0, 0]]), np.zeros((2, 2)),
                      H, ("a", "b", "c"))
    assert loop.kept.all() and loop.unused_states == {}
    # [[0.9, 0.4], [0.3, 0.2]]: trace 1.1, determinant 0.06, lambda = 0.55 + sqrt(0.2425)
    assert loop.spectral_radius == pytest.approx(0.55 + math.sqrt(0.2425), rel=1e-12)


def _without(loop: LinearLoop, label: str) -> np.ndarray:
    keep = [i for i, lab in enumerate(loop.labels) if lab != label]
    return loop.A[np.ix_(keep, keep)]


def _radius(A):
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def test_cross_coupled_at_its_defaults_is_stable_without_its_idle_integrator():
    """Ki = 0: the integrator is a pole at z = 1 that nothing reads.  Removed, the loop's
    radius is that of A without it; on the line at 0 degrees (normal = the y axis) the
    cross-coupled PD (Kp = k C = 7000, Kd = k = 10) is Table 1's contour loop on y alone,
    so the radius is the hand-derived loop's: closed_loop_matrix(x, k = 0) and (y, k = 10,
    C = 700)."""
    loops = linearize([({}, 0.0), ({}, math.radians(35))], blocks=CCC)
    per_axis, _ = loop_parameters({}, H)
    hand = max(_radius(closed_loop_matrix(per_axis["x"], 0.0, 700.0)),
               _radius(closed_loop_matrix(per_axis["y"], 10.0, 700.0)))
    assert hand < 1.0
    assert loops[0].spectral_radius == pytest.approx(hand, rel=1e-9, abs=0)
    for loop in loops:
        assert loop.full_spectral_radius == pytest.approx(1.0, abs=1e-9)  # what (a.2) saw
        assert set(loop.unused_states) == {INTEGRATOR}
        assert loop.unused_states[INTEGRATOR] == pytest.approx(1.0, abs=1e-9)
        assert INTEGRATOR not in loop.reduced.labels
        assert loop.spectral_radius < 1.0
        assert loop.spectral_radius == pytest.approx(_radius(_without(loop, INTEGRATOR)),
                                                     rel=1e-9, abs=0)


def test_cross_coupled_with_an_integral_gain_keeps_its_integrator():
    loop = linearize([({"Contour.Ki": 4.9e5}, math.radians(35))], blocks=CCC)[0]
    assert INTEGRATOR in loop.reduced.labels and loop.unused_states == {}
    assert loop.spectral_radius == pytest.approx(loop.full_spectral_radius, rel=1e-12)


def _old_kept(loop: LinearLoop) -> np.ndarray:
    """The reduction (a.1) used before Changes 4: an element whose whole column of A and of
    C is zero, dropped until none is left."""
    keep = np.ones(len(loop.A), bool)
    while True:
        dead = ~(np.any(loop.A[np.ix_(keep, keep)] != 0, axis=0)
                 | np.any(loop.C[:, keep] != 0, axis=0))
        if not dead.any():
            return keep
        keep[np.flatnonzero(keep)[dead]] = False


@pytest.mark.parametrize("blocks", [None, {"Contour": "none"}])
def test_table1_loops_give_the_same_numbers(blocks):
    """Table 1's paper loop and its acceleration controller alone have no element that
    feeds only itself: the new rule keeps exactly the elements the old one kept (so
    (a.1)'s matrices and |S| are the same arrays), lists nothing, and the radius is the
    one over every element (whose extra eigenvalues are the overwritten elements' zeros)."""
    for theta in (0.0, math.radians(35)):
        loop = linearize([({}, theta)], blocks=blocks)[0]
        assert np.array_equal(loop.kept, _old_kept(loop))
        assert loop.unused_states == {}
        assert loop.spectral_radius == pytest.approx(loop.full_spectral_radius, rel=1e-12)


def test_the_pd_loop_drops_its_idle_observer_and_keeps_its_numbers():
    """With the observer off (the PD of test_tuning's hand-derived sensitivity) its state w
    is still stepped but nothing reads it: removed now, with its own pole e^{-g h} =
    e^{-1000 * 1e-4} (Table 1's g).  That pole is inside the PD loop's slowest, so the
    radius is unchanged, and so is the transfer (against the full-matrix formula)."""
    loop = linearize([(PD, 0.0)], blocks={"Contour": "none"})[0]
    w = ("Controller.w.x", "Controller.w.y")
    old = _old_kept(loop)
    assert np.array_equal(loop.kept, old & ~np.isin(loop.labels, w))
    assert loop.unused_states == pytest.approx({label: math.exp(-0.1) for label in w}, rel=1e-9)
    assert loop.spectral_radius == pytest.approx(loop.full_spectral_radius, rel=1e-12)
    omega = np.logspace(0, math.log10(math.pi / H) - 1e-6, 50)
    n = len(loop.A)
    full = [np.eye(2) + loop.D + loop.C @ np.linalg.solve(np.exp(1j * wk * H) * np.eye(n) - loop.A,
                                                          loop.B) for wk in omega]
    np.testing.assert_allclose(limits.input_sensitivity(loop, omega), full, rtol=1e-9)


def test_the_tune_reports_the_unused_integrator_and_judges_without_it():
    from orchestration.tuning.tune import Problem

    problem = Problem("CrossCoupledContour", [])
    [(constraints, unused, _)] = problem._linearized(
        [{"Contour.Kp": 7000.0, "Contour.Ki": 0.0, "Contour.Kd": 10.0}])
    assert set(unused) == {INTEGRATOR}
    assert unused[INTEGRATOR] == pytest.approx(1.0, abs=1e-9)
    radius = constraints["corner_spectral_radius"][0]
    assert radius < 1.0
    assert math.isfinite(constraints["sensitivity_peak"][0])


def test_gains_file_unused_states_round_trip_and_older_files_read(tmp_path):
    from orchestration.tuning.gains import GainsFile, Tune, read, write

    tune = Tune(status="complete", block="CrossCoupledContour", objective="x",
                objective_value=1.0)
    path = write(GainsFile(tune=tune, gains={"Contour.Kp": 7000.0},
                           unused_states={INTEGRATOR: 1.0}), tmp_path / "new.toml")
    assert read(path).unused_states == {INTEGRATOR: 1.0}
    (tmp_path / "old.toml").write_text(
        '[tune]\nstatus = "complete"\nblock = "none"\nobjective = "x"\nobjective_value = 1.0\n'
        '\n[gains]\n"Controller.Kp.x" = 600.0\n')
    assert read(tmp_path / "old.toml").unused_states == {}


def test_the_batched_reduction_is_each_loops_own():
    """linearize() fills kept and spectral_radius for all its loops at once: the same as a
    fresh copy of each loop computes alone (CCC at Ki = 0 and > 0, the hand loop's shape)."""
    loops = linearize([({"Contour.Ki": ki}, theta) for ki in (0.0, 4.9e5)
                       for theta in (0.0, 0.7)], blocks=CCC)
    for L in [*loops, _hand_loop()]:
        alone = LinearLoop(L.A, L.B, L.C, L.D, L.h, L.labels)
        assert np.array_equal(L.kept, alone.kept)
        assert L.spectral_radius == pytest.approx(alone.spectral_radius, rel=1e-13)
    assert INTEGRATOR not in loops[0].reduced.labels and INTEGRATOR in loops[2].reduced.labels


def test_differences_cut_each_configurations_idle_memory_from_the_stack():
    """Three configurations differenced at once (differences): the map of each is its own
    A, B, C, D; an element carried untouched and read by nothing (identity row and column,
    zero B row and C column) is cut only from the configurations where it is idle."""
    from orchestration.tuning.linearize import differences, perturbations

    delta, n_x = 1e-6, 3
    A = [np.array([[0.5, 0.1, 0.0], [0.2, 0.4, 0.0], [0.0, 0.0, 1.0]]),  # s2 idle
         np.array([[0.5, 0.1, 0.3], [0.2, 0.4, 0.0], [0.0, 0.0, 1.0]]),  # s2 read by s0
         np.array([[0.9, 0.0, 0.0], [0.0, 0.8, 0.0], [0.0, 0.0, 1.0]])]  # s2 idle
    B = [np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0]])] * 3
    C = [np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])] * 3
    D = [np.array([[0.0, 0.0], [0.0, 0.0]])] * 3
    M, n_in = 3, n_x + 2
    R = 2 * n_in + 1
    sign = perturbations(n_in, R, M)  # the moved inputs of every run
    x1 = np.concatenate([A[m] @ sign[:n_x, m * R:(m + 1) * R] * delta
                         + B[m] @ sign[n_x:, m * R:(m + 1) * R] * delta for m in range(M)], axis=1)
    i = np.concatenate([C[m] @ sign[:n_x, m * R:(m + 1) * R] * delta
                        + D[m] @ sign[n_x:, m * R:(m + 1) * R] * delta for m in range(M)], axis=1)
    loops = differences(x1, i, M, delta, H, ("s0", "s1", "s2"))
    assert [L.labels for L in loops] == [("s0", "s1"), ("s0", "s1", "s2"), ("s0", "s1")]
    for m, L in enumerate(loops):
        k = list(range(len(L.labels)))
        np.testing.assert_allclose(L.A, A[m][np.ix_(k, k)], atol=1e-9)
        np.testing.assert_allclose(L.B, B[m][k], atol=1e-9)
        np.testing.assert_allclose(L.C, C[m][:, k], atol=1e-9)
        assert L.spectral_radius == pytest.approx(max(abs(np.linalg.eigvals(L.reduced.A))))
    # the second's s2 (pole 1) feeds s0, which the current reads: kept, its pole counts
    assert loops[1].reduced.labels == ("s0", "s1", "s2") and loops[1].spectral_radius == pytest.approx(1.0)
