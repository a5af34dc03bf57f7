# ruff: noqa: N999 - the module is named after its FMU (pythonfmu uses the script name)
"""SlidingModeContour FMU: contour transform (Eq. 15) and sliding-mode control, Eqs. 24-28.

All computation is :class:`components.contour.SlidingModeContour`; this script only
declares it (:class:`fmus._slave.BlockAdapter`).
"""

from pythonfmu import DefaultExperiment, Fmi2Slave

from components.contour import ContourParams
from components.contour import SlidingModeContour as Block
from fmus._slave import SAMPLE_PERIOD, BlockAdapter


class SlidingModeContour(Fmi2Slave):
    """A sampled controller at a fixed sample period."""

    description = (
        "Sliding-mode contour controller, Eqs. 15 and 24-28, SI units. Sampled controller: "
        "doStep(t, h) computes the contour current and error estimates from the inputs at t "
        "and holds them over [t, t+h) (zero-order hold, no direct feedthrough). Fixed step: h "
        "must equal the parameter sample_period (default 1e-4 s); any other step, a NaN "
        "input or an error inside the model makes doStep return fmi2Discard with the reason "
        "logged at status error."
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.1, step_size=SAMPLE_PERIOD)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.adapter = BlockAdapter(self, Block, ContourParams(), sampled=True, fixed_step=True)

    def exit_initialization_mode(self):
        self.adapter.initialize()

    def do_step(self, current_time, step_size):
        return self.adapter.do_step(current_time, step_size)

    def terminate(self):
        self.adapter.terminate()
