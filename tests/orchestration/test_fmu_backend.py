"""The master over the FMUs: same results as the direct backend, the paper's experiments.

Integration tests: they build the FMUs (once per module) and run whole circles.
"""

import numpy as np
import pytest

from components import StageParams
from components.parameters import flatten
from orchestration.experiments import EXPERIMENTS, run_paper
from orchestration.run import run

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def circle_table():
    return EXPERIMENTS[0].reference(laps=2)  # the paper's circle from its image


@pytest.mark.parametrize("order", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("contour", [False, True])
def test_fmu_and_direct_backends_agree_to_round_off(fmu_dir, circle_table, order, contour):
    kw = {"contour": contour, "order": order}
    fmi = run(circle_table, backend="fmi", fmu_dir=fmu_dir, **kw)
    direct = run(circle_table, backend="direct", **kw)
    assert fmi.complete and direct.complete
    assert len(fmi.df) == len(circle_table)
    a = fmi.df.drop(columns=["e_contour"]).to_numpy()
    b = direct.df.drop(columns=["e_contour"]).to_numpy()
    # both backends run the same Python code on the same doubles: identical bits
    np.testing.assert_array_equal(a, b)
    assert set(fmi.attrs["fmu_guids"]) == {"Contour", "Controller", "Plant"}
    # the default FMUs start at the catalogue's defaults: the recorded values are the direct
    # backend's, of the same types (True is not 1, 4 is not 4.0); only their source differs
    assert fmi.attrs["parameters"] == direct.attrs["parameters"]
    assert _types(fmi.attrs["parameters"]) == _types(direct.attrs["parameters"])
    assert fmi.attrs["parameter_sources"] == {
        c: {p: "fmu start value" if s == "default" else s for p, s in sources.items()}
        for c, sources in direct.attrs["parameter_sources"].items()}
    assert direct.attrs["parameter_sources"]["Plant"]["q0.x"] == "set"  # the reference's start
    assert (direct.attrs["parameter_sources"]["Contour"]["enabled"] == "set") == (not contour)


def _types(parameters: dict) -> dict:
    return {c: {p: type(v) for p, v in values.items()} for c, values in parameters.items()}


def test_ideal_plant_through_the_fmus_tracks_within_10_nm(fmu_dir, circle_table):
    ideal = {f"Plant.{k}": v for k, v in flatten(StageParams.ideal()).items()
             if not k.startswith("q0.")}  # the run starts the plant on the reference
    res = run(circle_table, backend="fmi", fmu_dir=fmu_dir, contour=False, parameters=ideal,
              v_ahead=0, a_ahead=0.5)
    moving = np.hypot(res.df["v_ref.x"], res.df["v_ref.y"]) > 1e-6
    after_ramp = res.df["t"] > res.df["t"][moving].iloc[0] + 0.02
    assert np.max(np.abs(res.df["e_contour"][after_ramp])) < 10e-9


def test_trajectory_reference_fmu_gives_the_same_result_as_the_master_feed(fmu_dir, circle_table):
    fed = run(circle_table, backend="fmi", fmu_dir=fmu_dir, contour=True)
    before = {p.name: p.stat().st_mtime_ns for p in fmu_dir.glob("*.fmu")}
    played = run(circle_table, backend="fmi", fmu_dir=fmu_dir, contour=True, reference_source="player")
    cols = [c for c in fed.df.columns if c in played.df.columns]
    np.testing.assert_array_equal(played.df[cols].to_numpy(), fed.df[cols].to_numpy())
    assert "Reference" in played.attrs["fmu_guids"]
    # the player plays this table through its parameter: no FMU was rebuilt
    assert {p.name: p.stat().st_mtime_ns for p in fmu_dir.glob("*.fmu")} == before
    assert played.attrs["parameters"]["Reference"]["table"].endswith("reference.csv")


def test_paper_experiments_contour_controller_lowers_normal_error(fmu_dir, tmp_path):
    summary = run_paper(tmp_path, backend="fmi", fmu_dir=fmu_dir,
                        reference_overrides={"laps": 1})
    assert summary["complete"].all()
    for exp in ("circle", "freeform"):
        rows = summary[summary.experiment == exp].set_index("controller")
        assert (rows.loc["acceleration+contour", "mean_abs_e_n_um"]
                < rows.loc["acceleration", "mean_abs_e_n_um"])
    for name in ("summary.csv", "circle.png", "freeform.png", "circle_acceleration.csv",
                 "circle_acceleration_contour.csv.json", "freeform_reference.csv"):
        assert (tmp_path / name).is_file(), name


def test_an_fmu_error_stops_the_run_with_its_message_and_a_partial_result(fmu_dir, circle_table):
    axis = "x"
    # a reference beyond the travel is refused before the run; this one fits by 0.5 um, and
    # a 1 kg stage (the controller assumes 0.3 kg) overshoots it by a few um on the way round
    travel = float(circle_table.data["q_ref.x"].abs().max()) + 0.5e-6
    res = run(circle_table, backend="fmi", fmu_dir=fmu_dir,
              parameters={f"Plant.travel.{axis}": travel, "Plant.M.x": 1.0, "Plant.M.y": 1.0})
    assert not res.complete
    # names the FMU instance, the time, and carries the FMU's own log message
    assert "Plant" in res.error and "t = " in res.error and f"q_true.{axis}" in res.error
    assert 0 < len(res.df) < len(circle_table)
