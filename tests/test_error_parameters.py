"""Library errors name parameters, the CLI names its flags (issue 17 item 6).

The library's messages say ``feed``, ``sample_time``, ``overwrite``; the error carries
them in ``parameters``; ``orchestration.cli.common.flagged`` words the message with the
flags of the one table ``FLAGS``."""

from __future__ import annotations

import ast
import pickle
import re
from pathlib import Path

import pytest

from orchestration.cli.common import FLAGS, flagged

ROOT = Path(__file__).resolve().parents[1]
#: The library modules whose messages must not name CLI flags.
LIBRARY = ["trajectory/pipeline.py", "trajectory/acquisition.py", "orchestration/run.py",
           "fmus/build.py", "orchestration/sweep/execution.py", "orchestration/sweep/cluster.py",
           "orchestration/sweep/results_file.py", "orchestration/engines/run_description.py",
           *(str(p.relative_to(ROOT)) for p in sorted((ROOT / "orchestration" / "interop").glob("ssp*.py")))]
FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]+")


@pytest.mark.parametrize("module", LIBRARY)
def test_library_messages_name_no_cli_flag(module):
    tree = ast.parse((ROOT / module).read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        is_warning = (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                      and node.func.attr == "warn")
        if not (isinstance(node, ast.Raise) or is_warning):
            continue
        for leaf in ast.walk(node):
            if isinstance(leaf, ast.Constant) and isinstance(leaf.value, str):
                assert not FLAG.search(leaf.value), f"{module}:{leaf.lineno}: {leaf.value!r}"


def test_the_library_says_parameters_and_the_cli_maps_them():
    from orchestration.run import RunError, check_reference
    from trajectory.table import ReferenceTable

    table = ReferenceTable.parse("t,s,q_ref.x,q_ref.y,v_ref.x,v_ref.y,a_ref.x,a_ref.y\n"
                                 "0,0,0,0,0,0,0,0\n0.001,0,0,0,0,0,0,0\n", "t")
    with pytest.raises(RunError) as info:
        check_reference(table, 1e-4)
    exc = info.value
    assert exc.parameters == ("sample_time",)
    assert "regenerate the table with sample_time 0.0001" in str(exc)
    assert "regenerate the table with --sample-time-s 0.0001" in flagged(exc)


def test_flagged_replaces_whole_names_only():
    exc = ValueError("raise feed or sample_time; the feed.x and feeds stay; lower size or laps.")
    exc.parameters = ("feed", "sample_time", "size", "laps")
    assert flagged(exc) == ("raise --feed-mm-s or --sample-time-s; the feed.x and feeds stay; "
                            "lower --size-mm or --laps.")
    assert flagged(ValueError("feed")) == "feed"  # nothing listed: nothing replaced
    assert all(flag.startswith("--") for flag in FLAGS.values())


def _library_exceptions() -> dict[str, type]:
    """Every exception class (not warnings) defined in a module of the four packages, found
    by importing each module; the CLI's own ``click`` errors are not library errors."""
    import importlib

    found = {}
    for pkg in ("components", "fmus", "trajectory", "orchestration"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            if name.startswith("orchestration.cli") or parts[-1] == "__main__":
                continue  # the CLI's errors are click's; a __main__ runs when imported
            module = importlib.import_module(name)
            for obj in vars(module).values():
                if (isinstance(obj, type) and issubclass(obj, BaseException)
                        and not issubclass(obj, Warning) and obj.__module__ == name):
                    found[f"{name}.{obj.__qualname__}"] = obj
    return found


def test_every_library_error_has_the_root_and_carries_parameters():
    import inspect

    from components.common.errors import ContouringError

    found = _library_exceptions()
    # the four that carried none before (issue 26), and the walk reached every package
    for name in ("orchestration.engines.master.MasterError", "orchestration.engines.slaves.SlaveError",
                 "components.parameters.ParameterError", "orchestration.system.SystemDescriptionError",
                 "fmus.description.BuildError", "trajectory.errors.TableError"):
        assert name in found
    assert len(found) >= 30
    rootless = [n for n, cls in found.items() if not issubclass(cls, ContouringError)]
    assert rootless == []
    for name, cls in found.items():
        try:  # those made from one message: the message word for word, no parameters
            inspect.signature(cls).bind("bad x")
        except TypeError:
            continue
        exc = cls("bad x")
        assert (str(exc), exc.parameters) == ("bad x", ()), name
        named = cls("raise x", parameters=["x"])
        assert (str(named), named.parameters) == ("raise x", ("x",)), name
        back = pickle.loads(pickle.dumps(named))  # from a Dask worker
        assert (type(back), str(back), back.parameters) == (cls, "raise x", ("x",)), name


def test_the_root_keeps_the_built_in_classes_callers_catch():
    from components.parameters import ParameterError
    from orchestration.engines.master import MasterError
    from orchestration.engines.slaves import SlaveError

    assert issubclass(MasterError, ValueError) and issubclass(ParameterError, ValueError)
    assert issubclass(SlaveError, RuntimeError) and not issubclass(SlaveError, ValueError)
