"""`contouring paper --reading/--list-readings/--plant` and the calibrated `contouring run`."""

import pandas as pd
import pytest
from click.testing import CliRunner

from orchestration.cli import main
from orchestration.experiments import DEFAULT_READING, EXPERIMENTS, READINGS


def test_list_readings_prints_one_reading_per_line():
    result = CliRunner().invoke(main, ["paper", "--list-readings"])
    assert result.exit_code == 0, result.output
    lines = result.output.strip().splitlines()
    assert [line.split()[0] for line in lines] == list(READINGS)
    assert len(lines) >= 3 and all(len(line.split()) > 2 for line in lines)
    assert any(line.startswith(DEFAULT_READING) and "[default]" in line for line in lines)


def test_unknown_reading_is_a_usage_error():
    result = CliRunner().invoke(main, ["paper", "--reading", "bogus"])
    assert result.exit_code == 2 and "literal" in result.stderr


@pytest.fixture(scope="module")
def circle_reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("paper") / "circle_reference.csv"
    EXPERIMENTS[0].reference().to_csv(path)
    return path


def _e_n(output: str) -> float:
    line = next(x for x in output.splitlines() if x.strip().startswith("e_n"))
    return float(line.split()[3])


def test_contouring_run_uses_the_calibrated_stage(circle_reference):
    # the paper's acceleration-only circle: the calibration target, 2.511 um mean |e_n|
    args = ["run", "--reference", str(circle_reference), "--no-contour", "--backend", "direct",
            "--quiet"]
    calibrated = CliRunner().invoke(main, args)
    assert calibrated.exit_code == 0, calibrated.output
    assert _e_n(calibrated.output) == pytest.approx(2.511, rel=0.01)
    nominal = CliRunner().invoke(main, [*args, "--plant", "nominal"])
    assert nominal.exit_code == 0, nominal.output
    assert _e_n(nominal.output) < 0.6 * 2.511  # 2.5 x less friction


def test_paper_reading_writes_reading_and_saturation_and_warns_on_a_relay(tmp_path):
    result = CliRunner().invoke(
        main, ["paper", "--reading", "k-per-mm", "--backend", "direct", "--quiet",
               "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output + result.stderr
    summary = pd.read_csv(tmp_path / "summary.csv")
    assert set(summary["reading"]) == {"k-per-mm"}
    contour = summary[summary.controller == "acceleration+contour"]
    alone = summary[summary.controller == "acceleration"]
    # 1e4 A.s/m is ten times the sampled loop's critical gain: a relay at +/-3 A
    assert (contour["saturated_fraction"] > 0.5).all()
    assert (alone["saturated_fraction"] == 0).all()
    assert result.stderr.count("the current is at the amplifier limit") == 2
