"""`contouring run` refuses bad input before it starts, survives faults, leaves no partial
file under the name asked for (issue 11).  The refusal contract is ``refused`` in
tests/conftest.py."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from orchestration.engines.interrupts import INTERRUPTED, TERMINATED
from orchestration.engines.master import simulate
from orchestration.engines.slaves import DirectSlave, ParameterWarning
from orchestration.results import Results, partial_path, sidecar_path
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
    """The plant, sending ``signum`` (SIGINT: a Ctrl-C) to this process in its step ``k``."""

    def __init__(self, name, kind, k, signum=signal.SIGINT):
        super().__init__(name, kind)
        self.k, self.n, self.signum = k, 0, signum

    def do_step(self, t, h):
        self.n += 1
        if self.n == self.k:
            os.kill(os.getpid(), self.signum)
        super().do_step(t, h)


@pytest.mark.parametrize(("signum", "message"), [(signal.SIGINT, INTERRUPTED),
                                                (signal.SIGTERM, TERMINATED)])
def test_ctrl_c_and_sigterm_stop_the_run_between_steps_as_an_interruption(circle, signum, message):
    ref = circle(R, 0.015, 0.02)
    system = paper_system().with_parameters({"Plant.q0.x": R})

    def factory(name, kind):
        return InterruptAt(name, kind, 50, signum) if name == "Plant" else DirectSlave(name, kind)

    before = signal.getsignal(signal.SIGTERM)
    raw = simulate(system, ref, slave_factory=factory)
    # the signal arrives inside step 50 (k = 49); the run stops after it: 50 steps recorded
    assert not raw.complete and raw.error == f"{message} at t = 0.005000 s"
    assert len(raw.values) == 50
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    assert signal.getsignal(signal.SIGTERM) is before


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


@pytest.mark.parametrize(("signum", "code", "message"), [(signal.SIGINT, 130, INTERRUPTED),
                                                        (signal.SIGTERM, 143, TERMINATED)])
def test_ctrl_c_or_sigterm_in_the_cli_is_an_interruption_with_partial_results(
        refused, ref_csv, tmp_path, monkeypatch, signum, code, message):
    import orchestration.run as run_module

    def factory(name, kind):
        return InterruptAt(name, kind, 100, signum) if name == "Plant" else DirectSlave(name, kind)

    monkeypatch.setattr(run_module, "direct_factory", factory)
    out, plot = tmp_path / "run.csv", tmp_path / "run.png"
    result = refused(run_args(ref_csv, "--out", out, "--plot", plot), code=code,
                     names=["incomplete at t = 0.010000 s", message],
                     absent=[out, sidecar_path(out), plot])
    assert "fatal" not in result.stderr.lower()
    assert len(pd.read_csv(partial_path(out))) == 100
    assert json.loads(sidecar_path(partial_path(out)).read_text())["complete"] is False
    assert partial_path(plot).stat().st_size > 0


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


@pytest.mark.parametrize(("signum", "code", "message"), [(signal.SIGINT, 130, INTERRUPTED),
                                                        (signal.SIGTERM, 143, TERMINATED)])
def test_ctrl_c_or_sigterm_in_paper_ends_the_series_with_partial_files(
        refused, tmp_path, monkeypatch, signum, code, message):
    import orchestration.run as run_module

    calls = []

    def factory(name, kind):
        calls.append(name)
        return InterruptAt(name, kind, 100, signum) if name == "Plant" else DirectSlave(name, kind)

    monkeypatch.setattr(run_module, "direct_factory", factory)
    out = tmp_path / "paper"
    result = refused(["paper", "--backend", "direct", "--quiet", "--out", out], code=code,
                     names=[f"{message} at t = 0.010000 s", "summary.partial.csv"],
                     absent=[out / "summary.csv", out / "circle_acceleration.csv", out / "circle.png"])
    assert calls.count("Plant") == 1  # the first run only, not the three after it
    # cut short: under .partial names only, the summary with its status
    assert len(pd.read_csv(out / "circle_acceleration.partial.csv")) == 100
    assert (out / "circle.partial.png").stat().st_size > 0
    summary = pd.read_csv(out / "summary.partial.csv")
    assert list(summary["status"]) == ["incomplete"]
    assert "INCOMPLETE" in result.stdout


@pytest.mark.integration
def test_paper_with_runs_cut_short_marks_them_and_exits_1(tmp_path):
    # k1 = 1e9 A.s/m drives the contour runs out of the stage's travel early
    from click.testing import CliRunner

    from orchestration.cli import main

    out = tmp_path / "paper"
    result = CliRunner().invoke(main, ["paper", "--backend", "direct", "--quiet", "--set",
                                       "Contour.k1=1e9", "--out", str(out)])
    assert result.exit_code == 1 and "Traceback" not in result.output, result.output
    # each cut-short run named with its cause, then one verdict line
    assert result.stderr.count("incomplete: Plant (XYStage)") == 2
    last = result.stderr.strip().splitlines()[-1]
    assert last.startswith("Error: 2 of 4 runs incomplete") and "summary.partial.csv" in last
    for name in ("summary.csv", "circle_acceleration_contour.csv", "circle.png", "freeform.png"):
        assert not (out / name).exists(), name
    summary = pd.read_csv(out / "summary.partial.csv")
    assert list(summary["status"]) == ["ok", "incomplete", "ok", "incomplete"]
    assert summary.columns[-1] == "status"
    for exp in ("circle", "freeform"):
        assert (out / f"{exp}_acceleration.csv").exists()
        assert not (out / f"{exp}_acceleration_contour.csv").exists()
        partial = Results.read_csv(out / f"{exp}_acceleration_contour.partial.csv")
        assert not partial.complete and partial.error
    marked = [line for line in result.stdout.splitlines() if line.rstrip().endswith("INCOMPLETE")]
    assert len(marked) == 2 and all("acceleration+contour" in line for line in marked)


def _started(proc, marker: str, timeout: float = 120) -> str:
    """Read ``proc``'s stderr until ``marker`` appears (the run has started); return it."""
    seen = ""
    deadline = time.monotonic() + timeout
    while marker not in seen and time.monotonic() < deadline and proc.poll() is None:
        seen += proc.stderr.read(1)
    return seen


