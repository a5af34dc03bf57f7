"""The co-simulation FMUs of the paper's loop: FMI 2.0 (pythonfmu) and FMI 3.0 (pythonfmu3).

One FMU per entry of the block catalogue (:mod:`components.catalogue`).  The vendored
runtime (:mod:`fmus._adapter`, with :mod:`fmus._slave` or :mod:`fmus._slave3` for the
FMI version) declares an entry's ports and parameters as FMI variables
and delegates to its ``components`` block; :mod:`fmus.build` writes each FMU's slave
script (one class named after the entry), packs it with a content-tagged copy of
``components`` into an ``.fmu`` and completes its model description;
:mod:`fmus.portdoc` prints the port tables of ``docs/fmus.md`` from the catalogue.

The runtime is not imported by the project at run time: it runs inside the FMUs (the
build takes one name from it, the start-values file :data:`fmus._adapter.START_FILE`).
"""

import os
from pathlib import Path

from components.catalogue import CATALOGUE, NAMES

#: The FMUs, in the order they are built and documented (the catalogue's order; a block
#: that runs on the direct backend only so far, ``fmu = False``, is not one).
FMU_NAMES = tuple(name for name in NAMES if CATALOGUE[name].fmu)
#: The FMU that carries a reference table (in ``resources/``): the player of the Reference role.
PLAYER = "TrajectoryReference"
#: The FMI versions the build makes.
FMI_VERSIONS = (2, 3)
#: Environment variable that overrides the FMU cache folder (:func:`cache_dir`).
CACHE_ENV = "CONTOURING_FMUS_CACHE"


def cache_dir(fmi_version: int = 2) -> Path:
    """The folder of the project's own FMUs: in the user's cache folder, never the current one.

    ``$CONTOURING_FMUS_CACHE`` if set, else platformdirs' user cache folder (on Linux the
    XDG rule: ``$XDG_CACHE_HOME`` or ``~/.cache``) + ``contouring-fmus``; then ``fmus``
    (FMI 3.0: ``fmus3``). A run in any folder, even a read-only one, builds nothing there.
    """
    import platformdirs

    root = os.environ.get(CACHE_ENV) or platformdirs.user_cache_dir("contouring-fmus", appauthor=False)
    return Path(root) / ("fmus" if fmi_version == 2 else f"fmus{fmi_version}")


#: Where ``contouring fmus build`` writes the FMUs of each FMI version, and where a run
#: with no FMU folder given looks for them (:mod:`orchestration.engines.cache`): the FMU
#: cache (:func:`cache_dir`), fixed when the module is imported.  Here, not in
#: :mod:`fmus.build` (which loads both pythonfmu builders), so the command line declares
#: its options without importing the build.
DEFAULT_OUTS = {2: cache_dir(2), 3: cache_dir(3)}
#: Where ``contouring fmus build --native`` writes the native FMUs of each FMI version by
#: default: ``native-fmus`` (``native-fmus3``) beside the FMU cache (runs never use them
#: unless given as their FMU folder).
NATIVE_OUTS = {version: path.with_name(f"native-{path.name}") for version, path in DEFAULT_OUTS.items()}
