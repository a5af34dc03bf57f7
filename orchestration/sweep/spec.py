"""The sweep file: reading it and the semantic pass.

The file format is documented in :mod:`orchestration.sweep`; its structure (keys, types,
the kinds of axis) is checked by the pydantic models of :mod:`orchestration.sweep.schema`.
Nothing here runs a simulation: :func:`load_sweep` and :func:`parse_sweep` then check what
depends on the project (parameters, experiments, files, every run's values with the
blocks' own checks) and have :mod:`orchestration.sweep.expand` expand the axes into
:class:`~orchestration.sweep.model.Point` s, each with its stable run id.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tomllib
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import for_role
from components.catalogue import spec as block_spec
from components.parameters import ParameterError, describe
from components.roles import CONTOUR, REFERENCE
from orchestration.engines.prerun import RunError
from orchestration.engines.run_description import check_loop
from orchestration.engines.slaves import default_parameters
from orchestration.experiments import CONTROLLERS, EXPERIMENTS, SHAPES_DIR, Controller, calibrated_parameters
from orchestration.sweep.expand import apply_axis, expand, kinds
from orchestration.sweep.model import (
    METRICS,
    Axis,
    Base,
    Point,
    Sweep,
)
from orchestration.sweep.schema import (
    COMBINE_MODES,
    TRAJECTORY_FIELDS,
    BaseCase,
    FactorsAxis,
    LogUniformAxis,
    RangeAxis,
    SweepError,
    UniformAxis,
    read_structure,
)
from orchestration.system import (
    ENABLED,
    NO_BLOCK,
    PAPER_BLOCKS,
    SystemDescriptionError,
    loop_blocks,
)
from trajectory.errors import TrajectoryError
from trajectory.pipeline import ReferenceParameters

#: The contour block's switch: the sweep's controllers set it, a file may not.
CONTOUR_ENABLED = f"{CONTOUR}.{ENABLED}"

#: Most runs one sweep may have. Each run costs about 1 KB and 1.5 ms of checking before
#: the first one starts (measured on the paper's circle), so 50 000 runs are about 50 MB
#: and 75 s; the runs themselves are hours of CPU time. Split a bigger study into sweeps.
MAX_RUNS = 50_000
__all__ = ["COMBINE_MODES", "METRICS", "TRAJECTORY_FIELDS", "Axis", "Base", "Point", "Sweep", "SweepError",
           "load_sweep", "parse_sweep"]


def load_sweep(path: str | Path) -> Sweep:
    """Read and validate a sweep file.

    Raises
    ------
    SweepError
        For a file that cannot be read or parsed, an unknown key, base, controller or
        parameter, an empty range or a bad value, naming the entry; nothing has run.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"cannot read sweep file {str(path)!r}: {exc.strerror or exc}") from exc
    except UnicodeDecodeError as exc:
        raise SweepError(f"{path}: not a TOML text file (not UTF-8 at byte {exc.start})") from exc
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: not valid TOML: {exc}") from exc
    return parse_sweep(data, base_dir=path.resolve().parent, source=path)


