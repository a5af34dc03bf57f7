"""What every ``contouring`` command shares: ``--set`` parsing, the user-error types, the
output check and the flag of each library parameter.

A user mistake (one of :data:`USER_ERRORS`) becomes a click error message, never a
traceback; each command adds the errors of its own domain. Every command calls
:func:`check_files` with its inputs and outputs before anything runs.
"""

from __future__ import annotations

import contextlib
import functools
import re
import warnings
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path

import click

from components.catalogue import for_role
from components.catalogue import spec as block_spec
from components.common.atomic import OutputError, Paths, check_outputs
from components.parameters import ParameterError
from components.roles import CONTOUR, PICKED, REFERENCE, Role, role
from orchestration.engines.slaves import ParameterWarning
from orchestration.system import (
    NO_BLOCK,
    PAPER_BLOCKS,
    SystemDescriptionError,
    SystemNote,
    played_parameters,
)
from trajectory.errors import TrajectoryError

#: The flag of each library parameter (issue 17 item 6): library errors name parameters
#: by their Python names and list them in ``exc.parameters``; :func:`flagged` words the
#: message with the flags the user typed. One table for every command.
FLAGS = {
    # trajectory
    "size": "--size-mm", "pixel_size": "--um-per-px", "harmonics": "--harmonics",
    "feed": "--feed-mm-s", "method": "--method", "direction": "--direction", "laps": "--laps",
    "polarity": "--shape", "threshold": "--threshold", "blur_sigma_px": "--blur-px",
    "sample_time": "--sample-time-s", "max_accel": "--max-accel", "max_jerk": "--max-jerk",
    "standard": "--standard", "feed_profile": "--feed-profile", "axis_accel": "--axis-accel",
    "axis_jerk": "--axis-jerk", "corner_tolerance": "--corner-tolerance-mm",
    "open_path": "--open", "rapids": "--rapids",
    # run, paper, sweep, export-ssp, fmus
    "reference": "--reference", "fmu_dir": "--fmu-dir", "out": "--out", "out_dir": "--out",
    "plot": "--plot", "overwrite": "--overwrite", "engine": "--engine", "order": "--order",
    "open_inputs": "--open-input", "v_ahead": "--v-ahead", "a_ahead": "--a-ahead",
    "resume": "--resume", "scheduler": "--scheduler",
}


def flagged(exc: BaseException, words: Mapping[str, str] | None = None) -> str:
    """The message of ``exc`` with each parameter it names (``exc.parameters``) replaced by
    its flag (:data:`FLAGS`): ``raise feed`` -> ``raise --feed-mm-s``; a flag the running
    command does not have (``circle-test`` has no ``--sample-time-s``) is not named, the
    parameter keeps its name.  ``words`` replaces a parameter by other words instead (a
    G-code program's feed is its F words, not ``--feed-mm-s``)."""
    text = str(exc)
    ctx = click.get_current_context(silent=True)
    own = None if ctx is None else {o for p in ctx.command.params for o in p.opts}
    for name in getattr(exc, "parameters", ()) or ():
        if words is not None and name in words:
            instead = words[name]
        elif name in FLAGS and (own is None or FLAGS[name] in own):
            instead = FLAGS[name]
        else:
            continue
        text = re.sub(rf"(?<![\w.\-]){re.escape(name)}(?![\w\-]|\.\w)", instead, text)
    return text


#: Errors that mean the user gave a bad input, common to every command.
USER_ERRORS: tuple[type[Exception], ...] = (
    SystemDescriptionError, ParameterError, TrajectoryError, OSError,
)


def check_workers(scheduler: str | None, workers: int | None, gains: str) -> None:
    """``--scheduler`` and ``--workers`` (a local cluster's size) together are a usage
    error; more workers than CPUs gets a note (``gains``: what would gain nothing)."""
    import os

    if scheduler is not None and workers is not None:
        raise click.UsageError("--workers sizes the local cluster; with --scheduler the cluster "
                               "has its own workers")
    if workers is not None and workers > (os.cpu_count() or 1):
        click.echo(f"note: --workers {workers} is more than the {os.cpu_count()} CPUs here: the "
                   f"workers share them, each run takes longer and {gains} gains nothing",
                   err=True)


