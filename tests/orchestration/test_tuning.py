"""contouring tune: the linearization from the blocks against the hand-derived loops, the
constraint functions against hand-derived values, the gains file, and the CLI."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest
from click.testing import CliRunner

from orchestration.cli import main as cli_main  # noqa: F401  (the entry point exists)
from orchestration.experiments.linear_loop import (
    closed_loop_matrix,
    critical_gain,
    loop_parameters,
    spectral_radius,
)
from orchestration.results.metrics import high_frequency_power
from orchestration.tuning import constraints as limits
from orchestration.tuning.linearize import ANALYSIS_PLANT, linearize

H = 1e-4


def _hand_eigenvalues(parameters, k, C):
    loops, _ = loop_parameters(parameters, H)
    return np.concatenate([np.linalg.eigvals(closed_loop_matrix(loops[a], k, C)) for a in loops])


@pytest.mark.parametrize("parameters", [
    {},  # Table 1's loop, the paper's reading
    {"Controller.feedback": "cascaded"},
    {"Controller.discretization": "continuous", "Contour.k1": 30.0, "Contour.k2": 30.0},
])
def test_linearization_from_the_blocks_is_the_hand_derived_loop(parameters):
    """Table 1's loop (k1 = k2, C11 = C22: a PD per axis) as the blocks step it, linearized
    numerically, has the eigenvalues of closed_loop_matrix (both axes): to round-off."""
    k = parameters.get("Contour.k1", 10.0)
    hand = _hand_eigenvalues(parameters, k, 700.0)
    for theta in (0.0, math.radians(35)):
        loop = linearize([(parameters, theta)])[0]
        assert loop.spectral_radius == pytest.approx(max(abs(hand)), rel=1e-9, abs=0)
        ev = np.linalg.eigvals(loop.A)
        ev = ev[np.abs(ev) > 1e-6]  # the rest: elements a step overwrites (eigenvalue 0)
        assert len(ev) == len(hand)
        np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(hand), rtol=0, atol=1e-8)


def test_linearization_of_the_baseline_is_the_hand_loop_without_contour():
    hand = _hand_eigenvalues({}, 0.0, 700.0)
    loop = linearize([({}, 0.0)], blocks={"Contour": "none"})[0]
    assert loop.spectral_radius == pytest.approx(max(abs(hand)), rel=1e-9)


def _pd_sensitivity(omega, M, Kt, Kp, Kv):
    """Hand-derived input sensitivity of a PD on a double integrator, sampled (ZOH, the
    controller reading q_k and v_k): L(z) = (Mn/Ktn)(Kp P_q + Kv P_v), S = 1 / (1 + L)."""
    z = np.exp(1j * omega * H)
    P_q = Kt / M * H * H * (z + 1) / (2 * (z - 1) ** 2)
    P_v = Kt / M * H / (z - 1)
    return 1.0 / (1.0 + M / Kt * (Kp * P_q + Kv * P_v))  # Mn = M, Ktn = Kt


PD = {"Controller.dob": False, "Plant.velocity_mode": "ideal"}


def test_input_sensitivity_of_a_pd_loop_is_the_hand_derived_one():
    loop = linearize([(PD, 0.0)], blocks={"Contour": "none"})[0]
    omega = np.logspace(0, math.log10(math.pi / H) - 1e-6, 300)
    S = limits.input_sensitivity(loop, omega)
    for a, (M, Kt) in enumerate(((0.3, 4.3), (0.9, 4.3))):
        np.testing.assert_allclose(S[:, a, a], _pd_sensitivity(omega, M, Kt, 600.0, 500.0),
                                   rtol=1e-7)
    np.testing.assert_allclose(S[:, 0, 1], 0.0, atol=1e-9)  # per axis: no coupling
    # the peak: the hand formula's on a dense grid
    dense = np.linspace(1.0, math.pi / H, 200001)
    hand_peak = max(np.max(np.abs(_pd_sensitivity(dense, M, 4.3, 600.0, 500.0)))
                    for M in (0.3, 0.9))
    assert limits.sensitivity_peak(loop) == pytest.approx(hand_peak, rel=1e-4)


def test_largest_singular_value_of_hand_made_2x2_matrices():
    """diag(3, 1) -> 3; 2 x a rotation -> 2; a rank-one u v^T -> |u| |v|; and numpy's SVD."""
    c, s = math.cos(0.7), math.sin(0.7)
    u, v = np.array([1.0, 2.0j]), np.array([3.0, -1.0])
    S = np.array([[3, 0, 0, 1], [2 * c, -2 * s, 2 * s, 2 * c], np.outer(u, v).ravel()],
                 dtype=complex)
    np.testing.assert_allclose(limits.largest_singular_value(S, 2, 2),
                               [3.0, 2.0, math.sqrt(5.0) * math.sqrt(10.0)], rtol=1e-14)
    rng = np.random.default_rng(3)
    R = rng.normal(size=(200, 4)) + 1j * rng.normal(size=(200, 4))
    np.testing.assert_allclose(limits.largest_singular_value(R, 2, 2),
                               np.linalg.svd(R.reshape(-1, 2, 2), compute_uv=False)[:, 0],
                               rtol=1e-13)


