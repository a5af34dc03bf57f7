"""The circle-diamond-square part through G-code, for issue 29's closing note.

For each feed (10, 30, 60 mm/s) and corner mode (G61 exact stop, G64 P0.01 mm) the part is
written as G-code (``trajectory.gcode_write``), read back (``trajectory.gcode``) and
planned (``trajectory.corners``); the tuned SlidingModeContour, TaskFrameContour and the
tuned per-axis loop (``--contour none``) run it on the direct backend (their gains from
``orchestration/data/gains``). Printed: the worst corner's peak |e_contour| (corners only, the
window of ``orchestration.results.corners``) and the mean |e_contour|, in um.

    .venv/bin/python docs/scripts/gcode_part_table.py
"""

import tempfile
import warnings
from pathlib import Path

from orchestration.limits import stage_limits
from orchestration.results.corners import corner_table
from orchestration.run import run
from orchestration.tuning.gains import SHIPPED_DIR, parameters_for
from trajectory.gcode import read_gcode
from trajectory.gcode_write import gcode_text
from trajectory.program import generate_program
from trajectory.standard import standard_path

BLOCKS = ("SlidingModeContour", "TaskFrameContour", "none")
GAINS = SHIPPED_DIR


def main() -> None:
    path, _ = standard_path("circle-diamond-square")
    accel, jerk = stage_limits()
    print("| feed [mm/s] | corners | block | worst corner [um] | mean abs e_c [um] | duration [s] |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for feed in (10, 30, 60):
            for blend in (None, 1e-5):
                part = Path(folder) / "part.ngc"
                part.write_text(gcode_text(path, feed * 1e-3, blend=blend))
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    table = generate_program(read_gcode(part), axis_accel=accel,
                                             axis_jerk=jerk).table
                for block in BLOCKS:
                    res = run(table, backend="direct", blocks={"Contour": block},
                              parameters=parameters_for(GAINS / f"{block}.toml", block))
                    table_c = corner_table(res.df)
                    worst = table_c[table_c["kind"] == "corner"]["peak_e_contour_um"].max()
                    mode = "G61" if blend is None else "G64 P0.01"
                    print(f"| {feed} | {mode} | {block} | {worst:.3f} | "
                          f"{res.metrics['mean_abs_e_contour_um']:.4f} | {table.duration:.3f} |",
                          flush=True)


if __name__ == "__main__":
    main()
