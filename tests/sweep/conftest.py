"""Fixtures of the sweep tests: small sweep files and FMUs built once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestration.run import run
from orchestration.sweep import METRICS, make_reference

#: A small sweep: the circle (one lap) at two feeds, with the travel range normal and
#: so short that the run stops midway (status "incomplete"), both controllers: 8 runs.
#: (A reference beyond the travel is refused before the run: 150.5 um passes the circle's
#: 150.0 um, and a 2 kg stage -- the controllers assume 0.3 kg -- overshoots x by 2.7 to
#: 31 um in these four runs.)
SMALL = """
[sweep]
name = "small"
backend = "fmi"
timeseries = true

[[base]]
experiment = "circle"
laps = 1

[parameters]
"Plant.M.x" = 2.0
"Plant.M.y" = 2.0

[vary]
feed = [0.01, 0.02]
"Plant.travel.x" = [0.0125, 0.0001505]
"""

#: SMALL at one feed on the direct backend, without time series: 4 runs, the two with the
#: short travel stopped midway (``tests/sweep/test_sweep_reliability.py``).
FAULTY = (SMALL.replace('name = "small"', 'name = "faulty"')
          .replace('backend = "fmi"\ntimeseries = true', 'backend = "direct"')
          .replace("feed = [0.01, 0.02]", "feed = [0.01]"))

#: A sweep for kill-and-resume: four feeds, both controllers (8 runs of ~0.2 s).
RESUME = """
[sweep]
name = "resume"
backend = "fmi"

[[base]]
experiment = "circle"
laps = 1

[vary]
feed = { start = 0.005, stop = 0.0125, step = 0.0025 }
"""


@pytest.fixture
def write_sweep(tmp_path):
    """Write a sweep file into tmp_path and return its path."""

    def write(text: str, name: str = "sweep.toml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


@pytest.fixture
def small_sweep() -> str:
    """:data:`SMALL` (8 runs, 4 of them stopped by the travel range)."""
    return SMALL


@pytest.fixture(scope="session")
def faulty_sweep() -> str:
    """:data:`FAULTY` (4 runs, 2 of them stopped by the travel range)."""
    return FAULTY


@pytest.fixture
def resume_sweep() -> str:
    """:data:`RESUME` (8 runs)."""
    return RESUME


def _one_by_one(sweep, fmu_dir):
    rows = {}
    for p in sweep.points:
        table = make_reference(p.image, p.reference, p.trajectory).table
        res = run(table, contour=p.controller != "acceleration", backend=sweep.backend,
                  order=sweep.order, parameters=p.parameters, fmu_dir=fmu_dir)
        rows[p.run_id] = {"complete": res.complete, **res.metrics}
    return rows


def _assert_same_metrics(df, expected):
    assert list(df["run_id"]) == list(expected)
    for _, row in df.iterrows():
        want = expected[row["run_id"]]
        assert row["status"] == ("ok" if want["complete"] else "incomplete"), row["error"]
        for m in METRICS:
            assert row[m] == pytest.approx(want[m], rel=1e-12, abs=0.0), (row["run_id"], m)


@pytest.fixture
def one_by_one():
    """``f(sweep, fmu_dir)``: the sweep's runs in this process, one after the other, through
    the plain run API: ``{run_id: {"complete": ..., <metrics>}}``."""
    return _one_by_one


@pytest.fixture
def assert_same_metrics():
    """``f(df, expected)``: the results table holds exactly the expected runs and metrics."""
    return _assert_same_metrics
