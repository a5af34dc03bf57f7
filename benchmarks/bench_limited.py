"""The limited feed (:mod:`trajectory.limited`): time and peak memory of planning and sampling.

Each case is one ``generate_path`` call (plan, sample, table) in a fresh process, so its peak
RSS (the interpreter and libraries included) is the case's own; the motion time and the
share of the given limits the plan ended at (the check on the samples lowers them by 10 %
per retry) beside it. The extreme limits are the ones of issue 30 (``--axis-jerk 1e9`` grew
to 23 GB before the bounds; ``--axis-accel 1e6`` took 2.45 s of motion against 1.36 s).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pandas as pd

TITLE = "Limited feed: planning time and peak memory"
A, J = [21.5, 7.1667], [21500.0, 7166.7]  # orchestration.limits.stage_limits()
CASES = (  # shape, feed [m/s], axis accel, axis jerk, laps, corner tolerance [m]
    ("rounded-square", 0.03, A, J, 1, None),
    ("rounded-square", 0.03, A, [1e9, 1e9], 1, None),
    ("rounded-square", 0.03, [1e6, 1e6], J, 1, None),
    ("rounded-square", 0.03, A, J, 10, None),
    ("circle:radius=5", 10.0, A, J, 1, None),
    ("star", 0.03, A, J, 1, None),
    ("ellipse:a=5,b=5e-6", 0.03, A, J, 1, None),
    ("circle-diamond-square", 0.03, A, J, 1, None),
    ("circle-diamond-square", 0.03, A, J, 1, 10e-6),
)
CHILD = r"""
import json, resource, sys, time, warnings
warnings.simplefilter("ignore")
from trajectory.exact import generate_path
from trajectory.standard import standard_path
spec, feed, accel, jerk, laps, tol = json.loads(sys.argv[1])
path, _ = standard_path(spec)
start = time.perf_counter()
gen = generate_path(path, feed=feed, feed_profile="limited", axis_accel=tuple(accel),
                    axis_jerk=tuple(jerk), laps=laps, corner_tolerance=tol)
wall = time.perf_counter() - start
print(json.dumps({"wall": wall, "duration": gen.profile.duration, "scale": gen.profile.scale,
                  "samples": len(gen.table), "stops": gen.profile.stops,
                  "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def run() -> tuple[str, pd.DataFrame, str]:
    rows = []
    for spec, feed, accel, jerk, laps, tol in CASES:
        done = subprocess.run([sys.executable, "-c", CHILD,
                               json.dumps([spec, feed, accel, jerk, laps, tol])],
                              capture_output=True, text=True, check=True)
        got = json.loads(done.stdout.strip().splitlines()[-1])
        rows.append({"shape": spec, "feed [mm/s]": feed * 1e3,
                     "axis accel [m/s2]": ",".join(f"{a:g}" for a in accel),
                     "axis jerk [m/s3]": ",".join(f"{j:g}" for j in jerk), "laps": laps,
                     "corners": "stop" if tol is None else f"blend {tol * 1e6:g} um",
                     "stops": got["stops"], "motion [s]": got["duration"],
                     "limits scale": got["scale"], "samples": got["samples"],
                     "wall [s]": got["wall"], "peak RSS [MB]": got["rss_mb"]})
    notes = ("One `trajectory.exact.generate_path` call per row in a fresh process (plan, "
             "sample, table; the wall time excludes the imports); peak RSS of the whole "
             "process. Measured on a loaded 2-core machine: compare the rows as ratios.")
    return TITLE, pd.DataFrame(rows), notes
