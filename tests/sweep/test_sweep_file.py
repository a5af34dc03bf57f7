"""Sweep files: expansion into runs, run ids, and refusal of bad files before any run."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from orchestration.cli import main
from orchestration.experiments import calibrated_parameters
from orchestration.sweep import SweepError, load_sweep, parse_sweep
from orchestration.sweep import execution as sweep_execution

BASE = {"sweep": {"name": "t", "backend": "direct"}, "base": [{"experiment": "circle"}]}


def sweep_of(vary=None, **sections):
    data = {**BASE, **sections}
    if vary is not None:
        data["vary"] = vary
    return parse_sweep(data)


def test_grid_is_the_product_of_axes_times_controllers():
    s = sweep_of({"feed": {"start": 0.01, "stop": 0.03, "num": 3}, "Plant.M.x": [0.3, 0.4]})
    assert len(s.points) == 3 * 2 * 2
    assert [p.index for p in s.points] == list(range(12))
    feeds = sorted({p.trajectory["feed"] for p in s.points})
    assert feeds == pytest.approx([0.01, 0.02, 0.03])
    assert {p.parameters["Plant.M.x"] for p in s.points} == {0.3, 0.4}
    assert {p.controller for p in s.points} == {"acceleration", "acceleration+contour"}
    # the base parameters are the paper-calibrated ones
    for key, value in calibrated_parameters("parallel").items():
        assert all(p.parameters[key] == value for p in s.points)


def test_run_ids_are_unique_and_stable():
    vary = {"feed": [0.01, 0.02], "Plant.M.x": [0.3, 0.4]}
    a, b = sweep_of(vary), sweep_of(dict(reversed(list(vary.items()))))
    assert len({p.run_id for p in a.points}) == len(a.points)
    assert {p.run_id for p in a.points} == {p.run_id for p in b.points}
    c = sweep_of({"feed": [0.01, 0.025], "Plant.M.x": [0.3, 0.4]})
    assert len({p.run_id for p in a.points} & {p.run_id for p in c.points}) == 4


def test_factors_move_every_target_from_its_nominal():
    s = sweep_of({"mass": {"parameters": ["Plant.M.x", "Plant.M.y"], "factors": [0.5, 2.0]},
                  "size": {"factors": [2.0]}})
    by_factor = {p.axes["mass"]: p for p in s.points if p.controller == "acceleration"}
    assert by_factor[0.5].parameters["Plant.M.x"] == pytest.approx(0.15)
    assert by_factor[2.0].parameters["Plant.M.y"] == pytest.approx(1.8)
    assert by_factor[2.0].trajectory["size"] == pytest.approx(0.6e-3)


def test_random_samples_are_reproducible_with_the_seed():
    vary = {"Contour.C11": {"uniform": [300.0, 1200.0]}, "Plant.M.x": {"loguniform": [0.2, 0.6]}}
    one = sweep_of(vary, sweep={**BASE["sweep"], "samples": 5, "seed": 3})
    two = sweep_of(vary, sweep={**BASE["sweep"], "samples": 5, "seed": 3})
    other = sweep_of(vary, sweep={**BASE["sweep"], "samples": 5, "seed": 4})
    def c11(sweep):
        return [p.parameters["Contour.C11"] for p in sweep.points if p.controller != "acceleration"]

    values = c11(one)
    assert values == c11(two)
    assert values != c11(other)
    assert len(one.points) == 5 * 2
    assert all(300 <= v <= 1200 for v in values)
    assert all(0.2 <= p.parameters["Plant.M.x"] <= 0.6 for p in one.points)


def test_one_at_a_time_varies_each_axis_alone():
    s = sweep_of({"feed": [0.01, 0.02, 0.03], "Plant.M.x": [0.3, 0.6]},
                 sweep={**BASE["sweep"], "combine": "one-at-a-time"})
    assert len(s.points) == (3 + 2) * 2
    assert all(len(p.axes) == 1 for p in s.points)


def test_examples_parse():
    from pathlib import Path

    root = Path(__file__).resolve().parents[2] / "examples" / "sweeps"
    feed = load_sweep(root / "feedrate.toml")
    assert len(feed.points) == 2 * 10 * 2
    assert sorted({p.trajectory["feed"] for p in feed.points})[::9] == pytest.approx([0.005, 0.05])
    assert len(load_sweep(root / "robustness.toml").points) == 2 * 6 * 5 * 2


@pytest.mark.parametrize(("sections", "named"), [
    ({"vary": {"Plant.Mass.x": [0.3]}}, "'Plant.Mass.x'"),
    ({"vary": {"Plnt.M.x": [0.3]}}, "'Plnt.M.x'"),
    ({"vary": {"mass": {"parameters": ["Plant.M.x", "Plant.M.z"], "factors": [1.0]}}},
     "'Plant.M.z'"),
    ({"parameters": {"Contour.k3": 1.0}}, "Contour.k3"),
    ({"trajectory": {"speed": 0.01}}, "'speed'"),
    ({"vary": {"trajectory.speed": [0.01]}}, "'trajectory.speed'"),
], ids=["param", "component", "grouped", "fixed", "trajectory-fixed", "trajectory-vary"])
def test_unknown_parameter_is_refused_naming_it(sections, named):
    with pytest.raises(SweepError, match="unknown") as info:
        sweep_of(**sections)
    assert named in str(info.value)


@pytest.mark.parametrize("spec", [
    [],
    {"values": []},
    {"start": 0.01, "stop": 0.02, "num": 0},
    {"start": 0.01, "stop": 0.01, "num": 3},
    {"start": 0.02, "stop": 0.01, "step": 0.005},
    {"uniform": [0.02, 0.01]},
], ids=["list", "values", "num0", "start=stop", "step-backwards", "uniform"])
def test_empty_range_is_refused_naming_the_entry(spec):
    with pytest.raises(SweepError, match=r"\[vary\] 'feed'.*empty range"):
        sweep_of({"feed": spec}, sweep={**BASE["sweep"], "samples": 2})


@pytest.mark.parametrize(("vary", "match"), [
    ({"feed": [0.01, 0.0]}, r"'feed'.*bad value values\[1\] = 0\.0.*feed"),
    ({"feed": [0.01, "fast"]}, r"'feed'.*bad value values\[1\] = 'fast'"),
    ({"Plant.M.x": [0.3, -0.3]}, r"'Plant.M.x'.*bad value values\[1\] = -0\.3.*'M(\.x)?' must be > 0"),
    ({"Plant.M.x": ["heavy"]}, r"'Plant.M.x'.*bad value values\[0\] = 'heavy'.*expects a float"),
    ({"Plant.M.x": [float("nan")]}, r"'Plant.M.x'.*bad value values\[0\] = nan"),
    ({"Contour.k1": {"start": 1.0, "stop": 5.0, "num": 2.5}}, r"'Contour.k1'.*bad value num = 2\.5"),
    ({"mass": {"parameters": ["Plant.M.x"], "factors": [1.0, "x"]}}, r"'mass'.*bad value factors\[1\]"),
    ({"Plant.n_substeps": {"factors": [1.1]}}, r"'Plant.n_substeps'.*not a whole number"),
], ids=["zero-feed", "string-feed", "negative-mass", "string-mass", "nan", "num", "factor", "int"])
def test_bad_value_is_refused_naming_the_entry(vary, match):
    with pytest.raises(SweepError, match=match):
        sweep_of(vary)


@pytest.mark.parametrize(("data", "match"), [
    ({"sweep": {"backend": "fmu"}}, r"\[sweep\] backend: bad value 'fmu'"),
    ({"sweep": {"controllers": ["pid"]}}, r"unknown controller 'pid'"),
    ({"sweep": {"sampels": 3}}, r"\[sweep\]: unknown key 'sampels'"),
    ({"base": [{"experiment": "square"}]}, r"\[\[base\]\] #1: unknown experiment 'square'"),
    ({"base": [{"image": "nowhere.png", "size": 1e-3}]}, r"\[\[base\]\] #1 image: no file"),
    ({"base": [{"experiment": "circle", "feed": -1.0}]}, r"\[\[base\]\] #1 \(circle\).*feed"),
    ({"parameters": {"Plant.M.x": -1.0}}, r'\[parameters\] "Plant.M.x" = -1.0'),
    ({"vary": {"Contour.C11": {"uniform": [1.0, 2.0]}}}, r"set \[sweep\] samples"),
    ({"vary": {"feed": [0.01, 0.01]}}, r"'feed': values repeat \[0.01\]"),
    # found by the property tests (tests/properties): a TypeError or ValueError before
    ({"vary": {"feed": [[], 0.02]}}, r"'feed': bad value values\[0\] = \[\] \(a number"),
    ({"base": [{"experiment": []}]}, r"#1 experiment: bad value \[\] \(expected a valid string\)"),
    ({"base": [{"experiment": "circle", "laps": float("nan")}]}, r"#1 \(circle\).*laps"),
], ids=["backend", "controller", "key", "experiment", "image", "base-feed", "fixed", "samples", "repeat",
        "list-value", "list-experiment", "nan-laps"])
def test_bad_file_is_refused(data, match):
    with pytest.raises(SweepError, match=match):
        parse_sweep({**BASE, **data, "sweep": {**BASE["sweep"], **data.get("sweep", {})}})


def test_cli_refuses_a_bad_file_before_any_run(write_sweep, tmp_path, monkeypatch):
    started = []
    monkeypatch.setattr(sweep_execution, "dask_client", lambda *a, **k: started.append(a))
    path = write_sweep('[sweep]\nname = "bad"\n[[base]]\nexperiment = "circle"\n'
                       '[vary]\n"Plant.M.x" = [0.3, 0.4]\n"Contour.gain" = [1.0]\n')
    out = tmp_path / "out"
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(out)])
    assert result.exit_code == 1, result.output
    assert "Error: [vary] 'Contour.gain': unknown parameter 'Contour.gain'" in result.output
    assert "Traceback" not in result.output
    assert not (out / "results.csv").exists()
    assert not started


def test_cli_refuses_an_existing_sweep_without_resume(write_sweep, tmp_path):
    path = write_sweep('[sweep]\nname = "x"\n[[base]]\nexperiment = "circle"\n')
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.csv").write_text("run_id\n")
    result = CliRunner().invoke(main, ["sweep", str(path), "--out", str(out)])
    assert result.exit_code == 1
    assert "--resume" in result.output


def test_cli_names_a_missing_file(tmp_path):
    result = CliRunner().invoke(main, ["sweep", str(tmp_path / "none.toml"), "--out", str(tmp_path)])
    assert result.exit_code == 1
    assert "cannot read sweep file" in result.output


def test_acceleration_only_runs_are_not_repeated_for_contour_values():
    s = sweep_of({"feed": [0.01, 0.02], "Contour.k1": [5.0, 10.0, 20.0],
                  "gains": {"parameters": ["Contour.C11", "Contour.C22"], "factors": [0.5, 2.0]}})
    contour = [p for p in s.points if p.controller == "acceleration+contour"]
    alone = [p for p in s.points if p.controller == "acceleration"]
    assert len(contour) == 2 * 3 * 2
    # one acceleration-only run per feed: the Contour.* axes do not change it
    assert len(alone) == 2
    assert all(set(p.axes) == {"feed"} for p in alone)
    assert all(p.parameters.get("Contour.k1") is None for p in alone)
    assert [p.index for p in s.points] == list(range(14))
    assert len({p.run_id for p in s.points}) == 14


def test_a_contour_axis_with_a_plant_target_still_varies_the_acceleration_run():
    s = sweep_of({"both": {"parameters": ["Contour.k1", "Plant.M.x"], "values": [0.3, 0.4]}})
    assert len([p for p in s.points if p.controller == "acceleration"]) == 2


@pytest.mark.parametrize(("vary", "named"), [
    ({"feed": {"start": 0.005, "stop": 0.05, "num": 100_000_000}}, r"\[vary\] 'feed': num = 100000000"),
    ({"feed": {"start": 0.0, "stop": 1.0, "step": 1e-9}}, r"\[vary\] 'feed': step = 1e-09"),
    ({"Plant.M.x": {"start": 0.1, "stop": 1.0, "num": 300},
      "Plant.M.y": {"start": 0.1, "stop": 1.0, "num": 300}},
     r"has 180000 runs .* more than the 50000 .* \[vary\] 'Plant.M.x' with 300 values"),
], ids=["num", "step", "product"])
def test_a_sweep_past_the_run_limit_is_refused_before_any_point_is_made(vary, named):
    with pytest.raises(SweepError, match=named):
        sweep_of(vary)


def test_an_experiment_base_has_the_papers_settings():
    from orchestration.experiments import EXPERIMENTS
    from orchestration.sweep import make_reference

    traj = sweep_of().points[0].trajectory
    # Experiment 1: 150 um radius (0.3 mm across) at 15 mm/s, 5 laps, 10 harmonics
    assert (traj["size"], traj["feed"], traj["laps"], traj["harmonics"]) == (0.3e-3, 15e-3, 5, 10)
    # and the same reference table as `contouring paper` makes
    point = parse_sweep({**BASE, "base": [{"experiment": "circle", "laps": 1}]}).points[0]
    mine = make_reference(point.image, point.reference, point.trajectory).table
    theirs = EXPERIMENTS[0].reference(laps=1)
    assert len(mine) == len(theirs)
    assert (mine.data.to_numpy() == theirs.data.to_numpy()).all()


@pytest.mark.parametrize(("data", "message"), [
    ({"extra": 1}, "the sweep file: unknown key 'extra'; known: ['base', 'parameters', 'sweep', "
                   "'trajectory', 'vary']"),
    ({"sweep": {"timeseries": "yes"}}, "[sweep] timeseries: bad value 'yes' (expected a valid boolean)"),
    ({"sweep": {"step_size": 0}}, "[sweep] step_size: bad value 0 (a positive number of seconds)"),
    ({"base": [3]}, "[[base]] #1 must be a table, got 3"),
    ({"trajectory": 4}, "[trajectory] must be a table, got 4"),
    ({"vary": {"feed": 3}}, "[vary] 'feed' must be a list of values or a table, got 3"),
    ({"vary": {"feed": {"values": [0.01], "factors": [2.0]}}},
     "[vary] 'feed': give exactly one of values, factors, start/stop (with num or step), uniform, "
     "loguniform; got ['values', 'factors']"),
    ({"vary": {"feed": {"start": 0.01}}}, "[vary] 'feed': missing key 'stop'"),
    ({"vary": {"feed": {"values": [0.01], "colour": 1}}},
     "[vary] 'feed': unknown key 'colour'; known: ['parameters', 'values']"),
    ({"vary": {"feed": {"start": 0.01, "stop": 0.02, "num": 2, "spacing": "cubic"}}},
     "[vary] 'feed': bad value spacing = 'cubic' (choose one of 'linear' or 'log')"),
    ({"vary": {"feed": {"uniform": [0.01]}}}, "[vary] 'feed': uniform must be [low, high], got [0.01]"),
    ({"vary": {"mass": {"parameters": [1], "factors": [1.0]}}},
     "[vary] 'mass': bad value parameters[0] = 1 (expected a valid string)"),
], ids=["top-key", "bool", "step", "base-entry", "trajectory", "axis-scalar", "two-kinds", "missing",
        "axis-key", "spacing", "pair", "names"])
def test_the_structure_errors_name_the_entry_and_what_was_expected(data, message):
    with pytest.raises(SweepError) as info:
        parse_sweep({**BASE, **data, "sweep": {**BASE["sweep"], **data.get("sweep", {})}})
    assert str(info.value) == message


def test_the_plot_draws_the_acceleration_only_run_flat_across_a_contour_axis(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.axes
    import pandas as pd

    from orchestration.sweep import METRICS
    from orchestration.sweep.reporting import plot_sweep

    s = sweep_of({"Contour.k1": [5.0, 10.0]})
    # made-up metrics: 1 um for the acceleration-only run, k1 / 10 um with the contour controller
    rows = [{"base": p.base, "controller": p.controller, "status": "ok",
             "Contour.k1": p.axes.get("Contour.k1", float("nan")),
             **dict.fromkeys(METRICS, p.axes.get("Contour.k1", 10.0) / 10)} for p in s.points]
    levels = []
    real = matplotlib.axes.Axes.axhline

    def axhline(self, y=0, *args, **kwargs):
        levels.append((y, kwargs.get("label")))
        return real(self, y, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "axhline", axhline)
    (path,) = plot_sweep(s, pd.DataFrame(rows), tmp_path)
    assert path.is_file() and path.stat().st_size > 0
    assert levels == [(1.0, "circle, acceleration (no Contour.k1)")] * len(METRICS)


def test_a_random_axis_is_a_scatter_of_every_run_and_its_title_says_so(tmp_path, monkeypatch):
    """A Monte Carlo axis plots each run as a point: nothing is averaged over the other
    random axes, so the title may not say so (it said "mean over ... (band: min-max)")."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.figure
    import pandas as pd

    from orchestration.sweep import METRICS
    from orchestration.sweep.reporting import plot_sweep

    s = sweep_of({"Plant.M.x": {"uniform": [0.27, 0.33]}, "Plant.M.y": {"uniform": [0.81, 0.99]}},
                 sweep={**BASE["sweep"], "samples": 3, "seed": 1})
    rows = [{"base": p.base, "controller": p.controller, "status": "ok", **p.axes,
             **dict.fromkeys(METRICS, 1.0)} for p in s.points]
    titles = []
    real = matplotlib.figure.Figure.suptitle

    def suptitle(self, t, **kwargs):
        titles.append(t)
        return real(self, t, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "suptitle", suptitle)
    paths = plot_sweep(s, pd.DataFrame(rows), tmp_path)
    assert [p.name for p in paths] == ["plot_Plant_M_x.png", "plot_Plant_M_y.png"]
    assert titles == [
        "t: metrics against Plant.M.x [kg] (each run a point, Plant.M.y drawn at random too)",
        "t: metrics against Plant.M.y [kg] (each run a point, Plant.M.x drawn at random too)"]
