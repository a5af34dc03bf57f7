"""libcosim, fmpy's container FMU and fmpy's simulate_ssp against the project's master.

All three are Jacobi engines (every slave steps from the previous step's outputs), so
each is compared with the master in mode ``"jacobi"`` over the same FMUs:

- the container FMU agrees bit for bit (it steps at ``t_k = k h`` with the fixed ``h``);
- libcosim agrees to round-off (measured ~1e-13 A in the currents): its time is integer
  nanoseconds and it passes ``h_k = t_{k+1} - t_k`` computed in double, which differs
  from 1e-4 by an ulp at some steps; the master fed libcosim's ``(t_k, h_k)`` agrees with
  it bit for bit, which pins the difference on the time representation.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from orchestration.engines.container import export_container, run_container
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.engines.libcosim import simulate_libcosim
from orchestration.engines.master import simulate
from orchestration.interop.ssp_read import read_ssp
from orchestration.interop.ssp_run import run_ssp, simulate_ssp_parameters

pytestmark = pytest.mark.integration

libcosim = pytest.importorskip("libcosimpy", reason="libcosimpy not installed (extra 'libcosim')")


def max_rel_difference(a, b):
    """Largest difference of two result frames, per column relative to the column's scale."""
    assert list(a.columns) == list(b.columns)
    worst = 0.0
    for col in a.columns:
        scale = max(float(np.abs(a[col]).max()), 1e-300)
        worst = max(worst, float(np.abs(a[col] - b[col]).max()) / scale)
    return worst


@pytest.fixture(scope="module")
def jacobi_runs():
    return {}


def master_jacobi(ssp_file, cache):
    if ssp_file not in cache:
        cache[ssp_file] = run_ssp(ssp_file, engine="master", order="jacobi")
    return cache[ssp_file]


def test_libcosim_agrees_with_master_to_round_off(ssp_file, jacobi_runs):
    lc = run_ssp(ssp_file, engine="libcosim")
    ref = master_jacobi(ssp_file, jacobi_runs)
    assert lc.complete, lc.error
    assert lc.attrs["engine"] == "libcosim" and lc.attrs["execution_mode"] == "jacobi"
    assert set(lc.attrs) == set(ref.attrs)
    assert len(lc.df) == len(ref.df) == 500
    assert max_rel_difference(lc.df, ref.df) < 1e-9


class NanosecondTime:
    """A slave fed libcosim's time: ``t_k = k 100000 ns`` and ``h_k = t_{k+1} - t_k`` in double."""

    def __init__(self, inner):
        self.inner = inner

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def do_step(self, t, h):
        k = round(t / h)
        t0, t1 = k * 100_000 / 1e9, (k + 1) * 100_000 / 1e9
        self.inner.do_step(t0, t1 - t0)


def test_libcosim_difference_is_its_time_representation(ssp_file):
    contents = read_ssp(ssp_file)
    system, fmus, experiment = contents.system, contents.fmus, contents.times
    with tempfile.TemporaryDirectory() as tmp:
        for comp in system.components:
            (Path(tmp) / f"{comp.kind}.fmu").symlink_to(fmus[comp.name])
        factory = fmu_factory(tmp)
        mine = simulate(system, {}, n_steps=experiment.n_steps, step_size=1e-4,
                        mode="jacobi", slave_factory=lambda n, k: NanosecondTime(factory(n, k)))
    theirs = simulate_libcosim(ssp_file, system, fmus, experiment)
    assert mine.columns == theirs.columns
    np.testing.assert_array_equal(mine.values, theirs.values)


def test_container_fmu_matches_master_bit_for_bit(container_file, ssp_file, jacobi_runs):
    box = run_container(container_file)
    ref = master_jacobi(ssp_file, jacobi_runs)
    assert box.complete, box.error
    assert box.attrs["execution_mode"] == "jacobi"
    assert list(box.df.columns) == list(ref.df.columns)
    np.testing.assert_array_equal(box.df.to_numpy(), ref.df.to_numpy())


def test_container_fmu_is_valid(container_file):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(container_file)) == []


def test_fmpy_simulate_ssp_runs_with_its_limitations(ssp_file, jacobi_runs):
    """fmpy's simulate_ssp: no ParameterBindings (passed by hand), inputs start at 0.0."""
    from fmpy.ssp.simulation import simulate_ssp

    contents = read_ssp(ssp_file)
    out = simulate_ssp(str(ssp_file), stop_time=contents.times.stop_time,
                       step_size=contents.times.step_size,
                       parameter_set=simulate_ssp_parameters(contents))
    ref = master_jacobi(ssp_file, jacobi_runs).df
    assert len(out) == len(ref)
    # its row j holds the values after step j: the plant's state at t_{j+1}
    q = out["Plant.q_true.x"][:-1]
    # measured 1.3e-10 m with, 2.1e-8 m without the contour controller (a 150 um circle):
    # its first step sees every input at 0.0 instead of the initial outputs
    assert np.abs(q - ref["q_true.x"].to_numpy()[1:]).max() < 1e-7


def test_fmi3_container_is_valid_and_the_fmi2_one_bit_for_bit(circle_csv, contour, container_file, tmp_path):
    """The FMI 3.0 container over the FMI 3.0 FMUs: same system, same bits."""
    box3 = export_container(circle_csv, tmp_path / "loop3.fmu", contour=contour, fmi_version=3)
    assert validate_fmu(str(box3)) == []
    md = read_model_description(str(box3))
    assert md.fmiVersion == "3.0"
    assert {v.type for v in md.modelVariables if v.causality == "output"} == {"Float64"}
    three, two = run_container(box3), run_container(container_file)
    assert three.complete, three.error
    assert three.attrs["parameters"] == two.attrs["parameters"]
    np.testing.assert_array_equal(three.df.to_numpy(), two.df.to_numpy())
