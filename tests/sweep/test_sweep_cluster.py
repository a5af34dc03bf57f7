"""A sweep on a LocalCluster of 2 workers gives the metrics of the same runs done one by one."""

from __future__ import annotations

import logging

import pytest
from dask.distributed import LocalCluster

from orchestration.results import Results
from orchestration.sweep import load_sweep, read_results, run_sweep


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
    short = df[df["Plant.travel.x"] == 0.00012]
    assert (short["status"] == "incomplete").all()
    assert short["error"].str.contains("outside the travel range").all()
    assert (df[df["Plant.travel.x"] == 0.0125]["status"] == "ok").all()
    assert sorted(set(df["reference_feed_m_s"])) == pytest.approx([0.01, 0.02])
    expected = one_by_one(sweep, fmu_dir)
    assert_same_metrics(df, expected)
    # the full time series of each run, with its metrics in the sidecar
    for rid in df["run_id"]:
        series = Results.read_csv(tmp_path / "out" / "runs" / f"{rid}.csv")
        assert series.metrics["mean_abs_e_n_um"] == pytest.approx(expected[rid]["mean_abs_e_n_um"])
