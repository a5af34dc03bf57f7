"""Port tables of the built FMUs, read from their model descriptions (for ``docs/fmus.md``).

The tables are generated from the ``modelDescription.xml`` inside each ``.fmu`` (with
:func:`fmpy.read_model_description`), so the documentation cannot drift from the FMUs:
``contouring fmus ports --write docs/fmus.md`` rewrites the generated section between
:data:`BEGIN` and :data:`END`, and a test checks that the section is current.
"""

from __future__ import annotations

from pathlib import Path

from fmpy import read_model_description

from fmus import FMU_NAMES
from fmus.archive import FMUFileError, check_archive, missing_fmus

BEGIN = "<!-- BEGIN generated port tables: contouring fmus ports --write docs/fmus.md -->"
END = "<!-- END generated port tables -->"
_ORDER = {"input": 0, "output": 1, "parameter": 2}


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def port_table(fmu: str | Path) -> str:
    """Markdown section (heading, description, table) of one FMU.

    Raises
    ------
    fmus.archive.FMUFileError
        If ``fmu`` is not a whole FMU archive or its model description cannot be read.
    """
    check_archive(fmu)
    try:
        md = read_model_description(str(fmu))
    except Exception as exc:  # fmpy raises bare Exceptions for an invalid description
        raise FMUFileError(f"{fmu}: the model description cannot be read: {exc}") from exc
    lines = [f"### {md.modelName}", "", _cell(md.description or ""), ""]
    experiment = md.defaultExperiment
    if experiment is not None and experiment.stepSize is not None and md.modelName != "TrajectoryReference":
        lines += [f"Default experiment: step {experiment.stepSize} s, stop {experiment.stopTime} s.", ""]
    lines += ["| variable | causality | type | unit | start | description |",
              "|---|---|---|---|---|---|"]
    variables = sorted(md.modelVariables, key=lambda v: (_ORDER.get(v.causality, 3), v.valueReference))
    for v in variables:
        start = "" if v.start is None else v.start
        if v.type == "String" and v.start is not None:
            start = f'"{v.start}"'
        lines.append(f"| `{v.name}` | {v.causality} | {v.type} | {v.unit or ''} | {_cell(start)} "
                     f"| {_cell(v.description or '')} |")
    return "\n".join(lines) + "\n"


def port_tables(fmu_dir: str | Path) -> str:
    """The port tables of every FMU of :data:`fmus.FMU_NAMES` in ``fmu_dir``."""
    fmu_dir = Path(fmu_dir)
    if not fmu_dir.is_dir():
        raise FMUFileError(f"FMU folder {str(fmu_dir)!r} does not exist; "
                           f"build the FMUs with `contouring fmus build`")
    missing = missing_fmus(fmu_dir)
    if missing:
        raise FMUFileError(f"no {', '.join(missing)} in {str(fmu_dir)!r}; "
                           f"build them with `contouring fmus build`")
    return "\n".join(port_table(fmu_dir / f"{n}.fmu") for n in FMU_NAMES)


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
