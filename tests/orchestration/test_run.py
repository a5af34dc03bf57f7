"""The run API, its results and its refusals (direct backend; the FMU backend is in
tests/orchestration/test_fmu_backend.py)."""

import json

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from orchestration.cli import main
from orchestration.engines.master import simulate
from orchestration.engines.slaves import DirectSlave
from orchestration.results import Results, partial_path, sidecar_path
from orchestration.run import RunError, run
from orchestration.system import SystemDescriptionError, paper_system
from trajectory.table import COLUMNS, ReferenceTable


def table_from(ref: dict) -> ReferenceTable:
    t = ref["t"]
    speed = np.hypot(ref["v_ref.x"], ref["v_ref.y"])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    data = pd.DataFrame({"s": s, **ref})[list(COLUMNS)]
    return ReferenceTable(data, {"source": "analytic circle (tests)"})


@pytest.fixture
def circle_table(circle):
    return table_from(circle(150e-6, 0.015, 0.1, ramp=0.02))


def test_run_gives_tidy_results_with_units_and_parameters(circle_table, tmp_path):
    res = run(circle_table, contour=True, backend="direct", parameters={"Plant.M.x": "0.33"})
    df = res.df
    assert res.complete and res.error is None
    assert len(df) == len(circle_table)
    np.testing.assert_array_equal(df["t"], np.arange(len(df)) * 1e-4)
    for col in ("q.x", "q_true.y", "v.x", "i.y", "i_c.x", "i_dis_hat.x", "F_dis.y", "e_n", "e_t",
                "e_contour", "q_ref.x", "a_ref.y"):
        assert col in df
    assert res.units["q.x"] == "m" and res.units["i.x"] == "A" and res.units["e_contour"] == "m"
    assert df.attrs["parameters"]["Plant"]["M.x"] == 0.33  # converted from the string
    assert df.attrs["parameters"]["Plant"]["q0.x"] == circle_table.data["q_ref.x"].iloc[0]
    assert df.attrs["execution_mode"] == "gauss-seidel" and df.attrs["backend"] == "direct"
    # recorded references are the table's own (unshifted) columns
    np.testing.assert_array_equal(df["v_ref.x"], circle_table.data["v_ref.x"])
    path = res.to_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0]
    assert header.startswith("t [s],q_ref.x [m]")
    meta = json.loads(sidecar_path(path).read_text())
    assert meta["complete"] is True and meta["metrics"]["mean_abs_e_n_um"] > 0
    back = Results.read_csv(path)
    pd.testing.assert_frame_equal(back.df, df, check_exact=True)


def test_metrics_are_in_micrometres(circle_table):
    res = run(circle_table, backend="direct")
    e = res.df["e_contour"].to_numpy()
    np.testing.assert_allclose(res.metrics["mean_abs_e_contour_um"], np.mean(np.abs(e)) * 1e6)
    np.testing.assert_allclose(res.metrics["max_abs_e_contour_um"], np.max(np.abs(e)) * 1e6)


def test_reference_with_another_step_is_refused_before_the_run(circle_table):
    with pytest.raises(RunError, match=r"sample time .* differs from the master step"):
        run(circle_table, backend="direct", step_size=2e-4)


def test_unknown_parameter_names_the_known_ones(circle_table):
    with pytest.raises(SystemDescriptionError, match=r"'Contour\.k3'.*k1, k2"):
        run(circle_table, backend="direct", parameters={"Contour.k3": 1.0})


def test_leaving_the_travel_range_stops_with_a_partial_result(circle_table):
    # a reference beyond the travel is refused before the run (test_run_reliability.py);
    # here the reference fits by 0.3 um and a 1 kg stage (controller: 0.3 kg) overshoots it
    res = run(circle_table, backend="direct",
              parameters={"Plant.travel.x": 0.1503e-3, "Plant.M.x": 1.0, "Plant.M.y": 1.0})
    assert not res.complete
    assert "Plant (XYStage)" in res.error and "q_true.x" in res.error and "t = " in res.error
    assert 0 < len(res.df) < len(circle_table)
    assert res.df.attrs["complete"] is False


