"""`contouring run` refuses bad input before it starts, survives faults, leaves no partial
file under the name asked for (issue 11).  The refusal contract is ``refused`` in
tests/conftest.py."""

import json
import os
import signal
import subprocess
import sys

import pandas as pd
import pytest

from orchestration.engines.master import INTERRUPTED, simulate
from orchestration.engines.slaves import DirectSlave, ParameterWarning
from orchestration.results import partial_path, sidecar_path
from orchestration.run import RunError, run
from orchestration.system import paper_system

R = 150e-6  # radius of the analytic circle [m]


@pytest.fixture
def ref_csv(circle_reference_csv):
    return circle_reference_csv(0.1)  # the 150 um circle (R) at 15 mm/s, 1000 steps


def run_args(ref_csv, *extra):
    return ["run", "--reference", ref_csv, "--backend", "direct", "--quiet", *extra]


@pytest.mark.parametrize(("extra", "code", "names"), [
    # the blocks' own check, before any slave exists
    (["--set", "Plant.M.x=-1"], 1, ["Plant", "M.x", "> 0"]),
    # a repeated --set is refused, not "last wins"
    (["--set", "Plant.M.x=0.3", "--set", "Plant.M.x=0.4"], 2, ["--set", "Plant.M.x", "twice"]),
    # the circle spans +/-0.15 mm: a 0.1 mm travel is refused before the run
    # (the stage's own pre-run check, its catalogue entry's check_reference hook)
    (["--set", "Plant.travel.x=0.1e-3"], 1, ["Plant (XYStage)", "travel.x", "0.15"]),
    # the look-ahead is bounded to 0 .. 10 samples
    (["--v-ahead", "1e9"], 2, ["--v-ahead", "10"]),
    (["--a-ahead", "11"], 2, ["--a-ahead", "10"]),
])
def test_run_refused_before_start_writes_nothing(refused, ref_csv, tmp_path, extra, code, names):
    out, plot = tmp_path / "o" / "run.csv", tmp_path / "o" / "run.png"
    refused(run_args(ref_csv, *extra, "--out", out, "--plot", plot), code=code, names=names,
            absent=[out.parent])


def test_the_fmu_backend_refuses_a_bad_parameter_like_the_direct_one(ref_csv):
    # checked before the FMUs are even looked for: no FMU directory is needed
    for backend in ("direct", "fmi"):
        with pytest.raises(RunError, match=r"Plant \(XYStage\): parameter 'M.x' must be > 0"):
            run(ref_csv, backend=backend, parameters={"Plant.M.x": -1},
                fmu_dir=ref_csv.parent / "no-fmus")


def test_a_far_fetched_parameter_is_noted(ref_csv):
    # 1e30 kg is 1e30 / 0.3 = 3.33e30 times the default moving mass
    with pytest.warns(ParameterWarning, match=r"Plant.M.x = 1e\+30 is 3.33e\+30 times"):
        run(ref_csv, backend="direct", parameters={"Plant.M.x": 1e30})


def test_a_run_that_fails_midway_keeps_its_record_as_partial(refused, ref_csv, tmp_path):
    # travel 0.3 um beyond the reference's +/-0.15 mm passes the check before the run; with
    # 1 kg on the stage against the controller's nominal 0.3 kg the stage overshoots (by
    # about 0.65 um) where it comes back round to x = R
    out, plot = tmp_path / "run.csv", tmp_path / "run.png"
    result = refused(run_args(ref_csv, "--set", "Plant.travel.x=0.1503e-3", "--set",
                              "Plant.M.x=1", "--set", "Plant.M.y=1", "--out", out, "--plot", plot),
                     code=1, names=["incomplete at t =", "partial results in", "travel"],
                     absent=[out, sidecar_path(out), plot])
    assert str(partial_path(out)) in result.stderr
    meta = json.loads(sidecar_path(partial_path(out)).read_text())
    assert meta["complete"] is False and "outside the travel range" in meta["error"]
    assert partial_path(plot).is_file()
    recorded = pd.read_csv(partial_path(out))
    assert 0 < len(recorded) < 1000  # the 0.1 s circle has 1000 steps


def test_partial_path_inserts_partial_before_the_suffix(tmp_path):
    assert partial_path(tmp_path / "a.b.csv") == tmp_path / "a.b.partial.csv"
    assert partial_path("run.png").name == "run.partial.png"


@pytest.mark.parametrize("fault", ["read-only folder", "full disk"])
def test_a_disk_error_is_one_line_and_leaves_no_file(refused, ref_csv, tmp_path, disk_fault,
                                                     fault):
    out = tmp_path / "run.csv"
    disk_fault(fault)
    cause = "Permission denied" if fault == "read-only folder" else "No space left on device"
    refused(run_args(ref_csv, "--out", out), code=1, names=[f"cannot write {out}", cause],
            absent=[out, sidecar_path(out)])
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_a_plot_into_a_read_only_folder_is_one_line(refused, ref_csv, tmp_path, disk_fault):
    plot = tmp_path / "run.png"
    disk_fault("read-only folder")
    refused(run_args(ref_csv, "--plot", plot), code=1,
            names=[f"cannot write {plot}", "Permission denied"], absent=[plot])