def test_sensitivity_peaks_at_once_are_each_loops_peak():
    """The batched peaks equal sensitivity_peak of each loop (frame-coupled and per-axis)."""
    loops = linearize([({"Contour.k1": k, "Contour.C22": C}, theta)
                       for k in (10.0, 40.0) for C in (300.0, 2000.0) for theta in (0.0, 0.9)])
    loops += linearize([(PD, 0.0)], blocks={"Contour": "none"})  # alone of its size
    np.testing.assert_allclose(limits.sensitivity_peaks(loops),
                               [limits.sensitivity_peak(L) for L in loops], rtol=1e-12)


def test_sensitivity_peaks_in_chunks_are_the_peaks_of_one_stack_to_the_bit(monkeypatch):
    """PEAK_CHUNK bounds the temporaries and changes no bit: each loop's peak is its own."""
    loops = linearize([({"Contour.k1": k, "Contour.C22": C}, theta)
                       for k in (10.0, 25.0, 40.0) for C in (300.0, 2000.0)
                       for theta in (0.0, 0.5, 0.9)])
    monkeypatch.setattr(limits, "PEAK_CHUNK", 10_000)
    whole = limits.sensitivity_peaks(loops)
    monkeypatch.setattr(limits, "PEAK_CHUNK", 4)  # 18 loops: chunks of 4, 4, 4, 4, 2
    assert [repr(v) for v in limits.sensitivity_peaks(loops)] == [repr(v) for v in whole]


def test_input_sensitivity_agrees_with_python_control():
    control = pytest.importorskip("control")
    loop = linearize([({"Contour.k1": 20.0, "Contour.C22": 300.0}, 0.4)])[0]
    omega = np.logspace(1, 4.4, 50)
    sys = control.ss(loop.A, loop.B, loop.C, loop.D + np.eye(2), dt=H)
    ref = np.moveaxis(np.asarray(control.frequency_response(sys, omega).complex), -1, 0)
    np.testing.assert_allclose(limits.input_sensitivity(loop, omega), ref, rtol=1e-8, atol=1e-12)