def parse_sets(values: tuple[str, ...]) -> dict[str, str]:
    """``("Plant.M.x=0.35", ...)`` -> ``{"Plant.M.x": "0.35"}`` (types come from the system).

    A parameter given twice is refused: with "last wins" a typo in a long command line
    would pass unnoticed.
    """
    out: dict[str, str] = {}
    for item in values:
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or "." not in key or not value:
            raise click.BadParameter(f"{item!r} is not COMPONENT.PARAM=VALUE", param_hint="--set")
        if key in out:
            raise click.BadParameter(f"{key} is given twice ({out[key]} and {value}); give it once",
                                     param_hint="--set")
        out[key] = value
    return out


def checked_sets(sets: Mapping[str, object], blocks: Mapping[str, str] | None = None):
    """The paper's loop of ``blocks`` with ``sets`` (``--set``, a gains file's values) by
    the blocks' own checks, before any work (a far-fetched value is noted); a bad one is
    refused in one line naming ``--set``.  Returns the :class:`~orchestration.system.System`."""
    from orchestration.engines.slaves import check_parameters
    from orchestration.system import paper_system

    try:
        system = paper_system(True, blocks=blocks).with_parameters(sets)
        with notes():
            check_parameters(system.components)
    except (SystemDescriptionError, ParameterError) as exc:
        raise click.BadParameter(str(exc), param_hint="--set") from None
    return system


def plot_suffix(ctx: click.Context, param: click.Parameter, value):
    """Click callback of a ``--plot PATH`` option: refuse, before any work, a file name whose
    suffix matplotlib cannot write (a usage error, exit 2)."""
    if value is None:
        return value
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    suffix = value.suffix.lstrip(".").lower()
    if suffix not in formats:
        raise click.BadParameter(f"{value} must end in one of .png, .pdf, .svg ... "
                                 f"(got {value.suffix or 'no suffix'!r})")
    return value


def user_error(exc: Exception, writing: object = None) -> click.ClickException:
    """The one-line click error for a user mistake.

    A disk error (``OSError``) says ``cannot write <writing>: <cause>`` when ``writing``
    (the file the user asked for, not its temporary name) is given, else ``<file>: <cause>``.
    """
    if isinstance(exc, OSError) and exc.strerror:
        if writing is not None:
            return click.ClickException(f"cannot write {writing}: {exc.strerror}")
        return click.ClickException(f"{exc.filename or 'file'}: {exc.strerror}")
    return click.ClickException(flagged(exc))


#: The notes said during the command (one_line_warnings starts it empty): a note is said
#: once, whether :func:`notes` collects it or it reaches :func:`_one_line` (the batch of a
#: tune warns in every run of the same thing a check said before).
_SAID: set[str] = set()


def _note_categories(categories: tuple[type[Warning], ...]) -> tuple[type[Warning], ...]:
    return (*(categories or (ParameterWarning,)), SystemNote)


