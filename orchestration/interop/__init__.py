"""SSP 1.0 export, reading and running (:mod:`orchestration.interop.ssp` with ``ssp_write``,
``ssp_read``, ``ssp_run``).

What these modules share with the foreign engines (libcosim, the container FMU) -- the
errors, the experiment times, archives, the player's results -- is
:mod:`orchestration.engines.foreign`, re-exported here.
"""

from orchestration.engines.foreign import (
    FOREIGN_MODE,
    LOOK_AHEAD,
    ExperimentTimes,
    InteropError,
    check_parameters,
    open_archive,
    player_results,
)

__all__ = ["FOREIGN_MODE", "LOOK_AHEAD", "ExperimentTimes", "InteropError", "check_parameters",
           "open_archive", "player_results"]
