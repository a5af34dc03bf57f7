"""``model.c`` of a native FMU: its ``const ModelDesc MODEL`` (``fmus/native/fmi/model.h``).

Written from two things that already exist, restating neither: the model description the
FMU declares (its variables by value reference, their types and start values, so a tuned
FMU starts at what it declares) and the block's layout (:mod:`fmus.native.layout`: the slots
of ``p``, ``u``, ``y`` and ``x``, whose arrays -- names, units, kinds, ranges, choices -- the
C code takes from the layout header ``<Block>_layout.h`` itself).
"""

from __future__ import annotations

import re
from pathlib import Path
from xml.etree import ElementTree as ET

from components.catalogue import SAMPLE_PERIOD_PARAMETER, spec
from components.common.errors import ContouringError
from components.values import to_value
from fmus.native.layout import Layout

#: Model-description type element -> the layer's VT_* (FMI 2.0 child of ScalarVariable,
#: FMI 3.0 the variable element itself).
_TYPES = {"Real": "VT_REAL", "Float64": "VT_REAL", "Integer": "VT_INTEGER", "Int32": "VT_INTEGER",
          "Boolean": "VT_BOOLEAN", "String": "VT_STRING"}
_KINDS = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer",
          "Boolean": "Boolean", "String": "String"}


#: The ModelDesc hooks of a block that plays a table (``fmus/native/fmi/model.h``); its C file
#: ``<stem>.c`` defines ``<stem>_<hook>`` for those its header ``<stem>.h`` declares.
TABLE_HOOKS = ("load", "unload", "play", "outputs", "step", "memory_size", "save", "restore")
_FMI_DIR = Path(__file__).resolve().parent / "fmi"


def table_hooks(stem: str) -> dict[str, str]:
    """Hook -> C function of the table law ``fmus/native/fmi/<stem>.c``, read from the
    declarations of its header (NULL for a hook it has not)."""
    header = (_FMI_DIR / f"{stem}.h").read_text(encoding="utf-8")
    return {hook: f"{stem}_{hook}" if re.search(rf"\b{stem}_{hook}\(", header) else "NULL"
            for hook in TABLE_HOOKS}


class ModelSourceError(ContouringError, ValueError):
    """The model description and the layout do not fit together (names the variable)."""


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _variables(root: ET.Element, fmi_version: int) -> list[tuple[int, str, str, str, str | None]]:
    """(value reference, name, causality, type element, start) of every variable."""
    out = []
    for var in root.find("ModelVariables"):
        typed = var if fmi_version == 3 else next(iter(var))
        start = typed.get("start")
        if fmi_version == 3 and typed.tag == "String" and typed.find("Start") is not None:
            start = typed.find("Start").get("value")  # FMI 3.0: <String><Start value=.../>
        out.append((int(var.get("valueReference")), var.get("name"), var.get("causality"),
                    typed.tag, start))
    return out


def _start(lay: Layout, index: int, tag: str, text: str | None) -> str:
    """The C literal of parameter slot ``index``'s start value (declared text)."""
    p = lay.parameters[index]
    if text is None:
        raise ModelSourceError(f"{lay.name}: parameter {p.name!r} declares no start value")
    if p.choices:
        if text not in p.choices:
            raise ModelSourceError(f"{lay.name}: start {text!r} of {p.name!r} is none of {p.choices}")
        return repr(float(p.choices.index(text)))
    value = to_value(text, _KINDS[tag])
    return repr(float(value))


