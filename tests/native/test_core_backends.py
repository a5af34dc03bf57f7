"""The backends on the compiled core: batch on C == direct on C == direct on Python, bit for
bit; the linearization on the declared layout equals the numpy one; no compiler, one line.

Short runs (the first 0.04 s of each paper experiment, every contour block on the circle):
every recorded signal of every step compared by its bits.  The linearization is compared
where its realization does not matter: D, the Markov parameters C A^k B (the same for any
realization of one transfer), the spectral radius and the |S| peak.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmus.native.core import CORE_ENV, compiler
from orchestration.engines.batch import BatchRun, run_batch
from orchestration.experiments import CONTROLLERS, DEFAULT_READING, EXPERIMENTS, Controller, reading
from orchestration.run import run
from trajectory.table import ReferenceTable

pytestmark = pytest.mark.skipif(compiler() is None,
                                reason="no C compiler found: the native core cannot be built")

STEPS = 400  # 0.04 s: the frame set, the observer started, the contour current working
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def tables():
    out = {}
    for exp in EXPERIMENTS:
        table = exp.reference()
        out[exp.name] = ReferenceTable(table.data.iloc[:STEPS].reset_index(drop=True),
                                       table.metadata)
    return out


def bits(results) -> np.ndarray:
    return results.df.select_dtypes("number").to_numpy().view(np.uint64)


def three_ways(monkeypatch, table, runs, look):
    """The numeric columns of each run: direct on Python, direct on C, batch on C."""
    monkeypatch.setenv(CORE_ENV, "python")
    python = [run(table, backend="direct", **look, **r) for r in runs]
    monkeypatch.setenv(CORE_ENV, "native")
    native = [run(table, backend="direct", **look, **r) for r in runs]
    batch = run_batch(table, [BatchRun(**{k: v for k, v in r.items() if k != "order"})
                              for r in runs], keep=range(len(runs)), **look)
    return python, native, [o.results for o in batch]


def assert_same(python, native, batch) -> None:
    for p, n, b in zip(python, native, batch, strict=True):
        assert list(p.df.columns) == list(n.df.columns) == list(b.df.columns)
        assert len(p.df) == STEPS
        assert np.array_equal(bits(p), bits(n)), "direct: C != Python"
        assert np.array_equal(bits(n), bits(b)), "batch on C != direct on C"


def test_the_paper_experiments_batch_and_direct_on_the_core_equal_python(monkeypatch, tables):
    r = reading(DEFAULT_READING)
    look = {"v_ahead": r.v_ahead, "a_ahead": r.a_ahead}
    for name, table in tables.items():
        runs = [{**Controller(c).loop(None), "parameters": r.run_parameters()}
                for c in CONTROLLERS]
        python, native, batch = three_ways(monkeypatch, table, runs, look)
        # the contour current moved the stage: a loop, not zeros compared with zeros
        assert np.abs(python[1].df["i_c.x"]).max() > 0, name
        assert_same(python, native, batch)


def test_every_contour_block_batch_and_direct_on_the_core_equal_python(monkeypatch, tables):
    blocks = ["CrossCoupledContour", "VariableGainCrossCoupled", "TaskFrameContour",
              "PolarContour"]
    runs = [Controller("acceleration+contour").loop(b) for b in blocks]
    # one batch mixes the four blocks in the contour role: one kernel per plan
    assert_same(*three_ways(monkeypatch, tables["circle"], runs, {}))


def test_jacobi_on_the_core_equals_python(monkeypatch, tables):
    runs = [{**Controller("acceleration+contour").loop(None), "order": "jacobi"}]
    python, native, _ = three_ways(monkeypatch, tables["freeform"], runs, {})
    look = {"order": "jacobi"}
    batch = run_batch(tables["freeform"], [BatchRun(contour=True)], keep=[0], **look)
    assert_same(python, native, [batch[0].results])


def test_a_run_refused_mid_way_stops_at_the_same_step_on_the_core(tables):
    from fmus.native.core import load
    from orchestration.engines.master import simulate
    from orchestration.engines.slaves import DirectSlave, NativeSlave
    from orchestration.system import REFERENCE_SIGNALS, build_system

    table = tables["circle"]
    signals = {s: table.data[s].to_numpy().copy() for s in REFERENCE_SIGNALS}
    signals["q_ref.x"][200] = np.nan  # the contour block refuses step 200 (t = 0.02 s)
    system = build_system(table, True, {})
    python = simulate(system, signals, slave_factory=DirectSlave)
    native = simulate(system, signals, slave_factory=lambda n, k: NativeSlave(n, k, load()[k]))
    assert len(python.values) == len(native.values) == 200
    assert np.array_equal(python.values.view(np.uint64), native.values.view(np.uint64))
    # the C names the input (docs/design.md: it refuses every NaN input by name)
    assert python.error.startswith("Contour (SlidingModeContour) at t = 0.020000 s: ")
    assert native.error == "Contour (SlidingModeContour) at t = 0.020000 s: input 'q_ref.x' is NaN"


def test_a_batch_run_refused_on_the_core_stops_alone(tables):
    from fmus.native.core import load
    from orchestration.engines.batch_native import NativeBatch
    from orchestration.system import REFERENCE_SIGNALS, build_system

    table = tables["circle"]
    system = build_system(table, True, {})
    batch = NativeBatch(load(), [system, system], "gauss-seidel", 1e-4)
    rows = table.data[list(REFERENCE_SIGNALS)].to_numpy(float)
    ref = np.stack([rows, rows], axis=2)  # (step, signal, reference): one per run
    ref[7, 0, 0] = np.nan  # run 0's q_ref.x at step 7
    need = [batch.row["Plant.q.x"], batch.row["Contour.e_n"]]
    batch.start(ref, np.array([0, 1]), 10, need, np.array([1]), np.zeros((1, 11, batch.zero)))
    before, after, c = batch.advance(0)
    assert c == 10 and before.shape == after.shape == (10, 2, 2)
    # a step's "before" is the last one's "after" (run 1; run 0's rows stop at its refusal)
    assert np.array_equal(before[1:, :, 1], after[:-1, :, 1])
    fail, stopped = batch.failed(), batch.failures()
    assert stopped == [(0, 7, "Contour (SlidingModeContour) at t = 0.000700 s: "
                              "input 'q_ref.x' is NaN")]
    assert fail.tolist() == [7, -1]  # run 1 went on
    assert batch.parts[0].kernel.fail_step.tolist() == [7, -1]
    assert np.all(batch.rec_all[0, 1:, batch.row["Plant.q_true.x"]] != 0.0)  # its record kept
    # one step at a time: the same rows, the stopped run at its step
    again = NativeBatch(load(), [system, system], "gauss-seidel", 1e-4)
    again.start(ref, np.array([0, 1]), 10, need, np.array([1]), np.zeros((1, 11, again.zero)))
    again.chunk = 4  # three calls of the kernel: steps 0-3, 4-7, 8-9
    for k in range(10):
        assert again.step(k) == ([(0, stopped[0][2])] if k == 7 else [])
        assert np.array_equal(again.S[need][:, 1], after[k, :, 1])  # run 1, after step k


def test_a_run_is_not_stepped_past_its_own_end(tables):
    """ends (a batch's references padded to the longest): run 0 ends after 4 steps, run 1
    goes on to 10; run 1's rows are those of a batch without ends, and so are run 0's first
    4 steps; run 0's record is not written after its end, which is no failure."""
    from fmus.native.core import load
    from orchestration.engines.batch_native import NativeBatch
    from orchestration.system import REFERENCE_SIGNALS, build_system

    table = tables["circle"]
    system = build_system(table, True, {})
    rows = table.data[list(REFERENCE_SIGNALS)].to_numpy(float)
    ref = np.stack([rows, rows], axis=2)
    out = []
    for ends in (None, np.array([4, 10])):
        batch = NativeBatch(load(), [system, system], "gauss-seidel", 1e-4)
        need = [batch.row["Plant.q_true.x"], batch.row["Contour.e_n"]]
        batch.start(ref, np.array([0, 1]), 10, need, np.array([0]),
                    np.zeros((1, 11, batch.zero)), ends)
        _, after, steps = batch.advance(0)
        assert steps == 10
        out.append((after.copy(), batch.rec_all.copy()))
    (full, rec_full), (ended, rec_ended) = out
    assert np.array_equal(full[:, :, 1], ended[:, :, 1])  # run 1: every step, the same bits
    assert np.array_equal(full[:4, :, 0], ended[:4, :, 0])  # run 0: its 4 steps
    assert np.array_equal(rec_full[0, :5], rec_ended[0, :5])  # its record up to its end
    assert not rec_ended[0, 5:].any()  # and nothing written after it
    assert batch.failed().tolist() == [-1, -1]  # an end is not a failure


def markov(loop, n: int = 12) -> np.ndarray:
    """C A^k B, k = 0 .. n - 1, of the reduced loop (any realization of its transfer)."""
    L = loop.reduced
    out, AkB = [], L.B
    for _ in range(n):
        out.append(L.C @ AkB)
        AkB = L.A @ AkB
    return np.stack(out)


@pytest.mark.parametrize("gains", [None, "SlidingModeContour.toml"])
def test_the_linearization_on_the_layout_equals_the_numpy_one(monkeypatch, gains):
    from orchestration.tuning.constraints import sensitivity_peaks
    from orchestration.tuning.gains import SHIPPED_DIR, read
    from orchestration.tuning.linearize import linearize

    base = {} if gains is None else dict(read(SHIPPED_DIR / gains).gains)
    configurations = [(base, 0.0), (base, 0.7)]  # Table 1's loop or a tuned one, two lines
    monkeypatch.setenv(CORE_ENV, "python")
    numpy_loops = linearize(configurations)
    monkeypatch.setenv(CORE_ENV, "native")
    core_loops = linearize(configurations)
    assert any(label.startswith("Plant.q_meas") for label in core_loops[0].labels)
    for a, b in zip(numpy_loops, core_loops, strict=True):
        np.testing.assert_allclose(b.D, a.D, rtol=0, atol=1e-12)
        ma, mb = markov(a), markov(b)
        np.testing.assert_allclose(mb, ma, rtol=1e-9, atol=1e-12 * np.abs(ma).max())
        assert abs(a.spectral_radius - b.spectral_radius) < 1e-12
        pa, pb = sensitivity_peaks([a, b])
        assert abs(pa - pb) < 1e-9 * pa
        assert pa > 1.0  # a peak, not a flat 1 compared with itself


def test_no_compiler_one_line_and_the_python_blocks(tmp_path):
    env = {**os.environ, "CC": "/nonexistent", "PATH": str(tmp_path),
           "CONTOURING_NATIVE_DIR": str(tmp_path / "native")}
    env.pop(CORE_ENV, None)
    code = ("from orchestration.engines.master import direct_factory\n"
            "print(type(direct_factory('Plant', 'XYStage')).__name__)\n"
            "print(type(direct_factory('Controller', 'AccelerationDOB')).__name__)\n")
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          check=True, cwd=tmp_path)
    assert done.stdout.split() == ["DirectSlave", "DirectSlave"]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "no C compiler found" in lines[0] and "Python blocks" in lines[0]
    forced = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            env={**env, CORE_ENV: "native"}, cwd=tmp_path, check=False)
    assert forced.returncode != 0 and "no C compiler found" in forced.stderr
    install = subprocess.run([sys.executable, "-m", "fmus.native.core"], env=env, cwd=tmp_path,
                             capture_output=True, text=True, check=True)
    assert install.stdout.count("\n") == 1 and "Python blocks" in install.stdout


