"""The tuning's |S| peaks on the core (``fmus/native/core/modal.c``): the reciprocals
1 / (z - lambda) of the modal frequency response are numpy's to the bit, and the pieces of
:func:`orchestration.tuning.constraints.sensitivity_peaks` that reuse a computation (the
eigen-decomposition of the spectral radius, the conditioning test) decide as before."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fmus.native.core import CORE_ENV, compiler, load
from orchestration.tuning import constraints as limits
from orchestration.tuning.linearize import LinearLoop, _reduce_all, linearize

pytestmark = pytest.mark.skipif(compiler() is None,
                                reason="no C compiler found: the native core cannot be built")


def _bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a).view(np.uint64)


def _same(got: np.ndarray, want: np.ndarray) -> bool:
    """Equal to the bit, or NaN where numpy gives NaN (its payload aside)."""
    g, w = np.ascontiguousarray(got).view(float), np.ascontiguousarray(want).view(float)
    return bool(np.all((_bits(got) == _bits(want)) | (np.isnan(g) & np.isnan(w))))


def test_reciprocals_of_hand_values():
    """1 / 2 = 0.5; 1 / 2i = -0.5i; 1 / (1 + i) = (1 - i) / 2 (numpy's |re| >= |im| branch);
    1 / (1 + 2i) = (1 - 2i) / 5 (the other branch); 1 / 0 gives numpy's (inf, nan); the
    sign of a zero part kept (1 / -2 = -0.5 - 0i, as numpy makes it)."""
    core = load()
    z = np.array([[2.0, 2j, 1 + 1j, 1 + 2j, 0j, -2.0 + 0j]])
    lam = np.zeros((1, 1), complex)
    got = core.modal_reciprocals(z, lam)[0, :, 0]
    np.testing.assert_allclose(got[:4], [0.5, -0.5j, (1 - 1j) / 2, (1 - 2j) / 5], rtol=1e-15)
    assert math.isinf(got[4].real) and math.isnan(got[4].imag)
    with np.errstate(all="ignore"):
        assert _same(got, 1.0 / (z[..., None] - lam[:, None, :])[0, :, 0])


def test_reciprocals_equal_numpy_to_the_bit_on_every_scale():
    """Random stacks over 16 decades of each part, exact cancellations (z = lambda, a part
    zero, a zero's sign), per-loop and shared grids."""
    core, rng = load(), np.random.default_rng(11)
    for trial in range(120):
        g, f, n = (int(v) for v in rng.integers(1, [6, 40, 16]))
        scale = 10.0 ** rng.uniform(-8, 8, size=3)
        z = np.exp(1j * rng.uniform(0, math.pi, (g, f))) * scale[0]
        lam = rng.normal(size=(g, n)) * scale[1] + 1j * rng.normal(size=(g, n)) * scale[2]
        if trial % 4 == 0 and n > 2:
            lam[0, 0] = z[0, 0]
            lam.real[:, -1] = 0.0
            lam.imag[:, 1] = -0.0
        for grid in (z, z[:1]):
            with np.errstate(all="ignore"):
                want = 1.0 / (grid[..., None] - lam[:, None, :])
            assert _same(core.modal_reciprocals(grid, lam), want), (trial, grid.shape)


def test_reciprocals_refuse_a_grid_of_another_stack():
    with pytest.raises(ValueError, match=r"z must have shape \(3, f\) or \(1, f\)"):
        load().modal_reciprocals(np.ones((2, 5), complex), np.ones((3, 4), complex))


def test_the_peaks_on_the_core_equal_numpys_to_the_bit(monkeypatch):
    """sensitivity_peaks with the C reciprocals (the default) and with numpy's
    (CONTOURING_CORE=python): the same floats."""
    configs = [({"Contour.k1": k, "Contour.C22": C}, theta)
               for k in (10.0, 40.0) for C in (300.0, 2000.0) for theta in (0.0, 0.9)]
    peaks = {}
    for choice in ("auto", "python"):
        monkeypatch.setenv(CORE_ENV, choice)
        peaks[choice] = [repr(v) for v in limits.sensitivity_peaks(linearize(configs))]
    assert peaks["auto"] == peaks["python"]


def _loops(n: int = 6) -> list[LinearLoop]:
    return linearize([({"Contour.k1": 5.0 * (k + 1), "Contour.C22": 400.0 * (k + 1)}, 0.3 * k)
                      for k in range(n)])


def test_the_spectral_radius_is_the_eigenvalues_one():
    """The radius from the decomposition the |S| peaks reuse equals numpy's eigvals' (LAPACK's
    geev computes the same eigenvalues with or without the vectors)."""
    loops = _loops()
    _reduce_all(loops)
    for L in loops:
        assert L.spectral_radius == float(np.max(np.abs(np.linalg.eigvals(L.reduced.A))))


@pytest.mark.parametrize("complex_poles", [True, False])
def test_stacked_modes_are_numpys_eig_of_the_stack(complex_poles):
    """The same values, dtype and strides as np.linalg.eig of the stacked matrices: real
    views of complex arrays when every eigenvalue of the stack is real."""
    rng = np.random.default_rng(5)
    if complex_poles:
        As = [rng.normal(size=(5, 5)) for _ in range(4)]
    else:  # symmetric: real eigenvalues
        As = [(lambda a: a + a.T)(rng.normal(size=(5, 5))) for _ in range(4)]
    loops = [LinearLoop(A=A, B=np.ones((5, 2)), C=np.ones((2, 5)), D=np.zeros((2, 2)), h=1e-4,
                        labels=tuple("abcde")) for A in As]
    lam, V = limits.stacked_modes(loops)
    want_lam, want_V = np.linalg.eig(np.stack(As))
    for got, want in ((lam, want_lam), (V, want_V)):
        assert got.dtype == want.dtype and got.strides == want.strides
        assert _same(got, want)
    assert np.iscomplexobj(lam) == complex_poles


def test_well_conditioned_decides_as_the_svd_condition_number():
    """Eigenvector matrices from well conditioned to singular: the Frobenius shortcut gives
    numpy's cond(V) < 1e8 for each (near the bound the SVD decides)."""
    rng = np.random.default_rng(2)
    V = rng.normal(size=(40, 6, 6)) + 1j * rng.normal(size=(40, 6, 6))
    W = rng.normal(size=(40, 6))
    for k, eps in enumerate(10.0 ** -np.arange(0, 20, 0.5)):  # a column nearly another's
        V[k, :, 1] = V[k, :, 0] + eps * W[k]
    V[-1, :, 3] = 0.0  # singular
    np.testing.assert_array_equal(limits.well_conditioned(V), np.linalg.cond(V) < limits.COND_MAX)
    assert limits.well_conditioned(V).any() and not limits.well_conditioned(V).all()


def test_step_many_repeats_a_parameter_row():
    """repeat = 3: runs 0-2 read row 0, runs 3-5 row 1 (the linearization's perturbed copies
    of one configuration); the same outputs as the rows given one per run."""
    block = load()["AccelerationDOB"]
    p = np.stack([np.frombuffer(block.parameters()), np.frombuffer(block.parameters())])
    p[1, 0] *= 2.0
    x0, _ = block.init(np.ascontiguousarray(p[0]))
    x = np.tile(np.frombuffer(x0), (6, 1))
    u = np.linspace(0.1, 0.6, 6 * block.nu).reshape(6, block.nu)
    y, y_rows = np.empty((6, block.ny)), np.empty((6, block.ny))
    x_rows = x.copy()
    block.step_many(6, p, x, u, y, 0.0, 1e-4, repeat=3)
    block.step_many(6, np.ascontiguousarray(np.repeat(p, 3, axis=0)), x_rows, u, y_rows, 0.0, 1e-4)
    assert _same(y, y_rows) and _same(x, x_rows)
    with pytest.raises(ValueError, match="repeat must be a positive divisor of n = 6, got 4"):
        block.step_many(6, p, x, u, y, 0.0, 1e-4, repeat=4)