def parse_sweep(data: Mapping[str, Any], base_dir: Path | None = None,
                source: Path | None = None) -> Sweep:
    """A :class:`Sweep` from the parsed TOML ``data``; see :func:`load_sweep`.

    ``base_dir`` resolves relative ``image`` and ``reference`` paths (default: the
    current directory).
    """
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    file = read_structure(data)
    head = file.sweep
    controllers = head.controllers
    if not controllers:
        raise SweepError(f"[sweep] controllers must be a non-empty list of {list(CONTROLLERS)}")
    for c in controllers:
        if c not in CONTROLLERS:
            raise SweepError(f"[sweep] controllers: unknown controller {c!r}; known: {list(CONTROLLERS)}")
    if len(set(controllers)) != len(controllers):
        raise SweepError(f"[sweep] controllers repeat a name: {controllers}")
    contours = _contours(head.contour)
    step_size = float(head.step_size)
    traj_fixed = file.trajectory.model_dump(exclude_unset=True)
    bases = _parse_bases(file.base, traj_fixed, base_dir, step_size)
    fixed = file.parameters
    if CONTOUR_ENABLED in fixed:
        raise SweepError(f'[parameters] "{CONTOUR_ENABLED}": choose the controllers with '
                         "[sweep] controllers instead")
    parameters = {**calibrated_parameters(head.feedback), **_gains(head.gains, contours, base_dir),
                  **fixed}
    axes = _parse_axes(file.vary, bases, kinds(contours))
    randoms = [a for a in axes if a.random is not None]
    if randoms and head.samples < 1:
        raise SweepError(f"[vary] {randoms[0].name!r} is random: set [sweep] samples "
                         "to the number of draws (>= 1)")
    if head.samples and not randoms:
        raise SweepError("[sweep] samples is set but no [vary] entry is random (uniform, loguniform)")
    sweep = Sweep(name=head.name, description=head.description, bases=bases,
                  controllers=tuple(controllers), axes=axes, parameters=parameters,
                  backend=head.backend, order=head.order, feedback=head.feedback, combine=head.combine,
                  samples=head.samples, seed=head.seed, timeseries=head.timeseries,
                  step_size=step_size, source=source, contours=contours,
                  learn=_learn(head.learn))
    _validate_fixed(sweep, fixed)
    _validate_axes(sweep)
    _check_size(sweep)
    seen: dict[str, Point] = {}
    checked: set[Any] = set()  # the components alike in many points are checked once
    for p in expand(sweep):
        if p.run_id in seen:
            if not Controller(p.controller).contour:
                continue  # the same acceleration-only run for every value of a Contour.* axis
            raise SweepError(f"runs {seen[p.run_id].index} and {p.index} are the same run "
                             f"({dict(p.axes)}); remove the repeated value")
        seen[p.run_id] = p
        _validate_point(sweep, p, checked)
    if not seen:
        raise SweepError("the sweep has no runs")
    points = tuple(dataclasses.replace(p, index=i) for i, p in enumerate(seen.values()))
    return dataclasses.replace(sweep, points=points)


def _check_size(sweep: Sweep) -> None:
    """Refuse a sweep of more than :data:`MAX_RUNS` runs before any point is made."""
    sizes = {a.name: (sweep.samples if a.random else len(a.values)) for a in sweep.axes}
    if sweep.combine == "grid":
        draws = sweep.samples if any(a.random for a in sweep.axes) else 1
        combos = math.prod(len(a.values) for a in sweep.axes if a.random is None) * draws
    else:
        combos = max(sum(sizes.values()), 1)
    runs = len(sweep.bases) * combos * len(sweep.controllers)
    if runs > MAX_RUNS:
        biggest = max(sizes, key=sizes.get) if sizes else None
        where = f"; the largest axis is [vary] {biggest!r} with {sizes[biggest]} values" if biggest else ""
        raise SweepError(f"the sweep has {runs} runs (about {runs * 1e3 / 1e6:.0f} MB before the first "
                         f"starts), more than the {MAX_RUNS} a sweep may have{where}")


def _parse_bases(raw: Sequence[BaseCase] | None, traj_fixed: Mapping[str, Any], base_dir: Path,
                 step_size: float) -> tuple[Base, ...]:
    if raw is None:
        raise SweepError("the sweep file has no [[base]]: name at least one base case "
                         f"(experiment = one of {[e.name for e in EXPERIMENTS]}, or image = ...)")
    experiments = {e.name: e for e in EXPERIMENTS}
    bases = []
    for i, entry in enumerate(raw):
        where = f"[[base]] #{i + 1}"
        sources = [k for k in ("experiment", "image", "reference") if getattr(entry, k) is not None]
        if len(sources) != 1:
            raise SweepError(f"{where}: give exactly one of experiment, image, reference; got {sources}")
        traj_own = entry.model_dump(exclude_unset=True, include=set(TRAJECTORY_FIELDS))
        if entry.experiment is not None:
            exp = experiments.get(entry.experiment)
            if exp is None:
                raise SweepError(f"{where}: unknown experiment {entry.experiment!r}; "
                                 f"known: {sorted(experiments)}")
            image = SHAPES_DIR / exp.image
            reference = None
            traj = dict(exp.trajectory)  # the paper experiment's own fields, harmonics too
            name = entry.name or exp.name
        elif entry.image is not None:
            image = _existing(base_dir, entry.image, f"{where} image")
            reference = None
            traj = {}
            name = entry.name or image.stem
        else:
            image = None
            reference = _existing(base_dir, entry.reference, f"{where} reference")
            traj = {}
            name = entry.name or reference.stem
            if traj_own or traj_fixed:
                raise SweepError(f"{where}: a reference table fixes the trajectory; "
                                 f"remove {sorted({*traj_own, *traj_fixed})}")
        if image is not None:
            traj = {**traj, **traj_fixed, **traj_own, "sample_time": step_size}
            try:
                ReferenceParameters(**traj)
            except TrajectoryError as exc:
                raise SweepError(f"{where} ({name}): {exc}") from exc
        if not name:
            raise SweepError(f"{where}: name must be a non-empty string")
        path = image if image is not None else reference
        digest = hashlib.sha1(path.read_bytes()).hexdigest()
        bases.append(Base(name, image, reference, traj, digest))
    names = [b.name for b in bases]
    if len(set(names)) != len(names):
        raise SweepError(f"[[base]] names repeat: {names}; give each a distinct name = ...")
    return tuple(bases)


