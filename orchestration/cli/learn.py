"""``contouring learn``: learning control over repeated trials (ILC) or laps (RC).

A thin layer over :mod:`orchestration.learning` (``docs/learning.md``); lengths in the
printed table are in um.
"""

from __future__ import annotations

import json
from pathlib import Path

import click

from components.learning import MAX_TAPS
from orchestration.cli.common import (
    USER_ERRORS,
    check_files,
    checked_sets,
    contour_option,
    gains_option,
    gains_parameters,
    notes,
    parse_sets,
    user_error,
)
from trajectory.errors import TrajectoryError

#: The learning blocks (``--learn``): two between trials, one within a run.
LEARN_BLOCKS = ("IterativeLearning", "CrossCoupledILC", "RepetitiveControl")
#: The paper's experiments as references (``--paper``).
PAPER_REFERENCES = ("circle", "freeform")
#: The files of ``--out``.
TRIALS_CSV, LAPS_CSV, PLOT, SIGNAL = "trials.csv", "laps.csv", "error_vs_trial.png", "learned_{k}.csv"
#: The most trials one command runs (learning settles in about 10: docs/learning.md) and the
#: most samples of learned signal it writes in all (trials + 1 tables of the reference's
#: length: some 0.16 kB a sample, so at most about 0.8 GB), so that no input fills the disk.
MAX_TRIALS, MAX_TRIAL_SAMPLES = 100, 5_000_000


def _reference(reference: Path | None, standard: str | None, paper: str | None,
               size_mm: float | None, feed_mm_s: float, laps: int):
    """The table and its name from exactly one of the three sources."""
    given = [x for x in (reference, standard, paper) if x is not None]
    if len(given) != 1:
        raise click.UsageError("give exactly one of --reference, --standard and --paper")
    if paper is not None:
        from orchestration.experiments import EXPERIMENTS

        experiment = next(e for e in EXPERIMENTS if e.name == paper)
        return experiment.reference(), f"paper {paper}"
    if standard is not None:
        from orchestration.cli.trajectory import exact_reference

        table, _ = exact_reference(None, standard, size_mm=size_mm, feed_mm_s=feed_mm_s, laps=laps)
        return table, f"standard {standard}"
    from trajectory.table import ReferenceTable

    try:
        return ReferenceTable.read_csv(reference), str(reference)
    except (OSError, ValueError) as exc:
        raise click.BadParameter(str(exc), param_hint="--reference") from None


@click.command("learn")
@click.option("--reference", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              default=None, help="Reference table CSV (from `contouring trajectory`).")
@click.option("--standard", default=None, metavar="NAME[:key=value,...]",
              help="A standard contour (see `contouring shapes`), sampled exactly.")
@click.option("--paper", type=click.Choice(PAPER_REFERENCES), default=None,
              help="The reference of the paper's Experiment 1 (circle, 5 laps) or 2.")
@click.option("--size-mm", type=float, default=None, help="With --standard: its size [mm].")
@click.option("--feed-mm-s", type=float, default=15.0, show_default=True,
              help="With --standard: the feed [mm/s].")
@click.option("--laps", type=int, default=1, show_default=True, help="With --standard: laps.")
@click.option("--learn", "learn", type=click.Choice(LEARN_BLOCKS), required=True,
              help="The learning block (docs/learning.md).")
@contour_option
@gains_option
@click.option("--set", "sets", multiple=True, metavar="COMPONENT.PARAM=VALUE",
              help="Parameter value of the loop, e.g. Plant.M.x=0.35 (repeatable).")
@click.option("--trials", type=int, default=None,
              help="ILC: the number of learning trials after trial 0, the plain run (1 .. 100: "
                   "trials 0 .. N are run; at most 5 M samples of learned signal in all). RC: 1 "
                   "(one run, learning over its laps; the default).")
@click.option("--gain", type=float, default=None,
              help="Learning gain gamma [default: 0.7 ILC, 1.0 RC] (CrossCoupledILC: on e_n and e_t).")
@click.option("--gain-t", type=float, default=None,
              help="CrossCoupledILC: the gain on the tangential error e_t [default: half of "
                   "--gain's: e_t is not contour error].")
