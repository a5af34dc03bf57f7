"""The co-simulation FMUs of the paper's loop: FMI 2.0 (pythonfmu) and FMI 3.0 (pythonfmu3).

One FMU per entry of the block catalogue (:mod:`components.catalogue`).  The vendored
runtime (:mod:`fmus._adapter`, with :mod:`fmus._slave` or :mod:`fmus._slave3` for the
FMI version) declares an entry's ports and parameters as FMI variables
and delegates to its ``components`` block; :mod:`fmus.build` writes each FMU's slave
script (one class named after the entry), packs it with a content-tagged copy of
``components`` into an ``.fmu`` and completes its model description;
:mod:`fmus.portdoc` prints the port tables of ``docs/fmus.md`` from the catalogue.

The runtime is not imported by the project at run time: it runs inside the FMUs.
"""

from pathlib import Path

from components.catalogue import NAMES

#: The FMUs, in the order they are built and documented (the catalogue's order).
FMU_NAMES = NAMES
#: The FMI versions the build makes.
FMI_VERSIONS = (2, 3)
#: Where ``contouring fmus build`` writes the FMUs of each FMI version, and where a run
#: with no FMU folder given looks for them (:mod:`orchestration.engines.cache`).  Here,
#: not in :mod:`fmus.build` (which loads both pythonfmu builders), so the command line
#: declares its options without importing the build.
DEFAULT_OUTS = {2: Path("build") / "fmus", 3: Path("build") / "fmus3"}