def _parse_axes(raw: Mapping[str, Any], bases: Sequence[Base],
                loop: Mapping[str, tuple[str, ...]]) -> tuple[Axis, ...]:
    axes = []
    claimed: dict[str, str] = {}
    for key, spec in raw.items():
        where = f"[vary] {key!r}"
        if spec.parameters is not None and not spec.parameters:
            raise SweepError(f"{where}: parameters must be a non-empty list of names")
        targets = tuple(_target(t, where, loop) for t in (spec.parameters or [key]))
        for t in targets:
            if t in claimed:
                raise SweepError(f"{where}: {t!r} is already varied by [vary] {claimed[t]!r}")
            claimed[t] = key
            if t == CONTOUR_ENABLED:
                raise SweepError(f"{where}: choose the controllers with [sweep] controllers instead")
            if t.startswith("trajectory.") and any(b.reference is not None for b in bases):
                raise SweepError(f"{where}: {t!r} cannot vary for a base given as a reference table")
        units = {_unit(t, loop) for t in targets}
        unit = units.pop() if len(units) == 1 else "mixed"
        if isinstance(spec, UniformAxis | LogUniformAxis):
            kind = "uniform" if isinstance(spec, UniformAxis) else "loguniform"
            low, high = (float(b) for b in getattr(spec, kind))
            if not low < high:
                raise SweepError(f"{where}: empty range: {kind} low {low!r} must be < high {high!r}")
            if kind == "loguniform" and low <= 0:
                raise SweepError(f"{where}: loguniform needs low > 0, got {low!r}")
            axes.append(Axis(key, targets, random=(kind, low, high), unit=unit))
            continue
        if isinstance(spec, RangeAxis):
            values = _range_values(spec, where)
        else:
            kind = "factors" if isinstance(spec, FactorsAxis) else "values"
            values = getattr(spec, kind)
            if not values:
                raise SweepError(f"{where}: empty range: {kind} = []")
            for i, v in enumerate(values):
                if isinstance(v, float) and not math.isfinite(v):
                    raise SweepError(f"{where}: bad value {kind}[{i}] = {v!r} (not finite)")
            dup = _repeated(values)
            if dup:
                raise SweepError(f"{where}: {kind} repeat {dup}")
        factors = isinstance(spec, FactorsAxis)
        axes.append(Axis(key, targets, tuple(values), factors=factors,
                         unit="x nominal" if factors else unit))
    return tuple(axes)


def _too_many(n: int, where: str, key: str) -> None:
    if n > MAX_RUNS:
        raise SweepError(f"{where}: {key} gives {n} values, more than the {MAX_RUNS} runs a "
                         "sweep may have")


