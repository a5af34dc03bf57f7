"""``contouring controllers``: the blocks that can fill the contour role, with their parameters.

The blocks are those the catalogue says can fill the contour role
(:func:`components.catalogue.for_role`: they output ``i_c.x`` and ``i_c.y``, the current the
acceleration controller adds, Eq. 29);
``docs/controllers.md`` has their laws, sources, signs and the reasons for the defaults.
Standard library and click only: the listing imports no numerical package.
"""

from __future__ import annotations

import click

from components.catalogue import for_role, spec
from components.parameters import describe
from components.roles import CONTOUR


def _signals(ports) -> str:
    """``q_ref, v_ref, e_n``: the port names with the axis suffix dropped, in order."""
    names: list[str] = []
    for p in ports:
        base = p.name[:-2] if p.name.endswith((".x", ".y")) else p.name
        if base not in names:
            names.append(base)
    return ", ".join(names)


def listing() -> str:
    """The text ``contouring controllers`` prints."""
    lines = ["Blocks that can fill the contour role (SI units; docs/controllers.md):", "",
             "(none)  the acceleration controller alone, the baseline "
             "(contouring run --no-contour)"]
    for s in (spec(name) for name in for_role(CONTOUR)):
        lines += ["", f"{s.name}  {s.summary}",
                  f"  in: {_signals(s.inputs)}   out: {_signals(s.outputs)}"]
        params = describe(s.defaults())
        width = max(len(p.name) for p in params)
        for p in params:
            default = str(p.default).lower() if isinstance(p.default, bool) else f"{p.default:g}" \
                if isinstance(p.default, float) else str(p.default)
            unit = "" if p.unit == "1" else f" {p.unit}"
            lines.append(f"  {p.name:<{width}} = {default}{unit}  {p.description}")
    return "\n".join(lines)


@click.command("controllers")
def controllers_command() -> None:
    """List the contour controllers (blocks with i_c.x, i_c.y out) and their parameters.

    For each: its catalogue name, a one-line summary with its source, its input and output
    signals and every parameter with its default and unit.
    """
    click.echo(listing())