@pytest.mark.integration
def test_sigterm_from_outside_leaves_partial_results_and_exits_143(tmp_path, circle_reference_csv):
    ref = circle_reference_csv(20.0)  # 200 000 steps: far longer than the test waits
    out = tmp_path / "run.csv"
    contouring = Path(sys.executable).with_name("contouring")
    proc = subprocess.Popen([str(contouring), "run", "--reference", str(ref), "--backend", "direct",
                             "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        seen = _started(proc, "kstep")  # the bar counts thousands of steps: the master steps
        assert proc.poll() is None, seen
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and TERMINATED in err
    assert not out.exists() and not sidecar_path(out).exists()
    partial = Results.read_csv(partial_path(out))
    assert not partial.complete and partial.error.startswith(TERMINATED)
    assert 0 < len(partial.df) < 200_000


def test_check_parameters_checks_each_set_of_values_once_with_checked(monkeypatch):
    """A sweep's points share most components' values: with ``checked`` a set is checked
    once (the block's own checks: with_values, here counted), a new value again, and a bad
    one is refused whether or not its component was checked before."""
    from components.parameters import ParameterError
    from orchestration.engines import slaves

    calls = []
    real = slaves.with_values
    monkeypatch.setattr(slaves, "with_values", lambda *a: calls.append(a) or real(*a))
    system = paper_system()
    checked: set = set()
    slaves.check_parameters(system.components, checked)
    assert len(calls) == len(system.components) == len(checked)  # every component once
    slaves.check_parameters(system.components, checked)
    assert len(calls) == len(system.components)  # the same values: none again
    heavier = system.with_parameters({"Plant.M.x": 0.36})
    slaves.check_parameters(heavier.components, checked)
    assert len(calls) == len(system.components) + 1  # only the plant, its mass new
    with pytest.raises(ParameterError, match="must be > 0"):
        slaves.check_parameters(system.with_parameters({"Plant.M.x": -1.0}).components, checked)
    with pytest.raises(ParameterError, match="must be > 0"):  # a refusal is not kept as checked
        slaves.check_parameters(system.with_parameters({"Plant.M.x": -1.0}).components, checked)
