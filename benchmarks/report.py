"""Machine description and the sections of ``docs/performance.md``.

A benchmark's section sits between two markers named after its module, so each
benchmark rewrites its own section only::

    <!-- benchmark bench_trajectory: start -->
    ## Trajectory generation time ...
    <!-- benchmark bench_trajectory: end -->
"""

from __future__ import annotations

import datetime
import os
import platform
import re
from pathlib import Path

import pandas as pd

from orchestration.sweep.reporting import markdown_table

PERFORMANCE_MD = Path(__file__).resolve().parents[1] / "docs" / "performance.md"
HEADER = """# Performance

Measured by `make bench` (`python -m benchmarks`); each section is rewritten by its own
benchmark module in `benchmarks/` and says the machine and the date it was measured on.
The machine is shared with other work, so numbers can vary by some ten per cent between
runs.
"""


def cpu_model() -> str:
    """The CPU model name (``/proc/cpuinfo`` on Linux, else :func:`platform.processor`)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def machine() -> str:
    """``"<CPU model>, <n> cores, Linux 6.x, Python 3.11.x"``."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return (f"{cpu_model()}, {cores} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}")


def today() -> str:
    return datetime.date.today().isoformat()


def section(name: str, title: str, table: pd.DataFrame, notes: str, when: str, where: str) -> str:
    """The markdown of one benchmark's section, markers included."""
    body = [f"<!-- benchmark {name}: start -->", f"## {title}", "",
            f"Measured {when} on {where} (`python -m benchmarks {name}`).", "",
            markdown_table(table, ".3g", right=True), ""]
    if notes:
        body += [notes.strip(), ""]
    body.append(f"<!-- benchmark {name}: end -->")
    return "\n".join(body)


def update(name: str, text: str, path: Path = PERFORMANCE_MD) -> Path:
    """Replace the section of benchmark ``name`` in ``path`` (appended if absent)."""
    old = path.read_text(encoding="utf-8") if path.is_file() else HEADER
    pattern = re.compile(rf"<!-- benchmark {re.escape(name)}: start -->.*?"
                         rf"<!-- benchmark {re.escape(name)}: end -->", re.S)
    if pattern.search(old):
        new = pattern.sub(lambda _m: text, old, count=1)
    else:
        new = old.rstrip("\n") + "\n\n" + text + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(new if new.endswith("\n") else new + "\n", encoding="utf-8")
    return path
