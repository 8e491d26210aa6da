"""The package's import graph follows the method's data flow: no cycles, no import upwards.

The graph is read from the source (``ast``): every ``import`` of a ``mixedtraffic`` module, at
module level, inside a function or under ``if TYPE_CHECKING:`` (an import for annotations only
still ties a stage to the one it names, so it counts like any other).
"""

from __future__ import annotations

import ast
import importlib
from fnmatch import fnmatch
from pathlib import Path

import pytest

import mixedtraffic

PACKAGE = Path(mixedtraffic.__file__).parent

LAYERS: tuple[tuple[str, ...], ...] = (
    # vocabulary and data every stage reads; the human drivers and the road
    ("_version", "gym_ids", "actions", "validation", "scene", "traffic", "traffic.behaviours",
     "traffic.road"),
    # the stages of the method: scenarios and the exact speed-ups, observations, rewards, the mask
    # (and its wrapper), scripted policies
    ("traffic.scenarios", "traffic.scenarios.*", "sim", "sim.*", "observations", "observations.*",
     "rewards", "rewards.*", "safety", "safety.*", "policies", "policies.*"),
    ("env", "env.*"),  # the env
    # learner, training and PettingZoo views; evaluation (the driver classifier included)
    ("views", "views.*", "evaluation", "evaluation.*"),
    ("learning", "learning.*"),  # SafeDQN, replay, semi-sequential training, checkpoints
    ("viz", "viz.*", "experiments", "experiments.*", "checkpoints"),  # what reads rollouts and runs
    ("", "cli", "cli.*"),  # the package's front door and the command line
)  # fmt: skip


def _modules() -> dict[str, Path]:
    modules = {}
    for path in PACKAGE.rglob("*.py"):
        parts = path.relative_to(PACKAGE).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        modules[name] = path
    return modules


def _imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports (relative names; "" is the package itself)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(tree):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: from the module's package, one level up per extra dot
                parts = ["mixedtraffic", *package.split(".")] if package else ["mixedtraffic"]
                base = ".".join(parts[: len(parts) - (node.level - 1)])
                module = f"{base}.{node.module}" if node.module else base
            else:
                module = node.module or ""
            targets = [f"{module}.{a.name}" for a in node.names]
            targets = [t if _short(t) in modules else module for t in targets]
        for target in targets:
            short = _short(target)
            while short is not None and short not in modules:
                short = short.rpartition(".")[0] if "." in short else ("" if short else None)
            if (
                short is not None
                and short != name
                and (target == "mixedtraffic" or target.startswith("mixedtraffic."))
            ):
                found.add(short)
    return found


def _short(target: str) -> str | None:
    if target == "mixedtraffic":
        return ""
    if target.startswith("mixedtraffic."):
        return target[len("mixedtraffic.") :]
    return None


def _layer(name: str) -> int:
    """The layer of a module ("" is the package's ``__init__``)."""
    for rank, patterns in enumerate(LAYERS):
        if any(fnmatch(name, pattern) for pattern in patterns):
            return rank
    raise AssertionError(f"module {name!r} has no layer in tests/test_architecture.py; place it")


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def test_every_module_has_a_layer() -> None:
    for name in _modules():
        _layer(name)


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` (its modules in order, the first repeated at the end), or
    None."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for child in sorted(graph[node]):
            if state.get(child) == 1:
                return path[path.index(child) :] + [child]
            if child not in state and (found := visit(child)) is not None:
                return found
        path.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)) is not None:
            return found
    return None


def test_the_import_graph_has_no_cycle() -> None:
    cycle = _cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(n or "mixedtraffic" for n in cycle or [])


def test_no_module_imports_a_later_stage() -> None:
    """Not even for annotations (``if TYPE_CHECKING:``)."""
    upward = _upward(_graph())
    assert not upward, "\n".join(upward)


def _upward(graph: dict[str, set[str]]) -> list[str]:
    return [
        f"{name or 'mixedtraffic'} (layer {_layer(name)}) imports {target or 'mixedtraffic'} "
        f"(layer {_layer(target)})"
        for name, targets in sorted(graph.items())
        for target in sorted(targets)
        if _layer(target) > _layer(name)
    ]


def test_the_checker_sees_an_upward_import_and_a_cycle(tmp_path: Path) -> None:
    """The checks above can fail: a module importing the CLI (in a function, or for annotations
    only), and a pair importing each other."""
    modules = {
        "scene": tmp_path / "scene.py",
        "cli": tmp_path / "cli.py",
        "env": tmp_path / "env.py",
    }
    modules["scene"].write_text("def f():\n    from mixedtraffic.cli import main\n")
    modules["cli"].write_text("from mixedtraffic import scene\n")
    modules["env"].write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from mixedtraffic import cli\n"
    )
    graph = {name: _imports(name, path, modules) for name, path in modules.items()}
    assert graph == {"scene": {"cli"}, "cli": {"scene"}, "env": {"cli"}}
    assert _upward(graph) == [
        "env (layer 2) imports cli (layer 6)",
        "scene (layer 0) imports cli (layer 6)",
    ]
    assert _cycle(graph) == ["cli", "scene", "cli"]
    assert _cycle({"scene": set(), "env": {"scene"}}) is None


@pytest.mark.parametrize(
    "module",
    sorted(
        f"mixedtraffic.{name}" if name else "mixedtraffic"
        for name, path in _modules().items()
        if "__all__" in path.read_text()
    ),
)
def test_every_public_name_is_importable(module: str) -> None:
    imported = importlib.import_module(module)
    missing = [name for name in imported.__all__ if not hasattr(imported, name)]
    assert not missing, f"{module}.__all__ names {missing}, which it does not define"


def test_every_module_name_is_used_once() -> None:
    """One meaning per name: no two modules or packages share a name (the ``cli`` modules, named
    after the stage they drive, aside)."""
    homes: dict[str, list[str]] = {}
    for name in _modules():
        if name and not name.startswith("cli."):
            homes.setdefault(name.rpartition(".")[2], []).append(name)
    shared = {short: names for short, names in homes.items() if len(names) > 1}
    assert not shared, f"module names used twice: {shared}"
