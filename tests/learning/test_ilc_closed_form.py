"""The ILC update on a first-order plant: the error after k trials in closed form.

Plant (per axis, the loop's map from the shaped reference to the position): the
first-order lag y(n) = a y(n-1) + (1-a) x(n), P(e^{jw}) = (1-a) / (1 - a e^{-jw}).  A trial
plays x = r + u_k, e_k = y_k - r.  With Q the 2nd-order Butterworth run forward and
backward, |Q| = 1 / (1 + (tan(w/2) / tan(w_c/2))^4) (the bilinear transform's Butterworth
magnitude, squared), and u_{k+1} = Q (u_k - gamma e_k), a sinusoidal r gives, for the
phasors in the middle of a long trial (away from the ends' transients),

    e_{k+1} = rho e_k + (1 - Q)(P - 1) r,   rho = Q (1 - gamma P),   e_0 = (P - 1) r,

so e_k = rho^k e_0 + (1 - rho^k) / (1 - rho) (1 - Q)(P - 1) r.  The increment form
u_{k+1} = u_k - Q gamma e_k gives e_{k+1} = (1 - gamma Q P) e_k.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.signal import lfilter

from orchestration.learning.ilc import LearningDesign, update
from orchestration.tuning.linearize import line_table
from trajectory.table import ReferenceTable

H = 1e-4
N = 20000
A = 0.95
F = 200.0  # Hz
W = 2 * math.pi * F * H  # rad/sample
MIDDLE = slice(5000, 15000)


def _table(theta: float = 0.0) -> ReferenceTable:
    return line_table(theta, N, 0.015, H)


def _phasor(x: np.ndarray) -> complex:
    """The complex amplitude of x = Re(X e^{j w n}) over the middle (least squares)."""
    n = np.arange(N)[MIDDLE]
    basis = np.column_stack([np.cos(W * n), -np.sin(W * n)])
    (re, im), *_ = np.linalg.lstsq(basis, x[MIDDLE], rcond=None)
    return complex(re, im)


def _plant(x: np.ndarray) -> np.ndarray:
    return lfilter([1 - A], [1, -A], x, axis=0)


P = (1 - A) / (1 - A * np.exp(-1j * W))
QW = 1 / (1 + (math.tan(W / 2) / math.tan(math.pi * 300.0 * H)) ** 4)


@pytest.mark.parametrize("filter_u", [True, False])
def test_error_after_k_trials_is_the_closed_form(filter_u: bool) -> None:
    gamma = 0.7
    design = LearningDesign(gamma=gamma, q_cutoff=300.0, q_order=2, filter_u=filter_u,
                            gamma_first=None)
    table = _table()
    r = 1e-6 * np.cos(W * np.arange(N))
    ref = np.column_stack([r, 0.5 * r])
    u = np.zeros((N, 2))
    e0 = (P - 1) * 1e-6
    if filter_u:
        rho = QW * (1 - gamma * P)
        const = (1 - QW) * (P - 1) * 1e-6
    else:
        rho, const = 1 - gamma * QW * P, 0.0
    assert abs(rho) < 1
    for k in range(6):
        e = _plant(ref + u) - ref
        expected = rho ** k * e0 + (1 - rho ** k) / (1 - rho) * const
        assert _phasor(e[:, 0]) == pytest.approx(expected, rel=1e-4, abs=1e-13)
        assert _phasor(e[:, 1]) == pytest.approx(0.5 * expected, rel=1e-4, abs=1e-13)
        u = update(u, e, design, table)


def test_cross_coupled_learns_normal_and_tangential_with_their_gains() -> None:
    """On a line at 30 deg (a constant frame, Eq. 15) the normal and tangential errors
    evolve apart, each with its own rho = Q (1 - gamma_{n,t} P)."""
    theta = math.radians(30)
    gn, gt = 0.9, 0.3
    design = LearningDesign(block="CrossCoupledILC", gamma_n=gn, gamma_t=gt, q_cutoff=300.0,
                            q_order=2, filter_u=False, gamma_first=None)
    table = _table(theta)
    r = 1e-6 * np.cos(W * np.arange(N))
    nx, ny = math.sin(theta), -math.cos(theta)  # the normal right of travel
    tx, ty = math.cos(theta), math.sin(theta)
    ref = np.column_stack([r * (nx + tx), r * (ny + ty)])  # unit phasor on each of n and t
    u = np.zeros((N, 2))
    for k in range(4):
        e = _plant(ref + u) - ref
        e_n, e_t = e[:, 0] * nx + e[:, 1] * ny, e[:, 0] * tx + e[:, 1] * ty
        for got, g in ((e_n, gn), (e_t, gt)):
            assert _phasor(got) == pytest.approx((1 - g * QW * P) ** k * (P - 1) * 1e-6,
                                                 rel=1e-4, abs=1e-13)
        u = update(u, e, design, table)


def test_the_first_update_takes_its_own_gain() -> None:
    """gamma_first on the first update only: e_1 = rho_1 e_0 + c with rho_1 = Q (1 - g_1 P),
    then e_{k+1} = rho e_k + c with rho = Q (1 - gamma P) (the recurrence of the module's
    docstring, each update with its gain)."""
    gamma, first = 0.5, 1.0
    design = LearningDesign(gamma=gamma, gamma_first=first, q_cutoff=300.0, q_order=2)
    table = _table()
    r = 1e-6 * np.cos(W * np.arange(N))
    ref = np.column_stack([r, 0.5 * r])
    u = np.zeros((N, 2))
    const = (1 - QW) * (P - 1) * 1e-6
    expected = (P - 1) * 1e-6
    for k in range(4):
        e = _plant(ref + u) - ref
        assert _phasor(e[:, 0]) == pytest.approx(expected, rel=1e-4, abs=1e-13)
        expected = QW * (1 - (first if k == 0 else gamma) * P) * expected + const
        u = update(u, e, design, table, k)
