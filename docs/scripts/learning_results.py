"""The results of docs/learning.md: the per-trial tables on the paper's two experiments,
the RC lap table, the corners (learning on each corner, and the nominal signal replayed).

    .venv/bin/python docs/scripts/learning_results.py > /tmp/learning_results.md
"""

from __future__ import annotations

import time

import numpy as np

from orchestration.experiments import EXPERIMENTS
from orchestration.learning.convergence import convergence, repetitive_convergence
from orchestration.learning.ilc import LearningDesign, shaped
from orchestration.learning.repetitive import run_repetitive
from orchestration.learning.trials import run_trials, trial_metrics
from orchestration.run import run
from orchestration.tuning.constraints import corners

COLUMNS = ["trial", "mean_abs_e_contour_um", "max_abs_e_contour_um", "mean_abs_e_n_um",
           "mean_abs_e_t_um", "current_noise_A", "saturated_fraction"]
TRIALS = 10


def md(df) -> str:
    """A markdown table, numbers to 4 decimals."""
    cell = lambda v: f"{v:.4f}" if isinstance(v, float) else str(v)  # noqa: E731
    rows = ["| " + " | ".join(map(str, df.columns)) + " |", "|" + "---|" * len(df.columns)]
    rows += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join(rows)


def main() -> None:
    designs = {
        "IterativeLearning": LearningDesign("IterativeLearning"),
        "CrossCoupledILC (gamma_n 1.0, gamma_t 0.5)": LearningDesign(
            "CrossCoupledILC", gamma_n=1.0, gamma_t=0.5),
        "IterativeLearning, increment form (fails (L1))": LearningDesign(
            "IterativeLearning", filter_u=False),
    }
    for name, d in designs.items():
        c = convergence(d, {})
        print(f"- {name}: (L1) peak {c['peak']:.5f} at {c['peak_hz']:.0f} Hz, "
              f"|Q| at 1 kHz {c['q_at_1khz']:.4f}")
        for corner in corners({}):
            cc = convergence(d, corner)
            print(f"  - corner M.x {corner['Plant.M.x']:.3g} kg, Kt {corner['Plant.Kt.x']:.3g} "
                  f"N/A: peak {cc['peak']:.5f}")
    nominal_u = {}
    for exp in EXPERIMENTS:
        table = exp.reference()
        for name, d in designs.items():
            t0 = time.perf_counter()
            tr = run_trials(table, exp.name, d, TRIALS)
            nominal_u[(exp.name, name)] = tr.last_u
            wall = time.perf_counter() - t0
            print(f"\n### {exp.name}: {name} over SlidingModeContour, Table 1 "
                  f"({TRIALS} learning trials, {wall:.1f} s wall on a loaded machine)\n")
            print(md(tr.table[COLUMNS]))
    table = EXPERIMENTS[0].reference()
    t0 = time.perf_counter()
    run(table, backend="direct")
    one = time.perf_counter() - t0
    print(f"\none direct run of the circle: {one:.2f} s")
    # the corners: learning on each corner's plant, and the nominal signal replayed
    d = designs["IterativeLearning"]
    u_nom = nominal_u[("circle", "IterativeLearning")]
    print("\n### circle, IterativeLearning on the four corners\n")
    print("| corner | plain run | nominal signal replayed | learned on the corner, trial 5 | trial 10 |")
    print("|---|---|---|---|---|")
    h = 1e-4
    for corner in corners({}):
        tr = run_trials(table, "circle", d, TRIALS, parameters=corner)
        replay = run(shaped(table, u_nom, "circle"), backend="direct", parameters=corner)
        rm = trial_metrics(replay.df, table, u_nom, h)
        m = tr.table["mean_abs_e_contour_um"].to_numpy()
        print(f"| M.x {corner['Plant.M.x']:.3g} kg, Kt {corner['Plant.Kt.x']:.3g} N/A | {m[0]:.4f} | "
              f"{rm['mean_abs_e_contour_um']:.4f} | {m[5]:.4f} | {m[10]:.4f} |")
    c = repetitive_convergence(1.0, 0, 46, {})
    print(f"\n### circle (5 laps), RepetitiveControl gain 1, lead 0, 93 taps: (L1) peak "
          f"{c['peak']:.4f}, Q -3 dB {c['q_minus_3db_hz']:.0f} Hz, |Q| at 1 kHz {c['q_at_1khz']:.4f}\n")
    res, laps = run_repetitive(table)
    print(md(laps))
    from orchestration.tuning.constraints import current_noise
    noise = current_noise([{a: res.df[f"i.{a}"].to_numpy() for a in "xy"}], h)
    print(f"\nthe run's current noise: {noise:.4f} A; saturated fraction "
          f"{res.metrics['saturated_fraction']:.4f}")
    plain = run(table, backend="direct")
    lap = np.floor(plain.df.t / laps.attrs["lap_period_s"] + 1e-9).astype(int)
    print("plain run per lap:", [round(float(np.mean(np.abs(plain.df.e_contour[lap == k]))) * 1e6, 4)
                                 for k in range(6)])


if __name__ == "__main__":
    main()
