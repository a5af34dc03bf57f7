"""``contouring shapes`` (the standard contours and their parameters) and ``contouring
circle-test`` (the ISO 230-4 circular test, both directions: F, G, G(b) and the polar plot).
"""

from __future__ import annotations

import json
import math
import sys
import tempfile
from pathlib import Path

import click

from components.roles import CONTOUR, REFERENCE, role
from components.table import A_AHEAD as PAPER_A_AHEAD
from components.table import V_AHEAD as PAPER_V_AHEAD
from orchestration.cli import common
from trajectory.defaults import DEFAULT_FEED, FEED_PROFILES


@click.command("shapes")
@click.option("--gcode", "gcode", default=None, metavar="NAME[:key=value,...]",
              help="Write this standard contour as a G-code program to --out (mm, G61).")
@click.option("--out", "out", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="The G-code file of --gcode (.ngc).")
@click.option("--feed-mm-s", type=float, default=DEFAULT_FEED * 1e3, show_default=True,
              help="The program's feed (F, written in mm/min) [mm/s].")
@click.option("--blend-mm", type=float, default=None,
              help="Blend the corners within this tolerance (G64 P) [mm] [default: G61 exact stop].")
def shapes_command(gcode: str | None, out: Path | None, feed_mm_s: float,
                   blend_mm: float | None) -> None:
    """List the standard contours with their parameters, or write one as G-code (--gcode NAME)."""
    if (gcode is None) != (out is None):
        raise click.UsageError("--gcode NAME and --out FILE go together")
    if gcode is not None:
        from orchestration.cli.gcode import write_shape_gcode

        write_shape_gcode(gcode, out, feed_mm_s, blend_mm)
        return
    from trajectory.standard import describe

    for shape in describe():
        click.echo(f"{shape['name']:<15} {shape['description']}")
        for p in shape["parameters"]:
            default = p["default"]
            unit = "" if p["unit"] in ("", "1") else f" {p['unit']}"
            choices = f" ({'|'.join(p['choices'])})" if p["choices"] else ""
            click.echo(f"    {p['key']:<10} = {default}{unit}{choices}  {p['description']}")
    click.echo("e.g.  contouring trajectory --standard star:points=6,tip=0.1 --out star.csv")
    click.echo("      contouring shapes --gcode circle-diamond-square --out part.ngc")


#: The least arc of the circle the cruise of a circular test must cover [deg]: the
#: least-squares centre of less than half a circle is poorly determined (and of none at all,
#: a reference that never reaches its feed, not defined).
MIN_CRUISE_DEG = 180.0
#: The files of a circular test in ``--out`` (and their ``.partial`` names for the runs).
CIRCLE_FILES = ("ccw.csv", "cw.csv", "polar.png", "error_map_ccw.png", "circle_test.json")


def cruise_arc(table) -> tuple[float, int]:
    """The arc of the circle [deg] the cruise of the reference ``table`` covers (about the
    origin, where the circle is centred), and its number of samples (0, 0 for none)."""
    import numpy as np

    from orchestration.results.iso230 import cruise_mask

    keep = np.flatnonzero(cruise_mask(table.data))
    if len(keep) < 3:
        return 0.0, len(keep)
    angle = np.unwrap(np.arctan2(table.data["q_ref.y"].to_numpy()[keep],
                                 table.data["q_ref.x"].to_numpy()[keep]))
    return float(np.degrees(abs(angle[-1] - angle[0]))), len(keep)


@click.command("circle-test")
@click.option("--size-mm", type=float, default=10.0, show_default=True,
              help="Diameter of the circle [mm].")
@click.option("--feed-mm-s", type=float, default=DEFAULT_FEED * 1e3, show_default=True,
              help="Tangential feed [mm/s].")
@common.role_options
@click.option("--no-contour", is_flag=True,
              help="Acceleration controller only: the contour block stays in the loop, off.")
@common.gains_option_for("its gains applied before any --set; refused when made for another block "
                  "than --contour's.")
@click.option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE",
              help="Parameter value, e.g. Plant.M.x=0.35 (repeatable).")
@click.option("--feed-profile", type=click.Choice(FEED_PROFILES), default="constant",
              show_default=True, help="Feed profile of the reference.")
@click.option("--laps", type=int, default=2, show_default=True,
              help="Laps per direction (the figures use the cruise: more than one lap covers 360 deg).")
@click.option("--backend", type=click.Choice(("direct", "fmi", "fmi3")), default="direct",
              show_default=True, help="How the loop runs.")
@click.option("--out", "out", required=True, type=click.Path(file_okay=False, path_type=Path),
              help="Folder for ccw.csv, cw.csv, polar.png, error_map_ccw.png, circle_test.json.")
