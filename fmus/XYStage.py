# ruff: noqa: N999 - the module is named after its FMU (pythonfmu uses the script name)
"""XYStage FMU: the two-axis linear-motor stage of Eq. 18, the plant of Fig. 4.

All computation is :class:`components.stage.XYStage`; this script only declares it
(:class:`fmus._slave.BlockAdapter`).
"""

from pythonfmu import DefaultExperiment, Fmi2Slave

from components.stage import StageParams
from components.stage import XYStage as Block
from fmus._slave import SAMPLE_PERIOD, BlockAdapter


class XYStage(Fmi2Slave):
    """The plant: continuous, accepts any communication step."""

    description = (
        "XY linear-motor stage, Eq. 18 (plant of Fig. 4), SI units. Continuous: doStep(t, h) "
        "accepts any step h > 0 and integrates the dynamics over [t, t+h] with the input "
        "current held at its value at t (closed-form constant-force update, exact without "
        "friction; the LuGre friction with n_substeps fixed sub-steps per step); the outputs "
        "after the step are the state at t+h. A NaN input or an error inside the model makes "
        "doStep return fmi2Discard with the reason logged at status error."
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.1, step_size=SAMPLE_PERIOD)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.adapter = BlockAdapter(self, Block, StageParams(), sampled=False)

    def exit_initialization_mode(self):
        self.adapter.initialize()

    def do_step(self, current_time, step_size):
        return self.adapter.do_step(current_time, step_size)

    def terminate(self):
        self.adapter.terminate()
