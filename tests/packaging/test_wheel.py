"""The project installed from its wheel, not from the repository, runs the paper.

The wheel is built from the working tree and installed (``--no-deps``) into a fresh venv,
which borrows the test venv's dependencies through a ``.pth`` line: a plain path entry,
so the test venv's own editable install of the project is *not* active there. Then
``contouring paper`` runs in a folder outside the repository.
"""

from __future__ import annotations

import csv
import shutil
import site
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def check(args: list[str], **kwargs) -> subprocess.CompletedProcess:
    done = subprocess.run(args, capture_output=True, text=True, timeout=300, **kwargs)
    assert done.returncode == 0, f"{args}: {done.stdout}\n{done.stderr}"
    return done


_EVERYWHERE = shutil.ignore_patterns("__pycache__", "*.egg-info", ".*_cache", "*.fmu")
#: Folders of the working tree's top level that are not sources (``orchestration/results/``
#: is a package, so a results folder is left out only at the top).
_TOP = {".git", ".venv", "build", "results", "out"}


def _not_sources(folder: str, names: list[str]) -> set[str]:
    top = _TOP.intersection(names) if Path(folder) == ROOT else set()
    return top | _EVERYWHERE(folder, names)


@pytest.mark.integration
def test_the_installed_wheel_runs_the_paper_outside_the_repository(tmp_path):
    # from a copy of the sources: a build/ left in the working tree could hold stale files
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=_not_sources)
    wheels = tmp_path / "wheels"
    check([sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "--quiet", "-w", str(wheels)])
    (wheel,) = wheels.glob("contouring_fmus-*.whl")

    venv = tmp_path / "venv"
    check([sys.executable, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    check([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "--no-index",
           "--quiet", str(wheel)])
    purelib = Path(check([str(python), "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"])
                   .stdout.strip())
    (purelib / "_test_dependencies.pth").write_text("\n".join(site.getsitepackages()) + "\n")

    away = tmp_path / "elsewhere"
    away.mkdir()
    where = check([str(python), "-c", "import orchestration; print(orchestration.__file__)"], cwd=away)
    assert Path(where.stdout.strip()).is_relative_to(purelib), "the project came from the repository"

    check([str(venv / "bin" / "contouring"), "paper", "--backend", "direct", "--out", "paper"], cwd=away)
    with (away / "paper" / "summary.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["experiment"], r["controller"]) for r in rows] == [
        ("circle", "acceleration"), ("circle", "acceleration+contour"),
        ("freeform", "acceleration"), ("freeform", "acceleration+contour")]
    # the contour controller lowers the mean contour error on both shapes (the paper's claim)
    for plain, contour in (rows[0:2], rows[2:4]):
        assert float(contour["mean_abs_e_n_um"]) < float(plain["mean_abs_e_n_um"])
