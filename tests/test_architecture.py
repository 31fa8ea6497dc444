"""The house rules of docs/architecture.md, read from the code's own imports: plugins use only the public API,
the core never reaches into the simulator or a plugin, no two modules import each other, and no layer imports
one above it."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE_FLOORS: list[tuple[str, ...]] = [
    ("mission", "mission.types", "mission.clock"),
    ("mission.load.mission_file", "mission.drone", "mission.stages", "mission.subcommands"),
    ("mission.load", "mission.record"),
    ("mission.state", "mission.post_flight"),
    ("mission.tree",),
    ("mission.host",),
    ("mission.flight",),
    ("mission.tools", "mission.testing", "mission.api", "mission.__main__"),
]
"""The core's layers, bottom first: a module may import its own floor and the ones below (most specific prefix wins)."""
PLUGIN_FOLDERS = ("mission/sim", "plugins", "examples/ropescout-example-plugin/ropescout_example_plugin")
PUBLIC_MODULES = {"mission", "mission.api"}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    if parts[0] == "examples":
        parts = parts[2:]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path: Path, type_checking: bool) -> set[str]:
    """The modules ``path`` imports (``from x import y`` counts x, and x.y when that is a module); the
    ``if TYPE_CHECKING:`` blocks only when ``type_checking``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skipped = set()
    if not type_checking:
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                skipped |= {id(inner) for inner in ast.walk(node)}
    found = set()
    for node in ast.walk(tree):
        if id(node) in skipped:
            continue
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names if module_path(f"{node.module}.{alias.name}")}
    return found


def module_path(module: str) -> Path | None:
    base = ROOT / Path(*module.split("."))
    for candidate in (base.with_suffix(".py"), base / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def python_files(folder: str) -> list[Path]:
    return sorted((ROOT / folder).rglob("*.py"))


def core_files() -> list[Path]:
    return [p for p in python_files("mission") if not p.is_relative_to(ROOT / "mission" / "sim")]


def floor_of(module: str) -> int:
    """The floor of a core module: that of the longest prefix listed in CORE_FLOORS."""
    best = (-1, -1)
    for floor, prefixes in enumerate(CORE_FLOORS):
        for prefix in prefixes:
            if module == prefix or module.startswith(prefix + "."):
                best = max(best, (len(prefix), floor))
    assert best[1] >= 0, f"{module} is on no floor of CORE_FLOORS"
    return best[1]


@pytest.mark.parametrize("folder", PLUGIN_FOLDERS)
def test_plugins_import_nothing_of_ropescout_but_the_public_api(folder: str) -> None:
    offenders = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in python_files(folder)
        for name in sorted(imports(path, type_checking=True))
        if name.startswith("mission.") and name not in PUBLIC_MODULES and not name.startswith("mission.sim")
    ]
    assert offenders == []


def test_the_core_never_imports_the_simulator_or_a_plugin() -> None:
    allowed = {ROOT / "mission" / "testing.py"}  # the fixtures fly the simulator, through its package face
    offenders = [
        f"{path.relative_to(ROOT)} imports {name}"
        for path in core_files() if path not in allowed
        for name in sorted(imports(path, type_checking=True))
        if name.startswith(("mission.sim", "plugins"))
    ]
    assert offenders == []


def test_no_layer_imports_one_above_it() -> None:
    offenders = []
    for path in core_files():
        here = module_name(path)
        for name in imports(path, type_checking=False):
            if name.startswith("mission") and not name.startswith("mission.sim") and floor_of(name) > floor_of(here):
                offenders.append(f"{here} (floor {floor_of(here)}) imports {name} (floor {floor_of(name)})")
    assert sorted(offenders) == []


def test_no_two_modules_import_each_other() -> None:
    graph = {module_name(p): {n for n in imports(p, type_checking=True) if module_path(n)} for p in python_files("mission")}
    cycles = []

    def visit(node: str, trail: list[str]) -> None:
        for target in graph.get(node, ()):
            if target in trail:
                cycles.append(" -> ".join(trail[trail.index(target):] + [target]))
            elif target not in done:
                visit(target, trail + [target])
        done.add(node)

    done: set[str] = set()
    for start in sorted(graph):
        if start not in done:
            visit(start, [start])
    assert cycles == []