@click.option("--gain-first", type=float, default=1.0, show_default=True,
              help="ILC: the gain of the first update (u_0 = 0: nothing to keep yet); 0: --gain's.")
@click.option("--signal", type=click.Choice(["q", "q_true"]), default="q", show_default=True,
              help="ILC: the position the update reads: the encoder's q (what a machine has) or "
                   "the true position q_true (a simulation's privilege; issue 28's baseline).")
@click.option("--lead", type=click.IntRange(0, 50), default=0, show_default=True,
              help="Phase lead [samples].")
@click.option("--q-cutoff-hz", default="500", show_default=True, metavar="HZ|auto",
              help="ILC: the cutoff of Q (a Butterworth run forward and backward) [Hz]; auto: "
                   "the largest of 500, 300, 200, 100 Hz meeting docs/learning.md (L3) on the "
                   "nominal plant and the four corners.")
@click.option("--q-order", type=click.IntRange(1, 4), default=4, show_default=True,
              help="ILC: the order of Q's Butterworth (each pass).")
@click.option("--q-taps", type=click.IntRange(0, MAX_TAPS), default=46, show_default=True,
              help="RC: half-width m of the binomial FIR Q (2m+1 taps; 46: -3 dB at 276 Hz).")
@click.option("--q-on", type=click.Choice(["both", "increment"]), default="both", show_default=True,
              help="ILC: Q[u - L e] (both) or u - Q[L e] (increment, the issue's baseline).")
@click.option("--learned", type=click.Path(dir_okay=False, exists=True, path_type=Path),
              default=None, help="ILC: start from this learned table (learned_K.csv of an earlier "
                                 "run on the same reference).")
@click.option("--out", type=click.Path(file_okay=False, path_type=Path), required=True,
              help="Output folder: trials.csv (+ .json units), learned_K.csv, error_vs_trial.png.")
def learn_command(reference, standard, paper, size_mm, feed_mm_s, laps, learn, contour_block,
                  gains, sets, trials, gain, gain_t, gain_first, signal, lead, q_cutoff_hz,
                  q_order, q_taps, q_on, learned, out):
    """Learning control over repeated contours: ILC over trials, or RC over the laps of a run."""
    rc = learn == "RepetitiveControl"
    if rc and trials not in (None, 1):
        raise click.BadParameter("RepetitiveControl learns over the laps of one run: give 1 "
                                 "or leave it out", param_hint="--trials")
    if not rc and trials is None:
        raise click.UsageError(f"--learn {learn} needs --trials N (N >= 1)")
    if not rc and trials < 1:
        raise click.BadParameter(f"must be >= 1 (trial 0 is the plain run; 0 trials learn "
                                 f"nothing), got {trials}", param_hint="--trials")
    if not rc and trials > MAX_TRIALS:
        raise click.BadParameter(f"must be at most {MAX_TRIALS} (learning settles in about "
                                 f"10 trials; each writes its learned signal), got {trials}",
                                 param_hint="--trials")
    if gain_t is not None and learn != "CrossCoupledILC":
        raise click.UsageError("--gain-t is the cross-coupled block's tangential gain: give "
                               "--learn CrossCoupledILC")
    auto = q_cutoff_hz == "auto"
    try:
        q_cutoff = 500.0 if auto else float(q_cutoff_hz)
    except ValueError:
        raise click.BadParameter(f"a frequency in Hz or auto expected, got {q_cutoff_hz!r}",
                                 param_hint="--q-cutoff-hz") from None
    if rc and learned is not None:
        raise click.UsageError("--learned is a table of ILC trials; RepetitiveControl learns in the run")
    files = [TRIALS_CSV, TRIALS_CSV + ".json", PLOT, LAPS_CSV, LAPS_CSV + ".json"]
    check_files({"--reference": reference, "--gains": gains, "--learned": learned},
                {"--out": [out / f for f in files]}, {"--out": out})
    from components.parameters import ParameterError
    from orchestration.engines.prerun import RunError
    from orchestration.engines.slaves import SlaveError
    from orchestration.learning.ilc import LearningError

    table, name = _reference(reference, standard, paper, size_mm, feed_mm_s, laps)
    if not rc and (trials + 1) * len(table) > MAX_TRIAL_SAMPLES:
        raise click.BadParameter(
            f"{trials} trials of a {len(table)}-sample reference would write "
            f"{(trials + 1) * len(table):,} samples of learned signal, more than "
            f"{MAX_TRIAL_SAMPLES:,}: give at most {MAX_TRIAL_SAMPLES // len(table) - 1} trials",
            param_hint="--trials")
    parameters = {**gains_parameters(gains, contour_block), **parse_sets(sets)}
    blocks = None if contour_block is None else {"Contour": contour_block}
    _check_sets(parameters, blocks, rc)
    try:
        with notes():
            if rc:
                _repetitive(table, name, blocks, parameters, 1.0 if gain is None else gain,
                            lead, q_taps, out)
            else:
                g = 0.7 if gain is None else gain
                design = {"block": learn, "gamma": g, "gamma_n": g,
                          "gamma_t": 0.5 * g if gain_t is None else gain_t, "lead": lead,
                          "q_cutoff": q_cutoff, "q_order": q_order,
                          "filter_u": q_on == "both", "gamma_first": gain_first or None}
                _iterative(table, name, blocks, parameters, trials, design, signal, learned, out,
                           auto)
    except (LearningError, ParameterError, RunError, SlaveError) as exc:
        raise click.UsageError(str(exc)) from None
    except USER_ERRORS as exc:  # a file that cannot be read or written: one line
        raise user_error(exc, writing=out if isinstance(exc, OSError) else None) from None