def circle_test_command(size_mm: float, feed_mm_s: float, picked: dict[str, str],
                        no_contour: bool, gains: Path | None, sets: tuple[str, ...],
                        feed_profile: str, laps: int, backend: str, out: Path) -> None:
    """The ISO 230-4 circular test: the exact circle cw and ccw; F, G (each) and G(b).

    Nothing is written until both runs are complete; a run cut short (an error, Ctrl-C,
    SIGTERM) leaves every run made as <dir>.partial.csv (exit 1, 130 or 143)."""
    from orchestration.cli.trajectory import exact_reference
    from orchestration.engines.interrupts import exit_status, is_interruption
    from orchestration.engines.slaves import ParameterWarning
    from orchestration.results import output_path, result_files
    from orchestration.results.contour_plots import plot_error_map, plot_polar
    from orchestration.results.iso230 import bidirectional_deviation, circle_figures, circle_samples
    from orchestration.run import RunError, run

    if not (math.isfinite(size_mm) and size_mm > 0):
        raise click.BadParameter(f"must be a positive number, got {size_mm}", param_hint="--size-mm")
    if laps < 1:
        raise click.BadParameter(f"must be an integer >= 1, got {laps}", param_hint="--laps")
    outputs = [f for name in CIRCLE_FILES for f in (
        [out / name] if name.endswith((".png", ".json")) else result_files(out / name))]
    common.check_files({"--gains": gains}, {"--out": outputs}, {"--out": out})
    kwargs = common.loop_choice(picked, no_contour)  # the run() arguments of the picked roles
    radius = 0.5 * size_mm * 1e-3
    tables = {}
    for direction in ("ccw", "cw"):  # both references, and their cruise, before any run
        tables[direction], _ = exact_reference(
            None, f"circle:radius={size_mm / 2!r},direction={direction}", size_mm=None,
            feed_mm_s=feed_mm_s, laps=laps, feed_profile=feed_profile)
    arc, used = cruise_arc(tables["ccw"])
    if arc < MIN_CRUISE_DEG:
        raise common.Refused(
            f"--size-mm {size_mm:g} --feed-mm-s {feed_mm_s:g} --laps {laps}: the circle cruises "
            f"at the feed over {arc:.0f} deg only (the start and stop ramps take the rest); the "
            f"test needs at least {MIN_CRUISE_DEG:.0f} deg: give more --laps, a lower "
            f"--feed-mm-s or a larger --size-mm")
    if arc < 360.0:
        click.echo(f"note: the cruise covers {arc:.0f} deg of the circle ({used} of "
                   f"{len(tables['ccw'])} samples): F, G and G(b) are over that arc; "
                   f"--laps {laps + 1} gives a whole revolution", err=True)
    runs, figures = {}, {}
    with common.notes(ParameterWarning), tempfile.TemporaryDirectory(prefix="contouring-") as tmp:
        parameters = {**common.gains_parameters(gains, picked.get(CONTOUR)), **common.parse_sets(sets)}
        for direction, table in tables.items():
            # a block picked for the Reference role plays this direction's table
            csv = table.to_csv(Path(tmp) / f"{direction}.csv") if REFERENCE in picked else None
            own = {**common.played(picked, csv, PAPER_V_AHEAD, PAPER_A_AHEAD, table), **parameters}
            try:
                res = run(table, backend=backend, label=f"circle {direction}",
                          parameters=own, **kwargs)
            except (RunError, *common.USER_ERRORS) as exc:
                raise common.user_error(exc) from exc
            res.attrs.update(common.gains_record(gains))
            runs[direction] = res
            if not res.complete:  # every run made kept as partial, none under a final name
                out.mkdir(parents=True, exist_ok=True)
                partial = [str(r.write(output_path(out / f"{d}.csv", False)))
                           for d, r in runs.items()]
                click.echo(f"Error: the {direction} run stopped: {res.error}; partial results "
                           f"in {', '.join(partial)}", err=True)
                sys.exit(exit_status(res.error) if is_interruption(res.error) else 1)
            figures[direction] = circle_figures(res.df, radius)
    gb = bidirectional_deviation([circle_samples(r.df) for r in runs.values()]) * 1e6
    summary = {
        "standard": "ISO 230-4 circular test (simplified: docs/metrics.md)",
        "diameter_mm": size_mm, "feed_mm_s": feed_mm_s,
        "contour": "off (--no-contour)" if no_contour else (picked.get(CONTOUR) or "the paper's"),
        # the other roles' options given (--learn): named as the option names them
        **{role(name).pick.flag: block for name, block in picked.items() if name != CONTOUR},
        "feed_profile": feed_profile, "laps": laps, "backend": backend,
        "cruise_deg": arc, "cruise_samples": used,
        **common.gains_record(gains), "set": common.parse_sets(sets),
        "F_um": {d: f["F_um"] for d, f in figures.items()},
        "G_um": {d: f["G_um"] for d, f in figures.items()},
        "Gb_um": gb,
        "F_max_um": {d: f["F_max_um"] for d, f in figures.items()},
        "F_min_um": {d: f["F_min_um"] for d, f in figures.items()},
        "lsc": {d: {k: v for k, v in f.items() if k.startswith("lsc")} for d, f in figures.items()},
        "metrics": {d: r.metrics for d, r in runs.items()},
    }
    from components.common.atomic import atomic_output

    out.mkdir(parents=True, exist_ok=True)
    paths = [res.write(out / f"{direction}.csv") for direction, res in runs.items()]
    plot_polar(runs, (0.0, 0.0), radius, out / "polar.png",
               {"F(ccw)": figures["ccw"]["F_um"], "G(ccw)": figures["ccw"]["G_um"],
                "G(cw)": figures["cw"]["G_um"], "G(b)": gb})
    plot_error_map(runs["ccw"], out / "error_map_ccw.png")
    with atomic_output(out / "circle_test.json") as tmp:  # last: the test is whole once it is there
        tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    click.echo(f"wrote {', '.join(str(p) for p in paths)}, {out / 'polar.png'}, "
               f"{out / 'circle_test.json'}")
    for d in ("ccw", "cw"):
        click.echo(f"{d:<4} F = {figures[d]['F_um']:+.4g} um   G = {figures[d]['G_um']:.4g} um")
    click.echo(f"G(b) = {gb:.4g} um")
