"""The whole system: engines, interoperability, experiments, results, sweeps and the CLI.

The only package that knows all the others (``docs/design.md``): data flows from
``trajectory`` (reference tables) and ``components``/``fmus`` (the blocks) into an engine
here, and out as pandas DataFrames.

- :mod:`orchestration.system`: the system description (components, parameters,
  connections) every engine and archive is made from;
- :mod:`orchestration.run`: the Python API, ``run(table, ...)`` -> :class:`Results`;
- :mod:`orchestration.engines`: the master and its slaves (direct, FMU), libcosim, the
  container FMU;
- :mod:`orchestration.interop`: SSP export and reading;
- :mod:`orchestration.results`: results as tidy DataFrames, metrics, files, plots;
- :mod:`orchestration.experiments`: the paper's experiments, readings and calibration,
  and the linear analysis of the loop;
- :mod:`orchestration.sweep`: parameter sweeps on Dask;
- :mod:`orchestration.cli`: the ``contouring`` command line;
- every file the user asks for is complete or absent: :mod:`components.common.atomic`.
"""