def test_an_unstable_corner_is_detected():
    """A contour gain between the critical gains of the nominal plant and of the light,
    strong corner (M - 30 %, Kt + 10 %; closed_loop_matrix's bisection): stable at the
    nominal plant, unstable at that corner."""
    nominal, _ = loop_parameters({}, H)
    corner, _ = loop_parameters({"Plant.M.x": 0.21, "Plant.Kt.x": 4.73,
                                 "Plant.M.y": 0.63, "Plant.Kt.y": 4.73}, H)
    k_nominal = min(critical_gain(nominal[a], 700.0) for a in nominal)
    k_corner = min(critical_gain(corner[a], 700.0) for a in corner)
    assert k_corner < k_nominal
    k = math.sqrt(k_corner * k_nominal)
    gains = {"Contour.k1": k, "Contour.k2": k}
    plants = [gains, *limits.corners(gains)]
    loops = linearize([(p, 0.0) for p in plants])
    assert loops[0].spectral_radius < 1.0
    radii = [L.spectral_radius for L in loops[1:]]
    # corners in the order (M-, Kt-), (M-, Kt+), (M+, Kt-), (M+, Kt+): the second is the one
    assert radii[1] > 1.0
    hand = max(spectral_radius(closed_loop_matrix(corner[a], k, 700.0)) for a in corner)
    assert radii[1] == pytest.approx(hand, rel=1e-9)


def test_corners_scale_the_true_plant_only():
    out = limits.corners({"Plant.M.x": 0.5, "Contour.k1": 3.0})
    assert [(c["Plant.M.x"], c["Plant.Kt.y"]) for c in out] == [
        pytest.approx(v) for v in ((0.35, 3.87), (0.35, 4.73), (0.65, 3.87), (0.65, 4.73))]
    assert all(c["Contour.k1"] == 3.0 for c in out)
    assert all("Controller.Mn.x" not in c for c in out)


def test_analysis_plant_switches_off_what_is_not_linear():
    assert ANALYSIS_PLANT["Plant.resolution.x"] == 0.0 and ANALYSIS_PLANT["Plant.friction.y"] is False


def test_noise_metric_on_a_synthetic_signal():
    """A 2 kHz sine of amplitude A plus a 100 Hz one: the RMS above 1 kHz is A / sqrt(2)."""
    t = np.arange(20000) * H
    A = 0.3
    x = A * np.sin(2 * np.pi * 2000 * t) + 1.0 * np.sin(2 * np.pi * 100 * t) + 0.7
    assert math.sqrt(high_frequency_power(x, H)) == pytest.approx(A / math.sqrt(2), rel=1e-6)
    runs = [{"x": x, "y": np.zeros_like(x)}]  # the axes' mean squares averaged: A^2 / 4
    assert limits.current_noise(runs, H) == pytest.approx(A / 2, rel=1e-6)


def test_noise_of_many_candidates_at_once_is_each_candidates_own():
    """current_noises: the periodograms of many series (two lengths) at once give each
    candidate what current_noise gives it alone, to the bit; a 2 kHz sine of amplitude A
    on one axis and nothing on the other is A / 2 (the axes' mean squares averaged)."""
    rng = np.random.default_rng(7)
    candidates = [[{"x": rng.standard_normal(n), "y": rng.standard_normal(n)} for n in lengths]
                  for lengths in ((3393, 5992), (5992, 3393), (3393,), ())]
    t = np.arange(20000) * H
    sine = 0.3 * np.sin(2 * np.pi * 2000 * t)
    candidates.append([{"x": sine, "y": np.zeros_like(sine)}])
    got = limits.current_noises(candidates, H)
    assert got[:3] == [limits.current_noise(runs, H) for runs in candidates[:3]]
    assert math.isnan(got[3]) and got[4] == pytest.approx(0.3 / 2, rel=1e-6)


def test_active_and_margin():
    assert limits.active(1.97, 2.0) and not limits.active(1.9, 2.0)
    assert limits.margin(3.0, 2.0) == pytest.approx(0.5) and limits.margin(math.nan, 1) == math.inf


# --- the CLI ------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def short_reference(tmp_path_factory):
    """0.04 s of a 150 um circle at 15 mm/s (analytic), as a reference CSV."""
    import pandas as pd

    from tests.conftest import analytic_circle
    from trajectory.table import COLUMNS, ReferenceTable

    ref = analytic_circle(150e-6, 0.015, 0.04, ramp=0.01)
    speed = np.hypot(ref["v_ref.x"], ref["v_ref.y"])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * H)])
    path = tmp_path_factory.mktemp("tune") / "short.csv"
    ReferenceTable(pd.DataFrame({"s": s, **ref})[list(COLUMNS)]).to_csv(path)
    return path


