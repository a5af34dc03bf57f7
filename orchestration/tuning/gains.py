"""The gains file: what ``contouring tune`` writes and ``run``, ``paper``, sweeps and
``fmus build`` read (``--gains gains.toml``).

Schema (TOML, checked by :class:`GainsFile`, pydantic)::

    [tune]
    status = "complete"            # or "interrupted" (gains.partial.toml), "infeasible"
    block = "SlidingModeContour"   # the contour block tuned, or "none" (Kp, Kv per axis)
    objective = "mean_abs_e_contour_um"
    objective_value = 0.123        # um, mean over the training runs (equal weight)

    [gains]                        # flat parameter keys of the loop, SI units
    "Contour.k1" = 12.5

    [constraints.<name>]           # every constraint of docs/tuning.md at the gains
    value = 1.7                    # NaN written as "n/a" where not evaluated
    bound = 2.0
    unit = "1"
    satisfied = true
    active = false                 # within 2 % of the bound

    [training.<run>]               # per training run: mean/max |e_contour|, e_n, e_t (um), ...
    mean_abs_e_contour_um = 0.1

    [unused_states]                # state elements nothing reads (docs/tuning.md Changes 4),
    "Contour.integral" = 1.0       # each with its own pole (largest |.| over the loops);
                                   # optional: files written before it read as {}

    [provenance]                   # seed, budget, optimizer and versions, git commit, date,
    seed = 0                       # the docs/tuning.md version ...

:func:`read` parses and checks a file, :func:`write` writes one (atomically),
:func:`parameters_for` gives the parameter values for a run, refusing a file made for
another block than the run's and any value that is not one of that block's gains;
:func:`origin` says where such values come from (the FMUs built with them record it:
``contouring fmus build --gains``), :func:`record` what a run's sidecar says of them.

The project's own tuned files ship as package data (:data:`SHIPPED_DIR`, one
``<block>.toml`` per block, ``none.toml`` for the acceleration controller alone):
:func:`resolve` turns ``--gains SlidingModeContour`` (a block's name, or ``none``) into
that file, from any working folder.
"""

from __future__ import annotations

import hashlib
import importlib.resources
import math
import tomllib
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from components.common.atomic import atomic_output
from components.common.errors import ContouringError

#: The value written for a constraint that is not evaluated (``docs/tuning.md`` (a.1) for
#: a law with no linearization).
NOT_EVALUATED = "n/a"
#: The ``block`` of a gains file for the acceleration controller alone.
NO_BLOCK = "none"
#: The tuned gains shipped with the package: ``<block>.toml`` (``none.toml``: Kp, Kv per axis).
SHIPPED_DIR = Path(str(importlib.resources.files("orchestration").joinpath("data", "gains")))
#: How the name of a file left by an interrupted tune ends before its suffix.
PARTIAL = ".partial"


class GainsError(ContouringError, ValueError):
    """A gains file that cannot be read, or one that does not fit the run."""


class GainsWarning(UserWarning):
    """A gains file that is used but is not a finished tune (an interrupted one's
    ``.partial.toml``, or one whose ``status`` is not ``complete``)."""


def shipped() -> dict[str, Path]:
    """The shipped gains files by the block they are for (``{"SlidingModeContour": path}``)."""
    return {p.stem: p for p in sorted(SHIPPED_DIR.glob("*.toml"))}


def resolve(value: str | Path) -> Path:
    """The gains file a ``--gains`` value names: a block's name (``SlidingModeContour``, or
    ``none`` for the acceleration controller alone) is that block's shipped file
    (:data:`SHIPPED_DIR`), anything else a path (a name with a folder or a suffix is
    always a path).

    Raises
    ------
    GainsError
        For a path that is not there, listing the shipped names.
    """
    files = shipped()
    text = str(value)
    if text in files:
        return files[text]
    path = Path(value)
    if not path.exists():
        raise GainsError(f"gains file {path}: no such file; give a gains file of `contouring "
                         f"tune` or the name of a block for its shipped gains "
                         f"({', '.join(files)})")
    return path


class Constraint(BaseModel):
    """One constraint's value at the gains."""

    model_config = ConfigDict(extra="forbid")
    value: float | Literal["n/a"]
    bound: float
    unit: str = "1"
    satisfied: bool
    active: bool


class Tune(BaseModel):
    model_config = ConfigDict(extra="forbid")
    status: Literal["complete", "interrupted", "infeasible"]
    block: str
    objective: str
    objective_value: float


class GainsFile(BaseModel):
    """A gains file (see the module docstring)."""

    model_config = ConfigDict(extra="forbid")
    tune: Tune
    gains: dict[str, float] = Field(min_length=1)
    constraints: dict[str, Constraint] = Field(default_factory=dict)
    training: dict[str, dict[str, float]] = Field(default_factory=dict)
    unused_states: dict[str, float] = Field(default_factory=dict)
    provenance: dict[str, Any] = Field(default_factory=dict)


