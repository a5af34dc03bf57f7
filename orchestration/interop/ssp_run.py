"""Running an SSP archive with the project's master or libcosim (:func:`run_ssp`).
"""

from __future__ import annotations

import tempfile
from collections.abc import Iterable
from pathlib import Path

from fmpy.ssp import ssd as fmpy_ssd

from orchestration.engines.fmu_check import check_fmu
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.engines.libcosim import simulate_libcosim
from orchestration.engines.master import MasterError, RawResult, simulate
from orchestration.engines.slaves import SlaveError
from orchestration.interop import (
    player_results,
)
from orchestration.interop.ssp import (
    PARAMETER_SET,
    SSPError,
)
from orchestration.interop.ssp_read import SSPContents, read_ssp
from orchestration.results import Results
from orchestration.system import ENGINES, GAUSS_SEIDEL, JACOBI


def simulate_master(contents: SSPContents, mode: str = GAUSS_SEIDEL) -> RawResult:
    """Run an SSP's system with the project's master over the SSP's own FMUs."""
    system = contents.system
    with tempfile.TemporaryDirectory(prefix="contouring-ssp-fmus-") as tmp:
        by_kind: dict[str, Path] = {}
        for comp in system.components:
            path = Path(contents.fmus[comp.name]).resolve()
            if by_kind.setdefault(comp.kind, path) != path:
                raise SSPError(f"components of kind {comp.kind} use different FMUs "
                               f"({by_kind[comp.kind]}, {path}); the master takes one FMU per kind")
        for kind, path in by_kind.items():
            (Path(tmp) / f"{kind}.fmu").symlink_to(path)
        factory = fmu_factory(tmp)
        times = contents.times
        try:
            return simulate(system, {}, n_steps=times.n_steps, step_size=times.step_size,
                            mode=mode, start_time=times.start_time, slave_factory=factory)
        except (MasterError, SlaveError) as exc:
            raise SSPError(str(exc)) from exc


def run_ssp(path: str | Path, *, engine: str = "master", order: str | None = None,
            label: str | None = None, open_inputs: Iterable[str] = ()) -> Results:
    """Run an SSP archive and return the same tidy results as :func:`orchestration.run.run`.

    Parameters
    ----------
    path : path
        The ``.ssp`` file (:func:`export_ssp` writes one).
    engine : {"master", "libcosim"}
        The project's master over the SSP's FMUs, or libcosim (``libcosimpy``; its
        fixed-step algorithm is Jacobi).
    order : {"gauss-seidel", "jacobi"}, optional
        Execution mode of the master (default Gauss-Seidel, the paper's zero-delay loop);
        libcosim runs Jacobi only and refuses ``"gauss-seidel"``.
    label : str, optional
        Stored in the results' attrs.
    open_inputs : iterable of str, optional
        Inputs left unconnected on purpose (:func:`orchestration.interop.ssp_read.read_ssp`).

    Returns
    -------
    Results
        ``attrs["engine"]`` names the engine, ``attrs["ssp"]`` the file; the reference
        columns are the table the archive carries.
    """
    if engine not in ENGINES:
        raise SSPError(f"engine must be one of {list(ENGINES)}, got {engine!r}")
    if engine == "libcosim" and order not in (None, JACOBI):
        raise SSPError(f"libcosim's fixed-step algorithm is Jacobi; order {order!r} is not "
                       f"available with engine libcosim", parameters=("order", "engine"))
    contents = read_ssp(path, open_inputs=open_inputs)
    for name, fmu in contents.fmus.items():  # each FMU's description against its slave
        try:
            check_fmu(fmu, f"ssd:Component {name!r} ({Path(fmu).name})")
        except SlaveError as exc:
            raise SSPError(str(exc)) from exc
    if engine == "libcosim":
        raw = simulate_libcosim(path, contents.system, contents.fmus, contents.times)
        backend = "libcosim"
    else:
        raw = simulate_master(contents, order or GAUSS_SEIDEL)
        backend = "fmi"
    raw.guids = dict(contents.guids)
    raw.start_values = dict(contents.start_values)  # libcosim's too: what the binding leaves
    return player_results(raw, contents.table, contents.system, backend=backend, label=label,
                          engine=engine, ssp=str(path))


def simulate_ssp_parameters(contents: SSPContents) -> fmpy_ssd.ParameterSet:
    """The SSP's parameter values as fmpy's ``simulate_ssp`` takes them (``parameter_set=``).

    ``fmpy.ssp.simulation.simulate_ssp`` ignores the SSD's ParameterBindings; it applies a
    set named ``<Component>.<parameter>`` and cannot set String variables, so those keep
    their FMU defaults (``docs/interoperability.md``).
    """
    values = fmpy_ssd.ParameterSet(name=PARAMETER_SET)
    for comp in contents.system.components:
        for name, value in comp.parameters.items():
            if not isinstance(value, str):
                values.parameters.append(fmpy_ssd.Parameter(name=f"{comp.name}.{name}", value=value))
    return values
