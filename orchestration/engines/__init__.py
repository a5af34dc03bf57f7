"""Engines: what steps a system and returns a :class:`~orchestration.engines.master.RawResult`.

- :mod:`~orchestration.engines.master`: the project's master algorithm (Gauss-Seidel or
  Jacobi at a fixed step) over the slave protocol of :mod:`~orchestration.engines.slaves`;
- :mod:`~orchestration.engines.slaves`: the protocol and its direct backend (the
  ``components`` blocks in-process);
- :mod:`~orchestration.engines.fmu_slave`, :mod:`~orchestration.engines.fmu3_slave`: the
  same protocol over FMI 2.0 and FMI 3.0 FMUs (fmpy);
- :mod:`~orchestration.engines.batch`: N runs of the paper loop in lockstep as numpy arrays,
  from the same block code (Monte Carlo studies);
- :mod:`~orchestration.engines.libcosim`: an SSP run by libcosim (OSP), an engine we did
  not write;
- :mod:`~orchestration.engines.container`: the whole loop as one fmpy container FMU.

Engines know systems (:mod:`orchestration.system`) and FMUs, not files the user writes:
results, SSP archives and the CLI sit above them.
"""
