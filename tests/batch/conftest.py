"""What the batch tests share: a batch run checked against the same run on the direct backend."""

from __future__ import annotations

import numpy as np
import pytest


def _equals_direct(got, want) -> None:
    """``got`` (a :class:`BatchOutcome`) equals ``want`` (the direct run's Results): every
    column and metric to 1e-12 of its scale (the true contour error and its metrics to 1e-12
    of the stage's position: numpy's hypot may round differently from the C library's)."""
    assert got.complete and want.complete
    a, b = want.df, got.results.df
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == got.steps
    position = np.abs(a[["q_true.x", "q_true.y"]].to_numpy()).max()
    for col in a.columns:
        scale = position if col == "e_contour" else np.abs(a[col].to_numpy()).max()
        np.testing.assert_allclose(b[col], a[col], rtol=0, atol=1e-12 * scale, err_msg=col)
    for key, value in want.metrics.items():
        scale = position * 1e6 if "e_contour" in key else abs(value)
        if np.isnan(value):
            assert np.isnan(got.metrics[key]), key
        else:
            assert abs(got.metrics[key] - value) <= 1e-12 * scale, key


@pytest.fixture
def equals_direct():
    """The check :func:`_equals_direct`, for a test to call on each run."""
    return _equals_direct