def _range_values(spec: RangeAxis, where: str) -> list[float]:
    start, stop = float(spec.start), float(spec.stop)
    if (spec.num is None) == (spec.step is None):
        raise SweepError(f"{where}: a range needs exactly one of num and step")
    if spec.num is not None:
        num = spec.num
        if num < 0:
            raise SweepError(f"{where}: bad value num = {num!r} (a whole number >= 1)")
        if num == 0:
            raise SweepError(f"{where}: empty range: num = 0")
        _too_many(num, where, f"num = {num}")
        if num > 1 and start == stop:
            raise SweepError(f"{where}: empty range: start == stop = {start!r} with num = {num}")
        if spec.spacing == "log":
            if start <= 0 or stop <= 0:
                raise SweepError(f"{where}: spacing = 'log' needs start and stop > 0")
            return [float(v) for v in np.geomspace(start, stop, num)]
        return [float(v) for v in np.linspace(start, stop, num)]
    step = spec.step
    if step <= 0:
        raise SweepError(f"{where}: bad value step = {step!r} (a positive number)")
    if spec.spacing == "log":
        raise SweepError(f"{where}: spacing = 'log' goes with num, not step")
    if stop < start:
        raise SweepError(f"{where}: empty range: stop {stop!r} < start {start!r}")
    n = math.floor((stop - start) / step * (1 + 1e-12)) + 1
    _too_many(n, where, f"step = {step!r} from {start!r} to {stop!r}")
    return [start + i * step for i in range(n)]


def _target(name: str, where: str, loop: Mapping[str, tuple[str, ...]]) -> str:
    if name in TRAJECTORY_FIELDS:
        return f"trajectory.{name}"
    if name.startswith("trajectory."):
        if name.split(".", 1)[1] not in TRAJECTORY_FIELDS:
            raise SweepError(f"{where}: unknown trajectory field {name!r}; known: "
                             f"{sorted(TRAJECTORY_FIELDS)}")
        return name
    comp_name, _, pname = name.partition(".")
    names = list(loop)
    if comp_name not in names:
        raise SweepError(f"{where}: unknown parameter {name!r}: no component {comp_name!r} "
                         f"(components: {names}; trajectory fields: {sorted(TRAJECTORY_FIELDS)})")
    for kind in loop[comp_name]:  # a parameter of every block the component may be
        known = default_parameters(kind)
        if pname not in known:
            raise SweepError(f"{where}: unknown parameter {name!r}; {comp_name} ({kind}) has: "
                             f"{', '.join(sorted(known))}")
    return name


def _unit(target: str, loop: Mapping[str, tuple[str, ...]]) -> str:
    group, _, pname = target.partition(".")
    if group == "trajectory":
        return TRAJECTORY_FIELDS[pname]
    kind = loop[group][0]
    return {p.name: p.unit for p in describe(block_spec(kind).defaults())}.get(pname, "1")


def _check_parameters(params: Mapping[str, Any], contour: bool,
                      block: str | None = None, checked: set[Any] | None = None) -> None:
    """Names, types and domains of every component's parameters (raises on the first bad one),
    in the loop with ``block`` in the contour role (None: the paper's): the run
    description's checks of the loop (:func:`~orchestration.engines.run_description.check_loop`),
    before the tables exist."""
    check_loop(contour, None if block is None else {CONTOUR: block}, params, checked)


def _gains(name: str | None, contours: Sequence[str | None], base_dir: Path) -> dict[str, Any]:
    """``[sweep] gains``: the gains file's values (before ``[parameters]``), for the sweep's
    one contour block (the paper's by default), or a file of the acceleration controller
    alone (its Kp, Kv, for every run). A block's name (or ``none``) is its shipped gains
    file, as ``--gains NAME`` (:func:`orchestration.tuning.gains.resolve`); a path is
    relative to the sweep file's folder."""
    if name is None:
        return {}
    from orchestration.tuning.gains import NO_BLOCK as BASELINE
    from orchestration.tuning.gains import GainsError, parameters_for, read, shipped

    path = shipped().get(name) or (Path(name) if Path(name).is_absolute() else base_dir / name)
    try:
        if read(path).tune.block == BASELINE:
            return parameters_for(path, BASELINE)
        if len(contours) != 1:
            raise SweepError(f"[sweep] gains: the file {path} is for one block, the sweep's "
                             f"contour is an axis over {len(contours)} blocks")
        return parameters_for(path, contours[0] or PAPER_BLOCKS[CONTOUR])
    except GainsError as exc:
        raise SweepError(f"[sweep] gains: {exc}") from None


