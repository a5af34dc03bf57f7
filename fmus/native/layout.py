"""The flat layout of each native block, generated from the catalogue: ``<Block>_layout.h``.

The native core (``fmus/native/core``, ``docs/design.md``) steps every block over flat
arrays of doubles (``block.h``): the parameters ``p`` in the order of the FMU's model
description (:func:`components.catalogue.variables`), the inputs ``u`` and outputs ``y``
in the class's ``INPUTS``/``OUTPUTS`` order and the block's memory ``x`` in the order of
its state table :data:`STATES` (derived from the catalogue's declaration).  This module writes, per
block, a C header with

- ``<Block>_NP``, ``<Block>_P_<name>`` (dots as underscores: ``XYStage_P_M_x``), and the
  same for the inputs (``_NU``, ``_U_``), outputs (``_NY``, ``_Y_``) and state (``_NX``,
  ``_X_``);
- ``<Block>_E_<param>_<choice>``: the index of each choice of a parameter with choices
  (the value it has in ``p``);
- the arrays the FMI layer and the blocks' parameter check use: names, units, kinds
  (:data:`KINDS`), start values (the catalogue's defaults; inputs start at 0), the range
  ``[MIN, MAX]`` with ``MIN_OPEN`` (1: the bound itself is refused, a ``positive``
  parameter), the choices' names.

Every layout header includes :data:`KINDS_HEADER` (``CORE_KIND_REAL`` ...), written beside
them.  Every parameter value is a double in ``p``: a Boolean 0 or 1, an Integer a whole number, a
choice its index.  A parameter of free text (the player's table file) has no slot: it is
listed under ``<Block>_S_<name>`` (the FMI layer holds it).

Standard library only (it reads :mod:`components`): ``python -m fmus.native.layout DIR``
writes the headers into ``DIR``.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from components.catalogue import CATALOGUE, BlockSpec, variables

#: The parameter kinds of the ``<Block>_P_KIND`` arrays (``#define CORE_KIND_*``).
KINDS = ("REAL", "INTEGER", "BOOLEAN", "CHOICE")

#: The header of the kinds (``CORE_KIND_REAL`` ...), which every layout header includes.
KINDS_HEADER = "layout_kinds.h"

#: A state element: ``(name, unit, description)``.
State = tuple[str, str, str]


#: The memory ``x`` of each native block, in its order: the memory elements of the state its
#: catalogue entry declares (:attr:`components.catalogue.BlockSpec.state`, the Python law's
#: own), a flag a 0/1 double.
STATES: dict[str, tuple[State, ...]] = {
    name: tuple((n, e.unit, e.description) for n, e in entry.state.memory)
    for name, entry in CATALOGUE.items() if entry.native and entry.state is not None}


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One parameter slot of ``p``: its flat name, kind, start, range and choices."""

    name: str
    unit: str
    kind: str
    start: float
    lo: float = -sys.float_info.max
    hi: float = sys.float_info.max
    lo_open: bool = False
    choices: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Layout:
    """The flat layout of one block: the slots of ``p``, ``u``, ``y`` and ``x``."""

    name: str
    parameters: tuple[Parameter, ...]
    strings: tuple[str, ...]
    inputs: tuple[tuple[str, str], ...]
    outputs: tuple[tuple[str, str], ...]
    states: tuple[State, ...]


def _field_metadata(block: BlockSpec) -> dict[str, Any]:
    """Flat parameter name -> its dataclass field's metadata (``positive``, ``choices``)."""
    out: dict[str, Any] = {}
    params = block.defaults()
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        if dataclasses.is_dataclass(value):
            out.update({f"{sub.name}.{f.name}": sub.metadata for sub in dataclasses.fields(value)})
        else:
            out[f.name] = f.metadata
    return out


def layout(name: str) -> Layout:
    """The layout of catalogue block ``name`` (its :data:`STATES` entry for ``x``).

    Raises
    ------
    KeyError
        For a block not in the catalogue.  A block with no state table (the reference
        player, whose memory is its table: the FMI layer's) gets an empty ``x``.
    """
    block = CATALOGUE[name]
    meta = _field_metadata(block)
    parameters: list[Parameter] = []
    strings: list[str] = []
    for var in variables(block):
        if var.causality != "parameter":
            continue
        m = meta.get(var.name, {"positive": True})  # sample_period: a positive number of s
        choices = tuple(str(c) for c in m.get("choices", ()))
        if choices:
            parameters.append(Parameter(var.name, "1", "CHOICE", float(choices.index(var.start)),
                                        0.0, float(len(choices) - 1), choices=choices))
            continue
        if var.type == "String":
            strings.append(var.name)
            continue
        kind = {"Real": "REAL", "Integer": "INTEGER", "Boolean": "BOOLEAN"}[var.type]
        lo, hi, lo_open = -sys.float_info.max, sys.float_info.max, False
        if kind == "BOOLEAN":
            lo, hi = 0.0, 1.0
        elif m.get("positive"):
            lo, lo_open = (1.0, False) if kind == "INTEGER" else (0.0, True)
        elif m.get("nonnegative"):
            lo = 0.0
        parameters.append(Parameter(var.name, var.unit, kind, float(var.start), lo, hi, lo_open))
    return Layout(name, tuple(parameters), tuple(strings),
                  tuple((p.name, p.unit) for p in block.inputs),
                  tuple((p.name, p.unit) for p in block.outputs), STATES.get(name, ()))


def held_outputs(lay: Layout) -> int | None:
    """Where the state holds every output, in the outputs' order (the index of the first), or
    None: the header's ``<Block>_X_HELD_Y``."""
    names = [n for n, _, _ in lay.states]
    outputs = [n for n, _ in lay.outputs]
    for i in range(len(names) - len(outputs) + 1):
        if names[i:i + len(outputs)] == outputs:
            return i
    return None


