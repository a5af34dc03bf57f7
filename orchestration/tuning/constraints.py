"""The constraints of ``docs/tuning.md`` on one candidate: robust stability, amplifier, noise.

- (a.1) :func:`sensitivity_peak`: the peak over frequency (up to Nyquist) of the largest
  singular value of the input sensitivity :math:`S_i(e^{j\\omega h})` of a
  :class:`~orchestration.tuning.linearize.LinearLoop` (python-control's frequency
  response);
- (a.2) :func:`corners`: the plant's true mass :math:`\\pm 30\\,\\%` and force constant
  :math:`\\pm 10\\,\\%` (both axes together) about the nominal values; the spectral
  radius and (a.1) taken on the loop without the state elements nothing reads
  (``docs/tuning.md`` Changes 4; :func:`unused_states` names the removed ones);
- (b) the saturated fraction of every training run
  (:func:`orchestration.results.metrics.saturated_fraction`, the batch's accumulator);
- (c) :func:`current_noise`: the RMS above 1 kHz of the commanded current over the training
  runs (:func:`orchestration.results.metrics.high_frequency_power`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from components.catalogue import default_parameters
from components.roles import AXES, PLANT
from orchestration.results.metrics import high_frequency_power
from orchestration.tuning.linearize import LinearLoop

#: (a.1): the bound on the peak of |S| (6 dB).
S_PEAK_MAX = 2.0
#: (a.1): the path directions of a frame-coupled law [rad]: 0, 15, ..., 165 degrees.
DIRECTIONS = tuple(math.radians(d) for d in range(0, 180, 15))
#: (a.2): the robustness box, relative: true mass and force constant.
MASS_BOX = 0.30
KT_BOX = 0.10
#: (a.2) by simulation: the position error bound [m].
POSITION_ERROR_MAX = 100e-6
#: (b): the bound on the saturated fraction.
SATURATED_MAX = 0.01
#: (c): the bound on the noise, relative to Table 1's loop.
NOISE_RATIO_MAX = 2.0
#: Within this fraction of its bound, a constraint is active.
ACTIVE = 0.02
#: Frequencies of the |S| peak search: log-spaced from 1 Hz to Nyquist.
N_FREQUENCIES = 600


def input_sensitivity(loop: LinearLoop, omega: np.ndarray) -> np.ndarray:
    r""":math:`S_i(e^{j\omega h}) = I + D + C (e^{j\omega h} I - A)^{-1} B` at each ``omega``
    [rad/s], shape ``(len(omega), 2, 2)``.

    On the loop without the state elements nothing reads (:attr:`LinearLoop.reduced
    <orchestration.tuning.linearize.LinearLoop.reduced>`: the transfer is unchanged).
    Through the eigenvalues of the reduced :math:`A` when its eigenvectors are well
    conditioned (:math:`C V \operatorname{diag}(1 / (z - \lambda)) V^{-1} B`), else one
    batched solve; the tests check it against python-control's frequency response and a
    hand-derived PD loop.
    """
    z = np.exp(1j * np.asarray(omega, float) * loop.h)
    reduced = loop.reduced
    A, B, C = reduced.A, reduced.B, reduced.C
    I = np.eye(loop.D.shape[0]) + loop.D
    if len(A) == 0:
        return np.broadcast_to(I, (len(z), *I.shape)).astype(complex)
    lam, V = np.linalg.eig(A)
    if np.linalg.cond(V) < 1e8:
        CV, WB = C @ V, np.linalg.solve(V, B)
        return I + np.einsum("ij,fj,jk->fik", CV, 1.0 / (z[:, None] - lam[None, :]), WB)
    M = z[:, None, None] * np.eye(len(A)) - A
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(z), *B.shape)))
    return I + C @ X


def sensitivity_peak(loop: LinearLoop, n: int = N_FREQUENCIES) -> float:
    r"""Peak over :math:`2\pi \cdot 1\,\mathrm{Hz} \le \omega \le \pi / h` of
    :math:`\bar\sigma(S_i(e^{j\omega h}))` (:func:`input_sensitivity`): the plant's input
    over an input disturbance, the loop broken at the commanded current; log-spaced
    frequencies, the peak refined on a fine grid around the largest.  Meaningful for a
    stable loop.
    """
    nyquist = math.pi / loop.h
    omega = np.logspace(math.log10(2 * math.pi), math.log10(nyquist), n)
    sigma = np.linalg.svd(input_sensitivity(loop, omega), compute_uv=False)[:, 0]
    j = int(np.argmax(sigma))
    fine = np.linspace(omega[max(j - 1, 0)], omega[min(j + 1, n - 1)], 41)
    sigma_fine = np.linalg.svd(input_sensitivity(loop, fine), compute_uv=False)[:, 0]
    return float(max(sigma[j], np.max(sigma_fine)))


def unused_states(loops: Sequence[LinearLoop]) -> dict[str, float]:
    """The state elements unused in any of ``loops`` (``docs/tuning.md``, Changes 4;
    :attr:`LinearLoop.unused_states <orchestration.tuning.linearize.LinearLoop.unused_states>`),
    each with its own pole of the largest magnitude over the loops."""
    out: dict[str, float] = {}
    for loop in loops:
        for label, pole in loop.unused_states.items():
            if label not in out or abs(pole) > abs(out[label]):
                out[label] = pole
    return out


def corners(parameters: Mapping[str, Any], plant_kind: str = "XYStage") -> list[dict[str, Any]]:
    """The four corners of the box (``docs/tuning.md`` (a.2)): ``parameters`` with the
    plant's true ``M`` and ``Kt`` of both axes scaled by (1 -/+ 30 %) and (1 -/+ 10 %)."""
    nominal = {**default_parameters(plant_kind),
               **{k.split(".", 1)[1]: v for k, v in parameters.items() if k.startswith(PLANT + ".")}}
    out = []
    for m in (1 - MASS_BOX, 1 + MASS_BOX):
        for kt in (1 - KT_BOX, 1 + KT_BOX):
            corner = dict(parameters)
            for a in AXES:
                corner[f"{PLANT}.M.{a}"] = float(nominal[f"M.{a}"]) * m
                corner[f"{PLANT}.Kt.{a}"] = float(nominal[f"Kt.{a}"]) * kt
            out.append(corner)
    return out


def current_noise(runs: Sequence[Mapping[str, np.ndarray]], h: float) -> float:
    """RMS [A] above 1 kHz of the commanded current over the training runs (``docs/tuning.md`` (c)).

    ``runs`` hold each run's ``"x"`` and ``"y"`` commanded current series; the mean
    squares above the cutoff of the axes and the runs are averaged, then the root taken.
    """
    powers = [high_frequency_power(run[a], h) for run in runs for a in AXES]
    return math.sqrt(float(np.mean(powers))) if powers else math.nan


def margin(value: float, bound: float) -> float:
    """How far past its bound a value is, relative (> 0: violated; NaN counts as violated)."""
    if not math.isfinite(value):
        return math.inf
    return value / bound - 1.0


def active(value: float, bound: float) -> bool:
    """Within :data:`ACTIVE` of the bound (either side)."""
    return math.isfinite(value) and abs(value / bound - 1.0) <= ACTIVE
