"""Fixtures of the interoperability tests: a short circle, its SSPs and container FMUs.

Each archive is built once per session (building the four FMUs takes about a second).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from orchestration.engines.container import export_container
from orchestration.interop.ssp_write import export_ssp
from trajectory.table import COLUMNS, ReferenceTable

#: Duration of the test circle [s]: 500 steps of 1e-4 s, through the start ramp and beyond.
DURATION = 0.05


def short_circle(duration: float = DURATION, radius: float = 150e-6, feed: float = 15e-3,
                 ramp: float = 0.01, h: float = 1e-4) -> ReferenceTable:
    """The circle of Experiment 1 (150 um at 15 mm/s, raised-cosine start ramp), truncated.

    Counter-clockwise from the origin, centre ``(-radius, 0)``: the stage starts on the path.
    """
    t = np.arange(round(duration / h)) * h
    w = math.pi / ramp
    ramping = t < ramp
    s = np.where(ramping, 0.5 * feed * (t - np.sin(w * t) / w), 0.5 * feed * ramp + feed * (t - ramp))
    ds = np.where(ramping, 0.5 * feed * (1 - np.cos(w * t)), feed)
    dds = np.where(ramping, 0.5 * feed * w * np.sin(w * t), 0.0)
    th = s / radius
    c, sn = np.cos(th), np.sin(th)
    data = pd.DataFrame({
        "t": t, "s": s, "q_ref.x": radius * (c - 1), "q_ref.y": radius * sn,
        "v_ref.x": -ds * sn, "v_ref.y": ds * c,
        "a_ref.x": -dds * sn - ds**2 / radius * c, "a_ref.y": dds * c - ds**2 / radius * sn,
    })[list(COLUMNS)]
    return ReferenceTable(data, {"source": "tests/interop short circle"})


@pytest.fixture(scope="session")
def circle_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("interop") / "circle.csv"
    return short_circle().to_csv(path)


@pytest.fixture(scope="session", params=[True, False], ids=["contour", "no-contour"])
def contour(request):
    return request.param


@pytest.fixture(scope="session")
def ssp_files(circle_csv):
    """``{contour: path}`` of the SSPs with and without the contour controller."""
    out = circle_csv.parent
    return {on: export_ssp(circle_csv, out / f"loop-{'on' if on else 'off'}.ssp", contour=on)
            for on in (True, False)}


@pytest.fixture(scope="session")
def ssp_file(ssp_files, contour):
    return ssp_files[contour]


@pytest.fixture(scope="session")
def container_file(circle_csv, contour):
    out = circle_csv.parent / f"ContouringLoop-{'on' if contour else 'off'}.fmu"
    return export_container(circle_csv, out, contour=contour)