def model_c(lay: Layout, root: ET.Element, fmi_version: int, table_law: str | None) -> str:
    """The text of ``model.c`` for block layout ``lay`` and model description ``root``;
    ``table_law`` the stem of the C file of a block that plays a table (``player``,
    ``repetitive``: :func:`table_hooks`), None for a block of the core.

    Raises
    ------
    ModelSourceError
        For a variable the layout has no slot for, value references that are not
        0 .. n - 1, or a start value the parameter cannot take.
    """
    b = lay.name
    params = [p.name for p in lay.parameters]
    inputs = [n for n, _ in lay.inputs]
    outputs = [n for n, _ in lay.outputs]
    variables = sorted(_variables(root, fmi_version))
    if [v[0] for v in variables] != list(range(len(variables))):
        raise ModelSourceError(f"{b}: value references must be 0 .. {len(variables) - 1}")
    starts = ["0.0"] * len(params)
    texts: list[tuple[str, str]] = []
    refs = []
    for _, name, causality, tag, start in variables:
        kind, index = None, 0
        if causality == "input":
            kind, index = "VK_INPUT", inputs.index(name)
        elif causality == "output":
            kind, index = "VK_OUTPUT", outputs.index(name)
        elif causality == "independent":
            kind = "VK_TIME"
        elif causality == "parameter" and name in lay.strings:
            kind, index = "VK_TEXT", len(texts)
            texts.append((name, start or ""))
        elif causality == "parameter" and name in params:
            kind, index = "VK_PARAM", params.index(name)
            starts[index] = _start(lay, index, tag, start)
        if kind is None:
            raise ModelSourceError(f"{b}: variable {name!r} ({causality}) has no slot in the layout")
        refs.append(f"    {{{_c_string(name)}, {kind}, {_TYPES[tag]}, {index}}},")
    np_, nu, ny, nx = len(params), len(inputs), len(outputs), len(lay.states)

    def arr(suffix: str, n: int) -> str:  # the layout header's array, absent when empty
        return f"{b}_{suffix}" if n else "NULL"

    lines = [f"/* model.c of {b}: generated by fmus/native/build.py from the model description "
             f"and {b}_layout.h -- do not edit. */",
             '#include "config.h"', '#include "model.h"', f'#include "{b}_layout.h"']
    if table_law:
        lines.append(f'#include "{table_law}.h"')
    lines.append("")
    if np_:
        lines += ["static const double P_START[] = {", *(f"    {s}," for s in starts), "};"]
        for i, p in enumerate(lay.parameters):
            if p.choices:
                lines.append(f"static const char *const CHOICES_{i}[] = {{"
                             + ", ".join(map(_c_string, p.choices)) + ", NULL};")
        lines += ["static const char *const *const CHOICE_LISTS[] = {",
                  *(f"    {f'CHOICES_{i}' if p.choices else 'NULL'}," for i, p in
                    enumerate(lay.parameters)), "};"]
    if texts:
        lines += ["static const char *const TEXT_NAMES[] = {"
                  + ", ".join(_c_string(n) for n, _ in texts) + "};",
                  "static const char *const TEXT_START[] = {"
                  + ", ".join(_c_string(s) for _, s in texts) + "};"]
    lines += ["static const VarRef VARS[] = {", *refs, "};", ""]
    block = spec(b)
    sample = params.index(SAMPLE_PERIOD_PARAMETER) if block.fixed_step else -1
    resource_text = [n for n, _ in texts].index(block.resource[0]) if block.resource else -1
    fields = {
        "name": "MODEL_NAME", "token": "INSTANTIATION_TOKEN",
        "block": "NULL" if table_law else f"&{b}_info",
        "np": str(np_), "nu": str(nu), "ny": str(ny), "nx": str(nx), "ntext": str(len(texts)),
        "p_names": arr("P_NAMES", np_), "p_units": arr("P_UNITS", np_),
        "p_default": arr("P_START", np_), "p_kind": arr("P_KIND", np_),
        "p_start": "P_START" if np_ else "NULL", "p_min": arr("P_MIN", np_),
        "p_max": arr("P_MAX", np_), "p_min_open": arr("P_MIN_OPEN", np_),
        "p_choices": arr("P_CHOICES", np_), "p_choice_lists": "CHOICE_LISTS" if np_ else "NULL",
        "u_names": arr("U_NAMES", nu), "u_units": arr("U_UNITS", nu), "u_start": arr("U_START", nu),
        "y_names": arr("Y_NAMES", ny), "y_units": arr("Y_UNITS", ny),
        "x_names": arr("X_NAMES", nx), "x_units": arr("X_UNITS", nx),
        "text_names": "TEXT_NAMES" if texts else "NULL",
        "text_start": "TEXT_START" if texts else "NULL",
        "nvars": str(len(refs)), "vars": "VARS",
        "fixed_step": str(int(block.fixed_step)), "sample_period_index": str(sample),
        "resource_file": _c_string(block.resource[1]) if block.resource else "NULL",
        "resource_text": str(resource_text),
    }
    fields.update(table_hooks(table_law) if table_law else dict.fromkeys(TABLE_HOOKS, "NULL"))
    lines += ["const ModelDesc MODEL = {", *(f"    .{k} = {v}," for k, v in fields.items()), "};", ""]
    return "\n".join(lines)
