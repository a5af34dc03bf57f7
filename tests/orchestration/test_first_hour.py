"""A new user's first hour (issue 30), through the CLI: outputs never destroy inputs, gains
files carry only their block's gains, every block usable where it is offered, the shipped
gains found from any folder, messages that name real flags in the user's units.

Each case asserts the exit code, the message and the files left (an input's bytes where it
must survive). References are tiny (analytic, 0.04 s) so the file runs in seconds.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

SHIPPED = Path(__file__).resolve().parents[2] / "orchestration" / "data" / "gains"


@pytest.fixture
def short_reference(circle_reference_csv):
    """0.04 s of the analytic 150 um circle at 15 mm/s, as a reference CSV."""
    return circle_reference_csv(0.04)


def _gains(path: Path, block: str = "SlidingModeContour", status: str = "complete", **changes):
    """The shipped gains file of ``block`` with ``changes`` to its gains (None: left out)."""
    from orchestration.tuning import gains as g

    data = g.read(SHIPPED / f"{block}.toml")
    values = {**data.gains, **changes}
    data = data.model_copy(update={"gains": {k: v for k, v in values.items() if v is not None},
                                   "tune": data.tune.model_copy(update={"status": status})})
    return g.write(data, path)


def _digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# --- outputs never destroy inputs -------------------------------------------------------

@pytest.mark.parametrize("out", ["{ref}", "{ref}.json", "/dev/null"])
def test_tune_never_writes_over_its_training_reference(refused, short_reference, out):
    before = {p: _digest(p) for p in (short_reference, Path(f"{short_reference}.json"))}
    target = out.format(ref=short_reference)
    result = refused(["tune", "--contour", "none", "--train", short_reference, "--budget", "2",
                      "--quiet", "--out", target], code=2, names=["--out", target])
    assert ("is the input --train" in result.output) == (target != "/dev/null")
    assert {p: _digest(p) for p in before} == before  # the training reference intact


def test_circle_test_never_writes_over_its_gains_file(refused, tmp_path):
    (tmp_path / "ct").mkdir()
    gains = _gains(tmp_path / "ct" / "cw.csv")  # an input under a name the test writes
    before = _digest(gains)
    refused(["circle-test", "--gains", gains, "--out", tmp_path / "ct"], code=2,
            names=["--out", "is the input --gains"])
    assert _digest(gains) == before and sorted(p.name for p in (tmp_path / "ct").iterdir()) \
        == ["cw.csv"]


def test_export_refuses_its_gains_file_as_out(refused, short_reference, tmp_path):
    gains = _gains(tmp_path / "g.toml")
    before = _digest(gains)
    refused(["export-ssp", "--reference", short_reference, "--gains", gains, "--out", gains],
            code=2, names=["--out", "the input --gains"])
    assert _digest(gains) == before


# --- gains files carry only their block's gains ------------------------------------------

def test_a_gains_file_with_another_parameter_is_refused_by_name(refused, short_reference,
                                                                tmp_path):
    path = _gains(tmp_path / "g.toml", **{"Plant.M.x": 0.5})
    for args in (["run", "--reference", short_reference, "--backend", "direct", "--quiet"],
                 ["paper", "--backend", "direct", "--quiet", "--out", tmp_path / "paper"],
                 ["fmus", "build", "--out", tmp_path / "fmus"],
                 ["export-ssp", "--reference", short_reference, "--out", tmp_path / "l.ssp"],
                 ["fmus", "container", "--reference", short_reference, "--out",
                  tmp_path / "c.fmu"]):
        refused([*args, "--gains", path], code=2,
                names=["Plant.M.x", "is not a gain of SlidingModeContour", "g.toml"],
                absent=[tmp_path / "paper", tmp_path / "fmus", tmp_path / "l.ssp",
                        tmp_path / "c.fmu"])


def test_a_missing_gain_is_refused(refused, short_reference, tmp_path):
    path = _gains(tmp_path / "g.toml", **{"Contour.k2": None})
    refused(["run", "--reference", short_reference, "--backend", "direct", "--quiet",
             "--gains", path], code=2, names=["no value for Contour.k2"])


def test_a_non_finite_gain_is_refused(refused, short_reference, tmp_path):
    path = _gains(tmp_path / "g.toml", **{"Contour.k1": float("nan")})
    refused(["run", "--reference", short_reference, "--backend", "direct", "--quiet",
             "--gains", path], code=2, names=["Contour.k1 = nan is not a finite number"])


def test_a_partial_file_is_used_with_a_note_and_the_sidecar_records_the_file(
        refused, short_reference, tmp_path):
    path = _gains(tmp_path / "g.partial.toml", status="interrupted", **{"Contour.k1": 1e-6})
    out = tmp_path / "r.csv"
    result = refused(["run", "--reference", short_reference, "--backend", "direct", "--quiet",
                      "--gains", path, "--out", out], code=0)
    notes = [line for line in result.stderr.splitlines() if line.startswith("note:")]
    assert any("best found before the tune was interrupted" in n and ".partial file" in n
               for n in notes), result.stderr
    # the far-fetched note of --set, said once: 1e-6 over the default k1 = 10
    far = [n for n in notes if "Contour.k1 = 1e-06 is 1e-07 times its default 10.0" in n]
    assert len(far) == 1, result.stderr
    side = json.loads(Path(f"{out}.json").read_text())
    assert side["gains_file"] == {"path": str(path.resolve()), "sha256": _digest(path)}


# --- every block usable where it is offered ----------------------------------------------

def test_paper_gives_a_contour_blocks_parameters_to_its_runs_only():
    """The acceleration-only runs keep the paper's block, off: TaskFrameContour's gains go
    to the contour runs only (they used to fail "unknown parameter 'Contour.Kp_n'")."""
    from components.catalogue import for_role
    from orchestration.experiments import CONTROLLERS, Controller
    from orchestration.system import paper_system
    from orchestration.tuning.gains import parameters_for

    blocks = [*for_role("Contour"), "none"]
    shipped = [b for b in blocks if (SHIPPED / f"{b}.toml").is_file()]
    # the paper's block, the four it cites and the per-axis loop ship tuned gains; a block
    # added since runs at its defaults until it is tuned
    assert {"SlidingModeContour", "CrossCoupledContour", "VariableGainCrossCoupled",
            "TaskFrameContour", "PolarContour", "none"} <= set(shipped)
    for block in blocks:
        tuned = parameters_for(SHIPPED / f"{block}.toml", block) if block in shipped else {}
        values = {"Plant.M.x": 0.3, **tuned}
        for name in CONTROLLERS:
            c = Controller(name)
            loop = c.loop(block)
            own = c.parameters(values, block)
            paper_system(loop["contour"], blocks=loop["blocks"]).with_parameters(own)
            assert own["Plant.M.x"] == 0.3  # the other parameters reach every run
            assert c.block(block) == (block if c.contour else "SlidingModeContour (off)")


@pytest.mark.integration
@pytest.mark.parametrize("block", ["TaskFrameContour", "none"])
def test_paper_runs_every_block_with_its_shipped_gains(refused, tmp_path, block):
    result = refused(["paper", "--backend", "direct", "--quiet", "--contour", block, "--gains",
                      block, "--out", tmp_path / "p"], code=0)
    import pandas as pd

    summary = pd.read_csv(tmp_path / "p" / "summary.csv")
    assert list(summary["contour_block"]) == ["SlidingModeContour (off)", block] * 2
    assert (summary["status"] == "ok").all()
    assert block in result.output


def test_polar_contour_follows_a_circular_reference_with_a_note(refused, tmp_path):
    """A 0.4 mm circle (its sidecar states the circle): PolarContour takes centre and radius
    from it, where its default 150 um circle refused the path."""
    from trajectory.exact import generate_path
    from trajectory.standard import standard_path

    path, _ = standard_path("circle:radius=0.2")
    ref = generate_path(path, feed=5e-3, laps=1).table.to_csv(tmp_path / "c.csv")
    result = refused(["run", "--reference", ref, "--backend", "direct", "--quiet", "--contour",
                      "PolarContour"], code=0)
    notes = [line for line in result.stderr.splitlines() if "follows the reference's circle" in line]
    assert notes == ["note: Contour (PolarContour) follows the reference's circle: radius 0.2 mm "
                     "about (0, 0) mm (set Contour.centre_x, Contour.centre_y, Contour.R to give "
                     "another)"]
    # a circle given explicitly is the user's: no note, and the wrong one refused
    refused(["run", "--reference", ref, "--backend", "direct", "--quiet", "--contour",
             "PolarContour", "--set", "Contour.R=0.00015"], code=1, names=["Contour.R = 150 um"])


def test_tune_takes_set_and_refuses_a_tuned_gain_there(refused, short_reference, tmp_path):
    out = tmp_path / "g.toml"
    refused(["tune", "--contour", "none", "--train", short_reference, "--set",
             "Controller.Kp.x=5", "--out", out], code=2, names=["Controller.Kp.x", "--set"],
             absent=[out])
    refused(["tune", "--contour", "none", "--train", short_reference, "--set",
             "Plant.M.x=-1", "--out", out], code=2, names=["M.x", "must be > 0"], absent=[out])


# --- found from any folder ---------------------------------------------------------------

def test_gains_name_picks_the_shipped_file_from_any_folder(refused, short_reference, tmp_path,
                                                           monkeypatch):
    from orchestration.tuning.gains import SHIPPED_DIR, resolve, shipped

    monkeypatch.chdir(tmp_path)
    assert set(shipped()) == {p.stem for p in SHIPPED.glob("*.toml")}
    assert resolve("SlidingModeContour") == SHIPPED_DIR / "SlidingModeContour.toml"
    assert resolve("none") == SHIPPED_DIR / "none.toml"
    out = tmp_path / "r.csv"
    refused(["run", "--reference", short_reference, "--backend", "direct", "--quiet", "--gains",
             "SlidingModeContour", "--out", out], code=0)
    assert json.loads(Path(f"{out}.json").read_text())["gains_file"]["path"] == \
        str(SHIPPED_DIR / "SlidingModeContour.toml")
    refused(["run", "--reference", short_reference, "--gains", "Nope"], code=2,
            names=["gains file Nope: no such file", "SlidingModeContour", "none"])


# --- messages name real flags, values in the user's units ---------------------------------

def test_run_ssp_names_the_flags_typed(refused, tmp_path):
    refused(["run", "--ssp", tmp_path / "x.ssp", "--contour", "CrossCoupledContour",
             "--gains", "SlidingModeContour"], code=2,
            names=["--contour, --gains cannot be combined with --ssp"])


def test_a_shape_error_quotes_the_value_in_mm(refused, tmp_path):
    refused(["trajectory", "--standard", "circle:radius=-0.001", "--out", tmp_path / "c.csv"],
            code=2, names=["radius must be > 0, got -0.001 mm"], absent=[tmp_path / "c.csv"])


def test_a_million_point_star_is_refused_at_once(refused, tmp_path):
    refused(["trajectory", "--standard", "star:points=1000000", "--out", tmp_path / "s.csv"],
            code=2, names=["points must be an integer in 3 .. 10000"],
            absent=[tmp_path / "s.csv"])
    refused(["trajectory", "--standard", "star:points=40", "--out", tmp_path / "s.csv"],
            code=2, names=["tip = 0.2 mm is too large for the edges of 40 points"],
            absent=[tmp_path / "s.csv"])


def test_tune_refuses_a_cut_training_csv(refused, short_reference, tmp_path):
    cut = tmp_path / "cut.csv"
    cut.write_bytes(short_reference.read_bytes()[:300])
    Path(f"{cut}.json").write_bytes(Path(f"{short_reference}.json").read_bytes())
    refused(["tune", "--contour", "none", "--train", cut, "--out", tmp_path / "g.toml"],
            code=2, names=["--train", "cut.csv"], absent=[tmp_path / "g.toml"])


# --- circle-test ---------------------------------------------------------------------------

@pytest.mark.parametrize("args", [["--feed-mm-s", "300"], ["--size-mm", "0.001"]])
def test_circle_test_refuses_a_circle_that_never_cruises_before_any_run(refused, tmp_path,
                                                                        args):
    refused(["circle-test", *args, "--out", tmp_path / "ct"], code=2,
            names=["cruises at the feed over 0 deg", "--laps"], absent=[tmp_path / "ct"])


def test_circle_test_says_when_the_cruise_is_short_of_a_revolution(refused, tmp_path):
    """One lap of a 1 mm circle at 10 mm/s: the ramps take part of the lap; said, with the
    samples used; PolarContour follows the 1 mm circle (its default is 0.3 mm)."""
    result = refused(["circle-test", "--size-mm", "1", "--feed-mm-s", "10", "--laps", "1",
                      "--contour", "PolarContour", "--out", tmp_path / "ct"], code=0)
    note = [line for line in result.stderr.splitlines() if "the cruise covers" in line]
    assert len(note) == 1 and "samples): F, G and G(b) are over that arc" in note[0]
    summary = json.loads((tmp_path / "ct" / "circle_test.json").read_text())
    assert 180 <= summary["cruise_deg"] < 360
    assert sorted(p.name for p in (tmp_path / "ct").iterdir()) == [
        "ccw.csv", "ccw.csv.json", "circle_test.json", "cw.csv", "cw.csv.json",
        "error_map_ccw.png", "polar.png"]


# --- interrupts and bounded resources, in a subprocess -------------------------------------

def _contouring(args, limit_bytes=None, **kwargs):
    """``contouring ARGS`` as a process (its own signals, its own memory limit)."""
    import resource
    import subprocess
    import sys

    def limit():
        if limit_bytes is not None:
            resource.setrlimit(resource.RLIMIT_AS, (limit_bytes, limit_bytes))

    code = "from orchestration.cli import main; main()"
    return subprocess.Popen([sys.executable, "-c", code, *map(str, args)], preexec_fn=limit,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kwargs)


@pytest.mark.integration  # a generation of a real tune first: about 25 s on the loaded machine
def test_sigterm_on_tune_keeps_the_best_so_far_and_exits_143(short_reference, tmp_path):
    import signal
    import time

    out = tmp_path / "g.toml"
    proc = _contouring(["tune", "--contour", "none", "--train", short_reference, "--budget",
                        "100000", "--population", "4", "--out", out])
    deadline = time.monotonic() + 120
    seen = ""
    while "best" not in seen and time.monotonic() < deadline:  # a generation done
        seen += proc.stderr.read(1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert "Traceback" not in err
    assert not out.exists()
    import tomllib

    data = tomllib.loads((tmp_path / "g.partial.toml").read_text())
    assert data["tune"]["status"] == "interrupted"


def test_a_tune_batch_beyond_the_machine_is_refused_under_a_memory_limit(short_reference,
                                                                           tmp_path):
    """3 GB of address space: the refusal comes before any batch is made (a regression
    would end in MemoryError here, not take the machine down)."""
    from orchestration.cli.tune import MAX_BATCH_STEPS

    population = MAX_BATCH_STEPS // 400 + 1  # x 400 samples of the reference: over the bound
    proc = _contouring(["tune", "--contour", "none", "--train", short_reference, "--population",
                        population, "--budget", population, "--out", tmp_path / "g.toml"],
                       limit_bytes=3 * 2**30)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert f"--population {population}: a generation would step" in err
    assert "candidate-steps at once, more than the 5e+07" in err
    assert "Traceback" not in err and not (tmp_path / "g.toml").exists()


def test_circle_test_cut_short_keeps_every_run_made_as_partial(refused, tmp_path, monkeypatch):
    """SIGTERM in the cw run: the finished ccw run is kept too, both under .partial names,
    nothing under a final name, exit 143."""
    import orchestration.run as api

    real = api.run

    def run(table, **kwargs):
        res = real(table, **kwargs)
        if kwargs.get("label") == "circle cw":  # as the master leaves a run it stopped
            res.attrs.update(complete=False, error="interrupted by SIGTERM at t = 0.1 s")
        return res

    monkeypatch.setattr(api, "run", run)
    out = tmp_path / "ct"
    refused(["circle-test", "--size-mm", "1", "--feed-mm-s", "10", "--laps", "1", "--out", out],
            code=143, names=["the cw run stopped: interrupted by SIGTERM", "ccw.partial.csv"],
            absent=[out / n for n in ("ccw.csv", "cw.csv", "circle_test.json", "polar.png")])
    assert sorted(p.name for p in out.iterdir()) == [
        "ccw.partial.csv", "ccw.partial.csv.json", "cw.partial.csv", "cw.partial.csv.json"]


def test_benchmark_never_writes_over_a_gains_file(refused, tmp_path):
    gains = tmp_path / "g"
    gains.mkdir()
    _gains(gains / "none.toml", "none")
    (gains / "report.md").hardlink_to(gains / "none.toml")  # the same file under an output name
    before = _digest(gains / "none.toml")
    refused(["benchmark", "--quick", "--gains-dir", gains, "--out", gains], code=2,
            names=["--out", "report.md is the input --gains-dir"])
    assert _digest(gains / "none.toml") == before
    assert sorted(p.name for p in gains.iterdir()) == ["none.toml", "report.md"]


def test_the_example_script_help_runs_nothing(tmp_path):
    import subprocess
    import sys

    script = Path(__file__).resolve().parents[2] / "examples" / "circle_study.py"
    done = subprocess.run([sys.executable, str(script), "--help"], cwd=tmp_path, timeout=60,
                          capture_output=True, text=True)
    assert done.returncode == 0 and "--out" in done.stdout
    assert "reference:" not in done.stdout and list(tmp_path.iterdir()) == []


def test_the_rebuild_note_names_fmu_dir_only_where_the_caller_takes_one(monkeypatch, tmp_path):
    """The FMI 3 container (and export-ssp) have no --fmu-dir: their note does not offer it."""
    import warnings

    import fmus.build
    from orchestration.engines import cache

    monkeypatch.setattr(fmus.build, "stale_fmus", lambda d, fmi_version=2: ["XYStage"])
    monkeypatch.setattr(cache, "build_paper_fmus", lambda *a, **k: {})
    for own, hint in ((True, True), (False, False)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            cache.ensure_fmus(tmp_path, 3, own_fmus=own)
        (w,) = caught
        assert ("give fmu_dir to run FMUs of your own" in str(w.message)) == hint
        assert tuple(w.message.parameters) == (("fmu_dir",) if hint else ())


def test_a_library_message_names_only_the_flags_of_the_running_command(refused, tmp_path):
    """trajectory has --sample-time-s, circle-test does not: the bound on the samples names
    it on the first only (the parameter keeps its name on the second)."""
    both = ["the reference would have", "raise --feed-mm-s", "lower --size-mm or --laps"]
    refused(["trajectory", "--standard", "circle", "--feed-mm-s", "1e-9", "--out",
             tmp_path / "c.csv"], code=2, names=[*both, "--sample-time-s"])
    result = refused(["circle-test", "--feed-mm-s", "1e-9", "--out", tmp_path / "ct"], code=2,
                     names=[*both, "or sample_time,"], absent=[tmp_path / "ct"])
    assert "--sample-time-s" not in result.output


def test_a_sweep_takes_a_shipped_gains_file_by_its_blocks_name(tmp_path, monkeypatch):
    from orchestration.sweep import parse_sweep
    from orchestration.tuning.gains import parameters_for

    monkeypatch.chdir(tmp_path)
    sweep = parse_sweep({"sweep": {"name": "t", "backend": "direct",
                                   "gains": "SlidingModeContour"},
                         "base": [{"experiment": "circle"}]}, tmp_path)
    want = parameters_for(SHIPPED / "SlidingModeContour.toml", "SlidingModeContour")
    assert all({k: p.parameters[k] for k in want} == want for p in sweep.points)


def test_a_million_point_star_is_refused_under_a_memory_limit(tmp_path):
    proc = _contouring(["trajectory", "--standard", "star:points=1000000", "--out",
                        tmp_path / "s.csv"], limit_bytes=2 * 2**30)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert "points must be an integer in 3 .. 10000, got 1000000" in err
    assert "Traceback" not in err and list(tmp_path.iterdir()) == []