def _tune(args, env=None):
    from orchestration.cli import main

    return CliRunner().invoke(main, ["tune", *args], env=env)


@pytest.mark.parametrize("block", ["Nope", "AccelerationDOB", "XYStage"])
def test_tune_offers_the_contour_blocks_and_none(tmp_path, block):
    """--contour is a choice of the contour role's blocks and none (issue 30): neither an
    unknown name nor a block of another role, and the choices listed are those."""
    from components.catalogue import for_role

    result = _tune(["--contour", block, "--out", str(tmp_path / "g.toml")])
    assert result.exit_code == 2
    error = result.output.strip().splitlines()[-1]
    assert f"'{block}' is not one of" in error
    choices = error.partition("is not one of")[2]
    assert all(f"'{b}'" in choices for b in [*for_role("Contour"), "none"])
    assert "XYStage" not in choices and "AccelerationDOB" not in choices
    assert not (tmp_path / "g.toml").exists()


@pytest.mark.parametrize("args, message", [
    (["--contour", "none", "--budget", "0"], "--budget must be a positive number"),
])
def test_tune_refusals(tmp_path, args, message):
    result = _tune([*args, "--out", str(tmp_path / "g.toml")])
    assert result.exit_code == 2
    assert message in result.output and len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "g.toml").exists()


def test_a_gains_file_for_another_block_is_refused(tmp_path, short_reference):
    from orchestration.cli import main
    from orchestration.tuning.gains import GainsFile, Tune, write

    path = write(GainsFile(tune=Tune(status="complete", block="none", objective="x",
                                     objective_value=1.0),
                           gains={"Controller.Kp.x": 700.0}), tmp_path / "g.toml")
    result = CliRunner().invoke(main, ["run", "--reference", str(short_reference), "--backend",
                                       "direct", "--gains", str(path), "--quiet"])
    assert result.exit_code == 2
    assert "is for the block none, the run uses SlidingModeContour" in result.output
    assert len(result.output.strip().splitlines()) == 1


@pytest.mark.integration
def test_tiny_tune_end_to_end_is_reproducible(tmp_path, short_reference):
    env = {"SOURCE_DATE_EPOCH": "1800000000"}
    args = ["--contour", "SlidingModeContour", "--train", str(short_reference), "--budget", "13",
            "--population", "6", "--seed", "3", "--quiet"]
    first = _tune([*args, "--out", str(tmp_path / "a.toml")], env)
    assert first.exit_code == 0, first.output
    second = _tune([*args, "--out", str(tmp_path / "b.toml")], env)
    assert second.exit_code == 0, second.output
    text = (tmp_path / "a.toml").read_text()
    assert text == (tmp_path / "b.toml").read_text()
    data = tomllib.loads(text)
    assert set(data["gains"]) == {"Contour.k1", "Contour.k2", "Contour.C11", "Contour.C22"}
    # the defaults (one start point), then two generations of 6 (Changes 7)
    assert data["provenance"]["evaluated"] == 13 and data["provenance"]["seed"] == 3
    from orchestration.tuning.constraints import PLANTS

    assert set(data["constraints"]) == {"sensitivity_peak", "corner_spectral_radius",
                                        "saturated_fraction", "current_noise",
                                        *(f"sensitivity_peak.{p}" for p in PLANTS)}
    # Changes 9: the constraint is the worst plant's peak
    assert data["constraints"]["sensitivity_peak"]["value"] == max(
        data["constraints"][f"sensitivity_peak.{p}"]["value"] for p in PLANTS)
    # the file's gains, run on their own, give the training metrics it records
    from orchestration.run import run
    from orchestration.tuning.gains import parameters_for
    from trajectory.table import ReferenceTable

    res = run(ReferenceTable.read_csv(short_reference), backend="direct",
              parameters=parameters_for(tmp_path / "a.toml", "SlidingModeContour"))
    assert res.metrics["mean_abs_e_contour_um"] == pytest.approx(
        data["tune"]["objective_value"], rel=1e-9)


