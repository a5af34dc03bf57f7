"""Figure of ``docs/reproduction.md``: what the contour controller can divide the error by.

Left: ``|E_with / E_without|(jw) = |D0(jw)| / |D1(jw)|`` per axis (the per-axis PD
equivalence, :mod:`orchestration.experiments.linear_loop`), the two experiments' lap frequencies
marked.  Right: the measured amplitude spectrum of the axis tracking error of the
acceleration-controller-only runs (default reading, direct backend), over the
constant-feed part.  Regenerate with::

    .venv/bin/python docs/scripts/reduction_figure.py [docs/img/contour_reduction.png]
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from orchestration.experiments import DEFAULT_READING, EXPERIMENTS, READINGS
from orchestration.experiments.linear_loop import loop_parameters, reduction_ratio
from orchestration.run import run

OUT = Path(__file__).resolve().parents[1] / "img" / "contour_reduction.png"


def error_spectrum(res, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """Single-sided amplitude spectrum [m] of ``q.axis - q_ref.axis`` at constant feed."""
    df = res.df
    speed = np.hypot(df["v_ref.x"], df["v_ref.y"])
    cruise = speed > 0.999 * speed.max()
    e = (df[f"q.{axis}"] - df[f"q_ref.{axis}"]).to_numpy()[cruise]
    e = e - e.mean()
    window = np.hanning(len(e))
    amp = 2 * np.abs(np.fft.rfft(e * window)) / window.sum()
    omega = 2 * np.pi * np.fft.rfftfreq(len(e), res.attrs["step_size"])
    return omega[1:], amp[1:]


def main(out: Path = OUT) -> None:
    r = READINGS[DEFAULT_READING]
    loops, contour = loop_parameters(r.run_parameters())
    omega = np.logspace(0, 4, 400)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    colors = {"x": "C0", "y": "C1"}
    for axis, loop in loops.items():
        ratio = 1 / reduction_ratio(loop, contour.k1, contour.C11, omega)
        ax1.semilogx(omega, ratio, color=colors[axis],
                     label=f"{axis} axis (M = {loop.M} kg)")
    styles = {"circle": "-", "freeform": ":"}
    for exp in EXPERIMENTS:
        table = exp.reference()
        res = run(table, contour=False, backend="direct", parameters=r.run_parameters())
        lap = 2 * np.pi * exp.feed / _perimeter(table)
        for ax in (ax1, ax2):
            ax.axvline(lap, color="0.5", ls=styles[exp.name], lw=1)
        ax1.text(lap * 1.08, 0.9, f"{exp.name} lap\n{lap:.0f} rad/s", fontsize=8)
        for axis in ("x", "y"):
            w, amp = error_spectrum(res, axis)
            ax2.loglog(w, amp * 1e6, color=colors[axis], ls=styles[exp.name], lw=0.9,
                       label=f"{exp.name}, {axis} axis")
    ax1.set(xlabel="omega [rad/s]", ylabel="|E_with / E_without|", ylim=(0, 1.05),
            title="Contour controller (Table 1, SI): error ratio per axis")
    ax1.grid(True, which="both", alpha=0.3)
    ax1.legend(loc="center right", fontsize=8)
    ax2.set(xlabel="omega [rad/s]", ylabel="amplitude [um]", xlim=(1, 1e4),
            title="Measured axis error, acceleration controller only")
    ax2.grid(True, which="both", alpha=0.3)
    ax2.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=120)
    print(f"written: {out}")


def _perimeter(table) -> float:
    d = table.data
    one_lap = np.hypot(np.diff(d["q_ref.x"]), np.diff(d["q_ref.y"])).sum()
    laps = table.metadata.get("parameters", {}).get("laps", 1)
    return one_lap / laps


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else OUT)
