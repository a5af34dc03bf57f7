"""Physics and control laws of the paper as plain Python blocks (standard library only).

One module per block of Fig. 4 of the paper:

- :mod:`components.stage` -- the two-axis linear-motor stage, Eq. 18, with a LuGre
  friction model (:mod:`components.friction`), encoder and velocity measurement;
- :mod:`components.dob` -- the acceleration controller with disturbance observer,
  Eqs. 19-23 and 29;
- :mod:`components.contour` -- the contour transform of Eq. 15 and the sliding-mode
  contour controller, Eqs. 24-28;
- :mod:`components.reference` -- the reference table player with the look-ahead of
  Section 3.3 (the TrajectoryReference FMU).

Every block has a frozen parameter dataclass (units in the field metadata, Table 1 as
defaults), ``reset()`` and the port view (:mod:`components.ports`: named, ordered inputs
and outputs, ``step_values(u, h)``) that the FMUs and the master's direct slaves share.
The stage and the controllers are :class:`components.block.Block` s: one law over one
declared state (:class:`components.block.State`), stepped by the generic scalar adapter
(the port view, and a typed ``step(..., h)``) and the generic array adapter (N runs at
once, the batch backend's); the player has ``values_at(t)``.
:mod:`components.catalogue` lists the blocks with their ports, parameters and timing;
:mod:`components.table` is the reference table's format and look-ahead;
:mod:`components.values` the text form of parameter values.

Nothing here imports numpy: the FMUs carry this package and must run on any Python 3.
"""

from components.contour import ContourParams, SlidingModeContour, jacobian
from components.dob import AccelerationDOB, DOBAxisParams, DOBParams
from components.friction import lugre_advance
from components.parameters import ParameterError, SignalError
from components.reference import ReferenceParams, ReferencePlayer
from components.stage import AxisParams, LinearMotorAxis, StageParams, TravelLimitError, XYStage
from components.table import TableFormatError

__all__ = [
    "AccelerationDOB",
    "AxisParams",
    "ContourParams",
    "DOBAxisParams",
    "DOBParams",
    "LinearMotorAxis",
    "ParameterError",
    "ReferenceParams",
    "ReferencePlayer",
    "SignalError",
    "SlidingModeContour",
    "StageParams",
    "TableFormatError",
    "TravelLimitError",
    "XYStage",
    "jacobian",
    "lugre_advance",
]
