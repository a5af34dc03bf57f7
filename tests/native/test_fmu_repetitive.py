"""The native RepetitiveControl FMU (fmus/native/fmi/repetitive.c) through fmpy, FMI 2.0 and 3.0,
against the Python block (components/learning.py): the same bits on a circle of a fractional
lap (several gains, leads, FIRs and look-aheads), the binomial weights, a case derived by hand
from the module's equation, the refusals with Python's messages, the FMU state mid-lap and
reset."""

from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract

from components import table as reference_table
from components.learning import RepetitiveControl, RepetitiveParams, binomial
from components.parameters import ParameterError
from tests.native.conftest import DISCARD, ERROR, Instance, refused

pytestmark = pytest.mark.integration

RC = "RepetitiveControl"
H = 1e-4
#: The lap of the circle: 57.3 samples, a fractional lap.
LAP = 0.00573
HEADER = "t,s,q_ref.x,q_ref.y,v_ref.x,v_ref.y,a_ref.x,a_ref.y"


@pytest.fixture(params=[2, 3])
def version(request):
    return request.param


def circle_table(path: Path, laps: float = 4.3) -> Path:
    """A circle of radius 1 mm, LAP s a lap, sampled every H s for ``laps`` laps."""
    w, r = 2 * math.pi / LAP, 1e-3
    lines = [HEADER]
    for k in range(int(laps * LAP / H)):
        t = k * H
        lines.append(",".join(repr(v) for v in (
            t, r * w * t, r * math.cos(w * t), r * math.sin(w * t), -r * w * math.sin(w * t),
            r * w * math.cos(w * t), -r * w * w * math.cos(w * t), -r * w * w * math.sin(w * t))))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def measured(columns, n: int) -> list[float]:
    """The position q fed at step n: the table's row (clamped) off by a few um that vary."""
    k = min(n, len(columns["t"]) - 1)
    return [columns["q_ref.x"][k] + 2e-6 * math.sin(0.3 * n),
            columns["q_ref.y"][k] + 1e-6 * math.cos(0.07 * n) - 5e-7]


def both(fmu: Instance, python: RepetitiveControl, columns, steps: int, start: int = 0):
    """``steps`` steps of the FMU and of the Python block on the same q: their outputs."""
    native, expected = [], []
    for n in range(start, start + steps):
        q = measured(columns, n)
        fmu.set(q__x=q[0], q__y=q[1])
        native.append(fmu.step(n * H, H))
        expected.append(python.step_values(q, H))
    return np.array(native), np.array(expected)


def started(native_dirs, tmp_path, version, **params) -> Instance:
    fmu = Instance(native_dirs[version], RC, tmp_path, version)
    fmu.set(**params)
    fmu.init()
    return fmu


def on_circle(native_dirs, tmp_path, version, **params):
    """The FMU started and the Python block made on the circle, with its columns."""
    table = str(circle_table(tmp_path / "circle.csv"))
    python = RepetitiveControl(RepetitiveParams(table=table, **params))
    fmu = started(native_dirs, tmp_path, version, table=table, **params)
    return fmu, python, reference_table.read(table)


CASES = [
    {"lap_period": LAP},  # the defaults: gain 1, 93 taps, look-ahead 1 and 2
    {"lap_period": LAP, "gain": 0.7, "lead": 3, "taps": 20, "v_ahead": 5, "a_ahead": 1},
    {"lap_period": 0.0057, "gain": 2.0, "taps": 0, "v_ahead": 0, "a_ahead": 0},
    # a velocity look-ahead beyond the lap's reach: corrections computed before their errors
    {"lap_period": LAP, "taps": 3, "v_ahead": 40},
    {"lap_period": 0.0},  # the whole table one lap: learned past its end (its rows held)
]


