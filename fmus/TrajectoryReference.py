# ruff: noqa: N999 - the module is named after its FMU (pythonfmu uses the script name)
"""TrajectoryReference FMU: plays the reference table carried in its ``resources/``.

All computation is :class:`components.reference.ReferencePlayer` (the look-ahead of
Section 3.3); this script only declares it (:class:`fmus._slave.BlockAdapter`) and
points an empty ``table`` parameter at the table the build put in ``resources/``.
"""

import os

from pythonfmu import DefaultExperiment, Fmi2Slave

from components.reference import ReferenceParams, ReferencePlayer
from fmus._slave import SAMPLE_PERIOD, BlockAdapter

#: File name of the table inside the FMU's resources/ (the build writes it).
TABLE_FILE = "reference.csv"


class TrajectoryReference(Fmi2Slave):
    """A sampled source: the row of the step's start time, held over the step."""

    description = (
        "Reference trajectory player (Section 3.3), SI units: plays the table in resources/"
        "reference.csv (columns t, q_ref.*, v_ref.*, a_ref.*). Sampled source: doStep(t, h) "
        "outputs row k = round((t - t0)/Ts) of the table (Ts its sample period) with the "
        "velocity v_ahead and the acceleration a_ahead rows ahead (the paper's look-ahead, "
        "1 and 2 by default, 0 switches it off), held over [t, t+h); the last row is held "
        "past the end. Accepts any step h > 0."
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.1, step_size=SAMPLE_PERIOD)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.adapter = BlockAdapter(
            self, ReferencePlayer, ReferenceParams(), sampled=True, timed=True,
            prepare=self._resolve_table,
        )

    def _resolve_table(self, values):
        if not values["table"]:
            values = {**values, "table": os.path.join(self.resources, TABLE_FILE)}
        return values

    def exit_initialization_mode(self):
        self.adapter.initialize()

    def do_step(self, current_time, step_size):
        return self.adapter.do_step(current_time, step_size)

    def terminate(self):
        self.adapter.terminate()