def read(path: str | Path) -> GainsFile:
    """The checked gains file at ``path``; :class:`GainsError` naming the file and the problem."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise GainsError(f"gains file {path}: cannot read it ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise GainsError(f"gains file {path}: not valid TOML ({exc})") from None
    try:
        return GainsFile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        raise GainsError(f"gains file {path}: {where}: {first['msg']}") from None


def parameters_for(path: str | Path, block: str | None,
                   uses: str = "the run uses") -> dict[str, float]:
    """The gains of the file at ``path`` as flat parameter values for a run whose contour
    role holds ``block`` (``None`` or ``"none"``: the acceleration controller alone).

    A gains file carries exactly the gains of its block, the parameters ``contouring
    tune`` tunes for it (:func:`orchestration.tuning.tune.tuned_names`): any other
    parameter (``"Plant.M.x" = 0.5`` would change the plant) is refused by name, and so is
    a missing gain (it would silently run at its default) and a value that is not a finite
    number; each value passes its block's own checks, and one far from its default gets
    the same note as ``--set`` (:func:`orchestration.engines.slaves.check_parameters`). A
    file left by an interrupted tune (``*.partial.toml``) or whose status is not
    ``complete`` is used with a :class:`GainsWarning`.

    ``uses`` words the refusal for what takes the values (``"the FMUs are built for"``).

    Raises
    ------
    GainsError
        For a file made for another block, or holding anything but that block's gains,
        naming the file and the parameter.
    """
    from types import SimpleNamespace

    from components.parameters import ParameterError
    from orchestration.engines.slaves import check_parameters
    from orchestration.tuning.tune import tuned_names

    gains = read(path)
    want = NO_BLOCK if block in (None, NO_BLOCK) else block
    if gains.tune.block != want:
        raise GainsError(f"gains file {path} is for the block {gains.tune.block}, {uses} "
                         f"{want}: tune that block or choose it with --contour")
    names = tuned_names(None if want == NO_BLOCK else want)
    extra = [k for k in gains.gains if k not in names]
    if extra:
        raise GainsError(f"gains file {path}: {', '.join(extra)} {'is' if len(extra) == 1 else 'are'} "
                         f"not {'a gain' if len(extra) == 1 else 'gains'} of {want} (its gains: "
                         f"{', '.join(names)}); a gains file carries only its block's gains: "
                         f"give other parameters with --set")
    missing = [k for k in names if k not in gains.gains]
    if missing:
        raise GainsError(f"gains file {path}: no value for {', '.join(missing)}, "
                         f"{'a gain' if len(missing) == 1 else 'gains'} of {want}: a gains file "
                         f"carries every gain of its block (tune it again)")
    for key, value in gains.gains.items():
        if not math.isfinite(value):
            raise GainsError(f"gains file {path}: {key} = {value} is not a finite number")
    components: dict[str, dict[str, float]] = {}
    for key, value in gains.gains.items():
        component, _, flat = key.partition(".")
        components.setdefault(component, {})[flat] = value
    kinds = {"Contour": want, "Controller": "AccelerationDOB"}
    try:
        check_parameters(SimpleNamespace(name=c, kind=kinds[c], parameters=v)
                         for c, v in components.items())
    except ParameterError as exc:
        raise GainsError(f"gains file {path}: {exc}") from None
    partial = Path(path).stem.endswith(PARTIAL)
    if partial or gains.tune.status != "complete":
        why = ("its tune found no gains within the constraints (status 'infeasible')"
               if gains.tune.status == "infeasible" else
               f"its gains are the best found before the tune was interrupted (status "
               f"{gains.tune.status!r}{', a .partial file' if partial else ''})")
        warnings.warn(f"gains file {path}: {why}", GainsWarning, stacklevel=2)
    return dict(gains.gains)


def record(path: str | Path) -> dict[str, str]:
    """What a run's sidecar says of the gains file it ran with: its path (absolute) and
    the SHA-256 of its bytes."""
    path = Path(path)
    return {"path": str(path.resolve()), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def origin(path: str | Path) -> dict[str, Any]:
    """Where values taken from the gains file at ``path`` come from: its name (not the
    folder: the same file gives the same record anywhere), the SHA-256 of its bytes, its
    ``[tune]`` table and its ``[provenance]`` (what an FMU built with them carries)."""
    path = Path(path)
    gains = read(path)
    return {"gains_file": path.name, "sha256": hashlib.sha256(path.read_bytes()).hexdigest(),
            "tune": gains.tune.model_dump(), "provenance": dict(gains.provenance)}


# --- writing: a small TOML writer for the file's tables (tomllib only reads) --------------

def _key(k: str) -> str:
    bare = k.replace("_", "").replace("-", "").isalnum()
    return k if bare else _string(k)


def _string(s: str) -> str:
    return '"' + s.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return _string(v)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dumps(data: Mapping[str, Any]) -> str:
    """TOML text of a two-level mapping (tables of scalars, and tables of tables)."""
    lines: list[str] = []

    def table(name: str, body: Mapping[str, Any]) -> None:
        scalars = {k: v for k, v in body.items() if not isinstance(v, Mapping) or k == "packages"}
        subs = {k: v for k, v in body.items() if k not in scalars}
        if scalars or not subs:
            lines.append(f"[{name}]")
            lines.extend(f"{_key(k)} = {_value(v)}" for k, v in scalars.items())
            lines.append("")
        for k, v in subs.items():
            table(f"{name}.{_key(k)}", v)

    for name, body in data.items():
        table(_key(name), body)
    return "\n".join(lines)


def write(gains: GainsFile, path: str | Path) -> Path:
    """Write ``gains`` to ``path`` atomically (complete or absent); returns the path."""
    text = dumps(gains.model_dump())
    GainsFile.model_validate(tomllib.loads(text))  # what is written reads back
    path = Path(path)
    with atomic_output(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")
    return path