@pytest.mark.integration
def test_a_tune_with_a_worker_writes_the_file_of_one_without(tmp_path, short_reference):
    """--workers 1 (a LocalCluster: the reference run here while it starts, the worker warmed
    up, the linearization shared) gives the same file as the tune in one process."""
    env = {"SOURCE_DATE_EPOCH": "1800000000"}
    args = ["--contour", "SlidingModeContour", "--train", str(short_reference), "--budget", "13",
            "--population", "6", "--seed", "3", "--quiet"]
    alone = _tune([*args, "--out", str(tmp_path / "a.toml")], env)
    assert alone.exit_code == 0, alone.output
    shared = _tune([*args, "--workers", "1", "--out", str(tmp_path / "b.toml")], env)
    assert shared.exit_code == 0, shared.output
    assert (tmp_path / "a.toml").read_text() == (tmp_path / "b.toml").read_text()


def test_ctrl_c_keeps_the_best_so_far(tmp_path, short_reference, monkeypatch):
    """An interrupt in the second generation: the first generation's best is written as
    g.partial.toml with status interrupted, g.toml is absent, the exit status is 130."""
    from orchestration.tuning import tune

    real = tune.Problem.evaluate
    calls = []

    def evaluate(self, X):
        calls.append(len(X))
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(self, X)

    monkeypatch.setattr(tune.Problem, "evaluate", evaluate)
    result = _tune(["--contour", "none", "--train", str(short_reference), "--budget", "9",
                    "--population", "4", "--quiet", "--out", str(tmp_path / "g.toml")])
    assert result.exit_code == 130, result.output
    assert not (tmp_path / "g.toml").exists()
    data = tomllib.loads((tmp_path / "g.partial.toml").read_text())
    # the start point (the defaults) and the first generation of 4
    assert data["tune"]["status"] == "interrupted" and data["provenance"]["evaluated"] == 5
    assert set(data["gains"]) == {"Controller.Kp.x", "Controller.Kv.x", "Controller.Kp.y",
                                  "Controller.Kv.y"}


# --- the gains file -----------------------------------------------------------------------

def _gains_file(path, block, gains):
    from orchestration.tuning.gains import GainsFile, Tune, write

    return write(GainsFile(tune=Tune(status="complete", block=block, objective="x",
                                     objective_value=1.0), gains=gains), path)


def test_gains_file_round_trip_and_schema(tmp_path):
    from orchestration.tuning.gains import GainsError, read

    path = _gains_file(tmp_path / "g.toml", "SlidingModeContour",
                       {"Contour.k1": 12.5, "Contour.C11": 1e3})
    assert read(path).gains == {"Contour.k1": 12.5, "Contour.C11": 1e3}
    (tmp_path / "bad.toml").write_text('[tune]\nstatus = "done"\n')
    with pytest.raises(GainsError, match=r"bad.toml: tune.status: Input should be .complete."):
        read(tmp_path / "bad.toml")