def _check_sets(parameters: dict, blocks, rc: bool) -> None:
    """``--set`` (and the gains file's values) on the learning loop, refused before any work
    in one line naming ``--set`` (:func:`~orchestration.cli.common.checked_sets`, as
    ``tune`` checks them); the learning block's own settings are options, not
    ``Reference.*``."""
    given = [k for k in parameters if k.split(".", 1)[0] == "Reference"]
    if given:
        raise click.BadParameter(f"{given[0]}: the learning block is set by its options "
                                 f"(--gain, --lead, {'--q-taps' if rc else '--q-cutoff-hz'}), "
                                 f"not by --set", param_hint="--set")
    checked_sets(parameters, blocks)


def _write_table(df, path: Path, complete: bool) -> Path:
    """``df`` as CSV with its units and parameters in a JSON sidecar, ``.partial`` if not
    complete (:func:`components.common.atomic.atomic_output`)."""
    from components.common.atomic import atomic_output
    from orchestration.results import output_path

    target = output_path(path, complete)
    with atomic_output(target) as tmp:
        df.to_csv(tmp, index=False)
    with atomic_output(output_path(Path(f"{path}.json"), complete)) as tmp:
        tmp.write_text(json.dumps(dict(df.attrs), indent=2, default=str))
    return target


def _iterative(table, name, blocks, parameters, trials, given, signal, learned, out: Path,
               auto: bool = False) -> None:
    from orchestration.learning.convergence import convergence
    from orchestration.learning.ilc import LearningDesign, check_learned, shaped
    from orchestration.learning.trials import run_trials

    start = None
    if learned is not None:
        import pandas as pd

        from trajectory.table import ReferenceTable

        try:
            prior = ReferenceTable.read_csv(learned)
        except TrajectoryError as exc:
            raise click.BadParameter(f"{learned}: {exc}", param_hint="--learned") from None
        check_learned(prior, table, name)
        start = pd.DataFrame({a: prior.data[f"q_ref.{a}"] - table.data[f"q_ref.{a}"]
                              for a in ("x", "y")}).to_numpy()
    design = LearningDesign(**given)
    block = design.block
    if auto:
        from orchestration.learning.convergence import choose_cutoff

        design, _ = choose_cutoff(design, parameters, blocks)
        click.echo(f"(L3) Q cutoff {design.q_cutoff:g} Hz", err=True)
    check = convergence(design, parameters, blocks)
    click.echo(f"(L1) max |Q(1 - L T)| = {check['peak']:.4f} at {check['peak_hz']:.0f} Hz; "
               f"|Q| at 1 kHz = {check['q_at_1khz']:.4f}", err=True)
    if check["peak"] >= 1:
        raise click.UsageError(f"the design is not monotonically convergent on the linearized "
                               f"loop (docs/learning.md (L1)): peak {check['peak']:.6f} >= 1 at "
                               f"{check['peak_hz']:.0f} Hz")
    out.mkdir(parents=True, exist_ok=True)
    written = []

    def on_trial(k, row, u):
        path = out / SIGNAL.format(k=k)
        shaped(table, u, name).to_csv(path)  # whole or absent (ReferenceTable.to_csv)
        written.append(path)
        click.echo(f"trial {k}: mean |e_contour| {row['mean_abs_e_contour_um']:.4f} um, max "
                   f"{row['max_abs_e_contour_um']:.4f} um, noise {row['current_noise_A']:.4f} A",
                   err=True)

    try:
        result = run_trials(table, name, design, trials, blocks=blocks, parameters=parameters,
                            on_trial=on_trial, start=start, signal=signal)
        interrupted = None
    except KeyboardInterrupt as exc:  # the trials finished so far are kept
        result, interrupted = getattr(exc, "trials", None), exc
    if result is not None:
        df = result.table
        df.attrs.update({"reference": name, "learn": block, "parameters": parameters,
                         "trials_asked": trials, "signal": signal})
        complete = interrupted is None and result.complete and len(df) == trials + 1
        path = _write_table(df, out / TRIALS_CSV, complete)
        _plot(df, out / PLOT, complete)
        click.echo(df.round(4).to_string(index=False))
        click.echo(f"wrote {path}", err=True)
    if interrupted is not None:
        raise interrupted
    if result is not None and not result.complete:
        _stopped(f"trial {len(result.metrics)}", result.error)


