"""The loop model of the learning and its monotonic-convergence rule (``docs/learning.md`` (L1)).

The learned correction :math:`u` shapes the reference: the loop reads at step :math:`k`

.. math::

    q_{cmd} = q_{ref} + u_k, \\quad
    \\dot q_{cmd} = \\dot q_{ref} + \\frac{u_{k+v+1} - u_{k+v-1}}{2h}, \\quad
    \\ddot q_{cmd} = \\ddot q_{ref} + \\frac{u_{k+a+1} - 2u_{k+a} + u_{k+a-1}}{h^2}

(the central differences of :func:`orchestration.learning.ilc.shaped` with the look-ahead
:math:`v = 1`, :math:`a = 2` of Section 3.3).  With the tuning's linearization extended
by the reference as an input (:func:`orchestration.tuning.linearize.linearize`,
``reference=True``: :math:`x^+ = A x + E r`) and the true position read from the plant's
state (:math:`q = C_q x`, row :math:`k` of a run being the state before step :math:`k`),
the map from :math:`u` to the true position is, per frequency,

.. math::

    T(e^{j\\omega h}) = C_q (zI - A)^{-1} [E_q + E_v D_v(z) + E_a D_a(z)], \\quad z = e^{j\\omega h},

a 2 x 2 matrix (the contour controller couples the axes).  (L1) is that the largest
singular value of :math:`Q (I - L T)` stays below 1 up to Nyquist, with :math:`Q` the
zero-phase filter's real response :math:`|H|^2` and :math:`L` the block's filter
(:math:`\\gamma z^p`, in the path frame for the cross-coupled block:
:math:`J^T \\mathrm{diag}(\\gamma_n, \\gamma_t) J z^p`).  The frequency response of
:math:`C_q (zI - A)^{-1} E` is one batched solve (:func:`state_response`), checked against
python-control's (:func:`control.frequency_response`) in the tests.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD
from components.contour import jacobian
from components.roles import AXES, PLANT
from orchestration.learning.ilc import LearningDesign, butterworth
from orchestration.system import REFERENCE_SIGNALS
from trajectory.table import PAPER_A_AHEAD, PAPER_V_AHEAD

#: The directions of the analysis lines [rad] (Eq. 15's frame is constant on a line).
DIRECTIONS = (0.0, math.pi / 4, math.pi / 2)
#: Frequencies of the check, up to Nyquist.
N_FREQUENCIES = 2000
#: The plant state element that is the true position of an axis (``Plant.q.x``: the
#: stage's declared state, components.catalogue.BlockSpec.state).
TRUE_POSITION = f"{PLANT}.q"


def _position_rows(labels: Sequence[str]) -> list[int]:
    rows = []
    for axis in AXES:
        name = f"{TRUE_POSITION}.{axis}"
        if name not in labels:
            raise ValueError(f"the linearized loop has no state {name!r} (the true position)")
        rows.append(labels.index(name))
    return rows


def loop_response(parameters: Mapping[str, Any], blocks: Mapping[str, str | None] | None,
                  omega: np.ndarray, h: float = SAMPLE_PERIOD,
                  directions: Sequence[float] = DIRECTIONS) -> np.ndarray:
    """:math:`T(e^{j\\omega h})` of each direction: shape ``(direction, frequency, 2, 2)``.

    ``parameters`` are the loop's (``{"Contour.k1": ..., "Plant.M.x": ...}``), ``omega``
    [rad/s] the frequencies.
    """
    from orchestration.tuning.linearize import linearize

    loops = linearize([(parameters, float(th)) for th in directions], blocks=blocks, h=h,
                      reference=True)
    z = np.exp(1j * omega * h)
    dv = (z ** PAPER_V_AHEAD * (z - 1 / z) / (2 * h))[:, None]
    da = (z ** PAPER_A_AHEAD * (z - 2 + 1 / z) / h ** 2)[:, None]
    out = np.zeros((len(loops), len(omega), 2, 2), complex)
    for d, lin in enumerate(loops):
        G = state_response(lin.A, lin.E, _position_rows(lin.labels), z)  # (w, 2 out, 6 in)
        for j, a in enumerate(AXES):
            cols = [REFERENCE_SIGNALS.index(f"{s}.{a}") for s in ("q_ref", "v_ref", "a_ref")]
            out[d, :, :, j] = G[:, :, cols[0]] + G[:, :, cols[1]] * dv + G[:, :, cols[2]] * da
    return out


def state_response(A: np.ndarray, E: np.ndarray, rows: Sequence[int], z: np.ndarray
                   ) -> np.ndarray:
    """:math:`C (zI - A)^{-1} E` at each ``z``, ``C`` the state rows ``rows``: shape
    ``(frequency, len(rows), inputs)``; one batched solve (what python-control's
    :func:`control.frequency_response` of ``control.ss(A, E, C, 0, dt=h)`` gives, to
    round-off: ``tests/learning/test_convergence.py`` checks it; without its per-call
    cost, a fifth of ``contouring learn``'s time)."""
    n = len(A)
    X = np.linalg.solve(z[:, None, None] * np.eye(n)[None] - A[None], np.broadcast_to(
        E.astype(complex), (len(z), *E.shape)))
    return X[:, list(rows), :]


def q_response(design: LearningDesign, omega: np.ndarray, h: float = SAMPLE_PERIOD) -> np.ndarray:
    """The zero-phase Q's response :math:`|H(e^{j\\omega h})|^2` (forward and backward)."""
    from scipy.signal import freqz

    b, a = butterworth(design, h)
    _, H = freqz(b, a, worN=omega * h)
    return np.abs(H) ** 2


def learning_matrix(design: LearningDesign, theta: float, z: np.ndarray) -> np.ndarray:
    """:math:`L(z)` of the block on a line at ``theta``: shape ``(frequency, 2, 2)``."""
    lead = z ** design.lead
    if design.block == "CrossCoupledILC":
        j = np.array(jacobian(math.cos(theta), math.sin(theta))).reshape(2, 2)
        gain = j.T @ np.diag([design.gamma_n, design.gamma_t]) @ j
    else:
        gain = design.gamma * np.eye(2)
    return lead[:, None, None] * gain[None]


def _peak(T: np.ndarray, Q: np.ndarray, L: Any, filter_u: bool, omega: np.ndarray
          ) -> tuple[float, float]:
    """The largest singular value of (L1)'s matrix over the directions and frequencies,
    and its frequency [Hz]; ``L(theta)`` gives :math:`L(z)` of shape ``(frequency, 2, 2)``."""
    peak, where = 0.0, 0.0
    for d, theta in enumerate(DIRECTIONS):
        LT = L(theta) @ T[d]
        M = (Q[:, None, None] * (np.eye(2)[None] - LT) if filter_u
             else np.eye(2)[None] - Q[:, None, None] * LT)
        s = np.linalg.svd(M, compute_uv=False)[:, 0]
        k = int(np.argmax(s))
        if s[k] > peak:
            peak, where = float(s[k]), float(omega[k] / (2 * math.pi))
    return peak, where


def convergence(design: LearningDesign, parameters: Mapping[str, Any],
                blocks: Mapping[str, str | None] | None = None, h: float = SAMPLE_PERIOD,
                n: int = N_FREQUENCIES) -> dict[str, float]:
    """(L1): the largest singular value of :math:`Q (I - L T)` over ``n`` frequencies up to
    Nyquist and the directions (:math:`I - Q L T` for ``filter_u = False``), the larger of
    the first update's gain (``gamma_first``) and the later one's; also
    :math:`|Q|` at 1 kHz ((L3)).

    Returns ``{"peak": ..., "peak_hz": ..., "q_at_1khz": ...}``; monotonic when ``peak < 1``.
    """
    omega = np.linspace(1e-3, math.pi / h, n)
    T = loop_response(parameters, blocks, omega, h)
    z = np.exp(1j * omega * h)
    Q = q_response(design, omega, h)
    peak, where = 0.0, 0.0
    for d in {design.for_update(0), design.for_update(1)}:  # the first update's gain too
        p, w = _peak(T, Q, lambda theta, d=d: learning_matrix(d, theta, z), d.filter_u, omega)
        if p > peak:
            peak, where = p, w
    q1k = float(q_response(design, np.array([2 * math.pi * 1000.0]), h)[0])
    return {"peak": peak, "peak_hz": where, "q_at_1khz": q1k}


def repetitive_convergence(gain: float, lead: int, taps: int, parameters: Mapping[str, Any],
                           blocks: Mapping[str, str | None] | None = None,
                           h: float = SAMPLE_PERIOD, n: int = N_FREQUENCIES) -> dict[str, float]:
    """(L1) for the repetitive controller over the laps: :math:`Q (1 - \\gamma z^p T)` with
    the binomial FIR's response :math:`\\cos^{2m}(\\omega h/2)`
    (:func:`components.learning.q_response`), the loop without the player (the feed).
    Also the FIR's -3 dB frequency [Hz] and :math:`|Q|` at 1 kHz."""
    omega = np.linspace(1e-3, math.pi / h, n)
    T = loop_response(parameters, blocks, omega, h)
    z = np.exp(1j * omega * h)
    Q = np.cos(omega * h / 2) ** (2 * taps)
    L = (gain * z ** lead)[:, None, None] * np.eye(2)[None]
    peak, where = _peak(T, Q, lambda theta: L, True, omega)
    f3 = math.acos(2 ** (-1 / (4 * taps))) / (math.pi * h) if taps else math.inf
    return {"peak": peak, "peak_hz": where, "q_at_1khz": float(math.cos(math.pi * 1000 * h) ** (2 * taps)),
            "q_minus_3db_hz": f3}


#: The cutoffs (L3) chooses from, largest first [Hz].
CUTOFFS = (500.0, 300.0, 200.0, 100.0)
#: (L3)'s margin on (L1)'s peak, and its bound on |Q| at 1 kHz.
MARGIN, Q_AT_1KHZ = 0.95, 0.01


def choose_cutoff(design: LearningDesign, parameters: Mapping[str, Any],
                  blocks: Mapping[str, str | None] | None = None, h: float = SAMPLE_PERIOD,
                  n: int = N_FREQUENCIES, cutoffs: Sequence[float] = CUTOFFS
                  ) -> tuple[LearningDesign, dict[str, Any]]:
    """(L3): ``design`` with the largest cutoff of ``cutoffs`` whose (L1) peak is at most
    :data:`MARGIN` on the nominal plant (``parameters``) and on the four corners of the box
    (:func:`orchestration.tuning.constraints.corners`), with :math:`|Q| \\le` :data:`Q_AT_1KHZ`
    at 1 kHz.  The loop is linearized once per plant; each cutoff costs only its Q.

    Returns the design and ``{"peaks": [nominal, corners...], "peak_hz": ...,
    "q_at_1khz": ...}`` of the cutoff chosen.

    Raises
    ------
    LearningError
        No cutoff meets (L3): the message names the smallest peak found and where.
    """
    from dataclasses import replace

    from orchestration.learning.ilc import LearningError
    from orchestration.tuning.constraints import corners

    omega = np.linspace(1e-3, math.pi / h, n)
    z = np.exp(1j * omega * h)
    plants = [dict(parameters), *corners(parameters)]
    Ts = [loop_response(p, blocks, omega, h) for p in plants]
    best = (math.inf, 0.0, 0.0)
    for cutoff in cutoffs:
        d = replace(design, q_cutoff=float(cutoff))
        Q = q_response(d, omega, h)
        q1k = float(q_response(d, np.array([2 * math.pi * 1000.0]), h)[0])
        peaks, where = [], 0.0
        for T in Ts:
            p = 0.0
            for g in {d.for_update(0), d.for_update(1)}:
                pk, w = _peak(T, Q, lambda theta, g=g: learning_matrix(g, theta, z),
                              g.filter_u, omega)
                if pk > p:
                    p = pk
                    if not peaks:
                        where = w
            peaks.append(p)
        if max(peaks) < best[0]:
            best = (max(peaks), float(cutoff), q1k)
        if max(peaks) <= MARGIN and q1k <= Q_AT_1KHZ:
            return d, {"peaks": peaks, "peak_hz": where, "q_at_1khz": q1k}
    raise LearningError(f"no Q cutoff of {list(cutoffs)} Hz meets docs/learning.md (L3) on the "
                        f"nominal plant and the four corners: the smallest peak of (L1) is "
                        f"{best[0]:.4f} (> {MARGIN}) at {best[1]:g} Hz")