def test_sweep_takes_a_gains_file_and_refuses_another_blocks(tmp_path):
    from components.catalogue import default_parameters
    from orchestration.sweep import SweepError, parse_sweep

    smc = default_parameters("SlidingModeContour")  # a file carries every gain of its block
    _gains_file(tmp_path / "smc.toml", "SlidingModeContour",
                {**{f"Contour.{g}": float(smc[g]) for g in ("C11", "C22", "k2")},
                 "Contour.k1": 12.5})
    _gains_file(tmp_path / "cc.toml", "CrossCoupledContour", {"Contour.Kp": 1.0})
    base = {"sweep": {"name": "t", "backend": "direct"}, "base": [{"experiment": "circle"}]}
    s = parse_sweep({**base, "sweep": {**base["sweep"], "gains": "smc.toml"}}, tmp_path)
    assert all(p.parameters["Contour.k1"] == 12.5 for p in s.points)
    # [parameters] still overrides the file
    s = parse_sweep({**base, "sweep": {**base["sweep"], "gains": "smc.toml"},
                     "parameters": {"Contour.k1": 3.0}}, tmp_path)
    assert all(p.parameters["Contour.k1"] == 3.0 for p in s.points)
    with pytest.raises(SweepError, match="is for the block CrossCoupledContour, the run uses "
                                         "SlidingModeContour"):
        parse_sweep({**base, "sweep": {**base["sweep"], "gains": "cc.toml"}}, tmp_path)


class _InlineClient:
    """The part of a dask.distributed.Client the tune uses, run in this process (3 workers)."""

    def __init__(self):
        self.submitted = 0

    def nthreads(self):
        return {"w1": 1, "w2": 1, "w3": 1}

    def submit(self, fn, *args, pure=True, **kwargs):
        self.submitted += 1
        return fn(*args, **kwargs)

    def gather(self, futures):
        return list(futures)


def test_a_generation_with_a_cluster_gives_the_same_outcomes(short_reference):
    from orchestration.tuning.tune import Problem
    from trajectory.table import ReferenceTable

    training = [("short", ReferenceTable.read_csv(short_reference))]
    X = np.array([[0.0, 0.0, 0.0, 0.0], [0.3, -0.2, 0.1, 0.0], [-0.4, 0.2, 0.0, 0.5],
                  [0.1, 0.1, 0.1, 0.1]])
    local = Problem(None, training, noise_reference=0.05)
    client = _InlineClient()
    split = Problem(None, training, noise_reference=0.05, client=client)
    a, b = local.evaluate(X), split.evaluate(X)
    # the linearization on the cluster (the batch in this process)
    assert client.submitted == 1
    assert [e.objective for e in a] == [e.objective for e in b]
    assert [e.constraints for e in a] == [e.constraints for e in b]
    # Problem.simulate on the cluster: 4 runs in 3 chunks (one per worker), same outcomes
    sets = [split.gains(x) for x in X]
    on_cluster, here = split.simulate(sets, split.blocks), local.simulate(sets, local.blocks)
    assert client.submitted == 1 + 3
    assert [o.metrics for o in on_cluster["short"]] == [o.metrics for o in here["short"]]
    # half the linearization here after the batch, the first half on the cluster: the same
    shared = Problem(None, training, noise_reference=0.05, client=_InlineClient())
    shared.share.here = 0.5
    c = shared.evaluate(X)
    assert [e.constraints for e in a] == [e.constraints for e in c]
    assert [e.peaks for e in a] == [e.peaks for e in c]
    assert 0.0 <= shared.share.here <= 1.0  # learnt from this generation's times


def test_the_cluster_warms_up_on_one_linearization_and_the_reference_runs_here(short_reference):
    """warm_cluster submits one task (the linearization at the base gains), held until the
    first generation; the reference noise is measured in this process, the same number as
    without a cluster."""
    from orchestration.tuning.tune import Problem
    from trajectory.table import ReferenceTable

    training = [("short", ReferenceTable.read_csv(short_reference))]
    client = _InlineClient()
    problem = Problem(None, training, client=client)
    problem.warm_cluster()
    assert client.submitted == 1 and problem.warming is not None
    noise = problem.measure_reference_noise()
    assert client.submitted == 1  # not on the cluster
    assert noise == Problem(None, training).measure_reference_noise()
    problem.evaluate(np.zeros((2, 4)))
    assert problem.warming is None


