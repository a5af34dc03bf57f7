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
another block than the run's; :func:`origin` says where such values come from (the FMUs
built with them record it: ``contouring fmus build --gains``).
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from orchestration.atomic import atomic_output

#: The value written for a constraint that is not evaluated (``docs/tuning.md`` (a.1) for
#: a law with no linearization).
NOT_EVALUATED = "n/a"
#: The ``block`` of a gains file for the acceleration controller alone.
NO_BLOCK = "none"


class GainsError(ValueError):
    """A gains file that cannot be read, or one that does not fit the run."""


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

    ``uses`` words the refusal for what takes the values (``"the FMUs are built for"``).

    Raises
    ------
    GainsError
        For a file made for another block, naming both.
    """
    gains = read(path)
    want = NO_BLOCK if block in (None, NO_BLOCK) else block
    if gains.tune.block != want:
        raise GainsError(f"gains file {path} is for the block {gains.tune.block}, {uses} "
                         f"{want}: tune that block or choose it with --contour")
    return dict(gains.gains)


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
