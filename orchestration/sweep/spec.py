"""The sweep file: the dataclasses, parsing, validation and expansion into points.

The file format is documented in :mod:`orchestration.sweep`.  Nothing here runs a
simulation: :func:`load_sweep` and :func:`parse_sweep` check every run's parameters and
expand the axes into :class:`Point` s, each with its stable run id.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from collections import Counter
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from components.catalogue import SAMPLE_PERIOD
from components.catalogue import spec as block_spec
from components.parameters import ParameterError, describe, with_values
from orchestration.experiments import (
    CONTROLLERS,
    EXPERIMENTS,
    FRICTION_SCALE,
    SHAPES_DIR,
    calibrated_parameters,
)
from orchestration.metrics import ERROR_SIGNALS
from orchestration.run import BACKENDS
from orchestration.slaves import default_parameters
from orchestration.system import EXECUTION_MODES, SystemDescriptionError, paper_system
from trajectory.errors import TrajectoryError
from trajectory.pipeline import ReferenceParameters

#: Trajectory fields an axis may vary (see :class:`trajectory.pipeline.ReferenceParameters`).
TRAJECTORY_FIELDS = {"feed": "m/s", "size": "m", "harmonics": "1", "laps": "1",
                     "max_accel": "m/s^2", "max_jerk": "m/s^3"}
#: Columns of the metrics in ``results.csv`` (um, from :func:`orchestration.metrics.summarize`).
METRICS = tuple(f"{stat}_{sig}_um" for sig in ERROR_SIGNALS for stat in ("mean_abs", "rms", "max_abs"))
COMBINE_MODES = ("grid", "one-at-a-time")

_SWEEP_KEYS = {"name", "description", "controllers", "backend", "order", "feedback", "combine",
               "samples", "seed", "timeseries", "step_size"}
_TOP_KEYS = {"sweep", "base", "trajectory", "parameters", "vary"}
_BASE_KEYS = {"experiment", "name", "image", "reference", *TRAJECTORY_FIELDS}
_AXIS_KEYS = {"parameters", "values", "factors", "start", "stop", "num", "step", "spacing",
              "uniform", "loguniform"}


class SweepError(ValueError):
    """A sweep file or sweep run is invalid; the message names the entry."""


@dataclass(frozen=True)
class Base:
    """One base case: a shape image with its trajectory fields, or a reference table.

    Attributes
    ----------
    name : str
        Name in the results table (``circle``).
    image, reference : Path or None
        Exactly one is set.
    trajectory : dict
        Keyword arguments of :func:`trajectory.pipeline.generate_reference` (SI units).
    digest : str
        SHA-1 of the image or table bytes, part of every run id.
    """

    name: str
    image: Path | None
    reference: Path | None
    trajectory: Mapping[str, Any]
    digest: str


@dataclass(frozen=True)
class Axis:
    """One swept quantity.

    Attributes
    ----------
    name : str
        Its column in the results table.
    targets : tuple of str
        ``"Plant.M.x"`` or ``"trajectory.feed"``; all move together.
    values : tuple
        Grid values (or factors); empty for a random axis.
    factors : bool
        ``values`` multiply each target's nominal value.
    random : tuple or None
        ``("uniform" | "loguniform", low, high)``.
    unit : str
    """

    name: str
    targets: tuple[str, ...]
    values: tuple[Any, ...] = ()
    factors: bool = False
    random: tuple[str, float, float] | None = None
    unit: str = "1"

    @property
    def label(self) -> str:
        """Axis label for plots and tables, with its unit (mm/s and mm for feed and size)."""
        return f"{self.name} [{display_scale(self)[1]}]"


def display_scale(axis: Axis) -> tuple[float, str]:
    """Factor and unit to show an axis with: mm/s for speeds, mm for lengths, else SI."""
    if axis.factors:
        return 1.0, "x nominal"
    return {"m/s": (1e3, "mm/s"), "m": (1e3, "mm")}.get(axis.unit, (1.0, axis.unit))


@dataclass(frozen=True)
class Point:
    """One run of a sweep, everything a worker needs (small and picklable)."""

    index: int
    run_id: str
    base: str
    controller: str
    axes: Mapping[str, Any]
    parameters: Mapping[str, Any]
    trajectory: Mapping[str, Any]
    image: str | None
    reference: str | None
    trajectory_key: str


@dataclass(frozen=True)
class Sweep:
    """A parsed and validated sweep (see :mod:`orchestration.sweep` for the file format)."""

    name: str
    description: str
    bases: tuple[Base, ...]
    controllers: tuple[str, ...]
    axes: tuple[Axis, ...]
    parameters: Mapping[str, Any]
    backend: str = "fmi"
    order: str = "gauss-seidel"
    feedback: str = "parallel"
    combine: str = "grid"
    samples: int = 0
    seed: int = 0
    timeseries: bool = False
    step_size: float = SAMPLE_PERIOD
    source: Path | None = None
    points: tuple[Point, ...] = field(default=(), repr=False)

    @property
    def columns(self) -> list[str]:
        """Columns of ``results.csv``."""
        return ["run_id", "index", "base", "controller", *(a.name for a in self.axes),
                "feed_mm_s", "size_mm", *METRICS, "steps", "simulated_time_s", "wall_time_s",
                "status", "error", "warning", "worker", "finished_at"]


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
    _no_unknown("the sweep file", data, _TOP_KEYS)
    head = _table(data, "sweep")
    _no_unknown("[sweep]", head, _SWEEP_KEYS)
    name = _string(head, "name", "sweep", "[sweep]")
    description = _string(head, "description", "", "[sweep]")
    backend = _choice(head, "backend", BACKENDS, "fmi")
    order = _choice(head, "order", EXECUTION_MODES, "gauss-seidel")
    feedback = _choice(head, "feedback", tuple(FRICTION_SCALE), "parallel")
    combine = _choice(head, "combine", COMBINE_MODES, "grid")
    controllers = head.get("controllers", list(CONTROLLERS))
    if isinstance(controllers, str):
        controllers = [controllers]
    if not isinstance(controllers, list) or not controllers:
        raise SweepError(f"[sweep] controllers must be a non-empty list of {list(CONTROLLERS)}, "
                         f"got {controllers!r}")
    for c in controllers:
        if c not in CONTROLLERS:
            raise SweepError(f"[sweep] controllers: unknown controller {c!r}; known: {list(CONTROLLERS)}")
    if len(set(controllers)) != len(controllers):
        raise SweepError(f"[sweep] controllers repeat a name: {controllers}")
    samples = _integer(head, "samples", 0, "[sweep]", minimum=0)
    seed = _integer(head, "seed", 0, "[sweep]", minimum=0)
    timeseries = head.get("timeseries", False)
    if not isinstance(timeseries, bool):
        raise SweepError(f"[sweep] timeseries must be true or false, got {timeseries!r}")
    step_size = head.get("step_size", SAMPLE_PERIOD)
    if not _is_number(step_size) or step_size <= 0:
        raise SweepError(f"[sweep] step_size must be a positive number of seconds, got {step_size!r}")

    traj_fixed = _table(data, "trajectory")
    for key in traj_fixed:
        if key not in TRAJECTORY_FIELDS:
            raise SweepError(f"[trajectory] unknown field {key!r}; known: {sorted(TRAJECTORY_FIELDS)}")
    bases = _parse_bases(data.get("base"), traj_fixed, base_dir, float(step_size))
    fixed = _table(data, "parameters")
    if "Contour.enabled" in fixed:
        raise SweepError('[parameters] "Contour.enabled": choose the controllers with '
                         "[sweep] controllers instead")
    parameters = {**calibrated_parameters(feedback), **fixed}
    axes = _parse_axes(_table(data, "vary"), bases)
    randoms = [a for a in axes if a.random is not None]
    if randoms and samples < 1:
        raise SweepError(f"[vary] {randoms[0].name!r} is random: set [sweep] samples "
                         "to the number of draws (>= 1)")
    if samples and not randoms:
        raise SweepError("[sweep] samples is set but no [vary] entry is random (uniform, loguniform)")
    sweep = Sweep(name=name, description=description, bases=bases, controllers=tuple(controllers),
                  axes=axes, parameters=parameters, backend=backend, order=order, feedback=feedback,
                  combine=combine, samples=samples, seed=seed, timeseries=timeseries,
                  step_size=float(step_size), source=source)
    _validate_fixed(sweep, fixed)
    _validate_axes(sweep)
    points = tuple(_expand(sweep))
    if not points:
        raise SweepError("the sweep has no runs")
    seen: dict[str, Point] = {}
    for p in points:
        if p.run_id in seen:
            raise SweepError(f"runs {seen[p.run_id].index} and {p.index} are the same run "
                             f"({dict(p.axes)}); remove the repeated value")
        seen[p.run_id] = p
        _validate_point(sweep, p)
    return dataclasses.replace(sweep, points=points)


def _parse_bases(raw: Any, traj_fixed: Mapping[str, Any], base_dir: Path,
                 step_size: float) -> tuple[Base, ...]:
    if raw is None:
        raise SweepError("the sweep file has no [[base]]: name at least one base case "
                         f"(experiment = one of {[e.name for e in EXPERIMENTS]}, or image = ...)")
    if isinstance(raw, Mapping):
        raw = [raw]
    if not isinstance(raw, list):
        raise SweepError(f"[[base]] must be tables, got {raw!r}")
    experiments = {e.name: e for e in EXPERIMENTS}
    bases = []
    for i, entry in enumerate(raw):
        where = f"[[base]] #{i + 1}"
        if not isinstance(entry, Mapping):
            raise SweepError(f"{where} must be a table, got {entry!r}")
        _no_unknown(where, entry, _BASE_KEYS)
        sources = [k for k in ("experiment", "image", "reference") if k in entry]
        if len(sources) != 1:
            raise SweepError(f"{where}: give exactly one of experiment, image, reference; got {sources}")
        traj_own = {k: entry[k] for k in TRAJECTORY_FIELDS if k in entry}
        if "experiment" in entry:
            exp = experiments.get(entry["experiment"])
            if exp is None:
                raise SweepError(f"{where}: unknown experiment {entry['experiment']!r}; "
                                 f"known: {sorted(experiments)}")
            image = SHAPES_DIR / exp.image
            reference = None
            traj = {"size": exp.size, "feed": exp.feed, "laps": exp.laps}
            name = entry.get("name", exp.name)
        elif "image" in entry:
            image = _existing(base_dir, entry["image"], f"{where} image")
            reference = None
            traj = {}
            name = entry.get("name", image.stem)
        else:
            image = None
            reference = _existing(base_dir, entry["reference"], f"{where} reference")
            traj = {}
            name = entry.get("name", reference.stem)
            if traj_own or traj_fixed:
                raise SweepError(f"{where}: a reference table fixes the trajectory; "
                                 f"remove {sorted({*traj_own, *traj_fixed})}")
        if image is not None:
            traj = {**traj, **traj_fixed, **traj_own, "sample_time": step_size}
            try:
                ReferenceParameters(**traj)
            except TrajectoryError as exc:
                raise SweepError(f"{where} ({name}): {exc}") from exc
        if not isinstance(name, str) or not name:
            raise SweepError(f"{where}: name must be a non-empty string, got {name!r}")
        path = image if image is not None else reference
        digest = hashlib.sha1(path.read_bytes()).hexdigest()
        bases.append(Base(name, image, reference, traj, digest))
    names = [b.name for b in bases]
    if len(set(names)) != len(names):
        raise SweepError(f"[[base]] names repeat: {names}; give each a distinct name = ...")
    return tuple(bases)


def _parse_axes(raw: Mapping[str, Any], bases: Sequence[Base]) -> tuple[Axis, ...]:
    axes = []
    claimed: dict[str, str] = {}
    for key, spec in raw.items():
        where = f"[vary] {key!r}"
        if isinstance(spec, list):
            spec = {"values": spec}
        if not isinstance(spec, Mapping):
            raise SweepError(f"{where} must be a list of values or a table, got {spec!r}")
        _no_unknown(where, spec, _AXIS_KEYS)
        if "parameters" in spec:
            targets = spec["parameters"]
            if isinstance(targets, str):
                targets = [targets]
            if not isinstance(targets, list) or not targets:
                raise SweepError(f"{where}: parameters must be a non-empty list of names, got {targets!r}")
        else:
            targets = [key]
        targets = tuple(_target(t, where) for t in targets)
        for t in targets:
            if t in claimed:
                raise SweepError(f"{where}: {t!r} is already varied by [vary] {claimed[t]!r}")
            claimed[t] = key
            if t == "Contour.enabled":
                raise SweepError(f"{where}: choose the controllers with [sweep] controllers instead")
            if t.startswith("trajectory.") and any(b.reference is not None for b in bases):
                raise SweepError(f"{where}: {t!r} cannot vary for a base given as a reference table")
        unit = _unit(targets[0]) if len({_unit(t) for t in targets}) == 1 else "mixed"
        kinds = [k for k in ("values", "factors", "start", "uniform", "loguniform") if k in spec]
        if len(kinds) != 1:
            raise SweepError(f"{where}: give exactly one of values, factors, start/stop "
                             f"(with num or step), uniform, loguniform; got {kinds or sorted(spec)}")
        kind = kinds[0]
        if kind in ("uniform", "loguniform"):
            bounds = spec[kind]
            if (not isinstance(bounds, list) or len(bounds) != 2
                    or not all(_is_number(b) for b in bounds)):
                raise SweepError(f"{where}: {kind} must be [low, high] numbers, got {bounds!r}")
            low, high = float(bounds[0]), float(bounds[1])
            if not low < high:
                raise SweepError(f"{where}: empty range: {kind} low {low!r} must be < high {high!r}")
            if kind == "loguniform" and low <= 0:
                raise SweepError(f"{where}: loguniform needs low > 0, got {low!r}")
            axes.append(Axis(key, targets, random=(kind, low, high), unit=unit))
            continue
        if kind == "start":
            values = _range_values(spec, where)
        else:
            values = spec[kind]
            if not isinstance(values, list):
                raise SweepError(f"{where}: {kind} must be a list, got {values!r}")
            if not values:
                raise SweepError(f"{where}: empty range: {kind} = []")
            for i, v in enumerate(values):
                if isinstance(v, float) and not math.isfinite(v):
                    raise SweepError(f"{where}: bad value {kind}[{i}] = {v!r} (not finite)")
                if kind == "factors" and not _is_number(v):
                    raise SweepError(f"{where}: bad value factors[{i}] = {v!r} (not a number)")
            dup = _repeated(values)
            if dup:
                raise SweepError(f"{where}: {kind} repeat {dup}")
        axes.append(Axis(key, targets, tuple(values), factors=kind == "factors",
                         unit="x nominal" if kind == "factors" else unit))
    return tuple(axes)


def _range_values(spec: Mapping[str, Any], where: str) -> list[float]:
    for k in ("start", "stop"):
        if k not in spec:
            raise SweepError(f"{where}: a range needs start and stop")
        if not _is_number(spec[k]):
            raise SweepError(f"{where}: bad value {k} = {spec[k]!r} (not a finite number)")
    start, stop = float(spec["start"]), float(spec["stop"])
    if ("num" in spec) == ("step" in spec):
        raise SweepError(f"{where}: a range needs exactly one of num and step")
    spacing = spec.get("spacing", "linear")
    if spacing not in ("linear", "log"):
        raise SweepError(f"{where}: bad value spacing = {spacing!r}; use 'linear' or 'log'")
    if "num" in spec:
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 0:
            raise SweepError(f"{where}: bad value num = {num!r} (a whole number >= 1)")
        if num == 0:
            raise SweepError(f"{where}: empty range: num = 0")
        if num > 1 and start == stop:
            raise SweepError(f"{where}: empty range: start == stop = {start!r} with num = {num}")
        if spacing == "log":
            if start <= 0 or stop <= 0:
                raise SweepError(f"{where}: spacing = 'log' needs start and stop > 0")
            return [float(v) for v in np.geomspace(start, stop, num)]
        return [float(v) for v in np.linspace(start, stop, num)]
    step = spec["step"]
    if not _is_number(step) or step <= 0:
        raise SweepError(f"{where}: bad value step = {step!r} (a positive number)")
    if spacing == "log":
        raise SweepError(f"{where}: spacing = 'log' goes with num, not step")
    if stop < start:
        raise SweepError(f"{where}: empty range: stop {stop!r} < start {start!r}")
    n = math.floor((stop - start) / step * (1 + 1e-12)) + 1
    return [start + i * step for i in range(n)]


def _target(name: Any, where: str) -> str:
    if not isinstance(name, str):
        raise SweepError(f"{where}: parameter names are strings, got {name!r}")
    if name in TRAJECTORY_FIELDS:
        return f"trajectory.{name}"
    if name.startswith("trajectory."):
        if name.split(".", 1)[1] not in TRAJECTORY_FIELDS:
            raise SweepError(f"{where}: unknown trajectory field {name!r}; known: "
                             f"{sorted(TRAJECTORY_FIELDS)}")
        return name
    system = paper_system()
    comp_name, _, pname = name.partition(".")
    names = [c.name for c in system.components]
    if comp_name not in names:
        raise SweepError(f"{where}: unknown parameter {name!r}: no component {comp_name!r} "
                         f"(components: {names}; trajectory fields: {sorted(TRAJECTORY_FIELDS)})")
    known = default_parameters(system.component(comp_name).kind)
    if pname not in known:
        raise SweepError(f"{where}: unknown parameter {name!r}; {comp_name} has: "
                         f"{', '.join(sorted(known))}")
    return name


def _unit(target: str) -> str:
    group, _, pname = target.partition(".")
    if group == "trajectory":
        return TRAJECTORY_FIELDS[pname]
    kind = paper_system().component(group).kind
    return {p.name: p.unit for p in describe(block_spec(kind).defaults())}.get(pname, "1")


def nominal(sweep: Sweep, base: Base, target: str) -> Any:
    """The value of ``target`` in ``base`` before any axis applies."""
    group, _, pname = target.partition(".")
    if group == "trajectory":
        if pname in base.trajectory:
            return base.trajectory[pname]
        return getattr(ReferenceParameters(size=1.0), pname)
    if target in sweep.parameters:
        return sweep.parameters[target]
    return default_parameters(paper_system().component(group).kind)[pname]


def _apply(sweep: Sweep, base: Base, axis: Axis, value: Any, params: dict[str, Any],
           traj: dict[str, Any]) -> None:
    for t in axis.targets:
        v = value
        if axis.factors:
            nom = nominal(sweep, base, t)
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


def _expand(sweep: Sweep) -> Iterator[Point]:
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
                params = dict(sweep.parameters)
                traj = dict(base.trajectory)
                for name, value in combo.items():
                    _apply(sweep, base, axes[name], value, params, traj)
                yield _point(sweep, base, index, controller, combo, params, traj)
                index += 1


def _point(sweep: Sweep, base: Base, index: int, controller: str, combo: Mapping[str, Any],
           params: Mapping[str, Any], traj: Mapping[str, Any]) -> Point:
    traj_identity = {"digest": base.digest, "kind": "image" if base.image else "reference",
                     "trajectory": dict(sorted(traj.items()))}
    traj_key = _digest(traj_identity)
    identity = {"trajectory": traj_key, "controller": controller,
                "parameters": dict(sorted(params.items())), "backend": sweep.backend,
                "order": sweep.order, "step_size": sweep.step_size}
    return Point(index=index, run_id=_digest(identity), base=base.name, controller=controller,
                 axes=dict(combo), parameters=dict(params), trajectory=dict(traj),
                 image=str(base.image) if base.image else None,
                 reference=str(base.reference) if base.reference else None,
                 trajectory_key=traj_key)


def _digest(obj: Any) -> str:
    text = json.dumps(obj, sort_keys=True, default=repr, separators=(",", ":"))
    return hashlib.sha1(text.encode("utf-8")).hexdigest()[:12]


def _check_parameters(params: Mapping[str, Any], contour: bool) -> None:
    """Names, types and domains of every component's parameters (raises on the first bad one)."""
    system = paper_system(contour).with_parameters(params)
    for comp in system.components:
        with_values(block_spec(comp.kind).defaults(), comp.parameters)