class NaNAfter(DirectSlave):
    """A direct slave whose outputs turn NaN after a number of steps."""

    def __init__(self, name, kind, after):
        super().__init__(name, kind)
        self.after, self.k = after, 0

    def get_outputs(self):
        self.k += 1
        y = list(super().get_outputs())
        if self.k > self.after:
            y[0] = float("nan")
        return y


def test_a_nan_in_any_signal_stops_the_run_naming_it(circle):
    ref = circle(150e-6, 0.015, 0.02)

    def factory(name, kind):
        return NaNAfter(name, kind, 50) if name == "Controller" else DirectSlave(name, kind)

    system = paper_system().with_parameters({"Plant.q0.x": 150e-6})
    raw = simulate(system, ref, slave_factory=factory)
    assert not raw.complete
    assert "Controller.i.x is NaN" in raw.error and "t = 0.004900 s" in raw.error
    assert len(raw.values) < 60


def test_cli_run_writes_partial_results_and_exits_non_zero(circle_table, tmp_path):
    ref = circle_table.to_csv(tmp_path / "ref.csv")
    out = tmp_path / "res.csv"
    # 0.3 um of travel beyond the reference and a 1 kg stage: it overshoots the travel
    result = CliRunner().invoke(main, ["run", "--reference", str(ref), "--backend", "direct",
                                       "--set", "Plant.travel.x=0.1503e-3", "--set", "Plant.M.x=1",
                                       "--set", "Plant.M.y=1", "--out", str(out), "--quiet"])
    assert result.exit_code == 1
    assert "incomplete" in result.output and "q_true.x" in result.output
    assert not out.exists()
    assert json.loads(sidecar_path(partial_path(out)).read_text())["complete"] is False


def test_cli_refuses_bad_set_and_missing_reference(tmp_path):
    runner = CliRunner()
    result = runner.invoke(main, ["run", "--reference", str(tmp_path / "none.csv"),
                                  "--backend", "direct"])
    assert result.exit_code != 0 and "does not exist" in result.output
    assert "Traceback" not in result.output
    result = runner.invoke(main, ["run", "--reference", "x.csv", "--set", "Plant.M.x"])
    assert result.exit_code != 0 and "COMPONENT.PARAM=VALUE" in result.output


@pytest.mark.parametrize("ahead", [(1, 2), (0, 0.5)])
def test_reference_player_gives_the_same_result_as_the_master_feed(circle_table, ahead):
    look = {"v_ahead": ahead[0], "a_ahead": ahead[1]}
    fed = run(circle_table, backend="direct", **look)
    played = run(circle_table, backend="direct", reference_source="player", **look)
    assert played.complete
    cols = [c for c in fed.df.columns if c in played.df.columns]
    np.testing.assert_array_equal(played.df[cols].to_numpy(), fed.df[cols].to_numpy())


def test_cli_refuses_a_reference_with_nan_before_the_run(circle_table, tmp_path, spoil):
    ref = circle_table.to_csv(tmp_path / "ref.csv")
    spoil(ref, 5, 3, "nan")
    out = tmp_path / "res.csv"
    result = CliRunner().invoke(main, ["run", "--reference", str(ref), "--backend", "direct",
                                       "--out", str(out)])
    assert result.exit_code != 0 and "finite" in result.output
    assert "Traceback" not in result.output and not out.exists()


def test_the_plot_box_is_never_bigger_than_the_path_and_the_legend_never_empty(circle_table):
    import warnings

    res = run(circle_table, backend="direct")
    res.df.attrs["label"] = None  # as a run from Python has it
    # a badly tuned loop: errors of tens of um, 8 times which (the box's rule) exceeds the path
    res.df["e_contour"] *= 50e-6 / res.df["e_contour"].abs().max()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "No artists with labels found to put in legend"
        fig = res.plot()
    ax_xy, ax_zoom = fig.axes[0], fig.axes[1]
    box = ax_xy.patches[0]
    # the circle spans 0.3 mm: 8 x 50 um would give a 0.8 mm box; it is capped at half the span
    assert box.get_width() == box.get_height() == pytest.approx(0.3 / 2, rel=1e-3)
    assert [t.get_text() for t in ax_xy.get_legend().get_texts()] == ["reference", "run"]
    x0, x1 = ax_zoom.get_xlim()
    assert x1 - x0 == pytest.approx(box.get_width())
