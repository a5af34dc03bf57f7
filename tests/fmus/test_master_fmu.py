"""The master with the FMU backend reproduces the direct backend on a closed loop."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from orchestration.engines.fmu_slave import fmu_factory
from orchestration.engines.master import simulate
from orchestration.system import paper_system

pytestmark = pytest.mark.integration
H = 1e-4
N = 2000


def circle(radius: float = 1e-3, freq: float = 2.0) -> dict[str, np.ndarray]:
    """An analytic circle from (R, 0) with the paper's look-ahead (v one sample, a two ahead)."""
    t = np.arange(N + 2) * H
    w = 2 * math.pi * freq
    q = radius * np.stack([np.cos(w * t), np.sin(w * t)])
    v = radius * w * np.stack([-np.sin(w * t), np.cos(w * t)])
    a = -w * w * q
    return {"q_ref.x": q[0, :N], "q_ref.y": q[1, :N], "v_ref.x": v[0, 1:N + 1], "v_ref.y": v[1, 1:N + 1],
            "a_ref.x": a[0, 2:N + 2], "a_ref.y": a[1, 2:N + 2]}


@pytest.mark.parametrize("mode", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("contour", [True, False])
def test_fmu_backend_reproduces_direct(fmu_dir: Path, mode: str, contour: bool) -> None:
    system = paper_system(contour).with_parameters({"Plant.q0.x": 1e-3})
    reference = circle()
    direct = simulate(system, reference, mode=mode)
    factory = fmu_factory(fmu_dir)
    fmu = simulate(system, reference, mode=mode, slave_factory=factory)
    assert direct.complete and fmu.complete, fmu.error
    assert set(fmu.guids) == {"Contour", "Controller", "Plant"} and not direct.guids
    assert fmu.columns == direct.columns
    assert fmu.values.shape == (N, len(direct.columns))
    e_n = direct.values[:, direct.columns.index("e_n")]
    assert 0 < np.abs(e_n[N // 2:]).max() < 50e-6  # a real, working loop
    np.testing.assert_allclose(fmu.values, direct.values, rtol=1e-12, atol=1e-18)
    factory.cleanup()


def test_fmu_error_stops_the_run_and_keeps_the_results(fmu_dir: Path) -> None:
    reference = circle()
    reference["q_ref.x"] = reference["q_ref.x"].copy()
    reference["q_ref.x"][500] = math.nan
    result = simulate(paper_system(), reference, slave_factory=fmu_factory(fmu_dir))
    assert not result.complete
    assert "Contour (SlidingModeContour) at t = 0.050000 s" in result.error
    assert "input 'q_ref.x' is nan" in result.error
    assert len(result.values) == 500
