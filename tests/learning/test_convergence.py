"""The loop model of (L1) from the tuning's linearization, on hand-derived limits."""

from __future__ import annotations

import math

import numpy as np
import pytest

from orchestration.learning.convergence import convergence, loop_response
from orchestration.learning.ilc import LearningDesign


def test_the_loop_follows_a_slow_reference_correction_exactly():
    """At w -> 0 the shaped reference is a constant offset of the path: the DOB loop (an
    integrator of the disturbance) and the feed-forward hold the stage on it, T(1) = I; and
    near Nyquist a correction alternating every sample is not followed (|T| << 1: the
    stage's mass integrates it twice)."""
    omega = np.array([1e-3, math.pi / 1e-4 * 0.999])
    T = loop_response({}, None, omega, directions=(0.3,))[0]
    assert np.allclose(T[0], np.eye(2), atol=1e-6)
    assert np.abs(T[1]).max() < 0.05


def test_the_peak_at_low_frequency_is_one_minus_gamma():
    """With T -> I and Q -> 1 at low frequency, sigma(Q (I - gamma T)) -> 1 - gamma there,
    and nothing else exceeds it by more than the loop's deviation from I in Q's band."""
    for gamma in (0.3, 0.7):
        c = convergence(LearningDesign(gamma=gamma, q_cutoff=100.0, q_order=2, gamma_first=None), {}, n=400)
        assert c["peak"] >= 1 - gamma - 1e-6
        assert c["peak"] < 1
    # the cutoff's |Q| at 1 kHz: the Butterworth's 1 / (1 + (tan(w/2) / tan(wc/2))^4)
    expected = 1 / (1 + (math.tan(math.pi * 1000 * 1e-4) / math.tan(math.pi * 100 * 1e-4)) ** 4)
    assert c["q_at_1khz"] == pytest.approx(expected, rel=1e-9)


def test_l3_chooses_the_largest_cutoff_that_meets_it_and_refuses_by_name():
    """Table 1's loop: 500 Hz (order 4) meets (L3); its |Q| at 1 kHz is the Butterworth's
    1 / (1 + (tan(w/2) / tan(wc/2))^8); a cutoff of 2 kHz alone has |Q| near 1 at 1 kHz
    (> 0.01) and is refused, naming the rule."""
    from orchestration.learning.convergence import MARGIN, choose_cutoff
    from orchestration.learning.ilc import LearningError

    d, info = choose_cutoff(LearningDesign(), {}, n=400)
    assert d.q_cutoff == 500.0 and len(info["peaks"]) == 5 and max(info["peaks"]) <= MARGIN
    w, wc = math.pi * 1000 * 1e-4, math.pi * 500 * 1e-4
    assert info["q_at_1khz"] == pytest.approx(1 / (1 + (math.tan(w) / math.tan(wc)) ** 8),
                                              rel=1e-9)
    with pytest.raises(LearningError, match=r"no Q cutoff of \[2000.0\] Hz meets .*\(L3\)"):
        choose_cutoff(LearningDesign(), {}, n=400, cutoffs=(2000.0,))


def test_the_state_response_is_python_controls():
    """(L1)'s T from one batched solve equals python-control's frequency response of the
    same sampled system (the check docs/learning.md names), to round-off."""
    import control

    from orchestration.learning.convergence import state_response
    from orchestration.tuning.linearize import linearize

    [lin] = linearize([({}, 0.4)], h=1e-4, reference=True)
    omega = np.linspace(1.0, math.pi / 1e-4, 97)
    rows = [0, 3]
    sys = control.ss(lin.A, lin.E, np.eye(len(lin.A))[rows], np.zeros((2, lin.E.shape[1])),
                     dt=1e-4)
    expected = np.moveaxis(np.asarray(control.frequency_response(sys, omega).complex), -1, 0)
    got = state_response(lin.A, lin.E, rows, np.exp(1j * omega * 1e-4))
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())