@contextlib.contextmanager
def notes(*categories: type[Warning]) -> Iterator[None]:
    """Print the warnings of ``categories`` (default: parameter warnings) and every
    :class:`~orchestration.system.SystemNote` as ``note:`` lines, each once."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            said = set()
            for warning in caught:
                if str(warning.message) in said:  # several runs (paper's four) warn alike: said once
                    continue
                said.add(str(warning.message))
                if issubclass(warning.category, _note_categories(categories)):
                    if str(warning.message) not in _SAID:
                        click.echo(f"note: {flagged(warning.message)}", err=True)
                    _SAID.add(str(warning.message))
                else:
                    warnings.warn_explicit(warning.message, warning.category, warning.filename,
                                           warning.lineno)


def check_files(inputs: Mapping[str, Paths], outputs: Mapping[str, Paths],
                folders: Mapping[str, Path | None] | None = None) -> None:
    """:func:`components.common.atomic.check_outputs` for a command: an output that is one of
    its inputs or another of its outputs (the same file, not only the same spelling), or
    that is not a regular file (``/dev/null``, a FIFO), is a usage error (exit 2, one line)
    before anything runs.

    The keys are the flags (``--out``, ``--plot``, ``IMAGE``); give every file a flag may
    write: a CSV with its sidecar and the ``.partial`` names of both
    (:func:`orchestration.results.result_files`); ``folders`` are output folders (an
    existing one must be a directory).
    """
    try:
        check_outputs(inputs, outputs, folders)
    except OutputError as exc:
        raise click.UsageError(str(exc)) from exc


def _one_line(message, category, filename, lineno, file=None, line=None) -> None:
    """``warnings.showwarning`` for the CLI: ``warning: <message>`` on one line, without
    Python's ``file:line: Category`` prefix and the source line after it; a note
    (:func:`notes`' categories) as ``note:``, once."""
    if issubclass(category, _note_categories(())):
        if str(message) not in _SAID:
            click.echo(f"note: {' '.join(flagged(message).split())}", err=True)
        _SAID.add(str(message))
        return
    text = " ".join(flagged(message).split())
    click.echo(f"warning: {text}", err=True)


@contextlib.contextmanager
def one_line_warnings() -> Iterator[None]:
    """Within the block every Python warning is printed as one line (:func:`_one_line`);
    no note said yet."""
    previous = warnings.showwarning
    warnings.showwarning = _one_line
    _SAID.clear()
    try:
        yield
    finally:
        warnings.showwarning = previous


#: The ``contouring run`` options that declare the system (an SSP declares it itself):
#: every option made with :func:`system_option` is listed here as it is made.
SYSTEM_OPTIONS: list[str] = []


def system_option(*decls: str, **attrs):
    """A click option that declares the system (blocks, parameters, backend, look-ahead):
    ``contouring run --ssp`` refuses it, since the SSP declares the system itself."""
    option = click.option(*decls, **attrs)
    name = click.Option(decls, **{k: v for k, v in attrs.items() if k in ("is_flag",)}).name
    if name not in SYSTEM_OPTIONS:
        SYSTEM_OPTIONS.append(name)
    return option


def role_choices(r: Role) -> tuple[str, ...]:
    """The names ``--<flag>`` offers for role ``r`` (:class:`components.roles.Pick`): the
    catalogue's blocks for the role (only those that read the loop unless the pick takes
    sources), and ``none``."""
    names = [n for n in for_role(r.name) if r.pick.sources or block_spec(n).inputs]
    return (*names, NO_BLOCK)


def role_dest(r: Role) -> str:
    """The keyword click gives ``--<flag>`` of role ``r`` under (``contour_block``)."""
    return f"{r.pick.flag.replace('-', '_')}_block"


def role_options_for(roles: Sequence[Role]):
    """A decorator adding ``--<flag> NAME|none`` for each role of ``roles`` (each with its
    :class:`~components.roles.Pick`), made from the role table; the command receives them
    as one keyword, ``picked``: role name -> the name given, for each option given
    (``{"Contour": "none", "Reference": "RepetitiveControl"}``), ready for ``blocks=``."""

    def decorate(func):
        @functools.wraps(func)
        def command(*args, **kwargs):
            given = {r.name: kwargs.pop(role_dest(r)) for r in roles}
            return func(*args, picked={k: v for k, v in given.items() if v is not None},
                        **kwargs)

        for r in reversed(roles):
            command = system_option(f"--{r.pick.flag}", role_dest(r),
                                    type=click.Choice(role_choices(r)), default=None,
                                    help=r.pick.help)(command)
        return command

    return decorate


#: ``--contour NAME|none``, ``--learn NAME|none``: the block of each role the user picks
#: (:data:`components.roles.PICKED`), the same options on ``run``, ``paper``,
#: ``circle-test``, ``export-ssp`` and ``fmus container``.
role_options = role_options_for(PICKED)


#: ``--contour NAME|none`` alone, its value as ``contour_block``: for ``contouring learn``,
#: whose ``--learn`` picks among its own learning designs (trials, not a block of the loop).
_CONTOUR = role(CONTOUR)
contour_option = system_option(f"--{_CONTOUR.pick.flag}", role_dest(_CONTOUR),
                               type=click.Choice(role_choices(_CONTOUR)), default=None,
                               help=_CONTOUR.pick.help)


def loop_choice(picked: Mapping[str, str], no_contour: bool) -> dict:
    """The options of :func:`role_options` (``picked``) and ``--no-contour`` as the keyword
    arguments ``contour`` and ``blocks`` of :func:`orchestration.run.run` (and the
    exports)."""
    if no_contour and picked.get(CONTOUR) == NO_BLOCK:
        raise click.UsageError(f"--no-contour keeps the contour block in the loop with its "
                               f"current off; --{role(CONTOUR).pick.flag} {NO_BLOCK} removes it: "
                               f"give one")
    return {"contour": not no_contour, "blocks": dict(picked) or None}


def played(picked: Mapping[str, str], reference: Path, v_ahead: float, a_ahead: float,
           table=None) -> dict:
    """The parameters a block picked for the Reference role takes from the run
    (:func:`orchestration.system.played_parameters`): its table the reference CSV
    ``reference`` (``table``: that table, read from it when not given); nothing with the
    role left to the feed.  A reference it cannot play is a usage error naming the option."""
    if picked.get(REFERENCE) in (None, NO_BLOCK):
        return {}
    if table is None:
        from trajectory.table import ReferenceTable

        table = ReferenceTable.read_csv(reference)
    try:
        return played_parameters(picked, table, reference, v_ahead, a_ahead)
    except SystemDescriptionError as exc:
        raise click.UsageError(f"--{role(REFERENCE).pick.flag} {picked[REFERENCE]}: "
                               f"{flagged(exc)}") from None


class Refused(click.ClickException):
    """A request refused before anything runs: one line, exit status 2 (click's usage status)."""

    exit_code = 2


def _gains_file(ctx: click.Context, param: click.Parameter, value):
    """Click callback of ``--gains``: a block's name (or ``none``) is its shipped gains
    file, anything else a path that must be there
    (:func:`orchestration.tuning.gains.resolve`); a usage error otherwise."""
    if value is None:
        return None
    from orchestration.tuning.gains import GainsError, resolve

    try:
        return resolve(value)
    except GainsError as exc:
        raise click.BadParameter(str(exc)) from None


#: The help of every ``--gains`` option.
GAINS_HELP = ("Gains file of `contouring tune` (TOML), or a block's name (or none) for the "
              "project's tuned gains of it")


def gains_option_for(help_text: str):
    """A ``--gains FILE|NAME`` option (:func:`_gains_file`) with ``help_text`` after
    :data:`GAINS_HELP`."""
    return click.option("--gains", "gains", type=click.Path(dir_okay=False, path_type=Path),
                        default=None, callback=_gains_file, metavar="FILE|NAME",
                        help=f"{GAINS_HELP}: {help_text}")


#: ``--gains FILE|NAME``: a gains file of ``contouring tune`` (its parameter values applied
#: before any ``--set``), on ``run`` and ``paper``.
gains_option = system_option(
    "--gains", "gains", type=click.Path(dir_okay=False, path_type=Path), default=None,
    callback=_gains_file, metavar="FILE|NAME",
    help=f"{GAINS_HELP}: its gains applied before any --set; refused when made for another "
         f"block than the run's, or holding anything but that block's gains.")


def gains_parameters(path: Path | None, contour_block: str | None,
                     baseline_too: bool = False, uses: str = "the run uses") -> dict:
    """The parameter values of the gains file ``path`` for a loop whose contour role holds
    ``contour_block`` (``None``: the paper's block); ``baseline_too`` also accepts a file
    of the acceleration controller alone (its Kp, Kv apply to every run of ``paper``);
    ``uses`` words a refusal (:func:`orchestration.tuning.gains.parameters_for`: only the
    block's gains, each checked; a note for an unfinished tune's file or a far-fetched
    value)."""
    if path is None:
        return {}
    from orchestration.tuning.gains import NO_BLOCK as BASELINE
    from orchestration.tuning.gains import GainsError, GainsWarning, parameters_for, read

    block = contour_block or PAPER_BLOCKS[CONTOUR]
    try:
        with notes(GainsWarning):  # a far-fetched value's ParameterWarning: the caller's notes()
            if baseline_too and read(path).tune.block == BASELINE:
                return parameters_for(path, BASELINE)
            return parameters_for(path, block, uses)
    except GainsError as exc:
        raise Refused(str(exc)) from None


def gains_record(path: Path | None) -> dict:
    """What a run's sidecar records of ``--gains`` (``{"gains_file": {path, sha256}}``),
    nothing without it."""
    if path is None:
        return {}
    from orchestration.tuning.gains import record

    return {"gains_file": record(path)}
