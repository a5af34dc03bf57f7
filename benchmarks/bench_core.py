"""The native core's step against the Python block's, per block (issue 27, item 1).

For each block of :mod:`fmus.native.core`, in one run of the script on one machine:

- **Python**: ``step_values(u, h)`` of the ``components`` block (what the direct backend
  and the pythonfmu FMUs call), over a cycle of 1,000 input rows;
- **C via ctypes**: :meth:`fmus.native.core.NativeBlock.step`, one ctypes call per step
  (what a Python master would pay per block and step);
- **C**: ``core_step_many`` over 10,000 runs of the block (one ctypes call for all of
  them), so the time per run is the C step itself: what a C host (a native FMU) or the
  batch kernel pays.

The stage runs with its defaults (friction, 4 sub-steps, encoder, filtered velocity), the
others with theirs; the inputs are a 150 um circle at 15 mm/s with small errors.  Best of
five repetitions each; the ratios are what counts on a shared machine.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd

from components.catalogue import spec
from fmus.native.core import compiler, doubles, load

TITLE = "Native core: one block step in C and in Python"
H = 1e-4
ROWS = 1000
RUNS = 10_000
REPEAT = 5
BLOCKS = ("XYStage", "AccelerationDOB", "SlidingModeContour", "CrossCoupledContour",
          "VariableGainCrossCoupled", "TaskFrameContour", "PolarContour")


def inputs(name: str) -> list[list[float]]:
    """``ROWS`` input rows of block ``name``: the circle, the stage driven by a +/-1 A
    square wave of 20 ms period (it stays near its start)."""
    R, w = 150e-6, 100.0
    rows = []
    for k in range(ROWS):
        c, s = math.cos(w * k * H), math.sin(w * k * H)
        sig = {"q_ref.x": R * c, "q_ref.y": R * s, "v_ref.x": -R * w * s, "v_ref.y": R * w * c,
               "a_ref.x": -R * w * w * c, "a_ref.y": -R * w * w * s,
               "q.x": R * c + 1e-6, "q.y": R * s - 1e-6, "v.x": -R * w * s + 1e-4,
               "v.y": R * w * c, "i_c.x": 0.01, "i_c.y": -0.01,
               "i.x": 1.0 if (k // 100) % 2 == 0 else -1.0, "i.y": -1.0 if (k // 100) % 2 else 1.0}
        rows.append([sig[p.name] for p in spec(name).inputs])
    return rows


def best(fn) -> float:
    """The least of :data:`REPEAT` timings of ``fn()`` [s]."""
    times = []
    for _ in range(REPEAT):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def measure(core, name: str) -> dict[str, float]:
    rows = inputs(name)
    entry = spec(name)

    def python() -> None:
        block = entry.block()
        for u in rows:
            block.step_values(u, H)

    native = core[name]
    p = native.parameters()
    cu = [doubles(u) for u in rows]
    y = doubles(native.ny)

    def ctypes_calls() -> None:
        x, _ = native.init(p)
        for u in cu:
            native.step(p, x, u, 0.0, H, y)

    x1, _ = native.init(p)
    xs = np.tile(np.frombuffer(x1, dtype=np.float64), RUNS)
    us = np.tile(np.asarray(rows[0], dtype=np.float64), RUNS)
    ys = np.zeros(RUNS * native.ny)
    pn = np.frombuffer(p, dtype=np.float64).copy()

    def in_c() -> None:
        native.step_many(RUNS, pn, xs, us, ys, 0.0, H, shared_parameters=True)

    py_us = best(python) / ROWS * 1e6
    ct_us = best(ctypes_calls) / ROWS * 1e6
    c_us = best(in_c) / RUNS * 1e6
    return {"block": name, "python_us": py_us, "c_via_ctypes_us": ct_us, "c_us": c_us,
            "python_over_c": py_us / c_us}


def run() -> tuple[str, pd.DataFrame, str]:
    if compiler() is None:
        raise SystemExit("bench_core: no C compiler found, the native core cannot be built")
    core = load()
    table = pd.DataFrame([measure(core, name) for name in BLOCKS])
    notes = ("us per step of one block (both axes). python: the components block's step_values; "
             "c_via_ctypes: one ctypes call per step (NativeBlock.step); c: core_step_many over "
             f"{RUNS:,} runs in one call, per run. Best of {REPEAT}; -O2 -ffp-contract=off.")
    return TITLE, table.round({"python_us": 2, "c_via_ctypes_us": 2, "c_us": 3, "python_over_c": 0}), notes


if __name__ == "__main__":
    title, df, text = run()
    print(title)
    print(df.to_string(index=False))
    print(text)
