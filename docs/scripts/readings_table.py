"""The readings table of ``docs/reproduction.md``: every reading, both experiments, both controllers.

Runs ``contouring paper --reading NAME`` for every reading of
:data:`orchestration.experiments.READINGS` (FMU backend unless ``--backend direct``),
adds the score over the seven predicted numbers, the saturated fraction and the sampled
linear loop's stability, and prints the markdown table::

    .venv/bin/python docs/scripts/readings_table.py [--backend direct] [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import pandas as pd

from orchestration.experiments import READINGS, run_paper, score
from orchestration.experiments.linear_loop import stability


def readings_summary(backend: str, out_dir: Path) -> tuple[pd.DataFrame, dict[str, dict]]:
    """All readings' summary rows, and per reading its score and stability."""
    frames, info = [], {}
    for name, r in READINGS.items():
        summary = run_paper(out_dir / name, backend=backend, reading_name=name)
        st = stability(r.run_parameters())
        info[name] = {"score": score(summary), "stability": st,
                      "max_saturated": float(summary["saturated_fraction"].max())}
        frames.append(summary)
    return pd.concat(frames, ignore_index=True), info


def _stable_text(st) -> str:
    if st.stable:
        return f"yes ({st.spectral_radius:.4f})"
    if st.chatter_band > 0:
        return f"no linearization: chatters for abs(s) < {st.chatter_band * 1e6:.3g} um/s"
    return f"no ({st.spectral_radius:.2f})"


def markdown(summary: pd.DataFrame, info: dict[str, dict]) -> str:
    """The table, a row per reading, experiment and controller."""
    lines = ["| reading | experiment | controller | mean abs e_n [um] | paper | "
             "mean abs e_t [um] | paper | saturated | score | loop with contour on: stable? |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for _, row in summary.iterrows():
        i = info[row.reading]
        relay = " relay" if row.saturated_fraction > 0.5 else ""
        lines.append(
            f"| {row.reading} | {row.experiment} | {row.controller} | "
            f"{row.mean_abs_e_n_um:.3f} | {row.paper_mean_abs_e_n_um:.3f} | "
            f"{row.mean_abs_e_t_um:.3f} | {row.paper_mean_abs_e_t_um:.3f} | "
            f"{row.saturated_fraction:.1%}{relay} | {i['score']:.3f} | "
            f"{_stable_text(i['stability'])} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", choices=("fmi", "direct"), default="fmi")
    parser.add_argument("--out", type=Path, default=None,
                        help="keep the runs here (default: a temporary directory)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        summary, info = readings_summary(args.backend, args.out or Path(tmp))
    print(markdown(summary, info))


if __name__ == "__main__":
    main()