def c_name(name: str) -> str:
    """A variable's name as a C identifier part: ``M.x`` -> ``M_x``."""
    return name.replace(".", "_")


def _double(value: float) -> str:
    if value == sys.float_info.max:
        return "DBL_MAX"
    if value == -sys.float_info.max:
        return "-DBL_MAX"
    if not math.isfinite(value):
        raise ValueError(f"no C literal for the start value {value!r}")
    return repr(float(value))


def _string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _array(ctype: str, name: str, size: str, items: list[str]) -> list[str]:
    if not items:  # C has no empty initializer: a block with no inputs gets no array
        return []
    return [f"static const {ctype} {name}[{size}] = {{", *(f"    {i}," for i in items), "};"]


def header(lay: Layout) -> str:
    """The text of ``<Block>_layout.h`` for one block's layout."""
    b = lay.name
    guard = f"{b.upper()}_LAYOUT_H"
    lines = [f"/* {b}_layout.h: generated by fmus/native/layout.py from components.catalogue "
             "-- do not edit. */", f"#ifndef {guard}", f"#define {guard}", "",
             "#include <float.h>", "#include <stddef.h>", "", f'#include "{KINDS_HEADER}"', ""]
    groups = (("P", [p.name for p in lay.parameters]), ("U", [n for n, _ in lay.inputs]),
              ("Y", [n for n, _ in lay.outputs]), ("X", [n for n, _, _ in lay.states]))
    for tag, names in groups:
        lines.append(f"#define {b}_N{tag} {len(names)}")
        lines += [f"#define {b}_{tag}_{c_name(n)} {i}" for i, n in enumerate(names)]
        lines.append("")
    held = held_outputs(lay)
    if held is not None:
        lines += [f"#define {b}_X_HELD_Y {held}  /* y is x[{held} .. {held} + NY): the outputs held */", ""]
    for p in lay.parameters:
        lines += [f"#define {b}_E_{c_name(p.name)}_{c_name(c)} {i}" for i, c in enumerate(p.choices)]
    lines += [f"#define {b}_S_{c_name(s)} {i}  /* free text: no slot in p */"
              for i, s in enumerate(lay.strings)]
    lines.append("")
    ps = lay.parameters
    np_ = f"{b}_NP"
    lines += _array("char *const", f"{b}_P_NAMES", np_, [_string(p.name) for p in ps])
    lines += _array("char *const", f"{b}_P_UNITS", np_, [_string(p.unit) for p in ps])
    lines += _array("int", f"{b}_P_KIND", np_, [f"CORE_KIND_{p.kind}" for p in ps])
    lines += _array("double", f"{b}_P_START", np_, [_double(p.start) for p in ps])
    lines += _array("double", f"{b}_P_MIN", np_, [_double(p.lo) for p in ps])
    lines += _array("double", f"{b}_P_MAX", np_, [_double(p.hi) for p in ps])
    lines += _array("int", f"{b}_P_MIN_OPEN", np_, [str(int(p.lo_open)) for p in ps])
    lines += _array("char *const", f"{b}_P_CHOICES", np_,
                    [_string(",".join(p.choices)) if p.choices else "NULL" for p in ps])
    for tag, ports in (("U", lay.inputs), ("Y", lay.outputs)):
        lines += _array("char *const", f"{b}_{tag}_NAMES", f"{b}_N{tag}",
                        [_string(n) for n, _ in ports])
        lines += _array("char *const", f"{b}_{tag}_UNITS", f"{b}_N{tag}",
                        [_string(u) for _, u in ports])
    lines += _array("double", f"{b}_U_START", f"{b}_NU", ["0.0" for _ in lay.inputs])
    lines += _array("char *const", f"{b}_X_NAMES", f"{b}_NX", [_string(n) for n, _, _ in lay.states])
    lines += _array("char *const", f"{b}_X_UNITS", f"{b}_NX", [_string(u) for _, u, _ in lay.states])
    lines += ["", f"#endif /* {guard} */", ""]
    return "\n".join(lines)


def kinds_header() -> str:
    """The text of :data:`KINDS_HEADER`: ``#define CORE_KIND_<kind> <index>``."""
    return "\n".join([f"/* {KINDS_HEADER}: generated by fmus/native/layout.py -- do not edit. */",
                      "#ifndef CORE_LAYOUT_KINDS_H", "#define CORE_LAYOUT_KINDS_H",
                      *(f"#define CORE_KIND_{k} {i}" for i, k in enumerate(KINDS)), "#endif", ""])


def write_headers(out_dir: str | Path, also: Sequence[str] = ()) -> list[Path]:
    """Write :data:`KINDS_HEADER` and ``<Block>_layout.h`` of every block of :data:`STATES`,
    and of the blocks ``also`` (table blocks, their parameters only), into ``out_dir``.

    A header whose text is unchanged is not rewritten (its time stamp keeps a build from
    recompiling).  Returns the paths, the kinds first, then the catalogue's order.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    texts = {KINDS_HEADER: kinds_header()}
    texts.update({f"{name}_layout.h": header(layout(name)) for name in CATALOGUE
                  if name in STATES or name in also})
    paths = []
    for file, text in texts.items():
        path = out / file
        if not path.is_file() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


if __name__ == "__main__":  # python -m fmus.native.layout DIR
    if len(sys.argv) != 2:
        sys.exit("usage: python -m fmus.native.layout OUT_DIR")
    for written in write_headers(sys.argv[1]):
        print(written)
