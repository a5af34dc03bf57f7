"""Step cost of each contour controller: the block called directly and as an FMU.

"A contour controller should cost little" (the paper's conclusion): each block that can
fill the contour role (outputs ``i_c.x``, ``i_c.y``) is stepped on the 150 um circle of
Experiment 1 at 15 mm/s with the stage 1 um outside it (so every block has a frame and
acts), through its port view ``step_values(u, h)`` (the direct backend's call) and as an
FMI 2.0 FMU through fmpy (``set_inputs`` + ``do_step`` + ``get_outputs``, the master's
calls per step).  The acceleration controller is measured alike, for scale: it is the
block the contour controller adds to.
"""

from __future__ import annotations

import math
import time

import pandas as pd

from components.catalogue import for_role, spec
from components.roles import CONTOUR
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.run import DEFAULT_FMU_DIRS, ensure_fmus

TITLE = "Contour controllers: cost of one 10 kHz step, direct and as an FMU"
#: Steps timed per block and backend; the best of :data:`ROUNDS` counts.
STEPS = 20000
ROUNDS = 3
H = 1e-4


def inputs(kind: str, n: int = STEPS) -> list[list[float]]:
    """Input vectors (``INPUTS`` order) of ``n`` steps along the 150 um, 15 mm/s circle,
    the stage 1 um outside."""
    R, V, d = 150e-6, 15e-3, 1e-6
    rows = []
    for k in range(n):
        th = V / R * k * H
        c, s = math.cos(th), math.sin(th)
        signals = {"q_ref.x": R * c, "q_ref.y": R * s, "v_ref.x": -V * s, "v_ref.y": V * c,
                   "a_ref.x": -V * V / R * c, "a_ref.y": -V * V / R * s,
                   "q.x": (R + d) * c, "q.y": (R + d) * s, "v.x": -V * s, "v.y": V * c,
                   "i_c.x": 0.0, "i_c.y": 0.0}
        rows.append([signals[p.name] for p in spec(kind).inputs])
    return rows


def direct_us(kind: str, u: list[list[float]]) -> float:
    """Microseconds per ``step_values`` of the block (best of :data:`ROUNDS`)."""
    best = math.inf
    for _ in range(ROUNDS):
        block = spec(kind).block(spec(kind).defaults())
        t0 = time.perf_counter()
        for row in u:
            block.step_values(row, H)
        best = min(best, time.perf_counter() - t0)
    return best / len(u) * 1e6


def fmu_us(kind: str, u: list[list[float]], factory) -> float:
    """Microseconds per set_inputs + do_step + get_outputs of the block's FMU."""
    best = math.inf
    for _ in range(ROUNDS):
        slave = factory("Contour", kind)
        slave.setup({}, 0.0, H)  # the circle is about the origin, as PolarContour's default
        slave.initialize()
        t0 = time.perf_counter()
        for k, row in enumerate(u):
            slave.set_inputs(row)
            slave.do_step(k * H, H)
            slave.get_outputs()
        best = min(best, time.perf_counter() - t0)
        slave.terminate()
    return best / len(u) * 1e6


def step_table() -> pd.DataFrame:
    """One row per block: inputs, outputs, us per direct step, us per FMU step, and both
    as a fraction of the acceleration controller's."""
    factory = fmu_factory(ensure_fmus(DEFAULT_FMU_DIRS[2], 2))
    rows = []
    for kind in ["AccelerationDOB", *for_role(CONTOUR)]:
        u = inputs(kind)
        rows.append({"block": kind, "inputs": len(spec(kind).inputs),
                     "outputs": len(spec(kind).outputs), "direct_us": direct_us(kind, u),
                     "fmu_us": fmu_us(kind, u, factory)})
    factory.cleanup()
    df = pd.DataFrame(rows)
    base = df.iloc[0]
    df["direct_vs_dob"] = df["direct_us"] / base["direct_us"]
    df["fmu_vs_dob"] = df["fmu_us"] / base["fmu_us"]
    df.attrs["units"] = {"direct_us": "us", "fmu_us": "us", "direct_vs_dob": "1",
                         "fmu_vs_dob": "1"}
    return df


def run() -> tuple[str, pd.DataFrame, str]:
    """Benchmark section for ``python -m benchmarks``."""
    return (TITLE, step_table(),
            f"Best of {ROUNDS} rounds of {STEPS} steps on the 150 um circle at 15 mm/s, the "
            "stage 1 um outside. direct_us: the block's step_values (the direct backend's "
            "call); fmu_us: set_inputs + do_step + get_outputs of its FMI 2.0 FMU through "
            "fmpy. *_vs_dob: over the acceleration controller's cost in the same column.")


if __name__ == "__main__":
    title, table, notes = run()
    print(title)
    print(table.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    print(notes)
