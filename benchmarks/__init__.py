"""Benchmarks of contouring-fmus, run by ``make bench`` (``python -m benchmarks``).

Each module ``benchmarks/bench_*.py`` exposes ``run() -> (title, DataFrame, notes)``;
the runner (:mod:`benchmarks.__main__`) finds them, runs each, prints its table and
writes it into its own section of ``docs/performance.md`` with the machine and the date,
leaving the other sections as they are.  To add a benchmark, drop a ``bench_*.py``
module here.  Benchmarks are never timed unit tests.
"""
