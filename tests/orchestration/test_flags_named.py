"""Every flag a message names exists where the user reads it (issue 30).

The strings of each command's function (and of the helpers of its module it calls) that
name a flag (``--[a-z-]+``) are collected from the source; each flag must be an option of
that command, or of the command the string names (``contouring tune --out``,
```trajectory --standard```). Across the whole package, every flag named anywhere must be
an option of some command, and so must every flag of the one table ``FLAGS`` the CLI words
library errors with.
"""

from __future__ import annotations

import ast
import functools
import inspect
import re
from pathlib import Path

import click

from orchestration.cli import COMMANDS, load_command
from orchestration.cli.common import FLAGS

ROOT = Path(__file__).resolve().parents[2]
FLAG = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")
#: ``contouring NAME`` or ```NAME`` naming another command before its flag.
OTHER = re.compile(r"(?:contouring |`)(" + "|".join(sorted(COMMANDS, key=len, reverse=True))
                   + r")(?: (build|validate|ports|container))?\b")
#: Flags every click command has.
CLICK = {"--help", "-h"}
#: Flags of other programs the sources name: git's (a subprocess argument) and Python's
#: configure (libcosim needs a Python built with it).
FOREIGN = {"--format", "--enable-shared"}


@functools.cache
def _commands() -> dict[str, click.Command]:
    out = {}
    for name in COMMANDS:
        cmd = load_command(name)
        if isinstance(cmd, click.Group):
            out.update({f"{name} {sub}": c for sub, c in cmd.commands.items()})
        out[name] = cmd
    return out


def _options(cmd: click.Command) -> set[str]:
    return {o for p in cmd.params for o in (*p.opts, *p.secondary_opts)} | CLICK


def _strings(node: ast.AST) -> list[str]:
    """String constants under ``node``, docstrings left out (they describe, not tell)."""
    docs = {id(n.body[0].value) for n in ast.walk(node)
            if isinstance(n, ast.FunctionDef | ast.ClassDef | ast.Module) and n.body
            and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    return [n.value for n in ast.walk(node) if isinstance(n, ast.Constant)
            and isinstance(n.value, str) and id(n) not in docs]


def _body(cmd: click.Command) -> list[ast.FunctionDef]:
    """The command's function and the functions of its module it calls (transitively)."""
    fn = inspect.unwrap(cmd.callback)
    tree = ast.parse(inspect.getsource(inspect.getmodule(fn)))
    funcs = {n.name: n for n in tree.body if isinstance(n, ast.FunctionDef)}
    seen: dict[str, ast.FunctionDef] = {}
    todo = [fn.__name__]
    while todo:
        name = todo.pop()
        if name in seen or name not in funcs:
            continue
        seen[name] = funcs[name]
        todo += [n.func.id for n in ast.walk(funcs[name])
                 if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)]
    return list(seen.values())


def _wrong(text: str, own: set[str], commands: dict[str, click.Command]) -> list[str]:
    """The flags ``text`` names that are not options where it points: the command a
    ``contouring NAME`` before the flag names, else ``own``."""
    wrong = []
    for match in FLAG.finditer(text):
        before = [m for m in OTHER.finditer(text, 0, match.start())
                  if not re.search(r"[;()`]", text[m.end():match.start()])]
        if before:
            name = " ".join(g for g in before[-1].groups() if g)
            where = _options(commands.get(name, commands[before[-1].group(1)]))
        else:
            where = own
        if match.group(1) not in where:
            wrong.append(match.group(1))
    return wrong


def test_each_command_names_only_its_own_flags():
    commands = _commands()
    wrong = []
    for name, cmd in commands.items():
        if isinstance(cmd, click.Group):
            continue
        own = _options(cmd)
        for func in _body(cmd):
            for text in _strings(func):
                wrong += [f"{name} ({func.name}): {flag} in {text[:70]!r}"
                          for flag in _wrong(text, own, commands)]
    assert wrong == []


def test_every_flag_named_anywhere_is_an_option_of_some_command():
    every = set().union(*(_options(c) for c in _commands().values()))
    wrong = []
    for pkg in ("orchestration", "trajectory", "components", "fmus"):
        for path in (ROOT / pkg).rglob("*.py"):
            for text in _strings(ast.parse(path.read_text(encoding="utf-8"))):
                wrong += [f"{path.relative_to(ROOT)}: {f}" for f in FLAG.findall(text)
                          if f not in every | FOREIGN]
    assert wrong == []
    assert set(FLAGS.values()) <= every, set(FLAGS.values()) - every


def test_the_checker_finds_a_wrong_flag():
    """The check itself: a message naming --contour-block (the flag run --ssp used to name)
    is caught, one naming another command's flag is read against that command."""
    commands = _commands()
    run = _options(commands["run"])
    assert _wrong("--contour-block cannot be combined with --ssp", run, commands) == \
        ["--contour-block"]
    assert _wrong("write it with contouring tune --out g.toml", run, commands) == []
    assert _wrong("see `trajectory --standard`", run, commands) == []
    assert _wrong("give contouring fmus build --fmu-dir", run, commands) == ["--fmu-dir"]