def _validate_fixed(sweep: Sweep, fixed: Mapping[str, Any]) -> None:
    for key, value in fixed.items():
        if isinstance(value, float) and not math.isfinite(value):
            raise SweepError(f'[parameters] "{key}": bad value {value!r} (not finite)')
        try:
            _target(key, f'[parameters] "{key}"')
            _check_parameters({**calibrated_parameters(sweep.feedback), key: value}, True)
        except (SystemDescriptionError, ParameterError) as exc:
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
            for base in sweep.bases:
                params, traj = dict(sweep.parameters), dict(base.trajectory)
                _apply(sweep, base, axis, value, params, traj)
                try:
                    _check_parameters(params, True)
                    if base.image is not None:
                        ReferenceParameters(**traj)
                except (SystemDescriptionError, ParameterError, TrajectoryError) as exc:
                    raise SweepError(f"[vary] {axis.name!r}: bad value {entry} = {value!r} "
                                     f"(base {base.name}): {exc}") from exc


def _validate_point(sweep: Sweep, p: Point) -> None:
    try:
        _check_parameters(p.parameters, p.controller != "acceleration")
        if p.image is not None:
            ReferenceParameters(**p.trajectory)
    except (SystemDescriptionError, ParameterError, TrajectoryError) as exc:
        raise SweepError(f"run {p.index} ({p.base}, {p.controller}, {dict(p.axes)}): {exc}") from exc


