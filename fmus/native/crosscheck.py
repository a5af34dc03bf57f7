"""The native FMUs in the FMI Cross-Check layout (``contouring fmus cross-check``).

``fmus/<FMI version>/cs/<platform>/contouring-fmus/<version>/<Model>/`` per FMU, holding
``<Model>.fmu``, ``<Model>_ref.opt`` (start, stop, step, tolerance), ``<Model>_in.csv`` (the
inputs, for a model that has any), ``<Model>_ref.csv`` (the reference result: time, then
every output, one row per step of the default experiment) and ``README.md``, as the
Cross-Check rules ask and ``fmpy.cross_check.validate_vendor_repo.validate_test_fmu``
checks (a test runs it).  The reference results are fmpy's simulation of the FMU itself
(``fmpy.simulate_fmu``, fixed step 1e-4 s), on inputs of a few micrometres and tenths of an
ampere for the blocks that have inputs.
"""

from __future__ import annotations

import math
import shutil
from collections.abc import Mapping
from pathlib import Path

from components.catalogue import SAMPLE_PERIOD

#: Tool name of the layout's path.
TOOL = "contouring-fmus"
PLATFORMS = {2: "linux64", 3: "x86_64-linux"}


def _signal(names: list[str], stop: float):
    """The inputs: time, then each input a sine of a few um (a current: 0.3 A)."""
    import numpy as np

    t = np.arange(round(stop / SAMPLE_PERIOD) + 1) * SAMPLE_PERIOD
    signal = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    signal["time"] = t
    for k, name in enumerate(names):
        amplitude = 0.3 if name.startswith("i.") else 1e-5
        signal[name] = amplitude * np.sin(2 * math.pi * (k + 1) * 20.0 * t)
    return signal


def _write_csv(path: Path, table) -> None:
    names = table.dtype.names
    lines = [",".join(f'"{n}"' for n in names)]
    lines += [",".join(repr(float(row[n])) for n in names) for row in table]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def write_cross_check(out_dir: str | Path, fmus: Mapping[str, Path], fmi_version: int,
                      version: str) -> list[Path]:
    """Write the FMUs ``fmus`` (name -> path) in the Cross-Check layout under ``out_dir``;
    returns the model folders."""
    from fmpy import read_model_description, simulate_fmu

    root = Path(out_dir) / "fmus" / f"{fmi_version}.0" / "cs" / PLATFORMS[fmi_version] / TOOL / version
    folders = []
    for name, fmu in fmus.items():
        folder = root / name
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(fmu, folder / f"{name}.fmu")
        md = read_model_description(str(fmu))
        stop = float(md.defaultExperiment.stopTime)
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        signal = _signal(inputs, stop) if inputs else None
        if signal is not None:
            _write_csv(folder / f"{name}_in.csv", signal)
        result = simulate_fmu(str(fmu), start_time=0.0, stop_time=stop, step_size=SAMPLE_PERIOD,
                              output_interval=SAMPLE_PERIOD, input=signal)
        _write_csv(folder / f"{name}_ref.csv", result)
        (folder / f"{name}_ref.opt").write_text(
            f"StartTime, 0.0\nStopTime, {stop!r}\nStepSize, {SAMPLE_PERIOD!r}\nRelTol, 0.0001\n",
            encoding="utf-8")
        (folder / "README.md").write_text(
            f"# {name}\n\nNative FMI {fmi_version}.0 co-simulation FMU of contouring-fmus {version} "
            f"(`contouring fmus build --native`): the block's C law behind a C FMI layer, no "
            f"Python.\n\n`{name}_ref.csv` is fmpy's simulation of this FMU with a fixed "
            f"communication step of {SAMPLE_PERIOD:g} s from 0 to {stop:g} s"
            + (f" on the inputs of `{name}_in.csv`" if inputs else "") + ".\n", encoding="utf-8")
        folders.append(folder)
    return folders