def test_a_block_with_no_c_law_is_said_once_under_native(monkeypatch, capsys):
    import fmus.native.core as native_core
    from orchestration.engines.master import direct_factory
    from orchestration.engines.slaves import NativeSlave

    monkeypatch.setattr(native_core, "_UNCOVERED", set())
    monkeypatch.setenv(CORE_ENV, "native")
    # a block with no C law of the core's loop is stepped in Python, and that is said
    native_core.say_python_blocks("direct", ["TrajectoryReference"])
    native_core.say_python_blocks("direct", ["TrajectoryReference"])  # said once
    # RepetitiveControl has none either, but its native FMU's C: the direct backend steps
    # that (nothing to say); the batch's loop around it runs on the Python blocks
    assert "RepetitiveControl" not in native_core.for_backend("direct").blocks
    assert "RepetitiveControl" in native_core.TABLE_BLOCKS
    slave = direct_factory("Reference", "RepetitiveControl")
    assert slave.make.func == native_core.for_backend("direct").table_block
    native_core.say_python_blocks("batch", ["RepetitiveControl", "RepetitiveControl"])
    lines = capsys.readouterr().err.splitlines()
    assert lines == [
        "contouring: no C law (fmus/native/core) for TrajectoryReference: the direct backend "
        "runs it on the Python blocks",
        "contouring: no C law (fmus/native/core) for RepetitiveControl: the batch backend "
        "runs the loop on the Python blocks (RepetitiveControl on its native FMU's C)"]
    # a block with a C law is the core's, and nothing is said of it
    assert isinstance(direct_factory("Plant", "XYStage"), NativeSlave)
    assert capsys.readouterr().err == ""
    # under auto (the default) the fall-back is silent: the same bits either way
    monkeypatch.setenv(CORE_ENV, "auto")
    monkeypatch.setattr(native_core, "_UNCOVERED", set())
    native_core.say_python_blocks("direct", ["RepetitiveControl"])
    assert capsys.readouterr().err == ""