@pytest.mark.parametrize("case", CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_native_equals_python_bit_for_bit(case, native_dirs, tmp_path, version):
    fmu, python, columns = on_circle(native_dirs, tmp_path, version, **case)
    get = fmu.fmu.getReal if version == 2 else fmu.fmu.getFloat64
    assert list(get(fmu.outputs)) == python.output_values()
    steps = len(columns["t"]) + 60
    native, expected = both(fmu, python, columns, steps)
    assert np.array_equal(native, expected)
    last = len(columns["t"]) - 1
    rows = np.array([columns["q_ref.x"][min(n, last)] for n in range(steps)])
    assert np.abs(native[:, 0] - rows).max() > 1e-8  # it learned: not the table's rows
    fmu.fmu.freeInstance()


def _library(fmu_dir: Path, tmp_path: Path) -> ctypes.CDLL:
    unzip = Path(extract(str(fmu_dir / f"{RC}.fmu"), unzipdir=str(tmp_path / "rc")))
    lib = ctypes.CDLL(str(unzip / "binaries" / "linux64" / f"{RC}.so"))
    lib.repetitive_binomial.argtypes = [ctypes.c_int, ctypes.POINTER(ctypes.c_double)]
    return lib


def test_the_binomial_weights_are_pythons(native_dirs, tmp_path):
    lib = _library(native_dirs[2], tmp_path)
    for m in [*range(201), 511]:  # 511: comb(1022, 511) has 1018 bits
        w = (ctypes.c_double * (2 * m + 1))()
        assert lib.repetitive_binomial(m, w) == 1
        assert list(w) == binomial(m), m
    with pytest.raises(OverflowError):
        binomial(512)  # 4.0 ** 512
    assert lib.repetitive_binomial(512, (ctypes.c_double * 1025)()) == 0


def _dyadic_table(path: Path, rows: int = 30) -> Path:
    """Period 0.25 s, dyadic rows: every sum below exact."""
    lines = [HEADER] + [f"{0.25 * k!r},0.0,{k / 1024!r},{-k / 512!r},{k / 64!r},{1 / 8!r},"
                        f"{-k / 32!r},0.5" for k in range(rows)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_a_constant_error_on_lap_one_is_corrected_by_minus_gain_times_it(native_dirs, tmp_path,
                                                                         version):
    # taps 0 (w_0 = 1), lead 0, N = 2.5 / 0.25 = 10 samples: c_n = c_{n-10} - g e_{n-10}, with
    # c = 0 and e = 0 before the start; e = E on lap 1, 0 after, so c_n = -g E from n = 10
    gain, error = 0.5, (2.0 ** -12, -3 * 2.0 ** -12)
    table = str(_dyadic_table(tmp_path / "dyadic.csv"))
    params = {"table": table, "lap_period": 2.5, "gain": gain, "taps": 0, "lead": 0}
    fmu = started(native_dirs, tmp_path, version, **params)
    python = RepetitiveControl(RepetitiveParams(**params))
    h = 0.25
    for n in range(30):
        q = [n / 1024 + error[0], -n / 512 + error[1]] if n < 10 else [n / 1024, -n / 512]
        fmu.set(q__x=q[0], q__y=q[1])
        out = fmu.step(n * h, h)
        assert out == python.step_values(q, h)
        c = [-gain * e if n >= 10 else 0.0 for e in error]
        assert out[:2] == [n / 1024 + c[0], -n / 512 + c[1]], n  # q_ref_n + c_n
        if n == 8:  # v at k = 9: (c_10 - c_8) / 2h; a at k = 10: (c_11 - 2 c_10 + c_9) / h^2
            assert out[2:4] == [9 / 64 - gain * error[0] / (2 * h), 1 / 8 - gain * error[1] / (2 * h)]
            assert out[4:6] == [-10 / 32 + gain * error[0] / h ** 2, 0.5 + gain * error[1] / h ** 2]
        if 10 <= n < 28:  # c constant: the derivatives' corrections vanish
            assert out[2:] == [(n + 1) / 64, 1 / 8, -(n + 2) / 32, 0.5]
    fmu.fmu.freeInstance()


def _python_refusal(**params) -> str:
    with pytest.raises(ParameterError) as info:
        RepetitiveControl(RepetitiveParams(**params))
    return str(info.value)


def _refused_at_init(fmu: Instance) -> None:
    if fmu.version == 2:
        fmu.fmu.setupExperiment(startTime=0.0)
    fmu.fmu.enterInitializationMode()
    refused(fmu.fmu.exitInitializationMode, ERROR)


def test_parameters_python_refuses_are_refused_with_its_message(native_dirs, tmp_path, version):
    table = str(circle_table(tmp_path / "circle.csv"))
    short = str(_dyadic_table(tmp_path / "short.csv", rows=30))
    for params in ({"lap_period": 0.004},  # 40 samples < 46 + 0 + 2 + 3
                   {"lap_period": LAP, "gain": 3.0},
                   {"lap_period": LAP, "gain": 0.0},
                   {"table": short}):  # the whole table one lap: 30 samples
        params = {"table": table, **params}
        fmu = Instance(native_dirs[version], RC, tmp_path, version)
        fmu.set(**params)
        _refused_at_init(fmu)
        assert f"{RC}: invalid parameters: {_python_refusal(**params)}" in fmu.log
        fmu.fmu.freeInstance()


def test_tables_python_refuses_are_refused(native_dirs, tmp_path, version):
    one_row = tmp_path / "one.csv"
    one_row.write_text(HEADER + "\n0,0,0,0,0,0,0,0\n", encoding="utf-8")
    uneven = tmp_path / "uneven.csv"
    uneven.write_text(HEADER + "\n" + "\n".join(f"{t},0,0,0,0,0,0,0" for t in (0, 1e-4, 3e-4)) + "\n",
                      encoding="utf-8")
    for path, says in ((one_row, "needs at least 2 rows"), (uneven, "must be uniformly spaced"),
                       (tmp_path / "absent.csv", "cannot be read")):
        with pytest.raises(ValueError, match=says):
            RepetitiveControl(RepetitiveParams(table=str(path)))
        fmu = Instance(native_dirs[version], RC, tmp_path, version)
        fmu.set(table=str(path))
        _refused_at_init(fmu)
        assert any(f"reference table '{path}'" in m and says in m for m in fmu.log), fmu.log
        fmu.fmu.freeInstance()


def test_native_limits_are_refused_naming_them(native_dirs, tmp_path, version):
    table = str(circle_table(tmp_path / "circle.csv"))
    fmu = Instance(native_dirs[version], RC, tmp_path, version)
    refused(lambda: fmu.set(taps=-1), ERROR)  # the declared range, at set
    assert any("'taps' must be a whole number in [0, inf), got -1" in m for m in fmu.log)
    fmu.set(table=table, lap_period=1.0, taps=512)  # a lap of 10 000 samples
    _refused_at_init(fmu)
    assert any("'taps' must be at most 511" in m for m in fmu.log)
    fmu.fmu.freeInstance()
    fmu = Instance(native_dirs[version], RC, tmp_path, version)
    fmu.set(table=table, lap_period=500.0)  # 5 M samples a lap
    _refused_at_init(fmu)
    assert any("needs a lap memory of 50000" in m and "more than the 4194304 a ring holds" in m
               for m in fmu.log), fmu.log
    fmu.fmu.freeInstance()


def test_a_nan_input_is_refused_naming_it_and_the_run_goes_on(native_dirs, tmp_path, version):
    fmu, python, columns = on_circle(native_dirs, tmp_path, version, lap_period=LAP)
    first = both(fmu, python, columns, 70)
    for bad in (float("nan"), float("inf")):
        fmu.set(q__x=bad)
        refused(lambda: fmu.fmu.doStep(70 * H, H), DISCARD)
        with pytest.raises(ParameterError, match=r"input 'q\.x' must be finite"):
            python.step_values([bad, 0.0], H)
    assert any(f"{RC}: input 'q.x' is nan at t = " in m and "the step was not taken" in m
               for m in fmu.log), fmu.log
    assert any("input 'q.x' is inf" in m for m in fmu.log)
    later = both(fmu, python, columns, 100, start=70)  # not stepped: the run goes on as Python's
    assert np.array_equal(first[0], first[1]) and np.array_equal(later[0], later[1])
    fmu.fmu.freeInstance()


def test_the_fmu_state_mid_lap_two_restores_the_same_bits(native_dirs, tmp_path, version):
    fmu, python, columns = on_circle(native_dirs, tmp_path, version, lap_period=LAP)
    calls = fmu.state_calls()
    both(fmu, python, columns, 85)  # mid-lap 2 (57.3 samples a lap)
    state = calls.get()
    data = calls.save(state)
    ahead, expected = both(fmu, python, columns, 120, start=85)
    assert np.array_equal(ahead, expected)
    calls.put(state)
    assert np.array_equal(both(fmu, python, columns, 120, start=85)[0], ahead)
    again = calls.load(data)
    calls.put(again)
    assert np.array_equal(both(fmu, python, columns, 120, start=85)[0], ahead)
    calls.free(state)
    calls.free(again)
    fmu.fmu.freeInstance()


def test_a_state_from_before_the_table_restarts_the_run(native_dirs, tmp_path, version):
    table = str(circle_table(tmp_path / "circle.csv"))
    columns = reference_table.read(table)
    fmu = Instance(native_dirs[version], RC, tmp_path, version)
    fmu.set(table=table, lap_period=LAP)
    f = fmu.fmu
    if version == 2:
        f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    state = fmu.state_calls().get()  # no lap memory yet
    f.exitInitializationMode()
    python = RepetitiveControl(RepetitiveParams(table=table, lap_period=LAP))
    first, expected = both(fmu, python, columns, 100)
    fmu.state_calls().put(state)
    f.exitInitializationMode()
    python.reset()
    assert np.array_equal(both(fmu, python, columns, 100)[0], first)
    assert np.array_equal(first, expected)
    f.freeInstance()


def test_reset_gives_the_same_run_again(native_dirs, tmp_path, version):
    fmu, python, columns = on_circle(native_dirs, tmp_path, version, lap_period=LAP, lead=2)
    first = both(fmu, python, columns, 150)[0]
    fmu.fmu.reset()
    fmu.set(table=python.params.table, lap_period=LAP, lead=2)
    fmu.init()
    python.reset()
    again, expected = both(fmu, python, columns, 150)
    assert np.array_equal(again, first) and np.array_equal(again, expected)
    fmu.fmu.freeInstance()
