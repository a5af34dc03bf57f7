"""Shared fixtures: references derived analytically, not from the trajectory pipeline."""

from __future__ import annotations

import atexit
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest

# the project's FMU cache (fmus.cache_dir) of this test session: never the user's own
# ~/.cache/contouring-fmus (set CONTOURING_FMUS_CACHE to keep one across sessions)
if "CONTOURING_FMUS_CACHE" not in os.environ:
    os.environ["CONTOURING_FMUS_CACHE"] = tempfile.mkdtemp(prefix="contouring-fmus-cache-")
    atexit.register(shutil.rmtree, os.environ["CONTOURING_FMUS_CACHE"], True)


def analytic_circle(radius: float, speed: float, duration: float, ramp: float = 0.02,
                    h: float = 1e-4, a_ahead: float = 0.5) -> dict[str, np.ndarray]:
    """A counter-clockwise circle from (R, 0) with a raised-cosine speed ramp.

    Speed ``s'(t) = v (1 - cos(pi t / T)) / 2`` for ``t < T``, then ``v``; the references
    are the exact derivatives: tangential ``s''`` plus centripetal ``s'^2 / R``.  The
    acceleration is taken ``a_ahead`` samples ahead: 0.5 gives the mean acceleration over
    the sample, which is what a held (ZOH) current must produce.
    """
    t = np.arange(round(duration / h)) * h
    ref = _circle_at(t, radius, speed, ramp)
    ahead = _circle_at(t + a_ahead * h, radius, speed, ramp)
    ref["a_ref.x"], ref["a_ref.y"] = ahead["a_ref.x"], ahead["a_ref.y"]
    return ref


def _circle_at(t: np.ndarray, radius: float, speed: float, ramp: float) -> dict[str, np.ndarray]:
    T = ramp
    in_ramp = t < T
    sd = np.where(in_ramp, speed * (1 - np.cos(np.pi * t / T)) / 2, speed)
    sdd = np.where(in_ramp, speed * np.pi / (2 * T) * np.sin(np.pi * t / T), 0.0)
    s = np.where(in_ramp, speed * (t - T / np.pi * np.sin(np.pi * t / T)) / 2,
                 speed * T / 2 + speed * (t - T))
    th = s / radius
    c, sn = np.cos(th), np.sin(th)
    return {
        "t": t,
        "q_ref.x": radius * c,
        "q_ref.y": radius * sn,
        "v_ref.x": -sd * sn,
        "v_ref.y": sd * c,
        "a_ref.x": -sdd * sn - sd**2 / radius * c,
        "a_ref.y": sdd * c - sd**2 / radius * sn,
    }


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The four FMUs, built once per session into a private directory (never the FMU cache
    of the session); the tests only read them."""
    from orchestration.run import build_paper_fmus

    out = tmp_path_factory.mktemp("fmus")
    build_paper_fmus(out)
    return out


@pytest.fixture(scope="session")
def fmu3_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The four FMI 3.0 FMUs, built once per session into a temporary directory."""
    from orchestration.run import build_paper_fmus

    out = tmp_path_factory.mktemp("fmus3")
    build_paper_fmus(out, fmi_version=3)
    return out


@pytest.fixture
def circle():
    """Factory for :func:`analytic_circle`."""
    return analytic_circle


def check_refusal(args, *, code: int = 1, names=(), absent=(), input=None):
    """Run ``contouring ARGS`` in-process and assert it refused as a user error should.

    The exit code is ``code`` (2 for a usage error, 1 for a bad input, 130 for Ctrl-C;
    0 to check a success: then stderr holds no error), the message on stderr is one or two
    lines and names each of ``names`` (case-
    insensitive), no traceback is printed, and no path of ``absent`` exists (nothing
    under an output name unless it is complete).  Returns the click result.
    """
    from click.testing import CliRunner

    from orchestration.cli import main

    result = CliRunner().invoke(main, [str(a) for a in args], input=input)
    assert result.exception is None or isinstance(result.exception, SystemExit), (
        f"uncaught {type(result.exception).__name__}: {result.exception}")
    assert result.exit_code == code, (result.exit_code, result.output)
    err = result.stderr.strip()
    assert "Traceback" not in result.output
    message = [line for line in err.splitlines()
               if line.strip() and not line.startswith(("Usage:", "Try ", "note:"))]
    assert 1 <= len(message) <= 2 if code else not message, err
    for name in names:
        assert str(name).lower() in err.lower(), (name, err)
    for path in absent:
        assert not Path(path).exists(), f"{path} was written"
    return result


