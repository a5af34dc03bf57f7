"""Running an SSP in libcosim, the Open Simulation Platform's co-simulation engine.

:func:`simulate_libcosim` loads the archive with ``libcosimpy``
(``CosimExecution.from_ssp_file``; the fixed step comes from the SSD's
``osp:FixedStepAlgorithm`` annotation), observes every output of every component with a
time-series observer, runs to the stop time in one ``simulate_until`` and returns the
record as the master's :class:`~orchestration.engines.master.RawResult`, aligned the same way, so
:func:`orchestration.run.to_results` makes the same DataFrame and sidecar of it.

libcosim specifics:

- **time** is integer nanoseconds (``cosim::duration``): the 1e-4 s step is 100 000 ns
  and step ``k`` starts at exactly ``start + k * 100000`` ns.  The SSD gives seconds; the
  loader converts them once.  The record's ``t`` is ``start + k * h`` as in the master.
- **algorithm**: the fixed-step algorithm steps all slaves (in parallel worker threads)
  from the outputs of the previous step, then moves the outputs along the connections:
  the master's ``"jacobi"`` mode.
- **parameters**: libcosim applies the first ``ssd:ParameterBinding`` of each component as
  initial values (the exporter writes one with every value).
- **pythonfmu FMUs** call into the Python C API of the process that loads them.  Here
  that process is this Python interpreter, so its ``libpython`` is loaded already and its
  symbols are global; a Python-free host (libcosim's ``cosim`` CLI) needs the library
  preloaded (``LD_PRELOAD``, see :func:`libpython_path` and ``docs/interoperability.md``).

libcosimpy is an optional dependency: ``pip install 'contouring-fmus[libcosim]'``.
"""

from __future__ import annotations

import ctypes
import sysconfig
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from fmpy import read_model_description

from components.catalogue import spec
from orchestration.engines.foreign import FOREIGN_MODE, ExperimentTimes, InteropError
from orchestration.engines.master import RawResult, record
from orchestration.system import System


class LibcosimError(InteropError):
    """libcosim is missing, cannot load the SSP, or failed; the message says which and why."""


def libpython_path() -> Path | None:
    """The shared ``libpython`` of this interpreter (what a Python-free host must preload).

    ``None`` for an interpreter linked statically (no shared library to preload).
    """
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    libdir = sysconfig.get_config_var("LIBDIR")
    if not name or not libdir or not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    path = Path(libdir) / name
    return path if path.is_file() else None


def python_symbols_global() -> bool:
    """Whether the Python C API is visible to libraries loaded later (the pythonfmu FMUs)."""
    return hasattr(ctypes.CDLL(None), "PyGILState_Ensure")


def _libcosimpy():
    """libcosimpy's classes, imported when a run asks for them: it is an optional extra."""
    try:
        from libcosimpy._internal import get_last_error_message
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError as exc:
        raise LibcosimError(f"libcosim is not installed ({exc}); install it with "
                            f"pip install 'contouring-fmus[libcosim]'") from exc
    except OSError as exc:  # the bundled libcosimc.so cannot be loaded on this machine
        raise LibcosimError(f"libcosimpy's libcosimc cannot be loaded: {exc}") from exc
    return (CosimExecution, CosimObserver, CosimVariableType, CosimLogLevel, log_output_level,
            get_last_error_message)


def simulate_libcosim(ssp: str | Path, system: System, fmus: Mapping[str, Path],
                      experiment: ExperimentTimes) -> RawResult:
    """Run the SSP ``ssp`` in libcosim from its start to its stop time.

    Parameters
    ----------
    ssp : path
        The archive (libcosim unpacks it itself).
    system, fmus, experiment
        What :func:`orchestration.interop.ssp_read.read_ssp` read from it (the outputs to record, their
        kinds, the number of steps; ``experiment`` is its ``times``).

    Returns
    -------
    RawResult
        Columns named and rows aligned as :func:`orchestration.engines.master.simulate` does
        (``mode = "jacobi"``); ``complete = False`` and the libcosim error if a step failed.

    Raises
    ------
    LibcosimError
        If libcosimpy is missing, the interpreter's C API is not visible to the FMUs, or
        libcosim cannot load the SSP.
    """
    (CosimExecution, CosimObserver, CosimVariableType, CosimLogLevel, log_output_level,
     last_error) = _libcosimpy()
    if not python_symbols_global():
        lib = libpython_path()
        raise LibcosimError(
            "the pythonfmu FMUs need the Python C API, which this interpreter does not export; "
            + (f"run with LD_PRELOAD={lib}" if lib else "use a Python built with --enable-shared")
        )
    log_output_level(CosimLogLevel.ERROR)

    def reason() -> str:
        return last_error() or "(libcosim gave no message)"

    n = experiment.n_steps
    try:
        execution = CosimExecution.from_ssp_file(str(Path(ssp).resolve()))
    except AssertionError:  # libcosimpy reports a failed load with assert
        raise LibcosimError(f"libcosim cannot load {str(ssp)!r}: {reason()}") from None
    observer = CosimObserver.create_time_series(buffer_size=n + 1)
    execution.add_observer(observer)

    keys: list[str] = []
    sampled: list[bool] = []
    watched: list[tuple[int, int]] = []
    for name in system.order:
        comp = system.component(name)
        index = execution.slave_index_from_instance_name(name)
        if index is None:
            raise LibcosimError(f"libcosim has no slave {name!r} after loading {str(ssp)!r}")
        refs = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        md = read_model_description(str(fmus[name]))
        for var in md.modelVariables:
            if var.causality != "output":
                continue
            if var.type != "Real":
                raise LibcosimError(f"{name}.{var.name} is {var.type}; only Real outputs are recorded")
            observer.start_time_series(index, refs[var.name], CosimVariableType.REAL)
            keys.append(f"{name}.{var.name}")
            sampled.append(spec(comp.kind).sampled)
            watched.append((index, refs[var.name]))

    start_ns = round(experiment.start_time * 1e9)
    stop_ns = start_ns + n * experiment.step_ns
    t_wall = time.perf_counter()
    ok = execution.simulate_until(stop_ns)
    wall = time.perf_counter() - t_wall
    error = None if ok else f"libcosim: {reason()}"

    columns = []
    for index, ref in watched:
        # libcosimpy trims a sample window by counting step number 0 as empty: read the
        # initial sample (step 0) and steps 1..n separately
        t0, _, first = observer.time_series_real_samples(index, ref, 0, 2)
        times, steps, rest = observer.time_series_real_samples(index, ref, 1, n)
        if list(steps) != list(range(1, len(steps) + 1)) or (t0 and t0[0] != start_ns):
            raise LibcosimError(f"libcosim's record of {keys[len(columns)]} is not one sample per step")
        expected = [start_ns + k * experiment.step_ns for k in steps]
        if list(times) != expected:
            raise LibcosimError(f"libcosim's time points for {keys[len(columns)]} are not "
                                f"start + k * {experiment.step_ns} ns")
        columns.append([*first[:1], *rest])
    length = min(len(c) for c in columns)
    if error is None and length != n + 1:
        error = f"libcosim recorded {length - 1} of {n} steps"
    rec = np.array([c[:length] for c in columns], dtype=float).T
    return record(keys, rec, sampled, start_time=experiment.start_time,
                    step_size=experiment.step_size, mode=FOREIGN_MODE, wall_time=wall, error=error)
