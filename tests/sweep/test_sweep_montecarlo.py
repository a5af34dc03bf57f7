"""The Monte Carlo sweep file (issue 13, item 4): its draws, and a small-N run of it."""

from __future__ import annotations

from pathlib import Path

import pytest

from orchestration.sweep import load_sweep, run_sweep

FILE = Path(__file__).resolve().parents[2] / "examples" / "sweeps" / "montecarlo.toml"
BOUNDS = {"Plant.M.x": (0.27, 0.33), "Plant.M.y": (0.81, 0.99), "Plant.Kt.x": (3.87, 4.73),
          "Plant.Kt.y": (3.87, 4.73), "Plant.Fc.x": (0.38, 1.52), "Plant.Fc.y": (0.38, 1.52),
          "Plant.Fs.x": (0.46, 1.83), "Plant.Fs.y": (0.46, 1.83)}


def test_ten_thousand_runs_drawn_within_the_documented_ranges():
    sweep = load_sweep(FILE)
    assert sweep.backend == "batch" and len(sweep.points) == 10_000
    for p in sweep.points:
        for name, (low, high) in BOUNDS.items():
            assert low <= p.parameters[name] <= high, (p.run_id, name)
    # each stage is run with and without the contour controller
    by_stage = {}
    for p in sweep.points:
        by_stage.setdefault(tuple(p.parameters[n] for n in BOUNDS), set()).add(p.controller)
    assert len(by_stage) == 5000
    assert all(c == {"acceleration", "acceleration+contour"} for c in by_stage.values())


@pytest.mark.integration
def test_a_small_monte_carlo_runs_on_the_batch_backend(tmp_path):
    small = tmp_path / "montecarlo.toml"
    small.write_text(FILE.read_text().replace("samples = 5000", "samples = 3"))
    sweep = load_sweep(small)
    df = run_sweep(sweep, tmp_path / "out", workers=1, progress=False)
    assert len(df) == 6 and (df["status"] == "ok").all()
    acc = df[df["controller"] == "acceleration"]["mean_abs_e_n_um"].to_numpy()
    con = df[df["controller"] == "acceleration+contour"]["mean_abs_e_n_um"].to_numpy()
    assert (con < acc).all()  # the contour controller lowers the error on each stage
