"""The results file of a sweep (orchestration/sweep/results_file.py): rows flushed as they
come, synced to the disk per row only when asked, a line cut short dropped when read."""

import os
import subprocess
import sys

import pytest

from orchestration.sweep import results_file
from orchestration.sweep.results_file import RowWriter, read_rows

COLUMNS = ["run_id", "metric", "status"]


@pytest.fixture
def fsyncs(monkeypatch):
    calls = []
    real = os.fsync

    def counting(fd):
        calls.append(fd)
        real(fd)

    monkeypatch.setattr(results_file.os, "fsync", counting)
    return calls


@pytest.mark.parametrize("sync, per_row", [(False, 0), (True, 1)])
def test_rows_are_flushed_each_and_synced_per_row_only_when_asked(tmp_path, fsyncs, sync, per_row):
    path = tmp_path / "results.partial.csv"
    writer = RowWriter(path, COLUMNS, [{"run_id": "a", "metric": "0.5", "status": "ok"}], sync=sync)
    before = len(fsyncs)  # the rewrite of the kept rows (one atomic file) may sync itself
    for k in range(3):
        writer.write({"run_id": f"r{k}", "metric": 0.25 * k, "status": "ok"})
    # flushed: another reader sees every row while the writer is open
    rows = read_rows(path, COLUMNS)
    assert [r["run_id"] for r in rows] == ["a", "r0", "r1", "r2"]
    assert [r["metric"] for r in rows] == ["0.5", "0.0", "0.25", "0.5"]  # repr, exact
    assert len(fsyncs) - before == 3 * per_row
    writer.close()
    assert len(fsyncs) - before == 3 * per_row + 1  # once, at the end
    writer.close()  # closing twice is harmless
    assert len(fsyncs) - before == 3 * per_row + 1


def test_a_writer_killed_mid_row_leaves_the_rows_before_it(tmp_path):
    """SIGKILL of the writing process: every flushed row stays (no fsync needed for that,
    the data is the kernel's), the line it was cut in is dropped when read."""
    path = tmp_path / "results.partial.csv"
    code = (
        "import os, signal\n"
        "from pathlib import Path\n"
        "from orchestration.sweep.results_file import RowWriter\n"
        f"w = RowWriter(Path({str(path)!r}), {COLUMNS!r}, [])\n"
        "for k in range(5):\n"
        "    w.write({'run_id': f'r{k}', 'metric': k, 'status': 'ok'})\n"
        "w.fh.write('r5,5')\n"  # half a row, flushed, then the kill
        "w.fh.flush()\n"
        "os.kill(os.getpid(), signal.SIGKILL)\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True)
    assert done.returncode == -9
    assert [r["run_id"] for r in read_rows(path, COLUMNS)] == ["r0", "r1", "r2", "r3", "r4"]
