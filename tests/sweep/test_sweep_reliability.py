"""A sweep's faults: incomplete runs, a folder of another sweep, bad flags, the user's FMUs, Ctrl-C.

Every case ends with a message naming the input, no traceback, and nothing lost.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from orchestration.cli import main
from orchestration.sweep import load_sweep, read_results, read_rows, results_path
from orchestration.sweep.reporting import summary_table


def sweep_cli(*args: str):
    return CliRunner().invoke(main, ["sweep", *map(str, args)])


@pytest.fixture(scope="module")
def finished(tmp_path_factory, faulty_sweep):
    """The FAULTY sweep (``tests/sweep/conftest.py``) run once through the CLI:
    ``(sweep file, out folder, result)``."""
    root = tmp_path_factory.mktemp("faulty")
    path = root / "faulty.toml"
    path.write_text(faulty_sweep, encoding="utf-8")
    out = root / "out"
    return path, out, sweep_cli(path, "--out", out, "--workers", 1)


def copy_of(finished, tmp_path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(finished[1], out)
    return out


@pytest.mark.integration
def test_incomplete_runs_exit_non_zero_and_stay_out_of_the_summary(finished):
    path, out, result = finished
    assert result.exit_code == 1, result.output
    assert "2 of 4 runs did not complete" in result.stderr
    assert "Traceback" not in result.output
    df = read_results(out / "results.csv")
    assert list(df["status"]) == ["ok", "ok", "incomplete", "incomplete"]
    # results.csv keeps the partial metrics, marked by the status ...
    assert df["mean_abs_e_n_um"].notna().all()
    # ... the summary and table.md leave them out, and say so
    table = summary_table(load_sweep(path), df)
    assert table["mean_abs_e_n [um]"].notna().tolist() == [True, True, False, False]
    text = (out / "table.md").read_text()
    assert "2 of 4 runs did not complete" in text and "left out" in text
    # one convention: SI in results.csv, the reference's feed of 10 mm/s is 0.01 m/s
    assert df["reference_feed_m_s"].tolist() == pytest.approx([0.01] * 4)
    assert df["reference_size_m"].tolist() == pytest.approx([0.3e-3] * 4)


@pytest.mark.integration
def test_resume_refuses_a_folder_of_another_sweep(finished, tmp_path, faulty_sweep):
    out = copy_of(finished, tmp_path)
    before = (out / "results.csv").read_bytes()
    other = tmp_path / "other.toml"
    # another sweep with the same columns (only its feed differs)
    other.write_text(faulty_sweep.replace('name = "faulty"', 'name = "other"')
                     .replace("feed = [0.01]", "feed = [0.02]"), encoding="utf-8")
    result = sweep_cli(other, "--out", out, "--resume")
    assert result.exit_code == 1
    assert "holds another sweep ('faulty'" in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert (out / "results.csv").read_bytes() == before


@pytest.mark.integration
def test_resume_refuses_a_folder_that_does_not_say_which_sweep_wrote_it(finished, tmp_path):
    out = copy_of(finished, tmp_path)
    (out / "sweep.json").unlink()
    result = sweep_cli(finished[0], "--out", out, "--resume")
    assert result.exit_code == 1
    assert "no readable sweep.json" in result.output


@pytest.mark.integration
def test_resume_of_the_same_sweep_runs_nothing_again(finished, tmp_path):
    out = copy_of(finished, tmp_path)
    before = read_results(out / "results.csv")
    result = sweep_cli(finished[0], "--out", out, "--resume")
    assert "4 runs, 4 done, 0 to run" in result.output
    assert result.exit_code == 1  # the two incomplete runs are still incomplete
    assert read_results(out / "results.csv").equals(before)


@pytest.mark.parametrize("address", ["bogus", "tcp://127.0.0.1:port"])
def test_a_bad_scheduler_address_is_a_usage_error(tmp_path, address, faulty_sweep):
    path = tmp_path / "s.toml"
    path.write_text(faulty_sweep, encoding="utf-8")
    result = sweep_cli(path, "--out", tmp_path / "out", "--scheduler", address)
    assert result.exit_code == 2
    assert f"--scheduler': {address!r} is not a Dask scheduler address" in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("damage", ["missing", "not-a-zip"])
def test_the_users_fmu_dir_is_checked_never_rebuilt(tmp_path, damage, faulty_sweep):
    fmus = tmp_path / "my-fmus"
    fmus.mkdir()
    mine = {name: f"my own {name}".encode() for name in ("XYStage", "AccelerationDOB",
                                                         "TrajectoryReference")}
    if damage == "not-a-zip":
        mine["SlidingModeContour"] = b"my own SlidingModeContour"
    for name, data in mine.items():
        (fmus / f"{name}.fmu").write_bytes(data)
    path = tmp_path / "s.toml"
    path.write_text(faulty_sweep.replace('"direct"', '"fmi"'), encoding="utf-8")
    result = sweep_cli(path, "--out", tmp_path / "out", "--fmu-dir", fmus)
    assert result.exit_code == 1
    assert "--fmu-dir" in result.output and "SlidingModeContour.fmu" in result.output
    assert "leave out --fmu-dir" in result.output
    # nothing of the user's was touched, nothing was written
    assert {p.name: p.read_bytes() for p in fmus.iterdir()} == {f"{n}.fmu": d for n, d in mine.items()}
    assert not (tmp_path / "out").exists()


@pytest.mark.integration
@pytest.mark.parametrize(("signum", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_ctrl_c_or_sigterm_says_how_to_resume_and_leaks_nothing(tmp_path, faulty_sweep, signum, code):
    path, out, proc = _sweep_process(tmp_path, faulty_sweep, "--quiet")
    try:
        deadline = time.monotonic() + 60
        while (len(read_rows(results_path(out), load_sweep(path).columns)) < 1
               and proc.poll() is None and time.monotonic() < deadline):
            time.sleep(0.05)
        assert proc.poll() is None, "the sweep ended before the signal"
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signum)  # what a terminal's Ctrl-C does: the whole group
        else:
            proc.send_signal(signum)  # the client only, as kill or a batch scheduler does
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == code, err
    assert "Traceback" not in err and "leaked semaphore" not in err, err
    last = err.strip().splitlines()[-1]
    assert last.startswith("interrupted: ") and last.endswith(f"--out {out} --resume"), err
    assert "results.partial.csv" in last
    recorded = int(last.split()[1])
    assert 1 <= recorded < 32
    # unfinished: what was recorded stays for --resume, never under the finished name
    assert not (out / "results.csv").exists()
    assert len(read_rows(out / "results.partial.csv", load_sweep(path).columns)) == recorded


def test_a_sweep_too_big_is_refused_in_one_line_before_anything_is_allocated(tmp_path, faulty_sweep):
    path = tmp_path / "huge.toml"
    path.write_text(faulty_sweep.replace("feed = [0.01]",
                                         "feed = { start = 0.005, stop = 0.05, num = 100000000 }"),
                    encoding="utf-8")
    start = time.perf_counter()
    result = sweep_cli(path, "--out", tmp_path / "out")
    assert time.perf_counter() - start < 10  # 1e8 values would take minutes and gigabytes
    assert result.exit_code == 1
    assert result.output.strip().splitlines() == [
        "Error: [vary] 'feed': num = 100000000 gives 100000000 values, more than the 50000 runs a "
        "sweep may have"]
    assert not (tmp_path / "out").exists()


def _sweep_process(tmp_path, faulty_sweep, *extra):
    many = faulty_sweep.replace("feed = [0.01]", "feed = { start = 0.005, stop = 0.02, num = 16 }") \
                 .replace('"Plant.travel.x" = [0.0125, 0.0001505]\n', "")
    path = tmp_path / "many.toml"
    path.write_text(many, encoding="utf-8")
    out = tmp_path / "out"
    contouring = Path(sys.executable).with_name("contouring")
    proc = subprocess.Popen([str(contouring), "sweep", str(path), "--out", str(out), "--workers", "1",
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    return path, out, proc


@pytest.mark.integration
def test_ctrl_c_while_the_cluster_starts_exits_130_not_aborted(tmp_path, faulty_sweep):
    _, out, proc = _sweep_process(tmp_path, faulty_sweep)
    try:
        first = proc.stdout.readline()  # "sweep 'x': 32 runs ... on a local cluster": it starts now
        assert first.startswith("sweep "), first
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=10)
    assert proc.returncode == 130, err
    assert "Aborted!" not in err and "Traceback" not in err, err
    assert "interrupted" in err.strip().splitlines()[-1]
    assert not (out / "results.csv").exists()