def _stopped(what: str, error: str | None) -> None:
    """A run stopped early: an interruption exits 130/143 with one line, a failure 1."""
    from orchestration.engines.interrupts import exit_status, is_interruption

    if is_interruption(error):
        click.echo(f"{what}: {error}; the finished trials are kept, the rest marked partial",
                   err=True)
        raise SystemExit(exit_status(error))
    raise click.ClickException(f"{what} stopped: {error}")


def _plot(df, path: Path, complete: bool) -> None:
    """Mean and max |e_contour| [um] against the trial, log scale."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from orchestration.results import output_path
    from trajectory.plot import save_figure

    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogy(df["trial"], df["mean_abs_e_contour_um"], "o-", label="mean |e_contour|")
    ax.semilogy(df["trial"], df["max_abs_e_contour_um"], "s--", label="max |e_contour|")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("trial")
    ax.set_ylabel("contour error [um]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    save_figure(fig, output_path(path, complete))
    plt.close(fig)


def _repetitive(table, name, blocks, parameters, gain, lead, taps, out: Path) -> None:
    from orchestration.learning.convergence import repetitive_convergence
    from orchestration.learning.ilc import LearningError
    from orchestration.learning.repetitive import lap_period, run_repetitive

    try:
        period = lap_period(table)
    except LearningError as exc:  # named: which reference is not periodic
        raise LearningError(f"{name}: {exc}") from None
    check = repetitive_convergence(gain, lead, taps, parameters, blocks)
    click.echo(f"(L1) max |Q(1 - L T)| = {check['peak']:.4f} at {check['peak_hz']:.0f} Hz; "
               f"Q: -3 dB at {check['q_minus_3db_hz']:.0f} Hz, |Q| at 1 kHz = "
               f"{check['q_at_1khz']:.4f}; lap period {period * 1e3:.6g} ms", err=True)
    if check["peak"] >= 1:
        raise click.UsageError(f"the design is not monotonically convergent on the linearized "
                               f"loop (docs/learning.md (L1)): peak {check['peak']:.6f} >= 1")
    res, lap_table = run_repetitive(table, gain=gain, lead=lead, taps=taps, blocks=blocks,
                                    parameters=parameters, period=period)
    lap_table.attrs.update({"reference": name, "learn": "RepetitiveControl", "gain": gain,
                            "lead": lead, "taps": taps, "parameters": parameters})
    out.mkdir(parents=True, exist_ok=True)
    path = _write_table(lap_table, out / LAPS_CSV, res.complete)
    click.echo(lap_table.round(4).to_string(index=False))
    click.echo(f"wrote {path}", err=True)
    if not res.complete:
        _stopped("the run", res.error)
