"""The constraints of ``docs/tuning.md`` on one candidate: robust stability, amplifier, noise.

- (a.1) :func:`sensitivity_peak`: the peak over frequency (up to Nyquist) of the largest
  singular value of the input sensitivity :math:`S_i(e^{j\\omega h})` of a
  :class:`~orchestration.tuning.linearize.LinearLoop` (python-control's frequency
  response);
- (a.1) at the nominal plant and at each of the four corners of :func:`corners`, the worst
  counting (``docs/tuning.md`` Changes 9; :data:`PLANTS` names them);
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
from orchestration.results.metrics import high_frequency_powers
from orchestration.tuning.linearize import LinearLoop

#: (a.1): the bound on the peak of |S| (6 dB).
S_PEAK_MAX = 2.0
#: (a.1): the path directions of a frame-coupled law [rad]: 0, 15, ..., 165 degrees.
DIRECTIONS = tuple(math.radians(d) for d in range(0, 180, 15))
#: (a.2): the robustness box, relative: true mass and force constant.
MASS_BOX = 0.30
KT_BOX = 0.10
#: The plants of (a): the nominal one and the four corners, in :func:`corners`' order
#: (``docs/tuning.md`` Changes 9: (a.1) at each, the worst counting).
PLANTS = ("nominal", *(f"M{m:+.0%},Kt{kt:+.0%}".replace("%", " %")
                       for m in (-MASS_BOX, MASS_BOX) for kt in (-KT_BOX, KT_BOX)))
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
#: Eigenvectors whose 2-norm condition number is below this take the modal response
#: (:func:`input_sensitivity`); the others a solve per frequency.
COND_MAX = 1e8
#: Loops whose |S| peaks are computed in one stack (:func:`sensitivity_peaks`): a stack's
#: frequency response is (loops, frequencies, modes) complex numbers, some 7 MB at 64 loops,
#: where a generation's 2,400 loops at once held about 300 MB of temporaries, faulted in
#: afresh every generation (measured on one generation of the paper's controller: peak RSS
#: 1.0 -> 0.53 GB, CPU 2.3-3.0 -> 2.0-2.3 s; the same bits).
PEAK_CHUNK = 64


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
    if well_conditioned(V[None])[0]:
        residues = _residues(lam[None], V[None], B[None], C[None])
        return _modal_response(I[None], lam[None], residues, z[None])[0].reshape(len(z), *I.shape)
    M = z[:, None, None] * np.eye(len(A)) - A
    X = np.linalg.solve(M, np.broadcast_to(B.astype(complex), (len(z), *B.shape)))
    return I + C @ X


def well_conditioned(V: np.ndarray) -> np.ndarray:
    """``np.linalg.cond(V) < COND_MAX`` of each of the stacked matrices ``V``, the same
    decisions for less: the condition number in the Frobenius norm (from an inverse, about
    half the time of the singular values) bounds the 2-norm's from above, so a matrix
    whose Frobenius number is below ``COND_MAX / 2`` (the factor 2 for the round-off of
    both, some ``cond * eps``) passes without its SVD; the SVD decides the others (a
    singular matrix's Frobenius number is infinite)."""
    with np.errstate(all="ignore"):
        good = np.linalg.cond(V, "fro") < COND_MAX / 2
    rest = ~good
    if rest.any():
        good[rest] = np.linalg.cond(V[rest]) < COND_MAX
    return good


def _grid_peaks(sigma: Any, g: int, h: float, n: int) -> np.ndarray:
    r"""The peak over :math:`2\pi \cdot 1\,\mathrm{Hz} \le \omega \le \pi / h` of
    ``sigma(omega)`` for ``g`` loops (the result of shape ``(g, f)``; ``omega`` ``(g, f)``,
    or ``(1, f)`` for a grid all loops share): ``n`` log-spaced frequencies, the peak
    refined on a grid of 41 between the neighbours of the largest."""
    omega = np.logspace(math.log10(2 * math.pi), math.log10(math.pi / h), n)
    coarse = sigma(omega[None, :])
    j = np.argmax(coarse, axis=1)
    lo, hi = omega[np.maximum(j - 1, 0)], omega[np.minimum(j + 1, n - 1)]
    fine = sigma(lo[:, None] + (hi - lo)[:, None] * np.linspace(0.0, 1.0, 41)[None, :])
    return np.maximum(coarse[np.arange(g), j], fine.max(axis=1))


def sensitivity_peak(loop: LinearLoop, n: int = N_FREQUENCIES) -> float:
    r"""Peak over :math:`2\pi \cdot 1\,\mathrm{Hz} \le \omega \le \pi / h` of
    :math:`\bar\sigma(S_i(e^{j\omega h}))` (:func:`input_sensitivity`): the plant's input
    over an input disturbance, the loop broken at the commanded current; log-spaced
    frequencies, the peak refined on a fine grid around the largest.  Meaningful for a
    stable loop.
    """
    def sigma(omega: np.ndarray) -> np.ndarray:
        return np.linalg.svd(input_sensitivity(loop, omega[0]), compute_uv=False)[None, :, 0]

    return float(_grid_peaks(sigma, 1, loop.h, n)[0])


def largest_singular_value(S: np.ndarray, p: int, m: int) -> np.ndarray:
    r"""The largest singular value of each ``p x m`` matrix in ``S`` (flattened in its last
    axis, row by row).  For a 2 x 2 matrix :math:`[[a, b], [c, d]]` in closed form, the
    square root of the largest eigenvalue of the Hermitian :math:`S^H S = [[P, Q], [\bar Q, R]]`:

    .. math::

        \bar\sigma^2 = \frac{P + R}{2} + \sqrt{\left(\frac{P - R}{2}\right)^2 + |Q|^2},
        \quad P = |a|^2 + |c|^2,\; R = |b|^2 + |d|^2,\; Q = \bar a b + \bar c d

    (a sum of non-negative terms: no cancellation, unlike the form in the Frobenius norm and
    the determinant when the two singular values are close); otherwise by the SVD."""
    if (p, m) != (2, 2):
        return np.linalg.svd(S.reshape(*S.shape[:-1], p, m), compute_uv=False)[..., 0]
    a, b, c, d = S[..., 0], S[..., 1], S[..., 2], S[..., 3]
    P = (a * a.conj() + c * c.conj()).real
    R = (b * b.conj() + d * d.conj()).real
    Q = a.conj() * b + c.conj() * d
    return np.sqrt(0.5 * (P + R) + np.hypot(0.5 * (P - R), np.abs(Q)))


def _residues(lam: np.ndarray, V: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """The residues of stacked loops ``A = V diag(lam) V^-1``: ``C V[:, j] (V^-1 B)[j, :]``
    of each mode ``j``, flattened by entry: shape ``(loop, mode, p * m)``."""
    CV, WB = C @ V, np.linalg.solve(V, B)
    g, size = lam.shape
    return (CV[:, :, :, None] * WB[:, None, :, :]).transpose(0, 2, 1, 3).reshape(
        g, size, CV.shape[1] * WB.shape[2])


def modal_reciprocals(z: np.ndarray, lam: np.ndarray) -> np.ndarray:
    r""":math:`1 / (z - \lambda_j)` of stacked loops: ``z`` ``(loop, frequency)``, ``lam``
    ``(loop, mode)``, the result ``(loop, frequency, mode)``.

    ``z`` may be ``(1, frequency)``, one grid for all loops.  Numpy's
    ``1.0 / (z[..., None] - lam[:, None, :])``; in C where the direct backend runs on
    the core (:meth:`fmus.native.core.Core.modal_reciprocals`, numpy's complex division
    written out: the same bits, tested), not under ``CONTOURING_CORE=python``.  The
    divisions are most of a tune's |S| peaks (600 frequencies x some 12 modes x 4,800 loops a
    generation), and numpy's complex divide, a branch per element on the divisor's larger
    part, costs three times the C's."""
    from orchestration.engines.slaves import direct_core

    core = direct_core()
    if core is None:
        return 1.0 / (z[..., None] - lam[:, None, :])
    return core.modal_reciprocals(z, lam)


def _modal_response(I: np.ndarray, lam: np.ndarray, residues: np.ndarray,
                    z: np.ndarray) -> np.ndarray:
    r""":math:`S(z) = I + D + \sum_j R_j / (z - \lambda_j)` of stacked loops at ``z`` of shape
    ``(loop, frequency)`` (``I`` is ``I + D``, ``(loop, p, m)``): ``(loop, frequency, p * m)``."""
    g, p, m = I.shape
    return I.reshape(g, 1, p * m) + modal_reciprocals(z, lam) @ residues


def _stacked_peaks(lam: np.ndarray, V: np.ndarray, B: np.ndarray, C: np.ndarray,
                   I: np.ndarray, h: float, n: int) -> np.ndarray:
    """The |S| peaks of stacked loops from their eigen-decompositions ``A = V diag(lam) V^-1``
    (:func:`sensitivity_peak`'s grids: log-spaced, then a fine grid about the largest)."""
    residues = _residues(lam, V, B, C)
    p, m = I.shape[1:]

    def sigma(omega: np.ndarray) -> np.ndarray:  # (loop, frequency): largest singular value
        return largest_singular_value(_modal_response(I, lam, residues, np.exp(1j * omega * h)),
                                      p, m)

    return _grid_peaks(sigma, len(lam), h, n)


def stacked_modes(loops: Sequence[LinearLoop]) -> tuple[np.ndarray, np.ndarray]:
    """``np.linalg.eig`` of the stacked :math:`A` of ``loops`` (of one size), from each
    loop's :attr:`~orchestration.tuning.linearize.LinearLoop.modes` (decomposed once, where
    the linearization took the spectral radius): the same arrays, as numpy makes them.
    Numpy decomposes each matrix alone into complex arrays, then returns their real views
    when every eigenvalue of the stack is real; views, whose strides decide whether a later
    product goes through BLAS, hence its bits."""
    lam = np.stack([L.modes[0] for L in loops])
    V = np.stack([L.modes[1] for L in loops])
    if np.all(lam.imag == 0.0):  # numpy's rule for a real stack (each loop's A is real)
        return lam.real, V.real
    return lam, V


def sensitivity_peaks(loops: Sequence[LinearLoop], n: int = N_FREQUENCIES) -> list[float]:
    """:func:`sensitivity_peak` of each loop, computed for all of them at once.

    The loops whose reduced :math:`A` (:attr:`LinearLoop.reduced`) have the same size and the
    same sample period are stacked: each loop's eigen-decomposition (:func:`stacked_modes`),
    one batched frequency response on the log grid and one on each loop's fine grid about
    its largest value.
    A loop whose eigenvectors are ill conditioned is taken by :func:`sensitivity_peak`
    (a solve per frequency); the two agree to round-off (tested).
    """
    out = [math.nan] * len(loops)
    groups: dict[tuple[int, float], list[int]] = {}
    reduced = [L.reduced for L in loops]
    for i, r in enumerate(reduced):
        groups.setdefault((len(r.A), loops[i].h), []).append(i)
    for (size, h), members in groups.items():
        if size == 0:
            for i in members:
                out[i] = sensitivity_peak(loops[i], n)
            continue
        B = np.stack([reduced[i].B for i in members])
        C = np.stack([reduced[i].C for i in members])
        I = np.eye(loops[members[0]].D.shape[0]) + np.stack([loops[i].D for i in members])
        lam, V = stacked_modes([reduced[i] for i in members])
        good = well_conditioned(V)
        for i in np.asarray(members)[~good]:
            out[i] = sensitivity_peak(loops[i], n)
        if not good.any():
            continue
        lam, V, B, C, I = lam[good], V[good], B[good], C[good], I[good]
        # PEAK_CHUNK loops at a time: each loop's peak is its own, the temporaries bounded
        peaks = np.concatenate([_stacked_peaks(lam[a:a + PEAK_CHUNK], V[a:a + PEAK_CHUNK],
                                               B[a:a + PEAK_CHUNK], C[a:a + PEAK_CHUNK],
                                               I[a:a + PEAK_CHUNK], h, n)
                                for a in range(0, len(lam), PEAK_CHUNK)])
        for i, peak in zip(np.asarray(members)[good], peaks, strict=True):
            out[i] = float(peak)
    return out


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
    return current_noises([runs], h)[0]


def current_noises(candidates: Sequence[Sequence[Mapping[str, np.ndarray]]], h: float
                   ) -> list[float]:
    """:func:`current_noise` of each candidate's runs, the periodograms of all at once."""
    series = [[run[a] for run in runs for a in AXES] for runs in candidates]
    powers = iter(high_frequency_powers([s for each in series for s in each], h))
    out = []
    for each in series:
        mine = [next(powers) for _ in each]
        out.append(math.sqrt(float(np.mean(mine))) if mine else math.nan)
    return out


def margin(value: float, bound: float) -> float:
    """How far past its bound a value is, relative (> 0: violated; NaN counts as violated)."""
    if not math.isfinite(value):
        return math.inf
    return value / bound - 1.0


def active(value: float, bound: float) -> bool:
    """Within :data:`ACTIVE` of the bound (either side)."""
    return math.isfinite(value) and abs(value / bound - 1.0) <= ACTIVE
