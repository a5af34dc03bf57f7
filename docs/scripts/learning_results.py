"""The results of docs/learning.md: (L1) per design and corner; the targets of issue 28
against its baseline re-run (both reading q_true, as the baseline did); the per-trial tables
on the paper's two experiments and two held-out contours over SlidingModeContour with
Table 1's and the tuned gains (the update reading the encoder); the corners (learning on
each corner, and the nominal signal replayed); the RC lap table.

    .venv/bin/python docs/scripts/learning_results.py > /tmp/learning_results.md
"""

from __future__ import annotations

import itertools
import time
from dataclasses import replace

from orchestration.benchmark.cases import standard_cases
from orchestration.experiments import EXPERIMENTS
from orchestration.learning.convergence import (
    choose_cutoff,
    convergence,
    repetitive_convergence,
)
from orchestration.learning.ilc import LearningDesign, shaped
from orchestration.learning.repetitive import run_repetitive
from orchestration.learning.trials import run_trials, trial_metrics
from orchestration.run import run
from orchestration.tuning.constraints import corners, current_noise
from orchestration.tuning.gains import SHIPPED_DIR, parameters_for

TRIALS = 10
#: The floor's tolerance of (L5) [um] (docs/learning.md).
DELTA = 0.001
#: Issue 28's plain per-axis baseline: u <- u - 0.7 Q[e], Q 2nd-order 300 Hz, q_true.
BASELINE = LearningDesign("IterativeLearning", q_cutoff=300.0, q_order=2, filter_u=False,
                          gamma_first=None, pad="odd")
DESIGNS = {"IterativeLearning": LearningDesign("IterativeLearning"),
           "CrossCoupledILC": LearningDesign("CrossCoupledILC", gamma_n=0.7, gamma_t=0.35)}


def references() -> dict:
    """The paper's two experiments and two held-out contours (benchmark cases: 10 mm, 30 mm/s,
    the axis-limited feed, one lap)."""
    out = {f"paper {e.name}": e.reference() for e in EXPERIMENTS}
    for c in standard_cases(("rounded-square", "star"), (30.0,)):
        out[f"{c.contour} {c.size_mm:g} mm {c.feed_mm_s:g} mm/s"] = c.table
    return out


def means(tr) -> list[float]:
    return [float(v) for v in tr.table["mean_abs_e_contour_um"]]


