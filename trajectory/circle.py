"""The circle of the paper's Experiment 1 as an analytic reference table (no image needed).

The default table of the TrajectoryReference FMU, which the build carries when the user
gives none (``fmus`` knows nothing of trajectories: the caller passes this table).
"""

from __future__ import annotations

import math

import pandas as pd

from trajectory.table import COLUMNS, ReferenceTable


def paper_circle(radius: float = 150e-6, feed: float = 15e-3, ramp: float = 0.01,
                 hold: float = 0.005, period: float = 1e-4) -> ReferenceTable:
    """The circle of Experiment 1 (Section 5.1): 150 um at 15 mm/s, one lap.

    A circle of ``radius`` [m] at the tangential speed ``feed`` [m/s], counter-clockwise
    from the origin (centre ``(-radius, 0)``, so the stage starts on the path at rest),
    with raised-cosine speed ramps of ``ramp`` [s] at both ends and ``hold`` [s] at rest
    after the lap, sampled every ``period`` [s].
    """
    length = 2.0 * math.pi * radius
    t_end_cruise = length / feed
    total = t_end_cruise + ramp
    n = math.ceil((total + hold) / period) + 1
    w = math.pi / ramp
    rows = []
    for k in range(n):
        t = k * period
        if t < ramp:
            s = 0.5 * feed * (t - math.sin(w * t) / w)
            ds = 0.5 * feed * (1.0 - math.cos(w * t))
            dds = 0.5 * feed * w * math.sin(w * t)
        elif t < t_end_cruise:
            s = 0.5 * feed * ramp + feed * (t - ramp)
            ds, dds = feed, 0.0
        elif t < total:
            tau = t - t_end_cruise
            s = length - 0.5 * feed * ramp + 0.5 * feed * (tau + math.sin(w * tau) / w)
            ds = 0.5 * feed * (1.0 + math.cos(w * tau))
            dds = -0.5 * feed * w * math.sin(w * tau)
        else:
            s, ds, dds = length, 0.0, 0.0
        theta = s / radius
        c, si = math.cos(theta), math.sin(theta)
        rows.append((
            t, s, radius * (c - 1.0), radius * si, -ds * si, ds * c,
            -dds * si - ds * ds / radius * c, dds * c - ds * ds / radius * si,
        ))
    parameters = {"radius": radius, "feed": feed, "ramp": ramp, "hold": hold, "period": period}
    return ReferenceTable(pd.DataFrame(rows, columns=list(COLUMNS)),
                          {"source": "trajectory.circle.paper_circle", "parameters": parameters})
