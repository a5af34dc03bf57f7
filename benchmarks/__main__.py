"""``python -m benchmarks [NAME ...] [--no-write]``: run the benchmark modules.

Without names every ``benchmarks/bench_*.py`` runs, in name order; a name is the module
name with or without ``bench_`` (``trajectory`` or ``bench_trajectory``).  Each prints
its table and rewrites its section of ``docs/performance.md`` (not with ``--no-write``).

A module's ``run()`` returns ``(title, DataFrame, notes)``, or a list of them for several
sections (written as ``<module>``, ``<module>-2``, ...).  A module without a ``run``
function of its own is skipped with a message.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
import time
from pathlib import Path

from benchmarks import report

PACKAGE = Path(__file__).resolve().parent


def discover() -> list[str]:
    """Names of the benchmark modules (``bench_*``), sorted."""
    return sorted(m.name for m in pkgutil.iter_modules([str(PACKAGE)]) if m.name.startswith("bench_"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", help="benchmarks to run (default: all)")
    parser.add_argument("--no-write", action="store_true", help="print only; leave docs/performance.md")
    args = parser.parse_args(argv)
    available = discover()
    wanted = []
    for name in args.names or available:
        module = name if name.startswith("bench_") else f"bench_{name}"
        if module not in available:
            parser.error(f"no benchmark {name!r}; available: {', '.join(available)}")
        wanted.append(module)
    where = report.machine()
    print(f"machine: {where}")
    for name in wanted:
        module = importlib.import_module(f"benchmarks.{name}")
        bench = getattr(module, "run", None)
        if not callable(bench) or getattr(bench, "__module__", None) != module.__name__:
            print(f"\n== {name}: skipped, it defines no run() -> (title, DataFrame, notes)")
            continue
        start = time.perf_counter()
        result = bench()
        elapsed = time.perf_counter() - start
        sections = result if isinstance(result, list) else [result]
        for i, (title, table, notes) in enumerate(sections):
            key = name if i == 0 else f"{name}-{i + 1}"
            print(f"\n== {title} ({key}, {elapsed:.0f} s)\n")
            print(table.to_string(index=False))
            if notes:
                print(f"\n{notes.strip()}")
            if not args.no_write:
                path = report.update(key, report.section(key, title, table, notes, report.today(), where))
                print(f"\nwritten: section {key} of {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
