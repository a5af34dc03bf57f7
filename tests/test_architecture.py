"""The module graph of the project: no import cycle (``docs/design.md``).

Module-level imports only: an import inside a function runs when the function does, and
the command line imports what a command needs when it needs it.
"""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("components", "fmus", "trajectory", "orchestration")


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _graph() -> dict[str, set[str]]:
    files = {_module_name(p): p for pkg in PACKAGES for p in (ROOT / pkg).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        deps: set[str] = set()
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            if isinstance(node, ast.ImportFrom) and node.module:
                # ``from pkg import submodule`` needs the submodule, not pkg's __init__ done
                subs = [f"{node.module}.{a.name}" for a in node.names]
                targets = [t for t in subs if t in files]
                if len(targets) < len(subs):  # a name defined in the module itself
                    targets.append(node.module)
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            deps.update(t for t in targets if t in files and t != name)
        graph[name] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    state: dict[str, int] = {}
    found: list[list[str]] = []

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        stack.append(node)
        for dep in sorted(graph[node]):
            if state.get(dep) == 1:
                found.append([*stack[stack.index(dep):], dep])
            elif dep not in state:
                visit(dep, stack)
        stack.pop()
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [])
    return found


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_itself_back():
    graph = _graph()
    assert "orchestration.engines.master" in graph  # the walk found the sub-packages
    assert _cycles(graph) == []


#: Who may import whom (``docs/design.md``, "Layout"): a module of the package on the left
#: imports only modules under the prefixes on the right (and the standard library and
#: third-party packages).  Every import counts, a lazy one inside a function too; only
#: the annotations' ``if TYPE_CHECKING:`` imports are exempt.  The most specific
#: package wins (``orchestration.engines`` before ``orchestration``).
LAYERS: dict[str, tuple[str, ...]] = {
    # the bottom layer: standard library only, importable by every package
    "components.common": ("components.common",),
    "components": ("components",),
    "fmus": ("fmus", "components"),
    "trajectory": ("trajectory", "components.table", "components.common"),
    "orchestration.metric_keys": (),
    "orchestration.system": ("components",),
    "orchestration.results": ("orchestration.metric_keys", "orchestration.results",
                              "components", "trajectory.table",
                              "trajectory.plot"),
    "orchestration.limits": ("components",),
    "orchestration.engines": ("orchestration.metric_keys", "orchestration.engines", "orchestration.system",
                              "orchestration.results", "components",
                              "fmus", "trajectory.table", "trajectory.errors", "trajectory.circle"),
    "orchestration.run": ("orchestration.metric_keys", "orchestration.engines", "orchestration.system",
                          "orchestration.results", "components", "trajectory.table"),
    "orchestration.interop": ("orchestration.metric_keys", "orchestration.interop", "orchestration.engines",
                              "orchestration.system", "orchestration.results",
                              "orchestration.run", "components", "fmus",
                              "trajectory"),
    "orchestration.experiments": ("orchestration.metric_keys", "orchestration.experiments",
                                  "orchestration.run",
                                  "orchestration.engines", "orchestration.system",
                                  "orchestration.results", "components",
                                  "trajectory"),
    "orchestration.sweep": ("orchestration.metric_keys", "orchestration.sweep",
                            "orchestration.tuning.gains", "orchestration.experiments",
                            "orchestration.run", "orchestration.engines", "orchestration.system",
                            "orchestration.results", "components", "fmus",
                            "trajectory"),
    "orchestration.tuning": ("orchestration.tuning", "orchestration.experiments",
                             "orchestration.engines", "orchestration.system",
                             "orchestration.results", "components",
                             "trajectory"),
    # the gains file: read by the CLI, sweeps and the FMU build; its check of the gains
    # (lazily, when a run takes them) asks the tune which gains a block has and the blocks'
    # own parameter checks
    "orchestration.tuning.gains": ("orchestration.tuning.tune",
                                   "orchestration.engines.slaves", "components.parameters",
                                   "components.common"),
    # the benchmark: the tuning's constraints and gains files over the batch backend; its
    # learning entries (issue 28) over orchestration.learning
    "orchestration.benchmark": ("orchestration.benchmark", "orchestration.metric_keys",
                                "orchestration.learning",
                                "orchestration.tuning", "orchestration.run",
                                "orchestration.experiments", "orchestration.limits",
                                "orchestration.engines", "orchestration.system",
                                "orchestration.results", "components",
                                "trajectory"),
    # learning control (docs/learning.md): trials over run, the loop model from the tuning's
    # linearization, the noise measure of its constraints
    "orchestration.learning": ("orchestration.metric_keys", "orchestration.learning",
                               "orchestration.tuning", "orchestration.run",
                               "orchestration.experiments", "orchestration.engines",
                               "orchestration.system", "orchestration.results",
                               "components", "trajectory"),
    "orchestration.cli": ("orchestration", "components", "fmus", "trajectory"),
    "orchestration": ("orchestration.data",),  # the package's __init__
}


def _layer(module: str) -> str:
    return max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)


def _imports(path: Path) -> list[str]:
    """The project modules ``path`` imports, lazy ones too, not those under TYPE_CHECKING."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = {id(n) for node in ast.walk(tree)
            if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING"
            for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            # ``from components import table``: the submodule table
            base = ROOT.joinpath(*node.module.split("."))
            out += [f"{node.module}.{a.name}" if (base / f"{a.name}.py").exists() else node.module
                    for a in node.names]
    return [m for m in out if m.split(".")[0] in PACKAGES]


def test_every_module_imports_only_the_layers_below_it():
    broken = []
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            module = _module_name(path)
            allowed = LAYERS[_layer(module)]
            for name in _imports(path):
                if not any(name == a or name.startswith(a + ".") for a in allowed):
                    broken.append(f"{module} imports {name}")
    assert broken == []


def test_the_layer_rule_catches_an_engine_importing_run(tmp_path):
    # the rule itself, on a module written to break it
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from orchestration.run import run\n")
    allowed = LAYERS[_layer("orchestration.engines.bad")]
    assert [n for n in _imports(bad)
            if not any(n == a or n.startswith(a + ".") for a in allowed)] == ["orchestration.run"]


def test_the_bottom_layer_imports_the_standard_library_only():
    import sys

    outside = []
    for path in sorted((ROOT / "components" / "common").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module] if isinstance(node, ast.ImportFrom) and node.module else [])
            outside += [f"{path.name}: {n}" for n in names
                        if n.split(".")[0] not in sys.stdlib_module_names
                        and not n.startswith("components.common")]
    assert outside == []