def row(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def monotonic(m: list[float]) -> str:
    worst = max(b - a for a, b in itertools.pairwise(m))
    return f"yes (largest rise {max(worst, 0.0):.4f})" if worst <= DELTA else f"NO (+{worst:.4f})"


def l1_table(parameters: dict) -> dict:
    """(L1) per design at each cutoff of (L3), and the designs (L3) chooses."""
    print(row(["design", "Q cutoff Hz", "peak sigma(Q(I - L T))", "at Hz", "corners",
               "|Q| at 1 kHz", "(L3)"]))
    print(row(["---"] * 7))
    chosen = {name: choose_cutoff(d, parameters)[0] for name, d in DESIGNS.items()}
    for name, d in DESIGNS.items():
        for cutoff in (500.0, 300.0):
            dd = replace(d, q_cutoff=cutoff)
            c = convergence(dd, parameters)
            cs = [convergence(dd, k)["peak"] for k in corners(parameters)]
            print(row([name, f"{cutoff:g}", f"{c['peak']:.5f}", f"{c['peak_hz']:.0f}",
                       ", ".join(f"{p:.3f}" for p in cs), f"{c['q_at_1khz']:.4f}",
                       "chosen" if chosen[name].q_cutoff == cutoff else ""]))
    c = convergence(BASELINE, parameters)
    cs = [convergence(BASELINE, k)["peak"] for k in corners(parameters)]
    print(row(["baseline (increment form)", "300 (2nd order)", f"{c['peak']:.5f}",
               f"{c['peak_hz']:.0f}", ", ".join(f"{p:.3f}" for p in cs),
               f"{c['q_at_1khz']:.4f}", "fails (L1)"]))
    return chosen


def targets() -> None:
    """Each block against the baseline, trial by trial, all reading q_true as it did."""
    for exp in EXPERIMENTS:
        table = exp.reference()
        base = means(run_trials(table, exp.name, BASELINE, TRIALS, signal="q_true"))
        rows = {"baseline (issue 28)": base}
        for name, d in DESIGNS.items():
            for signal in ("q_true", "q"):
                rows[f"{name}, {signal}"] = means(run_trials(table, exp.name, d, TRIALS,
                                                             signal=signal))
        print(f"\n#### paper {exp.name}: mean |e_contour| [um] per trial, Table 1's gains\n")
        print(row(["update", *map(str, range(TRIALS + 1)), "<= baseline + delta every trial",
                   "(L5)"]))
        print(row(["---"] * (TRIALS + 4)))
        for name, m in rows.items():
            ok = all(a <= b + DELTA for a, b in zip(m, base, strict=True))
            worst = max(a - b for a, b in zip(m, base, strict=True))
            print(row([name, *(f"{v:.4f}" for v in m),
                       "-" if m is base else ("yes" if ok else f"NO (+{worst:.4f})"),
                       monotonic(m)]))


def per_trial(refs: dict, gains: dict[str, dict], designs: dict) -> dict:
    """The per-trial tables (the update reading the encoder); returns the last signals."""
    last = {}
    for label, parameters in gains.items():
        chosen = designs[label]
        print(f"\n#### {label}: mean |e_contour| [um] per trial (max at trial {TRIALS}; "
              f"current noise [A] at trial 0 and {TRIALS})\n")
        print(row(["reference", "block", *map(str, range(TRIALS + 1)), f"max {TRIALS}",
                   "noise 0", f"noise {TRIALS}", "sat.", "(L5)"]))
        print(row(["---"] * (TRIALS + 8)))
        for ref, table in refs.items():
            for name, d in chosen.items():
                t0 = time.perf_counter()
                tr = run_trials(table, ref, d, TRIALS, parameters=parameters)
                wall = time.perf_counter() - t0
                t = tr.table
                m = means(tr)
                last[(label, ref, name)] = tr.last_u
                print(row([ref, name, *(f"{v:.4f}" for v in m),
                           f"{t['max_abs_e_contour_um'].iloc[-1]:.4f}",
                           f"{t['current_noise_A'].iloc[0]:.4f}",
                           f"{t['current_noise_A'].iloc[-1]:.4f}",
                           f"{t['saturated_fraction'].max():.4f}", monotonic(m)]))
                print(f"<!-- {wall:.1f} s -->")
    return last


def corner_table(table, parameters: dict, last: dict, label: str, designs: dict) -> None:
    print(f"\n#### paper circle, corners ({label}): mean |e_contour| [um]\n")
    print(row(["corner", "block", "plain run", "nominal signal replayed",
               "learned on the corner, trial 5", f"trial {TRIALS}"]))
    print(row(["---"] * 6))
    for corner in corners(parameters):
        for name, d in designs.items():
            u = last[(label, "paper circle", name)]
            tr = run_trials(table, "circle", d, TRIALS, parameters=corner)
            replay = run(shaped(table, u, "circle"), backend="direct", parameters=corner)
            rm = trial_metrics(replay.df, table, u, 1e-4)
            m = means(tr)
            print(row([f"M.x {corner['Plant.M.x']:.3g} kg, Kt {corner['Plant.Kt.x']:.3g} N/A",
                       name, f"{m[0]:.4f}", f"{rm['mean_abs_e_contour_um']:.4f}",
                       f"{m[5]:.4f}", f"{m[TRIALS]:.4f}"]))


def main() -> None:
    t0 = time.perf_counter()
    tuned = parameters_for(SHIPPED_DIR / "SlidingModeContour.toml", "SlidingModeContour")
    print("### (L1) on the linearized loop, Table 1's gains\n")
    designs = {"Table 1's gains": l1_table({})}
    print("\n### (L1), tuned gains\n")
    designs["tuned gains (SlidingModeContour.toml)"] = l1_table(tuned)
    print("\n### Targets: each block against issue 28's baseline, all reading q_true")
    targets()
    refs = references()
    gains = {"Table 1's gains": {}, "tuned gains (SlidingModeContour.toml)": tuned}
    print("\n### Per-trial tables, the update reading the encoder q")
    last = per_trial(refs, gains, designs)
    circle = refs["paper circle"]
    for label, parameters in gains.items():
        corner_table(circle, parameters, last, label, designs[label])
    c = repetitive_convergence(1.0, 0, 46, {})
    print(f"\n### paper circle (5 laps), RepetitiveControl gain 1, lead 0, 93 taps: (L1) peak "
          f"{c['peak']:.4f}, Q -3 dB {c['q_minus_3db_hz']:.0f} Hz, |Q| at 1 kHz "
          f"{c['q_at_1khz']:.4f}\n")
    res, laps = run_repetitive(circle)
    print(row(map(str, laps.columns)))
    print(row(["---"] * len(laps.columns)))
    for r in laps.itertuples(index=False):
        print(row(f"{v:.4f}" if isinstance(v, float) else str(v) for v in r))
    noise = current_noise([{a: res.df[f"i.{a}"].to_numpy() for a in "xy"}], 1e-4)
    print(f"\nthe run's current noise: {noise:.4f} A; saturated fraction "
          f"{res.metrics['saturated_fraction']:.4f}")
    t1 = time.perf_counter()
    run(circle, backend="direct")
    one = time.perf_counter() - t1
    t1 = time.perf_counter()
    run_trials(circle, "circle", DESIGNS["IterativeLearning"], TRIALS)
    print(f"\none direct run of the circle: {one:.2f} s; {TRIALS} learning trials: "
          f"{time.perf_counter() - t1:.2f} s; the whole script {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
