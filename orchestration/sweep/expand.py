"""The expansion of a sweep's axes into its :class:`~orchestration.sweep.model.Point` s, each
with its stable run id, and the nominal value of every target (what ``factors`` multiply).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from components.roles import CONTOUR
from orchestration.engines.slaves import default_parameters
from orchestration.experiments import Controller
from orchestration.sweep.model import Axis, Base, Point, Sweep, digest
from orchestration.sweep.schema import (
    SweepError,
)
from orchestration.system import PAPER_COMPONENTS
from trajectory.pipeline import ReferenceParameters


def kinds(contours: Sequence[str | None]) -> dict[str, tuple[str, ...]]:
    """The blocks each component of a sweep's loop may be: the paper's, and for the contour
    role the blocks ``[sweep] contour`` names (its parameters must be theirs)."""
    out = {name: (kind,) for name, kind in PAPER_COMPONENTS.items()}
    named = tuple(c for c in contours if c is not None)
    if named:
        out[CONTOUR] = named
    return out


def nominal(sweep: Sweep, base: Base, target: str, block: str | None = None) -> Any:
    """The value of ``target`` in ``base`` before any axis applies (``block``: the contour
    role's block of the run, None for the paper's)."""
    group, _, pname = target.partition(".")
    if group == "trajectory":
        if pname in base.trajectory:
            return base.trajectory[pname]
        return getattr(ReferenceParameters(size=1.0), pname)
    if target in sweep.parameters:
        return sweep.parameters[target]
    kind = block if group == CONTOUR and block is not None else PAPER_COMPONENTS[group]
    return default_parameters(kind)[pname]


def apply_axis(sweep: Sweep, base: Base, axis: Axis, value: Any, params: dict[str, Any],
               traj: dict[str, Any], block: str | None = None) -> None:
    """Set ``axis``'s targets to ``value`` (times their nominal for ``factors``) in ``params`` / ``traj``."""
    for t in axis.targets:
        v = value
        if axis.factors:
            nom = nominal(sweep, base, t, block)
            if isinstance(nom, bool) or not isinstance(nom, int | float):
                raise SweepError(f"[vary] {axis.name!r}: factors need a numeric nominal value; "
                                 f"{t} is {nom!r}")
            v = nom * value
            if isinstance(nom, int) and not isinstance(nom, bool):
                if abs(v - round(v)) > 1e-9:
                    raise SweepError(f"[vary] {axis.name!r}: factor {value!r} gives {t} = {v!r}, "
                                     "not a whole number")
                v = round(v)
        group, _, pname = t.partition(".")
        if group == "trajectory":
            traj[pname] = v
        else:
            params[t] = v


def expand(sweep: Sweep) -> Iterator[Point]:
    """Every point of ``sweep`` (before duplicates are dropped and indices renumbered)."""
    rng = np.random.default_rng(sweep.seed)
    grid = [a for a in sweep.axes if a.random is None]
    randoms = [a for a in sweep.axes if a.random is not None]

    def draw(axis: Axis, n: int) -> list[float]:
        kind, low, high = axis.random
        if kind == "uniform":
            return [float(v) for v in rng.uniform(low, high, n)]
        return [float(v) for v in np.exp(rng.uniform(math.log(low), math.log(high), n))]

    combos: list[dict[str, Any]]
    if sweep.combine == "grid":
        draws = {a.name: draw(a, sweep.samples) for a in randoms}
        random_rows = [{a.name: draws[a.name][i] for a in randoms} for i in range(sweep.samples)] or [{}]
        combos = [{**dict(zip([a.name for a in grid], vals, strict=True)), **r}
                  for vals in itertools.product(*(a.values for a in grid)) for r in random_rows]
    else:
        combos = []
        for a in sweep.axes:
            values = a.values if a.random is None else draw(a, sweep.samples)
            combos.extend({a.name: v} for v in values)
        if not combos:
            combos = [{}]
    axes = {a.name: a for a in sweep.axes}
    index = 0
    for base in sweep.bases:
        for combo in combos:
            for controller in sweep.controllers:
                # one contour run per block of the contour role; the acceleration-only run
                # is the same for every block
                blocks = sweep.contours if Controller(controller).contour else (None,)
                for block in blocks:
                    params = dict(sweep.parameters)
                    if block is None and sweep.contours != (None,):
                        # the paper's block in an acceleration-only run: the contour
                        # parameters of the file are the named blocks'
                        params = {k: v for k, v in params.items()
                                  if k.partition(".")[0] != CONTOUR}
                    traj = dict(base.trajectory)
                    # an acceleration-only run is the same for every value of a Contour.* axis
                    active = {name: value for name, value in combo.items()
                              if Controller(controller).contour or not axes[name].contour_only}
                    for name, value in active.items():
                        apply_axis(sweep, base, axes[name], value, params, traj, block)
                    yield _point(sweep, base, index, controller, active, params, traj, block)
                    index += 1


def _point(sweep: Sweep, base: Base, index: int, controller: str, combo: Mapping[str, Any],
           params: Mapping[str, Any], traj: Mapping[str, Any], contour: str | None = None) -> Point:
    traj_identity = {"digest": base.digest, "kind": "image" if base.image else "reference",
                     "trajectory": dict(sorted(traj.items()))}
    traj_key = digest(traj_identity)
    identity = {"trajectory": traj_key, "controller": controller,
                "parameters": dict(sorted(params.items())), "backend": sweep.backend,
                "order": sweep.order, "step_size": sweep.step_size}
    if contour is not None:  # the paper's block keeps the run ids sweeps had before roles
        identity["contour"] = contour
    if sweep.learn is not None:  # no learning keeps the run ids sweeps had before it
        identity["learn"] = sweep.learn
    return Point(index=index, run_id=digest(identity), base=base.name, controller=controller,
                 axes=dict(combo), parameters=dict(params), trajectory=dict(traj),
                 image=str(base.image) if base.image else None,
                 reference=str(base.reference) if base.reference else None,
                 trajectory_key=traj_key, contour=contour, learn=sweep.learn)