def test_a_plot_name_matplotlib_cannot_write_is_a_usage_error(refused, ref_csv, tmp_path):
    plot = tmp_path / "run.txt"
    refused(run_args(ref_csv, "--plot", plot, "--out", tmp_path / "run.csv"), code=2,
            names=["--plot", ".txt"], absent=[plot, tmp_path / "run.csv"])


class InterruptAt(DirectSlave):
    """The plant, sending SIGINT to this process in its step ``k``."""

    def __init__(self, name, kind, k):
        super().__init__(name, kind)
        self.k, self.n = k, 0

    def do_step(self, t, h):
        self.n += 1
        if self.n == self.k:
            os.kill(os.getpid(), signal.SIGINT)
        super().do_step(t, h)


def test_ctrl_c_stops_the_run_between_steps_as_an_interruption(circle):
    ref = circle(R, 0.015, 0.02)
    system = paper_system().with_parameters({"Plant.q0.x": R})

    def factory(name, kind):
        return InterruptAt(name, kind, 50) if name == "Plant" else DirectSlave(name, kind)

    raw = simulate(system, ref, slave_factory=factory)
    # SIGINT arrives inside step 50 (k = 49); the run stops after it: 50 steps recorded
    assert not raw.complete and raw.error == f"{INTERRUPTED} at t = 0.005000 s"
    assert len(raw.values) == 50
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.integration
def test_terminate_after_a_fatal_initialization_does_not_crash(tmp_path):
    # the crash was a segfault (rc 139), so the check runs in its own process
    code = f"""
import sys
from orchestration.run import build_paper_fmus
from orchestration.engines.fmu_slave import fmu_factory
from orchestration.engines.slaves import SlaveError
build_paper_fmus({str(tmp_path)!r})
slave = fmu_factory({str(tmp_path)!r})("Plant", "XYStage")
slave.setup({{"M.x": -1.0}}, 0.0, 1e-4)   # behind check_parameters' back
try:
    slave.initialize()
except SlaveError as exc:
    print("refused:", exc)
slave.terminate()
slave.terminate()
print("survived")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "refused:" in proc.stdout and "'M.x' must be > 0" in proc.stdout
    assert proc.stdout.rstrip().endswith("survived")


def test_ctrl_c_in_the_cli_is_an_interruption_with_partial_results(refused, ref_csv, tmp_path,
                                                                    monkeypatch):
    import orchestration.run as run_module

    def factory(name, kind):
        return InterruptAt(name, kind, 100) if name == "Plant" else DirectSlave(name, kind)

    monkeypatch.setattr(run_module, "direct_factory", factory)
    out = tmp_path / "run.csv"
    result = refused(run_args(ref_csv, "--out", out), code=130,
                     names=["incomplete at t = 0.010000 s", "interrupted by the user (Ctrl-C)"],
                     absent=[out])
    assert "fatal" not in result.stderr.lower()
    assert len(pd.read_csv(partial_path(out))) == 100


@pytest.mark.integration
def test_paper_with_a_bad_parameter_exits_1_and_does_not_crash(tmp_path):
    # it was a segfault (rc 139) in FMUSlave.terminate after three incomplete runs
    fmus = tmp_path / "fmus"
    from orchestration.run import build_paper_fmus

    build_paper_fmus(fmus)
    proc = subprocess.run(
        [sys.executable, "-c", "from orchestration.cli import main; main()", "paper", "--set",
         "Plant.M.x=-1", "--quiet", "--fmu-dir", str(fmus), "--out", str(tmp_path / "paper")],
        capture_output=True, text=True, timeout=600)
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    assert "Traceback" not in proc.stderr
    assert "Plant (XYStage): parameter 'M.x' must be > 0, got -1.0" in proc.stderr
    assert not (tmp_path / "paper").exists()  # refused before it starts: nothing written


@pytest.mark.integration
def test_ctrl_c_in_paper_ends_the_series(refused, tmp_path, monkeypatch):
    import orchestration.run as run_module

    calls = []

    def factory(name, kind):
        calls.append(name)
        return InterruptAt(name, kind, 100) if name == "Plant" else DirectSlave(name, kind)

    monkeypatch.setattr(run_module, "direct_factory", factory)
    refused(["paper", "--backend", "direct", "--quiet", "--out", tmp_path / "paper"], code=130,
            names=["interrupted by the user (Ctrl-C) at t = 0.010000 s"])
    assert calls.count("Plant") == 1  # the first run only, not the five after it