@pytest.fixture
def refused():
    """:func:`check_refusal`, for tests in any folder (the CLI's refusal contract)."""
    return check_refusal


def spoil_cell(path, line: int, column: int, text: str) -> None:
    """Replace cell ``column`` of CSV line ``line`` (0 = the header) of ``path`` by ``text``."""
    lines = Path(path).read_text().splitlines()
    cells = lines[line].split(",")
    cells[column] = text
    lines[line] = ",".join(cells)
    Path(path).write_text("\n".join(lines) + "\n")


@pytest.fixture
def spoil():
    """:func:`spoil_cell`: put a NaN, an inf or text into one cell of a CSV file."""
    return spoil_cell


@pytest.fixture
def circle_reference_csv(tmp_path):
    """``(duration [s]) -> path``: the analytic 150 um circle at 15 mm/s as a reference
    table CSV (with its sidecar) in the test's folder."""
    import pandas as pd

    from trajectory.table import COLUMNS, ReferenceTable

    def make(duration: float = 0.1) -> Path:
        ref = analytic_circle(150e-6, 0.015, duration)
        speed = np.hypot(ref["v_ref.x"], ref["v_ref.y"])
        ref["s"] = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1])
                                                     * np.diff(ref["t"]))])
        table = ReferenceTable(pd.DataFrame(ref)[list(COLUMNS)], {"source": "analytic circle"})
        return table.to_csv(tmp_path / "circle.csv")

    return make


@pytest.fixture
def disk_fault(monkeypatch):
    """``f(fault)``: make writing fail as a ``"read-only folder"`` does (no temporary file
    can be made) or as a ``"full disk"`` does (a DataFrame's ``to_csv``, and the results'
    fast CSV writer, write half their rows, then ENOSPC).  (Tests may run as root, so chmod
    would not do.)"""
    import errno
    import os
    import tempfile

    import pandas as pd

    def fail(fault: str) -> None:
        if fault == "read-only folder":
            def mkstemp(*args, dir=None, **kwargs):
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dir))

            monkeypatch.setattr(tempfile, "mkstemp", mkstemp)
        elif fault == "full disk":
            real = pd.DataFrame.to_csv

            def to_csv(self, path, *args, **kwargs):
                real(self.iloc[: len(self) // 2], path, *args, **kwargs)
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

            monkeypatch.setattr(pd.DataFrame, "to_csv", to_csv)
            from orchestration import results

            real_fast = results.write_csv_exact

            def write_csv_exact(df, path, header):
                real_fast(df.iloc[: len(df) // 2], path, header)
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

            monkeypatch.setattr(results, "write_csv_exact", write_csv_exact)
        else:
            raise ValueError(f"fault must be 'read-only folder' or 'full disk', got {fault!r}")

    return fail


def write_gains(path, block, values):
    """A complete gains file of ``block`` with ``values`` (a placeholder noise constraint)."""
    from orchestration.tuning import gains as gains_file

    g = gains_file.GainsFile(
        tune=gains_file.Tune(status="complete", block=block, objective="mean_abs_e_contour_um",
                             objective_value=1.0),
        gains=values,
        constraints={"current_noise": gains_file.Constraint(value=0.1, bound=0.2, unit="A",
                                                            satisfied=True, active=False)})
    return gains_file.write(g, path)


def write_table1_none(path):
    """The per-axis loop's gains file at Table 1's Kp, Kv (the benchmark's tuned 'none')."""
    from components.catalogue import default_parameters

    table1 = default_parameters("AccelerationDOB")
    return write_gains(path, "none", {f"Controller.{g}.{a}": float(table1[f"{g}.{a}"])
                                      for g in ("Kp", "Kv") for a in "xy"})


def table1_gains_dir(folder):
    """``folder/gains`` holding only the per-axis loop's gains at Table 1 (the benchmark's
    --gains-dir for a test that needs no tuned contour block)."""
    gains = folder / "gains"
    gains.mkdir()
    write_table1_none(gains / "none.toml")
    return gains
