"""``contouring gains check`` and :func:`orchestration.tuning.check.check_gains`: a feasible
file, files that break each constraint, a file of another block."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from orchestration.tuning import constraints as limits

H = 1e-4
PER_AXIS = ("Controller.Kp.x", "Controller.Kv.x", "Controller.Kp.y", "Controller.Kv.y")


def _reference(path, radius, speed, duration):
    from tests.conftest import analytic_circle
    from trajectory.table import COLUMNS, ReferenceTable

    ref = analytic_circle(radius, speed, duration, ramp=0.01)
    v = np.hypot(ref["v_ref.x"], ref["v_ref.y"])
    s = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * H)])
    ReferenceTable(pd.DataFrame({"s": s, **ref})[list(COLUMNS)]).to_csv(path)
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """Per-axis gains files (the same Kp, Kv on both axes) and two training references: 0.04 s
    of the 150 um circle at 15 mm/s, and of a 1 mm circle at 300 mm/s (90 m/s^2, twice
    what 3 A give the x axis: 3 x 4.3 / 0.3 = 43 m/s^2)."""
    from orchestration.tuning.gains import GainsFile, Tune, write

    root = tmp_path_factory.mktemp("check")
    out = {"short": _reference(root / "short.csv", 150e-6, 0.015, 0.04),
           "fast": _reference(root / "fast.csv", 1e-3, 0.3, 0.04)}
    for name, (kp, kv) in {"table1": (600.0, 500.0),  # feasible
                           "peak": (1e6, 800.0),  # stiff, little damping: |S| > 2 only
                           "noise": (2e6, 2000.0),  # |S| < 2, the current noise past 2x
                           "unstable": (100.0, 12000.0)}.items():  # Kv h = 1.2
        gains = dict(zip(PER_AXIS, (kp, kv, kp, kv), strict=True))
        out[name] = write(GainsFile(tune=Tune(status="complete", block="none", objective="x",
                                              objective_value=1.0), gains=gains,
                                    provenance={"train_sources": [str(out["short"])]}),
                          root / f"{name}.toml")
    return out


def _check(path, training=None):
    from orchestration.tuning.check import check_gains

    return check_gains(path, training=training)


def _violated(table):
    return set(table.attrs["violated"])


def test_a_feasible_file(files):
    from orchestration.run import run
    from trajectory.table import ReferenceTable

    table = _check(files["table1"])
    assert table.attrs["feasible"] and not _violated(table)
    assert table.attrs["training"] == ["short"]  # the file's own training run (full path)
    assert list(table.columns) == ["kind", "name", "plant", "value", "bound", "unit", "margin",
                                   "satisfied", "active"]
    constraints = table[table.kind == "constraint"].set_index("name")
    for name, row in constraints.iterrows():  # margin = value / bound - 1
        assert row.margin == pytest.approx(row.value / row.bound - 1.0), name
    peaks = table[table.kind == "peak"].set_index("plant")["value"]
    assert list(peaks.index) == list(limits.PLANTS)
    assert constraints.loc["sensitivity_peak", "value"] == peaks.max()
    # (c)'s bound: twice Table 1's paper loop on the same run
    assert constraints.loc["current_noise", "bound"] == pytest.approx(
        2.0 * table.attrs["noise_reference_A"])
    # the objective is the run's own mean |e_contour| (the direct backend, run alone)
    from orchestration.experiments import READINGS

    literal = READINGS["literal"]
    res = run(ReferenceTable.read_csv(files["short"]), backend="direct", contour=False,
              v_ahead=literal.v_ahead, a_ahead=literal.a_ahead,
              parameters={**literal.run_parameters(),
                          **dict(zip(PER_AXIS, (600.0, 500.0, 600.0, 500.0), strict=True))})
    objective = table[table.name == "objective (mean over the runs)"]["value"].item()
    assert objective == pytest.approx(res.metrics["mean_abs_e_contour_um"], rel=1e-6)


@pytest.mark.parametrize("name, broken", [
    ("peak", {"sensitivity_peak"}),
    ("noise", {"current_noise"}),
])
def test_a_file_that_breaks_one_constraint_names_it(files, name, broken):
    table = _check(files[name])
    assert not table.attrs["feasible"] and _violated(table) == broken
    row = table[(table.kind == "constraint") & table.name.isin(broken)].iloc[0]
    assert row.margin > 0 and not row.satisfied


def test_an_unstable_corner_breaks_the_spectral_radius_and_its_peak_is_infinite(files):
    table = _check(files["unstable"])
    assert {"corner_spectral_radius", "sensitivity_peak"} <= _violated(table)
    peaks = table[table.kind == "peak"]["value"]
    assert math.isinf(peaks.max())


def test_saturation_on_a_reference_beyond_the_amplifier(files):
    """Table 1's gains on the 90 m/s^2 circle: the amplifier at its limit most of the run,
    (b) broken, the gains' margins (|S|, radius) as on the slow circle."""
    slow, fast = _check(files["table1"]), _check(files["table1"], [str(files["fast"])])
    assert "saturated_fraction" in _violated(fast)
    for name in ("sensitivity_peak", "corner_spectral_radius"):
        def value(t, name=name):
            return t[(t.kind == "constraint") & (t.name == name)]["value"].item()
        assert value(fast) == value(slow)


def _cli(*args):
    from orchestration.cli import main

    return CliRunner().invoke(main, ["gains", "check", *map(str, args)])


def test_cli_exit_status_and_table(files):
    ok = _cli(files["table1"])
    assert ok.exit_code == 0, ok.output
    assert "sensitivity_peak @ M-30 %,Kt+10 %" in ok.output and "feasible" in ok.output
    bad = _cli(files["peak"])
    assert bad.exit_code == 1
    assert bad.output.strip().splitlines()[-1] == "infeasible: violated sensitivity_peak"
    assert "VIOLATED" in bad.output


def test_cli_refuses_a_file_of_another_block(files, tmp_path):
    other = _cli(files["table1"], "--contour", "SlidingModeContour")
    assert other.exit_code == 2
    assert "is for the block none, not SlidingModeContour" in other.output
    assert len(other.output.strip().splitlines()) == 1
    missing = _cli(tmp_path / "nope.toml")
    assert missing.exit_code == 2 and "no gains file" in missing.output