def test_training_references_share_one_batch_with_the_outcomes_of_each_alone(short_reference):
    """Two training references of different lengths in one batch (Problem.simulate): each
    run's metrics and series are those of its reference run alone (run_batch on it)."""
    from orchestration.engines.batch import BatchRun, run_batch
    from orchestration.tuning.tune import CURRENT, Problem
    from trajectory.table import ReferenceTable

    table = ReferenceTable.read_csv(short_reference)
    shorter = ReferenceTable(table.data.iloc[:250].reset_index(drop=True))
    problem = Problem(None, [("long", table), ("short", shorter)])
    sets = [{"Controller.Kp.x": 300.0}, {"Controller.Kv.y": 900.0}]
    merged = problem.simulate(sets, problem.blocks)
    for name, t in problem.training:
        alone = run_batch(t, [BatchRun(contour=True, parameters={**problem.base, **p},
                                       blocks=problem.blocks) for p in sets],
                          v_ahead=problem.v_ahead, a_ahead=problem.a_ahead, series=CURRENT)
        assert [o.steps for o in merged[name]] == [len(t.data)] * 2
        for m, a in zip(merged[name], alone, strict=True):
            assert m.metrics == a.metrics
            for c in CURRENT:
                np.testing.assert_array_equal(m.series[c], a.series[c])


def test_tune_workers_with_a_scheduler_is_a_usage_error(tmp_path):
    result = _tune(["--contour", "none", "--workers", "2", "--scheduler", "tcp://127.0.0.1:1",
                    "--out", str(tmp_path / "g.toml")])
    assert result.exit_code == 2
    assert "with --scheduler the cluster has its own workers" in result.output
    assert not (tmp_path / "g.toml").exists()


def test_polar_trains_on_the_circle_alone_by_default(monkeypatch, tmp_path, short_reference):
    """docs/tuning.md Changes 5: the default training set without the free-form shape the
    polar controller refuses (a note says so); the same shape given with --train is
    refused before any candidate runs."""
    from orchestration.tuning import tune

    seen = {}

    def optimize(problem, *args, **kwargs):  # stops before any candidate: nothing written
        seen["training"] = [name for name, _ in problem.training]
        return tune.Outcome(None, 0, 0, True)

    monkeypatch.setattr(tune, "optimize", optimize)
    monkeypatch.setattr(tune.Problem, "measure_reference_noise", lambda self: 0.05)
    result = _tune(["--contour", "PolarContour", "--quiet", "--out", str(tmp_path / "g.toml")])
    assert seen["training"] == ["circle"], result.output
    assert result.exit_code == 130 and not (tmp_path / "g.toml").exists()
    assert "PolarContour refuses the training run freeform" in result.output
    assert "Changes 5" in result.output
    result = _tune(["--contour", "PolarContour", "--train", "freeform", "--out",
                    str(tmp_path / "g.toml")])
    assert result.exit_code == 2
    assert "--train: PolarContour refuses the training run freeform" in result.output
    assert not (tmp_path / "g.toml").exists()


def test_linearization_share_balances_the_two_ends():
    """Both ends finish together: S + r_h k = r_c (n - k).  n = 40, S = 0.4 s, 0.02 s a
    candidate at both ends: k = (0.8 - 0.4) / 0.04 = 10, a quarter here; a batch longer
    than the whole linearization leaves none here; no candidate here yet: the cluster's
    rate stands for both."""
    from orchestration.tuning.robust import LinearizationShare

    share = LinearizationShare()
    assert share.split(40) == 0
    share.learn(40, 0, batch_s=0.4, here_s=0.0, there_s=0.8)
    assert share.here == pytest.approx(0.25) and share.split(40) == 10
    share.learn(40, 10, batch_s=0.4, here_s=0.1, there_s=0.9)  # r_h 0.01, r_c 0.03
    assert share.here == pytest.approx((0.03 * 40 - 0.4) / 0.04 / 40)
    share.learn(40, 10, batch_s=5.0, here_s=0.2, there_s=0.6)
    assert share.here == 0.0
