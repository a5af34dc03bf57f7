"""Constraint (a) of ``docs/tuning.md`` from the linearization, for a generation of candidates.

:func:`linearized_constraints` linearizes every candidate's loop at the nominal plant and
the four corners of the robustness box, at each path direction
(:func:`orchestration.tuning.linearize.linearize`, one batch), and computes the |S| peaks
of every plant where the loop is stable at once (:func:`~orchestration.tuning.constraints.
sensitivity_peaks`).  With a Dask client, :class:`LinearizationShare` splits that work
between the cluster and this process (:meth:`orchestration.tuning.tune.Problem.
evaluate_gains`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from components.roles import CONTOUR
from orchestration.system import NO_BLOCK
from orchestration.tuning import constraints as limits
from orchestration.tuning.linearize import linearize


@dataclass
class LinearizationShare:
    """How a generation's linearization is split when a Dask client is given: the cluster
    linearizes the first candidates while this process runs the generation's batch, then
    this process linearizes the rest (:attr:`here`, a fraction), so that both finish
    together.  Each candidate's constraints are its own (its loops are linearized and
    their |S| peaks computed each on its own, the same bits in any batch), so the split
    changes when the numbers come, not which.

    :meth:`learn` sets the fraction from a generation's measured times: the batch ``S`` and
    the seconds a candidate's linearization takes here (``r_h``) and on the cluster
    (``r_c``, measured there), both ends finishing together when
    :math:`S + r_h k = r_c (n - k)`."""

    here: float = 0.0

    def split(self, n: int) -> int:
        """The number of the ``n`` candidates to linearize here."""
        return min(n, max(0, round(self.here * n)))

    def learn(self, n: int, n_here: int, batch_s: float, here_s: float, there_s: float) -> None:
        """The fraction for the next generation from this one's times [s]."""
        rate_there = there_s / (n - n_here) if n > n_here else None
        rate_here = here_s / n_here if n_here else rate_there
        rate_there = rate_here if rate_there is None else rate_there
        if not rate_here or not rate_there:
            return
        k = (rate_there * n - batch_s) / (rate_here + rate_there)
        self.here = min(1.0, max(0.0, k / n))


def timed(function: Callable[..., Any], *args: Any) -> tuple[Any, float]:
    """``function(*args)`` and the seconds it took (where it ran)."""
    start = time.perf_counter()
    return function(*args), time.perf_counter() - start


def linearized_constraints(block: str | None, base: Mapping[str, Any],
                           gains: Sequence[Mapping[str, float]]
                           ) -> list[tuple[dict[str, tuple[float, float, str]], dict[str, float],
                                           dict[str, float]]]:
    """(a) from the linearization of each candidate (a loop that has one): ``(constraints,
    unused states, |S| peak per plant)``.

    Every candidate at the nominal plant and the four corners, at each path direction (one
    for the per-axis loop), in one batch; the |S| peaks of every plant at which the loop is
    stable at once (``docs/tuning.md`` Changes 9: (a.1) at the nominal plant and the four
    corners, the worst counting; an unstable plant's peak is infinite).  The states the
    loop does not use (Changes 4) are listed with their poles."""
    blocks = {CONTOUR: NO_BLOCK if block is None else block}
    directions = (0.0,) if block is None else limits.DIRECTIONS
    nd, plants = len(directions), limits.PLANTS
    configs = []
    for g in gains:
        p = {**base, **g}
        for plant in (p, *limits.corners(p)):
            configs += [(plant, theta) for theta in directions]
    loops = linearize(configs, blocks=blocks) if configs else []
    per = len(plants) * nd
    radius = [max(L.spectral_radius for L in loops[i * per:(i + 1) * per])
              for i in range(len(gains))]
    # the groups (candidate, plant) stable at every direction: their |S| peaks at once
    groups = [(i, k) for i in range(len(gains)) for k in range(len(plants))]
    stable = [(i, k) for i, k in groups
              if all(L.spectral_radius < 1.0 for L in loops[i * per + k * nd:i * per + (k + 1) * nd])]
    peaks = iter(limits.sensitivity_peaks(
        [L for i, k in stable for L in loops[i * per + k * nd:i * per + (k + 1) * nd]]))
    peak = dict.fromkeys(groups, math.inf)
    for g in stable:
        peak[g] = max(next(peaks) for _ in directions)
    out = []
    for i in range(len(gains)):
        each = {label: peak[(i, k)] for k, label in enumerate(plants)}
        out.append(({"sensitivity_peak": (max(each.values()), limits.S_PEAK_MAX, "1"),
                     "corner_spectral_radius": (radius[i], 1.0, "1")},
                    limits.unused_states(loops[i * per:(i + 1) * per]), each))
    return out
