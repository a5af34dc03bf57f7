"""Killing a sweep midway and resuming it runs only the missing runs, with the same table."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from orchestration.sweep import load_sweep, read_results, read_rows

ROOT = Path(__file__).resolve().parents[2]


CONTOURING = Path(sys.executable).with_name("contouring")


def cli(*args: str) -> list[str]:
    return [str(CONTOURING), *args]


def rows_in(path: Path) -> int:
    if not path.is_file():
        return 0
    return max(0, len(path.read_text().splitlines()) - 1)


@pytest.mark.integration
def test_kill_then_resume_runs_only_the_missing_runs(write_sweep, resume_sweep, tmp_path, fmu_dir,
                                                     one_by_one, assert_same_metrics):
    path = write_sweep(resume_sweep)
    sweep = load_sweep(path)
    assert len(sweep.points) == 8
    out = tmp_path / "out"
    results = out / "results.partial.csv"  # while the sweep runs: results.csv when it is done
    args = [str(path), "--out", str(out), "--workers", "1", "--fmu-dir", str(fmu_dir)]
    proc = subprocess.Popen(cli("sweep", *args), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while rows_in(results) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        assert proc.poll() is None, "the sweep finished before it could be killed"
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
        proc.stdout.close()
    before = {r["run_id"]: r for r in read_rows(results, sweep.columns)}
    assert 2 <= len(before) < 8

    done = subprocess.run(cli("sweep", *args, "--resume", "--quiet"), cwd=ROOT,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
    resumed = subprocess.run(cli("sweep", *args, "--resume"), cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert re.search(r"8 runs, 8 done, 0 to run", resumed.stdout), resumed.stdout

    assert not results.exists()
    df = read_results(out / "results.csv")
    assert len(df) == 8 and df["run_id"].is_unique
    # the runs done before the kill were not run again
    for rid, row in before.items():
        again = df[df["run_id"] == rid].iloc[0]
        assert (again["worker"], again["finished_at"]) == (row["worker"], row["finished_at"])
    assert len(set(df["worker"])) == 2, "the missing runs ran in the resumed sweep's worker"
    assert_same_metrics(df, one_by_one(sweep, fmu_dir))
