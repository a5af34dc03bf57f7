"""A sweep on a cluster: a LocalCluster of 2 workers gives the metrics of the same runs done one
by one; on a real ``dask scheduler`` with two ``dask worker`` processes, one killed midway, every
run is still recorded exactly once."""

from __future__ import annotations

import json
import logging
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from dask.distributed import LocalCluster

from orchestration.results import Results
from orchestration.sweep import load_sweep, read_results, read_rows, run_sweep


@pytest.mark.integration
def test_two_workers_give_the_metrics_of_runs_one_by_one(write_sweep, small_sweep, tmp_path, fmu_dir,
                                                         one_by_one, assert_same_metrics):
    sweep = load_sweep(write_sweep(small_sweep))
    assert len(sweep.points) == 8
    seen = []
    # a cluster named by its address, as `--scheduler` does
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster:
        df = run_sweep(sweep, tmp_path / "out", scheduler=cluster.scheduler_address,
                       fmu_dir=fmu_dir, progress=False, on_row=seen.append)
    assert len(seen) == 8
    # the rows were appended one by one while the sweep ran, and the final table is the file
    assert read_results(tmp_path / "out" / "results.csv").equals(df)
    assert len(set(df["worker"])) == 2, "both workers should have taken runs"
    # the short travel range stops the run: recorded with its error, the sweep went on
    short = df[df["Plant.travel.x"] == 0.0001505]
    assert (short["status"] == "incomplete").all()
    assert short["error"].str.contains("outside the travel range").all()
    assert (df[df["Plant.travel.x"] == 0.0125]["status"] == "ok").all()
    assert sorted(set(df["reference_feed_m_s"])) == pytest.approx([0.01, 0.02])
    expected = one_by_one(sweep, fmu_dir)
    assert_same_metrics(df, expected)
    # the full time series of each run, with its metrics in the sidecar; a run cut short
    # is runs/<id>.partial.csv, never under the name of a complete one
    for rid, status in zip(df["run_id"], df["status"], strict=True):
        whole, partial = (tmp_path / "out" / "runs" / f"{rid}{s}.csv" for s in ("", ".partial"))
        assert whole.exists() == (status == "ok") != partial.exists()
        series = Results.read_csv(whole if status == "ok" else partial)
        assert series.metrics["mean_abs_e_n_um"] == pytest.approx(expected[rid]["mean_abs_e_n_um"])


@pytest.fixture
def dask_processes(tmp_path):
    """A ``dask scheduler`` and two ``dask worker`` processes (no nanny: a killed worker stays
    dead) on 127.0.0.1: ``(address, [worker Popen, ...])``. Each stops by itself (idle
    timeout, lifetime, death timeout) and is killed at the end of the test anyway."""
    dask = str(Path(sys.executable).with_name("dask"))
    info = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen] = []

    def start(*args: str) -> subprocess.Popen:
        proc = subprocess.Popen([dask, *args], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        procs.append(proc)
        return proc

    try:
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
              "--scheduler-file", str(info), "--idle-timeout", "120s")
        deadline = time.monotonic() + 60
        while not info.is_file() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        workers = [start("worker", "--scheduler-file", str(info), "--host", "127.0.0.1",
                         "--nthreads", "1", "--no-nanny", "--name", f"w{i}", "--no-dashboard",
                         "--death-timeout", "30s", "--lifetime", "300s") for i in range(2)]
        yield address, workers
    finally:
        for proc in procs:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)


@pytest.mark.integration
def test_a_worker_killed_midway_loses_no_run_and_repeats_none(write_sweep, resume_sweep, tmp_path,
                                                             fmu_dir, dask_processes):
    address, workers = dask_processes
    sweep = load_sweep(write_sweep(resume_sweep))
    killed = []

    def kill_the_other_worker(row):
        if killed:
            return
        finisher = int(row["worker"].rsplit(":", 1)[1])
        other = next(w for w in workers if w.pid != finisher)  # busy with a run of its own
        other.send_signal(signal.SIGKILL)
        other.wait(timeout=30)
        killed.append(other.pid)

    from dask.distributed import Client

    with Client(address, timeout="30s") as client:
        client.wait_for_workers(2, timeout=60)
        seen = []
        df = run_sweep(sweep, tmp_path / "out", client=client, fmu_dir=fmu_dir, progress=False,
                       on_row=lambda row: (seen.append(row), kill_the_other_worker(row)))
    assert killed, "no worker was killed"
    # every run recorded exactly once, all of them whole
    assert sorted(r["run_id"] for r in seen) == sorted(p.run_id for p in sweep.points)
    assert list(df["run_id"]) == [p.run_id for p in sweep.points]
    assert (df["status"] == "ok").all(), df["error"].tolist()
    pids = [int(w.rsplit(":", 1)[1]) for w in df["worker"]]
    assert pids.count(killed[0]) <= 1, "the killed worker finished at most the run before the kill"
    assert len(read_rows(tmp_path / "out" / "results.csv", sweep.columns)) == len(sweep.points)


def test_local_workers_keep_glibcs_malloc_thresholds(monkeypatch):
    """Dask's nanny sets MALLOC_TRIM_THRESHOLD_ = 65536 in its workers (which fixes glibc's
    mmap threshold, so every large temporary is page-faulted anew); a LocalCluster of ours
    leaves it unset and keeps Dask's other settings (one BLAS thread per worker)."""
    import dask

    from orchestration.sweep.cluster import dask_client

    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    assert dask.config.get("distributed.nanny.pre-spawn-environ")["MALLOC_TRIM_THRESHOLD_"] == 65536
    with dask_client(workers=1) as client:
        env = client.run(lambda: {k: os.environ.get(k) for k in ("MALLOC_TRIM_THRESHOLD_",
                                                                  "OMP_NUM_THREADS")})
    assert list(env.values()) == [{"MALLOC_TRIM_THRESHOLD_": None, "OMP_NUM_THREADS": "1"}]
