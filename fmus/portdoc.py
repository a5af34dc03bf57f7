"""Port tables of the FMUs, from the block catalogue (for ``docs/fmus.md``).

The tables list the FMI variables of each FMU as :func:`components.catalogue.variables`
gives them, the very list the FMUs declare (:mod:`fmus._adapter`), so the documentation
cannot drift from the FMUs (a test compares it with the built model descriptions):
``contouring fmus ports --write docs/fmus.md`` rewrites the generated section between
:data:`BEGIN` and :data:`END`, and a test checks that the section is current.
"""

from __future__ import annotations

from components import values
from components.catalogue import CATALOGUE, DEFAULT_STOP_TIME, SAMPLE_PERIOD, BlockSpec, variables

#: Catalogue (FMI 2.0) type -> the FMI 3.0 type the FMI 3.0 FMUs declare (:mod:`fmus._slave3`):
#: the codec's :data:`components.values.FMI3_TYPES` turned round, so the mapping is written once.
FMI3_TYPES = {kind: fmi3 for fmi3, kind in values.FMI3_TYPES.items()}
#: The independent variable every FMI 3.0 FMU adds after the catalogue's variables.
FMI3_TIME = "time"

BEGIN = "<!-- BEGIN generated port tables: contouring fmus ports --write docs/fmus.md -->"
END = "<!-- END generated port tables -->"


def _markdown_cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def port_table(block: BlockSpec) -> str:
    """Markdown section (heading, description, table) of one FMU."""
    lines = [f"### {block.name}", "", _markdown_cell(block.description), ""]
    if block.resource is None:  # the player's experiment is its table's
        lines += [f"Default experiment: step {SAMPLE_PERIOD!r} s, stop {DEFAULT_STOP_TIME!r} s.", ""]
    lines += ["| variable | causality | type | unit | start | description |",
              "|---|---|---|---|---|---|"]
    for v in variables(block):
        start = f'"{v.start_text}"' if v.type == "String" else v.start_text
        lines.append(f"| `{v.name}` | {v.causality} | {v.type} | {v.unit} | {_markdown_cell(start)} "
                     f"| {_markdown_cell(v.description)} |")
    return "\n".join(lines) + "\n"


def fmi3_note() -> str:
    """How the FMI 3.0 FMUs' variables differ from the tables (which give FMI 2.0 types)."""
    renamed = ", ".join(f"{two} as {three}" for two, three in FMI3_TYPES.items() if two != three)
    kept = ", ".join(two for two, three in FMI3_TYPES.items() if two == three)
    return (f"The tables give the FMI 2.0 types; the FMI 3.0 FMUs declare {renamed} ({kept} "
            f"unchanged), with the same names, units, start values and value references, and add "
            f"the independent variable `{FMI3_TIME}` [s] after the last one. Their descriptions say "
            f"fmi3Discard where these say fmi2Discard.\n")


def port_tables() -> str:
    """The port tables of every FMU of the catalogue, in its order, after :func:`fmi3_note`."""
    return "\n".join([fmi3_note(), *(port_table(block) for block in CATALOGUE.values() if block.fmu)])


def generated_section(text: str) -> str:
    """The text between :data:`BEGIN` and :data:`END` of a document (without the markers)."""
    start, end = text.find(BEGIN), text.find(END)
    if start < 0 or end < start:
        raise ValueError(f"the document lacks the markers {BEGIN!r} ... {END!r}")
    return text[start + len(BEGIN):end].strip("\n") + "\n"


def replace_section(text: str, tables: str) -> str:
    """``text`` with the generated section replaced by ``tables``."""
    generated_section(text)  # checks the markers
    start, end = text.find(BEGIN) + len(BEGIN), text.find(END)
    return text[:start] + "\n\n" + tables.strip("\n") + "\n\n" + text[end:]