def _learn(name: str | None) -> str | None:
    """``[sweep] learn``: the Reference role's learning block (``none``: none), checked to
    fit the role; it plays each run's reference (``orchestration.system.played_parameters``)."""
    if name is None or name == NO_BLOCK:
        return None
    try:
        loop_blocks({REFERENCE: name})
    except SystemDescriptionError as exc:
        raise SweepError(f"[sweep] learn: {exc}") from exc
    return name


def _contours(names: list[str] | None) -> tuple[str | None, ...]:
    """``[sweep] contour``: the blocks of the contour role, each checked to fit it."""
    if names is None:
        return (None,)
    if not names or len(set(names)) != len(names):
        raise SweepError(f"[sweep] contour must name blocks of the contour role once each, "
                         f"got {names}; known: {list(for_role(CONTOUR))}")
    for name in names:
        if name == NO_BLOCK:
            raise SweepError(f"[sweep] contour: {NO_BLOCK!r} leaves the contour runs without a "
                             f"contour controller; list only the acceleration controller in "
                             f"[sweep] controllers instead")
        try:
            loop_blocks({CONTOUR: name})
        except SystemDescriptionError as exc:
            raise SweepError(f"[sweep] contour: {exc}") from exc
    return tuple(names)


def _validate_fixed(sweep: Sweep, fixed: Mapping[str, Any]) -> None:
    for key, value in fixed.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise SweepError(f'[parameters] "{key}": bad value {value!r} (not finite)')
        try:
            _target(key, f'[parameters] "{key}"', kinds(sweep.contours))
            for block in sweep.contours:
                _check_parameters({**calibrated_parameters(sweep.feedback), key: value}, True,
                                  block)
        except (SystemDescriptionError, ParameterError, RunError) as exc:
            raise SweepError(f'[parameters] "{key}" = {value!r}: {exc}') from exc


def _validate_axes(sweep: Sweep) -> None:
    """Each value of each axis alone on each base, so an error names its entry."""
    for axis in sweep.axes:
        if axis.random is not None:
            _, low, high = axis.random
            values, label = (low, high), ("low", "high")
        else:
            values, label = axis.values, ("factors" if axis.factors else "values",) * len(axis.values)
        for i, value in enumerate(values):
            entry = f"{label[i]}" if axis.random else f"{label[i]}[{i}]"
            for base, block in ((b, c) for b in sweep.bases for c in sweep.contours):
                params, traj = dict(sweep.parameters), dict(base.trajectory)
                apply_axis(sweep, base, axis, value, params, traj, block)
                try:
                    _check_parameters(params, True, block)
                    if base.image is not None:
                        ReferenceParameters(**traj)
                except (SystemDescriptionError, ParameterError, RunError, TrajectoryError) as exc:
                    raise SweepError(f"[vary] {axis.name!r}: bad value {entry} = {value!r} "
                                     f"(base {base.name}): {exc}") from exc


def _validate_point(sweep: Sweep, p: Point, checked: set[Any] | None = None) -> None:
    try:
        _check_parameters(p.parameters, Controller(p.controller).contour, p.contour, checked)
        if p.image is not None:
            ReferenceParameters(**p.trajectory)
    except (SystemDescriptionError, ParameterError, RunError, TrajectoryError) as exc:
        block = "" if p.contour is None else f", {p.contour}"
        raise SweepError(f"run {p.index} ({p.base}, {p.controller}{block}, {dict(p.axes)}): "
                         f"{exc}") from exc


# small helpers


def _repeated(values: Sequence[Any]) -> list[Any]:
    """The values listed more than once (``1`` and ``1.0`` differ: they make different runs)."""
    counts = Counter((type(v).__name__, v) for v in values)
    return [v for (_, v), n in counts.items() if n > 1]


def _existing(base_dir: Path, value: str, where: str) -> Path:
    if not value:
        raise SweepError(f"{where} must be a path, got {value!r}")
    path = Path(value)
    path = path if path.is_absolute() else (base_dir / path)
    if not path.is_file():
        raise SweepError(f"{where}: no file {str(path)!r}")
    return path.resolve()