# small parsing helpers


def _table(data: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = data.get(key, {})
    if not isinstance(value, Mapping):
        raise SweepError(f"[{key}] must be a table, got {value!r}")
    return value


def _no_unknown(where: str, table: Mapping[str, Any], known: set[str]) -> None:
    unknown = sorted(set(table) - known)
    if unknown:
        raise SweepError(f"{where}: unknown key {unknown[0]!r}; known: {sorted(known)}")


def _string(table: Mapping[str, Any], key: str, default: str, where: str) -> str:
    value = table.get(key, default)
    if not isinstance(value, str):
        raise SweepError(f"{where} {key} must be a string, got {value!r}")
    return value


def _choice(table: Mapping[str, Any], key: str, choices: Sequence[str], default: str) -> str:
    value = table.get(key, default)
    if value not in choices:
        raise SweepError(f"[sweep] {key}: bad value {value!r}; choose one of {list(choices)}")
    return value


def _integer(table: Mapping[str, Any], key: str, default: int, where: str, minimum: int) -> int:
    value = table.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise SweepError(f"{where} {key}: bad value {value!r} (a whole number >= {minimum})")
    return value


def _is_number(value: Any) -> bool:
    return (not isinstance(value, bool) and isinstance(value, int | float)
            and math.isfinite(value))


def _repeated(values: Sequence[Any]) -> list[Any]:
    """The values listed more than once (``1`` and ``1.0`` differ: they make different runs)."""
    counts = Counter((type(v).__name__, v) for v in values)
    return [v for (_, v), n in counts.items() if n > 1]


def _existing(base_dir: Path, value: Any, where: str) -> Path:
    if not isinstance(value, str) or not value:
        raise SweepError(f"{where} must be a path, got {value!r}")
    path = Path(value)
    path = path if path.is_absolute() else (base_dir / path)
    if not path.is_file():
        raise SweepError(f"{where}: no file {str(path)!r}")
    return path.resolve()
