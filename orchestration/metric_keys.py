"""The names and unit of the run metrics, standard library only.

One place for the keys every summary, sweep table and leaderboard uses
(``mean_abs_e_n_um``), so the command line can name them without loading numpy; the
metrics themselves are computed by :mod:`orchestration.results.metrics`.
"""

from __future__ import annotations

#: The error signals a run is judged by: the Eq. 24 estimates and the true contour error.
ERROR_SIGNALS = ("e_n", "e_t", "e_contour")
#: The Eq. 24 estimates, recorded from the contour block or computed from the reference frame.
ESTIMATES = ("e_n", "e_t")
#: The unit of the error metrics: um per m.
UM = 1e6
#: The statistics of each error signal.
STATS = ("mean_abs", "rms", "max_abs")


def metric_key(stat: str, signal: str) -> str:
    """The name of a metric, ``mean_abs_e_n_um``: statistic, signal, unit (um)."""
    return f"{stat}_{signal}_um"


#: Every error metric's key, signal by signal (the columns of a sweep's results).
METRIC_KEYS = tuple(metric_key(stat, s) for s in ERROR_SIGNALS for stat in STATS)
