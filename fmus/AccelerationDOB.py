# ruff: noqa: N999 - the module is named after its FMU (pythonfmu uses the script name)
"""AccelerationDOB FMU: acceleration controller with disturbance observer, Eqs. 19-23, 29.

All computation is :class:`components.dob.AccelerationDOB`; this script only declares it
(:class:`fmus._slave.BlockAdapter`).
"""

from pythonfmu import DefaultExperiment, Fmi2Slave

from components.dob import AccelerationDOB as Block
from components.dob import DOBParams
from fmus._slave import SAMPLE_PERIOD, BlockAdapter


class AccelerationDOB(Fmi2Slave):
    """A sampled controller at a fixed sample period."""

    description = (
        "Acceleration controller with disturbance observer, Eqs. 19-23 and 29, SI units. "
        "Sampled controller: doStep(t, h) computes the output current from the inputs at t "
        "and holds it over [t, t+h) (zero-order hold, no direct feedthrough). Fixed step: h "
        "must equal the parameter sample_period (default 1e-4 s); any other step, a NaN "
        "input or an error inside the model makes doStep return fmi2Discard with the reason "
        "logged at status error."
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=0.1, step_size=SAMPLE_PERIOD)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.adapter = BlockAdapter(self, Block, DOBParams(), sampled=True, fixed_step=True)

    def exit_initialization_mode(self):
        self.adapter.initialize()

    def do_step(self, current_time, step_size):
        return self.adapter.do_step(current_time, step_size)

    def terminate(self):
        self.adapter.terminate()
