"""``backend = "batch"``: a sweep's points run as batches give the results of the same runs
done one by one by the direct backend (issue 13, item 3), time series and resume included."""

from __future__ import annotations

import numpy as np
import pytest

from orchestration.results import Results
from orchestration.run import run
from orchestration.sweep import METRICS, load_sweep, make_reference, read_results, run_sweep


def _direct(p):
    table = make_reference(p.image, p.reference, p.trajectory).table
    return run(table, contour=p.controller != "acceleration", backend="direct",
               parameters=p.parameters)


def _close(got: float, want: float, metric: str, position: float) -> bool:
    # e_contour is a difference of positions: 1e-12 of the position scale (tests/batch)
    scale = position * 1e6 if "e_contour" in metric else abs(want)
    return abs(got - want) <= 1e-12 * scale


@pytest.mark.integration
def test_a_batch_sweep_gives_the_direct_runs_and_resumes(write_sweep, small_sweep, tmp_path):
    sweep = load_sweep(write_sweep(small_sweep.replace('backend = "fmi"', 'backend = "batch"')))
    assert sweep.backend == "batch" and len(sweep.points) == 8
    out = tmp_path / "out"
    df = run_sweep(sweep, out, workers=2, progress=False)
    assert list(df["run_id"]) == [p.run_id for p in sweep.points]
    for p, (_, row) in zip(sweep.points, df.iterrows(), strict=True):
        want = _direct(p)
        assert row["status"] == ("ok" if want.complete else "incomplete"), row["error"]
        assert row["error"] == (want.error or "")
        assert row["steps"] == len(want.df)
        position = np.abs(want.df[["q_true.x", "q_true.y"]].to_numpy()).max()
        for m in METRICS:
            assert _close(row[m], want.metrics[m], m, position), (p.run_id, m)
        name = f"{p.run_id}.csv" if want.complete else f"{p.run_id}.partial.csv"  # cut short: partial
        series = Results.read_csv(out / "runs" / name).df
        assert list(series.columns) == list(want.df.columns) and len(series) == len(want.df)
        np.testing.assert_allclose(series["e_n"], want.df["e_n"], rtol=0, atol=1e-12 * position)
    assert (df["status"] == "incomplete").sum() == 4
    # resume: a killed sweep leaves results.partial.csv without its last rows; only they run again
    lines = (out / "results.csv").read_text().splitlines(keepends=True)
    (out / "results.csv").unlink()
    (out / "results.partial.csv").write_text("".join(lines[:-3]))
    again = []
    resumed = run_sweep(sweep, out, workers=1, resume=True, progress=False, on_row=again.append)
    assert sorted(r["run_id"] for r in again) == sorted(df["run_id"].iloc[-3:])
    pd_equal = resumed.drop(columns=["wall_time_s", "worker", "finished_at"]).equals(
        df.drop(columns=["wall_time_s", "worker", "finished_at"]))
    assert pd_equal
    assert read_results(out / "results.csv").equals(resumed)
    assert not (out / "results.partial.csv").exists()