def test_the_linearization_on_the_core_steps_the_law_past_the_stages_travel(monkeypatch):
    """A candidate's analysis loop may leave the travel in the warm-up steps (the tune on
    the core stopped on it): the C stage refuses such a step, the numpy analysis tests no
    faults; the linearization on the core takes the travel bound as infinite."""
    from orchestration.engines.batch_native import _Rows
    from orchestration.tuning.linearize import linearize
    from orchestration.tuning.linearize_native import guard_slots

    monkeypatch.setenv(CORE_ENV, "native")
    from fmus.native.core import for_backend

    core = for_backend("linearize")
    slots = _Rows(core.blocks["XYStage"], "XYStage", 1e-4).slot
    assert sorted(guard_slots("XYStage", slots)) == sorted([slots["travel.x"], slots["travel.y"]])
    dob = _Rows(core.blocks["AccelerationDOB"], "AccelerationDOB", 1e-4).slot
    assert guard_slots("AccelerationDOB", dob) == []
    # a travel of 1 nm: the stage is outside it after the first step of the line
    tight = [({"Plant.travel.x": 1e-9, "Plant.travel.y": 1e-9}, 0.3)]
    on_core = linearize(tight)[0]
    monkeypatch.setenv(CORE_ENV, "python")
    on_numpy = linearize(tight)[0]
    np.testing.assert_allclose(on_core.D, on_numpy.D, rtol=0, atol=1e-12)
    assert abs(on_core.spectral_radius - on_numpy.spectral_radius) < 1e-12
